//! Optimiser pieces: burn's Adam, the Noam learning-rate schedule with a floor, and gradient
//! clipping by value then by global norm (PyTorch's `clip_grad_value_` / `clip_grad_norm_`).

use burn::module::{Module, ModuleVisitor, Param};
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::tensor::Tensor;

use super::config::TrainConfig;

/// burn's Adam with the config's betas and epsilon (PyTorch's Adam update exactly: burn
/// scales epsilon by the bias correction the same way).
pub fn adam(cfg: &TrainConfig) -> ModuleOptimizer {
    AdamConfig::new()
        .with_beta_1(cfg.beta1 as f32)
        .with_beta_2(cfg.beta2 as f32)
        .with_epsilon(cfg.eps as f32)
        .init()
}

/// Learning rate of the step that follows `global_step` completed steps (0-based):
/// `s = global_step + 1`, `lr = peak * w^0.5 * min(s * w^-1.5, s^-0.5)`, floored at `floor`
/// once `global_step > w` (as the reference's `noam_learning_rate_decay`).
pub fn noam_lr(peak: f64, warmup: u64, floor: f64, global_step: u64) -> f64 {
    let s = global_step as f64 + 1.0;
    let w = warmup.max(1) as f64;
    let lr = peak * w.sqrt() * (s * w.powf(-1.5)).min(s.powf(-0.5));
    if global_step > warmup && lr < floor {
        floor
    } else {
        lr
    }
}

/// The learning rate of the step after `global_step` completed steps: [`noam_lr`], then
/// over the run's last `cfg.lr_anneal` steps multiplied by a half cosine from 1 down to 0
/// (below the floor: the last steps settle the weights). A function of the step and the
/// config only, so resume stays exact; a run extended to more steps anneals at its new end.
pub fn scheduled_lr(cfg: &TrainConfig, global_step: u64) -> f64 {
    let lr = noam_lr(cfg.lr, cfg.warmup, cfg.lr_floor, global_step);
    let start = cfg.steps.saturating_sub(cfg.lr_anneal);
    if cfg.lr_anneal == 0 || global_step < start {
        return lr;
    }
    // Step `start` gets the full rate, the run's last step (steps - 1) 1/anneal of a half wave
    // before 0.
    let p = (global_step - start) as f64 / cfg.lr_anneal as f64;
    lr * 0.5 * (1.0 + (std::f64::consts::PI * p.min(1.0)).cos())
}

struct ClipValue<'a> {
    grads: &'a mut GradientsParams,
    v: f64,
}

impl ModuleVisitor for ClipValue<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        if let Some(g) = self.grads.remove::<D>(param.id) {
            self.grads.register::<D>(param.id, g.clamp(-self.v, self.v));
        }
    }
}

struct SumSquares<'a> {
    grads: &'a GradientsParams,
    acc: Option<Tensor<1>>,
}

impl ModuleVisitor for SumSquares<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        if let Some(g) = self.grads.get::<D>(param.id) {
            let s = g.square().sum();
            self.acc = Some(match self.acc.take() {
                Some(a) => a + s,
                None => s,
            });
        }
    }
}

struct Scale<'a> {
    grads: &'a mut GradientsParams,
    f: f64,
}

impl ModuleVisitor for Scale<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        if let Some(g) = self.grads.remove::<D>(param.id) {
            self.grads.register::<D>(param.id, g.mul_scalar(self.f));
        }
    }
}

struct AddInto<'a> {
    into: &'a mut GradientsParams,
    from: &'a mut GradientsParams,
}

impl ModuleVisitor for AddInto<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        if let Some(b) = self.from.remove::<D>(param.id) {
            let sum = match self.into.remove::<D>(param.id) {
                Some(a) => a + b,
                None => b,
            };
            self.into.register::<D>(param.id, sum);
        }
    }
}

/// Adds every gradient of `from` to `into` (per parameter of `module`; `from` is emptied).
pub fn add_gradients<M: Module>(
    module: &M,
    into: &mut GradientsParams,
    from: &mut GradientsParams,
) {
    module.visit(&mut AddInto { into, from });
}

/// The global L2 norm of the gradients of `module`'s parameters.
pub fn grad_norm<M: Module>(module: &M, grads: &GradientsParams) -> f64 {
    let mut v = SumSquares { grads, acc: None };
    module.visit(&mut v);
    v.acc
        .map(|a| (a.into_scalar::<f32>() as f64).sqrt())
        .unwrap_or(0.0)
}

/// Clips by value (`[-value, value]`) then by global norm (PyTorch: scale by
/// `max_norm / (norm + 1e-6)` when that is below 1). Returns the gradient norm after the
/// value clip (before the norm clip), the number PyTorch's `clip_grad_norm_` returns.
pub fn clip_gradients<M: Module>(
    module: &M,
    grads: &mut GradientsParams,
    value: Option<f64>,
    max_norm: Option<f64>,
) -> Option<f64> {
    if let Some(v) = value {
        module.visit(&mut ClipValue { grads, v });
    }
    let max_norm = max_norm?;
    let norm = grad_norm(module, grads);
    let coef = max_norm / (norm + 1e-6);
    if coef < 1.0 {
        module.visit(&mut Scale { grads, f: coef });
    }
    Some(norm)
}
