//! The fused LSTM / GRU layer of the couplings (see the parent module).

use burn::module::{Module, Param};
use burn::tensor::{Device, Tensor};
use stylegestures_weights::CellType;

use super::sigmoid::sigmoid;
use super::{read, tensor1, tensor2, transpose, Ids};
use stylegestures::flow::params::RnnParams;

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
    pub(super) fn new(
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

    pub(super) fn to_params(&self) -> RnnParams {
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
    fn cell(
        &self,
        xp: Tensor<2>,
        st: Option<State>,
        w_hh: &Tensor<2>,
        b_hh: &Tensor<2>,
        gate_scale: &Tensor<2>,
    ) -> State {
        let h = self.hidden;
        if self.cell_code == 0 {
            let (gates, c) = match st {
                Some(State::Lstm { h: hh, c }) => (xp + hh.matmul(w_hh.clone()), Some(c)),
                _ => (xp, None),
            };
            // PyTorch: c' = f c + i g, h' = o tanh(c') (gate blocks i, f, g, o). One sigmoid
            // over all four blocks, the cell block doubled first: tanh(x) = 2 sigmoid(2x) - 1
            // (flex's tanh costs several times its sigmoid per value).
            let s = sigmoid(gates * gate_scale.clone());
            let i = s.clone().narrow(1, 0, h);
            let gg = s
                .clone()
                .narrow(1, 2 * h, h)
                .mul_scalar(2.0)
                .sub_scalar(1.0);
            let o = s.clone().narrow(1, 3 * h, h);
            let nc = match c {
                Some(c) => s.narrow(1, h, h) * c + i * gg,
                None => i * gg,
            };
            let tanh_nc = sigmoid(nc.clone().mul_scalar(2.0))
                .mul_scalar(2.0)
                .sub_scalar(1.0);
            State::Lstm {
                h: o * tanh_nc,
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

    /// `[1, G]`: 2 on the LSTM's cell-gate block, 1 elsewhere (see [`FusedRnn::cell`]); a
    /// constant on the device of `like`.
    fn gate_scale(&self, like: &Tensor<2>) -> Tensor<2> {
        let h = self.hidden;
        let g = like.dims()[1];
        let v: Vec<f32> = (0..g)
            .map(|j| {
                if self.cell_code == 0 && (2 * h..3 * h).contains(&j) {
                    2.0
                } else {
                    1.0
                }
            })
            .collect();
        Tensor::<1>::from_floats(v.as_slice(), &like.device()).reshape([1, g])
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
        let gate_scale = self.gate_scale(&b_hh);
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
                let ns = self.cell(xt, st.take(), &w_hh, &b_hh, &gate_scale);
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
        let gate_scale = self.gate_scale(&b_hh);
        let mut outs = Vec::with_capacity(xs.len());
        let mut st: Option<State> = None;
        for x in xs {
            let xt = x.matmul(w_ih.clone()) + bias.clone();
            let ns = self.cell(xt, st.take(), &w_hh, &b_hh, &gate_scale);
            outs.push(Self::hidden_of(&ns));
            st = Some(ns);
        }
        outs
    }
}
