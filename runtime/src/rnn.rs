//! LSTM and GRU cells with PyTorch's gate order and equations, one time step each.

use crate::linear::{add_vector, Linear};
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
    lin.matvec(&layer.w_ih, x, gates, false)?;
    lin.matvec(&layer.w_hh, h, gates, true)?;
    add_vector(&layer.b_ih, gates);
    add_vector(&layer.b_hh, gates);
    lin.cell(|k| k.lstm_cell(gates, c, h))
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
    lin.matvec(&layer.w_ih, x, gi, false)?;
    add_vector(&layer.b_ih, gi);
    lin.matvec(&layer.w_hh, h, gh, false)?;
    add_vector(&layer.b_hh, gh);
    lin.cell(|k| k.gru_cell(gi, gh, h))
}
