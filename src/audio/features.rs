//! The StyleGestures audio feature recipe as a front-end configuration.

use anyhow::{bail, Result};
use stylegestures_runtime::frontend::MelConfig;
use stylegestures_weights::PadMode;

/// Log-mel power floor: librosa gives log(0) = -inf on digital silence; we floor the power.
pub const POWER_FLOOR: f32 = 1e-10;
/// Control frames per second (the hop is a twentieth of a second).
pub const FPS: u32 = 20;
pub const N_FFT: usize = 2048;
pub const N_MELS: usize = 27;
pub const FMIN: f32 = 0.0;
pub const FMAX: f32 = 8000.0;

/// The recipe at `sample_rate` as given (see [`stylegestures_mel_config`] for the checks).
pub fn recipe(sample_rate: u32, pad: PadMode) -> MelConfig {
    MelConfig {
        sample_rate,
        n_fft: N_FFT,
        hop: (sample_rate / FPS) as usize,
        n_mels: N_MELS,
        fmin: FMIN,
        fmax: FMAX,
        pad,
        power_floor: POWER_FLOOR,
    }
}

/// `melspectrogram(n_fft=2048, hop=sr/20, n_mels=27, fmin=0, fmax=8000)` at `sample_rate`.
pub fn stylegestures_mel_config(sample_rate: u32, pad: PadMode) -> Result<MelConfig> {
    if sample_rate == 0 || !sample_rate.is_multiple_of(20) {
        bail!("sample rate {sample_rate} Hz is not a multiple of 20 (the frame rate); pass --sample-rate to resample");
    }
    if sample_rate < 16000 {
        bail!("sample rate {sample_rate} Hz is below 16 kHz: the mel bands reach 8 kHz; pass --sample-rate 16000");
    }
    Ok(recipe(sample_rate, pad))
}
