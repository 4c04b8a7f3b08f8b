//! The parameters of a StyleGestures flow in plain f32 vectors, independent of where they
//! came from (a PyTorch checkpoint or our own training) and of the blob.

use stylegestures_weights::{CellType, CouplingScale, Prior};

/// A coupling's scale from its network's output `h` (see [`CouplingScale`]), in f64.
pub fn coupling_scale(kind: CouplingScale, h: f64) -> f64 {
    match kind {
        CouplingScale::Sigmoid => 1.0 / (1.0 + (-(h + 2.0)).exp()) + 1e-6,
        CouplingScale::Exp { bound } => {
            let b = bound as f64;
            (b * (h / b).tanh()).exp()
        }
    }
}

/// One RNN layer, PyTorch layout: `w_ih` `[gates*H, in]`, `w_hh` `[gates*H, H]`, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct RnnParams {
    pub w_ih: Vec<f32>,
    pub w_hh: Vec<f32>,
    pub b_ih: Vec<f32>,
    pub b_hh: Vec<f32>,
}

/// One flow step (ActNorm, LU-decomposed 1x1 map, affine coupling), forward direction.
#[derive(Debug, Clone, PartialEq)]
pub struct StepParams {
    pub actnorm_bias: Vec<f32>,
    pub actnorm_logs: Vec<f32>,
    /// `perm[i] = j` where row i of the permutation matrix P has its 1 in column j.
    pub perm: Vec<usize>,
    pub sign_s: Vec<f32>,
    pub log_s: Vec<f32>,
    /// `[D, D]`, only the strict lower triangle is used.
    pub l: Vec<f32>,
    /// `[D, D]`, only the strict upper triangle is used.
    pub u: Vec<f32>,
    pub layers: Vec<RnnParams>,
    /// `[2*z2, H]`
    pub out_w: Vec<f32>,
    pub out_b: Vec<f32>,
}

/// A whole flow.
#[derive(Debug, Clone, PartialEq)]
pub struct FlowParams {
    pub pose_dim: usize,
    pub control_dim: usize,
    pub seqlen: usize,
    pub lookahead: usize,
    pub hidden: usize,
    pub cell: CellType,
    pub prior: Prior,
    /// How the couplings make their scale (the reference's sigmoid unless trained otherwise).
    pub coupling: CouplingScale,
    pub steps: Vec<StepParams>,
}

impl FlowParams {
    pub fn cond_dim(&self) -> usize {
        self.seqlen * self.pose_dim + (self.seqlen + 1 + self.lookahead) * self.control_dim
    }

    /// [`Self::cond_dim`], or `None` where it overflows (dimensions read from a file).
    pub fn checked_cond_dim(&self) -> Option<usize> {
        let past = self.seqlen.checked_mul(self.pose_dim)?;
        let window = self.seqlen.checked_add(1)?.checked_add(self.lookahead)?;
        past.checked_add(window.checked_mul(self.control_dim)?)
    }

    pub fn layers(&self) -> usize {
        self.steps.first().map_or(0, |s| s.layers.len())
    }

    /// Checks that every tensor has the length the dimensions require and every permutation
    /// is one, so that a flow read from a file cannot make later code index out of range.
    pub fn check_shapes(&self) -> anyhow::Result<()> {
        use anyhow::{bail, ensure};
        let d = self.pose_dim;
        ensure!(d >= 2, "pose_dim {d}: need at least 2");
        ensure!(self.control_dim >= 1, "control_dim must be at least 1");
        ensure!(self.seqlen >= 1, "seqlen must be at least 1");
        ensure!(self.hidden >= 1, "hidden must be at least 1");
        ensure!(!self.steps.is_empty(), "a flow needs at least one step");
        // The dimensions may come from a file: every size below is computed with checks.
        let overflow = || anyhow::anyhow!("the flow's dimensions overflow");
        let mul = |a: usize, b: usize| a.checked_mul(b).ok_or_else(overflow);
        let gates = mul(self.hidden, self.cell.gates())?;
        let (z1, z2) = (d / 2, d - d / 2);
        let first_in = self
            .checked_cond_dim()
            .and_then(|c| c.checked_add(z1))
            .ok_or_else(|| anyhow::anyhow!("conditioning size overflows"))?;
        let layers = self.layers();
        ensure!(
            layers >= 1,
            "a coupling network needs at least one RNN layer"
        );
        let check = |k: usize, name: &str, got: usize, want: usize| -> anyhow::Result<()> {
            if got != want {
                bail!("step {k}: {name} has {got} values, the dimensions need {want}");
            }
            Ok(())
        };
        for (k, st) in self.steps.iter().enumerate() {
            ensure!(
                st.layers.len() == layers,
                "step {k}: {} RNN layers, step 0 has {layers}",
                st.layers.len()
            );
            for (name, v) in [
                ("actnorm_bias", &st.actnorm_bias),
                ("actnorm_logs", &st.actnorm_logs),
                ("sign_s", &st.sign_s),
                ("log_s", &st.log_s),
            ] {
                check(k, name, v.len(), d)?;
            }
            check(k, "perm", st.perm.len(), d)?;
            let mut seen = vec![false; d];
            for &j in &st.perm {
                ensure!(
                    j < d && !seen[j],
                    "step {k}: perm is not a permutation of 0..{d}"
                );
                seen[j] = true;
            }
            check(k, "l", st.l.len(), mul(d, d)?)?;
            check(k, "u", st.u.len(), mul(d, d)?)?;
            for (i, l) in st.layers.iter().enumerate() {
                let input = if i == 0 { first_in } else { self.hidden };
                check(k, &format!("rnn{i}.w_ih"), l.w_ih.len(), mul(gates, input)?)?;
                check(
                    k,
                    &format!("rnn{i}.w_hh"),
                    l.w_hh.len(),
                    mul(gates, self.hidden)?,
                )?;
                check(k, &format!("rnn{i}.b_ih"), l.b_ih.len(), gates)?;
                check(k, &format!("rnn{i}.b_hh"), l.b_hh.len(), gates)?;
            }
            check(k, "out_w", st.out_w.len(), mul(mul(2, z2)?, self.hidden)?)?;
            check(k, "out_b", st.out_b.len(), mul(2, z2)?)?;
        }
        Ok(())
    }
}
