//! The MoGlow flow as burn modules (forward direction, for the likelihood and training).
//!
//! Layout inside the model is `[B, T, channels]` (the RNN's); the public entry points take
//! the reference's `[B, D, T]` / `[B, cond, T]` and transpose once.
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
use burn::nn::Linear;
use burn::tensor::activation::sigmoid;
use burn::tensor::{Device, Tensor, TensorData};
use stylegestures_weights::{CellType, CouplingScale, Prior};

use stylegestures::flow::params::{FlowParams, RnnParams, StepParams};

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

/// One fused RNN layer (LSTM or GRU, PyTorch's equations and gate order).
///
/// The input projection of ALL frames is one matmul (`[B*T, in] x [in, gates*H]`); the
/// recurrence is one `[B, H] x [H, gates*H]` matmul per frame. Weights are stored
/// transposed against PyTorch's fused `weight_ih_l0` / `weight_hh_l0`: `w_ih` `[in, gates*H]`,
/// `w_hh` `[H, gates*H]`, column blocks of H in PyTorch's gate order (i, f, g, o for the
/// LSTM; r, z, n for the GRU).
#[derive(Module, Debug)]
pub struct FusedRnn {
    pub w_ih: Param<Tensor<2>>,
    pub w_hh: Param<Tensor<2>>,
    pub b_ih: Param<Tensor<1>>,
    pub b_hh: Param<Tensor<1>>,
    pub hidden: usize,
    /// 0 = LSTM, 1 = GRU.
    pub cell_code: usize,
}

/// Frames per block of the first RNN layer's input projection (see [`FusedRnn::forward`]).
fn block_len(t: usize) -> usize {
    ((t as f64).sqrt().ceil() as usize).max(1)
}

/// The recurrent state of one layer.
// Two tensor handles against one: a few per step, never stored in bulk, so not boxed.
#[allow(clippy::large_enum_variant)]
enum State {
    Lstm { h: Tensor<2>, c: Tensor<2> },
    Gru { h: Tensor<2> },
}

impl FusedRnn {
    fn new(
        ids: &mut Ids,
        rnn: &RnnParams,
        cell: CellType,
        hidden: usize,
        dev: &Device,
    ) -> FusedRnn {
        let g = cell.gates() * hidden;
        let d_in = rnn.w_ih.len() / g;
        FusedRnn {
            w_ih: ids.param(tensor2(&transpose(&rnn.w_ih, g, d_in), d_in, g, dev)),
            w_hh: ids.param(tensor2(&transpose(&rnn.w_hh, g, hidden), hidden, g, dev)),
            b_ih: ids.param(tensor1(&rnn.b_ih, dev)),
            b_hh: ids.param(tensor1(&rnn.b_hh, dev)),
            hidden,
            cell_code: match cell {
                CellType::Lstm => 0,
                CellType::Gru => 1,
            },
        }
    }

    fn to_params(&self) -> RnnParams {
        let [d_in, g] = self.w_ih.val().dims();
        RnnParams {
            w_ih: transpose(&read(self.w_ih.val()), d_in, g),
            w_hh: transpose(&read(self.w_hh.val()), self.hidden, g),
            b_ih: read(self.b_ih.val()),
            b_hh: read(self.b_hh.val()),
        }
    }

