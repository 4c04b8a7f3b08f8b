//! Loudness and onset analysis of the mixed audio, at the motion frame rate.
//!
//! - Loudness: RMS over a 40 ms Hann-free (rectangular) window centred on each motion frame,
//!   in dBFS (floored at -100).
//! - Onset strength: the rise of the 3-frame smoothed loudness over two frames (33 ms at
//!   60 fps), half-wave rectified, in dB.
//! - Onsets: local maxima of the strength (over +-3 frames) above 3 dB, where the loudness
//!   in the next 150 ms reaches at least 12 dB above the file's noise level (its 10th
//!   percentile loudness); chosen strongest first with a minimum spacing.

/// Loudness (dBFS) per motion frame: frame `i` is centred at `i / fps` seconds.
pub fn frame_loudness_db(samples: &[f32], sample_rate: u32, fps: f64, frames: usize) -> Vec<f64> {
    let sr = sample_rate as f64;
    let half = ((0.02 * sr) as usize).max(1);
    // Prefix sums of squares for O(1) windows.
    let mut prefix = Vec::with_capacity(samples.len() + 1);
    prefix.push(0f64);
    let mut acc = 0f64;
    for &x in samples {
        acc += (x as f64) * (x as f64);
        prefix.push(acc);
    }
    (0..frames)
        .map(|i| {
            let c = (i as f64 / fps * sr).round() as usize;
            let a = c.saturating_sub(half).min(samples.len());
            let b = (c + half).min(samples.len());
            if b <= a {
                return -100.0;
            }
            let ms = (prefix[b] - prefix[a]).max(0.0) / (b - a) as f64;
            if ms > 0.0 {
                (10.0 * ms.log10()).max(-100.0)
            } else {
                -100.0
            }
        })
        .collect()
}

/// Onset strength per frame (dB of rise, >= 0).
pub fn onset_strength(loud_db: &[f64]) -> Vec<f64> {
    let n = loud_db.len();
    let smooth: Vec<f64> = (0..n)
        .map(|i| {
            let a = i.saturating_sub(1);
            let b = (i + 2).min(n);
            loud_db[a..b].iter().sum::<f64>() / (b - a) as f64
        })
        .collect();
    (0..n)
        .map(|i| {
            if i < 2 {
                0.0
            } else {
                (smooth[i] - smooth[i - 2]).max(0.0)
            }
        })
        .collect()
}

/// The `q`-quantile (0..1) of `v` (0 for an empty slice).
pub fn quantile(v: &[f64], q: f64) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    let mut s: Vec<f64> = v.to_vec();
    s.sort_by(|a, b| a.total_cmp(b));
    let k = ((s.len() - 1) as f64 * q.clamp(0.0, 1.0)).round() as usize;
    s[k.min(s.len() - 1)]
}

/// A detected onset.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Onset {
    pub frame: usize,
    /// Onset strength, dB.
    pub strength_db: f64,
    /// Peak loudness in the 150 ms after the onset, dBFS.
    pub loudness_db: f64,
}

/// Onsets within frames `range` (half-open), at least `min_gap` frames apart, strongest first,
/// returned in time order. `noise_db` is the file's noise level.
pub fn pick_onsets(
    loud_db: &[f64],
    strength: &[f64],
    noise_db: f64,
    range: std::ops::Range<usize>,
    min_gap: usize,
) -> Vec<Onset> {
    let n = strength.len().min(loud_db.len());
    let lo = range.start.min(n);
    let hi = range.end.min(n);
    let mut cands: Vec<Onset> = Vec::new();
    for i in lo..hi {
        let s = strength[i];
        if s < 3.0 {
            continue;
        }
        let a = i.saturating_sub(3);
        let b = (i + 4).min(n);
        if strength[a..b].iter().any(|&v| v > s) {
            continue;
        }
        let peak = loud_db[i..(i + 9).min(n)]
            .iter()
            .fold(f64::NEG_INFINITY, |m, &v| m.max(v));
        if peak < noise_db + 12.0 {
            continue;
        }
        cands.push(Onset {
            frame: i,
            strength_db: s,
            loudness_db: peak,
        });
    }
    cands.sort_by(|a, b| {
        b.strength_db
            .total_cmp(&a.strength_db)
            .then(a.frame.cmp(&b.frame))
    });
    let mut chosen: Vec<Onset> = Vec::new();
    for c in cands {
        if chosen.iter().all(|o| o.frame.abs_diff(c.frame) >= min_gap) {
            chosen.push(c);
        }
    }
    chosen.sort_by_key(|o| o.frame);
    chosen
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_bursts() {
        let sr = 16000;
        let mut x = vec![0.001f32; sr as usize * 2];
        for burst in [0.5f64, 1.2] {
            let a = (burst * sr as f64) as usize;
            for v in &mut x[a..a + 3000] {
                *v = 0.3;
            }
        }
        let frames = 120;
        let l = frame_loudness_db(&x, sr, 60.0, frames);
        let s = onset_strength(&l);
        let noise = quantile(&l, 0.1);
        let o = pick_onsets(&l, &s, noise, 0..frames, 12);
        assert_eq!(o.len(), 2, "{o:?}");
        assert!(
            o[0].frame.abs_diff(30) <= 2 && o[1].frame.abs_diff(72) <= 2,
            "{o:?}"
        );
    }
}
