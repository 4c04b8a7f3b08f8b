//! The affine coupling of a flow step.

use burn::module::Module;
use burn::nn::Linear;
use burn::tensor::{Device, Tensor};
use stylegestures_weights::{CellType, CouplingScale};

use super::sigmoid::sigmoid;
use super::{tensor1, tensor2, transpose, FusedRnn, Ids};
use stylegestures::flow::params::StepParams;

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
    pub(super) fn new(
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
