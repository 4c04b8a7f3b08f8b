//! The training configuration: TOML (our own) or the original StyleGestures hparams JSON.

use std::path::Path;

use anyhow::{bail, Context, Result};
use serde::{Deserialize, Serialize};
use stylegestures_weights::{CellType, Prior};

use stylegestures::import::{Distribution, Hparams, NetworkModel};

/// Coupling network cell.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Cell {
    Lstm,
    Gru,
}

/// Prior of the flow.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PriorKind {
    Normal,
    #[serde(alias = "student_t", alias = "studentT")]
    StudentT,
}

/// How each flow step's 1x1 map starts.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum InvConvInit {
    /// A random rotation (the LU decomposition of the Q of a random normal matrix), as the
    /// reference: every channel mixed with every other from the start.
    #[default]
    Random,
    /// The channel order reversed (Glow's `reverse` permutation), L and U the identity: no
    /// mixing at the start, and each step's coupling transforms the half the previous step
    /// conditioned on. The maps still learn any mixing the data asks for.
    Reverse,
}

/// Where the training runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum TrainDevice {
    /// burn's `flex` CPU backend, one thread (bit-exact resume).
    Cpu,
    /// burn's wgpu GPU backend (needs a build with `-p stylegestures-train --features wgpu`).
    Wgpu,
}

