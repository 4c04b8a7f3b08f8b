//! The MoGlow flow as burn modules (forward direction, for the likelihood and training).
//!
//! Layout inside the model is `[B, T, channels]` (the RNN's); the public entry points take
//! the reference's `[B, D, T]` / `[B, cond, T]` and transpose once.
//!
//! Files: `layers.rs` ([`ActNorm`], [`InvConv`]), `rnn.rs` ([`FusedRnn`]), `coupling.rs`
//! ([`Coupling`]), this one (a flow step, the flow, the parameter ids).
//!
//! The RNN layers are our own fused LSTM / GRU ([`FusedRnn`]): one input-projection matmul
//! per block of frames and one recurrence matmul per frame, instead of burn's per-gate
//! `Linear` layers on every frame.
//!
//! Every trainable value is created with a FIXED [`ParamId`] (`ID_BASE` + its index in a
//! deterministic walk of the flow), so a model rebuilt from a checkpoint has the same ids as
//! the one that was saved and burn's optimiser record (keyed by ids) applies to it directly.
//! The constants that burn does not save (the permutation P, sign_s, the ActNorm
//! "initialised" flags) are plain fields that the checkpoint stores itself (see
//! [`super::checkpoint`]).

use burn::module::{Module, Param, ParamId};
use burn::tensor::{Device, Tensor, TensorData};
use stylegestures_weights::{CellType, CouplingScale, Prior};

use stylegestures::flow::params::{FlowParams, StepParams};

mod coupling;
mod layers;
mod rnn;
mod sigmoid;
pub use coupling::Coupling;
pub use layers::{ActNorm, InvConv};
pub use rnn::FusedRnn;

/// First [`ParamId`] of a flow's parameters.
pub const ID_BASE: u64 = 0x5347_0000_0000;

pub(crate) fn tensor1(v: &[f32], dev: &Device) -> Tensor<1> {
    Tensor::from_data(TensorData::new(v.to_vec(), [v.len()]), dev)
}

pub(crate) fn tensor2(v: &[f32], rows: usize, cols: usize, dev: &Device) -> Tensor<2> {
    assert_eq!(
        v.len(),
        rows * cols,
        "tensor2: {} values for [{rows}, {cols}]",
        v.len()
    );
    Tensor::from_data(TensorData::new(v.to_vec(), [rows, cols]), dev)
}

pub(crate) fn tensor3(v: &[f32], shape: [usize; 3], dev: &Device) -> Tensor<3> {
    assert_eq!(v.len(), shape.iter().product::<usize>());
    Tensor::from_data(TensorData::new(v.to_vec(), shape), dev)
}

/// The values of a tensor as f32 (reads it back from the device).
pub fn read<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.try_into_vec_as::<f32>().expect("tensor readback")
}

/// Hands out the fixed parameter ids.
struct Ids(u64);

impl Ids {
    fn param<const D: usize>(&mut self, t: Tensor<D>) -> Param<Tensor<D>> {
        let mut p = Param::from_tensor(t);
        p.id = ParamId::from(self.0);
        self.0 += 1;
        p
    }
}

/// `[rows, cols]` row-major -> its transpose `[cols, rows]` row-major.
fn transpose(v: &[f32], rows: usize, cols: usize) -> Vec<f32> {
    let mut out = vec![0f32; v.len()];
    for r in 0..rows {
        for c in 0..cols {
            out[c * rows + r] = v[r * cols + c];
        }
    }
    out
}

/// One flow step.
#[derive(Module, Debug)]
pub struct FlowStep {
    pub actnorm: ActNorm,
    pub invconv: InvConv,
    pub coupling: Coupling,
}

impl FlowStep {
    pub fn forward(
        &self,
        z: Tensor<3>,
        cond: Tensor<3>,
        logdet: Tensor<1>,
    ) -> (Tensor<3>, Tensor<1>) {
        let (z, a) = self.actnorm.forward(z);
        let (z, c) = self.invconv.forward(z);
        let (z, l) = self.coupling.forward(z, cond);
        (z, logdet + a.add(c) + l)
    }
}

/// The whole flow.
#[derive(Module, Debug)]
pub struct TrainFlow {
    pub steps: Vec<FlowStep>,
    pub pose_dim: usize,
    pub control_dim: usize,
    pub seqlen: usize,
    pub lookahead: usize,
    pub hidden: usize,
    /// 0 = LSTM, 1 = GRU.
    pub cell_code: usize,
    /// Student-t degrees of freedom; 0 = normal prior.
    pub student_df: f64,
}

