//! Glue between the dataset, the training loop and the blob: `train`, `export`, and the
//! samples written during training.

use crate::dataset::{Dataset, DatasetConfig};
use crate::train::{self, BatchSource, TrainBatch, TrainConfig, TrainSummary};
use anyhow::{bail, Context, Result};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use stylegestures::flow::export::{build_blob, BlobMeta, Quant, SkeletonMeta};
use stylegestures::flow::params::FlowParams;
use stylegestures_runtime::rng::Pcg32;

/// The dataset as the training loop sees it. With `zero_control` the speech features are
/// replaced by zeros (the ablation that shows whether a model uses the speech).
pub struct DatasetSource<'a> {
    pub dataset: &'a Dataset,
    pub zero_control: bool,
}

impl DatasetSource<'_> {
    fn convert(&self, mut b: TrainBatch) -> TrainBatch {
        if self.zero_control {
            train::zero_control_window(&mut b, self.dataset.config.seqlen);
        }
        b
    }
}

impl BatchSource for DatasetSource<'_> {
    fn pose_dim(&self) -> usize {
        self.dataset.pose_dim()
    }
    fn speech_channels(&self) -> usize {
        // The mel bands; not the style channel after them, and none when zeroed.
        let style = usize::from(self.dataset.config.style.is_some());
        if self.zero_control {
            0
        } else {
            self.dataset.control_dim().saturating_sub(style)
        }
    }
    fn control_dim(&self) -> usize {
        self.dataset.control_dim()
    }
    fn train_batch(&self, rng: &mut Pcg32, batch: usize) -> TrainBatch {
        // Windows uniformly with replacement; the loop applies the pose dropout itself.
        let list = self.dataset.window_list(false);
        let windows: Vec<(bool, usize, usize)> = (0..batch)
            .map(|_| {
                let (seq, start) = list[rng.next_u32() as usize % list.len().max(1)];
                (false, seq, start)
            })
            .collect();
        self.convert(self.dataset.window_batch(&windows, None))
    }
    fn validation_batches(&self, batch: usize) -> Vec<TrainBatch> {
        self.dataset
            .validation_batches(batch)
            .into_iter()
            .map(|b| self.convert(b))
            .collect()
    }
    fn pose_step_std(&self) -> Vec<f32> {
        self.dataset.pose_step_std()
    }
    fn noise_floor(&self) -> Option<train::NoiseFloor> {
        let speech = self.speech_channels();
        if speech == 0 {
            return None;
        }
        let sc = &self.dataset.scalers;
        let silence = silence_frame(self.dataset);
        let raw = |c: usize| silence[c] * sc.control_std[c] + sc.control_mean[c];
        Some(train::NoiseFloor {
            mean: sc.control_mean[..speech].to_vec(),
            std: sc.control_std[..speech].to_vec(),
            silence: (0..speech).map(raw).collect(),
        })
    }
}

/// What a run needs besides its checkpoint to become a blob: written to `RUN/data.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RunData {
    pub data_dir: PathBuf,
    pub dataset: DatasetConfig,
    pub scalers: crate::dataset::Scalers,
    pub silence: Vec<f32>,
    pub pose_names: Vec<String>,
    pub pose_joints: Vec<String>,
    pub skeleton_hierarchy: String,
    pub constant_frame: Vec<f32>,
    pub heldout: Vec<String>,
    pub zero_control: bool,
    /// The style channel's training quantiles (0%, 5%, ..., 100%), with `dataset.style`.
    #[serde(default)]
    pub style_quantiles: Option<Vec<f32>>,
    /// The standardised rest pose synthesis starts from (per channel, the median pose of each
    /// training file's quietest 5% of frames); runs from before 2026-12-21 lack it, and
    /// `export` then computes it from the run's data.
    #[serde(default)]
    pub rest_pose: Option<Vec<f32>>,
}

/// How loud a standardised control frame is, for picking quiet frames: the sum of its mel
/// bands (a style channel, last, does not count; synthesis sets it).
fn loudness(ds: &Dataset) -> impl Fn(&[f32]) -> f32 {
    let bands = ds.control_dim() - usize::from(ds.config.style.is_some());
    move |frame| frame[..bands].iter().sum::<f32>()
}

