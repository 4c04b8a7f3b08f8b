//! Any byte string through the WAV reader, then the resampler and the log-mel features, as
//! `synth` does: an error or finite features, never a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;
use stylegestures::audio::{log_mel, parse_wav, resample, Audio};
use stylegestures::audio::features::stylegestures_mel_config;
use stylegestures_weights::PadMode;

fuzz_target!(|data: &[u8]| {
    let Ok(audio) = parse_wav(data) else { return };
    assert!(audio.samples.iter().all(|x| x.is_finite()));
    // Keep one run short: at most ~2 s of output.
    let out_len = audio.samples.len() as u64 * 16000 / audio.sample_rate as u64;
    if out_len > 32_000 {
        return;
    }
    let at16k = resample(&audio.samples, audio.sample_rate, 16000);
    assert!(at16k.iter().all(|x| x.is_finite()));
    let cfg = stylegestures_mel_config(16000, PadMode::Constant).unwrap();
    // Samples beyond the front end's range are an error; what it accepts gives finite features.
    if let Ok(mel) = log_mel(
        &Audio {
            sample_rate: 16000,
            samples: at16k,
        },
        &cfg,
    ) {
        assert!(mel.iter().all(|x| x.is_finite()));
    }
});
