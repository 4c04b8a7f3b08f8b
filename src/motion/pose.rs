//! The pose layout between BVH motion and feature matrices, and the motion preprocessing steps
//! (decimation, hip-centring, mirroring).
//!
//! Feature layout (as the reference StyleGestures data pipeline): the selected joints in
//! **reverse** order of their appearance in the BVH hierarchy, each as the (x, y, z) of its local
//! rotation as a rotation vector (exponential map, radians), unrolled over time.

use crate::motion::bvh::{base_name, Bvh, Channel};
use crate::motion::rotation::{
    euler_to_quat, expmap_to_quat, mirror_quat, quat_to_euler, quat_to_expmap, unroll_expmaps, Axis,
};
use anyhow::{anyhow, bail, Result};

/// The 15 upper-body joints of the GENEA / Trinity skeleton used by StyleGestures.
pub const GENEA_JOINTS: [&str; 15] = [
    "Spine",
    "Spine1",
    "Spine2",
    "Spine3",
    "Neck",
    "Neck1",
    "Head",
    "RightShoulder",
    "RightArm",
    "RightForeArm",
    "RightHand",
    "LeftShoulder",
    "LeftArm",
    "LeftForeArm",
    "LeftHand",
];

/// The reference's full-body joints (its `fullbody=True` selection); the root joins them,
/// with its travel coded as in [`crate::motion::root`]. Skeletons without the `ToeBase`
/// joints (as the demo speaker's) use the other 18.
pub const FULL_BODY_JOINTS: [&str; 20] = [
    "Spine",
    "Spine1",
    "Neck",
    "Head",
    "RightShoulder",
    "RightArm",
    "RightForeArm",
    "RightHand",
    "LeftShoulder",
    "LeftArm",
    "LeftForeArm",
    "LeftHand",
    "RightUpLeg",
    "RightLeg",
    "RightFoot",
    "RightToeBase",
    "LeftUpLeg",
    "LeftLeg",
    "LeftFoot",
    "LeftToeBase",
];

/// Which joints of a skeleton make up the pose features, in feature order.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PoseLayout {
    /// Indices into `Bvh::joints`, in feature order.
    pub joints: Vec<usize>,
    /// The joints' names as in the BVH file (same order as `joints`).
    pub names: Vec<String>,
}

impl PoseLayout {
    /// The reference order: the joints called `names` (matched by [`Bvh::joint_index`], so a
    /// `mixamorig:` style prefix is allowed) in reverse order of their appearance in the
    /// hierarchy. Errors if any is missing (naming all missing ones) or has no 3-axis rotation.
    pub fn reference_order(bvh: &Bvh, names: &[&str]) -> Result<PoseLayout> {
        let missing: Vec<&str> = names
            .iter()
            .copied()
            .filter(|n| bvh.joint_index(n).is_none())
            .collect();
        if !missing.is_empty() {
            bail!("skeleton lacks the joint(s) {}", missing.join(", "));
        }
        Self::reference_order_present(bvh, names)
    }

    /// As [`PoseLayout::reference_order`], but joints missing from the skeleton are skipped
    /// ("those present"). The result may be empty.
    pub fn reference_order_present(bvh: &Bvh, names: &[&str]) -> Result<PoseLayout> {
        let mut idx: Vec<usize> = names.iter().filter_map(|n| bvh.joint_index(n)).collect();
        idx.sort_unstable();
        idx.dedup();
        idx.reverse();
        Self::from_indices(bvh, idx)
    }

    /// A layout from explicit joint indices (kept in the given order); each joint must exist and
    /// have three rotation channels about distinct axes.
    pub fn from_indices(bvh: &Bvh, joints: Vec<usize>) -> Result<PoseLayout> {
        let mut names = Vec::with_capacity(joints.len());
        for &j in &joints {
            let jt = bvh
                .joints
                .get(j)
                .ok_or_else(|| anyhow!("joint index {j} out of range"))?;
            if jt.rotation_order().is_none() {
                bail!(
                    "joint '{}' does not have three rotation channels about distinct axes",
                    jt.name
                );
            }
            names.push(jt.name.clone());
        }
        Ok(PoseLayout { joints, names })
    }