/// The standardised control of silence: the mean of the quietest 5% of training frames
/// (real and demo recordings have a noise floor, so digital silence would be out of range).
fn silence_frame(ds: &Dataset) -> Vec<f32> {
    let c = ds.control_dim();
    let mut frames: Vec<&[f32]> = ds
        .train
        .iter()
        .flat_map(|s| s.control.chunks_exact(c))
        .collect();
    if frames.is_empty() {
        return vec![0.0; c];
    }
    let loudness = loudness(ds);
    frames.sort_by(|a, b| loudness(a).total_cmp(&loudness(b)));
    let n = (frames.len() / 20).max(1);
    (0..c)
        .map(|j| frames[..n].iter().map(|f| f[j]).sum::<f32>() / n as f32)
        .collect()
}

/// The standardised rest pose: per channel, the median pose of each training file's quietest
/// 5% of frames (quietest by [`loudness`], as for [`silence_frame`], but within each file:
/// noise floors differ from file to file, and the quietest frames of the whole set include
/// word gaps of quiet files with the hands still raised). Synthesis starts from it
/// (`Blob::start_pose`): from the mean pose, which holds the arms half raised, the first
/// frames of every synthesis moved as much as a gesture.
fn rest_pose(ds: &Dataset) -> Vec<f32> {
    let (c, d) = (ds.control_dim(), ds.pose_dim());
    let loudness = loudness(ds);
    let mut quiet: Vec<&[f32]> = Vec::new();
    for s in &ds.train {
        let mut frames: Vec<(&[f32], &[f32])> = s
            .control
            .chunks_exact(c)
            .zip(s.pose.chunks_exact(d))
            .collect();
        frames.sort_by(|a, b| loudness(a.0).total_cmp(&loudness(b.0)));
        let n = (frames.len() / 20).max(1).min(frames.len());
        quiet.extend(frames[..n].iter().map(|(_, pose)| *pose));
    }
    (0..d)
        .map(|j| {
            let mut v: Vec<f32> = quiet.iter().map(|pose| pose[j]).collect();
            v.sort_by(f32::total_cmp);
            v.get(v.len() / 2).copied().unwrap_or(0.0)
        })
        .collect()
}

impl RunData {
    fn new(data_dir: &Path, ds: &Dataset, zero_control: bool) -> Self {
        RunData {
            data_dir: data_dir.to_path_buf(),
            dataset: ds.config.clone(),
            scalers: ds.scalers.clone(),
            silence: silence_frame(ds),
            pose_names: ds.pose_names.clone(),
            pose_joints: ds.pose_joints.clone(),
            skeleton_hierarchy: ds.skeleton_hierarchy.clone(),
            constant_frame: ds.constant_frame.clone(),
            heldout: ds
                .valid
                .iter()
                .filter(|s| !s.mirrored)
                .map(|s| s.name.clone())
                .collect(),
            zero_control,
            style_quantiles: ds.style_quantiles.map(|q| q.to_vec()),
            rest_pose: Some(rest_pose(ds)),
        }
    }

    fn path(run_dir: &Path) -> PathBuf {
        run_dir.join("data.json")
    }

    pub fn load(run_dir: &Path) -> Result<Self> {
        let p = Self::path(run_dir);
        let text = std::fs::read_to_string(&p)
            .with_context(|| format!("{}: cannot read (not a training run?)", p.display()))?;
        serde_json::from_str(&text).with_context(|| format!("{}: malformed", p.display()))
    }

    /// Where a full-body pose holds the root: its joint (the last pose joint, as the
    /// reference order puts the root last) and the six travel features after the joints.
    fn root_motion(&self) -> Result<Option<stylegestures_weights::RootMotion>> {
        if self.dataset.body != stylegestures::motion::root::Body::Full {
            return Ok(None);
        }
        let joints = self.pose_joints.len();
        if joints == 0 || self.pose_names.len() != 3 * joints + 6 {
            bail!(
                "data.json: a full-body run needs 3 pose features per joint plus 6 root features, it has {} for {joints} joints",
                self.pose_names.len()
            );
        }
        let index = |v: usize| u16::try_from(v).context("data.json: too many pose features");
        Ok(Some(stylegestures_weights::RootMotion {
            joint: index(joints - 1)?,
            offset: index(3 * joints)?,
            velocity: index(3 * joints + 3)?,
        }))
    }

