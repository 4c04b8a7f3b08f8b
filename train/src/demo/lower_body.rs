//! Lower-body motion for `make-demo-data --body full`: the speaker shifts its weight from foot
//! to foot and now and then takes a small step, with the feet planted on the floor.
//!
//! The upper-body generator ([`super::gesture`]) leaves the legs at rest and sways the hips a
//! little sideways and in yaw, so its feet slide with the hips. This pass runs after
//! [`super::gesture::generate`] and before the capture noise, and rewrites, in every frame, the
//! root's position and rotation and the rotations of the six leg joints; nothing above the hips
//! changes. Its random draws come from their own stream ([`plan`]).
//!
//! The model (world frame of the BVH: Y up, the speaker starts at the origin facing +Z; the
//! floor is y = 0, where the toe end sites rest):
//! - **Trajectory**: the point between the feet, (x, z) on the floor, and the heading psi (about
//!   +Y) start at the origin and 0. Steps start 6-15 s apart (the first 2-9 s in), then are
//!   moved by up to 2.5 s (never earlier than 6 s after the last) to the nearest phrase start
//!   (0.3 s before it) or pause (0.2 s after a phrase ends). A step lasts 0.8-1.2 s, moves the
//!   body 10-30 cm (50% sideways, 35% forward or back, each +-20 deg; 15% any direction, all in
//!   the heading frame) and turns it by up to +-20 deg. Beyond 40 cm from the origin a step goes
//!   the way (sideways, forward or back) that points most towards it, so the speaker stays
//!   within 70 cm of the origin; a turn that would take the heading past +-30 deg turns the
//!   other way, so the speaker keeps roughly facing +Z.
//! - **A step**: the trajectory and heading ease (half cosine) from the old pose to the new one
//!   over the step. The leading foot (on the side of a sideways step, else on the side of a
//!   turn of over 5 deg, else either) swings in the first 45% of the step, the other in the
//!   last 45%: each lifts 4-6 cm (a sine) while it moves (half cosine) to its new spot and turns
//!   to the new heading. The trajectory is half way when the leading foot lands.
//! - **Weight shift**: the hips move sideways (in the heading frame) over the feet by the mean
//!   of two sines with periods 3-10 s, peak 2-5 cm, and dip by 0.2-0.5 cm times the squared
//!   relative shift (lowest when furthest over one foot). They stand 1.5-2.5 cm below the
//!   skeleton's neutral height, so the knees are slightly bent and the legs have slack; where a
//!   foot would still be out of reach (reach is kept to 99.2% of the leg's length, so a knee
//!   never locks straight), the hips are lowered further by a smooth cover of the shortfall
//!   ([`cover`], 0.3 s half width).
//! - **Root**: rotation = yaw(psi) * the generated hips rotation (its yaw sway is kept);
//!   position = trajectory + yaw(psi) * the weight shift, at the hips' height (the generated
//!   sideways hips sway is replaced).
//! - **Legs**: each foot has a planted world ankle position (at the rest ankle height, so the
//!   foot is flat with the toe on the floor) and yaw, which change only while it swings. The
//!   leg is solved by two-bone IK ([`Leg::solve`]): the knee flexes about its local X axis
//!   (positive moves the shin backwards, -Z, so the knee points forward) to make the
//!   hip-to-ankle distance; the thigh takes the shortest-arc rotation from the bent leg's rest
//!   hip-to-ankle direction onto the target's (in the hips' frame); the foot is turned so that
//!   its world rotation is its yaw alone (flat on the floor).

use super::speech::{index, uniform};
use anyhow::{anyhow, bail, Result};
use glam::{DQuat, DVec3};
use std::f64::consts::PI;
use stylegestures::motion::bvh::{Bvh, Channel};
use stylegestures::motion::rotation::{axis_quat, quat_to_euler, Axis};
use stylegestures_runtime::rng::Pcg32;

/// Joint names of the legs; side 0 = right, 1 = left (as in [`super::gesture`]).
const LEG_JOINTS: [[&str; 3]; 2] = [
    ["RightUpLeg", "RightLeg", "RightFoot"],
    ["LeftUpLeg", "LeftLeg", "LeftFoot"],
];
/// Names of the sides, for the manifest.
pub const SIDE_NAMES: [&str; 2] = ["right", "left"];

/// Time from one step's start to the next's, before moving it to a phrase boundary, seconds.
pub const STEP_GAP_S: [f64; 2] = [6.0, 15.0];
/// Start of the first step, before moving it, seconds.
const FIRST_STEP_S: [f64; 2] = [2.0, 9.0];
/// How far a step's start may move to a phrase start or pause, seconds.
pub const SNAP_WINDOW_S: f64 = 2.5;
/// A step moved to a phrase start begins this long before the phrase (a speaker shifts
/// position as it begins to speak), seconds.
const BEFORE_PHRASE_S: f64 = 0.3;
/// A step moved to a pause begins this long after the phrase ends, seconds.
const AFTER_PHRASE_S: f64 = 0.2;
/// The last step ends at least this long before the end of the file, seconds.
const END_MARGIN_S: f64 = 0.2;
/// Step duration, seconds.
pub const STEP_DURATION_S: [f64; 2] = [0.8, 1.2];
/// Step length (trajectory displacement), cm.
pub const STEP_DISTANCE_CM: [f64; 2] = [10.0, 30.0];
/// Largest turn of one step, degrees.
pub const STEP_TURN_MAX_DEG: f64 = 20.0;
/// Jitter of a sideways or forward/back step's direction, degrees.
const DIRECTION_JITTER_DEG: f64 = 20.0;
/// A turn larger than this (degrees) picks the leading foot of a step that is not sideways.
const TURN_LEAD_DEG: f64 = 5.0;
/// A sideways component larger than this fraction of the step picks its leading foot.
const SIDEWAYS_LEAD_FRACTION: f64 = 0.3;
/// Foot lift at the middle of a swing, cm.
pub const STEP_LIFT_CM: [f64; 2] = [4.0, 6.0];
/// Fraction of a step that each foot swings (the leading foot first, the other last; both
/// are on the floor in the 10% between).
pub const SWING_FRACTION: f64 = 0.45;
/// Beyond this distance from the origin (cm) steps head back towards it.
pub const HOME_RADIUS_CM: f64 = 40.0;
/// A turn that would take the heading beyond this (degrees) turns the other way.
pub const HEADING_MAX_DEG: f64 = 30.0;
/// Peak sideways weight shift of the hips, cm.
pub const SHIFT_PEAK_CM: [f64; 2] = [2.0, 5.0];
/// Periods of the two sines of the weight shift, seconds.
pub const SHIFT_PERIOD_S: [f64; 2] = [3.0, 10.0];
/// Vertical dip of the hips at the full weight shift, cm.
const BOB_CM: [f64; 2] = [0.2, 0.5];
/// How far the hips stand below the skeleton's neutral height, cm.
const HIP_DROP_CM: [f64; 2] = [1.5, 2.5];
/// Longest hip-to-ankle distance used, as a fraction of the leg's length (85.3 of 86 cm): the
/// knee keeps a bend of at least ~15 deg and never snaps straight.
const REACH_FRACTION: f64 = 0.992;
/// Half width of the smooth cover of the hips' shortfall ([`cover`]), seconds.
const DIP_HALF_WIDTH_S: f64 = 0.3;

