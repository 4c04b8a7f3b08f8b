//! Numerical motion statistics of the kind the GENEA evaluations use, on joint positions from
//! forward kinematics: mean jerk, and speed histograms compared by the Hellinger distance.

use crate::motion::bvh::Bvh;
use glam::{DQuat, DVec3};

/// World position of every joint in every frame (`[frame][joint]`, the BVH's units).
pub fn joint_positions(bvh: &Bvh) -> Vec<Vec<DVec3>> {
    (0..bvh.frames())
        .map(|f| {
            world_transforms(bvh, f)
                .into_iter()
                .map(|(p, _)| p)
                .collect()
        })
        .collect()
}

/// World position and rotation of every joint in frame `f`.
///
/// Each joint's local transform is its offset (the root's position channels replace it;
/// another joint's position channels add to it) and its rotation channels applied in the
/// listed order (intrinsic); a child's position is its parent's plus the parent's world
/// rotation applied to the child's local translation.
pub fn world_transforms(bvh: &Bvh, f: usize) -> Vec<(DVec3, DQuat)> {
    let row = bvh.frame(f);
    let mut world: Vec<(DVec3, DQuat)> = Vec::with_capacity(bvh.joints.len());
    for (j, joint) in bvh.joints.iter().enumerate() {
        let mut local = DVec3::from_array(joint.offset);
        let mut rot = DQuat::IDENTITY;
        for (k, ch) in joint.channels.iter().enumerate() {
            let v = row.get(joint.channel_start + k).copied().unwrap_or(0.0);
            if ch.is_position() {
                let axis = ch.axis().index();
                local[axis] = if joint.parent.is_none() {
                    v
                } else {
                    local[axis] + v
                };
            } else {
                rot *= crate::motion::rotation::axis_quat(ch.axis(), v);
            }
        }
        world.push(match joint.parent.filter(|&p| p < j) {
            None => (local, rot),
            Some(p) => {
                let (pp, pr) = world[p];
                (pp + pr * local, pr * rot)
            }
        });
    }
    world
}

/// `positions` relative to the root joint (joint 0) of each frame.
pub fn root_relative(positions: &[Vec<DVec3>]) -> Vec<Vec<DVec3>> {
    positions
        .iter()
        .map(|frame| {
            let root = frame.first().copied().unwrap_or(DVec3::ZERO);
            frame.iter().map(|&p| p - root).collect()
        })
        .collect()
}

/// Mean over frames and joints of the length of the third difference of the positions, times
/// fps^3 (units per s^3); 0 for fewer than 4 frames.
pub fn mean_jerk(positions: &[Vec<DVec3>], fps: f64) -> f64 {
    crate::motion::genea::mean_difference(positions, 3, fps)
}

/// Normalised histogram of joint speeds (length of the first difference times fps) over all
/// frames and joints, in bins of `width` from 0 to `top`; faster speeds count in the last bin.
pub fn speed_histogram(positions: &[Vec<DVec3>], fps: f64, width: f64, top: f64) -> Vec<f64> {
    let bins = ((top / width).ceil() as usize).max(1);
    let mut h = vec![0.0; bins];
    for w in positions.windows(2) {
        for (a, b) in w[0].iter().zip(&w[1]) {
            let speed = (*b - *a).length() * fps;
            let bin = ((speed / width) as usize).min(bins - 1);
            h[bin] += 1.0;
        }
    }
    let total: f64 = h.iter().sum();
    if total > 0.0 {
        h.iter_mut().for_each(|v| *v /= total);
    }
    h
}

/// Hellinger distance of two normalised histograms: sqrt(1 - sum sqrt(p q)), in [0, 1].
pub fn hellinger(p: &[f64], q: &[f64]) -> f64 {
    let bc: f64 = p.iter().zip(q).map(|(a, b)| (a * b).sqrt()).sum();
    (1.0 - bc).max(0.0).sqrt()
}

/// The speed-histogram settings of the issues' figures: 1 cm/s bins up to 50 cm/s.
pub const SPEED_BIN_CM_S: f64 = 1.0;
pub const SPEED_TOP_CM_S: f64 = 50.0;

/// Beats are scored against onsets with this spread (s).
pub const BEAT_SIGMA_S: f64 = 0.3;

