//! Loudness at the measures' frame rate: RMS per 50 ms frame, and audio onsets (20 fps frames
//! above -40 dBFS whose loudness rose by at least 3 dB from the frame before, at a local
//! maximum of that rise). Used by the speech/pause ratio and by beat consistency.

use super::Audio;

/// Frame rate of the measures.
pub const FPS: f64 = 20.0;
/// Loudness threshold of a speech frame (RMS, linear; -40 dBFS).
pub const SPEECH_RMS: f64 = 0.01;

/// RMS of each 50 ms frame of `audio` (frame i covers samples [i hop, (i + 1) hop)).
pub fn frame_rms(audio: &Audio) -> Vec<f64> {
    let hop = audio.sample_rate as f64 / FPS;
    let n = (audio.samples.len() as f64 / hop) as usize;
    (0..n)
        .map(|i| {
            let a = (i as f64 * hop) as usize;
            let b = (((i + 1) as f64 * hop) as usize).min(audio.samples.len());
            let ms = audio.samples[a..b]
                .iter()
                .map(|&x| (x as f64) * (x as f64))
                .sum::<f64>()
                / (b - a).max(1) as f64;
            ms.sqrt()
        })
        .collect()
}

/// Minimum rise (dB, frame to frame at 20 fps) of an audio onset.
const ONSET_RISE_DB: f64 = 3.0;

/// Audio onsets (seconds) from the 20 fps RMS (see the module doc).
pub fn audio_onsets_s(rms: &[f64]) -> Vec<f64> {
    let db: Vec<f64> = rms.iter().map(|&r| 20.0 * r.max(1e-5).log10()).collect();
    let rise: Vec<f64> = (0..db.len())
        .map(|t| {
            if t == 0 {
                0.0
            } else {
                (db[t] - db[t - 1]).max(0.0)
            }
        })
        .collect();
    (1..rise.len())
        .filter(|&t| {
            rise[t] >= ONSET_RISE_DB
                && rms[t] > SPEECH_RMS
                && rise[t] >= rise[t - 1]
                && rise.get(t + 1).is_none_or(|&n| rise[t] >= n)
        })
        .map(|t| t as f64 / FPS)
        .collect()
}