/// Everything a training run needs. Defaults are the GENEA 2020 StyleGestures entry.
/// Every field is optional in TOML; unknown keys are refused.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    // model
    /// Flow steps K.
    pub k: usize,
    /// RNN hidden size H.
    pub hidden: usize,
    pub cell: Cell,
    pub prior: PriorKind,
    /// Student-t degrees of freedom (used when `prior = "studentt"`).
    pub df: f64,
    /// Past poses in the conditioning.
    pub seqlen: usize,
    /// Future control frames in the conditioning.
    pub lookahead: usize,
    // data
    /// Windows per batch.
    pub batch_size: usize,
    /// Frames per training window (for the data source and the benchmark).
    pub window: usize,
    /// Probability of zeroing each past-pose slot of the conditioning (per slot and frame).
    pub pose_dropout: f64,
    /// Multiplies the standardised speech features (folded into the exported scalers); below 1
    /// it slows the first layer's learning from the many speech inputs (see docs/training.md).
    pub control_gain: f64,
    /// Joint renames for data whose skeleton names joints otherwise (a `[joint_map]` table,
    /// name in the files = name the model uses, e.g. GENEA 2022's `b_r_arm = "RightArm"`);
    /// applied to every BVH as it is read.
    pub joint_map: std::collections::BTreeMap<String, String>,
    /// Train on those of the model's 15 joints the skeleton has (after `joint_map`) instead
    /// of requiring all of them.
    pub allow_missing_joints: bool,
    /// The joints whose rotations are the pose (upper body only; default: the 15 GENEA
    /// upper-body joints). Naming the root keeps its rotation, the body's sway about the
    /// hips (only its position is zeroed); naming the legs lets the model move them.
    pub joints: Option<Vec<String>>,
    /// `"upper"` (default: the 15 upper-body joints, hip-centric, as the GENEA entry) or
    /// `"full"`: the reference's full-body joints (legs included) and the root's travel over
    /// the floor, so the model can shift its weight and step (`synth` integrates the travel).
    pub body: stylegestures::motion::root::Body,
    /// A gesture-style control: `"height"`, `"velocity"` or `"radius"` (StyleGestures' MG-H,
    /// MG-V, MG-R), appended to the speech features; `synth --style` then steers it.
    pub style: Option<stylegestures::motion::style::Style>,
    /// 0 (default): the reference's coupling scale `sigmoid(h + 2)`, which can only widen the
    /// generated distribution. Above 0: `exp(b * tanh(h / b))` with this bound `b` (at most
    /// 10), which can narrow it too (an extension of the reference; the blob records it).
    pub coupling_bound: f64,
    /// `"random"` (default, the reference) or `"reverse"`: how the 1x1 maps start.
    pub invconv_init: InvConvInit,
    /// Gaussian noise added to the past poses of the conditioning in training (never to the
    /// target, never in validation or synthesis), per channel this many times that channel's
    /// frame-to-frame standard deviation in the training data. 0 (default, as the reference):
    /// none. The model then learns to continue from slightly wrong past poses, as it must at
    /// synthesis from its own samples (see docs/training.md).
    pub pose_noise: f64,
    /// A second kind of noise on the past poses in training: one offset per training window
    /// and pose channel, the same on every past-pose slot and frame of the window, drawn with
    /// this many times the channel's standard deviation (the data are standardised, so the
    /// std is 1). 0 (default, as the reference): none. At synthesis a sampled trajectory
    /// drifts slowly away from the data (arms that stay raised in pauses); this shows the
    /// model past poses that are off by a steady amount with a clean target, so it learns to
    /// pull back towards what the speech implies (see docs/training.md).
    pub pose_offset_noise: f64,
    /// Gaussian noise added to every speech input (the mel bands of the control, not a style
    /// channel) of the conditioning in training (never in validation or synthesis, nor in a
    /// `--zero-control` run), this many times each channel's standard deviation, drawn afresh
    /// for every value. 0 (default, as the reference): none. A
    /// regulariser of the many speech weights: without it a small model fits its training
    /// speech far better than new speech of the same kind (train/tests/coupling.rs).
    pub control_noise: f64,
    /// Room-noise augmentation of the speech inputs in training (never in validation or
    /// synthesis, nor in a `--zero-control` run): each training window's noise floor is raised
    /// by a random `U(0, noise_floor_db)` dB, adding in power the data's silence spectrum
    /// (the quietest training frames) that many dB louder to every frame of the window. 0
    /// (default, as the reference): none. Teaches a model that a louder room is still a pause:
    /// without it the bundled model moved in pauses in proportion to its files' noise floor.
    pub noise_floor_db: f64,
    /// Steps trained with the control (speech and any style channel) zeroed before it is fed
    /// at all. Until then the run is its `--zero-control` twin bit for bit: the control's
    /// weights in the first RNN layer of every coupling start at zero and, with zero inputs,
    /// get no gradient; validation sees the control, which those zero weights ignore. From
    /// this step on the control is fed (and its augmentations applied), and the weights start
    /// from zero, so the model only learns what the speech adds to dynamics it has already
    /// learnt. A run resumed at this step from a twin's checkpoint continues exactly as this
    /// run would (the weights are zeroed there too). 0 (default, as the reference): fed from
    /// the start.
    pub control_from_step: u64,
    // optimisation
    /// Total optimisation steps.
    pub steps: u64,
    /// Peak learning rate of the Noam schedule.
    pub lr: f64,
    pub warmup: u64,
    /// Lower bound of the learning rate after the warm-up.
    pub lr_floor: f64,
    /// Over the run's last `lr_anneal` steps the learning rate falls along a half cosine to
    /// 0 (0, the default: the Noam schedule to the end, as the reference).
    pub lr_anneal: u64,
    pub beta1: f64,
    pub beta2: f64,
    pub eps: f64,
    /// Clip every gradient value to [-v, v]; negative = off. Always off for Student-t.
    pub clip_value: f64,
    /// Clip the global gradient norm; negative = off. Always off for Student-t.
    pub clip_norm: f64,
    /// Seed of the run's PCG32 (initialisation, batches, dropout).
    pub seed: u64,
    // bookkeeping
    /// Log the training loss every N steps (0 = never).
    pub log_every: u64,
    /// Validation NLL every N steps (0 = never).
    pub val_every: u64,
    /// Checkpoint every N steps (0 = only at the end).
    pub checkpoint_every: u64,
    /// Numbered copies of the last N checkpoints, kept in `RUN/checkpoints/` as
    /// `step_0000400.sgtrain` besides the latest (`RUN/checkpoint.sgtrain`, what `--resume`
    /// reads); 0 keeps only the latest. Any of them exports (`export RUN/checkpoints/FILE`).
    pub keep_checkpoints: u32,
    /// Call the sample callback every N steps (0 = never).
    pub sample_every: u64,
    /// Start afresh even if the run folder already holds a checkpoint (it is replaced).
    pub overwrite: bool,
    /// Show the progress bar.
    pub progress: bool,
    /// `"cpu"` (default) or `"wgpu"`. Not part of the model: a run may be resumed on the
    /// other device (then not bit for bit).
    pub device: TrainDevice,
    /// CPU threads for the matrix products and reductions (burn flex through rayon); 1, the
    /// default, is one thread. Not part of the model: the same run gives the same bits with
    /// any count (`train/tests/train_run.rs`), so a run may be resumed with another.
    pub threads: usize,
    /// Each batch is cut into this many consecutive parts whose gradients (each scaled by
    /// its share of the items) are summed; with `threads` of 2 or more the parts run at the
    /// same time, each on its own copy of the model. 1 (default): the whole batch at once.
    /// Part of the maths (a sum of parts rounds differently from the whole), so the numbers
    /// depend on it, but not on `threads`. With 2 threads, 2 parts make a step about 1.6x
    /// faster (docs/training.md).
    pub batch_chunks: usize,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            k: 16,
            hidden: 512,
            cell: Cell::Lstm,
            prior: PriorKind::Normal,
            df: 50.0,
            seqlen: 5,
            lookahead: 20,
            batch_size: 80,
            window: 95,
            pose_dropout: 0.4,
            control_gain: 1.0,
            joint_map: Default::default(),
            allow_missing_joints: false,
            joints: None,
            body: Default::default(),
            style: None,
            coupling_bound: 0.0,
            invconv_init: InvConvInit::Random,
            pose_noise: 0.0,
            pose_offset_noise: 0.0,
            control_noise: 0.0,
            noise_floor_db: 0.0,
            control_from_step: 0,
            steps: 80_000,
            lr: 1.5e-3,
            warmup: 3000,
            lr_floor: 1.5e-4,
            lr_anneal: 0,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            clip_value: 5.0,
            clip_norm: 100.0,
            seed: 0,
            log_every: 50,
            val_every: 500,
            checkpoint_every: 1000,
            keep_checkpoints: 3,
            sample_every: 40_000,
            overwrite: false,
            progress: true,
            device: TrainDevice::Cpu,
            threads: 1,
            batch_chunks: 1,
        }
    }
}