/// Half-cosine ease from 0 to 1 over `w` in [0, 1] (zero velocity at both ends).
fn ease(w: f64) -> f64 {
    0.5 * (1.0 - (PI * w.clamp(0.0, 1.0)).cos())
}

/// A pose on the floor: position (cm) and heading (degrees about +Y; 0 faces +Z, positive
/// turns towards +X, the speaker's left).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FloorPose {
    pub x: f64,
    pub z: f64,
    pub heading_deg: f64,
}

impl FloorPose {
    fn lerp(self, to: FloorPose, a: f64) -> FloorPose {
        FloorPose {
            x: self.x + a * (to.x - self.x),
            z: self.z + a * (to.z - self.z),
            heading_deg: self.heading_deg + a * (to.heading_deg - self.heading_deg),
        }
    }

    fn rotation(self) -> DQuat {
        axis_quat(Axis::Y, self.heading_deg)
    }

    /// The world point of `local` (in this pose's heading frame, relative to its position).
    fn point(self, local: DVec3) -> DVec3 {
        DVec3::new(self.x, 0.0, self.z) + self.rotation() * local
    }

    /// Distance from the origin, cm.
    fn radius(self) -> f64 {
        self.x.hypot(self.z)
    }
}

/// One step: the trajectory goes from `from` to `to` in `start_s..start_s + duration_s`.
#[derive(Clone, Debug, PartialEq)]
pub struct Step {
    pub start_s: f64,
    pub duration_s: f64,
    pub from: FloorPose,
    pub to: FloorPose,
    /// The foot that swings first (0 right, 1 left).
    pub lead: usize,
    pub lift_cm: f64,
}

impl Step {
    pub fn end_s(&self) -> f64 {
        self.start_s + self.duration_s
    }

    /// World displacement of the trajectory, cm.
    pub fn dx_cm(&self) -> f64 {
        self.to.x - self.from.x
    }

    pub fn dz_cm(&self) -> f64 {
        self.to.z - self.from.z
    }

    pub fn turn_deg(&self) -> f64 {
        self.to.heading_deg - self.from.heading_deg
    }

    /// Fraction of the step done at time `t` (0 before, 1 after).
    fn progress(&self, t: f64) -> f64 {
        if self.duration_s > 0.0 {
            ((t - self.start_s) / self.duration_s).clamp(0.0, 1.0)
        } else if t < self.start_s {
            0.0
        } else {
            1.0
        }
    }

    /// When foot `side` swings, seconds (open interval: at both ends it is planted).
    pub fn swing_s(&self, side: usize) -> (f64, f64) {
        swing_interval(self.start_s, self.duration_s, self.lead, side)
    }
}

/// When foot `side` swings in a step starting at `start_s` and led by `lead` (also for steps
/// read back from a manifest).
pub fn swing_interval(start_s: f64, duration_s: f64, lead: usize, side: usize) -> (f64, f64) {
    let (a, b) = swing_window(lead, side);
    (start_s + a * duration_s, start_s + b * duration_s)
}

/// The part of a step (fractions) in which foot `side` swings: the leading foot first, the
/// other last.
fn swing_window(lead: usize, side: usize) -> (f64, f64) {
    if side == lead {
        (0.0, SWING_FRACTION)
    } else {
        (1.0 - SWING_FRACTION, 1.0)
    }
}

/// The slow sideways weight shift of the hips and its vertical dip.
#[derive(Clone, Debug, PartialEq)]
pub struct WeightShift {
    /// Peak sideways shift, cm.
    pub peak_cm: f64,
    pub periods_s: [f64; 2],
    phases: [f64; 2],
    /// Dip at the full shift, cm.
    pub bob_cm: f64,
}

impl WeightShift {
    /// Sideways shift at `t` (cm, +X of the heading frame = towards the left foot).
    fn lateral(&self, t: f64) -> f64 {
        let s: f64 = self
            .periods_s
            .iter()
            .zip(self.phases)
            .map(|(&p, ph)| (2.0 * PI * t / p + ph).sin())
            .sum();
        0.5 * self.peak_cm * s
    }

    /// Vertical offset at `t` (cm, <= 0): the hips sink a little as they move over one foot.
    fn bob(&self, t: f64) -> f64 {
        if self.peak_cm <= 0.0 {
            return 0.0;
        }
        let r = self.lateral(t) / self.peak_cm;
        -self.bob_cm * r * r
    }
}

/// Where a foot is at some time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FootState {
    /// World ankle position, cm.
    pub ankle: DVec3,
    /// World yaw of the foot, degrees.
    pub yaw_deg: f64,
    /// In a swing (off its planted spot); otherwise planted.
    pub swinging: bool,
}

/// The lower-body plan of one file: what [`plan`] draws (the ground truth for the manifest).
#[derive(Clone, Debug, PartialEq)]
pub struct LowerBody {
    /// How far the hips stand below the skeleton's neutral height, cm.
    pub hip_drop_cm: f64,
    pub shift: WeightShift,
    /// In time order, not overlapping.
    pub steps: Vec<Step>,
}

impl LowerBody {
    /// The last step that started at or before `t` (binary search: an hour has ~400 steps
    /// and 216000 frames).
    fn step_at(&self, t: f64) -> Option<&Step> {
        let n = self.steps.partition_point(|s| s.start_s <= t);
        n.checked_sub(1).and_then(|k| self.steps.get(k))
    }

    /// The trajectory (point between the feet, heading) at `t`.
    pub fn floor_pose(&self, t: f64) -> FloorPose {
        match self.step_at(t) {
            None => FloorPose::default(),
            Some(s) => s.from.lerp(s.to, ease(s.progress(t))),
        }
    }

