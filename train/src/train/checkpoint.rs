//! Training checkpoints: one self-contained file, written atomically.
//!
//! Layout: the 8 bytes `SGTRAIN2`, a little-endian u64 header length, the header (JSON:
//! step, the PCG32 state, the full [`TrainConfig`], the flow's shape, per step the fixed
//! permutation `perm`, `sign_s` and the ActNorm `initialised` flag, and the list of tensors
//! with their lengths), then every tensor as little-endian f32 in the listed order, then
//! burn's optimiser record (`OptimizerRecord::into_bytes`, Adam's moments and step counts,
//! keyed by the model's fixed parameter ids).

use std::path::{Path, PathBuf};

use anyhow::{bail, ensure, Context, Result};
#[cfg(feature = "trainer")]
use burn::optim::{ModuleOptimizer, OptimizerRecord};
#[cfg(feature = "trainer")]
use burn::tensor::Bytes;
use serde::{Deserialize, Serialize};
use stylegestures_weights::{CellType, Prior};

use super::config::TrainConfig;
use stylegestures::flow::params::{FlowParams, RnnParams, StepParams};

const MAGIC: &[u8; 8] = b"SGTRAIN2";
/// File name of the latest checkpoint inside a run folder.
pub const CHECKPOINT_FILE: &str = "checkpoint.sgtrain";
/// Folder of the numbered checkpoints inside a run folder.
pub const NUMBERED_DIR: &str = "checkpoints";

#[derive(Serialize, Deserialize)]
struct StepMeta {
    perm: Vec<usize>,
    sign_s: Vec<f32>,
    initialised: bool,
    layers: usize,
}

#[derive(Serialize, Deserialize)]
struct Header {
    format: String,
    step: u64,
    rng_state: u64,
    rng_inc: u64,
    config: TrainConfig,
    pose_dim: usize,
    control_dim: usize,
    seqlen: usize,
    lookahead: usize,
    hidden: usize,
    cell: String,
    student_df: f64,
    steps: Vec<StepMeta>,
    tensors: Vec<(String, usize)>,
    optimizer_bytes: usize,
}

/// What a checkpoint holds.
pub struct Checkpoint {
    pub step: u64,
    pub rng: (u64, u64),
    pub config: TrainConfig,
    pub params: FlowParams,
    pub initialised: Vec<bool>,
    /// burn's optimiser record bytes (empty before the first step).
    pub optimizer: Vec<u8>,
}

fn step_tensors(k: usize, s: &StepParams) -> Vec<(String, &[f32])> {
    let mut v: Vec<(String, &[f32])> = vec![
        (format!("{k}.actnorm_bias"), &s.actnorm_bias),
        (format!("{k}.actnorm_logs"), &s.actnorm_logs),
        (format!("{k}.log_s"), &s.log_s),
        (format!("{k}.l"), &s.l),
        (format!("{k}.u"), &s.u),
    ];
    for (i, l) in s.layers.iter().enumerate() {
        v.push((format!("{k}.rnn{i}.w_ih"), &l.w_ih));
        v.push((format!("{k}.rnn{i}.w_hh"), &l.w_hh));
        v.push((format!("{k}.rnn{i}.b_ih"), &l.b_ih));
        v.push((format!("{k}.rnn{i}.b_hh"), &l.b_hh));
    }
    v.push((format!("{k}.out_w"), &s.out_w));
    v.push((format!("{k}.out_b"), &s.out_b));
    v
}

/// The optimiser's state as bytes.
#[cfg(feature = "trainer")]
pub fn optimizer_bytes(optim: &ModuleOptimizer) -> Result<Vec<u8>> {
    let bytes = optim
        .to_record()
        .into_bytes()
        .map_err(|e| anyhow::anyhow!("cannot serialise the optimiser state: {e:?}"))?;
    Ok(bytes.to_vec())
}

/// Restores optimiser state saved with [`optimizer_bytes`] into `optim`.
#[cfg(feature = "trainer")]
pub fn load_optimizer(optim: ModuleOptimizer, bytes: &[u8]) -> Result<ModuleOptimizer> {
    if bytes.is_empty() {
        return Ok(optim);
    }
    let rec = OptimizerRecord::from_bytes(Bytes::from_bytes_vec(bytes.to_vec()))
        .map_err(|e| anyhow::anyhow!("bad optimiser state in the checkpoint: {e:?}"))?;
    Ok(optim.load_record(rec))
}

