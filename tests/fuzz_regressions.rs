//! Inputs the fuzzers (fuzz/) found, kept as tests: each must now be a prompt error.

use std::path::Path;
use std::time::Instant;

fn fixture(name: &str) -> Vec<u8> {
    std::fs::read(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/fixtures/fuzz")
            .join(name),
    )
    .unwrap()
}

#[test]
fn deeply_nested_npy_header_is_refused_at_once() {
    // 166 bytes of `[[[[...` in the header dict: npyz's header parser took 58 s on it (the
    // reader now parses the header itself, in one pass).
    let t = Instant::now();
    assert!(stylegestures::io::npy::parse_npy(&fixture("npy_deep_nesting.npy")).is_err());
    // The same nesting in plain text.
    let header = format!("{{'descr': {}'<f4', 'shape': (1,), }}\n", "[".repeat(40));
    let mut bytes = b"\x93NUMPY\x01\x00".to_vec();
    bytes.extend_from_slice(&(header.len() as u16).to_le_bytes());
    bytes.extend_from_slice(header.as_bytes());
    bytes.extend_from_slice(&1f32.to_le_bytes());
    let err = stylegestures::io::npy::parse_npy(&bytes).unwrap_err();
    assert!(
        err.to_string().starts_with("not a valid .npy file (header"),
        "{err}"
    );
    // Generous: a debug build on a loaded machine; the bug took a minute.
    assert!(t.elapsed().as_secs_f64() < 5.0);
    // A real header still reads.
    let ok = stylegestures::io::npy::npy_bytes(&[2, 3], &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]).unwrap();
    let a = stylegestures::io::npy::parse_npy(&ok).unwrap();
    assert_eq!((a.shape, a.data.len()), (vec![2, 3], 6));
}

#[test]
fn huge_pcm_samples_are_an_error_not_infinite_features() {
    // mel_frontend's crash input: samples around 1e30 gave log-mel frames of inf.
    let bytes = fixture("mel_huge_samples.bin");
    let samples: Vec<f32> = bytes[1..]
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    assert!(samples.iter().any(|x| x.abs() > 1e6));
    let audio = stylegestures::audio::Audio {
        sample_rate: 16000,
        samples,
    };
    let cfg = stylegestures::audio::features::stylegestures_mel_config(
        16000,
        stylegestures_weights::PadMode::Constant,
    )
    .unwrap();
    let err = stylegestures::audio::log_mel(&audio, &cfg).unwrap_err();
    assert!(format!("{err:#}").contains("exceeds 1e6"), "{err:#}");
}

#[test]
fn float_wavs_with_huge_samples_are_refused() {
    // wav_resample's crash inputs: float WAVs whose samples overflowed the power spectrum,
    // and (near f32::MAX) the resampler's sums.
    for name in ["wav_huge_float_samples.wav", "wav_overflowing_resample.wav"] {
        let err = stylegestures::audio::parse_wav(&fixture(name)).unwrap_err();
        assert!(
            err.to_string().contains("must be within +-1e6"),
            "{name}: {err}"
        );
    }
}
