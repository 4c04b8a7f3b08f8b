//! Pauses and the recording's noise floor.
//!
//! Pauses between phrases are drawn from a mixture: 55% short breath pauses, log-uniform in
//! 0.2-0.8 s, and 45% long pauses, log-uniform in 0.8-3 s. The noise floor is pink-ish noise
//! (white Gaussian noise through Paul Kellet's economy pinking filter) at a per-file RMS level
//! of -62 to -48 dBFS whose level wanders slowly (+-2.5 dB at 0.03-0.2 Hz), plus, in half the
//! files, a faint mains hum (50 or 60 Hz and two harmonics, 14-24 dB below the noise), so
//! pauses are never digital zeros, as in real recordings.

use super::speech::{index, uniform};
use std::f64::consts::PI;
use stylegestures_runtime::rng::Pcg32;

/// Shortest and longest pause between phrases, seconds.
pub const PAUSE_MIN_S: f64 = 0.2;
pub const PAUSE_MAX_S: f64 = 3.0;

/// A pause length in [0.2, 3] s (see the module docs for the distribution).
pub fn sample_pause(rng: &mut Pcg32) -> f64 {
    let (lo, hi) = if rng.uniform() < 0.55 {
        (PAUSE_MIN_S, 0.8)
    } else {
        (0.8, PAUSE_MAX_S)
    };
    let u = rng.uniform() as f64;
    (lo * (hi / lo).powf(u)).clamp(PAUSE_MIN_S, PAUSE_MAX_S)
}

/// The parameters of one file's noise floor.
#[derive(Clone, Debug, PartialEq)]
pub struct NoiseFloor {
    /// RMS level of the noise, dBFS.
    pub level_dbfs: f64,
    /// Mains hum frequency (0 = none).
    pub hum_hz: f64,
    /// Hum level relative to the noise, dB.
    pub hum_rel_db: f64,
    /// Level wander: frequency (Hz) and depth (dB).
    pub wander_hz: f64,
    pub wander_db: f64,
}

impl NoiseFloor {
    pub fn random(rng: &mut Pcg32) -> Self {
        let level_dbfs = uniform(rng, -62.0, -48.0);
        let hum_hz = match index(rng, 4) {
            0 => 50.0,
            1 => 60.0,
            _ => 0.0,
        };
        NoiseFloor {
            level_dbfs,
            hum_hz,
            hum_rel_db: uniform(rng, -24.0, -14.0),
            wander_hz: uniform(rng, 0.03, 0.2),
            wander_db: uniform(rng, 0.5, 2.5),
        }
    }

    /// `n` samples of this noise floor at `sample_rate`.
    pub fn render(&self, rng: &mut Pcg32, n: usize, sample_rate: u32) -> Vec<f32> {
        let sr = sample_rate.max(1) as f64;
        let mut spare = None;
        // Paul Kellet's economy pinking filter (-3 dB/octave above ~100 Hz).
        let (mut b0, mut b1, mut b2) = (0f64, 0f64, 0f64);
        let mut pink = Vec::with_capacity(n);
        let (mut s2, mut dc) = (0f64, 0f64);
        for _ in 0..n {
            let w = rng.normal(&mut spare) as f64;
            b0 = 0.99765 * b0 + w * 0.0990460;
            b1 = 0.96300 * b1 + w * 0.2965164;
            b2 = 0.57000 * b2 + w * 1.0526913;
            let p = b0 + b1 + b2 + w * 0.1848;
            dc += p;
            pink.push(p);
        }
        if n > 0 {
            dc /= n as f64;
        }
        for p in pink.iter_mut() {
            *p -= dc;
            s2 += *p * *p;
        }
        let rms = if n > 0 { (s2 / n as f64).sqrt() } else { 1.0 };
        let scale = if rms > 0.0 {
            10f64.powf(self.level_dbfs / 20.0) / rms
        } else {
            0.0
        };
        let hum_amp = 10f64.powf((self.level_dbfs + self.hum_rel_db) / 20.0) * 2f64.sqrt();
        let phase0 = uniform(rng, 0.0, 2.0 * PI);
        let wander_phase = uniform(rng, 0.0, 2.0 * PI);
        pink.iter()
            .enumerate()
            .map(|(i, &p)| {
                let t = i as f64 / sr;
                let wander_db =
                    self.wander_db * (2.0 * PI * self.wander_hz * t + wander_phase).sin();
                let g = 10f64.powf(wander_db / 20.0);
                let mut v = p * scale * g;
                if self.hum_hz > 0.0 {
                    let ph = 2.0 * PI * self.hum_hz * t + phase0;
                    v += hum_amp * (ph.sin() + 0.5 * (2.0 * ph).sin() + 0.25 * (3.0 * ph).sin())
                        / 1.2;
                }
                v as f32
            })
            .collect()
    }
}

/// Adds `src` into `dst` starting at sample `at` (what does not fit is dropped).
pub fn mix_into(dst: &mut [f32], src: &[f32], at: usize) {
    if at >= dst.len() {
        return;
    }
    for (d, s) in dst[at..].iter_mut().zip(src) {
        *d += *s;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pauses_in_range_and_noise_level() {
        let mut rng = Pcg32::new(1);
        let mut short = 0;
        for _ in 0..1000 {
            let p = sample_pause(&mut rng);
            assert!((PAUSE_MIN_S..=PAUSE_MAX_S).contains(&p));
            if p < 0.8 {
                short += 1;
            }
        }
        assert!((400..700).contains(&short));
        let nf = NoiseFloor {
            level_dbfs: -50.0,
            hum_hz: 0.0,
            hum_rel_db: -20.0,
            wander_hz: 0.1,
            wander_db: 0.0,
        };
        let x = nf.render(&mut rng, 16000, 16000);
        let rms = (x.iter().map(|v| (*v as f64).powi(2)).sum::<f64>() / x.len() as f64).sqrt();
        assert!((20.0 * rms.log10() + 50.0).abs() < 0.5);
    }
}