    /// One frame: `xp` `[B, G]` is the input projection of the frame (plus both biases for
    /// the LSTM, plus `b_ih` for the GRU); returns the new state (its `h` is the output).
    fn cell(&self, xp: Tensor<2>, st: Option<State>, w_hh: &Tensor<2>, b_hh: &Tensor<2>) -> State {
        let h = self.hidden;
        if self.cell_code == 0 {
            let (gates, c) = match st {
                Some(State::Lstm { h: hh, c }) => (xp + hh.matmul(w_hh.clone()), Some(c)),
                _ => (xp, None),
            };
            // PyTorch: c' = f c + i g, h' = o tanh(c') (gate blocks i, f, g, o).
            let i = sigmoid(gates.clone().narrow(1, 0, h));
            let gg = gates.clone().narrow(1, 2 * h, h).tanh();
            let o = sigmoid(gates.clone().narrow(1, 3 * h, h));
            let nc = match c {
                Some(c) => sigmoid(gates.narrow(1, h, h)) * c + i * gg,
                None => i * gg,
            };
            State::Lstm {
                h: o * nc.clone().tanh(),
                c: nc,
            }
        } else {
            let prev = match st {
                Some(State::Gru { h }) => Some(h),
                _ => None,
            };
            let hp = match &prev {
                Some(hh) => hh.clone().matmul(w_hh.clone()) + b_hh.clone(),
                None => b_hh.clone(),
            };
            // PyTorch: r, z = sigmoid(W_i x + b_i + W_h h + b_h) (blocks r, z),
            // n = tanh(W_in x + b_in + r (W_hn h + b_hn)), h' = (1 - z) n + z h, computed
            // as PyTorch does: n + z (h - n).
            let rz = sigmoid(xp.clone().narrow(1, 0, 2 * h) + hp.clone().narrow(1, 0, 2 * h));
            let r = rz.clone().narrow(1, 0, h);
            let z = rz.narrow(1, h, h);
            let n = (xp.narrow(1, 2 * h, h) + r * hp.narrow(1, 2 * h, h)).tanh();
            let nh = match prev {
                Some(hh) => n.clone() + z * (hh - n),
                None => n.clone() - z * n,
            };
            State::Gru { h: nh }
        }
    }

    fn hidden_of(st: &State) -> Tensor<2> {
        match st {
            State::Lstm { h, .. } | State::Gru { h } => h.clone(),
        }
    }

    /// The bias folded into the input projection, `[1, G]`.
    fn in_bias(&self) -> Tensor<2> {
        let g = self.b_ih.val().dims()[0];
        if self.cell_code == 0 {
            (self.b_ih.val() + self.b_hh.val()).reshape([1, g])
        } else {
            self.b_ih.val().reshape([1, g])
        }
    }

    /// Runs the layer from a zero state over the concatenation (along channels) of `parts`
    /// (each `[B, T, ·]`); returns the output frames (`[B, H]` each).
    ///
    /// The concatenation is never built: each part is multiplied by its rows of `w_ih`. The
    /// input projection is done per block of about sqrt(T) frames (one `[B*len, in] x [in, G]`
    /// matmul each) on slices of the INPUTS, then sliced into frames: slicing a tracked
    /// tensor costs a zero tensor of its whole size in the backward pass, so slicing the
    /// projection of all frames frame by frame would be O(T^2); the inputs here are either
    /// untracked (the conditioning) or narrow (z1).
    pub fn forward(&self, parts: &[Tensor<3>]) -> Vec<Tensor<2>> {
        let [b, t, _] = parts[0].dims();
        let w_ih = self.w_ih.val();
        let [_, g] = w_ih.dims();
        let bias = self.in_bias();
        let mut wp = Vec::with_capacity(parts.len());
        let mut off = 0;
        for p in parts {
            let w = p.dims()[2];
            wp.push(if parts.len() == 1 {
                w_ih.clone()
            } else {
                w_ih.clone().narrow(0, off, w)
            });
            off += w;
        }
        let w_hh = self.w_hh.val();
        let b_hh = self.b_hh.val().reshape([1, g]);
        let bs = block_len(t);
        let mut outs = Vec::with_capacity(t);
        let mut st: Option<State> = None;
        let mut start = 0;
        while start < t {
            let len = bs.min(t - start);
            let mut xp: Option<Tensor<2>> = None;
            for (p, w) in parts.iter().zip(&wp) {
                let pw = p.dims()[2];
                let blk = if len == t {
                    p.clone()
                } else {
                    p.clone().narrow(1, start, len)
                };
                let y = blk.reshape([b * len, pw]).matmul(w.clone());
                xp = Some(match xp {
                    Some(a) => a + y,
                    None => y,
                });
            }
            let xp = (xp.expect("no RNN input") + bias.clone()).reshape([b, len, g]);
            for j in 0..len {
                let xt = if len == 1 {
                    xp.clone().reshape([b, g])
                } else {
                    xp.clone().narrow(1, j, 1).reshape([b, g])
                };
                let ns = self.cell(xt, st.take(), &w_hh, &b_hh);
                outs.push(Self::hidden_of(&ns));
                st = Some(ns);
            }
            start += len;
        }
        outs
    }

