//! `stylegestures stream`: fed speech at real-time pace, it writes poses while the input is
//! still arriving, within the model's lookahead + 0.2 s of the audio they answer, and exactly
//! the poses `synth` makes of the same audio, as JSON lines or as BVH motion lines.

mod common;
use common::*;
use std::io::{BufRead, BufReader, Write};
use std::process::Stdio;
use std::time::{Duration, Instant};
use stylegestures::motion::bvh::Bvh;

/// The example speech as s16le bytes, and its sample rate.
fn speech_pcm() -> (Vec<u8>, u32) {
    let mut r = hound::WavReader::open(root().join("examples/speech.wav")).unwrap();
    let rate = r.spec().sample_rate;
    let bytes = r
        .samples::<i16>()
        .flat_map(|s| s.unwrap().to_le_bytes())
        .collect();
    (bytes, rate)
}

/// What `synth` makes of the example speech, in file order per frame.
fn synth_frames() -> Vec<Vec<f64>> {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("s.bvh");
    run_ok(
        exe()
            .arg("synth")
            .arg(root().join("examples/speech.wav"))
            .arg("-o")
            .arg(&out),
    );
    let bvh = Bvh::from_file(&out).unwrap();
    let cols = bvh.file_columns();
    (0..bvh.frames())
        .map(|f| bvh.file_row(f, &cols).collect())
        .collect()
}

#[test]
fn poses_arrive_while_speech_is_fed_and_equal_synth() {
    let (pcm, rate) = speech_pcm();
    let mut child = exe()
        .arg("stream")
        .arg("--rate")
        .arg(rate.to_string())
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    let stdout = child.stdout.take().unwrap();
    let start = Instant::now();
    // 50 ms of audio every 50 ms.
    let chunk = 2 * rate as usize / 20;
    let feeder = std::thread::spawn(move || {
        for (i, c) in pcm.chunks(chunk).enumerate() {
            let due = Duration::from_secs_f64(i as f64 * 0.05);
            if let Some(wait) = due.checked_sub(start.elapsed()) {
                std::thread::sleep(wait);
            }
            stdin.write_all(c).unwrap();
            stdin.flush().unwrap();
        }
        start.elapsed()
    });
    let mut received: Vec<(f64, serde_json::Value, Vec<f64>)> = Vec::new();
    for line in BufReader::new(stdout).lines() {
        let line = line.unwrap();
        let v: serde_json::Value = serde_json::from_str(&line).unwrap();
        // The numbers read by Rust's own (correctly rounded) parser: serde_json's default
        // one may be a bit off in the last place.
        let list = &line[line.find("\"channels\":[").unwrap() + 12..line.rfind(']').unwrap()];
        let exact = list.split(',').map(|x| x.parse().unwrap()).collect();
        received.push((start.elapsed().as_secs_f64(), v, exact));
    }
    let fed_for = feeder.join().unwrap().as_secs_f64();
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("latency"),
        "the latency is printed at start: {err}"
    );

    // The bundled model looks 5 frames (0.25 s) ahead.
    let lookahead = 0.25;
    assert!(
        received[0].0 < fed_for - 1.0,
        "the first pose came at {:.2} s, the feeding ended at {fed_for:.2} s",
        received[0].0
    );
    let duration = pcm_duration();
    let mut latencies: Vec<f64> = received
        .iter()
        .filter_map(|(t, v, _)| {
            let frame_time = v["time"].as_f64().unwrap();
            // Only frames whose lookahead was in the input (the rest wait for the end).
            (frame_time + lookahead + 0.1 < duration).then_some(t - frame_time)
        })
        .collect();
    latencies.sort_by(f64::total_cmp);
    let median = latencies[latencies.len() / 2];
    eprintln!("{} frames, median latency {median:.3} s", latencies.len());
    assert!(latencies.len() > 40);
    assert!(
        median <= lookahead + 0.2,
        "median latency {median:.3} s > lookahead + 0.2 s"
    );

    let want = synth_frames();
    assert_eq!(received.len(), want.len(), "as many poses as synth writes");
    for (f, ((_, v, got), w)) in received.iter().zip(&want).enumerate() {
        assert_eq!(v["frame"].as_u64(), Some(f as u64));
        assert_eq!(v["channels"].as_array().map(Vec::len), Some(w.len()));
        assert_eq!(got, w, "frame {f} differs from synth");
    }
}

fn pcm_duration() -> f64 {
    let r = hound::WavReader::open(root().join("examples/speech.wav")).unwrap();
    r.duration() as f64 / r.spec().sample_rate as f64
}

/// `stream --format bvh` of the README's speech with `extra` arguments, fed at once: the
/// output with the frame count put in (so it is a BVH file), and its line count.
fn stream_bvh(extra: &[&str]) -> (Bvh, usize) {
    let (pcm, rate) = speech_pcm();
    let mut child = exe()
        .args(["stream", "--format", "bvh", "--rate"])
        .arg(rate.to_string())
        .args(extra)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    let feeder = std::thread::spawn(move || stdin.write_all(&pcm).unwrap());
    let out = child.wait_with_output().unwrap();
    feeder.join().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    let motion_at = text.find("MOTION\n").expect("a MOTION line") + "MOTION\n".len();
    let frames = text[motion_at..].lines().count() - 1; // after "Frame Time:"
    let full = format!(
        "{}Frames: {frames}\n{}",
        &text[..motion_at],
        &text[motion_at..]
    );
    (Bvh::parse(&full).unwrap(), text.lines().count())
}

#[test]
fn bvh_format_is_the_skeleton_then_a_motion_line_per_frame() {
    let (bvh, lines) = stream_bvh(&[]);
    let want = synth_frames();
    assert_eq!(bvh.frames(), want.len(), "{lines} lines");
    let cols = bvh.file_columns();
    for (f, w) in want.iter().enumerate() {
        let got: Vec<f64> = bvh.file_row(f, &cols).collect();
        assert_eq!(&got, w, "frame {f}");
    }
}

#[test]
fn another_rate_is_a_clear_error() {
    let out = exe()
        .args(["stream", "--rate", "44100"])
        .stdin(Stdio::null())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1));
    assert!(err.contains("16000 Hz") && err.contains("ffmpeg"), "{err}");
}

#[test]
fn a_style_model_streams_with_its_style_as_synth_does() {
    let model = root().join("models/style-height.sgw");
    let model_arg = model.to_str().unwrap();
    let (streamed, _) = stream_bvh(&["--style", "0.85q", "--model", model_arg]);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("s.bvh");
    run_ok(
        exe()
            .arg("synth")
            .arg(root().join("examples/speech.wav"))
            .arg("--model")
            .arg(&model)
            .args(["--style", "0.85q", "-o"])
            .arg(&path),
    );
    let synthed = Bvh::from_file(&path).unwrap();
    assert_eq!(streamed.frames(), synthed.frames());
    let cols = streamed.file_columns();
    for f in 0..synthed.frames() {
        let (a, b): (Vec<f64>, Vec<f64>) = (
            streamed.file_row(f, &cols).collect(),
            synthed.file_row(f, &cols).collect(),
        );
        assert_eq!(a, b, "frame {f}");
    }
    // The bundled default model has no style channel.
    let out = exe()
        .args(["stream", "--style", "0.5q"])
        .stdin(Stdio::null())
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&out.stderr).contains("no style channel"));
}
