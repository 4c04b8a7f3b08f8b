//! The StyleGestures hparams JSON (`hparams/*.json` of the original repository).
//!
//! Layout: `{Dir, Glow{hidden_channels, K, actnorm_scale, flow_permutation, flow_coupling,
//! network_model, num_layers, LU_decomposed, distribution, distribution_param?}, Data{framerate,
//! seqlen, n_lookahead, dropout}, Optim{name, args{lr, betas, eps}, Schedule{name, args{warmup_steps,
//! minimum}}}, Device, Train{batch_size, num_batches, max_grad_clip, max_grad_norm, ...}, Infer}`.
//! `Glow.hidden_channels` and `Glow.K` are required; every other field falls back to the value
//! of the StyleGestures example hparams. Only the model this project implements is accepted:
//! affine coupling and the LU-decomposed invertible 1x1 conv.

use std::path::Path;

use anyhow::{anyhow, bail, ensure, Context, Result};

const MAX_HIDDEN: usize = 1 << 16;
/// Past poses or future control frames: far more than any model uses (5 and 20).
const MAX_CONTEXT_FRAMES: usize = 10_000;
use serde_json::{Map, Value};

/// Coupling network type (`Glow.network_model`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NetworkModel {
    Lstm,
    Gru,
}

/// Prior of the flow (`Glow.distribution`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Distribution {
    Normal,
    /// Multivariate Student-t with `df` degrees of freedom.
    StudentT {
        df: f64,
    },
}

/// The StyleGestures hparams this project uses.
#[derive(Debug, Clone, PartialEq)]
pub struct Hparams {
    // Glow
    pub hidden_channels: usize,
    pub k: usize,
    pub network_model: NetworkModel,
    /// `Glow.num_layers`: read for completeness; the reference ignores it (FlowNet hard-codes 2).
    pub num_layers: usize,
    pub distribution: Distribution,
    pub actnorm_scale: f64,
    pub flow_coupling: String,
    pub flow_permutation: String,
    pub lu_decomposed: bool,
    // Data
    pub framerate: u32,
    pub seqlen: usize,
    pub n_lookahead: usize,
    pub dropout: f64,
    // Optim
    pub optimizer: String,
    pub lr: f64,
    pub betas: (f64, f64),
    pub eps: f64,
    pub lr_schedule: String,
    pub warmup_steps: u64,
    pub lr_minimum: f64,
    // Train
    pub batch_size: usize,
    pub num_batches: u64,
    /// Gradient value clip; negative disables it (as in the Student-t hparams).
    pub max_grad_clip: f64,
    /// Gradient norm clip; negative disables it.
    pub max_grad_norm: f64,
}

/// Student-t degrees of freedom when the hparams do not give one.
pub const DEFAULT_STUDENT_T_DF: f64 = 50.0;

impl Hparams {
    /// Parse hparams JSON: the bare hparams object, or any object with an `"hparams"` key
    /// holding it (such as a fixture's config.json).
    /// The largest `Glow.hidden_channels` accepted (the GENEA entry has 512).
    pub const MAX_HIDDEN_CHANNELS: usize = MAX_HIDDEN;

    pub fn from_json_str(s: &str) -> Result<Hparams> {
        let v: Value = serde_json::from_str(s).context("hparams are not valid JSON")?;
        Self::from_json_value(&v)
    }

    /// Read and parse an hparams (or config) JSON file; errors name the file.
    pub fn from_file(path: &Path) -> Result<Hparams> {
        let inner = || -> Result<Hparams> {
            let s = std::fs::read_to_string(path).map_err(|e| {
                if e.kind() == std::io::ErrorKind::InvalidData {
                    anyhow!("not a JSON file (not UTF-8 text)")
                } else {
                    anyhow!(e).context("cannot read file")
                }
            })?;
            Self::from_json_str(&s)
        };
        inner().with_context(|| format!("reading hparams {}", path.display()))
    }