    /// Everything of a blob but the flow.
    pub fn blob_meta(&self, params: &FlowParams) -> Result<BlobMeta> {
        let mut meta = BlobMeta::stylegestures_default(
            self.dataset.sample_rate,
            self.dataset.pad,
            params.pose_dim,
            params.control_dim,
        );
        meta.fps = u16::try_from(self.dataset.fps)?;
        meta.pose_names = self.pose_names.clone();
        meta.pose_mean = self.scalers.pose_mean.clone();
        meta.pose_std = self.scalers.pose_std.clone();
        meta.control_mean = self.scalers.control_mean.clone();
        meta.control_std = self.scalers.control_std.clone();
        meta.silence = self.silence.clone();
        if !self.skeleton_hierarchy.is_empty() {
            meta.skeleton = Some(SkeletonMeta {
                hierarchy: self.skeleton_hierarchy.clone(),
                frame_time: 1.0 / self.dataset.fps as f32,
                constant_frame: self.constant_frame.clone(),
                pose_joints: self.pose_joints.clone(),
            });
        }
        meta.root = self.root_motion()?;
        meta.start_pose = self.rest_pose.clone();
        if let Some(style) = self.dataset.style {
            let quantiles = match &self.style_quantiles {
                Some(q) => Some(
                    <[f32; stylegestures_weights::STYLE_QUANTILES]>::try_from(q.as_slice())
                        .map_err(|_| {
                            anyhow::anyhow!("data.json: style_quantiles must hold 21 values")
                        })?,
                ),
                None => None,
            };
            meta.style = Some(stylegestures_weights::StyleChannel {
                kind: style.kind(),
                quantiles,
            });
        }
        meta.notes = format!(
            "trained on {}{}",
            self.data_dir.display(),
            if self.zero_control {
                " WITH CONTROL ZEROED (ablation)"
            } else {
                ""
            }
        );
        Ok(meta)
    }
}

/// Held-out NLL of a run's latest checkpoint.
#[derive(Debug, Clone, Serialize)]
pub struct HeldoutNll {
    /// Mean over the held-out windows, bits per frame.
    pub nll: f64,
    pub windows: usize,
    pub pose_dropout: f64,
    pub zero_control: bool,
}

/// The mean NLL (bits per frame) of the run's latest checkpoint on the held-out windows of
/// `data_dir`, prepared exactly as in training (the run's dataset settings, scalers and
/// `zero_control`). The past-pose slots are masked with probability `pose_dropout` (`None`:
/// the run's own, as its validation does; `Some(0.0)`: every past pose visible) from a PCG32
/// seeded with `seed`: the masks depend only on the seed and the window list, so two runs on
/// the same data are scored on the same masks. With the run's dropout and
/// [`crate::train::VALIDATION_MASK_SEED`] this is the `val_nll` the run logged; with no
/// dropout it is the logged `val_nll_clean`.
pub fn heldout_nll(
    run_dir: &Path,
    data_dir: &Path,
    pose_dropout: Option<f64>,
    seed: u64,
) -> Result<HeldoutNll> {
    let run = RunData::load(run_dir)?;
    let (params, cfg) = crate::train::load_run_params(run_dir)?;
    let pose_dropout = pose_dropout.unwrap_or(cfg.pose_dropout);
    anyhow::ensure!(
        (0.0..1.0).contains(&pose_dropout),
        "pose dropout {pose_dropout} is not in [0, 1)"
    );
    let ds = Dataset::load(data_dir, &run.dataset)?;
    if ds.scalers != run.scalers {
        bail!(
            "{}: not the data this run was trained on (different scalers)",
            data_dir.display()
        );
    }
    let source = DatasetSource {
        dataset: &ds,
        zero_control: run.zero_control,
    };
    let mut batches = source.validation_batches(cfg.batch_size);
    crate::train::mask_validation_batches(&mut batches, cfg.seqlen, pose_dropout, seed);
    let nll = crate::train::mean_nll_of_batches(&params, &batches)
        .with_context(|| format!("{}: held-out files", data_dir.display()))?;
    Ok(HeldoutNll {
        nll,
        windows: batches.iter().map(|b| b.batch).sum(),
        pose_dropout,
        zero_control: run.zero_control,
    })
}