    /// Foot `side` at `t`; `stance` is its ankle's place in the heading frame (on the floor)
    /// and `ankle_height` the ankle's height with the foot flat.
    pub fn foot(&self, side: usize, t: f64, stance: DVec3, ankle_height: f64) -> FootState {
        let (from, to, w, lift) = match self.step_at(t) {
            None => (FloorPose::default(), FloorPose::default(), 0.0, 0.0),
            Some(s) => {
                let (a, b) = swing_window(s.lead, side);
                let w = ((s.progress(t) - a) / (b - a)).clamp(0.0, 1.0);
                (s.from, s.to, w, s.lift_cm)
            }
        };
        let e = ease(w);
        let ground = from.point(stance).lerp(to.point(stance), e);
        FootState {
            ankle: ground + DVec3::Y * (ankle_height + lift * (PI * w).sin()),
            yaw_deg: from.heading_deg + e * (to.heading_deg - from.heading_deg),
            swinging: w > 0.0 && w < 1.0,
        }
    }
}

/// Draws the lower-body plan of a file of `duration_s` seconds with `phrases` ((start, end)
/// seconds), from its own random stream.
pub fn plan(rng: &mut Pcg32, phrases: &[(f64, f64)], duration_s: f64) -> LowerBody {
    let hip_drop_cm = uniform(rng, HIP_DROP_CM[0], HIP_DROP_CM[1]);
    let shift = WeightShift {
        peak_cm: uniform(rng, SHIFT_PEAK_CM[0], SHIFT_PEAK_CM[1]),
        periods_s: [
            uniform(rng, SHIFT_PERIOD_S[0], SHIFT_PERIOD_S[1]),
            uniform(rng, SHIFT_PERIOD_S[0], SHIFT_PERIOD_S[1]),
        ],
        phases: [uniform(rng, 0.0, 2.0 * PI), uniform(rng, 0.0, 2.0 * PI)],
        bob_cm: uniform(rng, BOB_CM[0], BOB_CM[1]),
    };
    let boundaries = step_moments(phrases);
    let mut steps: Vec<Step> = Vec::new();
    let mut pose = FloorPose::default();
    let mut nominal = uniform(rng, FIRST_STEP_S[0], FIRST_STEP_S[1]);
    // Not in the first second: the viewer sees the speaker stand first.
    let mut earliest = 1.0;
    // Each step starts at least STEP_GAP_S[0] after the last, so this ends (a file of
    // unknown, NaN or infinite, length gets no steps).
    let last_end = duration_s - END_MARGIN_S;
    while last_end.is_finite() {
        let step_s = uniform(rng, STEP_DURATION_S[0], STEP_DURATION_S[1]);
        let start_s = snap(nominal, earliest, &boundaries);
        if start_s + step_s > last_end || !start_s.is_finite() {
            break;
        }
        let step = draw_step(rng, pose, start_s, step_s);
        pose = step.to;
        // Steps never come closer than the shortest gap, even when moved to a phrase.
        earliest = start_s + STEP_GAP_S[0];
        nominal = start_s + uniform(rng, STEP_GAP_S[0], STEP_GAP_S[1]);
        steps.push(step);
    }
    LowerBody {
        hip_drop_cm,
        shift,
        steps,
    }
}

/// The moments a step likes to start at: just before each phrase and just after it.
fn step_moments(phrases: &[(f64, f64)]) -> Vec<f64> {
    phrases
        .iter()
        .flat_map(|&(s, e)| [s - BEFORE_PHRASE_S, e + AFTER_PHRASE_S])
        .filter(|t| t.is_finite())
        .collect()
}

/// The start of a step meant for `nominal`: the nearest of `moments` within
/// [`SNAP_WINDOW_S`] and not before `earliest`, else `nominal` (but not before `earliest`).
fn snap(nominal: f64, earliest: f64, moments: &[f64]) -> f64 {
    moments
        .iter()
        .copied()
        .filter(|&m| m >= earliest && (m - nominal).abs() <= SNAP_WINDOW_S)
        .min_by(|a, b| (a - nominal).abs().total_cmp(&(b - nominal).abs()))
        .unwrap_or(nominal.max(earliest))
}

/// Draws one step from `from`: direction, length, turn, leading foot and lift.
fn draw_step(rng: &mut Pcg32, from: FloorPose, start_s: f64, duration_s: f64) -> Step {
    let kind = rng.uniform();
    let sign = if index(rng, 2) == 0 { 1.0 } else { -1.0 };
    let jitter = uniform(rng, -DIRECTION_JITTER_DEG, DIRECTION_JITTER_DEG);
    let any = uniform(rng, -180.0, 180.0);
    let distance = uniform(rng, STEP_DISTANCE_CM[0], STEP_DISTANCE_CM[1]);
    let mut turn = uniform(rng, -STEP_TURN_MAX_DEG, STEP_TURN_MAX_DEG);
    let coin = index(rng, 2);
    let lift_cm = uniform(rng, STEP_LIFT_CM[0], STEP_LIFT_CM[1]);

    // Direction in the heading frame, degrees from +Z (forward) towards +X (the left).
    let mut dir = if kind < 0.5 {
        90.0 * sign + jitter
    } else if kind < 0.85 {
        90.0 - 90.0 * sign + jitter
    } else {
        any
    };
    if from.radius() > HOME_RADIUS_CM {
        dir = homeward_direction(from) + jitter;
    }
    let local = DVec3::new(dir.to_radians().sin(), 0.0, dir.to_radians().cos()) * distance;
    let world = from.rotation() * local;
    if (from.heading_deg + turn).abs() > HEADING_MAX_DEG {
        turn = -turn;
    }
    let lead = if local.x.abs() > SIDEWAYS_LEAD_FRACTION * distance {
        usize::from(local.x > 0.0) // +X is the speaker's left
    } else if turn.abs() > TURN_LEAD_DEG {
        usize::from(turn > 0.0) // a positive turn is to the left
    } else {
        coin
    };
    Step {
        start_s,
        duration_s,
        from,
        to: FloorPose {
            x: from.x + world.x,
            z: from.z + world.z,
            heading_deg: from.heading_deg + turn,
        },
        lead,
        lift_cm,
    }
}

/// Of sideways-left, sideways-right, forward and back (in the heading frame, degrees from +Z),
/// the one that points most towards the origin. With the +-20 deg jitter it is within 65 deg
/// of the origin's direction, so from beyond 40 cm a step of at most 30 cm always ends nearer.
fn homeward_direction(from: FloorPose) -> f64 {
    let home = from.rotation().inverse() * DVec3::new(-from.x, 0.0, -from.z);
    if home.x.abs() > home.z.abs() {
        90.0 * home.x.signum()
    } else if home.z >= 0.0 {
        0.0
    } else {
        180.0
    }
}

