//! The runtime log-mel front end against librosa references (tests/fixtures/melref).

use std::path::PathBuf;
use stylegestures::audio::{log_mel, read_wav};
use stylegestures_runtime::frontend::{mel_filter_weight, MelConfig, MelFrontend};
use stylegestures_runtime::weights::PadMode;

const STEMS: [&str; 3] = ["arctic_a0007", "espeak_en_16k", "espeak_en_44k1"];
const FLOOR: f32 = stylegestures::audio::features::POWER_FLOOR;

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/melref")
        .join(name)
}

/// (shape, values) of a float64 or float32 .npy file, as f64.
fn read_npy(name: &str) -> (Vec<u64>, Vec<f64>) {
    let bytes = std::fs::read(fixture(name)).unwrap();
    let npy = npyz::NpyFile::new(&bytes[..]).unwrap();
    let shape = npy.shape().to_vec();
    let values = match npy.dtype() {
        npyz::DType::Plain(t) if t.size_field() == 4 => npy
            .into_vec::<f32>()
            .unwrap()
            .into_iter()
            .map(f64::from)
            .collect(),
        _ => npy.into_vec::<f64>().unwrap(),
    };
    (shape, values)
}

/// The StyleGestures recipe (n_fft 2048, hop sr/20, 27 bands 0-8000 Hz, floor 1e-10), as the
/// librosa references were made with it.
fn config(sample_rate: u32, pad: PadMode) -> MelConfig {
    stylegestures::audio::features::recipe(sample_rate, pad)
}

fn pad_name(pad: PadMode) -> &'static str {
    match pad {
        PadMode::Constant => "constant",
        PadMode::Reflect => "reflect",
    }
}

#[test]
fn log_mel_matches_librosa() {
    let log_floor = FLOOR.ln();
    for stem in STEMS {
        let audio = read_wav(&fixture(&format!("{stem}.wav"))).unwrap();
        for pad in [PadMode::Constant, PadMode::Reflect] {
            let cfg = config(audio.sample_rate, pad);
            let flat = log_mel(&audio, &cfg).unwrap();
            let ours: Vec<&[f32]> = flat.chunks_exact(27).collect();
            assert_eq!(flat.len() % 27, 0);
            let (shape, want) = read_npy(&format!("{stem}.{}.logmel.npy", pad_name(pad)));
            let (_, power) = read_npy(&format!("{stem}.{}.powmel.npy", pad_name(pad)));
            assert_eq!(
                shape,
                [ours.len() as u64, 27],
                "{stem} {pad:?}: frame count"
            );
            assert_eq!(ours.len(), 1 + audio.samples.len() / cfg.hop);

            let (mut max_err, mut worst, mut compared, mut silent) = (0f64, (0, 0), 0, 0);
            for (t, row) in ours.iter().enumerate() {
                for (m, &got) in row.iter().enumerate() {
                    let i = t * 27 + m;
                    assert!(got.is_finite(), "{stem} {pad:?} [{t},{m}] not finite");
                    if power[i] > FLOOR as f64 {
                        let err = (got as f64 - want[i]).abs();
                        if err > max_err {
                            (max_err, worst) = (err, (t, m));
                        }
                        compared += 1;
                    } else if want[i] == f64::NEG_INFINITY {
                        assert_eq!(got, log_floor, "{stem} {pad:?} [{t},{m}] digital silence");
                        silent += 1;
                    } else {
                        // Power in (0, floor]: ours is floored, or barely above it.
                        assert!(
                            got >= log_floor && (got as f64) < want[i].max(log_floor as f64) + 1e-3
                        );
                    }
                }
            }
            println!(
                "{stem} {pad:?}: {} frames, max |err| {max_err:.3e} at {worst:?} (ref {:.4}) over {compared} cells, {silent} -inf cells",
                ours.len(),
                want[worst.0 * 27 + worst.1]
            );
            assert!(
                max_err <= 1e-4,
                "{stem} {pad:?}: max error {max_err:e} at {worst:?}"
            );
        }
    }
}