/// Options of `stylegestures train` beyond the config file.
#[derive(Debug, Clone, Default)]
pub struct TrainOptions {
    pub resume: bool,
    pub zero_control: bool,
    pub steps: Option<u64>,
}

/// Loads the dataset, writes `RUN/data.json`, trains, and writes sample BVHs of the first
/// held-out file to `RUN/samples/` at the config's sampling interval.
pub fn run_training(
    data_dir: &Path,
    run_dir: &Path,
    cfg: &TrainConfig,
    opts: &TrainOptions,
) -> Result<TrainSummary> {
    let mut cfg = cfg.clone();
    if let Some(s) = opts.steps {
        cfg.steps = s;
    }
    // Checked here, not in the config: `--steps` may change the run's length.
    anyhow::ensure!(
        cfg.lr_anneal <= cfg.steps,
        "lr_anneal is {} steps but the run has {}: the learning rate would never fall to 0",
        cfg.lr_anneal,
        cfg.steps
    );
    anyhow::ensure!(
        cfg.control_from_step < cfg.steps || cfg.control_from_step == 0,
        "control_from_step is {} but the run has {} steps: the control would never be fed",
        cfg.control_from_step,
        cfg.steps
    );
    let ds_cfg = DatasetConfig {
        seqlen: cfg.seqlen,
        lookahead: cfg.lookahead,
        window: cfg.window + cfg.seqlen + cfg.lookahead,
        pose_dropout: cfg.pose_dropout as f32,
        control_gain: cfg.control_gain as f32,
        joint_map: cfg.joint_map.clone(),
        allow_missing_joints: cfg.allow_missing_joints,
        joints: cfg
            .joints
            .clone()
            .unwrap_or_else(|| DatasetConfig::default().joints),
        style: cfg.style,
        body: cfg.body,
        ..DatasetConfig::default()
    };
    let ds = Dataset::load(data_dir, &ds_cfg)?;
    eprintln!("{}", ds.summary());
    std::fs::create_dir_all(run_dir)
        .with_context(|| format!("{}: cannot create", run_dir.display()))?;
    let run_data = RunData::new(data_dir, &ds, opts.zero_control);
    if opts.resume && RunData::path(run_dir).exists() {
        let old = RunData::load(run_dir)?;
        // A `--zero-control` twin's run may go on with the control fed from
        // `control_from_step` (until then the two runs are the same). Its control was zeros,
        // so only the pose scalers must match (`control_gain` scales the control's).
        let twin_fed_later = old.zero_control && cfg.control_from_step > 0;
        let (a, b) = (&old.scalers, &run_data.scalers);
        let same_scalers = if twin_fed_later {
            a.pose_mean == b.pose_mean && a.pose_std == b.pose_std
        } else {
            a == b
        };
        if !same_scalers {
            bail!(
                "{}: the data changed since this run started (different scalers); start a new run",
                data_dir.display()
            );
        }
        let ckpt = run_dir.join(train::checkpoint::CHECKPOINT_FILE);
        if twin_fed_later && ckpt.exists() {
            // Its control weights are zeroed at the switch; past it they would stay the
            // twin's untrained ones. Checked here, before data.json is rewritten as fed, so
            // a refused resume leaves the twin resumable as it was (run() loads the
            // checkpoint again).
            let ck = train::checkpoint::Checkpoint::load(&ckpt)?;
            anyhow::ensure!(
                ck.step <= cfg.control_from_step,
                "{}: a --zero-control run at step {} cannot be fed from step {}: resume its \
                 checkpoint of step {} or earlier",
                run_dir.display(),
                ck.step,
                cfg.control_from_step,
                cfg.control_from_step
            );
        }
        if old.zero_control != run_data.zero_control && !twin_fed_later {
            bail!(
                "{}: this run was started {} --zero-control; resume it the same way (or feed \
                 a zeroed run's control from a step on with `control_from_step`)",
                run_dir.display(),
                if old.zero_control { "with" } else { "without" }
            );
        }
    }
    stylegestures::io::files::write_atomic(
        &RunData::path(run_dir),
        serde_json::to_string_pretty(&run_data)?.as_bytes(),
    )?;
    let sample_audio = match run_data.heldout.first() {
        Some(name) => Some(stylegestures::audio::read_wav(
            &data_dir.join("audio").join(format!("{name}.wav")),
        )?),
        None => None,
    };
    let samples_dir = run_dir.join("samples");
    let mut on_sample = |params: &FlowParams, step: u64| -> Result<()> {
        let Some(audio) = &sample_audio else {
            return Ok(());
        };
        let blob = build_blob(params, &run_data.blob_meta(params)?, Quant::F32)?;
        let model = stylegestures::flow::synthesis::model(&blob)?;
        let poses = stylegestures::flow::synthesis::synth_audio(&model, audio, 0, 1.0)?;
        let text = stylegestures::flow::to_bvh::poses_to_bvh(&model, &poses)?;
        std::fs::create_dir_all(&samples_dir)?;
        stylegestures::io::files::write_atomic(
            &samples_dir.join(format!("step_{step:07}.bvh")),
            text.as_bytes(),
        )
    };
    let source = DatasetSource {
        dataset: &ds,
        zero_control: opts.zero_control,
    };
    train::train(&source, &cfg, run_dir, opts.resume, &mut on_sample)
}