/// Smallest smooth function >= `need` of a simple kind: the running maximum over +-`half`
/// frames, smoothed by a raised cosine of the same half width. Every tap of the smoothing sees
/// a window that contains its centre frame, so the result is at least `need` everywhere, and it
/// has no corners (it lowers the hips where a foot would be out of reach, without a jerk).
pub fn cover(need: &[f64], half: usize) -> Vec<f64> {
    let n = need.len();
    if n == 0 || half == 0 {
        return need.to_vec();
    }
    let running_max: Vec<f64> = (0..n)
        .map(|f| {
            need[f.saturating_sub(half)..(f + half + 1).min(n)]
                .iter()
                .copied()
                .fold(0.0, f64::max)
        })
        .collect();
    let weights: Vec<f64> = (0..=2 * half)
        .map(|k| 1.0 + (PI * (k as f64 - half as f64) / (half as f64 + 1.0)).cos())
        .collect();
    let total: f64 = weights.iter().sum();
    (0..n)
        .map(|f| {
            weights
                .iter()
                .enumerate()
                .map(|(k, w)| {
                    let g = (f + k).saturating_sub(half).min(n - 1);
                    w * running_max[g]
                })
                .sum::<f64>()
                / total
        })
        .collect()
}

/// One leg's joints, channel columns and bones.
#[derive(Clone, Debug)]
pub struct Leg {
    /// Thigh (UpLeg), shin (Leg) and foot joints.
    pub joints: [usize; 3],
    cols: [[usize; 3]; 3],
    orders: [[Axis; 3]; 3],
    /// The hip joint's offset from the root (in the root's frame).
    hip_offset: DVec3,
    /// Offsets of the knee (in the thigh's frame) and the ankle (in the shin's frame).
    thigh: DVec3,
    shin: DVec3,
    /// Where the ankle stands in the heading frame (the rest pose's, on the floor).
    pub stance: DVec3,
}

/// Local rotations of a leg's thigh, shin and foot.
pub type LegRotations = [DQuat; 3];

impl Leg {
    fn new(bvh: &Bvh, root: usize, side: usize) -> Result<Leg> {
        let names = LEG_JOINTS[side];
        let mut joints = [0usize; 3];
        let mut cols = [[0usize; 3]; 3];
        let mut orders = [[Axis::X; 3]; 3];
        for (k, name) in names.iter().enumerate() {
            let j = bvh
                .joint_index(name)
                .ok_or_else(|| anyhow!("lower body: skeleton has no joint '{name}'"))?;
            let parent = if k == 0 { root } else { joints[k - 1] };
            if bvh.joints[j].parent != Some(parent) {
                bail!(
                    "lower body: '{name}' is not a child of '{}'",
                    bvh.joints[parent].name
                );
            }
            joints[k] = j;
            cols[k] = bvh.joints[j]
                .rotation_columns()
                .ok_or_else(|| anyhow!("lower body: '{name}' has no three rotation channels"))?;
            orders[k] = bvh
                .rotation_order(j)
                .ok_or_else(|| anyhow!("lower body: '{name}' has no rotation order"))?;
        }
        let offset = |k: usize| DVec3::from_array(bvh.joints[joints[k]].offset);
        let (hip_offset, thigh, shin) = (offset(0), offset(1), offset(2));
        // The IK bends the knee about X, which keeps the leg in its plane only when both bones
        // hang along -Y at rest (as in the GENEA skeleton).
        for (bone, v) in [("thigh", thigh), ("shin", shin)] {
            if !(v.y < 0.0 && v.x.abs() + v.z.abs() <= 1e-6 * v.length()) {
                bail!(
                    "lower body: the {} {bone} must hang straight down (-Y) at rest, its offset is {v}",
                    SIDE_NAMES[side]
                );
            }
        }
        let stance = DVec3::new(hip_offset.x, 0.0, hip_offset.z);
        Ok(Leg {
            joints,
            cols,
            orders,
            hip_offset,
            thigh,
            shin,
            stance,
        })
    }

    /// Longest hip-to-ankle distance the plan lets the leg reach.
    fn reach(&self) -> f64 {
        REACH_FRACTION * (self.thigh.length() + self.shin.length())
    }

    /// How far the root at `root` (rotation `rot`) must come down for this leg to reach `foot`
    /// within [`Leg::reach`] (0 when it already does).
    fn shortfall(&self, root: DVec3, rot: DQuat, foot: &FootState) -> f64 {
        let hip = root + rot * self.hip_offset;
        let d = foot.ankle - hip;
        let reach = self.reach();
        let vertical = (reach * reach - d.x * d.x - d.z * d.z).max(0.0).sqrt();
        (-d.y - vertical).max(0.0)
    }

    /// Two-bone IK: the thigh, shin and foot rotations that put the ankle at `foot.ankle` with
    /// the foot's world rotation its yaw, for the root at `root` with rotation `rot`. A target
    /// out of reach gets the straight (or fully folded) leg pointing at it.
    pub fn solve(&self, root: DVec3, rot: DQuat, foot: &FootState) -> LegRotations {
        let hip = root + rot * self.hip_offset;
        let target = rot.inverse() * (foot.ankle - hip);
        let (a, b) = (self.thigh.length(), self.shin.length());
        let d = target.length().clamp((a - b).abs(), a + b);
        // Law of cosines: |thigh + X(theta) shin|^2 = a^2 + b^2 + 2ab cos(theta).
        let cos_knee = ((d * d - a * a - b * b) / (2.0 * a * b)).clamp(-1.0, 1.0);
        let knee = DQuat::from_axis_angle(DVec3::X, cos_knee.acos());
        let bent = (self.thigh + knee * self.shin).normalize_or_zero();
        let aim = target.normalize_or_zero();
        let thigh = if bent == DVec3::ZERO || aim == DVec3::ZERO {
            DQuat::IDENTITY
        } else {
            DQuat::from_rotation_arc(bent, aim)
        };
        let foot_rot = (rot * thigh * knee).inverse() * axis_quat(Axis::Y, foot.yaw_deg);
        [thigh, knee, foot_rot.normalize()]
    }

    fn write(&self, row: &mut [f64], rots: &LegRotations) {
        for ((cols, order), q) in self.cols.iter().zip(&self.orders).zip(rots) {
            write_rotation(row, *cols, *order, *q);
        }
    }
}

