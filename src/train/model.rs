//! The MoGlow flow as burn modules (forward direction, for the likelihood and training).
//!
//! Layout inside the model is `[B, T, channels]` (the RNN's); the public entry points take
//! the reference's `[B, D, T]` / `[B, cond, T]` and transpose once.
//!
//! Every trainable value is created with a FIXED [`ParamId`] (`ID_BASE` + its index in a
//! deterministic walk of the flow), so a model rebuilt from a checkpoint has the same ids as
//! the one that was saved and burn's optimiser record (keyed by ids) applies to it directly.
//! The constants that burn does not save (the permutation P, sign_s, the ActNorm
//! "initialised" flags) are plain fields that the checkpoint stores itself (see
//! [`super::checkpoint`]).

use burn::module::{Module, Param, ParamId};
use burn::nn::{GateController, Gru, GruConfig, Linear, Lstm, LstmConfig};
use burn::tensor::activation::sigmoid;
use burn::tensor::{Device, Tensor, TensorData};
use stylegestures_weights::{CellType, Prior};

use crate::flow_params::{FlowParams, RnnParams, StepParams};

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

/// ActNorm: `y = (x + bias) * exp(logs)` per channel.
#[derive(Module, Debug)]
pub struct ActNorm {
    pub bias: Param<Tensor<1>>,
    pub logs: Param<Tensor<1>>,
    /// Set once the data-dependent initialisation has run (or the values were loaded).
    pub initialised: bool,
}

impl ActNorm {
    /// `z` `[B, T, D]` -> (y, logdet increment per sequence, a scalar shared by the batch).
    pub fn forward(&self, z: Tensor<3>) -> (Tensor<3>, Tensor<1>) {
        let [_, t, d] = z.dims();
        let bias = self.bias.val().reshape([1, 1, d]);
        let logs = self.logs.val();
        let y = (z + bias) * logs.clone().exp().reshape([1, 1, d]);
        (y, logs.sum().mul_scalar(t as f64))
    }
}

/// The LU-decomposed invertible 1x1 map `W = P L (U + diag(sign_s exp(log_s)))`.
#[derive(Module, Debug)]
pub struct InvConv {
    /// `[D, D]`, strict lower triangle used.
    pub l: Param<Tensor<2>>,
    /// `[D, D]`, strict upper triangle used.
    pub u: Param<Tensor<2>>,
    pub log_s: Param<Tensor<1>>,
    /// Row i of P has its 1 in column `perm[i]` (fixed).
    pub perm: Vec<usize>,
    /// ±1 (fixed).
    pub sign_s: Vec<f32>,
    // Constants rebuilt from `perm` / `sign_s` (burn does not persist plain tensors).
    p: Tensor<2>,
    sign: Tensor<1>,
    lower_mask: Tensor<2>,
    upper_mask: Tensor<2>,
    eye: Tensor<2>,
}

impl InvConv {
    fn new(
        ids: &mut Ids,
        l: &[f32],
        u: &[f32],
        log_s: &[f32],
        perm: &[usize],
        sign_s: &[f32],
        dev: &Device,
    ) -> InvConv {
        let n = log_s.len();
        let mut p = vec![0f32; n * n];
        let mut lower = vec![0f32; n * n];
        let mut upper = vec![0f32; n * n];
        let mut eye = vec![0f32; n * n];
        for i in 0..n {
            p[i * n + perm[i]] = 1.0;
            eye[i * n + i] = 1.0;
            for j in 0..n {
                if j < i {
                    lower[i * n + j] = 1.0;
                } else if j > i {
                    upper[i * n + j] = 1.0;
                }
            }
        }
        InvConv {
            l: ids.param(tensor2(l, n, n, dev)),
            log_s: ids.param(tensor1(log_s, dev)),
            u: ids.param(tensor2(u, n, n, dev)),
            perm: perm.to_vec(),
            sign_s: sign_s.to_vec(),
            p: tensor2(&p, n, n, dev),
            sign: tensor1(sign_s, dev),
            lower_mask: tensor2(&lower, n, n, dev),
            upper_mask: tensor2(&upper, n, n, dev),
            eye: tensor2(&eye, n, n, dev),
        }
    }