impl TrainConfig {
    /// Reads a TOML config, or the original StyleGestures hparams JSON (`.json`, or any file
    /// whose first non-blank character is `{`).
    pub fn from_file(path: &Path) -> Result<TrainConfig> {
        let text = std::fs::read_to_string(path).map_err(|e| {
            if e.kind() == std::io::ErrorKind::InvalidData {
                anyhow::anyhow!("{}: not a config file (not UTF-8 text)", path.display())
            } else {
                anyhow::anyhow!(e).context(format!("{}: cannot read config", path.display()))
            }
        })?;
        let is_json = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("json"))
            || text.trim_start().starts_with('{');
        let cfg = if is_json {
            Self::from_hparams_json(&text)
        } else {
            Self::from_toml_str(&text)
        }
        .with_context(|| format!("{}: bad training config", path.display()))?;
        cfg.validate()
            .with_context(|| format!("{}: bad training config", path.display()))?;
        Ok(cfg)
    }

    pub fn from_toml_str(s: &str) -> Result<TrainConfig> {
        // toml's own message spans several lines (a snippet with a caret): one line here.
        let cfg: TrainConfig = toml::from_str(s).map_err(|e| {
            let at = match e.span() {
                Some(span) => {
                    let before = &s[..span.start.min(s.len())];
                    let line = before.matches('\n').count() + 1;
                    let column = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
                    format!(" at line {line}, column {column}")
                }
                None => String::new(),
            };
            // The explanation: the lines of the full message that are not its heading or
            // the snippet (`  |`, `2 | hidden =`).
            let full = e.to_string();
            let why: Vec<&str> = full
                .lines()
                .skip(1)
                .map(str::trim)
                .filter(|l| !l.is_empty() && !l.contains('|'))
                .collect();
            let why = match (why.is_empty(), e.message().trim()) {
                (false, _) => why.join("; "),
                // toml says nothing for a value cut off at the end of the file.
                (true, "") => "a value is missing or incomplete".to_string(),
                (true, m) => m.to_string(),
            };
            anyhow::anyhow!("invalid TOML{at}: {why}")
        })?;
        cfg.validate()?;
        Ok(cfg)
    }

    pub fn to_toml_string(&self) -> String {
        toml::to_string(self).expect("TrainConfig serialises")
    }

    /// Maps the StyleGestures hparams (Glow.K, hidden_channels, network_model, distribution,
    /// Train.batch_size / num_batches / max_grad_clip / max_grad_norm / *_gap, Optim.args,
    /// Optim.Schedule.args, Data.seqlen / n_lookahead / dropout) onto a config.
    pub fn from_hparams_json(s: &str) -> Result<TrainConfig> {
        let hp = Hparams::from_json_str(s)?;
        let mut cfg = TrainConfig {
            k: hp.k,
            hidden: hp.hidden_channels,
            cell: match hp.network_model {
                NetworkModel::Lstm => Cell::Lstm,
                NetworkModel::Gru => Cell::Gru,
            },
            seqlen: hp.seqlen,
            lookahead: hp.n_lookahead,
            pose_dropout: hp.dropout,
            batch_size: hp.batch_size,
            steps: hp.num_batches,
            lr: hp.lr,
            beta1: hp.betas.0,
            beta2: hp.betas.1,
            eps: hp.eps,
            warmup: hp.warmup_steps,
            lr_floor: hp.lr_minimum,
            clip_value: hp.max_grad_clip,
            clip_norm: hp.max_grad_norm,
            ..TrainConfig::default()
        };
        match hp.distribution {
            Distribution::Normal => cfg.prior = PriorKind::Normal,
            Distribution::StudentT { df } => {
                cfg.prior = PriorKind::StudentT;
                cfg.df = df;
            }
        }
        if !hp.optimizer.eq_ignore_ascii_case("adam") {
            bail!("Optim.name `{}` is not supported (only adam)", hp.optimizer);
        }
        if !hp.lr_schedule.starts_with("noam") {
            bail!(
                "Optim.Schedule.name `{}` is not supported (only noam_learning_rate_decay)",
                hp.lr_schedule
            );
        }
        // The bookkeeping gaps the Hparams parser does not keep.
        let v: serde_json::Value = serde_json::from_str(s)?;
        let root = v.get("hparams").unwrap_or(&v);
        let train = root.get("Train");
        let gap = |key: &str| train.and_then(|t| t.get(key)).and_then(|g| g.as_u64());
        if let Some(g) = gap("scalar_log_gap") {
            cfg.log_every = g;
        }
        if let Some(g) = gap("validation_log_gap") {
            cfg.val_every = g;
        }
        if let Some(g) = gap("checkpoints_gap") {
            cfg.checkpoint_every = g;
        }
        if let Some(g) = gap("plot_gap") {
            cfg.sample_every = g;
        }
        cfg.validate()?;
        Ok(cfg)
    }

    pub fn validate(&self) -> Result<()> {
        if let Some(joints) = &self.joints {
            anyhow::ensure!(
                !joints.is_empty(),
                "joints is empty; name at least one joint"
            );
            anyhow::ensure!(
                self.body == stylegestures::motion::root::Body::Upper,
                "joints applies to body = \"upper\"; \"full\" uses the reference's full-body joints"
            );
            let mut seen = std::collections::BTreeSet::new();
            if let Some(twice) = joints.iter().find(|j| !seen.insert(j.as_str())) {
                anyhow::bail!("joints names '{twice}' twice");
            }
        }
        // Upper bounds far beyond any trained model (the GENEA entry: k 16, hidden 512, batch
        // 80, window 95), so that a typo cannot ask for terabytes; k as the blob allows.
        let max_k = stylegestures_weights::MAX_STEPS;
        anyhow::ensure!(
            (1..=max_k).contains(&self.k),
            "k is {}; expected 1 to {max_k}",
            self.k
        );
        anyhow::ensure!(
            (1..=1 << 16).contains(&self.hidden),
            "hidden is {}; expected 1 to 65536",
            self.hidden
        );
        for (name, v) in [
            ("seqlen", self.seqlen),
            ("lookahead", self.lookahead),
            ("batch_size", self.batch_size),
            ("window", self.window),
        ] {
            anyhow::ensure!(v <= 100_000, "{name} is {v}; expected at most 100000");
        }
        anyhow::ensure!(
            self.seqlen > 0,
            "seqlen must be at least 1 (the flow conditions on past poses)"
        );
        anyhow::ensure!(self.batch_size > 0, "batch_size must be positive");
        anyhow::ensure!(self.window > 0, "window must be positive");
        anyhow::ensure!(
            (0.0..1.0).contains(&self.pose_dropout),
            "pose_dropout must be in [0, 1)"
        );
        anyhow::ensure!(self.lr > 0.0 && self.lr.is_finite(), "lr must be positive");
        anyhow::ensure!(
            self.control_gain > 0.0 && self.control_gain.is_finite(),
            "control_gain must be positive"
        );
        anyhow::ensure!(
            (0.0..=10.0).contains(&self.coupling_bound),
            "coupling_bound must be 0 (the reference's sigmoid) or in (0, 10]"
        );
        anyhow::ensure!(
            (0.0..=100.0).contains(&self.pose_noise),
            "pose_noise must be in [0, 100] (times each channel's frame-to-frame std)"
        );
        anyhow::ensure!(
            (0.0..=10.0).contains(&self.pose_offset_noise),
            "pose_offset_noise must be in [0, 10] (times each channel's std)"
        );
        anyhow::ensure!(
            (0.0..=10.0).contains(&self.control_noise),
            "control_noise must be in [0, 10] (times each channel's std)"
        );
        anyhow::ensure!(
            (0.0..=40.0).contains(&self.noise_floor_db),
            "noise_floor_db must be in [0, 40] (dB)"
        );
        anyhow::ensure!(self.lr_floor >= 0.0, "lr_floor must not be negative");
        anyhow::ensure!(self.eps > 0.0, "eps must be positive");
        anyhow::ensure!(
            (0.0..1.0).contains(&self.beta1) && (0.0..1.0).contains(&self.beta2),
            "betas must be in [0, 1)"
        );
        anyhow::ensure!(
            (1..=1024).contains(&self.threads),
            "threads is {}; expected 1 to 1024",
            self.threads
        );
        anyhow::ensure!(
            (1..=self.batch_size.min(1024)).contains(&self.batch_chunks),
            "batch_chunks is {}; expected 1 to the batch size ({})",
            self.batch_chunks,
            self.batch_size
        );
        anyhow::ensure!(
            self.device != TrainDevice::Wgpu || cfg!(feature = "wgpu"),
            "device = \"wgpu\" needs a build with the wgpu feature \
             (cargo build --release -p stylegestures-train --features wgpu)"
        );
        if self.prior == PriorKind::StudentT {
            anyhow::ensure!(
                self.df > 0.0 && self.df.is_finite(),
                "df must be positive for the Student-t prior"
            );
        }
        Ok(())
    }

    /// Conditioning channels for `pose_dim` poses and `control_dim` control features.
    pub fn cond_dim(&self, pose_dim: usize, control_dim: usize) -> usize {
        self.seqlen * pose_dim + (self.seqlen + 1 + self.lookahead) * control_dim
    }

    pub fn cell_type(&self) -> CellType {
        match self.cell {
            Cell::Lstm => CellType::Lstm,
            Cell::Gru => CellType::Gru,
        }
    }

    /// The coupling scale `coupling_bound` selects.
    pub fn coupling(&self) -> stylegestures_weights::CouplingScale {
        if self.coupling_bound > 0.0 {
            stylegestures_weights::CouplingScale::Exp {
                bound: self.coupling_bound as f32,
            }
        } else {
            stylegestures_weights::CouplingScale::Sigmoid
        }
    }

    pub fn prior_value(&self) -> Prior {
        match self.prior {
            PriorKind::Normal => Prior::Normal,
            PriorKind::StudentT => Prior::StudentT { df: self.df as f32 },
        }
    }

    /// The value clip in effect (None: off, for a negative value or the Student-t prior).
    pub fn effective_clip_value(&self) -> Option<f64> {
        (self.prior == PriorKind::Normal && self.clip_value >= 0.0).then_some(self.clip_value)
    }

    /// The norm clip in effect (None: off, for a negative value or the Student-t prior).
    pub fn effective_clip_norm(&self) -> Option<f64> {
        (self.prior == PriorKind::Normal && self.clip_norm >= 0.0).then_some(self.clip_norm)
    }

    /// True when `other` describes the same model (what a checkpoint can be resumed with).
    pub fn same_model(&self, other: &TrainConfig) -> bool {
        self.k == other.k
            && self.hidden == other.hidden
            && self.cell == other.cell
            && self.prior == other.prior
            && (self.prior == PriorKind::Normal || self.df == other.df)
            && self.seqlen == other.seqlen
            && self.lookahead == other.lookahead
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn batch_chunks_must_fit_the_batch() {
        let ok = TrainConfig::from_toml_str("batch_size = 8\nbatch_chunks = 8").unwrap();
        assert_eq!(ok.batch_chunks, 8);
        assert_eq!(TrainConfig::default().batch_chunks, 1);
        for bad in ["batch_chunks = 0", "batch_size = 8\nbatch_chunks = 9"] {
            let e = TrainConfig::from_toml_str(bad).unwrap_err();
            assert!(e.to_string().contains("batch_chunks is"), "{bad}: {e}");
        }
    }

    #[test]
    fn control_noise_must_be_a_sane_multiple() {
        let ok = TrainConfig::from_toml_str("control_noise = 0.5").unwrap();
        assert_eq!(ok.control_noise, 0.5);
        assert_eq!(TrainConfig::default().control_noise, 0.0);
        for bad in [
            "control_noise = -0.1",
            "control_noise = nan",
            "control_noise = 11.0",
        ] {
            let e = TrainConfig::from_toml_str(bad).unwrap_err();
            assert!(
                e.to_string().contains("control_noise must be in [0, 10]"),
                "{bad}: {e}"
            );
        }
    }

    #[test]
    fn pose_offset_noise_must_be_a_sane_multiple() {
        let ok = TrainConfig::from_toml_str("pose_offset_noise = 0.5").unwrap();
        assert_eq!(ok.pose_offset_noise, 0.5);
        assert_eq!(TrainConfig::default().pose_offset_noise, 0.0);
        for bad in [
            "pose_offset_noise = -0.1",
            "pose_offset_noise = nan",
            "pose_offset_noise = 11.0",
        ] {
            let e = TrainConfig::from_toml_str(bad).unwrap_err();
            assert!(
                e.to_string()
                    .contains("pose_offset_noise must be in [0, 10]"),
                "{bad}: {e}"
            );
        }
    }

    #[test]
    fn joints_must_be_a_list_of_distinct_names_for_the_upper_body() {
        let ok = TrainConfig::from_toml_str(r#"joints = ["Spine", "Hips", "LeftLeg"]"#).unwrap();
        assert_eq!(ok.joints.as_deref().map(<[String]>::len), Some(3));
        assert_eq!(TrainConfig::default().joints, None);
        for (bad, why) in [
            ("joints = []", "joints is empty"),
            (r#"joints = ["Spine", "Spine"]"#, "names 'Spine' twice"),
            (
                "joints = [\"Spine\"]\nbody = \"full\"",
                "joints applies to body = \"upper\"",
            ),
        ] {
            let e = TrainConfig::from_toml_str(bad).unwrap_err();
            assert!(e.to_string().contains(why), "{bad}: {e}");
        }
    }

    #[test]
    fn pose_noise_must_be_a_sane_multiple() {
        let ok = TrainConfig::from_toml_str("pose_noise = 0.25").unwrap();
        assert_eq!(ok.pose_noise, 0.25);
        ok.validate().unwrap();
        assert_eq!(TrainConfig::default().pose_noise, 0.0);
        for bad in [
            "pose_noise = -0.1",
            "pose_noise = nan",
            "pose_noise = 1000.0",
        ] {
            let e = TrainConfig::from_toml_str(bad).unwrap_err();
            assert!(
                e.to_string().contains("pose_noise must be in [0, 100]"),
                "{bad}: {e}"
            );
        }
    }
}
