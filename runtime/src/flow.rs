//! One reverse flow step: affine coupling undone with the step's RNN, then the folded
//! inverse of the 1x1 map and ActNorm.

use crate::linear::{add_vector, Linear};
use crate::math::{exp, sigmoid, tanh};
use crate::rnn::{gru_step, lstm_step};
use crate::Result;
use stylegestures_weights::{CellType, CouplingScale, ModelSizes, Step};

/// Scratch the step needs, borrowed from the synthesizer's arena.
pub struct StepScratch<'s> {
    /// `[z1 | cond]`; the cond part is already filled by the caller.
    pub input: &'s mut [f32],
    pub gates: &'s mut [f32],
    pub coupling: &'s mut [f32],
    pub tmp: &'s mut [f32],
    pub linear: Linear<'s>,
}

/// Runs the step's RNN one frame on `[z1, cond]`, advancing `state` (this step's layers).
fn coupling_net(
    step: &Step<'_>,
    s: &ModelSizes,
    state: &mut [f32],
    sc: &mut StepScratch<'_>,
) -> Result<()> {
    let hidden = s.hidden;
    let per_layer = match s.cell {
        CellType::Lstm => 2 * hidden,
        CellType::Gru => hidden,
    };
    for (l, layer) in step.layers.iter().enumerate() {
        let (below, here) = state.split_at_mut(l * per_layer);
        let x: &[f32] = if l == 0 {
            sc.input
        } else {
            &below[(l - 1) * per_layer..][..hidden]
        };
        let (h, rest) = here.split_at_mut(hidden);
        match s.cell {
            CellType::Lstm => {
                lstm_step(&mut sc.linear, layer, x, h, &mut rest[..hidden], sc.gates)?
            }
            CellType::Gru => {
                let (gi, gh) = sc.gates.split_at_mut(s.gate_rows);
                gru_step(&mut sc.linear, layer, x, h, gi, gh)?
            }
        }
    }
    let top = &state[(s.layers - 1) * per_layer..][..hidden];
    sc.linear.matvec(&step.out_w, top, sc.coupling, false)?;
    add_vector(&step.out_b, sc.coupling);
    Ok(())
}

/// `z <- step^-1(z)` given the conditioning already in `sc.input[z1..]`.
pub fn reverse_step(
    step: &Step<'_>,
    coupling: CouplingScale,
    s: &ModelSizes,
    z: &mut [f32],
    state: &mut [f32],
    sc: &mut StepScratch<'_>,
) -> Result<()> {
    sc.input[..s.z1].copy_from_slice(&z[..s.z1]);
    coupling_net(step, s, state, sc)?;
    // "cross" split: even outputs shift, odd outputs scale.
    for (zc, hc) in z[s.z1..].iter_mut().zip(sc.coupling.chunks_exact(2)) {
        let scale = match coupling {
            CouplingScale::Sigmoid => sigmoid(hc[1] + 2.0) + 1e-6,
            CouplingScale::Exp { bound } => exp(bound * tanh(hc[1] / bound)),
        };
        *zc = *zc / scale - hc[0];
    }
    sc.linear.matvec(&step.inverse, z, sc.tmp, false)?;
    add_vector(&step.inverse_bias, sc.tmp);
    z.copy_from_slice(sc.tmp);
    Ok(())
}