    /// Parse an already decoded JSON value (see [`from_json_str`](Self::from_json_str)).
    pub fn from_json_value(v: &Value) -> Result<Hparams> {
        let root = v
            .as_object()
            .ok_or_else(|| anyhow!("hparams JSON is not an object"))?;
        let root = match root.get("hparams") {
            Some(h) => h
                .as_object()
                .ok_or_else(|| anyhow!("`hparams` is not an object"))?,
            None => root,
        };
        let empty = Map::new();
        let glow =
            section(root, "Glow")?.ok_or_else(|| anyhow!("hparams have no `Glow` section"))?;
        let data = section(root, "Data")?.unwrap_or(&empty);
        let optim = section(root, "Optim")?.unwrap_or(&empty);
        let optim_args = section(optim, "args").context("Optim")?.unwrap_or(&empty);
        let schedule = section(optim, "Schedule")
            .context("Optim")?
            .unwrap_or(&empty);
        let schedule_args = section(schedule, "args")
            .context("Optim.Schedule")?
            .unwrap_or(&empty);
        let train = section(root, "Train")?.unwrap_or(&empty);

        let hidden_channels = req_usize(glow, "Glow", "hidden_channels")?;
        let k = req_usize(glow, "Glow", "K")?;
        // Far beyond any trained model, and what the weight blob can hold.
        ensure!(
            (1..=MAX_HIDDEN).contains(&hidden_channels),
            "Glow.hidden_channels is {hidden_channels}; expected 1 to {MAX_HIDDEN}"
        );
        ensure!(
            (1..=stylegestures_weights::MAX_STEPS).contains(&k),
            "Glow.K is {k}; expected 1 to {}",
            stylegestures_weights::MAX_STEPS
        );

        let network_model = match opt_str(glow, "Glow", "network_model")?.unwrap_or("LSTM") {
            s if s.eq_ignore_ascii_case("lstm") => NetworkModel::Lstm,
            s if s.eq_ignore_ascii_case("gru") => NetworkModel::Gru,
            s => bail!("Glow.network_model `{s}` is not supported (expected \"LSTM\" or \"GRU\")"),
        };

        let df = match (
            opt_f64(glow, "Glow", "distribution_param")?,
            opt_f64(glow, "Glow", "df")?,
        ) {
            (Some(a), Some(b)) if a != b => {
                bail!("Glow.distribution_param ({a}) and Glow.df ({b}) disagree")
            }
            (Some(a), _) | (None, Some(a)) => a,
            (None, None) => DEFAULT_STUDENT_T_DF,
        };
        let distribution = match opt_str(glow, "Glow", "distribution")?.unwrap_or("normal") {
            s if s.eq_ignore_ascii_case("normal") => Distribution::Normal,
            s if s.eq_ignore_ascii_case("studentT") => {
                ensure!(
                    df.is_finite() && df > 0.0,
                    "Student-t df must be a positive number, got {df}"
                );
                Distribution::StudentT { df }
            }
            s => bail!(
                "Glow.distribution `{s}` is not supported (expected \"normal\" or \"studentT\")"
            ),
        };

        let flow_coupling = opt_str(glow, "Glow", "flow_coupling")?
            .unwrap_or("affine")
            .to_string();
        ensure!(
            flow_coupling == "affine",
            "Glow.flow_coupling `{flow_coupling}` is not supported (only \"affine\")"
        );
        let flow_permutation = opt_str(glow, "Glow", "flow_permutation")?
            .unwrap_or("invconv")
            .to_string();
        ensure!(
            flow_permutation == "invconv",
            "Glow.flow_permutation `{flow_permutation}` is not supported (only \"invconv\" with LU_decomposed = true)"
        );
        let lu_decomposed = opt_bool(glow, "Glow", "LU_decomposed")?.unwrap_or(true);
        ensure!(
            lu_decomposed,
            "Glow.LU_decomposed = false is not supported (only the LU-decomposed invconv)"
        );

        let betas = match optim_args.get("betas") {
            None | Some(Value::Null) => (0.9, 0.999),
            Some(Value::Array(a)) if a.len() == 2 => {
                let b0 = a[0]
                    .as_f64()
                    .ok_or_else(|| anyhow!("Optim.args.betas[0] is not a number"))?;
                let b1 = a[1]
                    .as_f64()
                    .ok_or_else(|| anyhow!("Optim.args.betas[1] is not a number"))?;
                (b0, b1)
            }
            Some(_) => bail!("Optim.args.betas is not a list of two numbers"),
        };

        let framerate = opt_usize(data, "Data", "framerate")?.unwrap_or(20);
        let framerate =
            u32::try_from(framerate).map_err(|_| anyhow!("Data.framerate is too large"))?;
        ensure!(
            (1..=1000).contains(&framerate),
            "Data.framerate is {framerate}; expected 1 to 1000 frames per second"
        );
        let seqlen = opt_usize(data, "Data", "seqlen")?.unwrap_or(5);
        let n_lookahead = opt_usize(data, "Data", "n_lookahead")?.unwrap_or(20);
        for (name, frames) in [("seqlen", seqlen), ("n_lookahead", n_lookahead)] {
            ensure!(
                frames <= MAX_CONTEXT_FRAMES,
                "Data.{name} is {frames}; expected at most {MAX_CONTEXT_FRAMES} frames"
            );
        }

        Ok(Hparams {
            hidden_channels,
            k,
            network_model,
            num_layers: opt_usize(glow, "Glow", "num_layers")?.unwrap_or(2),
            distribution,
            actnorm_scale: opt_f64(glow, "Glow", "actnorm_scale")?.unwrap_or(1.0),
            flow_coupling,
            flow_permutation,
            lu_decomposed,
            framerate,
            seqlen,
            n_lookahead,
            dropout: opt_f64(data, "Data", "dropout")?.unwrap_or(0.4),
            optimizer: opt_str(optim, "Optim", "name")?
                .unwrap_or("adam")
                .to_string(),
            lr: opt_f64(optim_args, "Optim.args", "lr")?.unwrap_or(1.5e-3),
            betas,
            eps: opt_f64(optim_args, "Optim.args", "eps")?.unwrap_or(1e-8),
            lr_schedule: opt_str(schedule, "Optim.Schedule", "name")?
                .unwrap_or("noam_learning_rate_decay")
                .to_string(),
            warmup_steps: opt_u64(schedule_args, "Optim.Schedule.args", "warmup_steps")?
                .unwrap_or(3000),
            lr_minimum: opt_f64(schedule_args, "Optim.Schedule.args", "minimum")?.unwrap_or(1.5e-4),
            batch_size: opt_usize(train, "Train", "batch_size")?.unwrap_or(80),
            num_batches: opt_u64(train, "Train", "num_batches")?.unwrap_or(80_000),
            max_grad_clip: opt_f64(train, "Train", "max_grad_clip")?.unwrap_or(5.0),
            max_grad_norm: opt_f64(train, "Train", "max_grad_norm")?.unwrap_or(100.0),
        })
    }

