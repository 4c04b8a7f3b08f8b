//! Folding and quantising [`FlowParams`] into a weight blob.

use crate::flow::linalg;
use crate::flow::params::FlowParams;
use anyhow::{bail, ensure, Result};
use stylegestures_weights as sw;
use sw::{Blob, DType, OwnedTensor};

/// Everything besides the flow that goes into a blob, owned.
#[derive(Debug, Clone)]
pub struct BlobMeta {
    pub sample_rate: u32,
    pub fps: u16,
    pub n_fft: u32,
    pub n_mels: u16,
    pub fmin: f32,
    pub fmax: f32,
    pub pad: sw::PadMode,
    pub power_floor: f32,
    pub pose_names: Vec<String>,
    pub control_names: Vec<String>,
    pub pose_mean: Vec<f32>,
    pub pose_std: Vec<f32>,
    pub control_mean: Vec<f32>,
    pub control_std: Vec<f32>,
    /// Standardised control frame of silence.
    pub silence: Vec<f32>,
    pub skeleton: Option<SkeletonMeta>,
    pub notes: String,
    /// The temperature synthesis uses by default (the blob's [`sw::SynthesisDefaults`]).
    pub default_temperature: f32,
    /// The gesture-style channel, the last control feature, if the model has one.
    pub style: Option<sw::StyleChannel>,
    /// How a full-body pose carries the root's travel ([`sw::RootMotion`]); `None` for
    /// hip-centric poses.
    pub root: Option<sw::RootMotion>,
    /// The standardised pose synthesis starts from ([`sw::Blob::start_pose`]); `None`: the
    /// mean pose.
    pub start_pose: Option<Vec<f32>>,
}

/// The BVH skeleton a blob carries (see [`sw::Skeleton`]).
#[derive(Debug, Clone)]
pub struct SkeletonMeta {
    pub hierarchy: String,
    pub frame_time: f32,
    pub constant_frame: Vec<f32>,
    pub pose_joints: Vec<String>,
}

impl BlobMeta {
    /// The StyleGestures feature recipe (20 fps, 27 log-mel bands up to 8 kHz, n_fft 2048)
    /// with identity scalers for `pose_dim` pose and `control_dim` control features.
    pub fn stylegestures_default(
        sample_rate: u32,
        pad: sw::PadMode,
        pose_dim: usize,
        control_dim: usize,
    ) -> Self {
        use crate::audio::features as f;
        let power_floor = f::POWER_FLOOR;
        BlobMeta {
            sample_rate,
            fps: f::FPS as u16,
            n_fft: f::N_FFT as u32,
            n_mels: f::N_MELS as u16,
            fmin: f::FMIN,
            fmax: f::FMAX,
            pad,
            power_floor,
            pose_names: Vec::new(),
            control_names: Vec::new(),
            pose_mean: vec![0.0; pose_dim],
            pose_std: vec![1.0; pose_dim],
            control_mean: vec![0.0; control_dim],
            control_std: vec![1.0; control_dim],
            silence: vec![power_floor.ln(); control_dim],
            skeleton: None,
            notes: String::new(),
            default_temperature: sw::SynthesisDefaults::default().temperature,
            style: None,
            root: None,
            start_pose: None,
        }
    }

    /// Recomputes the standardised silence frame from the control scalers.
    pub fn update_silence(&mut self) {
        let floor = self.power_floor.ln();
        self.silence = self
            .control_mean
            .iter()
            .zip(&self.control_std)
            .map(|(m, s)| (floor - m) / s)
            .collect();
    }
}

/// How the big matrices are stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Quant {
    F32,
    F16,
    Int8,
}

impl Quant {
    fn dtype(self) -> DType {
        match self {
            Quant::F32 => DType::F32,
            Quant::F16 => DType::F16,
            Quant::Int8 => DType::I8,
        }
    }
}

