//! Full-body motion: the root's travel over the floor as per-frame deltas, and back.
//!
//! The coding is the reference StyleGestures full-body pipeline's (pymo's `RootTransformer`
//! with `pos_rot_deltas`; facts, not code): the root's floor-plane position (Y dropped) is
//! smoothed with a Gaussian of [`POSITION_SMOOTHING`] frames, its facing direction (the
//! rotated +Z, projected on the floor) with one of [`ROTATION_SMOOTHING`] frames; that
//! smoothed heading defines a frame that turns only about +Y. A pose then holds
//! * the root's rotation relative to the heading (as any joint, an exponential map),
//! * the root's position relative to the smoothed trajectory, in the heading frame
//!   ([`RootTrack::offset`]),
//! * the trajectory's step since the previous frame in the heading frame (x, z), and the
//!   heading's turn since the previous frame about +Y in radians ([`RootTrack::velocity`]).
//!
//! [`RootIntegrator`] turns the deltas back into world position and heading, starting at the
//! origin facing +Z, so synthesis can shift and step. Round trip: the original motion up to
//! the rigid floor motion that puts its first trajectory point at the origin facing +Z.

use crate::motion::bvh::{Bvh, Channel};
use crate::motion::rotation::{euler_to_quat, quat_to_euler, Axis};
use anyhow::{bail, Result};
use glam::{DQuat, DVec3};
use serde::{Deserialize, Serialize};

/// Gaussian sigma, in frames, of the trajectory smoothing (the reference's gesture setting).
pub const POSITION_SMOOTHING: f64 = 5.0;
/// Gaussian sigma, in frames, of the heading smoothing (the reference's gesture setting).
pub const ROTATION_SMOOTHING: f64 = 10.0;

/// Which part of the body the pose features cover.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Body {
    /// The 15 upper-body joints, hip-centric (the GENEA 2020 entry).
    #[default]
    Upper,
    /// Spine, neck, head, arms and legs plus the root's travel (the reference's
    /// `fullbody=True`): the character can shift its weight and step.
    Full,
}

impl Body {
    pub fn name(self) -> &'static str {
        match self {
            Body::Upper => "upper",
            Body::Full => "full",
        }
    }
}

/// The root's per-frame offset and travel (see the module docs), one entry per frame.
#[derive(Clone, Debug, PartialEq)]
pub struct RootTrack {
    /// Root position minus the smoothed trajectory, in the heading frame (x, y, z).
    pub offset: Vec<[f64; 3]>,
    /// Trajectory step in the heading frame (x, z) and heading turn (radians about +Y), since
    /// the previous frame; frame 0 has frame 1's world step and turn (as the reference).
    pub velocity: Vec<[f64; 3]>,
}

/// Names of the six root features that follow the joints' exponential maps.
pub fn root_feature_names(root: &str) -> [String; 6] {
    ["px", "py", "pz", "dx", "dz", "dyaw"].map(|s| format!("{root}.{s}"))
}

/// Where the root's travel is read and written in a frame: its position columns (x, y, z)
/// and rotation columns with their order.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RootChannels {
    pub position: [usize; 3],
    pub rotation: [usize; 3],
    pub order: [Axis; 3],
    /// The skeleton's channels per frame.
    pub channels: usize,
}

impl RootChannels {
    /// `bvh`'s root channels: three positions and three rotations (a clear error otherwise).
    pub fn of(bvh: &Bvh) -> Result<RootChannels> {
        let Some(root) = bvh.joints.first() else {
            bail!("the skeleton has no joints");
        };
        let pos = [Channel::Xposition, Channel::Yposition, Channel::Zposition]
            .map(|c| root.channel_index(c));
        let (Some(rot), Some(order)) = (root.rotation_columns(), root.rotation_order()) else {
            bail!(
                "full-body motion needs a root ('{}') with three rotation channels",
                root.name
            );
        };
        match pos {
            [Some(x), Some(y), Some(z)]
                if [x, y, z].iter().chain(&rot).all(|&c| c < bvh.num_channels) =>
            {
                Ok(RootChannels {
                    position: [x, y, z],
                    rotation: rot,
                    order,
                    channels: bvh.num_channels,
                })
            }
            _ => bail!(
                "full-body motion needs a root ('{}') with Xposition, Yposition and Zposition channels",
                root.name
            ),
        }
    }
}

