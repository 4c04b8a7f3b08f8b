//! Poses (exponential-map features) to BVH text with the model's skeleton.

use crate::flow::synthesis::Poses;
use crate::motion::bvh::Bvh;
use crate::motion::pose::{features_to_bvh, PoseLayout};
use crate::motion::root::{RootChannels, RootIntegrator};
use anyhow::{bail, Context, Result};
use stylegestures_runtime::Model;
use stylegestures_weights::RootMotion;

/// BVH text of `poses`, at the model's frame rate, on the skeleton stored in the model.
pub fn poses_to_bvh(model: &Model<'_>, poses: &Poses) -> Result<String> {
    Ok(poses_to_motion(model, poses)?.to_bvh_string())
}

/// `poses` as motion (Euler channels), at the model's frame rate, on the model's skeleton.
pub fn poses_to_motion(model: &Model<'_>, poses: &Poses) -> Result<Bvh> {
    let features: Vec<f64> = poses.features.iter().map(|&v| v as f64).collect();
    MotionWriter::new(model)?.motion(&features)
}

/// A full-body model's root travel, integrated frame by frame into world position and heading.
struct RootWriter {
    coding: RootMotion,
    channels: RootChannels,
    integrator: RootIntegrator,
}

/// Turns pose features into motion on the model's skeleton, any number of frames at a time
/// (a stream of single frames gives what one call on all does). A full-body model's root
/// travel is integrated across calls, starting at the origin facing +Z.
pub struct MotionWriter {
    pub template: Bvh,
    layout: PoseLayout,
    constant: Vec<f64>,
    frame_time: f64,
    root: Option<RootWriter>,
}

impl MotionWriter {
    pub fn new(model: &Model<'_>) -> Result<MotionWriter> {
        let Some(sk) = model.blob().skeleton.as_ref() else {
            bail!("the model has no skeleton; use --raw-out, or import it with --skeleton");
        };
        let template = Bvh::parse_hierarchy(sk.hierarchy).context("model skeleton")?;
        let joints = sk
            .pose_joints
            .split('\n')
            .map(|n| {
                template
                    .joint_index(n)
                    .with_context(|| format!("model skeleton has no joint {n}"))
            })
            .collect::<Result<Vec<_>>>()?;
        let layout = PoseLayout::from_indices(&template, joints)?;
        let constant: Vec<f64> = (0..sk.constant_frame.rows as usize)
            .map(|i| sk.constant_frame.get(i).unwrap_or(0.0) as f64)
            .collect();
        let frame_time = 1.0 / model.blob().features.fps as f64;
        // Validation put the root among the pose joints; it must be the skeleton's root,
        // with the position and rotation channels the travel is written to.
        let root = match model.blob().root {
            None => None,
            Some(coding) => {
                if layout.joints.get(coding.joint as usize) != Some(&0) {
                    bail!("the model's root motion names a pose joint that is not the skeleton's root");
                }
                Some(RootWriter {
                    coding,
                    channels: RootChannels::of(&template).context("model skeleton")?,
                    integrator: RootIntegrator::new(),
                })
            }
        };
        Ok(MotionWriter {
            template,
            layout,
            constant,
            frame_time,
            root,
        })
    }

    /// Motion of `features` (frames x D, feature units).
    pub fn motion(&mut self, features: &[f64]) -> Result<Bvh> {
        let Some(root) = &mut self.root else {
            return features_to_bvh(
                &self.template,
                &self.layout,
                &self.constant,
                features,
                self.frame_time,
            );
        };
        // The joints' exponential maps first (the root's relative to its heading), then the
        // root's world position and rotation from the six travel features.
        let joints = self.layout.dim();
        let d = joints + 6;
        if !features.len().is_multiple_of(d) {
            bail!(
                "feature length {} is not a multiple of the feature dimension {d}",
                features.len()
            );
        }
        if let Some(i) = features.iter().position(|v| !v.is_finite()) {
            bail!("feature value {i} is not finite");
        }
        let joint_features: Vec<f64> = features
            .chunks_exact(d)
            .flat_map(|f| f[..joints].iter().copied())
            .collect();
        let mut motion = features_to_bvh(
            &self.template,
            &self.layout,
            &self.constant,
            &joint_features,
            self.frame_time,
        )?;
        let (o, v) = (root.coding.offset as usize, root.coding.velocity as usize);
        for (f, frame) in features.chunks_exact(d).enumerate() {
            let triple = |at: usize| [frame[at], frame[at + 1], frame[at + 2]];
            root.integrator
                .apply(&root.channels, motion.frame_mut(f), triple(o), triple(v))?;
        }
        Ok(motion)
    }
}
