//! Validation: every size is derived from [`Dims`] with checked arithmetic and every tensor
//! is checked against it, so the runtime can index without further checks.

use crate::size::{add, mul};
use crate::{
    Blob, CellType, Dims, Error, Features, Prior, Result, RootMotion, Tensor, MAX_LAYERS, MAX_STEPS,
};

/// Sizes derived from the dimensions (all checked against overflow).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ModelSizes {
    /// D
    pub pose: usize,
    /// C
    pub control: usize,
    /// L
    pub seqlen: usize,
    /// F
    pub lookahead: usize,
    /// L + 1 + F control frames per conditioning vector.
    pub window: usize,
    /// D / 2: channels the coupling passes through.
    pub z1: usize,
    /// D - D / 2: channels the coupling transforms.
    pub z2: usize,
    /// L*D + (L+1+F)*C
    pub cond: usize,
    /// z1 + cond: input of the first RNN layer.
    pub rnn_in: usize,
    /// H
    pub hidden: usize,
    /// gates * H
    pub gate_rows: usize,
    pub layers: usize,
    pub steps: usize,
    pub cell: CellType,
}

impl ModelSizes {
    pub fn from_dims(d: &Dims) -> Result<Self> {
        let pose = d.pose_dim as usize;
        let control = d.control_dim as usize;
        let seqlen = d.seqlen as usize;
        let lookahead = d.lookahead as usize;
        let hidden = d.hidden as usize;
        if pose < 2 {
            return Err(Error::BadDimensions("pose_dim must be at least 2"));
        }
        if control == 0 {
            return Err(Error::BadDimensions("control_dim must be positive"));
        }
        if seqlen == 0 {
            // The flow conditions every frame on the poses before it (the reference does too).
            return Err(Error::BadDimensions("seqlen must be at least 1"));
        }
        if hidden == 0 || hidden > 1 << 16 {
            return Err(Error::BadDimensions("hidden must be in 1..=65536"));
        }
        if d.layers == 0 || d.layers as usize > MAX_LAYERS {
            return Err(Error::BadDimensions("layers must be in 1..=4"));
        }
        if d.flow_steps == 0 || d.flow_steps as usize > MAX_STEPS {
            return Err(Error::BadDimensions("flow_steps must be in 1..=32"));
        }
        if let Prior::StudentT { df } = d.prior {
            if !(df.is_finite() && df > 0.0) {
                return Err(Error::BadDimensions(
                    "Student-t df must be finite and positive",
                ));
            }
        }
        let window = add(add(seqlen, 1)?, lookahead)?;
        let cond = add(mul(seqlen, pose)?, mul(window, control)?)?;
        let z1 = pose / 2;
        let z2 = pose - z1;
        let rnn_in = add(z1, cond)?;
        let gate_rows = mul(d.cell.gates(), hidden)?;
        Ok(ModelSizes {
            pose,
            control,
            seqlen,
            lookahead,
            window,
            z1,
            z2,
            cond,
            rnn_in,
            hidden,
            gate_rows,
            layers: d.layers as usize,
            steps: d.flow_steps as usize,
            cell: d.cell,
        })
    }
}

/// Vectors (biases, scalers) are always stored as f32: they are small, and the runtime
/// reads them directly.
fn vector(t: &Tensor<'_>, len: usize, what: &'static str) -> Result<()> {
    if t.dtype() != crate::DType::F32 {
        return Err(Error::BadTensor("vectors must be stored as f32"));
    }
    t.expect_shape(len, 1, what)
}

/// Every value (and every int8 scale) of `t` must be finite: a NaN weight would only show
/// up later as a non-finite pose.
fn finite(t: &Tensor<'_>, what: &'static str) -> Result<()> {
    if t.all_finite() {
        Ok(())
    } else {
        Err(Error::BadTensor(what))
    }
}

fn finite_positive(t: &Tensor<'_>) -> bool {
    t.numel()
        .is_ok_and(|n| (0..n).all(|i| t.get(i).is_some_and(|v| v.is_finite() && v > 0.0)))
}

/// Whether any matrix of `step` is stored as [`crate::TensorData::I8Rows4`] (format
/// version 7).
fn holds_rows4(step: &crate::Step<'_>) -> bool {
    step.matrices()
        .any(|t| matches!(t.data, crate::TensorData::I8Rows4 { .. }))
}

fn count_names(names: &str) -> usize {
    if names.is_empty() {
        0
    } else {
        names.split('\n').count()
    }
}