/// Gaussian smoothing with edge values repeated (as scipy's `gaussian_filter1d`, mode
/// "nearest", truncated at 4 sigma).
fn gaussian_smooth(x: &[f64], sigma: f64) -> Vec<f64> {
    if sigma <= 0.0 || x.is_empty() {
        return x.to_vec();
    }
    let radius = (4.0 * sigma + 0.5) as isize;
    let weights: Vec<f64> = (-radius..=radius)
        .map(|k| (-0.5 * (k as f64 / sigma).powi(2)).exp())
        .collect();
    let total: f64 = weights.iter().sum();
    let last = x.len() as isize - 1;
    (0..x.len() as isize)
        .map(|i| {
            let sum: f64 = (-radius..=radius)
                .zip(&weights)
                .map(|(k, w)| w * x[(i + k).clamp(0, last) as usize])
                .sum();
            sum / total
        })
        .collect()
}

fn yaw(angle_rad: f64) -> DQuat {
    DQuat::from_axis_angle(DVec3::Y, angle_rad)
}

/// The yaw (about +Y, radians) that turns +Z towards `dir` (its floor projection).
fn heading_of(dir: DVec3) -> f64 {
    dir.x.atan2(dir.z)
}

/// Wraps an angle to (-pi, pi].
fn wrap(a: f64) -> f64 {
    let r = a.rem_euclid(std::f64::consts::TAU);
    if r > std::f64::consts::PI {
        r - std::f64::consts::TAU
    } else {
        r
    }
}

/// Splits the root's motion off `bvh`: returns the [`RootTrack`] and rewrites the root's
/// channels in place to the root relative to the heading (rotation channels: the rotation
/// relative to the heading; position channels: [`RootTrack::offset`]). Needs a root with
/// three position and three rotation channels.
pub fn split_root(bvh: &mut Bvh, position_sigma: f64, rotation_sigma: f64) -> Result<RootTrack> {
    let RootChannels {
        position: pos_cols,
        rotation: rot_cols,
        order,
        ..
    } = RootChannels::of(bvh)?;
    let n = bvh.frames();
    if n == 0 {
        return Ok(RootTrack {
            offset: Vec::new(),
            velocity: Vec::new(),
        });
    }
    let positions: Vec<DVec3> = (0..n)
        .map(|f| DVec3::from_array(pos_cols.map(|c| bvh.frame(f)[c])))
        .collect();
    let rotations: Vec<DQuat> = (0..n)
        .map(|f| euler_to_quat(rot_cols.map(|c| bvh.frame(f)[c]), order))
        .collect();
    let position = |f: usize| positions[f];
    let rotation = |f: usize| rotations[f];
    let smooth_axis = |values: Vec<f64>, sigma: f64| gaussian_smooth(&values, sigma);
    // Trajectory: the floor-plane position, smoothed.
    let tx = smooth_axis((0..n).map(|f| position(f).x).collect(), position_sigma);
    let tz = smooth_axis((0..n).map(|f| position(f).z).collect(), position_sigma);
    // Heading: the facing direction on the floor, smoothed, as a yaw angle.
    let facing: Vec<DVec3> = (0..n)
        .map(|f| rotation(f) * DVec3::Z * DVec3::new(1.0, 0.0, 1.0))
        .collect();
    let fx = smooth_axis(facing.iter().map(|d| d.x).collect(), rotation_sigma);
    let fz = smooth_axis(facing.iter().map(|d| d.z).collect(), rotation_sigma);
    let mut heading = Vec::with_capacity(n);
    for f in 0..n {
        let d = DVec3::new(fx[f], 0.0, fz[f]);
        if d.length() < 1e-9 {
            bail!(
                "frame {f}: the root faces straight up or down, so its heading on the floor is undefined"
            );
        }
        heading.push(heading_of(d));
    }
    let mut offset = Vec::with_capacity(n);
    let mut velocity = Vec::with_capacity(n);
    for f in 0..n {
        let inv = yaw(heading[f]).inverse();
        let traj = DVec3::new(tx[f], 0.0, tz[f]);
        offset.push((inv * (position(f) - traj)).to_array());
        let relative = inv * rotation(f);
        let row = bvh.frame_mut(f);
        for (c, v) in pos_cols.iter().zip(offset[f]) {
            row[*c] = v;
        }
        for (c, v) in rot_cols.iter().zip(quat_to_euler(relative, order)) {
            row[*c] = v;
        }
        // Frame 0 has no predecessor: as the reference, it takes frame 1's world step (and
        // turn), in its own heading frame; a one-frame motion is still.
        let (from, to) = match f {
            0 if n > 1 => (0, 1),
            0 => (0, 0),
            _ => (f - 1, f),
        };
        let step = inv * DVec3::new(tx[to] - tx[from], 0.0, tz[to] - tz[from]);
        velocity.push([step.x, step.z, wrap(heading[to] - heading[from])]);
    }
    Ok(RootTrack { offset, velocity })
}

/// Integrates [`RootTrack`] deltas back into world root position and rotation, one frame at
/// a time (so a stream of frames gives what one pass over all does). Starts at the origin
/// facing +Z; the first frame's velocity is not used (it has no predecessor).
#[derive(Clone, Debug, Default)]
pub struct RootIntegrator {
    heading: f64,
    trajectory: DVec3,
    started: bool,
}

