//! The synthetic speaker's gestures, driven by the audio, on the GENEA upper-body skeleton.
//!
//! Everything is an offset from the skeleton's neutral pose (frame 0 of the bundled BVH: arms
//! hanging down, hands at the thighs); the skeleton faces +Z, with Y up.
//!
//! Per phrase (chosen at random, so the audio-to-motion mapping is one-to-many):
//! - the hands: right (40%), left (25%) or both (35%);
//! - the stroke shape: `beat` (forearm and wrist flick up), `sweep` (upper arm swings outward,
//!   forearm opens, palm turns out), `circle` (the hand traces a loop in front of the body) or
//!   `push` (arm thrusts forward, elbow extends);
//! - a "ready" pose in gesture space for the active hand(s) (shoulder flexion 8-30 deg,
//!   abduction 0-14, humeral twist 0-20, extra elbow flexion 35-70, wrist -5..10 / -5..5), the
//!   minimum time between strokes (0.3-0.6 s) and an amplitude scale (0.8-1.2).
//!
//! With style variation ([`generate`]'s `vary_style`, `make-demo-data --style-variation`), each
//! phrase also draws a gesture speed (log-uniform 0.5-2: stroke rise times and the minimum
//! time between strokes divided by it) and a spatial extent (0.5-1.6: the ready pose's and the
//! strokes' shoulder flexion and abduction times it, and the ready pose's abduction 25 deg per
//! unit above 1 more, at least 0), so that hand
//! velocity (MG-V) and radius (MG-R) vary on purpose, as hand height (MG-H) already does with
//! the ready pose. Without it no draw is made and the data are those of earlier versions.
//!
//! Timing: the active hands rise to the ready pose from 0.2 s before the phrase starts, hold it
//! until 0.2 s after it ends (or through a pause shorter than 0.5 s before the next phrase
//! using that hand) and return to rest otherwise; these targets are smoothed by two cascaded
//! one-pole filters (70 ms each, a critically damped response), so nothing jumps.
//!
//! Strokes: at audio onsets inside the phrase (see [`super::analysis`]), spaced by the
//! phrase's minimum gap, a stroke kernel `p(d) = (d/tau)^2 exp(2 (1 - d/tau))` (smooth, fast
//! rise, slower decay; peak 1 at `d = tau`) is added, peaking 30 ms after the onset. Its
//! amplitude grows with loudness: `A = clamp((L + 42) / 30, 0.15, 1) * scale * U(0.85, 1.15)`
//! with `L` the peak loudness (dBFS) in the 150 ms after the onset. Each stroke also nods the
//! head a little (3 A deg) and the strokes scale with the hand's (smoothed) activation.
//!
//! Loudness drive: while a hand is active, its arm also follows the loudness continuously,
//! syllable by syllable: `drive = clamp((L - noise - 12 dB) / 25 dB, 0, 1)`, smoothed by two
//! 50 ms one-pole filters, adds `drive` times (10, 6, 0, 18, 6, 0) deg to (flexion,
//! abduction, twist, elbow, wrist flexion, wrist deviation). It makes the motion a strong,
//! near-instantaneous function of what the model hears (the strokes alone, a few frames each
//! at onsets, were too weak a signal for a small model to pick up).
//!
//! Idle motion, always present and all that moves in pauses: slow sway of hips, spine, neck and
//! head (sums of two sines per axis, 0.04-0.35 Hz, 0.3-3 deg), breathing in the shoulders and
//! chest (0.2-0.3 Hz, < 0.5 deg), and a slight forward lean while speaking.
//!
//! All arm parameters are soft-limited to +-85 deg (identity below 60), so the pose stays
//! anatomically plausible (within +-90 deg of neutral).

use super::analysis::{pick_onsets, Onset};
use super::speech::{index, uniform};
use anyhow::{anyhow, Result};
use glam::DQuat;
use std::f64::consts::PI;
use stylegestures::motion::bvh::Bvh;
use stylegestures::motion::rotation::{axis_quat, quat_to_euler, Axis};
use stylegestures_runtime::rng::Pcg32;

/// Which hand(s) gesture in a phrase.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Hands {
    Right,
    Left,
    Both,
}