impl Checkpoint {
    pub fn to_bytes(&self) -> Result<Vec<u8>> {
        let p = &self.params;
        let mut tensors = Vec::new();
        let mut data: Vec<u8> = Vec::new();
        for (k, s) in p.steps.iter().enumerate() {
            for (name, v) in step_tensors(k, s) {
                tensors.push((name, v.len()));
                for x in v {
                    data.extend_from_slice(&x.to_le_bytes());
                }
            }
        }
        let header = Header {
            format: "stylegestures-train-checkpoint".into(),
            step: self.step,
            rng_state: self.rng.0,
            rng_inc: self.rng.1,
            config: self.config.clone(),
            pose_dim: p.pose_dim,
            control_dim: p.control_dim,
            seqlen: p.seqlen,
            lookahead: p.lookahead,
            hidden: p.hidden,
            cell: match p.cell {
                CellType::Lstm => "lstm".into(),
                CellType::Gru => "gru".into(),
            },
            student_df: match p.prior {
                Prior::Normal => 0.0,
                Prior::StudentT { df } => df as f64,
            },
            steps: p
                .steps
                .iter()
                .zip(&self.initialised)
                .map(|(s, &init)| StepMeta {
                    perm: s.perm.clone(),
                    sign_s: s.sign_s.clone(),
                    initialised: init,
                    layers: s.layers.len(),
                })
                .collect(),
            tensors,
            optimizer_bytes: self.optimizer.len(),
        };
        let hjson = serde_json::to_vec(&header)?;
        let mut out = Vec::with_capacity(16 + hjson.len() + data.len() + self.optimizer.len());
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&(hjson.len() as u64).to_le_bytes());
        out.extend_from_slice(&hjson);
        out.extend_from_slice(&data);
        out.extend_from_slice(&self.optimizer);
        Ok(out)
    }

    pub fn from_bytes(b: &[u8]) -> Result<Checkpoint> {
        ensure!(
            b.len() >= 16 && &b[..8] == MAGIC,
            "not a stylegestures training checkpoint"
        );
        let hlen = u64::from_le_bytes([b[8], b[9], b[10], b[11], b[12], b[13], b[14], b[15]]);
        // Sizes from the file are checked before any arithmetic on them.
        let header_end = usize::try_from(hlen)
            .ok()
            .and_then(|n| n.checked_add(16))
            .filter(|&end| end <= b.len())
            .context("checkpoint truncated (header)")?;
        let h: Header =
            serde_json::from_slice(&b[16..header_end]).context("bad checkpoint header")?;
        let mut pos = header_end;
        let mut map = std::collections::HashMap::new();
        for (name, len) in &h.tensors {
            let end = len
                .checked_mul(4)
                .and_then(|n| n.checked_add(pos))
                .filter(|&end| end <= b.len())
                .with_context(|| format!("checkpoint truncated (tensor {name})"))?;
            let v: Vec<f32> = b[pos..end]
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect();
            // A diverged run's parameters are of no use to resume or export.
            ensure!(
                v.iter().all(|x| x.is_finite()),
                "checkpoint tensor {name} holds NaN or infinity"
            );
            map.insert(name.clone(), v);
            pos = end;
        }
        ensure!(
            pos.checked_add(h.optimizer_bytes) == Some(b.len()),
            "checkpoint size does not match its header"
        );
        let optimizer = b[pos..].to_vec();
        let mut take = |n: String| -> Result<Vec<f32>> {
            map.remove(&n)
                .with_context(|| format!("checkpoint lacks tensor {n}"))
        };
        let mut steps = Vec::new();
        for (k, m) in h.steps.iter().enumerate() {
            let mut layers = Vec::new();
            for i in 0..m.layers {
                layers.push(RnnParams {
                    w_ih: take(format!("{k}.rnn{i}.w_ih"))?,
                    w_hh: take(format!("{k}.rnn{i}.w_hh"))?,
                    b_ih: take(format!("{k}.rnn{i}.b_ih"))?,
                    b_hh: take(format!("{k}.rnn{i}.b_hh"))?,
                });
            }
            steps.push(StepParams {
                actnorm_bias: take(format!("{k}.actnorm_bias"))?,
                actnorm_logs: take(format!("{k}.actnorm_logs"))?,
                perm: m.perm.clone(),
                sign_s: m.sign_s.clone(),
                log_s: take(format!("{k}.log_s"))?,
                l: take(format!("{k}.l"))?,
                u: take(format!("{k}.u"))?,
                layers,
                out_w: take(format!("{k}.out_w"))?,
                out_b: take(format!("{k}.out_b"))?,
            });
        }
        let cell = match h.cell.as_str() {
            "lstm" => CellType::Lstm,
            "gru" => CellType::Gru,
            c => bail!("checkpoint has an unknown cell type `{c}`"),
        };
        let coupling = h.config.coupling();
        let checkpoint = Checkpoint {
            step: h.step,
            rng: (h.rng_state, h.rng_inc),
            config: h.config,
            initialised: h.steps.iter().map(|s| s.initialised).collect(),
            params: FlowParams {
                pose_dim: h.pose_dim,
                control_dim: h.control_dim,
                seqlen: h.seqlen,
                lookahead: h.lookahead,
                hidden: h.hidden,
                cell,
                prior: if h.student_df > 0.0 {
                    Prior::StudentT {
                        df: h.student_df as f32,
                    }
                } else {
                    Prior::Normal
                },
                coupling,
                steps,
            },
            optimizer,
        };
        checkpoint
            .params
            .check_shapes()
            .context("checkpoint tensors do not match its dimensions")?;
        Ok(checkpoint)
    }

    pub fn save(&self, path: &Path) -> Result<()> {
        stylegestures::io::files::write_atomic(path, &self.to_bytes()?)
    }

    pub fn load(path: &Path) -> Result<Checkpoint> {
        let b = std::fs::read(path).with_context(|| format!("{}: cannot read", path.display()))?;
        Self::from_bytes(&b).with_context(|| format!("{}: bad checkpoint", path.display()))
    }
}

