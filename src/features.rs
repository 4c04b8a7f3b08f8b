//! The StyleGestures audio feature recipe as a front-end configuration.

use anyhow::{bail, Result};
use stylegestures_runtime::frontend::MelConfig;
use stylegestures_weights::PadMode;

/// Log-mel power floor: librosa gives log(0) = -inf on digital silence; we floor the power.
pub const POWER_FLOOR: f32 = 1e-10;

/// `melspectrogram(n_fft=2048, hop=sr/20, n_mels=27, fmin=0, fmax=8000)` at `sample_rate`.
pub fn stylegestures_mel_config(sample_rate: u32, pad: PadMode) -> Result<MelConfig> {
    if sample_rate == 0 || !sample_rate.is_multiple_of(20) {
        bail!("sample rate {sample_rate} Hz is not a multiple of 20 (the frame rate); pass --sample-rate to resample");
    }
    if sample_rate < 16000 {
        bail!("sample rate {sample_rate} Hz is below 16 kHz: the mel bands reach 8 kHz; pass --sample-rate 16000");
    }
    Ok(MelConfig {
        sample_rate,
        n_fft: 2048,
        hop: (sample_rate / 20) as usize,
        n_mels: 27,
        fmin: 0.0,
        fmax: 8000.0,
        pad,
        power_floor: POWER_FLOOR,
    })
}