impl Hands {
    pub fn name(self) -> &'static str {
        match self {
            Hands::Right => "right",
            Hands::Left => "left",
            Hands::Both => "both",
        }
    }

    fn uses(self, side: usize) -> bool {
        matches!(
            (self, side),
            (Hands::Both, _) | (Hands::Right, 0) | (Hands::Left, 1)
        )
    }
}

/// The shape of a phrase's strokes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StrokeShape {
    Beat,
    Sweep,
    Circle,
    Push,
}

impl StrokeShape {
    pub const ALL: [StrokeShape; 4] = [
        StrokeShape::Beat,
        StrokeShape::Sweep,
        StrokeShape::Circle,
        StrokeShape::Push,
    ];

    pub fn name(self) -> &'static str {
        match self {
            StrokeShape::Beat => "beat",
            StrokeShape::Sweep => "sweep",
            StrokeShape::Circle => "circle",
            StrokeShape::Push => "push",
        }
    }

    /// Kernel time constant (rise time to the peak), seconds.
    fn tau(self) -> f64 {
        match self {
            StrokeShape::Beat => 0.18,
            StrokeShape::Sweep => 0.22,
            StrokeShape::Circle => 0.26,
            StrokeShape::Push => 0.2,
        }
    }
}

/// How long before a phrase its hands start to rise, seconds (inside a 5-frame look-ahead at
/// 20 fps).
const ANTICIPATION_S: f64 = 0.2;
/// Degrees per unit of loudness drive, per arm parameter (see the module doc).
const DRIVE_DEG: ArmPose = [10.0, 6.0, 0.0, 18.0, 6.0, 0.0];

/// Extra ready-pose abduction per unit of extent above 1 (style variation), degrees.
const EXTENT_ABD_DEG: f64 = 25.0;

/// Arm parameters, degrees: shoulder flexion (forward), abduction (sideways), humeral twist,
/// extra elbow flexion, wrist flexion, wrist deviation.
type ArmPose = [f64; 6];
const FLEX: usize = 0;
const ABD: usize = 1;
const TWIST: usize = 2;
const ELBOW: usize = 3;
const WFLEX: usize = 4;
const WDEV: usize = 5;

/// One stroke placed by the generator.
#[derive(Clone, Debug, PartialEq)]
pub struct Stroke {
    /// The audio onset it is anchored to, seconds.
    pub onset_s: f64,
    /// Amplitude (0.15-1.4), from loudness.
    pub amplitude: f64,
    /// Peak loudness after the onset, dBFS.
    pub loudness_dbfs: f64,
}

/// The gesture facts of one phrase (ground truth for the manifest).
#[derive(Clone, Debug, PartialEq)]
pub struct PhraseGesture {
    pub hands: Hands,
    pub shape: StrokeShape,
    pub ready_pose_deg: [f64; 6],
    pub min_stroke_gap_s: f64,
    /// Style variation: gesture speed (stroke time constants divided by it) and spatial extent
    /// (shoulder flexion and abduction times it, more ready abduction); `None` without
    /// `vary_style`.
    pub style: Option<GestureStyle>,
    pub strokes: Vec<Stroke>,
}

/// A phrase's drawn gesture speed and extent (see the module doc).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GestureStyle {
    pub speed: f64,
    pub extent: f64,
}

impl GestureStyle {
    const NEUTRAL: GestureStyle = GestureStyle {
        speed: 1.0,
        extent: 1.0,
    };

    /// Scales the shoulder flexion and abduction of `pose` by the extent (how far the upper
    /// arm reaches out from the body).
    fn widen(self, mut pose: ArmPose) -> ArmPose {
        pose[FLEX] *= self.extent;
        pose[ABD] *= self.extent;
        pose
    }
}

/// The audio facts the generator needs, per motion frame.
pub struct AudioTrack<'a> {
    pub loud_db: &'a [f64],
    pub strength: &'a [f64],
    pub noise_db: f64,
}

/// Soft limit: identity up to `knee`, then a tanh approach to `lim` (C1 at the knee).
fn soft_limit(x: f64, knee: f64, lim: f64) -> f64 {
    let a = x.abs();
    if a <= knee {
        return x;
    }
    let r = lim - knee;
    x.signum() * (knee + r * ((a - knee) / r).tanh())
}

