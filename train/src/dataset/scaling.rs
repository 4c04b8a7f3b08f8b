//! Per-feature standardisation, fitted on the training sequences.

use serde::{Deserialize, Serialize};

/// Standard deviations below this count as "constant feature": the scale is set to 1 instead.
pub const STD_FLOOR: f64 = 1e-8;

/// Per-feature standardisation: `standardised = (raw - mean) / std`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Scalers {
    pub pose_mean: Vec<f32>,
    pub pose_std: Vec<f32>,
    pub control_mean: Vec<f32>,
    pub control_std: Vec<f32>,
}

/// Mean and std (population, as sklearn's StandardScaler) of the columns of the matrices;
/// std below [`STD_FLOOR`] becomes 1 and the column is listed.
pub(super) fn fit<'a>(
    mats: impl Iterator<Item = &'a [f32]>,
    dim: usize,
) -> (Vec<f32>, Vec<f32>, Vec<usize>) {
    let mut n = 0usize;
    let mut sum = vec![0f64; dim];
    let mats: Vec<&[f32]> = mats.collect();
    for m in &mats {
        for row in m.chunks_exact(dim.max(1)) {
            n += 1;
            for (s, &v) in sum.iter_mut().zip(row) {
                *s += v as f64;
            }
        }
    }
    let nf = n.max(1) as f64;
    let mean: Vec<f64> = sum.iter().map(|s| s / nf).collect();
    let mut ss = vec![0f64; dim];
    for m in &mats {
        for row in m.chunks_exact(dim.max(1)) {
            for ((s, &v), &mu) in ss.iter_mut().zip(row).zip(&mean) {
                let e = v as f64 - mu;
                *s += e * e;
            }
        }
    }
    let mut constant = Vec::new();
    let std: Vec<f32> = ss
        .iter()
        .enumerate()
        .map(|(k, s)| {
            let sd = (s / nf).sqrt();
            if sd < STD_FLOOR || !sd.is_finite() {
                constant.push(k);
                1.0
            } else {
                sd as f32
            }
        })
        .collect();
    (mean.iter().map(|&m| m as f32).collect(), std, constant)
}

pub(super) fn standardise(m: &mut [f32], mean: &[f32], std: &[f32]) {
    let dim = mean.len().max(1);
    for row in m.chunks_exact_mut(dim) {
        for ((v, &mu), &sd) in row.iter_mut().zip(mean).zip(std) {
            *v = ((*v as f64 - mu as f64) / sd as f64) as f32;
        }
    }
}
