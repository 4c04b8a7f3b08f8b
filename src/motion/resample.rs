//! Motion at another frame rate: every k-th frame where the ratio is an integer k (what the
//! reference does), otherwise interpolated: rotations by quaternion slerp between the two
//! nearest frames (each joint's rotation channels as one rotation, back in its own Euler
//! order, unwrapped so an angle never jumps by 360 degrees), positions linearly.

use super::bvh::Bvh;
use super::pose::decimate;
use super::rotation::{euler_to_quat, quat_to_euler};
use anyhow::{bail, Result};

/// `bvh` at `target_fps`, covering the same time span (frames at `t = i / target_fps` up to the
/// last input frame's time).
pub fn resample(bvh: &Bvh, target_fps: f64) -> Result<Bvh> {
    if !(target_fps > 0.0 && target_fps.is_finite()) {
        bail!("target frame rate must be positive, got {target_fps}");
    }
    let src = bvh.fps();
    if !(src > 0.0 && src.is_finite()) {
        bail!(
            "motion has no valid frame rate (frame time {})",
            bvh.frame_time
        );
    }
    let ratio = src / target_fps;
    if (ratio - ratio.round()).abs() <= 1e-3 * ratio.round() && ratio.round() >= 1.0 {
        return decimate(bvh, target_fps);
    }
    let frames = bvh.frames();
    if frames == 0 {
        return Ok(Bvh {
            frame_time: 1.0 / target_fps,
            ..bvh.clone()
        });
    }
    let duration = (frames - 1) as f64 / src;
    let out_frames = (duration * target_fps + 1e-9).floor() as usize + 1;
    let nc = bvh.num_channels;
    let mut motion = vec![0.0; out_frames * nc];
    for i in 0..out_frames {
        // Position in input frames, and the two frames around it.
        let pos = i as f64 / target_fps * src;
        let a = (pos.floor() as usize).min(frames - 1);
        let b = (a + 1).min(frames - 1);
        let t = pos - a as f64;
        let (ra, rb) = (bvh.frame(a), bvh.frame(b));
        let row = &mut motion[i * nc..(i + 1) * nc];
        // Linear for every channel first; rotations are then replaced by the slerp.
        for c in 0..nc {
            row[c] = ra[c] + t * (rb[c] - ra[c]);
        }
        for j in 0..bvh.joints.len() {
            let (Some(order), Some(cols)) =
                (bvh.rotation_order(j), bvh.joints[j].rotation_columns())
            else {
                continue;
            };
            let angles = |r: &[f64]| [r[cols[0]], r[cols[1]], r[cols[2]]];
            let qa = euler_to_quat(angles(ra), order);
            let mut qb = euler_to_quat(angles(rb), order);
            if qa.dot(qb) < 0.0 {
                qb = -qb; // the shorter way round
            }
            let e = quat_to_euler(qa.slerp(qb, t), order);
            for k in 0..3 {
                row[cols[k]] = e[k];
            }
        }
    }
    // Unwrap each rotation channel against the previous output frame.
    for j in 0..bvh.joints.len() {
        let Some(cols) = bvh.joints[j].rotation_columns() else {
            continue;
        };
        for i in 1..out_frames {
            for &c in &cols {
                let prev = motion[(i - 1) * nc + c];
                let v = &mut motion[i * nc + c];
                *v += 360.0 * ((prev - *v) / 360.0).round();
            }
        }
    }
    Ok(Bvh {
        joints: bvh.joints.clone(),
        frame_time: 1.0 / target_fps,
        num_channels: nc,
        motion,
    })
}
