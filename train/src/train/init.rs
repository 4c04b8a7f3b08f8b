//! Random initial parameters (all randomness from the run's [`Pcg32`]), in the exchange
//! format; the burn model is built from them with `TrainFlow::from_params`.
//!
//! As in the reference: ActNorm bias 0 / logs 0 (replaced by the data-dependent init on the
//! first batch), the 1x1 map from the LU decomposition (partial pivoting) of the Q of a
//! random normal matrix, the recurrent weights and biases U(-1/sqrt(H), 1/sqrt(H)) (PyTorch's
//! LSTM/GRU default) and the final linear layer zero. One deliberate difference: the input
//! weights are U(-1/sqrt(in), 1/sqrt(in)) (fan-in). With PyTorch's bound the 949-wide first
//! layer starts with gate pre-activations of standard deviation ~2 (saturated), which made
//! the speech-conditioned model learn more slowly than one with the control zeroed.
//! `invconv_init = "reverse"` starts the 1x1 maps as the reversed channel order instead.

use stylegestures_runtime::rng::Pcg32;

use super::config::{InvConvInit, TrainConfig};
use stylegestures::flow::linalg::{lu_pivot, qr_q};
use stylegestures::flow::params::{FlowParams, RnnParams, StepParams};

pub fn init_params(
    cfg: &TrainConfig,
    pose_dim: usize,
    control_dim: usize,
    rng: &mut Pcg32,
) -> FlowParams {
    let d = pose_dim;
    let h = cfg.hidden;
    let cell = cfg.cell_type();
    let gates = cell.gates();
    let cond = cfg.cond_dim(pose_dim, control_dim);
    let z1 = d / 2;
    let z2 = d - z1;
    let bound = 1.0 / (h as f32).sqrt();
    let mut spare = None;
    let uni_bound = |rng: &mut Pcg32, n: usize, bound: f32| -> Vec<f32> {
        (0..n)
            .map(|_| (2.0 * rng.uniform() - 1.0) * bound)
            .collect()
    };
    let uni = |rng: &mut Pcg32, n: usize| uni_bound(rng, n, bound);
    let mut steps = Vec::with_capacity(cfg.k);
    for _ in 0..cfg.k {
        let (perm, l, u) = match cfg.invconv_init {
            InvConvInit::Random => {
                let a: Vec<f64> = (0..d * d).map(|_| rng.normal(&mut spare) as f64).collect();
                lu_pivot(&qr_q(&a, d), d)
            }
            InvConvInit::Reverse => {
                let identity: Vec<f64> = (0..d * d)
                    .map(|i| if i / d == i % d { 1.0 } else { 0.0 })
                    .collect();
                ((0..d).rev().collect(), identity.clone(), identity)
            }
        };
        let diag: Vec<f64> = (0..d).map(|i| u[i * d + i]).collect();
        let mut uu = u.clone();
        for i in 0..d {
            uu[i * d + i] = 0.0;
        }
        let mut ll = l.clone();
        for i in 0..d {
            ll[i * d + i] = 0.0;
        }
        let mut layers = Vec::new();
        for layer in 0..2 {
            let d_in = if layer == 0 { z1 + cond } else { h };
            layers.push(RnnParams {
                w_ih: uni_bound(rng, gates * h * d_in, 1.0 / (d_in as f32).sqrt()),
                w_hh: uni(rng, gates * h * h),
                b_ih: uni(rng, gates * h),
                b_hh: uni(rng, gates * h),
            });
        }
        steps.push(StepParams {
            actnorm_bias: vec![0.0; d],
            actnorm_logs: vec![0.0; d],
            perm,
            sign_s: diag
                .iter()
                .map(|&v| if v < 0.0 { -1.0 } else { 1.0 })
                .collect(),
            log_s: diag.iter().map(|&v| v.abs().ln() as f32).collect(),
            l: ll.iter().map(|&v| v as f32).collect(),
            u: uu.iter().map(|&v| v as f32).collect(),
            layers,
            out_w: vec![0.0; 2 * z2 * h],
            out_b: vec![0.0; 2 * z2],
        });
    }
    FlowParams {
        pose_dim,
        control_dim,
        seqlen: cfg.seqlen,
        lookahead: cfg.lookahead,
        hidden: h,
        cell,
        prior: cfg.prior_value(),
        coupling: cfg.coupling(),
        steps,
    }
}

/// Sets to zero every weight by which the first RNN layer of a coupling reads the control
/// window (speech and any style channel: the last `(seqlen + 1 + lookahead) * control_dim`
/// inputs of each frame, after the past poses); returns whether any was not zero already.
/// With these weights zero the control has no effect on the flow (`control_from_step`).
pub fn zero_control_inputs(params: &mut FlowParams) -> bool {
    let window = (params.seqlen + 1 + params.lookahead) * params.control_dim;
    let gates = params.cell.gates() * params.hidden;
    let mut changed = false;
    for step in &mut params.steps {
        let Some(first) = step.layers.first_mut() else {
            continue;
        };
        // PyTorch's layout: `[gates * H, in]`, the control window the last `window` inputs.
        let d_in = first.w_ih.len() / gates.max(1);
        let from = d_in.saturating_sub(window);
        for row in first.w_ih.chunks_exact_mut(d_in.max(1)) {
            for w in &mut row[from..] {
                changed |= *w != 0.0;
                *w = 0.0;
            }
        }
    }
    changed
}