/// Two cascaded one-pole low-passes (time constant `tau_s` each) over `x`, in place.
fn smooth2(x: &mut [f64], tau_s: f64, fps: f64) {
    let alpha = 1.0 - (-1.0 / (tau_s * fps)).exp();
    for _ in 0..2 {
        let mut y = x.first().copied().unwrap_or(0.0);
        for v in x.iter_mut() {
            y += alpha * (*v - y);
            *v = y;
        }
    }
}

/// The stroke kernel: 0 for d <= 0, peak 1 at d = tau.
fn kernel(d: f64, tau: f64) -> f64 {
    if d <= 0.0 {
        return 0.0;
    }
    let u = d / tau;
    u * u * (2.0 * (1.0 - u)).exp()
}

/// Sum of two sines with random frequencies in [f_lo, f_hi] and phases; amplitude `amp`.
struct Sway {
    f: [f64; 2],
    ph: [f64; 2],
    amp: f64,
}

impl Sway {
    fn new(rng: &mut Pcg32, f_lo: f64, f_hi: f64, amp: f64) -> Self {
        Sway {
            f: [uniform(rng, f_lo, f_hi), uniform(rng, f_lo, f_hi)],
            ph: [uniform(rng, 0.0, 2.0 * PI), uniform(rng, 0.0, 2.0 * PI)],
            amp: amp * uniform(rng, 0.6, 1.0),
        }
    }

    fn at(&self, t: f64) -> f64 {
        self.amp
            * 0.5
            * ((2.0 * PI * self.f[0] * t + self.ph[0]).sin()
                + (2.0 * PI * self.f[1] * t + self.ph[1]).sin())
    }
}

fn joint(skel: &Bvh, name: &str) -> Result<usize> {
    skel.joint_index(name)
        .ok_or_else(|| anyhow!("skeleton has no joint '{name}'"))
}

/// Draws a phrase's gesture choices (the style draws come last, and only with `vary_style`).
fn choose(rng: &mut Pcg32, vary_style: bool) -> PhraseGesture {
    let u = rng.uniform();
    let hands = if u < 0.4 {
        Hands::Right
    } else if u < 0.65 {
        Hands::Left
    } else {
        Hands::Both
    };
    let shape = StrokeShape::ALL[index(rng, 4)];
    let ready_pose_deg = [
        uniform(rng, 8.0, 30.0),
        uniform(rng, 0.0, 14.0),
        uniform(rng, 0.0, 20.0),
        uniform(rng, 35.0, 70.0),
        uniform(rng, -5.0, 10.0),
        uniform(rng, -5.0, 5.0),
    ];
    let min_stroke_gap_s = uniform(rng, 0.3, 0.6);
    let style = vary_style.then(|| GestureStyle {
        speed: uniform(rng, 0.5f64.ln(), 2.0f64.ln()).exp(),
        extent: uniform(rng, 0.5, 1.6),
    });
    let st = style.unwrap_or(GestureStyle::NEUTRAL);
    let mut ready = st.widen(ready_pose_deg);
    if style.is_some() {
        // Wide gestures also hold the elbows out from the body.
        ready[ABD] = (ready[ABD] + EXTENT_ABD_DEG * (st.extent - 1.0)).max(0.0);
    }
    PhraseGesture {
        hands,
        shape,
        ready_pose_deg: ready,
        min_stroke_gap_s: min_stroke_gap_s / st.speed,
        style,
        strokes: Vec::new(),
    }
}

/// Stroke displacement of the arm parameters for `shape` at kernel time `d`, amplitude `a`,
/// with kernel time constant `tau`.
fn stroke_delta(shape: StrokeShape, d: f64, a: f64, tau: f64) -> ArmPose {
    let p = kernel(d, tau);
    let mut out = [0.0; 6];
    match shape {
        StrokeShape::Beat => {
            out[ELBOW] = 24.0 * a * p;
            out[WFLEX] = 14.0 * a * kernel(d - 0.03, tau);
            out[FLEX] = 4.0 * a * p;
        }
        StrokeShape::Sweep => {
            out[ABD] = 22.0 * a * p;
            out[ELBOW] = -10.0 * a * p;
            out[TWIST] = 18.0 * a * p;
        }
        StrokeShape::Circle => {
            let th = 2.0 * PI * d / (4.0 * tau);
            out[FLEX] = 14.0 * a * p * th.sin();
            out[ABD] = 10.0 * a * p * (1.0 - th.cos());
            out[ELBOW] = 8.0 * a * p;
        }
        StrokeShape::Push => {
            out[FLEX] = 26.0 * a * p;
            out[ELBOW] = -22.0 * a * p;
            out[WFLEX] = -10.0 * a * p;
        }
    }
    out
}