/// The file name of the numbered checkpoint of `step`.
pub fn numbered_name(step: u64) -> String {
    format!("step_{step:07}.sgtrain")
}

/// The numbered checkpoints in `run_dir/checkpoints`, oldest first.
pub fn numbered_checkpoints(run_dir: &Path) -> Result<Vec<(u64, PathBuf)>> {
    let dir = run_dir.join(NUMBERED_DIR);
    let mut found = Vec::new();
    let entries = match std::fs::read_dir(&dir) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(found),
        Err(e) => return Err(e).with_context(|| format!("{}: cannot list", dir.display())),
    };
    for entry in entries {
        let path = entry
            .with_context(|| format!("{}: cannot list", dir.display()))?
            .path();
        let step = path.file_name().and_then(|n| n.to_str()).and_then(|n| {
            n.strip_prefix("step_")?
                .strip_suffix(".sgtrain")?
                .parse()
                .ok()
        });
        if let Some(step) = step {
            found.push((step, path));
        }
    }
    found.sort();
    Ok(found)
}

/// Saves `ck` as the run's latest checkpoint and, with `keep > 0`, as a numbered one, then
/// removes numbered checkpoints beyond the `keep` newest, and any of a later step than `ck`
/// (left by a run that was resumed from an earlier state). Each file is written atomically,
/// the latest first, so a kill at any moment leaves a complete latest checkpoint.
pub fn save_to_run(ck: &Checkpoint, run_dir: &Path, keep: u32) -> Result<()> {
    let bytes = ck.to_bytes()?;
    stylegestures::io::files::write_atomic(&run_dir.join(CHECKPOINT_FILE), &bytes)?;
    if keep == 0 {
        return Ok(());
    }
    let dir = run_dir.join(NUMBERED_DIR);
    std::fs::create_dir_all(&dir).with_context(|| format!("{}: cannot create", dir.display()))?;
    stylegestures::io::files::write_atomic(&dir.join(numbered_name(ck.step)), &bytes)?;
    let numbered = numbered_checkpoints(run_dir)?;
    let kept_from = numbered
        .iter()
        .filter(|(s, _)| *s <= ck.step)
        .count()
        .saturating_sub(keep as usize);
    for (i, (step, path)) in numbered.iter().enumerate() {
        let older = i < kept_from;
        if older || *step > ck.step {
            std::fs::remove_file(path)
                .with_context(|| format!("{}: cannot remove", path.display()))?;
        }
    }
    Ok(())
}
