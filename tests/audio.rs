//! WAV reading and resampling.

use std::path::Path;
use stylegestures::audio::{read_wav, resample, write_wav_i16, Audio};

fn write<S: hound::Sample + Copy>(
    path: &Path,
    bits: u16,
    format: hound::SampleFormat,
    channels: u16,
    data: &[S],
) {
    let spec = hound::WavSpec {
        channels,
        sample_rate: 16000,
        bits_per_sample: bits,
        sample_format: format,
    };
    let mut w = hound::WavWriter::create(path, spec).unwrap();
    for &s in data {
        w.write_sample(s).unwrap();
    }
    w.finalize().unwrap();
}

fn assert_samples(path: &Path, want: &[f32]) {
    let audio = read_wav(path).unwrap();
    assert_eq!(audio.sample_rate, 16000);
    assert_eq!(audio.samples, want, "{}", path.display());
}

#[test]
fn reads_integer_and_float_wavs() {
    let dir = tempfile::tempdir().unwrap();
    let int = hound::SampleFormat::Int;

    let p = dir.path().join("i16.wav");
    let x16: Vec<i16> = vec![0, 1, -1, 32767, -32768, 12345, -4321];
    write(&p, 16, int, 1, &x16);
    assert_samples(
        &p,
        &x16.iter().map(|&x| x as f32 / 32768.0).collect::<Vec<_>>(),
    );

    let p = dir.path().join("i16_stereo.wav");
    write(&p, 16, int, 2, &x16[..6]);
    let want: Vec<f32> = x16[..6]
        .chunks(2)
        .map(|c| (c[0] as f32 + c[1] as f32) / 2.0 / 32768.0)
        .collect();
    assert_samples(&p, &want);

    let p = dir.path().join("i24_stereo.wav");
    let x24: Vec<i32> = vec![0, 8388607, -8388608, 1, 4_000_000, -3];
    write(&p, 24, int, 2, &x24);
    let want: Vec<f32> = x24
        .chunks(2)
        .map(|c| ((c[0] + c[1]) as f64 / 2.0 / 8388608.0) as f32)
        .collect();
    assert_samples(&p, &want);

    let p = dir.path().join("i32.wav");
    let x32: Vec<i32> = vec![0, i32::MAX, i32::MIN, 1 << 20, -(1 << 30)];
    write(&p, 32, int, 1, &x32);
    assert_samples(
        &p,
        &x32.iter()
            .map(|&x| x as f32 / 2147483648.0)
            .collect::<Vec<_>>(),
    );

    let p = dir.path().join("u8.wav");
    let x8: Vec<i8> = vec![0, 127, -128, 5];
    write(&p, 8, int, 1, &x8);
    assert_samples(
        &p,
        &x8.iter().map(|&x| x as f32 / 128.0).collect::<Vec<_>>(),
    );

    let p = dir.path().join("f32_stereo.wav");
    let xf: Vec<f32> = vec![0.5, -0.25, 1.0, 0.0, -0.75, -0.75];
    write(&p, 32, hound::SampleFormat::Float, 2, &xf);
    assert_samples(&p, &[0.125, 0.5, -0.75]);

    let p = dir.path().join("f32.wav");
    write(&p, 32, hound::SampleFormat::Float, 1, &xf);
    assert_samples(&p, &xf);
}

/// The error is one line that names the file and contains `what`.
fn assert_error(path: &Path, what: &str) {
    let msg = read_wav(path).unwrap_err().to_string();
    println!("{msg}");
    assert!(msg.contains(&path.display().to_string()), "{msg}");
    assert!(msg.contains(what), "expected {what:?} in {msg:?}");
    assert!(!msg.contains('\n'), "{msg:?}");
}

