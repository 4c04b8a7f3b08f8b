//! A portable PRNG (PCG32, XSH-RR) and latent sampling: the same numbers on 32- and 64-bit
//! targets, because nothing depends on the pointer width.

use crate::math::{ln, sqrt};

const MULT: u64 = 6_364_136_223_846_793_005;

#[derive(Debug, Clone)]
pub struct Pcg32 {
    state: u64,
    inc: u64,
}

impl Pcg32 {
    /// Seeds the generator (stream constant fixed, as in PCG's reference `pcg32_srandom`).
    pub fn new(seed: u64) -> Self {
        let mut rng = Pcg32 {
            state: 0,
            inc: (0xDA3E_39CB_94B9_5BDB << 1) | 1,
        };
        rng.next_u32();
        rng.state = rng.state.wrapping_add(seed);
        rng.next_u32();
        rng
    }

    /// The full generator state, for checkpoints: `(state, increment)`.
    pub fn to_state(&self) -> (u64, u64) {
        (self.state, self.inc)
    }

    /// Restores a generator saved with [`to_state`](Self::to_state) (the increment is forced odd).
    pub fn from_state(state: u64, inc: u64) -> Self {
        Pcg32 {
            state,
            inc: inc | 1,
        }
    }

    pub fn next_u32(&mut self) -> u32 {
        let old = self.state;
        self.state = old.wrapping_mul(MULT).wrapping_add(self.inc);
        let xorshifted = (((old >> 18) ^ old) >> 27) as u32;
        let rot = (old >> 59) as u32;
        xorshifted.rotate_right(rot)
    }

    /// Uniform in (0, 1): never 0, so its log is finite.
    pub fn uniform(&mut self) -> f32 {
        ((self.next_u32() >> 8) as f32 + 0.5) * (1.0 / 16_777_216.0)
    }

    /// Standard normal (Box-Muller; one of the pair is kept for the next call).
    pub fn normal(&mut self, spare: &mut Option<f32>) -> f32 {
        if let Some(v) = spare.take() {
            return v;
        }
        let u1 = self.uniform();
        let u2 = self.uniform();
        let r = sqrt(-2.0 * ln(u1));
        let theta = 2.0 * core::f32::consts::PI * u2;
        *spare = Some(r * libm::sinf(theta));
        r * libm::cosf(theta)
    }

    /// Gamma(shape, 1) by Marsaglia and Tsang; bounded retries keep it allocation- and
    /// panic-free (after 64 rejections, which practically never happens, the mean is used).
    pub fn gamma(&mut self, shape: f32, spare: &mut Option<f32>) -> f32 {
        if shape < 1.0 {
            let g = self.gamma(shape + 1.0, spare);
            return g * libm::powf(self.uniform(), 1.0 / shape);
        }
        let d = shape - 1.0 / 3.0;
        let c = 1.0 / sqrt(9.0 * d);
        for _ in 0..64 {
            let x = self.normal(spare);
            let t = 1.0 + c * x;
            if t <= 0.0 {
                continue;
            }
            let v = t * t * t;
            let u = self.uniform();
            if ln(u) < 0.5 * x * x + d - d * v + d * ln(v) {
                return d * v;
            }
        }
        shape
    }
}

/// Draws one latent frame: `N(0, T^2)` or, for Student-t, `T n / sqrt(chi2_df / df)` with one
/// chi-square draw shared by all channels (as the reference does).
pub fn sample_latent(rng: &mut Pcg32, student_df: Option<f32>, temperature: f32, z: &mut [f32]) {
    let mut spare = None;
    let scale = match student_df {
        Some(df) => {
            let chi2 = 2.0 * rng.gamma(df / 2.0, &mut spare);
            temperature / sqrt(chi2 / df).max(f32::MIN_POSITIVE)
        }
        None => temperature,
    };
    for v in z.iter_mut() {
        *v = scale * rng.normal(&mut spare);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pcg32_matches_reference_sequence() {
        // pcg32_srandom(42, 54) from the PCG reference: first outputs 0xa15c02b7 0x7b47f409.
        let mut rng = Pcg32 {
            state: 0,
            inc: (54u64 << 1) | 1,
        };
        rng.next_u32();
        rng.state = rng.state.wrapping_add(42);
        rng.next_u32();
        assert_eq!(rng.next_u32(), 0xa15c_02b7);
        assert_eq!(rng.next_u32(), 0x7b47_f409);
    }

    #[test]
    // Statistics over 220,000 draws: hours under miri, and plain arithmetic.
    #[cfg_attr(miri, ignore)]
    fn normal_and_gamma_moments() {
        let mut rng = Pcg32::new(7);
        let mut spare = None;
        let n = 200_000;
        let (mut s, mut s2) = (0f64, 0f64);
        for _ in 0..n {
            let v = rng.normal(&mut spare) as f64;
            s += v;
            s2 += v * v;
        }
        let mean = s / n as f64;
        let var = s2 / n as f64 - mean * mean;
        assert!(
            mean.abs() < 0.01 && (var - 1.0).abs() < 0.01,
            "mean {mean} var {var}"
        );
        let mut g = 0f64;
        for _ in 0..20_000 {
            g += rng.gamma(25.0, &mut spare) as f64;
        }
        assert!((g / 20_000.0 - 25.0).abs() < 0.2);
    }
}