    /// Control frames per conditioning vector: `seqlen + 1 + n_lookahead`.
    pub fn control_window(&self) -> usize {
        self.seqlen + 1 + self.n_lookahead
    }
}

fn section<'a>(m: &'a Map<String, Value>, name: &str) -> Result<Option<&'a Map<String, Value>>> {
    match m.get(name) {
        None | Some(Value::Null) => Ok(None),
        Some(Value::Object(o)) => Ok(Some(o)),
        Some(_) => bail!("`{name}` is not an object"),
    }
}

fn get<'a>(m: &'a Map<String, Value>, key: &str) -> Option<&'a Value> {
    m.get(key).filter(|v| !v.is_null())
}

fn opt_f64(m: &Map<String, Value>, sec: &str, key: &str) -> Result<Option<f64>> {
    match get(m, key) {
        None => Ok(None),
        Some(v) => v
            .as_f64()
            .map(Some)
            .ok_or_else(|| anyhow!("{sec}.{key} is not a number ({v})")),
    }
}

fn opt_u64(m: &Map<String, Value>, sec: &str, key: &str) -> Result<Option<u64>> {
    match get(m, key) {
        None => Ok(None),
        Some(v) => {
            if let Some(u) = v.as_u64() {
                return Ok(Some(u));
            }
            // Accept integral floats such as 3000.0.
            match v.as_f64() {
                Some(f) if f >= 0.0 && f.fract() == 0.0 && f < 9.0e15 => Ok(Some(f as u64)),
                _ => bail!("{sec}.{key} is not a non-negative integer ({v})"),
            }
        }
    }
}

