//! The forward direction (data -> latent) of a blob's flow in f64 on the host: the
//! likelihood behind `stylegestures nll`, independent of the training framework.

use anyhow::{bail, Result};
use stylegestures_runtime::Model;
use stylegestures_weights::{CellType, Prior, Tensor};

fn dense(t: &Tensor<'_>) -> Vec<f64> {
    let n = t.rows as usize * t.cols as usize;
    (0..n).map(|i| t.get(i).unwrap_or(0.0) as f64).collect()
}

fn matvec(w: &[f64], x: &[f64], y: &mut [f64]) {
    let cols = x.len();
    for (r, yv) in y.iter_mut().enumerate() {
        *yv = w[r * cols..(r + 1) * cols]
            .iter()
            .zip(x)
            .map(|(a, b)| a * b)
            .sum();
    }
}

fn sigmoid(x: f64) -> f64 {
    1.0 / (1.0 + (-x).exp())
}

struct Layer {
    w_ih: Vec<f64>,
    w_hh: Vec<f64>,
    b_ih: Vec<f64>,
    b_hh: Vec<f64>,
}

/// One RNN time step, PyTorch equations; `state` is `[h | c]` (LSTM) or `h` (GRU).
fn rnn_step(cell: CellType, l: &Layer, x: &[f64], state: &mut [f64], hidden: usize) {
    let g = cell.gates() * hidden;
    let mut gi = vec![0f64; g];
    let mut gh = vec![0f64; g];
    matvec(&l.w_ih, x, &mut gi);
    matvec(&l.w_hh, &state[..hidden], &mut gh);
    for j in 0..g {
        gi[j] += l.b_ih[j];
        gh[j] += l.b_hh[j];
    }
    match cell {
        CellType::Lstm => {
            for j in 0..hidden {
                let a = |k: usize| gi[k * hidden + j] + gh[k * hidden + j];
                let c = sigmoid(a(1)) * state[hidden + j] + sigmoid(a(0)) * a(2).tanh();
                state[hidden + j] = c;
                state[j] = sigmoid(a(3)) * c.tanh();
            }
        }
        CellType::Gru => {
            for j in 0..hidden {
                let r = sigmoid(gi[j] + gh[j]);
                let z = sigmoid(gi[hidden + j] + gh[hidden + j]);
                let n = (gi[2 * hidden + j] + r * gh[2 * hidden + j]).tanh();
                state[j] = (1.0 - z) * n + z * state[j];
            }
        }
    }
}

/// Per-sequence nll in bits per frame of `x` ([B, D, T]) given `cond` ([B, cond, T]),
/// the reference's layout. RNN states start at zero for each sequence.
pub fn nll(
    model: &Model<'_>,
    x: &[f32],
    cond: &[f32],
    batch: usize,
    frames: usize,
) -> Result<Vec<f64>> {
    let d = model.sizes().pose as f64;
    let prior = model.blob().dims.prior;
    Ok(forward(model, x, cond, batch, frames)?
        .into_iter()
        .map(|(z, logdet)| {
            let logp: f64 = match prior {
                Prior::Normal => z
                    .iter()
                    .flatten()
                    .map(|v| -0.5 * (v * v + (2.0 * std::f64::consts::PI).ln()))
                    .sum(),
                Prior::StudentT { df } => {
                    let df = df as f64;
                    let c = libm::lgamma((df + d) / 2.0)
                        - libm::lgamma(df / 2.0)
                        - d / 2.0 * (std::f64::consts::PI * df).ln();
                    z.iter()
                        .map(|zt| {
                            c - 0.5
                                * (df + d)
                                * (1.0 + zt.iter().map(|v| v * v).sum::<f64>() / df).ln()
                        })
                        .sum()
                }
            };
            -(logdet + logp) / (std::f64::consts::LN_2 * frames as f64)
        })
        .collect())
}