struct OwnedStep {
    inverse: OwnedTensor,
    inverse_bias: OwnedTensor,
    layers: Vec<[OwnedTensor; 4]>,
    out_w: OwnedTensor,
    out_b: OwnedTensor,
    actnorm_bias: OwnedTensor,
    actnorm_logs: OwnedTensor,
    weight: OwnedTensor,
    weight_logdet: f32,
}

fn fold_step(p: &FlowParams, k: usize, quant: Quant) -> Result<OwnedStep> {
    let s = &p.steps[k];
    let d = p.pose_dim;
    let h = p.hidden;
    let gates = match p.cell {
        sw::CellType::Lstm => 4,
        sw::CellType::Gru => 3,
    };
    let z2 = d - d / 2;
    ensure!(
        s.actnorm_bias.len() == d && s.actnorm_logs.len() == d,
        "step {k}: ActNorm must have {d} values"
    );
    ensure!(
        s.log_s.len() == d && s.sign_s.len() == d && s.perm.len() == d,
        "step {k}: 1x1 map must be {d} wide"
    );
    ensure!(
        s.l.len() == d * d && s.u.len() == d * d,
        "step {k}: l and u must be {d}x{d}"
    );
    let mut seen = vec![false; d];
    for &j in &s.perm {
        ensure!(j < d && !seen[j], "step {k}: P is not a permutation");
        seen[j] = true;
    }
    // x = diag(exp(-logs)) W^-1 z - bias
    let winv = linalg::lu_inverse(s);
    let mut folded = vec![0f32; d * d];
    for i in 0..d {
        let scale = (-(s.actnorm_logs[i] as f64)).exp();
        for j in 0..d {
            folded[i * d + j] = (scale * winv[i * d + j]) as f32;
        }
    }
    let bias: Vec<f32> = s.actnorm_bias.iter().map(|b| -b).collect();
    let weight: Vec<f32> = linalg::lu_weight(s).iter().map(|&v| v as f32).collect();
    let dt = quant.dtype();
    let mut layers = Vec::new();
    for (l, layer) in s.layers.iter().enumerate() {
        let input = if l == 0 { d / 2 + p.cond_dim() } else { h };
        ensure!(
            layer.w_ih.len() == gates * h * input,
            "step {k} layer {l}: w_ih must be [{}, {input}]",
            gates * h
        );
        ensure!(
            layer.w_hh.len() == gates * h * h,
            "step {k} layer {l}: w_hh must be [{}, {h}]",
            gates * h
        );
        layers.push([
            OwnedTensor::quantize(gates * h, input, &layer.w_ih, dt)?,
            OwnedTensor::quantize(gates * h, h, &layer.w_hh, dt)?,
            OwnedTensor::vector(&layer.b_ih)?,
            OwnedTensor::vector(&layer.b_hh)?,
        ]);
    }
    ensure!(
        s.out_w.len() == 2 * z2 * h,
        "step {k}: output layer must be [{}, {h}]",
        2 * z2
    );
    Ok(OwnedStep {
        // The folded inverse is small (D x D) and sensitive: it stays f32.
        inverse: OwnedTensor::quantize(d, d, &folded, DType::F32)?,
        inverse_bias: OwnedTensor::vector(&bias)?,
        layers,
        out_w: OwnedTensor::quantize(2 * z2, h, &s.out_w, dt)?,
        out_b: OwnedTensor::vector(&s.out_b)?,
        actnorm_bias: OwnedTensor::vector(&s.actnorm_bias)?,
        actnorm_logs: OwnedTensor::vector(&s.actnorm_logs)?,
        weight: OwnedTensor::quantize(d, d, &weight, DType::F32)?,
        weight_logdet: s.log_s.iter().map(|&v| v as f64).sum::<f64>() as f32,
    })
}