#[test]
fn bad_files_are_one_line_errors_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();

    assert_error(&dir.path().join("missing.wav"), "cannot open");

    let text = dir.path().join("notes.wav");
    std::fs::write(&text, "this is not audio, just some text\n").unwrap();
    assert_error(&text, "not a");

    let tiny = dir.path().join("tiny.wav");
    std::fs::write(&tiny, "RI").unwrap();
    assert_error(&tiny, "not a");

    let empty = dir.path().join("empty.wav");
    write::<i16>(&empty, 16, hound::SampleFormat::Int, 1, &[]);
    assert_error(&empty, "contains no audio samples");

    let full = dir.path().join("full.wav");
    write(&full, 16, hound::SampleFormat::Int, 1, &vec![1000i16; 1000]);
    let bytes = std::fs::read(&full).unwrap();
    let cut = dir.path().join("cut.wav");
    std::fs::write(&cut, &bytes[..bytes.len() - 501]).unwrap();
    assert_error(&cut, "truncated");
    let cut_header = dir.path().join("cut_header.wav");
    std::fs::write(&cut_header, &bytes[..30]).unwrap();
    assert_error(&cut_header, "not a");

    // Format tag 2 (ADPCM): not something we decode.
    let odd = dir.path().join("adpcm.wav");
    let mut b = bytes.clone();
    b[20] = 2;
    std::fs::write(&odd, &b).unwrap();
    assert_error(&odd, "unsupported");

    // A sample rate of 1 Hz would make resampling to 16 kHz 16000 times longer.
    let slow = dir.path().join("slow.wav");
    let mut b = bytes.clone();
    b[24..28].copy_from_slice(&1u32.to_le_bytes());
    b[28..32].copy_from_slice(&2u32.to_le_bytes()); // bytes per second, to match
    std::fs::write(&slow, &b).unwrap();
    assert_error(&slow, "sample rate of 1 Hz; speech needs 1000 to 768000 Hz");

    // Float samples that are not numbers.
    let nan = dir.path().join("nan.wav");
    write(
        &nan,
        32,
        hound::SampleFormat::Float,
        1,
        &[0.1f32, f32::NAN, 0.2],
    );
    assert_error(&nan, "sample 1 is not a finite number");
}

#[test]
fn write_then_read_round_trips() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("rt.wav");
    let audio = Audio {
        sample_rate: 22050,
        samples: vec![0.0, 0.5, -0.5, -1.0, 32767.0 / 32768.0, 3.0],
    };
    write_wav_i16(&p, &audio).unwrap();
    let back = read_wav(&p).unwrap();
    assert_eq!(back.sample_rate, 22050);
    assert_eq!(
        back.samples,
        [0.0, 0.5, -0.5, -1.0, 32767.0 / 32768.0, 32767.0 / 32768.0]
    );
}

fn sine(rate: u32, n: usize) -> Vec<f32> {
    (0..n)
        .map(|i| (0.8 * (2.0 * std::f64::consts::PI * 440.0 * i as f64 / rate as f64).sin()) as f32)
        .collect()
}

/// RMS of `a - b` over the middle (edges are affected by the zero padding).
fn rms_error_mid(a: &[f32], b: &[f32], margin: usize) -> f64 {
    let n = a.len().min(b.len());
    let d: Vec<f64> = (margin..n - margin).map(|i| (a[i] - b[i]) as f64).collect();
    (d.iter().map(|x| x * x).sum::<f64>() / d.len() as f64).sqrt()
}

#[test]
fn resampling_keeps_a_sine() {
    let x = sine(16000, 16000);
    let up = resample(&x, 16000, 48000);
    assert_eq!(up.len(), 48000);
    let e_up = rms_error_mid(&up, &sine(48000, 48000), 600);
    let back = resample(&up, 48000, 16000);
    assert_eq!(back.len(), 16000);
    let e_back = rms_error_mid(&back, &x, 200);

    let y = sine(22050, 22050);
    let down = resample(&y, 22050, 16000);
    assert_eq!(down.len(), 16000);
    let e_down = rms_error_mid(&down, &sine(16000, 16000), 200);

    let z = sine(44100, 44100);
    let e_44 = rms_error_mid(&resample(&z, 44100, 16000), &sine(16000, 16000), 200);
    println!("RMS error: 16k->48k {e_up:.2e}, 48k->16k {e_back:.2e}, 22.05k->16k {e_down:.2e}, 44.1k->16k {e_44:.2e}");
    for e in [e_up, e_back, e_down, e_44] {
        assert!(e < 1e-3, "rms error {e}");
    }
}

#[test]
fn resampling_length_rule_and_identity() {
    for (n, from, to) in [
        (0, 16000, 48000),
        (1, 16000, 48000),
        (7, 48000, 16000),
        (1001, 22050, 16000),
        (3, 44100, 16000),
        (999, 8000, 44100),
    ] {
        let x = vec![0.25f32; n];
        let y = resample(&x, from, to);
        let want = ((n as u64 * to as u64) as f64 / from as f64).round() as usize;
        assert_eq!(y.len(), want, "{n} {from}->{to}");
        assert!(y.iter().all(|v| v.is_finite()));
    }
    let x = sine(16000, 100);
    assert_eq!(resample(&x, 16000, 16000), x);
    assert!(resample(&x, 0, 16000).is_empty());
    assert!(resample(&x, 16000, 0).is_empty());
    // Odd ratios (more phases than the table holds) still work.
    let y = resample(&sine(44101, 44101), 44101, 16000);
    assert_eq!(y.len(), 16000);
    assert!(rms_error_mid(&y, &sine(16000, 16000), 200) < 1e-3);
}