/// Writes rotation `q` into the channels `cols` (Euler order `order`) of `row`.
fn write_rotation(row: &mut [f64], cols: [usize; 3], order: [Axis; 3], q: DQuat) {
    let e = quat_to_euler(q, order);
    for (c, v) in cols.into_iter().zip(e) {
        if let Some(x) = row.get_mut(c) {
            *x = v;
        }
    }
}

/// The skeleton facts the pass needs: the root's channels, the legs and the ankle's height with
/// the foot flat on the floor.
#[derive(Clone, Debug)]
pub struct Rig {
    pub root: usize,
    root_pos: [usize; 3],
    root_rot: [usize; 3],
    root_order: [Axis; 3],
    pub legs: [Leg; 2],
    /// Height of the ankle above the floor with the foot flat: the toe end site's drop below
    /// the ankle (the floor is where the toes are in the neutral pose), cm.
    pub ankle_height: f64,
}

impl Rig {
    pub fn new(bvh: &Bvh) -> Result<Rig> {
        let root = bvh
            .joint_index("Hips")
            .ok_or_else(|| anyhow!("lower body: skeleton has no joint 'Hips'"))?;
        let hips = &bvh.joints[root];
        if hips.parent.is_some() {
            bail!("lower body: 'Hips' is not the root joint");
        }
        let pos = |axis| {
            hips.channel_index(Channel::position(axis))
                .ok_or_else(|| anyhow!("lower body: 'Hips' has no {axis:?} position channel"))
        };
        let root_pos = [pos(Axis::X)?, pos(Axis::Y)?, pos(Axis::Z)?];
        let root_rot = hips
            .rotation_columns()
            .ok_or_else(|| anyhow!("lower body: 'Hips' has no three rotation channels"))?;
        let root_order = bvh
            .rotation_order(root)
            .ok_or_else(|| anyhow!("lower body: 'Hips' has no rotation order"))?;
        let legs = [Leg::new(bvh, root, 0)?, Leg::new(bvh, root, 1)?];
        let foot = &bvh.joints[legs[0].joints[2]];
        let ankle_height = match foot.end_site {
            Some([_, y, _]) if y < 0.0 => -y,
            _ => bail!(
                "lower body: '{}' needs a toe end site below the ankle (to find the floor)",
                foot.name
            ),
        };
        Ok(Rig {
            root,
            root_pos,
            root_rot,
            root_order,
            legs,
            ankle_height,
        })
    }

    fn write_root(&self, row: &mut [f64], pos: DVec3, rot: DQuat) {
        for (c, v) in self.root_pos.into_iter().zip(pos.to_array()) {
            if let Some(x) = row.get_mut(c) {
                *x = v;
            }
        }
        write_rotation(row, self.root_rot, self.root_order, rot);
    }

    /// Both feet at `t`.
    pub fn feet(&self, plan: &LowerBody, t: f64) -> [FootState; 2] {
        [0, 1].map(|s| plan.foot(s, t, self.legs[s].stance, self.ankle_height))
    }
}

/// The root's world position (before any extra dip) and rotation at `t`, given the generated
/// hips rotation `upper` and the neutral hips height `neutral_y`.
fn root_pose(plan: &LowerBody, neutral_y: f64, upper: DQuat, t: f64) -> (DVec3, DQuat) {
    let pose = plan.floor_pose(t);
    let heading = pose.rotation();
    let y = neutral_y - plan.hip_drop_cm + plan.shift.bob(t);
    let shift = heading * DVec3::new(plan.shift.lateral(t), 0.0, 0.0);
    let pos = DVec3::new(pose.x, y, pose.z) + shift;
    (pos, (heading * upper).normalize())
}

/// Rewrites the root and leg channels of every frame of `bvh` (at `fps`) from `plan` (see the
/// module doc).
pub fn apply(bvh: &mut Bvh, plan: &LowerBody, fps: f64) -> Result<()> {
    if !(fps.is_finite() && fps > 0.0) {
        bail!("lower body: frame rate must be positive, got {fps}");
    }
    let frames = bvh.frames();
    if frames == 0 {
        return Ok(());
    }
    let rig = Rig::new(bvh)?;
    // The generator leaves the hips at the neutral pose's height.
    let neutral_y = bvh
        .frame(0)
        .get(rig.root_pos[1])
        .copied()
        .unwrap_or(f64::NAN);
    if !(neutral_y.is_finite() && neutral_y > 0.0) {
        bail!("lower body: the hips height in frame 0 is {neutral_y}, not above the floor");
    }
    let mut roots = Vec::with_capacity(frames);
    let mut feet = Vec::with_capacity(frames);
    for f in 0..frames {
        let t = f as f64 / fps;
        let upper = bvh
            .joint_rotation(f, rig.root)
            .ok_or_else(|| anyhow!("lower body: frame {f} has no hips rotation"))?;
        roots.push(root_pose(plan, neutral_y, upper, t));
        feet.push(rig.feet(plan, t));
    }
    let need: Vec<f64> = roots
        .iter()
        .zip(&feet)
        .map(|(&(p, r), ft)| {
            rig.legs
                .iter()
                .zip(ft)
                .map(|(leg, foot)| leg.shortfall(p, r, foot))
                .fold(0.0, f64::max)
        })
        .collect();
    let dip = cover(&need, (DIP_HALF_WIDTH_S * fps).round() as usize);
    for (f, ((&(mut pos, rot), ft), d)) in roots.iter().zip(&feet).zip(dip).enumerate() {
        pos.y -= d;
        let row = bvh.frame_mut(f);
        rig.write_root(row, pos, rot);
        for (leg, foot) in rig.legs.iter().zip(ft) {
            leg.write(row, &leg.solve(pos, rot, foot));
        }
    }
    Ok(())
}