    /// Runs the layer from a zero state over input frames `[B, in]`; returns the output
    /// frames.
    pub fn forward_frames(&self, xs: Vec<Tensor<2>>) -> Vec<Tensor<2>> {
        let w_ih = self.w_ih.val();
        let g = w_ih.dims()[1];
        let bias = self.in_bias();
        let w_hh = self.w_hh.val();
        let b_hh = self.b_hh.val().reshape([1, g]);
        let mut outs = Vec::with_capacity(xs.len());
        let mut st: Option<State> = None;
        for x in xs {
            let xt = x.matmul(w_ih.clone()) + bias.clone();
            let ns = self.cell(xt, st.take(), &w_hh, &b_hh);
            outs.push(Self::hidden_of(&ns));
            st = Some(ns);
        }
        outs
    }
}

/// The affine coupling: `h = Linear(RNN([z1, cond]))`, shift = `h[0::2]`,
/// scale = `sigmoid(h[1::2] + 2) + 1e-6` (the reference) or `exp(b tanh(h[1::2] / b))`,
/// `z2 = (z2 + shift) * scale`.
#[derive(Module, Debug)]
pub struct Coupling {
    /// The RNN layers.
    pub rnn: Vec<FusedRnn>,
    pub out: Linear,
    pub z1: usize,
    /// 0: the reference's sigmoid scale; above 0: the bound `b` of the exp scale.
    pub scale_bound: f32,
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

impl Coupling {
    fn new(
        ids: &mut Ids,
        sp: &StepParams,
        cell: CellType,
        coupling: CouplingScale,
        d: usize,
        hidden: usize,
        dev: &Device,
    ) -> Coupling {
        let z1 = d / 2;
        let rnn = sp
            .layers
            .iter()
            .map(|r| FusedRnn::new(ids, r, cell, hidden, dev))
            .collect();
        let out = linear_from(ids, &sp.out_w, &sp.out_b, sp.out_b.len(), hidden, dev);
        let scale_bound = match coupling {
            CouplingScale::Sigmoid => 0.0,
            CouplingScale::Exp { bound } => bound,
        };
        Coupling {
            rnn,
            out,
            z1,
            scale_bound,
        }
    }

    /// `z` `[B, T, D]`, `cond` `[B, T, C]`; the RNN state starts at zero.
    pub fn forward(&self, z: Tensor<3>, cond: Tensor<3>) -> (Tensor<3>, Tensor<1>) {
        let [b, t, d] = z.dims();
        let z2n = d - self.z1;
        let z1 = z.clone().narrow(2, 0, self.z1);
        let z2 = z.narrow(2, self.z1, z2n);
        let mut layers = self.rnn.iter();
        let first = layers.next().expect("coupling without RNN layers");
        let mut h = first.forward(&[z1.clone(), cond]);
        for l in layers {
            h = l.forward_frames(h);
        }
        let h: Tensor<3> = Tensor::stack(h, 1);
        let h = self.out.forward(h).reshape([b, t, z2n, 2]);
        let shift = h.clone().narrow(3, 0, 1).reshape([b, t, z2n]);
        let raw = h.narrow(3, 1, 1).reshape([b, t, z2n]);
        let (scale, log_scale) = if self.scale_bound > 0.0 {
            let bound = self.scale_bound as f64;
            let log_scale = raw.div_scalar(bound).tanh().mul_scalar(bound);
            (log_scale.clone().exp(), log_scale)
        } else {
            let scale = sigmoid(raw.add_scalar(2.0)).add_scalar(1e-6);
            (scale.clone(), scale.log())
        };
        let z2 = (z2 + shift) * scale;
        let logdet = log_scale.sum_dims(&[1, 2]).reshape([b]);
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