fn validate_features(f: &Features<'_>, sizes: &ModelSizes) -> Result<()> {
    if f.fps == 0 || f.sample_rate == 0 || !f.sample_rate.is_multiple_of(f.fps as u32) {
        return Err(Error::BadFeatures(
            "sample_rate must be a positive multiple of fps",
        ));
    }
    if f.hop != f.sample_rate / f.fps as u32 {
        return Err(Error::BadFeatures("hop must be sample_rate / fps"));
    }
    if !f.n_fft.is_power_of_two() || f.n_fft < 16 || f.n_fft > 1 << 16 {
        return Err(Error::BadFeatures(
            "n_fft must be a power of two in 16..=65536",
        ));
    }
    if f.hop > 1 << 20 {
        return Err(Error::BadFeatures("hop is too large"));
    }
    if f.n_mels == 0 || f.n_mels as usize > sizes.control {
        return Err(Error::BadFeatures("n_mels must be in 1..=control_dim"));
    }
    let nyquist = f.sample_rate as f32 / 2.0;
    if !(f.fmin.is_finite()
        && f.fmax.is_finite()
        && f.fmin >= 0.0
        && f.fmin < f.fmax
        && f.fmax <= nyquist)
    {
        return Err(Error::BadFeatures(
            "need 0 <= fmin < fmax <= sample_rate / 2",
        ));
    }
    if !(f.power_floor.is_finite() && f.power_floor > 0.0) {
        return Err(Error::BadFeatures(
            "power_floor must be finite and positive",
        ));
    }
    let np = count_names(f.pose_names);
    if np != 0 && np != sizes.pose {
        return Err(Error::BadFeatures(
            "pose_names must name every pose feature",
        ));
    }
    let nc = count_names(f.control_names);
    if nc != 0 && nc != sizes.control {
        return Err(Error::BadFeatures(
            "control_names must name every control feature",
        ));
    }
    Ok(())
}

/// The root's joint is one of the pose joints, and its offset and velocity triples are the
/// six features after the joints' exponential maps (either order), so every feature has one
/// meaning.
fn validate_root(root: &RootMotion, joint_features: Option<usize>, pose: usize) -> Result<()> {
    let joints = joint_features.ok_or(Error::SizeOverflow)?;
    if (root.joint as usize)
        .checked_mul(3)
        .is_none_or(|j| j >= joints)
    {
        return Err(Error::BadRoot("the root joint must be one of pose_joints"));
    }
    if joints.checked_add(6) != Some(pose) {
        return Err(Error::BadRoot(
            "with root motion, D must be 3 per pose joint plus 6",
        ));
    }
    let (o, v) = (root.offset as usize, root.velocity as usize);
    let both = [o, v];
    if !(both.contains(&joints) && both.contains(&(joints + 3))) {
        return Err(Error::BadRoot(
            "the root offset and velocity must be the 6 features after the joints",
        ));
    }
    Ok(())
}