/// Plans and applies the lower body to `bvh` (at `fps`; `phrases` are (start, end) seconds);
/// returns the plan.
pub fn generate(
    bvh: &mut Bvh,
    phrases: &[(f64, f64)],
    fps: f64,
    rng: &mut Pcg32,
) -> Result<LowerBody> {
    if !(fps.is_finite() && fps > 0.0) {
        bail!("lower body: frame rate must be positive, got {fps}");
    }
    let plan = plan(rng, phrases, bvh.frames() as f64 / fps);
    apply(bvh, &plan, fps)?;
    Ok(plan)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::demo::gesture::{self, AudioTrack};
    use stylegestures::motion::stats::{joint_positions, world_transforms};

    const FPS: f64 = 60.0;
    /// Fake phrases of a 30 s file: speech and pauses of a few seconds each.
    const PHRASES: [(f64, f64); 5] = [
        (0.8, 4.2),
        (5.0, 9.5),
        (11.3, 14.0),
        (16.0, 21.0),
        (23.5, 28.0),
    ];

    fn skeleton() -> Bvh {
        Bvh::parse(stylegestures::import::to_blob::GENEA_SKELETON_BVH).expect("skeleton")
    }

    /// The generated upper-body motion of `seconds` (quiet audio: idle motion only).
    fn upper(seconds: f64, seed: u64) -> Bvh {
        let frames = (seconds * FPS).round() as usize;
        let loud = vec![-60.0; frames];
        let strength = vec![0.0; frames];
        let track = AudioTrack {
            loud_db: &loud,
            strength: &strength,
            noise_db: -60.0,
        };
        let mut rng = Pcg32::new(seed);
        gesture::generate(&skeleton(), &PHRASES, &track, FPS, frames, false, &mut rng)
            .expect("gestures")
            .0
    }

    /// A 30 s full-body sequence (no capture noise) and its plan.
    fn full(seed: u64) -> (Bvh, LowerBody) {
        let mut bvh = upper(30.0, seed);
        let plan = generate(&mut bvh, &PHRASES, FPS, &mut Pcg32::new(seed ^ 0x5eed)).expect("lb");
        (bvh, plan)
    }

    /// Open swing intervals per foot.
    fn swings(plan: &LowerBody) -> [Vec<(f64, f64)>; 2] {
        [0, 1].map(|side| plan.steps.iter().map(|s| s.swing_s(side)).collect())
    }

    /// Foot-contact figures measured by forward kinematics.
    #[derive(Debug)]
    pub(super) struct Figures {
        /// Largest distance of a planted ankle from the mean of its planted run, cm.
        max_slide_cm: f64,
        /// RMS of that distance, cm.
        rms_slide_cm: f64,
        /// Planted ankle height range, cm.
        planted_ankle_y: (f64, f64),
        /// Planted toe (end site) height range, cm.
        planted_toe_y: (f64, f64),
        /// Lowest ankle and highest swinging ankle, cm.
        min_ankle_y: f64,
        max_swing_ankle_y: f64,
        /// Largest horizontal root move between frames, cm.
        max_root_step_cm: f64,
        /// Largest hip-to-ankle distance, cm.
        max_leg_extension_cm: f64,
    }

    fn range(v: &[f64]) -> (f64, f64) {
        v.iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                (a.min(x), b.max(x))
            })
    }

    /// Measures `bvh` (at `fps`) with the feet swinging in the open intervals `swings`.
    pub(super) fn figures(bvh: &Bvh, swings: &[Vec<(f64, f64)>; 2], fps: f64) -> Figures {
        let rig = Rig::new(bvh).expect("rig");
        let pos = joint_positions(bvh);
        let (mut slides, mut planted_y, mut toe_y, mut swing_y, mut all_y) =
            (vec![], vec![], vec![], vec![], vec![]);
        let mut max_ext = 0f64;
        for (side, leg) in rig.legs.iter().enumerate() {
            let [hip, _, ankle] = leg.joints;
            let foot_end = bvh.joints[ankle].end_site.map(DVec3::from_array);
            let mut run: Vec<DVec3> = Vec::new();
            let flush = |run: &mut Vec<DVec3>, slides: &mut Vec<f64>| {
                if !run.is_empty() {
                    let mean = run.iter().copied().sum::<DVec3>() / run.len() as f64;
                    slides.extend(run.iter().map(|p| p.distance(mean)));
                    run.clear();
                }
            };
            for (f, frame) in pos.iter().enumerate() {
                let t = f as f64 / fps;
                let a = frame[ankle];
                all_y.push(a.y);
                max_ext = max_ext.max(a.distance(frame[hip]));
                if swings[side].iter().any(|&(s, e)| t > s && t < e) {
                    swing_y.push(a.y);
                    flush(&mut run, &mut slides);
                } else {
                    planted_y.push(a.y);
                    run.push(a);
                    if let Some(end) = foot_end {
                        let (p, q) = world_transforms(bvh, f)[ankle];
                        toe_y.push((p + q * end).y);
                    }
                }
            }
            flush(&mut run, &mut slides);
        }
        let root_steps: Vec<f64> = pos
            .windows(2)
            .map(|w| {
                let d = w[1][rig.root] - w[0][rig.root];
                d.x.hypot(d.z)
            })
            .collect();
        Figures {
            max_slide_cm: range(&slides).1,
            rms_slide_cm: (slides.iter().map(|s| s * s).sum::<f64>() / slides.len() as f64).sqrt(),
            planted_ankle_y: range(&planted_y),
            planted_toe_y: range(&toe_y),
            min_ankle_y: range(&all_y).0,
            max_swing_ankle_y: range(&swing_y).1,
            max_root_step_cm: range(&root_steps).1,
            max_leg_extension_cm: max_ext,
        }
    }

    #[test]
    fn planted_feet_do_not_slide() {
        for seed in [3, 4, 5] {
            let (bvh, plan) = full(seed);
            let rig = Rig::new(&bvh).expect("rig");
            let pos = joint_positions(&bvh);
            // Against the plan: the IK is analytic, so a planted ankle is where the plan puts
            // it up to rounding (the bound is 1e-6 cm, far below anything visible).
            let mut worst = 0f64;
            for (f, frame) in pos.iter().enumerate() {
                for (foot, leg) in rig.feet(&plan, f as f64 / FPS).iter().zip(&rig.legs) {
                    if !foot.swinging {
                        worst = worst.max(frame[leg.joints[2]].distance(foot.ankle));
                    }
                }
            }
            assert!(
                worst < 1e-6,
                "seed {seed}: planted ankle {worst} cm off its spot"
            );
            // And without the plan: within each planted run the ankle stays within 0.5 cm of
            // where it stands (0.5 cm: well under a foot-skate a viewer sees; clean data are
            // exact, so this guards the classification of swing frames too).
            let fig = figures(&bvh, &swings(&plan), FPS);
            assert!(fig.max_slide_cm < 0.5, "seed {seed}: {fig:?}");
        }
    }

    #[test]
    fn capture_noise_makes_the_feet_jitter_only_a_little() {
        // The capture noise (0.1 deg on every rotation channel, added after this pass) moves a
        // planted ankle through the hips, thigh and knee rotations (lever arms of 42-89 cm):
        // about 0.3 cm RMS; it is white, so it does not drift.
        let (mut bvh, plan) = full(6);
        gesture::add_measurement_noise(&mut bvh, 0.1, &mut Pcg32::new(9));
        let fig = figures(&bvh, &swings(&plan), FPS);
        assert!(fig.rms_slide_cm < 0.5, "{fig:?}");
    }

    #[test]
    fn ankles_stay_at_floor_height_when_planted_and_lift_in_swings() {
        for seed in [3, 4, 5] {
            let (bvh, plan) = full(seed);
            let rest = Rig::new(&bvh).expect("rig").ankle_height;
            assert!((rest - 6.0).abs() < 1e-9, "GENEA ankle rest height {rest}");
            let fig = figures(&bvh, &swings(&plan), FPS);
            let (lo, hi) = fig.planted_ankle_y;
            assert!(lo > rest - 0.5 && hi < rest + 0.5, "seed {seed}: {fig:?}");
            assert!(fig.min_ankle_y > rest - 0.5, "seed {seed}: {fig:?}");
            // A swing lifts 4-6 cm at its middle: seen, and never more than 8 cm.
            assert!(fig.max_swing_ankle_y > rest + 3.0, "seed {seed}: {fig:?}");
            assert!(fig.max_swing_ankle_y < rest + 8.0, "seed {seed}: {fig:?}");
            // Planted feet are flat: the toe end site is on the floor.
            let (tlo, thi) = fig.planted_toe_y;
            assert!(tlo > -0.5 && thi < 0.5, "seed {seed}: {fig:?}");
        }
    }

    #[test]
    fn root_moves_by_less_than_the_bound_per_frame() {
        // Bound: the trajectory's half-cosine ease peaks at D pi / (2 T) for the longest step
        // D in the shortest time T; the weight shift (mean of two sines, peak P, periods >= p)
        // moves at most P 2 pi / p; turning (at most 20 deg over T, eased) swings the shifted
        // hips by P * (turn pi / (2 T)). At 60 fps: (58.9 + 10.5 + 3.4) / 60 = 1.21 cm/frame.
        let (d, t) = (STEP_DISTANCE_CM[1], STEP_DURATION_S[0]);
        let (p, period) = (SHIFT_PEAK_CM[1], SHIFT_PERIOD_S[0]);
        let turn = STEP_TURN_MAX_DEG.to_radians();
        let speed = d * PI / (2.0 * t) + p * 2.0 * PI / period + p * turn * PI / (2.0 * t);
        let bound = speed / FPS;
        assert!(bound < 1.25, "bound {bound}");
        for seed in [3, 4, 5] {
            let (bvh, plan) = full(seed);
            let fig = figures(&bvh, &swings(&plan), FPS);
            assert!(fig.max_root_step_cm < bound, "seed {seed}: {fig:?}");
        }
    }

    #[test]
    fn steps_happen_and_stay_in_their_ranges() {
        for seed in 0..20 {
            let (_, plan) = full(seed);
            assert!(!plan.steps.is_empty(), "seed {seed}: no step in 30 s");
            let end = plan.floor_pose(30.0);
            assert!(
                end.radius() > 1.0 || end.heading_deg.abs() > 1.0,
                "seed {seed}: the speaker ends where it began: {end:?}"
            );
            let mut prev: Option<&Step> = None;
            for s in &plan.steps {
                let dist = s.dx_cm().hypot(s.dz_cm());
                assert!((10.0..=30.0).contains(&dist), "seed {seed}: {s:?}");
                assert!(
                    s.turn_deg().abs() <= STEP_TURN_MAX_DEG,
                    "seed {seed}: {s:?}"
                );
                assert!((0.8..=1.2).contains(&s.duration_s), "seed {seed}: {s:?}");
                assert!((4.0..=6.0).contains(&s.lift_cm), "seed {seed}: {s:?}");
                assert!(s.to.radius() <= 70.0, "seed {seed}: {s:?}");
                assert!(
                    s.to.heading_deg.abs() <= HEADING_MAX_DEG,
                    "seed {seed}: {s:?}"
                );
                assert!(s.end_s() <= 30.0 - END_MARGIN_S, "seed {seed}: {s:?}");
                if let Some(p) = prev {
                    let gap = s.start_s - p.start_s;
                    assert!(
                        (STEP_GAP_S[0]..=STEP_GAP_S[1] + SNAP_WINDOW_S).contains(&gap),
                        "seed {seed}: gap {gap}"
                    );
                    assert_eq!(s.from, p.to, "seed {seed}");
                }
                prev = Some(s);
            }
        }
    }

    #[test]
    fn long_files_stay_near_the_origin_facing_forward() {
        // Phrases of 1.8 s every 3.2 s: a phrase boundary every 2.4 s at most.
        let phrases: Vec<(f64, f64)> = (0..1200)
            .map(|k| (k as f64 * 3.2, k as f64 * 3.2 + 1.8))
            .collect();
        let plan = plan(&mut Pcg32::new(77), &phrases, 3600.0);
        assert!(
            plan.steps.len() > 200,
            "{} steps in an hour",
            plan.steps.len()
        );
        let worst = plan.steps.iter().map(|s| s.to.radius()).fold(0.0, f64::max);
        assert!(worst <= 70.0, "{worst} cm from the origin");
        let at_phrase = plan
            .steps
            .iter()
            .filter(|s| {
                phrases.iter().any(|&(a, e)| {
                    (s.start_s - (a - BEFORE_PHRASE_S)).abs() < 1e-9
                        || (s.start_s - (e + AFTER_PHRASE_S)).abs() < 1e-9
                })
            })
            .count();
        // A boundary is always within the 2.5 s window, after the earliest start.
        assert_eq!(at_phrase, plan.steps.len());
    }

    #[test]
    fn legs_keep_slack_and_knees_point_forward() {
        let (bvh, _) = full(5);
        let fig = figures(&bvh, &[vec![], vec![]], FPS);
        let reach = REACH_FRACTION * 86.0;
        assert!(fig.max_leg_extension_cm <= reach + 1e-6, "{fig:?}");
        let rig = Rig::new(&bvh).expect("rig");
        for (f, frame) in joint_positions(&bvh).iter().enumerate() {
            let heading = world_transforms(&bvh, f)[rig.root].1;
            for leg in &rig.legs {
                let [hip, knee, ankle] = leg.joints.map(|j| frame[j]);
                // The knee is in front of the hip-ankle line (in the hips' frame).
                let mid = hip.lerp(ankle, 44.0 / 86.0);
                let fwd = (heading.inverse() * (knee - mid)).z;
                assert!(
                    fwd > 1.0,
                    "frame {f}: knee {fwd} cm in front of the leg line"
                );
            }
        }
    }

    #[test]
    fn ik_reaches_a_target_and_bends_the_knee_forward() {
        // Forward kinematics of the solved leg by hand: positive X rotation of the shin moves
        // the ankle backwards (-Z), so the solved knee must be in front of the hip and ankle.
        let bvh = upper(1.0, 1);
        let rig = Rig::new(&bvh).expect("rig");
        let leg = &rig.legs[0];
        let shin = axis_quat(Axis::X, 30.0) * leg.shin;
        assert!(
            shin.z < -20.0,
            "positive X moves the shin backwards: {shin}"
        );
        let root = DVec3::new(0.0, 90.0, 0.0);
        let rot = axis_quat(Axis::Y, 15.0);
        for target in [
            DVec3::new(-9.0, 6.0, 0.0),
            DVec3::new(-20.0, 10.0, 12.0),
            DVec3::new(5.0, 8.0, -15.0),
        ] {
            let foot = FootState {
                ankle: target,
                yaw_deg: 25.0,
                swinging: false,
            };
            let [q_thigh, q_knee, q_foot] = leg.solve(root, rot, &foot);
            let hip = root + rot * leg.hip_offset;
            let knee = hip + rot * q_thigh * leg.thigh;
            let ankle = knee + rot * q_thigh * q_knee * leg.shin;
            assert!(ankle.distance(target) < 1e-9, "{ankle} != {target}");
            let fwd = (rot.inverse() * (knee - hip.lerp(ankle, 0.5))).z;
            assert!(fwd > 0.0, "knee behind the leg: {fwd}");
            let world_foot = rot * q_thigh * q_knee * q_foot;
            let want = axis_quat(Axis::Y, 25.0);
            assert!(
                world_foot.dot(want).abs() > 1.0 - 1e-12,
                "foot not at its yaw"
            );
        }
    }

    #[test]
    fn only_the_root_and_legs_change_and_the_hips_yaw_sway_is_kept() {
        let before = upper(30.0, 8);
        let mut after = before.clone();
        let plan = generate(&mut after, &PHRASES, FPS, &mut Pcg32::new(2)).expect("lb");
        let rig = Rig::new(&after).expect("rig");
        let mut changed: Vec<usize> = vec![rig.root];
        changed.extend(rig.legs.iter().flat_map(|l| l.joints));
        for (j, joint) in after.joints.iter().enumerate() {
            let cols = joint.channel_start..joint.channel_start + joint.channels.len();
            for f in 0..after.frames() {
                let same = cols
                    .clone()
                    .all(|c| before.frame(f)[c] == after.frame(f)[c]);
                assert!(same || changed.contains(&j), "{} frame {f}", joint.name);
            }
        }
        for f in (0..after.frames()).step_by(97) {
            let gen = before.joint_rotation(f, rig.root).expect("q");
            let heading = plan.floor_pose(f as f64 / FPS).rotation();
            let got = after.joint_rotation(f, rig.root).expect("q");
            assert!(got.dot(heading * gen).abs() > 1.0 - 1e-12, "frame {f}");
        }
    }

    #[test]
    fn cover_is_above_the_need_and_smooth() {
        let mut need = vec![0.0; 200];
        need[50] = 2.0;
        need[51] = 1.0;
        need[120..130].fill(0.5);
        let c = cover(&need, 18);
        assert!(c.iter().zip(&need).all(|(c, n)| c >= n));
        let max_jump = c
            .windows(2)
            .map(|w| (w[1] - w[0]).abs())
            .fold(0.0, f64::max);
        assert!(max_jump < 0.25, "{max_jump}");
        assert_eq!(cover(&[], 5), Vec::<f64>::new());
        assert_eq!(cover(&[1.0], 5), vec![1.0]);
    }

    #[test]
    fn odd_inputs_give_errors_not_panics() {
        let mut empty = skeleton();
        empty.motion.clear();
        let plan = plan(&mut Pcg32::new(1), &[], 10.0);
        assert!(apply(&mut empty, &plan, FPS).is_ok());
        let mut bvh = upper(2.0, 1);
        assert!(apply(&mut bvh, &plan, 0.0).is_err());
        assert!(apply(&mut bvh, &plan, f64::NAN).is_err());
        // A skeleton without legs.
        let mut legless = bvh.clone();
        for j in legless.joints.iter_mut() {
            j.name = j.name.replace("Leg", "Limb");
        }
        let err = apply(&mut legless, &plan, FPS).expect_err("no legs");
        assert!(err.to_string().contains("RightUpLeg"), "{err}");
        // A file of unknown length gets no steps (and does not loop).
        let odd = super::plan(&mut Pcg32::new(1), &[(f64::NAN, 1.0)], f64::NAN);
        assert!(odd.steps.is_empty());
        let odd = super::plan(&mut Pcg32::new(1), &[], f64::INFINITY);
        assert!(odd.steps.is_empty());
    }

    /// Measures a data set written by `make-demo-data --body full`: LOWER_BODY_DIR=DIR cargo
    /// test -p stylegestures-train --lib lower_body::tests::measure_data_set -- --ignored
    /// --nocapture
    #[test]
    #[ignore]
    fn measure_data_set() {
        let Some(dir) = std::env::var_os("LOWER_BODY_DIR").map(std::path::PathBuf::from) else {
            return;
        };
        let text = std::fs::read_to_string(dir.join("manifest.json")).expect("manifest");
        let m: serde_json::Value = serde_json::from_str(&text).expect("json");
        for e in m["entries"].as_array().expect("entries") {
            let bvh = Bvh::from_file(dir.join(e["bvh"].as_str().expect("bvh"))).expect("bvh");
            let steps = e["lower_body"]["steps"]
                .as_array()
                .cloned()
                .unwrap_or_default();
            let sw = [0, 1].map(|side| {
                steps
                    .iter()
                    .map(|s| {
                        let (a, b) = (
                            s["start_s"].as_f64().unwrap_or(0.0),
                            s["end_s"].as_f64().unwrap_or(0.0),
                        );
                        let lead = usize::from(s["lead_foot"] == "left");
                        swing_interval(a, b - a, lead, side)
                    })
                    .collect()
            });
            let fig = figures(&bvh, &sw, bvh.fps());
            println!("{}: {} steps, {fig:#?}", e["name"], steps.len());
        }
    }
}