    /// `W` `[D, D]`.
    pub fn weight(&self) -> Tensor<2> {
        let n = self.sign_s.len();
        let lmat = self.l.val() * self.lower_mask.clone() + self.eye.clone();
        let diag = (self.sign.clone() * self.log_s.val().exp()).reshape([1, n]);
        let umat = self.u.val() * self.upper_mask.clone() + self.eye.clone() * diag;
        self.p.clone().matmul(lmat.matmul(umat))
    }

    pub fn forward(&self, z: Tensor<3>) -> (Tensor<3>, Tensor<1>) {
        let [b, t, d] = z.dims();
        let w = self.weight();
        let y = z
            .reshape([b * t, d])
            .matmul(w.transpose())
            .reshape([b, t, d]);
        (y, self.log_s.val().sum().mul_scalar(t as f64))
    }
}

/// The affine coupling: `h = Linear(RNN([z1, cond]))`, shift = h[0::2],
/// scale = sigmoid(h[1::2] + 2) + 1e-6, `z2 = (z2 + shift) * scale`.
#[derive(Module, Debug)]
pub struct Coupling {
    /// The RNN layers (LSTM flows; empty for GRU flows).
    pub lstm: Vec<Lstm>,
    /// The RNN layers (GRU flows; empty for LSTM flows).
    pub gru: Vec<Gru>,
    pub out: Linear,
    pub z1: usize,
}

fn linear_from(
    ids: &mut Ids,
    w: &[f32],
    b: &[f32],
    rows: usize,
    cols: usize,
    dev: &Device,
) -> Linear {
    // PyTorch [out = rows, in = cols] -> burn [in, out].
    Linear {
        weight: ids.param(tensor2(&transpose(w, rows, cols), cols, rows, dev)),
        bias: Some(ids.param(tensor1(b, dev))),
    }
}

fn gate_from(
    ids: &mut Ids,
    rnn: &RnnParams,
    g: usize,
    h: usize,
    d_in: usize,
    dev: &Device,
) -> GateController {
    GateController {
        input_transform: linear_from(
            ids,
            &rnn.w_ih[g * h * d_in..(g + 1) * h * d_in],
            &rnn.b_ih[g * h..(g + 1) * h],
            h,
            d_in,
            dev,
        ),
        hidden_transform: linear_from(
            ids,
            &rnn.w_hh[g * h * h..(g + 1) * h * h],
            &rnn.b_hh[g * h..(g + 1) * h],
            h,
            h,
            dev,
        ),
    }
}

/// Appends a gate's weights in PyTorch layout (rows of the gate block).
fn gate_to(g: &GateController, rnn: &mut RnnParams) {
    let put = |lin: &Linear, w: &mut Vec<f32>, b: &mut Vec<f32>| {
        let [d_in, d_out] = lin.weight.val().dims();
        w.extend(transpose(&read(lin.weight.val()), d_in, d_out));
        b.extend(read(lin.bias.as_ref().expect("gate bias").val()));
    };
    put(&g.input_transform, &mut rnn.w_ih, &mut rnn.b_ih);
    put(&g.hidden_transform, &mut rnn.w_hh, &mut rnn.b_hh);
}

/// Runs an RNN over `x` `[B, T, F]` in blocks of about sqrt(T) frames, carrying the state
/// from block to block (the same result as one whole-sequence call). burn's RNNs slice
/// their input frame by frame, and the backward pass of every slice allocates a zero
/// tensor of the whole input: over T frames that is O(T^2) work per layer. In blocks it is
/// O(T sqrt(T)) (the slices of `x` into blocks, and of each block into frames).
fn run_blocks<S>(x: Tensor<3>, mut f: impl FnMut(Tensor<3>, Option<S>) -> (Tensor<3>, Option<S>)) -> Tensor<3> {
    let [_, t, _] = x.dims();
    let bs = ((t as f64).sqrt().ceil() as usize).max(1);
    if t <= bs {
        return f(x, None).0;
    }
    let mut outs = Vec::with_capacity(t.div_ceil(bs));
    let mut state = None;
    let mut start = 0;
    while start < t {
        let len = bs.min(t - start);
        let (y, s) = f(x.clone().narrow(1, start, len), state);
        outs.push(y);
        state = s;
        start += len;
    }
    Tensor::cat(outs, 1)
}

