//! ActNorm and the LU-decomposed invertible 1x1 map of a flow step.

use super::{tensor1, tensor2, Ids};
use burn::module::{Module, Param};
use burn::tensor::{Device, Tensor};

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
    pub(super) fn new(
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
