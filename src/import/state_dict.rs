//! Maps an original StyleGestures state dict (`flow.layers.{k}.*`) onto [`FlowParams`].

use crate::flow::params::{FlowParams, RnnParams, StepParams};
use anyhow::{bail, Context, Result};
use stylegestures_weights::{CellType, Prior};

/// Looks a tensor up by key: its shape and values.
pub type Lookup<'a> = dyn Fn(&str) -> Option<(Vec<usize>, &'a [f32])> + 'a;

/// What the state dict alone does not say.
#[derive(Debug, Clone, Copy)]
pub struct TorchLayout {
    pub cell: CellType,
    pub prior: Prior,
    pub seqlen: usize,
    pub lookahead: usize,
}

fn fetch<'a>(get: &Lookup<'a>, key: &str, shape: &[usize]) -> Result<&'a [f32]> {
    let (got, data) = get(key).with_context(|| format!("checkpoint has no tensor {key}"))?;
    if got != shape {
        bail!("tensor {key} has shape {got:?}, expected {shape:?}");
    }
    Ok(data)
}

/// Builds the flow from a state dict. The number of steps, D, H and the cond width are
/// read off the tensors; `layout` gives the rest.
pub fn flow_from_state_dict(get: &Lookup<'_>, layout: TorchLayout) -> Result<FlowParams> {
    let rnn = match layout.cell {
        CellType::Lstm => "lstm",
        CellType::Gru => "gru",
    };
    let gates = layout.cell.gates();
    let (bias_shape, _) = get("flow.layers.0.actnorm.bias")
        .context("checkpoint has no flow.layers.0.actnorm.bias: not a StyleGestures model")?;
    let d = match bias_shape.as_slice() {
        [1, d, 1] => *d,
        other => bail!("flow.layers.0.actnorm.bias has shape {other:?}, expected [1, D, 1]"),
    };
    let w0 = format!("flow.layers.0.f.{rnn}.weight_ih_l0");
    let (w0_shape, _) = get(&w0).with_context(|| {
        format!(
            "checkpoint has no {w0}: wrong network model? (hparams say {:?})",
            layout.cell
        )
    })?;
    let (h, rnn_in) = match w0_shape.as_slice() {
        [g, i] if g % gates == 0 => (g / gates, *i),
        other => bail!("{w0} has shape {other:?}, expected [{gates}*H, in]"),
    };
    let cond = rnn_in
        .checked_sub(d / 2)
        .context("RNN input narrower than D/2")?;
    let window = layout.seqlen + 1 + layout.lookahead;
    let past = layout.seqlen * d;
    if cond < past || !(cond - past).is_multiple_of(window) {
        bail!(
            "cond width {cond} does not fit seqlen {} and lookahead {} with D = {d}",
            layout.seqlen,
            layout.lookahead
        );
    }
    let control_dim = (cond - past) / window;
    let mut steps = Vec::new();
    for k in 0.. {
        let p = format!("flow.layers.{k}");
        if get(&format!("{p}.actnorm.bias")).is_none() {
            break;
        }
        let perm_m = fetch(get, &format!("{p}.invconv.p"), &[d, d])?;
        let mut perm = Vec::with_capacity(d);
        for i in 0..d {
            let row = &perm_m[i * d..(i + 1) * d];
            let ones: Vec<usize> = (0..d).filter(|&j| row[j] == 1.0).collect();
            if ones.len() != 1 || row.iter().filter(|&&v| v != 0.0).count() != 1 {
                bail!("{p}.invconv.p is not a permutation matrix (row {i})");
            }
            perm.push(ones[0]);
        }
        let mut layers = Vec::new();
        for l in 0.. {
            let key = format!("{p}.f.{rnn}.weight_ih_l{l}");
            if get(&key).is_none() {
                break;
            }
            let input = if l == 0 { rnn_in } else { h };
            layers.push(RnnParams {
                w_ih: fetch(get, &key, &[gates * h, input])?.to_vec(),
                w_hh: fetch(get, &format!("{p}.f.{rnn}.weight_hh_l{l}"), &[gates * h, h])?.to_vec(),
                b_ih: fetch(get, &format!("{p}.f.{rnn}.bias_ih_l{l}"), &[gates * h])?.to_vec(),
                b_hh: fetch(get, &format!("{p}.f.{rnn}.bias_hh_l{l}"), &[gates * h])?.to_vec(),
            });
        }
        if layers.is_empty() {
            bail!("{p} has no {rnn} layers");
        }
        let z2 = d - d / 2;
        steps.push(StepParams {
            actnorm_bias: fetch(get, &format!("{p}.actnorm.bias"), &[1, d, 1])?.to_vec(),
            actnorm_logs: fetch(get, &format!("{p}.actnorm.logs"), &[1, d, 1])?.to_vec(),
            perm,
            sign_s: fetch(get, &format!("{p}.invconv.sign_s"), &[d])?.to_vec(),
            log_s: fetch(get, &format!("{p}.invconv.log_s"), &[d])?.to_vec(),
            l: fetch(get, &format!("{p}.invconv.l"), &[d, d])?.to_vec(),
            u: fetch(get, &format!("{p}.invconv.u"), &[d, d])?.to_vec(),
            layers,
            out_w: fetch(get, &format!("{p}.f.linear.weight"), &[2 * z2, h])?.to_vec(),
            out_b: fetch(get, &format!("{p}.f.linear.bias"), &[2 * z2])?.to_vec(),
        });
    }
    Ok(FlowParams {
        pose_dim: d,
        control_dim,
        seqlen: layout.seqlen,
        lookahead: layout.lookahead,
        hidden: h,
        cell: layout.cell,
        prior: layout.prior,
        // The original code's coupling.
        coupling: stylegestures_weights::CouplingScale::Sigmoid,
        steps,
    })
}