/// `lgamma((df+d)/2) - lgamma(df/2) - d/2 log(pi df)` in f64.
pub fn student_t_constant(df: f64, d: usize) -> f64 {
    let d = d as f64;
    libm::lgamma((df + d) / 2.0)
        - libm::lgamma(df / 2.0)
        - d / 2.0 * (std::f64::consts::PI * df).ln()
}

impl TrainFlow {
    /// Builds the modules from exchange-format parameters on `dev` (plain or autodiff). The
    /// ActNorm layers count as initialised (loaded values); see [`Self::set_initialised`].
    pub fn from_params(p: &FlowParams, dev: &Device) -> TrainFlow {
        let d = p.pose_dim;
        let mut ids = Ids(ID_BASE);
        let steps = p
            .steps
            .iter()
            .map(|sp| FlowStep {
                actnorm: ActNorm {
                    bias: ids.param(tensor1(&sp.actnorm_bias, dev)),
                    logs: ids.param(tensor1(&sp.actnorm_logs, dev)),
                    initialised: true,
                },
                invconv: InvConv::new(&mut ids, &sp.l, &sp.u, &sp.log_s, &sp.perm, &sp.sign_s, dev),
                coupling: Coupling::new(&mut ids, sp, p.cell, p.coupling, d, p.hidden, dev),
            })
            .collect();
        TrainFlow {
            steps,
            pose_dim: p.pose_dim,
            control_dim: p.control_dim,
            seqlen: p.seqlen,
            lookahead: p.lookahead,
            hidden: p.hidden,
            cell_code: match p.cell {
                CellType::Lstm => 0,
                CellType::Gru => 1,
            },
            student_df: match p.prior {
                Prior::Normal => 0.0,
                Prior::StudentT { df } => df as f64,
            },
        }
    }

    pub fn cell(&self) -> CellType {
        if self.cell_code == 0 {
            CellType::Lstm
        } else {
            CellType::Gru
        }
    }

    pub fn prior(&self) -> Prior {
        if self.student_df > 0.0 {
            Prior::StudentT {
                df: self.student_df as f32,
            }
        } else {
            Prior::Normal
        }
    }

    pub fn cond_dim(&self) -> usize {
        self.seqlen * self.pose_dim + (self.seqlen + 1 + self.lookahead) * self.control_dim
    }

    pub fn initialised(&self) -> bool {
        self.steps.iter().all(|s| s.actnorm.initialised)
    }

    pub fn initialised_flags(&self) -> Vec<bool> {
        self.steps.iter().map(|s| s.actnorm.initialised).collect()
    }

    pub fn set_initialised(&mut self, flags: &[bool]) {
        for (s, &f) in self.steps.iter_mut().zip(flags) {
            s.actnorm.initialised = f;
        }
    }

    /// Back to the exchange format.
    pub fn to_params(&self) -> FlowParams {
        let cell = self.cell();
        let steps = self
            .steps
            .iter()
            .map(|s| {
                let layers = s.coupling.rnn.iter().map(FusedRnn::to_params).collect();
                let [h, o] = s.coupling.out.weight.val().dims();
                StepParams {
                    actnorm_bias: read(s.actnorm.bias.val()),
                    actnorm_logs: read(s.actnorm.logs.val()),
                    perm: s.invconv.perm.clone(),
                    sign_s: s.invconv.sign_s.clone(),
                    log_s: read(s.invconv.log_s.val()),
                    l: read(s.invconv.l.val()),
                    u: read(s.invconv.u.val()),
                    layers,
                    out_w: transpose(&read(s.coupling.out.weight.val()), h, o),
                    out_b: read(s.coupling.out.bias.as_ref().expect("out bias").val()),
                }
            })
            .collect();
        FlowParams {
            pose_dim: self.pose_dim,
            control_dim: self.control_dim,
            seqlen: self.seqlen,
            lookahead: self.lookahead,
            hidden: self.hidden,
            cell,
            prior: self.prior(),
            coupling: match self.steps.first().map_or(0.0, |s| s.coupling.scale_bound) {
                b if b > 0.0 => CouplingScale::Exp { bound: b },
                _ => CouplingScale::Sigmoid,
            },
            steps,
        }
    }

