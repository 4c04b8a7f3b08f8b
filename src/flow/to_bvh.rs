//! Poses (exponential-map features) to BVH text with the model's skeleton.

use crate::flow::synthesis::Poses;
use crate::motion::bvh::Bvh;
use crate::motion::pose::{features_to_bvh, PoseLayout};
use anyhow::{bail, Context, Result};
use stylegestures_runtime::Model;

/// BVH text of `poses`, at the model's frame rate, on the skeleton stored in the model.
pub fn poses_to_bvh(model: &Model<'_>, poses: &Poses) -> Result<String> {
    Ok(poses_to_motion(model, poses)?.to_bvh_string())
}

/// `poses` as motion (Euler channels), at the model's frame rate, on the model's skeleton.
pub fn poses_to_motion(model: &Model<'_>, poses: &Poses) -> Result<Bvh> {
    let features: Vec<f64> = poses.features.iter().map(|&v| v as f64).collect();
    MotionWriter::new(model)?.motion(&features)
}

/// Turns pose features into motion on the model's skeleton, any number of frames at a time
/// (each frame on its own, so a stream of single frames gives what one call on all does).
pub struct MotionWriter {
    pub template: Bvh,
    layout: PoseLayout,
    constant: Vec<f64>,
    frame_time: f64,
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
        Ok(MotionWriter {
            template,
            layout,
            constant,
            frame_time,
        })
    }

    /// Motion of `features` (frames x D, feature units).
    pub fn motion(&self, features: &[f64]) -> Result<Bvh> {
        features_to_bvh(
            &self.template,
            &self.layout,
            &self.constant,
            features,
            self.frame_time,
        )
    }
}
