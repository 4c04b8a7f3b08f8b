//! Gesture-style features, StyleGestures' style controls (the paper's MG-H, MG-V, MG-R):
//! from forward kinematics of the hands in hip-centric motion (root position and rotation
//! zeroed, Y up) at the model's frame rate, each smoothed by a centred moving mean over 4 s.
//! The value is appended to every control frame after the mel bands; at synthesis the user
//! sets it (for example to a quantile of the training values) to steer the motion.

use anyhow::{anyhow, Result};
use glam::DVec3;
use serde::{Deserialize, Serialize};

use super::bvh::Bvh;
use super::stats::joint_positions;

/// Which style feature.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Style {
    /// MG-H: the right hand's height (its mirrored copy: the left hand's).
    Height,
    /// MG-V: each hand's per-frame displacement, summed over both hands.
    Velocity,
    /// MG-R: each hand's horizontal distance from the hips' vertical axis, summed.
    Radius,
}

impl Style {
    pub fn name(self) -> &'static str {
        match self {
            Style::Height => "height",
            Style::Velocity => "velocity",
            Style::Radius => "radius",
        }
    }

    /// The style a blob's kind names (`None` for an imported model's unknown one).
    pub fn from_kind(kind: stylegestures_weights::StyleKind) -> Option<Style> {
        match kind {
            stylegestures_weights::StyleKind::Height => Some(Style::Height),
            stylegestures_weights::StyleKind::Velocity => Some(Style::Velocity),
            stylegestures_weights::StyleKind::Radius => Some(Style::Radius),
            stylegestures_weights::StyleKind::Unknown => None,
        }
    }

    /// The blob's name for it.
    pub fn kind(self) -> stylegestures_weights::StyleKind {
        match self {
            Style::Height => stylegestures_weights::StyleKind::Height,
            Style::Velocity => stylegestures_weights::StyleKind::Velocity,
            Style::Radius => stylegestures_weights::StyleKind::Radius,
        }
    }
}

/// Frames of the centred moving mean: 4 s at 20 fps, plus the centre frame.
pub const SMOOTHING_FRAMES: usize = 81;

/// The style feature of every frame of `bvh` (hip-centric, at the model's rate), in its units
/// (BVH units, or BVH units per frame for velocity).
pub fn style_feature(bvh: &Bvh, style: Style) -> Result<Vec<f64>> {
    let hand = |name: &str| {
        bvh.joint_index(name)
            .ok_or_else(|| anyhow!("the {} style needs a joint named {name}", style.name()))
    };
    let (right, left) = (hand("RightHand")?, hand("LeftHand")?);
    let positions = joint_positions(bvh);
    let track = |j: usize| -> Vec<DVec3> { positions.iter().map(|f| f[j]).collect() };
    let (r, l) = (track(right), track(left));
    Ok(match style {
        Style::Height => smooth(&r.iter().map(|p| p.y).collect::<Vec<_>>(), SMOOTHING_FRAMES),
        Style::Velocity => {
            let speed = |t: &[DVec3]| -> Vec<f64> {
                (0..t.len())
                    .map(|i| {
                        if i == 0 {
                            f64::NAN
                        } else {
                            (t[i] - t[i - 1]).length()
                        }
                    })
                    .collect()
            };
            add(
                &smooth(&speed(&r), SMOOTHING_FRAMES),
                &smooth(&speed(&l), SMOOTHING_FRAMES),
            )
        }
        Style::Radius => {
            let radius = |t: &[DVec3]| -> Vec<f64> { t.iter().map(|p| p.x.hypot(p.z)).collect() };
            add(
                &smooth(&radius(&r), SMOOTHING_FRAMES),
                &smooth(&radius(&l), SMOOTHING_FRAMES),
            )
        }
    })
}

fn add(a: &[f64], b: &[f64]) -> Vec<f64> {
    a.iter().zip(b).map(|(x, y)| x + y).collect()
}

/// Centred moving mean over `width` frames (odd), ignoring NaNs and shrinking at the edges
/// (a frame with no finite value in reach stays NaN).
pub fn smooth(x: &[f64], width: usize) -> Vec<f64> {
    let half = width / 2;
    // Prefix sums of the finite values and of their count.
    let mut sum = vec![0.0; x.len() + 1];
    let mut count = vec![0usize; x.len() + 1];
    for (i, &v) in x.iter().enumerate() {
        let ok = v.is_finite();
        sum[i + 1] = sum[i] + if ok { v } else { 0.0 };
        count[i + 1] = count[i] + usize::from(ok);
    }
    (0..x.len())
        .map(|i| {
            let (lo, hi) = (i.saturating_sub(half), (i + half + 1).min(x.len()));
            let n = count[hi] - count[lo];
            if n == 0 {
                f64::NAN
            } else {
                (sum[hi] - sum[lo]) / n as f64
            }
        })
        .collect()
}

/// The values' quantiles at 0%, 5%, ..., 100% (linear between order statistics, as numpy's
/// default), ignoring NaNs; `None` without a finite value.
pub fn quantiles(
    values: impl Iterator<Item = f64>,
) -> Option<[f32; stylegestures_weights::STYLE_QUANTILES]> {
    let mut v: Vec<f64> = values.filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let last = (stylegestures_weights::STYLE_QUANTILES - 1) as f64;
    Some(std::array::from_fn(|k| {
        let pos = k as f64 / last * (v.len() - 1) as f64;
        let (i, frac) = (pos.floor() as usize, pos.fract());
        let hi = v[(i + 1).min(v.len() - 1)];
        (v[i] + (hi - v[i]) * frac) as f32
    }))
}
