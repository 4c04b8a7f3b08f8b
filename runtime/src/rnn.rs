//! LSTM and GRU cells with PyTorch's gate order and equations, one time step each.

use crate::linear::{add_vector, Linear};
use crate::math::{sigmoid, tanh};
use crate::Result;
use stylegestures_weights::RnnLayer;

/// LSTM, gates (i, f, g, o): `c' = σ(f) c + σ(i) tanh(g)`, `h' = σ(o) tanh(c')`.
/// `gates` is scratch of `4H`.
pub fn lstm_step(
    lin: &mut Linear<'_>,
    layer: &RnnLayer<'_>,
    x: &[f32],
    h: &mut [f32],
    c: &mut [f32],
    gates: &mut [f32],
) -> Result<()> {
    let hidden = h.len();
    lin.matvec(&layer.w_ih, x, gates, false)?;
    lin.matvec(&layer.w_hh, h, gates, true)?;
    add_vector(&layer.b_ih, gates);
    add_vector(&layer.b_hh, gates);
    let (gi, rest) = gates.split_at(hidden);
    let (gf, rest) = rest.split_at(hidden);
    let (gg, go) = rest.split_at(hidden);
    for j in 0..hidden {
        let cn = sigmoid(gf[j]) * c[j] + sigmoid(gi[j]) * tanh(gg[j]);
        c[j] = cn;
        h[j] = sigmoid(go[j]) * tanh(cn);
    }
    Ok(())
}

/// GRU, gates (r, z, n): `n = tanh(W_in x + b_in + r (W_hn h + b_hn))`,
/// `h' = (1 - z) n + z h`. `gi` and `gh` are scratch of `3H` each.
pub fn gru_step(
    lin: &mut Linear<'_>,
    layer: &RnnLayer<'_>,
    x: &[f32],
    h: &mut [f32],
    gi: &mut [f32],
    gh: &mut [f32],
) -> Result<()> {
    let hidden = h.len();
    lin.matvec(&layer.w_ih, x, gi, false)?;
    add_vector(&layer.b_ih, gi);
    lin.matvec(&layer.w_hh, h, gh, false)?;
    add_vector(&layer.b_hh, gh);
    for j in 0..hidden {
        let r = sigmoid(gi[j] + gh[j]);
        let z = sigmoid(gi[hidden + j] + gh[hidden + j]);
        let n = tanh(gi[2 * hidden + j] + r * gh[2 * hidden + j]);
        h[j] = (1.0 - z) * n + z * h[j];
    }
    Ok(())
}