    /// Number of joints.
    pub fn len(&self) -> usize {
        self.joints.len()
    }

    pub fn is_empty(&self) -> bool {
        self.joints.is_empty()
    }

    /// Feature dimension: 3 per joint.
    pub fn dim(&self) -> usize {
        3 * self.joints.len()
    }

    /// Column names, e.g. "Head.x", "Head.y", "Head.z", ... (joint names as in the file).
    pub fn feature_names(&self) -> Vec<String> {
        self.names
            .iter()
            .flat_map(|n| ["x", "y", "z"].into_iter().map(move |a| format!("{n}.{a}")))
            .collect()
    }

    fn check(&self, bvh: &Bvh) -> Result<Vec<([usize; 3], [Axis; 3])>> {
        self.joints
            .iter()
            .map(|&j| {
                let jt = bvh
                    .joints
                    .get(j)
                    .ok_or_else(|| anyhow!("layout joint index {j} out of range"))?;
                let cols = jt.rotation_columns();
                let order = jt.rotation_order();
                match (cols, order) {
                    (Some(c), Some(o)) if c.iter().all(|&x| x < bvh.num_channels) => Ok((c, o)),
                    _ => bail!("joint '{}' does not have three rotation channels", jt.name),
                }
            })
            .collect()
    }
}

/// Pose features: frames x (3 * joints) rotation vectors (radians), row-major, each joint's
/// sequence unrolled over time (see [`unroll_expmaps`]).
pub fn bvh_to_features(bvh: &Bvh, layout: &PoseLayout) -> Result<Vec<f64>> {
    let cols = layout.check(bvh)?;
    let frames = bvh.frames();
    let dim = layout.dim();
    let mut out = vec![0.0; frames * dim];
    let mut seq = vec![[0.0f64; 3]; frames];
    for (ji, (c, order)) in cols.iter().enumerate() {
        for (f, s) in seq.iter_mut().enumerate() {
            let row = bvh.frame(f);
            let angles = [row[c[0]], row[c[1]], row[c[2]]];
            *s = quat_to_expmap(euler_to_quat(angles, *order));
        }
        unroll_expmaps(&mut seq);
        for (f, s) in seq.iter().enumerate() {
            out[f * dim + 3 * ji..f * dim + 3 * ji + 3].copy_from_slice(s);
        }
    }
    Ok(out)
}

/// Motion from pose features: a BVH with `template`'s skeleton (its frames, if any, are not
/// used), `features.len() / (3 * joints)` frames at `frame_time`; the selected joints' rotation
/// channels come from the features (converted to each joint's Euler order), every other channel
/// from `constant_frame` (one value per channel, e.g. [`constant_frame`]).
pub fn features_to_bvh(
    template: &Bvh,
    layout: &PoseLayout,
    constant_frame: &[f64],
    features: &[f64],
    frame_time: f64,
) -> Result<Bvh> {
    let cols = layout.check(template)?;
    let nc = template.num_channels;
    if constant_frame.len() != nc {
        bail!(
            "constant frame has {} values, the skeleton has {nc} channels",
            constant_frame.len()
        );
    }
    let dim = layout.dim();
    if dim == 0 {
        bail!("pose layout has no joints");
    }
    if !features.len().is_multiple_of(dim) {
        bail!(
            "feature length {} is not a multiple of the feature dimension {dim}",
            features.len()
        );
    }
    if !(frame_time > 0.0 && frame_time.is_finite()) {
        bail!("frame time must be positive, got {frame_time}");
    }
    if let Some(i) = features.iter().position(|v| !v.is_finite()) {
        bail!("feature value {i} is not finite");
    }
    let frames = features.len() / dim;
    let mut motion = Vec::with_capacity(frames * nc);
    for f in 0..frames {
        let start = motion.len();
        motion.extend_from_slice(constant_frame);
        let row = &mut motion[start..start + nc];
        let feat = &features[f * dim..(f + 1) * dim];
        for (ji, (c, order)) in cols.iter().enumerate() {
            let v = [feat[3 * ji], feat[3 * ji + 1], feat[3 * ji + 2]];
            let e = quat_to_euler(expmap_to_quat(v), *order);
            for k in 0..3 {
                row[c[k]] = e[k];
            }
        }
    }
    Ok(Bvh {
        joints: template.joints.clone(),
        frame_time,
        num_channels: nc,
        motion,
    })
}