/// xorshift64 for chunk sizes.
fn next(state: &mut u64) -> u64 {
    *state ^= *state << 13;
    *state ^= *state >> 7;
    *state ^= *state << 17;
    *state
}

fn frames_chunked(
    cfg: &MelConfig,
    samples: &[f32],
    mut chunk: impl FnMut() -> usize,
) -> Vec<Vec<f32>> {
    let mut arena = vec![0f32; MelFrontend::arena_len(cfg).unwrap()];
    let mut fe = MelFrontend::new(*cfg, &mut arena).unwrap();
    let mut frames = Vec::new();
    let mut sink = |m: &[f32]| frames.push(m.to_vec());
    let mut rest = samples;
    while !rest.is_empty() {
        let n = chunk().clamp(1, rest.len());
        fe.push(&rest[..n], &mut sink).unwrap();
        rest = &rest[n..];
    }
    fe.finish(&mut sink).unwrap();
    assert_eq!(fe.frames_emitted(), frames.len());
    frames
}

#[test]
fn chunking_does_not_change_frames() {
    for stem in STEMS {
        let audio = read_wav(&fixture(&format!("{stem}.wav"))).unwrap();
        for pad in [PadMode::Constant, PadMode::Reflect] {
            let cfg = config(audio.sample_rate, pad);
            let whole = frames_chunked(&cfg, &audio.samples, || usize::MAX);
            assert_eq!(whole.len(), 1 + audio.samples.len() / cfg.hop);
            for fixed in [1, 7, 800, 2205, 5000] {
                assert!(
                    frames_chunked(&cfg, &audio.samples, || fixed) == whole,
                    "{stem} {pad:?} chunk {fixed}"
                );
            }
            let mut state = 0x9e3779b97f4a7c15;
            let sizes = [1, 2, 7, 100, 800, 1024, 1025, 2048, 5000, 30000];
            let random = frames_chunked(&cfg, &audio.samples, || {
                let r = next(&mut state);
                let size = sizes[(r % sizes.len() as u64) as usize];
                (1 + (r >> 32) as usize % size).min(size)
            });
            assert!(random == whole, "{stem} {pad:?} random chunks");
        }
    }
}

#[test]
fn frame_count_rule() {
    for pad in [PadMode::Constant, PadMode::Reflect] {
        for rate in [16000, 44100] {
            let cfg = config(rate, pad);
            for n in [
                0, 1, 2, 5, 1023, 1024, 1025, 2047, 2048, 2205, 4410, 4411, 9999,
            ] {
                let x: Vec<f32> = (0..n).map(|i| ((i as f32) * 0.37).sin() * 0.5).collect();
                let frames = frames_chunked(&cfg, &x, || 333);
                assert_eq!(frames.len(), 1 + n / cfg.hop, "{pad:?} {rate} n={n}");
                assert!(frames.iter().flatten().all(|v| v.is_finite()));
            }
        }
    }
}

#[test]
fn filterbank_matches_librosa() {
    for rate in [16000u32, 44100] {
        let cfg = config(rate, PadMode::Constant);
        let (shape, want) = read_npy(&format!("melfb_{rate}.npy"));
        assert_eq!(shape, [27, 1025]);
        let (mut max_rel, mut exact) = (0f64, 0);
        for mel in 0..27 {
            for bin in 0..1025 {
                let got = mel_filter_weight(&cfg, mel, bin) as f64;
                let w = want[mel * 1025 + bin];
                if w == 0.0 {
                    assert_eq!(got, 0.0, "{rate} [{mel},{bin}] should be zero");
                } else {
                    max_rel = max_rel.max((got - w).abs() / w.abs());
                }
                exact += (got == w) as usize;
            }
        }
        println!(
            "melfb {rate}: max relative error {max_rel:.3e}, {exact}/{} bitwise equal; arena {} f32",
            27 * 1025,
            MelFrontend::arena_len(&cfg).unwrap()
        );
        assert!(max_rel <= 1e-6, "{rate}: relative error {max_rel:e}");
    }
}