/// Builds the blob bytes (validated, with checksum).
pub fn build_blob(p: &FlowParams, meta: &BlobMeta, quant: Quant) -> Result<Vec<u8>> {
    if p.steps.is_empty() || p.steps.len() > sw::MAX_STEPS {
        bail!(
            "a model needs 1..={} flow steps, this one has {}",
            sw::MAX_STEPS,
            p.steps.len()
        );
    }
    let steps: Vec<OwnedStep> = (0..p.steps.len())
        .map(|k| fold_step(p, k, quant))
        .collect::<Result<_>>()?;
    let vec = |v: &[f32]| OwnedTensor::vector(v);
    let (pm, ps, cm, cs, si) = (
        vec(&meta.pose_mean)?,
        vec(&meta.pose_std)?,
        vec(&meta.control_mean)?,
        vec(&meta.control_std)?,
        vec(&meta.silence)?,
    );
    let pose_names = meta.pose_names.join("\n");
    let control_names = meta.control_names.join("\n");
    let skel_owned = match &meta.skeleton {
        Some(sk) => Some((vec(&sk.constant_frame)?, sk.pose_joints.join("\n"))),
        None => None,
    };
    let start_owned = meta.start_pose.as_deref().map(vec).transpose()?;
    let mut blob_steps = heapless::Vec::<sw::Step<'_>, { sw::MAX_STEPS }>::new();
    for st in &steps {
        let mut layers = heapless::Vec::new();
        for [w_ih, w_hh, b_ih, b_hh] in &st.layers {
            let layer = sw::RnnLayer {
                w_ih: w_ih.view(),
                w_hh: w_hh.view(),
                b_ih: b_ih.view(),
                b_hh: b_hh.view(),
            };
            if layers.push(layer).is_err() {
                bail!("a model may have at most {} RNN layers", sw::MAX_LAYERS);
            }
        }
        let step = sw::Step {
            inverse: st.inverse.view(),
            inverse_bias: st.inverse_bias.view(),
            layers,
            out_w: st.out_w.view(),
            out_b: st.out_b.view(),
            forward: Some(sw::ForwardStep {
                actnorm_bias: st.actnorm_bias.view(),
                actnorm_logs: st.actnorm_logs.view(),
                weight: st.weight.view(),
                weight_logdet: st.weight_logdet,
            }),
        };
        // Capacity was checked above.
        let _ = blob_steps.push(step);
    }
    let blob = Blob {
        magic: sw::MAGIC,
        version: sw::FORMAT_VERSION,
        dims: sw::Dims {
            pose_dim: u16::try_from(p.pose_dim)?,
            control_dim: u16::try_from(p.control_dim)?,
            seqlen: u16::try_from(p.seqlen)?,
            lookahead: u16::try_from(p.lookahead)?,
            flow_steps: u16::try_from(p.steps.len())?,
            hidden: u32::try_from(p.hidden)?,
            layers: u16::try_from(p.layers())?,
            cell: p.cell,
            prior: p.prior,
        },
        features: sw::Features {
            fps: meta.fps,
            sample_rate: meta.sample_rate,
            n_fft: meta.n_fft,
            hop: meta.sample_rate / meta.fps.max(1) as u32,
            n_mels: meta.n_mels,
            fmin: meta.fmin,
            fmax: meta.fmax,
            pad: meta.pad,
            power_floor: meta.power_floor,
            pose_names: &pose_names,
            control_names: &control_names,
        },
        scalers: sw::Scalers {
            pose_mean: pm.view(),
            pose_std: ps.view(),
            control_mean: cm.view(),
            control_std: cs.view(),
            silence: si.view(),
        },
        steps: blob_steps,
        skeleton: match (&meta.skeleton, &skel_owned) {
            (Some(sk), Some((frame, joints))) => Some(sw::Skeleton {
                hierarchy: &sk.hierarchy,
                frame_time: sk.frame_time,
                constant_frame: frame.view(),
                pose_joints: joints,
            }),
            _ => None,
        },
        notes: &meta.notes,
        synthesis: sw::SynthesisDefaults {
            temperature: meta.default_temperature,
        },
        coupling: p.coupling,
        style: meta.style,
        root: meta.root,
        start_pose: start_owned.as_ref().map(|t| t.view()),
    };
    Ok(blob.to_vec()?)
}