/// The value used for channels that are not pose features when writing motion back: the
/// **first frame** of `bvh` (zeros when it has no frames). Apply it after [`hip_centric`] to get
/// a zero root.
pub fn constant_frame(bvh: &Bvh) -> Vec<f64> {
    if bvh.frames() == 0 {
        vec![0.0; bvh.num_channels]
    } else {
        bvh.frame(0).to_vec()
    }
}

/// Columns of a row-major `frames x dim` matrix whose values never differ from the first row by
/// more than `tol` ("constant channels", which the pipeline drops).
pub fn constant_columns(data: &[f64], dim: usize, tol: f64) -> Vec<bool> {
    if dim == 0 {
        return Vec::new();
    }
    let mut out = vec![true; dim];
    let Some(first) = data.get(..dim) else {
        return out;
    };
    for row in data.chunks_exact(dim) {
        for (k, (&v, &v0)) in row.iter().zip(first).enumerate() {
            if (v - v0).abs() > tol {
                out[k] = false;
            }
        }
    }
    out
}

/// Keep every k-th frame, k = source fps / `target_fps`. Rates that are not an integer multiple
/// of the target (within 0.1 %) are rejected. The source fps is 1 / frame_time, so e.g. a frame
/// time of 0.0083333 counts as 120 fps. The result's frame time is `1 / target_fps`.
pub fn decimate(bvh: &Bvh, target_fps: f64) -> Result<Bvh> {
    if !(target_fps > 0.0 && target_fps.is_finite()) {
        bail!("target frame rate must be positive, got {target_fps}");
    }
    let src = bvh.fps();
    if src <= 0.0 || !src.is_finite() {
        bail!(
            "motion has no valid frame rate (frame time {})",
            bvh.frame_time
        );
    }
    let ratio = src / target_fps;
    let k = ratio.round();
    if k < 1.0 || (ratio - k).abs() > 1e-3 * k {
        bail!(
            "cannot decimate {src:.3} fps to {target_fps} fps: the ratio {ratio:.4} is not an integer"
        );
    }
    let k = k as usize;
    let nc = bvh.num_channels;
    let mut motion = Vec::with_capacity(bvh.frames() / k * nc + nc);
    for f in (0..bvh.frames()).step_by(k) {
        motion.extend_from_slice(bvh.frame(f));
    }
    Ok(Bvh {
        joints: bvh.joints.clone(),
        frame_time: 1.0 / target_fps,
        num_channels: nc,
        motion,
    })
}

/// Set the root joint's position and rotation channels to zero in every frame.
pub fn hip_centric(bvh: &mut Bvh) {
    zero_root_channels(bvh, |_| true);
}

/// Set the root joint's position channels to zero in every frame, keeping its rotation: for
/// a pose that lists the root among its joints (the body's sway about the hips is then part
/// of the motion the model learns, as the legs are when listed).
pub fn root_at_origin(bvh: &mut Bvh) {
    zero_root_channels(bvh, Channel::is_position);
}