fn opt_usize(m: &Map<String, Value>, sec: &str, key: &str) -> Result<Option<usize>> {
    opt_u64(m, sec, key)?
        .map(|u| usize::try_from(u).map_err(|_| anyhow!("{sec}.{key} is too large ({u})")))
        .transpose()
}

fn req_usize(m: &Map<String, Value>, sec: &str, key: &str) -> Result<usize> {
    opt_usize(m, sec, key)?.ok_or_else(|| anyhow!("hparams lack the required field {sec}.{key}"))
}

fn opt_str<'a>(m: &'a Map<String, Value>, sec: &str, key: &str) -> Result<Option<&'a str>> {
    match get(m, key) {
        None => Ok(None),
        Some(Value::String(s)) => Ok(Some(s)),
        Some(v) => bail!("{sec}.{key} is not a string ({v})"),
    }
}

fn opt_bool(m: &Map<String, Value>, sec: &str, key: &str) -> Result<Option<bool>> {
    match get(m, key) {
        None => Ok(None),
        Some(Value::Bool(b)) => Ok(Some(*b)),
        Some(v) => bail!("{sec}.{key} is not true/false ({v})"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn minimal_and_defaults() {
        let h = Hparams::from_json_str(r#"{"Glow": {"hidden_channels": 8, "K": 3}}"#).unwrap();
        assert_eq!((h.hidden_channels, h.k), (8, 3));
        assert_eq!(h.network_model, NetworkModel::Lstm);
        assert_eq!(h.distribution, Distribution::Normal);
        assert_eq!((h.seqlen, h.n_lookahead, h.framerate), (5, 20, 20));
        assert_eq!(h.betas, (0.9, 0.999));
        assert_eq!(h.control_window(), 26);
    }

    #[test]
    fn variants_and_rejections() {
        let h = Hparams::from_json_str(
            r#"{"hparams": {"Glow": {"hidden_channels": 8, "K": 3, "network_model": "gru",
                "distribution": "studentT", "df": 7}}}"#,
        )
        .unwrap();
        assert_eq!(h.network_model, NetworkModel::Gru);
        assert_eq!(h.distribution, Distribution::StudentT { df: 7.0 });
        let h = Hparams::from_json_str(
            r#"{"Glow": {"hidden_channels": 8, "K": 3, "distribution": "studentT"}}"#,
        )
        .unwrap();
        assert_eq!(h.distribution, Distribution::StudentT { df: 50.0 });

        for (bad, msg) in [
            (r#"{"Glow": {"K": 3}}"#, "hidden_channels"),
            (
                r#"{"Glow": {"hidden_channels": 8, "K": 3, "flow_coupling": "additive"}}"#,
                "flow_coupling",
            ),
            (
                r#"{"Glow": {"hidden_channels": 8, "K": 3, "flow_permutation": "shuffle"}}"#,
                "flow_permutation",
            ),
            (
                r#"{"Glow": {"hidden_channels": 8, "K": 3, "LU_decomposed": false}}"#,
                "LU_decomposed",
            ),
            (
                r#"{"Glow": {"hidden_channels": 8, "K": 3, "network_model": "rnn"}}"#,
                "network_model",
            ),
            (
                r#"{"Glow": {"hidden_channels": 8, "K": 3, "distribution": "laplace"}}"#,
                "distribution",
            ),
            (
                r#"{"Glow": {"hidden_channels": -8, "K": 3}}"#,
                "hidden_channels",
            ),
            (
                r#"{"Glow": {"hidden_channels": 8, "K": 3}, "Data": {"seqlen": "5"}}"#,
                "seqlen",
            ),
            (r#"[1, 2]"#, "not an object"),
            (r#"{"Glow": "#, "JSON"),
        ] {
            let e = format!("{:#}", Hparams::from_json_str(bad).unwrap_err());
            assert!(e.contains(msg), "{bad}: {e}");
        }
    }
}