    /// Host data `[B, D, T]` / `[B, cond, T]` -> the model's `[B, T, ·]` tensors on `dev`.
    pub fn inputs(
        &self,
        x: &[f32],
        cond: &[f32],
        b: usize,
        t: usize,
        dev: &Device,
    ) -> (Tensor<3>, Tensor<3>) {
        let c = self.cond_dim();
        assert_eq!(x.len(), b * self.pose_dim * t, "x size");
        assert_eq!(cond.len(), b * c * t, "cond size");
        // Transposed on the host: the device tensors are contiguous `[B, T, ·]` (the RNN
        // input projection reads `cond` as `[B*T, C]` in every flow step).
        let bt = |v: &[f32], ch: usize| -> Vec<f32> {
            let mut out = vec![0f32; v.len()];
            for bi in 0..b {
                let src = &v[bi * ch * t..(bi + 1) * ch * t];
                let dst = &mut out[bi * ch * t..(bi + 1) * ch * t];
                for ci in 0..ch {
                    for ti in 0..t {
                        dst[ti * ch + ci] = src[ci * t + ti];
                    }
                }
            }
            out
        };
        let x = tensor3(&bt(x, self.pose_dim), [b, t, self.pose_dim], dev);
        let cond = tensor3(&bt(cond, c), [b, t, c], dev);
        (x, cond)
    }

    /// Forward to z: (z `[B, T, D]`, logdet `[B]`).
    pub fn encode(&self, x: Tensor<3>, cond: Tensor<3>) -> (Tensor<3>, Tensor<1>) {
        let [b, _, _] = x.dims();
        let mut logdet = Tensor::zeros([b], &x.device());
        let mut z = x;
        for s in &self.steps {
            let (nz, nl) = s.forward(z, cond.clone(), logdet);
            z = nz;
            logdet = nl;
        }
        (z, logdet)
    }

    /// log p(z) per sequence `[B]`.
    pub fn log_prior(&self, z: Tensor<3>) -> Tensor<1> {
        let [b, _, d] = z.dims();
        if self.student_df > 0.0 {
            let df = self.student_df;
            let nc = student_t_constant(df, d);
            let sq = z.square().sum_dim(2); // [B, T, 1]
            let per_t = sq
                .div_scalar(df)
                .add_scalar(1.0)
                .log()
                .mul_scalar(-0.5 * (df + d as f64))
                .add_scalar(nc);
            per_t.sum_dims(&[1, 2]).reshape([b])
        } else {
            let c = (2.0 * std::f64::consts::PI).ln();
            z.square()
                .add_scalar(c)
                .mul_scalar(-0.5)
                .sum_dims(&[1, 2])
                .reshape([b])
        }
    }

    /// NLL in bits per frame, per sequence `[B]`: `-(logdet + logp) / (ln 2 * T)`.
    pub fn nll(&self, x: Tensor<3>, cond: Tensor<3>) -> Tensor<1> {
        let [_, t, _] = x.dims();
        let (z, logdet) = self.encode(x, cond);
        let logp = self.log_prior(z);
        (logdet + logp).mul_scalar(-1.0 / (std::f64::consts::LN_2 * t as f64))
    }

    /// Mean NLL over the batch (the training loss), shape `[1]`.
    pub fn loss(&self, x: Tensor<3>, cond: Tensor<3>) -> Tensor<1> {
        self.nll(x, cond).mean()
    }

    /// Data-dependent ActNorm initialisation on one batch (`[B, T, D]` / `[B, T, C]`): every
    /// step not yet initialised gets `bias = -mean`, `logs = ln(1 / (std + 1e-6))` (biased
    /// std, over batch and time, per channel) of ITS input, computed in f64 on the host, as
    /// the reference's single train-mode pass does. Marks every step initialised.
    pub fn data_init(&mut self, x: Tensor<3>, cond: Tensor<3>) {
        let [b, t, d] = x.dims();
        let dev = x.device();
        let mut z = x.detach();
        let cond = cond.detach();
        let logdet0 = Tensor::<1>::zeros([b], &dev);
        for s in self.steps.iter_mut() {
            if !s.actnorm.initialised {
                let v = read(z.clone());
                let n = (b * t) as f64;
                let mut mean = vec![0f64; d];
                for (i, &x) in v.iter().enumerate() {
                    mean[i % d] += x as f64;
                }
                mean.iter_mut().for_each(|m| *m /= n);
                let mut var = vec![0f64; d];
                for (i, &x) in v.iter().enumerate() {
                    let c = x as f64 - mean[i % d];
                    var[i % d] += c * c;
                }
                let bias: Vec<f32> = mean.iter().map(|m| (-m) as f32).collect();
                let logs: Vec<f32> = var
                    .iter()
                    .map(|v| (1.0 / ((v / n).sqrt() + 1e-6)).ln() as f32)
                    .collect();
                let mut ids = Ids(0);
                ids.0 = s.actnorm.bias.id.val();
                s.actnorm.bias = ids.param(tensor1(&bias, &dev));
                ids.0 = s.actnorm.logs.id.val();
                s.actnorm.logs = ids.param(tensor1(&logs, &dev));
                s.actnorm.initialised = true;
            }
            z = s.forward(z, cond.clone(), logdet0.clone()).0.detach();
        }
    }
}