fn zero_root_channels(bvh: &mut Bvh, which: impl Fn(Channel) -> bool) {
    let cols: Vec<usize> = match bvh.joints.first() {
        Some(root) => (0..root.channels.len())
            .filter(|&k| which(root.channels[k]))
            .map(|k| root.channel_start + k)
            .collect(),
        None => return,
    };
    let nc = bvh.num_channels;
    if nc == 0 {
        return;
    }
    for row in bvh.motion.chunks_exact_mut(nc) {
        for &c in &cols {
            if let Some(v) = row.get_mut(c) {
                *v = 0.0;
            }
        }
    }
}

/// The left/right counterpart of a joint name, if the name has a recognised side marker:
/// prefixes "Left"/"Right", "left"/"right", "L"/"R" followed by an upper-case letter (CMU's
/// "LHipJoint"), suffixes ".L"/".R", "_L"/"_R" (after any ':' namespace prefix, which is kept).
pub fn mirror_name(name: &str) -> Option<String> {
    let base = base_name(name);
    let prefix = &name[..name.len() - base.len()];
    let swapped = if let Some(r) = base.strip_prefix("Left") {
        format!("Right{r}")
    } else if let Some(r) = base.strip_prefix("Right") {
        format!("Left{r}")
    } else if let Some(r) = base.strip_prefix("left") {
        format!("right{r}")
    } else if let Some(r) = base.strip_prefix("right") {
        format!("left{r}")
    } else if let Some(r) = base.strip_suffix(".L") {
        format!("{r}.R")
    } else if let Some(r) = base.strip_suffix(".R") {
        format!("{r}.L")
    } else if let Some(r) = base.strip_suffix("_L") {
        format!("{r}_R")
    } else if let Some(r) = base.strip_suffix("_R") {
        format!("{r}_L")
    } else {
        let mut ch = base.chars();
        match (ch.next(), ch.next()) {
            (Some('L'), Some(c)) if c.is_ascii_uppercase() => format!("R{}", &base[1..]),
            (Some('R'), Some(c)) if c.is_ascii_uppercase() => format!("L{}", &base[1..]),
            _ => return None,
        }
    };
    Some(format!("{prefix}{swapped}"))
}