impl Coupling {
    fn new(
        ids: &mut Ids,
        sp: &StepParams,
        cell: CellType,
        d: usize,
        hidden: usize,
        dev: &Device,
    ) -> Coupling {
        let z1 = d / 2;
        let mut lstm = Vec::new();
        let mut gru = Vec::new();
        for rnn in &sp.layers {
            let d_in = rnn.w_ih.len() / (cell.gates() * hidden);
            match cell {
                CellType::Lstm => {
                    let mut m = LstmConfig::new(d_in, hidden, true).init(dev);
                    // PyTorch gate order i, f, g, o.
                    m.input_gate = gate_from(ids, rnn, 0, hidden, d_in, dev);
                    m.forget_gate = Some(gate_from(ids, rnn, 1, hidden, d_in, dev));
                    m.cell_gate = gate_from(ids, rnn, 2, hidden, d_in, dev);
                    m.output_gate = gate_from(ids, rnn, 3, hidden, d_in, dev);
                    lstm.push(m);
                }
                CellType::Gru => {
                    let mut m = GruConfig::new(d_in, hidden, true).init(dev);
                    // PyTorch gate order r, z, n; burn's reset_after GRU is PyTorch's.
                    m.reset_gate = gate_from(ids, rnn, 0, hidden, d_in, dev);
                    m.update_gate = gate_from(ids, rnn, 1, hidden, d_in, dev);
                    m.new_gate = gate_from(ids, rnn, 2, hidden, d_in, dev);
                    gru.push(m);
                }
            }
        }
        let out = linear_from(ids, &sp.out_w, &sp.out_b, sp.out_b.len(), hidden, dev);
        Coupling { lstm, gru, out, z1 }
    }

    /// `z` `[B, T, D]`, `cond` `[B, T, C]`; the RNN state starts at zero.
    pub fn forward(&self, z: Tensor<3>, cond: Tensor<3>) -> (Tensor<3>, Tensor<1>) {
        let [b, t, d] = z.dims();
        let z2n = d - self.z1;
        let z1 = z.clone().narrow(2, 0, self.z1);
        let z2 = z.narrow(2, self.z1, z2n);
        let mut h = Tensor::cat(vec![z1.clone(), cond], 2);
        for l in &self.lstm {
            h = run_blocks(h, |x, st: Option<burn::nn::LstmState<2>>| {
                let (y, s) = l.forward(x, st);
                (y, Some(s))
            });
        }
        for g in &self.gru {
            h = run_blocks(h, |x, st: Option<Tensor<2>>| {
                let y = g.forward(x, st);
                let [bb, tt, hh] = y.dims();
                let last = y.clone().narrow(1, tt - 1, 1).reshape([bb, hh]);
                (y, Some(last))
            });
        }
        let h = self.out.forward(h).reshape([b, t, z2n, 2]);
        let shift = h.clone().narrow(3, 0, 1).reshape([b, t, z2n]);
        let raw = h.narrow(3, 1, 1).reshape([b, t, z2n]);
        let scale = sigmoid(raw.add_scalar(2.0)).add_scalar(1e-6);
        let z2 = (z2 + shift) * scale.clone();
        let logdet = scale.log().sum_dims(&[1, 2]).reshape([b]);
        (Tensor::cat(vec![z1, z2], 2), logdet)
    }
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
                coupling: Coupling::new(&mut ids, sp, p.cell, d, p.hidden, dev),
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
                let mut layers = Vec::new();
                for l in &s.coupling.lstm {
                    let mut r = RnnParams {
                        w_ih: vec![],
                        w_hh: vec![],
                        b_ih: vec![],
                        b_hh: vec![],
                    };
                    gate_to(&l.input_gate, &mut r);
                    gate_to(l.forget_gate.as_ref().expect("forget gate"), &mut r);
                    gate_to(&l.cell_gate, &mut r);
                    gate_to(&l.output_gate, &mut r);
                    layers.push(r);
                }
                for g in &s.coupling.gru {
                    let mut r = RnnParams {
                        w_ih: vec![],
                        w_hh: vec![],
                        b_ih: vec![],
                        b_hh: vec![],
                    };
                    gate_to(&g.reset_gate, &mut r);
                    gate_to(&g.update_gate, &mut r);
                    gate_to(&g.new_gate, &mut r);
                    layers.push(r);
                }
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
        let x = tensor3(x, [b, self.pose_dim, t], dev).swap_dims(1, 2);
        let cond = tensor3(cond, [b, c, t], dev).swap_dims(1, 2);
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