/// The statistics of one motion.
#[derive(Debug, Clone, PartialEq)]
pub struct MotionFigures {
    /// Mean jerk of the world positions.
    pub jerk: f64,
    /// Root-relative speed histogram (1 cm/s bins to 50 cm/s).
    pub speeds: Vec<f64>,
    /// Motion beats of the hands (joints named `*Hand`), seconds.
    pub beats_s: Vec<f64>,
    /// Jerk and speeds over the chosen subset of joints only, where the motion has them all.
    pub subset: Option<JointFigures>,
}

/// Jerk and root-relative speed histogram over some of a motion's joints.
#[derive(Debug, Clone, PartialEq)]
pub struct JointFigures {
    pub jerk: f64,
    pub speeds: Vec<f64>,
}

/// Jerk, speed histogram and hand beats of `bvh`, over every joint; and jerk and speeds over
/// the joints named in `subset` (for a model: the joints it drives, so that joints it holds
/// still do not hide how it moves the others), `None` if a name is missing.
pub fn motion_figures(bvh: &Bvh, subset: &[&str]) -> MotionFigures {
    let fps = bvh.fps();
    let pos = joint_positions(bvh);
    let rel = root_relative(&pos);
    let hands: Vec<usize> = (0..bvh.joints.len())
        .filter(|&j| bvh.joints[j].name.ends_with("Hand"))
        .collect();
    let subset = subset
        .iter()
        .map(|n| bvh.joint_index(n))
        .collect::<Option<Vec<usize>>>()
        .filter(|s| !s.is_empty())
        .map(|s| JointFigures {
            jerk: mean_jerk(&select_joints(&pos, &s), fps),
            speeds: speed_histogram(
                &select_joints(&rel, &s),
                fps,
                SPEED_BIN_CM_S,
                SPEED_TOP_CM_S,
            ),
        });
    MotionFigures {
        jerk: mean_jerk(&pos, fps),
        speeds: speed_histogram(&rel, fps, SPEED_BIN_CM_S, SPEED_TOP_CM_S),
        beats_s: motion_beats(&rel, &hands)
            .into_iter()
            .map(|f| f as f64 / fps)
            .collect(),
        subset,
    }
}