/// Generates the motion: `phrases` are (start, end) seconds, `frames` at `fps`.
pub fn generate(
    skel: &Bvh,
    phrases: &[(f64, f64)],
    audio: &AudioTrack,
    fps: f64,
    frames: usize,
    vary_style: bool,
    rng: &mut Pcg32,
) -> Result<(Bvh, Vec<PhraseGesture>)> {
    let nc = skel.num_channels;
    let neutral: Vec<f64> = if skel.frames() > 0 {
        skel.frame(0).to_vec()
    } else {
        vec![0.0; nc]
    };
    let hips = joint(skel, "Hips")?;
    let spine = [
        joint(skel, "Spine")?,
        joint(skel, "Spine1")?,
        joint(skel, "Spine2")?,
        joint(skel, "Spine3")?,
    ];
    let neck = joint(skel, "Neck")?;
    let neck1 = joint(skel, "Neck1")?;
    let head = joint(skel, "Head")?;
    // side 0 = right, 1 = left
    let shoulder = [joint(skel, "RightShoulder")?, joint(skel, "LeftShoulder")?];
    let arm = [joint(skel, "RightArm")?, joint(skel, "LeftArm")?];
    let forearm = [joint(skel, "RightForeArm")?, joint(skel, "LeftForeArm")?];
    let hand = [joint(skel, "RightHand")?, joint(skel, "LeftHand")?];
    let t_of = |i: usize| i as f64 / fps;
    let frame_of = |t: f64| ((t * fps).round().max(0.0) as usize).min(frames);

    // Per-phrase choices.
    let mut gestures: Vec<PhraseGesture> =
        phrases.iter().map(|_| choose(rng, vary_style)).collect();

    // Ready-pose targets and activation per side.
    let mut target = [vec![[0f64; 6]; frames], vec![[0f64; 6]; frames]];
    let mut act = [vec![0f64; frames], vec![0f64; frames]];
    for side in 0..2 {
        let mut last: Option<(usize, ArmPose)> = None; // end frame of the last interval
        for (&(s, e), g) in phrases.iter().zip(&gestures) {
            if !g.hands.uses(side) {
                continue;
            }
            let a = frame_of(s - ANTICIPATION_S);
            let b = frame_of(e + 0.2);
            if let Some((le, pose)) = last {
                if a > le && t_of(a - le) < 0.5 {
                    for f in le..a {
                        target[side][f] = pose;
                        act[side][f] = 1.0;
                    }
                }
            }
            for f in a..b {
                target[side][f] = g.ready_pose_deg;
                act[side][f] = 1.0;
            }
            last = Some((b, g.ready_pose_deg));
        }
        for k in 0..6 {
            let mut ch: Vec<f64> = target[side].iter().map(|p| p[k]).collect();
            smooth2(&mut ch, 0.07, fps);
            for (p, v) in target[side].iter_mut().zip(ch) {
                p[k] = v;
            }
        }
        smooth2(&mut act[side], 0.07, fps);
    }

    // Loudness drive (see the module doc).
    let drive_floor = audio.noise_db + 12.0;
    let mut drive: Vec<f64> = (0..frames)
        .map(|f| {
            let l = audio.loud_db.get(f).copied().unwrap_or(-100.0);
            ((l - drive_floor) / 25.0).clamp(0.0, 1.0)
        })
        .collect();
    smooth2(&mut drive, 0.05, fps);

    // Strokes at onsets.
    let mut delta = [vec![[0f64; 6]; frames], vec![[0f64; 6]; frames]];
    let mut nod = vec![0f64; frames];
    for (&(s, e), g) in phrases.iter().zip(gestures.iter_mut()) {
        let gap = ((g.min_stroke_gap_s * fps).round() as usize).max(1);
        let onsets: Vec<Onset> = pick_onsets(
            audio.loud_db,
            audio.strength,
            audio.noise_db,
            frame_of(s - 0.05)..frame_of(e),
            gap,
        );
        let scale = uniform(rng, 0.8, 1.2);
        let st = g.style.unwrap_or(GestureStyle::NEUTRAL);
        let tau = g.shape.tau() / st.speed;
        for o in onsets {
            let amp =
                ((o.loudness_db + 42.0) / 30.0).clamp(0.15, 1.0) * scale * uniform(rng, 0.85, 1.15);
            let onset_s = t_of(o.frame);
            let t0 = onset_s + 0.03 - tau;
            let fa = frame_of(t0);
            let fb = frame_of(t0 + 12.0 * tau);
            for f in fa..fb {
                let d = t_of(f) - t0;
                let dv = st.widen(stroke_delta(g.shape, d, amp, tau));
                for (side, d_side) in delta.iter_mut().enumerate() {
                    if g.hands.uses(side) {
                        if let Some(cell) = d_side.get_mut(f) {
                            for (c, v) in cell.iter_mut().zip(dv) {
                                *c += v;
                            }
                        }
                    }
                }
                if let Some(n) = nod.get_mut(f) {
                    *n += 3.0 * amp * kernel(d, tau);
                }
            }
            g.strokes.push(Stroke {
                onset_s,
                amplitude: amp,
                loudness_dbfs: o.loudness_db,
            });
        }
    }

    // Idle sway and breathing.
    let sway_spine_z = Sway::new(rng, 0.04, 0.2, 0.7);
    let sway_spine_x = Sway::new(rng, 0.04, 0.2, 0.4);
    let sway_spine_y = Sway::new(rng, 0.04, 0.15, 0.6);
    let sway_head_y = Sway::new(rng, 0.04, 0.15, 3.0);
    let sway_head_x = Sway::new(rng, 0.08, 0.35, 1.2);
    let sway_head_z = Sway::new(rng, 0.05, 0.25, 1.0);
    let sway_hips_y = Sway::new(rng, 0.03, 0.1, 1.0);
    let sway_hips_x = Sway::new(rng, 0.03, 0.1, 0.8); // cm
                                                      // Small drifts on the axes the gestures do not drive, so that no channel is exactly
                                                      // constant (real motion capture never is, and a flow cannot model a constant feature).
    let drift: [[Sway; 4]; 2] =
        core::array::from_fn(|_| core::array::from_fn(|_| Sway::new(rng, 0.05, 0.3, 1.5)));
    let breath_hz = uniform(rng, 0.2, 0.3);
    let breath_ph = uniform(rng, 0.0, 2.0 * PI);
    let mut lean: Vec<f64> = (0..frames).map(|f| act[0][f].max(act[1][f])).collect();
    smooth2(&mut lean, 0.3, fps);

    let mut motion = Vec::with_capacity(frames * nc);
    let mut row = neutral.clone();
    let set_joint = |row: &mut [f64], j: usize, q: DQuat| {
        if let (Some(order), Some(cols)) =
            (skel.rotation_order(j), skel.joints[j].rotation_columns())
        {
            let e = quat_to_euler(q, order);
            for k in 0..3 {
                if let Some(v) = row.get_mut(cols[k]) {
                    *v = e[k];
                }
            }
        }
    };
    let neutral_q = |j: usize| skel.joint_rotation(0, j).unwrap_or(DQuat::IDENTITY);
    let rot_zxy = |z: f64, x: f64, y: f64| {
        axis_quat(Axis::Z, z) * axis_quat(Axis::X, x) * axis_quat(Axis::Y, y)
    };
    for f in 0..frames {
        let t = t_of(f);
        row.copy_from_slice(&neutral);
        let breath = (2.0 * PI * breath_hz * t + breath_ph).sin();
        // Hips: yaw sway and a lateral weight shift.
        if let Some(&c) = skel.joints[hips].position_columns().first() {
            if let Some(v) = row.get_mut(c) {
                *v += sway_hips_x.at(t);
            }
        }
        set_joint(
            &mut row,
            hips,
            neutral_q(hips) * axis_quat(Axis::Y, sway_hips_y.at(t)),
        );
        for (k, &j) in spine.iter().enumerate() {
            let lean_x = if k == 2 { 1.5 * lean[f] } else { 0.0 };
            let breath_x = if k == 2 { 0.3 * breath } else { 0.0 };
            let q = neutral_q(j)
                * rot_zxy(
                    sway_spine_z.at(t),
                    sway_spine_x.at(t) + lean_x + breath_x,
                    sway_spine_y.at(t),
                );
            set_joint(&mut row, j, q);
        }
        set_joint(
            &mut row,
            neck,
            neutral_q(neck)
                * rot_zxy(
                    0.3 * sway_head_z.at(t),
                    0.3 * sway_head_x.at(t),
                    0.3 * sway_head_y.at(t),
                ),
        );
        set_joint(
            &mut row,
            neck1,
            neutral_q(neck1)
                * rot_zxy(
                    0.3 * sway_head_z.at(t),
                    0.3 * sway_head_x.at(t) + 0.5 * nod[f],
                    0.3 * sway_head_y.at(t),
                ),
        );
        set_joint(
            &mut row,
            head,
            neutral_q(head)
                * rot_zxy(
                    0.4 * sway_head_z.at(t),
                    0.4 * sway_head_x.at(t) + nod[f],
                    0.4 * sway_head_y.at(t),
                ),
        );
        for side in 0..2 {
            let sgn = if side == 0 { 1.0 } else { -1.0 };
            let a = act[side][f];
            let mut p = [0f64; 6];
            for k in 0..6 {
                let offset = delta[side][f][k] + DRIVE_DEG[k] * drive[f];
                p[k] = soft_limit(target[side][f][k] + a * offset, 60.0, 85.0);
            }
            // Shoulder: breathing lift.
            set_joint(
                &mut row,
                shoulder[side],
                neutral_q(shoulder[side])
                    * axis_quat(Axis::Z, sgn * 0.4 * breath)
                    * axis_quat(Axis::X, drift[side][0].at(t))
                    * axis_quat(Axis::Y, drift[side][1].at(t)),
            );
            // Upper arm: flexion about X and abduction about Z in the parent frame, twist about
            // the bone (local X).
            let pre = axis_quat(Axis::X, -p[FLEX]) * axis_quat(Axis::Z, -sgn * p[ABD]);
            set_joint(
                &mut row,
                arm[side],
                pre * neutral_q(arm[side]) * axis_quat(Axis::X, sgn * p[TWIST]),
            );
            set_joint(
                &mut row,
                forearm[side],
                neutral_q(forearm[side])
                    * axis_quat(Axis::Y, sgn * p[ELBOW])
                    * axis_quat(Axis::X, drift[side][2].at(t))
                    * axis_quat(Axis::Z, drift[side][3].at(t)),
            );
            set_joint(
                &mut row,
                hand[side],
                neutral_q(hand[side])
                    * axis_quat(Axis::Y, sgn * p[WFLEX])
                    * axis_quat(Axis::Z, sgn * p[WDEV]),
            );
        }
        motion.extend_from_slice(&row);
    }
    let bvh = Bvh {
        joints: skel.joints.clone(),
        frame_time: 1.0 / fps,
        num_channels: nc,
        motion,
    };
    Ok((bvh, gestures))
}

/// Adds white Gaussian noise of `sigma_deg` to every rotation channel of every frame (the
/// jitter of a motion-capture solve), from its own random stream.
pub fn add_measurement_noise(bvh: &mut Bvh, sigma_deg: f64, rng: &mut Pcg32) {
    if sigma_deg <= 0.0 || bvh.num_channels == 0 {
        return;
    }
    let cols: Vec<usize> = (0..bvh.joints.len())
        .filter_map(|j| bvh.joints[j].rotation_columns())
        .flatten()
        .collect();
    let mut spare = None;
    for row in bvh.motion.chunks_mut(bvh.num_channels) {
        for &c in &cols {
            if let Some(v) = row.get_mut(c) {
                *v += sigma_deg * rng.normal(&mut spare) as f64;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kernel_and_limit() {
        assert_eq!(kernel(-1.0, 0.1), 0.0);
        assert!((kernel(0.1, 0.1) - 1.0).abs() < 1e-12);
        assert!(kernel(0.3, 0.1) < 0.2);
        assert_eq!(soft_limit(30.0, 60.0, 85.0), 30.0);
        assert!(soft_limit(500.0, 60.0, 85.0) < 85.0);
        assert!(soft_limit(-500.0, 60.0, 85.0) > -85.0);
    }
}
