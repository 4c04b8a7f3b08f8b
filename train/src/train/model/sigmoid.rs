//! The logistic sigmoid of the couplings, as a backend extension that keeps its output for
//! the backward pass.
//!
//! burn's differentiable sigmoid saves its input and evaluates the sigmoid again in the
//! backward pass (then `sigmoid_backward(output, grad)`). On the CPU that second evaluation
//! (glibc `expf`, one value at a time) was about a tenth of a training step. This one keeps
//! the output instead: the same forward values and the same `sigmoid_backward` on them, so
//! bit for bit the same gradients, with one evaluation instead of two (the output takes the
//! input's place in memory). Its Flex forward is flex's formula (`1 / (1 + e^-x)` for
//! `x >= 0`, `e^x / (1 + e^x)` below) without the branch, which random signs mispredicted:
//! both sides use `e^-|x|`.

use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{unary, Backward, Ops, OpsKind};
use burn::backend::ops::ActivationOps;
use burn::backend::tensor::FloatTensor;
use burn::backend::{backend_extension, Autodiff, Backend, DType, Flex};
use burn::tensor::Tensor;

#[cfg_attr(not(feature = "wgpu"), backend_extension(Flex, Autodiff))]
#[cfg_attr(feature = "wgpu", backend_extension(Flex, Cube, Autodiff))]
pub trait SigmoidKeepingOutput: Backend {
    /// `1 / (1 + e^-x)`.
    fn sigmoid_keeping_output(x: FloatTensor<Self>) -> FloatTensor<Self> {
        Self::sigmoid(x)
    }
}

impl SigmoidKeepingOutput for Flex {
    fn sigmoid_keeping_output(mut x: FloatTensor<Self>) -> FloatTensor<Self> {
        let n = x.layout().num_elements();
        let in_place = x.dtype() == DType::F32
            && x.is_unique()
            && x.layout().is_contiguous()
            && x.layout().start_offset() == 0;
        if !in_place {
            return Self::sigmoid(x);
        }
        for v in x.storage_mut::<f32>()[..n].iter_mut() {
            *v = sigmoid_f32(*v);
        }
        x
    }
}

#[cfg(feature = "wgpu")]
impl SigmoidKeepingOutput for burn::backend::Cube {}

impl<B: Backend + SigmoidKeepingOutput, C: CheckpointStrategy> SigmoidKeepingOutput
    for Autodiff<B, C>
{
    fn sigmoid_keeping_output(x: FloatTensor<Self>) -> FloatTensor<Self> {
        #[derive(Debug)]
        struct KeptOutput;

        impl<B: Backend> Backward<B, 1> for KeptOutput {
            type State = B::FloatTensorPrimitive;

            fn backward(
                self,
                ops: Ops<Self::State, 1>,
                grads: &mut Gradients,
                _checkpointer: &mut Checkpointer,
            ) {
                let output = ops.state;
                unary::<B, _>(ops.parents, ops.node, grads, |grad| {
                    B::sigmoid_backward(output, grad)
                });
            }
        }

        match KeptOutput
            .prepare::<C>([x.node()])
            .compute_bound()
            .stateful()
        {
            OpsKind::Tracked(prep) => {
                let output = B::sigmoid_keeping_output(x.into_primitive());
                prep.finish(output.clone(), output)
            }
            OpsKind::UnTracked(prep) => prep.finish(B::sigmoid_keeping_output(x.into_primitive())),
        }
    }
}

/// flex's f32 sigmoid, value for value, without its branch.
#[inline]
fn sigmoid_f32(x: f32) -> f32 {
    let e = (-x.abs()).exp();
    let numerator = if x >= 0.0 { 1.0 } else { e };
    numerator / (1.0 + e)
}

/// [`SigmoidKeepingOutput`] on a tensor.
pub(super) fn sigmoid<const D: usize>(x: Tensor<D>) -> Tensor<D> {
    use burn::backend::Dispatch;
    Tensor::from_dispatch(<Dispatch as SigmoidKeepingOutput>::sigmoid_keeping_output(
        x.into_dispatch(),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::Device;

    /// Values and gradients are burn's sigmoid's, bit for bit, over both signs, zeros of
    /// both signs, values that saturate, and a tensor that is not contiguous (the fallback).
    #[test]
    fn same_bits_as_burns_sigmoid_forward_and_backward() {
        let dev = Device::flex().autodiff();
        let mut vals: Vec<f32> = (0..4000).map(|i| (i as f32 - 2000.0) * 0.0131).collect();
        vals.extend([0.0, -0.0, 88.0, -104.0, 17.3, -17.3, 1e-30, -1e-30]);
        let n = vals.len();
        let weights: Vec<f32> = (0..n).map(|i| 1.0 + ((i * 37) % 11) as f32 * 0.1).collect();
        let w = Tensor::<1>::from_floats(weights.as_slice(), &dev);
        let run = |f: &dyn Fn(Tensor<2>) -> Tensor<2>, transposed: bool| {
            let x = Tensor::<1>::from_floats(vals.as_slice(), &dev).require_grad();
            let m = x.clone().reshape([n / 4, 4]);
            let m = if transposed { m.swap_dims(0, 1) } else { m };
            let y = f(m);
            let y = if transposed { y.swap_dims(0, 1) } else { y };
            let y = y.reshape([n]);
            let grads = (y.clone() * w.clone()).sum().backward();
            let g = x.grad(&grads).expect("a gradient");
            let bits = |t: Tensor<1>| -> Vec<u32> {
                t.into_data()
                    .try_to_vec::<f32>()
                    .unwrap()
                    .iter()
                    .map(|v| v.to_bits())
                    .collect()
            };
            (bits(y.inner()), bits(g))
        };
        for transposed in [false, true] {
            let (y_burn, g_burn) = run(&burn::tensor::activation::sigmoid::<2>, transposed);
            let (y_ours, g_ours) = run(&sigmoid::<2>, transposed);
            assert_eq!(y_burn, y_ours, "values (transposed: {transposed})");
            assert_eq!(g_burn, g_ours, "gradients (transposed: {transposed})");
        }
    }
}