impl RootIntegrator {
    pub fn new() -> Self {
        Self::default()
    }

    /// The next frame's world root (position, rotation) from its rotation relative to the
    /// heading, its offset and its velocity.
    pub fn next(
        &mut self,
        relative: DQuat,
        offset: [f64; 3],
        velocity: [f64; 3],
    ) -> (DVec3, DQuat) {
        if self.started {
            self.heading = wrap(self.heading + velocity[2]);
            self.trajectory += yaw(self.heading) * DVec3::new(velocity[0], 0.0, velocity[1]);
        }
        self.started = true;
        let h = yaw(self.heading);
        (
            self.trajectory + h * DVec3::from_array(offset),
            h * relative,
        )
    }

    /// Writes the next frame's world root into `row` (a frame of the skeleton whose root
    /// channels are `root`), whose root rotation channels hold the rotation relative to the
    /// heading (as [`split_root`] leaves them), from the frame's offset and velocity.
    pub fn apply(
        &mut self,
        root: &RootChannels,
        row: &mut [f64],
        offset: [f64; 3],
        velocity: [f64; 3],
    ) -> Result<()> {
        let (pos_cols, rot_cols, order) = (root.position, root.rotation, root.order);
        if row.len() != root.channels {
            bail!(
                "a frame has {} values, the skeleton {} channels",
                row.len(),
                root.channels
            );
        }
        let relative = euler_to_quat(rot_cols.map(|c| row[c]), order);
        let (position, rotation) = self.next(relative, offset, velocity);
        for (c, v) in pos_cols.iter().zip(position.to_array()) {
            row[*c] = v;
        }
        for (c, v) in rot_cols.iter().zip(quat_to_euler(rotation, order)) {
            row[*c] = v;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::motion::rotation::axis_quat;

    fn asset() -> Bvh {
        let p = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/genea_upper_body.bvh");
        Bvh::from_file(p).expect("asset")
    }

    /// A walk along a curve with a turning, swaying root: `n` frames.
    fn walking(n: usize) -> Bvh {
        let mut b = asset();
        let RootChannels {
            position: pos,
            rotation: rot,
            order,
            ..
        } = RootChannels::of(&b).expect("root");
        let first = b.frame(0).to_vec();
        b.motion = Vec::new();
        for f in 0..n {
            let t = f as f64 / 20.0;
            let mut row = first.clone();
            let yaw_deg = 30.0 + 40.0 * (0.3 * t).sin() + 3.0 * (2.1 * t).sin();
            let q = axis_quat(Axis::Y, yaw_deg) * axis_quat(Axis::X, 4.0 * (1.3 * t).sin());
            for (c, v) in rot.iter().zip(quat_to_euler(q, order)) {
                row[*c] = v;
            }
            row[pos[0]] = 12.0 + 25.0 * t + 2.0 * (3.0 * t).sin();
            row[pos[1]] = 93.0 + 0.5 * (4.0 * t).sin();
            row[pos[2]] = -7.0 + 40.0 * (0.2 * t).sin();
            b.motion.extend_from_slice(&row);
        }
        b
    }

    #[test]
    fn smoothing_keeps_constants_and_lines() {
        // A line is kept inside (the kernel is symmetric); a constant everywhere.
        let line: Vec<f64> = (0..100).map(|i| 2.0 * i as f64 - 5.0).collect();
        let s = gaussian_smooth(&line, 5.0);
        for i in 21..79 {
            assert!(
                (s[i] - line[i]).abs() < 1e-9,
                "{i}: {} vs {}",
                s[i],
                line[i]
            );
        }
        assert!(gaussian_smooth(&[3.0; 7], 10.0)
            .iter()
            .all(|v| (v - 3.0).abs() < 1e-12));
    }

    /// Splitting and integrating gives back the motion, moved rigidly so that the first
    /// trajectory point is at the origin facing +Z (1e-9: the rounding of ~200 frames of sums).
    #[test]
    fn split_and_integrate_round_trip() {
        let original = walking(200);
        let mut relative = original.clone();
        let track =
            split_root(&mut relative, POSITION_SMOOTHING, ROTATION_SMOOTHING).expect("split");
        assert_eq!(track.offset.len(), 200);
        let channels = RootChannels::of(&original).expect("root");
        let (pos, rot, order) = (channels.position, channels.rotation, channels.order);
        // The rigid motion: from the first frame's trajectory point and heading.
        let mut again = relative.clone();
        let mut first_world: Option<(DVec3, DQuat)> = None;
        let mut integ = RootIntegrator::new();
        for f in 0..again.frames() {
            let mut row = again.frame(f).to_vec();
            integ
                .apply(&channels, &mut row, track.offset[f], track.velocity[f])
                .expect("apply");
            again.frame_mut(f).copy_from_slice(&row);
            let p_orig = DVec3::from_array(pos.map(|c| original.frame(f)[c]));
            let q_orig = euler_to_quat(rot.map(|c| original.frame(f)[c]), order);
            let p_new = DVec3::from_array(pos.map(|c| row[c]));
            let q_new = euler_to_quat(rot.map(|c| row[c]), order);
            // World = R0^-1 (orig - t0), found from frame 0 of both.
            let (t0, r0) = *first_world.get_or_insert_with(|| {
                let r0 = q_orig * q_new.inverse();
                (p_orig - r0 * p_new, r0)
            });
            let expect_p = r0.inverse() * (p_orig - t0);
            assert!(
                (expect_p - p_new).length() < 1e-9,
                "frame {f}: {expect_p} vs {p_new}"
            );
            let d = (r0.inverse() * q_orig).dot(q_new).abs();
            assert!(d > 1.0 - 1e-12, "frame {f}: rotation differs ({d})");
        }
        // The rigid motion is a pure yaw with no vertical move (the heading turns about +Y).
        let (t0, r0) = first_world.expect("frames");
        assert!(t0.y.abs() < 1e-9);
        assert!((r0 * DVec3::Y - DVec3::Y).length() < 1e-9);
        // The deltas are small per frame: 25 cm/s forward is 1.25 cm at 20 fps.
        assert!(track
            .velocity
            .iter()
            .all(|v| v[0].hypot(v[1]) < 3.0 && v[2].abs() < 0.1));
    }

    /// Closed form, against the reference's conventions: a root facing +X (yaw +90 deg about
    /// +Y) that walks forward (+X) 2 units a frame has heading pi/2, a rotation relative to
    /// the heading of identity and a step straight ahead in the heading frame (dz = 2,
    /// dx = 0); turning 1 deg a frame about +Y gives dyaw = +1 deg.
    #[test]
    fn heading_offset_and_velocity_have_the_reference_conventions() {
        let mut b = asset();
        let RootChannels {
            position: pos,
            rotation: rot,
            order,
            ..
        } = RootChannels::of(&b).expect("root");
        let first = b.frame(0).to_vec();
        b.motion = Vec::new();
        for f in 0..120 {
            let mut row = first.clone();
            for (c, v) in rot
                .iter()
                .zip(quat_to_euler(axis_quat(Axis::Y, 90.0), order))
            {
                row[*c] = v;
            }
            row[pos[0]] = 2.0 * f as f64;
            row[pos[1]] = 93.0;
            row[pos[2]] = 5.0;
            b.motion.extend_from_slice(&row);
        }
        let mut turning = b.clone();
        let track = split_root(&mut b, POSITION_SMOOTHING, ROTATION_SMOOTHING).expect("split");
        for f in 0..120 {
            let [dx, dz, dyaw] = track.velocity[f];
            // The smoothing keeps a line inside; its edges repeat the end values.
            if (21..99).contains(&f) {
                assert!(
                    dx.abs() < 1e-9 && (dz - 2.0).abs() < 1e-9,
                    "frame {f}: {dx} {dz}"
                );
            }
            assert!(dyaw.abs() < 1e-12, "frame {f}: {dyaw}");
            let q = euler_to_quat(rot.map(|c| b.frame(f)[c]), order);
            assert!(q.dot(DQuat::IDENTITY).abs() > 1.0 - 1e-12, "frame {f}: {q}");
            // The offset keeps the height; the trajectory takes x and z.
            assert!((track.offset[f][1] - 93.0).abs() < 1e-9);
        }
        // Turning by +1 deg a frame about +Y gives dyaw = +1 deg (away from the edges, where
        // the heading's smoothing window is whole).
        for f in 0..120 {
            let q = axis_quat(Axis::Y, 90.0 + f as f64);
            let row = turning.frame_mut(f);
            for (c, v) in rot.iter().zip(quat_to_euler(q, order)) {
                row[*c] = v;
            }
        }
        let track =
            split_root(&mut turning, POSITION_SMOOTHING, ROTATION_SMOOTHING).expect("split");
        let dyaw = track.velocity[60][2];
        assert!((dyaw - 1f64.to_radians()).abs() < 1e-6, "{dyaw}");
    }

    #[test]
    fn a_root_without_positions_is_a_clear_error() {
        let mut b = asset();
        b.joints[0].channels.retain(|c| c.is_rotation());
        let err = split_root(&mut b, 5.0, 10.0).unwrap_err().to_string();
        assert!(err.contains("Xposition"), "{err}");
    }
}