/// The positions of `joints` only, in that order (`[frame][k]`).
fn select_joints(positions: &[Vec<DVec3>], joints: &[usize]) -> Vec<Vec<DVec3>> {
    positions
        .iter()
        .map(|frame| {
            joints
                .iter()
                .filter_map(|&j| frame.get(j).copied())
                .collect()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jerk_of_a_cubic_and_the_hellinger_bounds() {
        // x = t^3 has third derivative 6 everywhere; its third difference is exactly 6 dt^3.
        let fps = 20.0;
        let pos: Vec<Vec<DVec3>> = (0..10)
            .map(|f| {
                let t = f as f64 / fps;
                vec![DVec3::new(t * t * t, 0.0, 0.0)]
            })
            .collect();
        assert!((mean_jerk(&pos, fps) - 6.0).abs() < 1e-9);
        let p = [0.5, 0.5, 0.0];
        let q = [0.0, 0.0, 1.0];
        assert!(hellinger(&p, &p) < 1e-9);
        assert!((hellinger(&p, &q) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn subset_figures_cover_only_the_named_joints() {
        // Four joints; only Hand moves (Arm swings it), so over Hand alone the jerk is 4x the
        // all-joint mean and the speeds have no still joints.
        let mut text = String::from(
            "HIERARCHY\nROOT Hips\n{\nOFFSET 0 0 0\nCHANNELS 3 Xposition Yposition Zposition\n\
             JOINT Arm\n{\nOFFSET 0 10 0\nCHANNELS 1 Zrotation\nJOINT Hand\n{\nOFFSET 10 0 0\n\
             CHANNELS 1 Zrotation\nEnd Site\n{\nOFFSET 1 0 0\n}\n}\n}\n\
             JOINT Leg\n{\nOFFSET 0 -10 0\nCHANNELS 1 Zrotation\nEnd Site\n{\nOFFSET 0 -1 0\n}\n}\n}\n\
             MOTION\nFrames: 12\nFrame Time: 0.05\n",
        );
        for f in 0..12 {
            let swing = 20.0 * (f as f64 * 0.7).sin();
            text.push_str(&format!("0 0 0 {swing} 0 0\n"));
        }
        let bvh = Bvh::parse(&text).unwrap();
        let fig = motion_figures(&bvh, &["Hand"]);
        let sub = fig.subset.expect("Hand is in the motion");
        assert!(fig.jerk > 0.0);
        assert!((sub.jerk - 4.0 * fig.jerk).abs() < 1e-9 * sub.jerk);
        assert_eq!(sub.speeds[0], 0.0, "no still joint in the subset");
        assert!(fig.speeds[0] >= 0.75, "three of four joints are still");
        assert!(motion_figures(&bvh, &["Hand", "Nope"]).subset.is_none());
    }

    #[test]
    fn constant_speed_falls_in_one_bin() {
        let fps = 10.0;
        // 2.5 units per frame at 10 fps: 25 units/s, bin 25 of 1-wide bins.
        let pos: Vec<Vec<DVec3>> = (0..5)
            .map(|f| vec![DVec3::ZERO, DVec3::new(2.5 * f as f64, 0.0, 0.0)])
            .collect();
        let h = speed_histogram(&root_relative(&pos), fps, 1.0, 50.0);
        assert_eq!(h.len(), 50);
        // The root is still (speed 0), the other joint moves at 25 units/s.
        assert!((h[0] - 0.5).abs() < 1e-12 && (h[25] - 0.5).abs() < 1e-12);
    }
}

/// Motion beats: the frames where the summed speed of the joints `hands` (indices into each
/// frame of `positions`) has a strict local minimum, the moments a stroke stops or turns.
pub fn motion_beats(positions: &[Vec<DVec3>], hands: &[usize]) -> Vec<usize> {
    let speed: Vec<f64> = positions
        .windows(2)
        .map(|w| {
            hands
                .iter()
                .filter_map(|&j| Some((*w[1].get(j)? - *w[0].get(j)?).length()))
                .sum()
        })
        .collect();
    (1..speed.len().saturating_sub(1))
        // speed[t] is the motion from frame t to frame t + 1; the beat is frame t.
        .filter(|&t| speed[t] < speed[t - 1] && speed[t] < speed[t + 1])
        .collect()
}

/// Beat alignment: the mean over motion beats of exp(-d^2 / (2 sigma^2)), with d the time (s)
/// from the beat to the nearest audio onset; 0 without beats or onsets. 1 means every beat
/// sits on an onset.
pub fn beat_alignment(beats_s: &[f64], onsets_s: &[f64], sigma_s: f64) -> f64 {
    mean_nearest_gaussian(beats_s, onsets_s, sigma_s)
}

/// The mean over `from` of `exp(-d^2 / (2 sigma^2))`, `d` the distance to the nearest value
/// of `to`; 0 when either is empty. Beat alignment (over motion beats) and the GENEA beat
/// consistency (over audio onsets) are this with the roles swapped.
pub fn mean_nearest_gaussian(from: &[f64], to: &[f64], sigma: f64) -> f64 {
    if from.is_empty() || to.is_empty() {
        return 0.0;
    }
    let score: f64 = from
        .iter()
        .map(|&a| {
            let d = to
                .iter()
                .map(|&b| (a - b).abs())
                .fold(f64::INFINITY, f64::min);
            (-d * d / (2.0 * sigma * sigma)).exp()
        })
        .sum();
    score / from.len() as f64
}

#[cfg(test)]
mod beat_tests {
    use super::*;

    #[test]
    fn beats_are_speed_minima_and_alignment_is_a_gaussian_of_the_distance() {
        // One joint whose step from frame f to f + 1 is |sin((f + 1) pi / 10)|: zero (the
        // minima) for the steps starting at frames 9, 19 and 29.
        let pos: Vec<Vec<DVec3>> = (0..41)
            .scan(0.0, |x, f| {
                *x += (f as f64 * std::f64::consts::PI / 10.0).sin().abs();
                Some(vec![DVec3::new(*x, 0.0, 0.0)])
            })
            .collect();
        let beats = motion_beats(&pos, &[0]);
        assert_eq!(beats, vec![9, 19, 29]);
        assert!((beat_alignment(&[1.0], &[1.0, 5.0], 0.3) - 1.0).abs() < 1e-12);
        let off = beat_alignment(&[1.0], &[1.3], 0.3);
        assert!((off - (-0.5f64).exp()).abs() < 1e-12);
        assert_eq!(beat_alignment(&[], &[1.0], 0.3), 0.0);
    }
}