/// The flow's forward direction in f64: per sequence, the latent of every frame (`z[t][c]`)
/// and the total log-determinant. Inputs as for [`nll`].
#[allow(clippy::type_complexity)]
pub fn forward(
    model: &Model<'_>,
    x: &[f32],
    cond: &[f32],
    batch: usize,
    frames: usize,
) -> Result<Vec<(Vec<Vec<f64>>, f64)>> {
    let s = *model.sizes();
    let (d, nc, h) = (s.pose, s.cond, s.hidden);
    if x.len() != batch * d * frames || cond.len() != batch * nc * frames {
        bail!("x must be {batch} x {d} x {frames} and cond {batch} x {nc} x {frames}");
    }
    let blob = model.blob();
    let coupling = blob.coupling;
    let cell = s.cell;
    let per_state = if cell == CellType::Lstm { 2 * h } else { h };
    struct StepW {
        bias: Vec<f64>,
        logs: Vec<f64>,
        w: Vec<f64>,
        w_logdet: f64,
        layers: Vec<Layer>,
        out_w: Vec<f64>,
        out_b: Vec<f64>,
    }
    let mut steps = Vec::new();
    for (k, st) in blob.steps.iter().enumerate() {
        let Some(fw) = &st.forward else {
            bail!("step {k} of this model has no forward parameters")
        };
        steps.push(StepW {
            bias: dense(&fw.actnorm_bias),
            logs: dense(&fw.actnorm_logs),
            w: dense(&fw.weight),
            w_logdet: fw.weight_logdet as f64,
            layers: st
                .layers
                .iter()
                .map(|l| Layer {
                    w_ih: dense(&l.w_ih),
                    w_hh: dense(&l.w_hh),
                    b_ih: dense(&l.b_ih),
                    b_hh: dense(&l.b_hh),
                })
                .collect(),
            out_w: dense(&st.out_w),
            out_b: dense(&st.out_b),
        });
    }
    let mut out = Vec::with_capacity(batch);
    for b in 0..batch {
        // z[t][c]
        let mut z: Vec<Vec<f64>> = (0..frames)
            .map(|t| (0..d).map(|c| x[(b * d + c) * frames + t] as f64).collect())
            .collect();
        let cond_t: Vec<Vec<f64>> = (0..frames)
            .map(|t| {
                (0..nc)
                    .map(|c| cond[(b * nc + c) * frames + t] as f64)
                    .collect()
            })
            .collect();
        let mut logdet = 0f64;
        for st in &steps {
            logdet += frames as f64 * (st.logs.iter().sum::<f64>() + st.w_logdet);
            let mut state = vec![0f64; st.layers.len() * per_state];
            let mut input = vec![0f64; s.z1 + nc];
            let mut hbuf = vec![0f64; 2 * s.z2];
            for t in 0..frames {
                let an: Vec<f64> = (0..d)
                    .map(|c| (z[t][c] + st.bias[c]) * st.logs[c].exp())
                    .collect();
                matvec(&st.w, &an, &mut z[t]);
                input[..s.z1].copy_from_slice(&z[t][..s.z1]);
                input[s.z1..].copy_from_slice(&cond_t[t]);
                for (l, layer) in st.layers.iter().enumerate() {
                    let (below, here) = state.split_at_mut(l * per_state);
                    let xin: Vec<f64> = if l == 0 {
                        input.clone()
                    } else {
                        below[(l - 1) * per_state..][..h].to_vec()
                    };
                    rnn_step(cell, layer, &xin, &mut here[..per_state], h);
                }
                let top = &state[(st.layers.len() - 1) * per_state..][..h];
                matvec(&st.out_w, top, &mut hbuf);
                for c in 0..s.z2 {
                    let shift = hbuf[2 * c] + st.out_b[2 * c];
                    let scale = crate::flow::params::coupling_scale(
                        coupling,
                        hbuf[2 * c + 1] + st.out_b[2 * c + 1],
                    );
                    z[t][s.z1 + c] = (z[t][s.z1 + c] + shift) * scale;
                    logdet += scale.ln();
                }
            }
        }
        out.push((z, logdet));
    }
    Ok(out)
}

/// The inputs of `nll`: poses X (B x D x T) and conditioning COND (B x cond x T), as .npy.
pub struct NllInputs {
    pub x: Vec<f32>,
    pub cond: Vec<f32>,
    /// Sequences B.
    pub batch: usize,
    /// Frames T.
    pub frames: usize,
}

impl NllInputs {
    /// Reads both files and checks that they agree on B and T.
    pub fn read(x: &std::path::Path, cond: &std::path::Path) -> Result<NllInputs> {
        let xa = crate::io::npy::read_npy(x)?;
        let ca = crate::io::npy::read_npy(cond)?;
        let (batch, frames) = match (xa.shape.as_slice(), ca.shape.as_slice()) {
            ([b, _, t], [b2, _, t2]) if b == b2 && t == t2 => (*b, *t),
            _ => bail!(
                "X must be B x D x T and COND B x cond x T with the same B and T (got {:?} and {:?})",
                xa.shape,
                ca.shape
            ),
        };
        Ok(NllInputs {
            x: xa.data,
            cond: ca.data,
            batch,
            frames,
        })
    }
}