/// The run folder of `path`: the folder itself, or for a checkpoint file the folder that holds
/// the run's `data.json` (next to `checkpoint.sgtrain`, or above `checkpoints/step_N.sgtrain`).
fn run_folder_of(path: &Path) -> PathBuf {
    if !path.is_file() {
        return path.to_path_buf();
    }
    let parent = path.parent().unwrap_or(Path::new("."));
    match parent.parent() {
        Some(up) if !RunData::path(parent).exists() && RunData::path(up).exists() => {
            up.to_path_buf()
        }
        _ => parent.to_path_buf(),
    }
}

/// The blob of a training run (its latest checkpoint), folded and quantised, with the
/// default synthesis temperature `temperature`.
pub fn export_run(run_dir: &Path, quant: Quant, temperature: f32) -> Result<Vec<u8>> {
    let (params, _cfg) = train::load_run_params(run_dir)?;
    let mut run_data = RunData::load(&run_folder_of(run_dir))?;
    if run_data.rest_pose.is_none() {
        // A run from before the rest pose was recorded: take it from the run's data.
        match rest_pose_of_run_data(&run_data) {
            Ok(rest) => run_data.rest_pose = Some(rest),
            Err(e) => eprintln!(
                "warning: {}: no rest pose recorded and none computed ({e:#}); the model will \
                 start from the mean pose",
                run_dir.display()
            ),
        }
    }
    let mut meta = run_data.blob_meta(&params)?;
    meta.default_temperature = temperature;
    build_blob(&params, &meta, quant)
}

/// [`rest_pose`] of the data a run was trained on (its `data_dir`, which must still hold the
/// same data: the scalers are compared).
fn rest_pose_of_run_data(run: &RunData) -> Result<Vec<f32>> {
    let ds = Dataset::load(&run.data_dir, &run.dataset)?;
    if ds.scalers != run.scalers {
        bail!(
            "{}: not the data this run was trained on (different scalers)",
            run.data_dir.display()
        );
    }
    Ok(rest_pose(&ds))
}

/// Seconds per training step of the original PyTorch code (K 4, H 64, batch 80 x 95 frames,
/// one thread) on the development machine, quiet; printed by `bench` for scale
/// (tests/fixtures/stylegestures/timings.json has the measurements).
pub const PYTORCH_STEP_S: [f64; 2] = [1.07, 1.20];