/// Mirror the motion across the character's YZ plane (X reflected): the channel data of each
/// left/right joint pair (see [`mirror_name`]; a joint whose counterpart is not in the skeleton
/// is mirrored in place) is swapped, Euler X angles are kept, Y and Z angles negated, and every
/// Xposition channel (the root's, and any other joint's) negated. The skeleton (offsets) is
/// unchanged. Mirroring twice is the identity.
///
/// Paired joints must have the same set of channels; if their rotation orders differ the
/// rotation is converted (through the mirrored rotation matrix) to the receiving joint's order.
pub fn mirror(bvh: &Bvh) -> Result<Bvh> {
    let nc = bvh.num_channels;
    let partner: Vec<usize> = bvh
        .joints
        .iter()
        .enumerate()
        .map(|(i, j)| {
            mirror_name(&j.name)
                .and_then(|n| bvh.joints.iter().position(|o| o.name == n))
                .unwrap_or(i)
        })
        .collect();
    // Check pairs.
    for (i, &p) in partner.iter().enumerate() {
        let (a, b) = (&bvh.joints[i], &bvh.joints[p]);
        let mut ca = a.channels.clone();
        let mut cb = b.channels.clone();
        ca.sort_by_key(|c| c.name());
        cb.sort_by_key(|c| c.name());
        if ca != cb {
            bail!(
                "cannot mirror: joints '{}' and '{}' have different channels",
                a.name,
                b.name
            );
        }
        if a.channel_start + a.channels.len() > nc {
            bail!("joint '{}' channels out of range", a.name);
        }
    }
    let mut out = bvh.clone();
    for f in 0..bvh.frames() {
        let src = bvh.frame(f);
        let dst = out.frame_mut(f);
        for (i, &p) in partner.iter().enumerate() {
            let (a, b) = (&bvh.joints[i], &bvh.joints[p]);
            // Positions: copy by type, X negated.
            for (k, &c) in a.channels.iter().enumerate() {
                if c.is_position() {
                    let Some(sc) = b.channel_index(c) else {
                        continue;
                    };
                    let v = src[sc];
                    dst[a.channel_start + k] = if c == Channel::Xposition { -v } else { v };
                }
            }
            // Rotations.
            let rots_a: Vec<(usize, Channel)> = a
                .channels
                .iter()
                .enumerate()
                .filter(|(_, c)| c.is_rotation())
                .map(|(k, &c)| (k, c))
                .collect();
            if rots_a.is_empty() {
                continue;
            }
            match (a.rotation_order(), b.rotation_order()) {
                (Some(oa), Some(ob)) if oa != ob => {
                    let cb = b
                        .rotation_columns()
                        .ok_or_else(|| anyhow!("joint '{}' rotation channels", b.name))?;
                    let q = euler_to_quat([src[cb[0]], src[cb[1]], src[cb[2]]], ob);
                    let e = quat_to_euler(mirror_quat(q), oa);
                    let ca = a
                        .rotation_columns()
                        .ok_or_else(|| anyhow!("joint '{}' rotation channels", a.name))?;
                    for k in 0..3 {
                        dst[ca[k]] = e[k];
                    }
                }
                _ => {
                    // Same order (or fewer than three rotations): per channel, X kept, Y/Z negated.
                    for (k, c) in rots_a {
                        let Some(sc) = b.channel_index(c) else {
                            continue;
                        };
                        let v = src[sc];
                        dst[a.channel_start + k] = if c == Channel::Xrotation { v } else { -v };
                    }
                }
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn asset() -> Bvh {
        let p = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/genea_upper_body.bvh");
        Bvh::from_file(p).expect("asset")
    }

    #[test]
    fn names_mirror() {
        assert_eq!(mirror_name("LeftArm").as_deref(), Some("RightArm"));
        assert_eq!(
            mirror_name("mixamorig:RightHand").as_deref(),
            Some("mixamorig:LeftHand")
        );
        assert_eq!(mirror_name("LHipJoint").as_deref(), Some("RHipJoint"));
        assert_eq!(mirror_name("shoulder.L").as_deref(), Some("shoulder.R"));
        assert_eq!(mirror_name("LowerBack"), None);
        assert_eq!(mirror_name("Hips"), None);
    }

    #[test]
    fn asset_layout_and_roundtrip() {
        let b = asset();
        let l = PoseLayout::reference_order(&b, &GENEA_JOINTS).expect("layout");
        assert_eq!(l.len(), 15);
        assert_eq!(l.names[0], "LeftHand");
        assert_eq!(l.names[14], "Spine");
        assert_eq!(l.feature_names()[0], "LeftHand.x");
        let f = bvh_to_features(&b, &l).expect("features");
        assert_eq!(f.len(), b.frames() * 45);
        let mut c = b.clone();
        hip_centric(&mut c);
        let cf = constant_frame(&c);
        let back = features_to_bvh(&b, &l, &cf, &f, b.frame_time).expect("back");
        let f2 = bvh_to_features(&back, &l).expect("features again");
        for (x, y) in f.iter().zip(&f2) {
            assert!((x - y).abs() < 1e-9);
        }
        assert!(PoseLayout::reference_order(&b, &["Spine", "Tail", "Wing"])
            .unwrap_err()
            .to_string()
            .contains("Tail, Wing"));
        let m = mirror(&b).expect("mirror");
        assert_eq!(mirror(&m).expect("mirror"), b);
    }

    #[test]
    fn decimation_rules() {
        let b = asset(); // 60 fps
        let d = decimate(&b, 20.0).expect("60 -> 20");
        assert_eq!(d.frames(), b.frames().div_ceil(3));
        assert_eq!(d.frame(1), b.frame(3));
        assert!(decimate(&b, 25.0).is_err());
    }

    #[test]
    fn constant_cols() {
        let d = [1.0, 2.0, 1.0, 3.0];
        assert_eq!(constant_columns(&d, 2, 1e-9), vec![true, false]);
    }
}