impl Blob<'_> {
    /// Checks every dimension, shape and byte length; returns the derived sizes.
    pub fn validate(&self) -> Result<ModelSizes> {
        if !(crate::OLDEST_FORMAT_VERSION..=crate::FORMAT_VERSION).contains(&self.version) {
            return Err(Error::UnsupportedVersion(self.version));
        }
        let t = self.synthesis.temperature;
        if !(t.is_finite() && (0.0..=crate::MAX_TEMPERATURE).contains(&t)) {
            return Err(Error::BadSynthesisDefaults(
                "temperature must be finite and in 0..=4",
            ));
        }
        if let crate::CouplingScale::Exp { bound } = self.coupling {
            if !(bound.is_finite() && bound > 0.0 && bound <= crate::MAX_COUPLING_BOUND) {
                return Err(Error::BadDimensions(
                    "coupling scale bound must be finite and in (0, 10]",
                ));
            }
            if self.version < 2 {
                return Err(Error::BadDimensions(
                    "a version-1 blob cannot hold an exp coupling scale",
                ));
            }
        }
        let s = ModelSizes::from_dims(&self.dims)?;
        validate_features(&self.features, &s)?;
        if let Some(style) = &self.style {
            if self.version < 3 {
                return Err(Error::BadStyle(
                    "a blob before version 3 cannot hold a style channel",
                ));
            }
            // The style value is the one control channel after the mel bands.
            if s.control != self.features.n_mels as usize + 1 {
                return Err(Error::BadStyle(
                    "a style channel needs control_dim = n_mels + 1",
                ));
            }
            if let Some(q) = &style.quantiles {
                if !q.iter().all(|v| v.is_finite()) || q.windows(2).any(|w| w[0] > w[1]) {
                    return Err(Error::BadStyle(
                        "quantiles must be finite and non-decreasing",
                    ));
                }
            }
        }
        let sc = &self.scalers;
        vector(&sc.pose_mean, s.pose, "pose_mean must be [D]")?;
        vector(&sc.pose_std, s.pose, "pose_std must be [D]")?;
        vector(&sc.control_mean, s.control, "control_mean must be [C]")?;
        vector(&sc.control_std, s.control, "control_std must be [C]")?;
        vector(&sc.silence, s.control, "silence must be [C]")?;
        if !finite_positive(&sc.pose_std) || !finite_positive(&sc.control_std) {
            return Err(Error::BadTensor(
                "standard deviations must be finite and positive",
            ));
        }
        finite(&sc.pose_mean, "pose_mean holds NaN or infinity")?;
        finite(&sc.control_mean, "control_mean holds NaN or infinity")?;
        finite(&sc.silence, "the silence frame holds NaN or infinity")?;
        if let Some(start) = &self.start_pose {
            if self.version < 6 {
                return Err(Error::BadTensor(
                    "a blob before version 6 cannot hold a start pose",
                ));
            }
            vector(start, s.pose, "start_pose must be [D]")?;
            finite(start, "the start pose holds NaN or infinity")?;
        }
        if self.steps.len() != s.steps {
            return Err(Error::BadDimensions(
                "number of steps differs from flow_steps",
            ));
        }
        for step in &self.steps {
            if self.version < 7 && holds_rows4(step) {
                return Err(Error::BadTensor(
                    "a blob before version 7 cannot hold interleaved int8 matrices",
                ));
            }
            step.inverse
                .expect_shape(s.pose, s.pose, "inverse must be [D, D]")?;
            vector(&step.inverse_bias, s.pose, "inverse_bias must be [D]")?;
            if step.layers.len() != s.layers {
                return Err(Error::BadDimensions(
                    "number of RNN layers differs from layers",
                ));
            }
            for (i, l) in step.layers.iter().enumerate() {
                let input = if i == 0 { s.rnn_in } else { s.hidden };
                l.w_ih
                    .expect_shape(s.gate_rows, input, "w_ih must be [gates*H, in]")?;
                l.w_hh
                    .expect_shape(s.gate_rows, s.hidden, "w_hh must be [gates*H, H]")?;
                vector(&l.b_ih, s.gate_rows, "b_ih must be [gates*H]")?;
                vector(&l.b_hh, s.gate_rows, "b_hh must be [gates*H]")?;
            }
            step.out_w
                .expect_shape(2 * s.z2, s.hidden, "out_w must be [2*z2, H]")?;
            vector(&step.out_b, 2 * s.z2, "out_b must be [2*z2]")?;
            finite(&step.inverse, "a step's inverse holds NaN or infinity")?;
            finite(
                &step.inverse_bias,
                "a step's inverse_bias holds NaN or infinity",
            )?;
            for l in &step.layers {
                finite(&l.w_ih, "an RNN w_ih holds NaN or infinity")?;
                finite(&l.w_hh, "an RNN w_hh holds NaN or infinity")?;
                finite(&l.b_ih, "an RNN b_ih holds NaN or infinity")?;
                finite(&l.b_hh, "an RNN b_hh holds NaN or infinity")?;
            }
            finite(&step.out_w, "a coupling out_w holds NaN or infinity")?;
            finite(&step.out_b, "a coupling out_b holds NaN or infinity")?;
            if let Some(fw) = &step.forward {
                vector(&fw.actnorm_bias, s.pose, "actnorm_bias must be [D]")?;
                vector(&fw.actnorm_logs, s.pose, "actnorm_logs must be [D]")?;
                fw.weight
                    .expect_shape(s.pose, s.pose, "forward weight must be [D, D]")?;
                finite(&fw.actnorm_bias, "actnorm_bias holds NaN or infinity")?;
                finite(&fw.actnorm_logs, "actnorm_logs holds NaN or infinity")?;
                finite(&fw.weight, "a forward weight holds NaN or infinity")?;
                if !fw.weight_logdet.is_finite() {
                    return Err(Error::BadTensor("weight_logdet must be finite"));
                }
            }
        }
        if self.root.is_some() {
            if self.version < 4 {
                return Err(Error::BadRoot(
                    "a blob before version 4 cannot hold root motion",
                ));
            }
            if self.skeleton.is_none() {
                return Err(Error::BadRoot("root motion needs a skeleton"));
            }
        }
        if let Some(sk) = &self.skeleton {
            if sk.hierarchy.is_empty() {
                return Err(Error::BadSkeleton("empty hierarchy"));
            }
            if !(sk.frame_time.is_finite() && sk.frame_time > 0.0) {
                return Err(Error::BadSkeleton("frame_time must be finite and positive"));
            }
            if sk.constant_frame.cols != 1 {
                return Err(Error::BadSkeleton("constant_frame must be a column"));
            }
            sk.constant_frame.check_storage()?;
            finite(
                &sk.constant_frame,
                "the skeleton's constant frame holds NaN or infinity",
            )?;
            let joint_features = count_names(sk.pose_joints).checked_mul(3);
            match &self.root {
                None if joint_features != Some(s.pose) => {
                    return Err(Error::BadSkeleton("pose_joints must name D / 3 joints"));
                }
                None => {}
                Some(root) => validate_root(root, joint_features, s.pose)?,
            }
        }
        Ok(s)
    }
}
