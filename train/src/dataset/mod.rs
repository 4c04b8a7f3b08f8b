//! Training data for the MoGlow flow: per-file standardised pose and control matrices, and
//! training/validation windows cut from them on the fly.
//!
//! The pipeline follows the reference StyleGestures (GENEA 2020 / Trinity) preparation:
//!
//! * a directory `DIR/bvh/NAME.bvh` + `DIR/audio/NAME.wav`, matched by `NAME` (see
//!   [`Dataset::load`]);
//! * motion brought to [`DatasetConfig::fps`] (every k-th frame where the rate is a multiple,
//!   else resampled; joints renamed first by [`DatasetConfig::joint_map`]), hip-centric (root position
//!   and rotation zero), optionally mirrored copies of the training files
//!   ([`stylegestures::motion::pose::mirror`]; the copy shares the audio), pose features = unrolled exponential
//!   maps of the selected joints in the reference order
//!   ([`stylegestures::motion::pose::PoseLayout::reference_order`]);
//! * control = 27 log-mel bands at the same frame rate ([`stylegestures::audio::log_mel`] with
//!   [`stylegestures::audio::features::stylegestures_mel_config`]), frame 0 of both streams at time 0, both
//!   truncated to the shorter;
//! * per-feature standardisation fitted on the training sequences only (mirrored copies
//!   included), applied to training and validation sequences;
//! * windows of [`DatasetConfig::window`] frames every [`DatasetConfig::window_step`] frames,
//!   stored as `(sequence, start)` only; a batch is built from the matrices when asked for.
//!
//! # Sample layout
//!
//! For a window starting at frame `s` there are `T = window - seqlen - lookahead` target frames.
//! For `t` in `0..T` the target is `x_t = pose[s + t + seqlen]` and the conditioning vector is
//!
//! ```text
//! cond_t = [pose[s+t], ..., pose[s+t+seqlen-1],                 // seqlen * D, oldest first
//!           control[s+t], ..., control[s+t+seqlen+lookahead]]   // (seqlen+1+lookahead) * C
//! ```
//!
//! each frame's features contiguous. With pose dropout each of the `seqlen` pose slots of each
//! `cond_t` is zeroed independently with probability [`DatasetConfig::pose_dropout`]; control is
//! never masked. A [`Batch`] is channels first: `x` is `[B, D, T]`, `cond` is `[B, cond_dim, T]`.
//!
//! Files: `config.rs` (the settings), `load.rs` (reading a data folder), `scaling.rs` (the
//! standardisation), this one (sequences, windows, batches).

mod config;
mod load;
mod scaling;

pub use config::DatasetConfig;
use scaling::{fit, standardise};
pub use scaling::{Scalers, STD_FLOOR};

use anyhow::{bail, Context, Result};
use stylegestures::audio::{log_mel, Audio};
use stylegestures_runtime::rng::Pcg32;

/// One file's aligned streams.
#[derive(Clone, Debug, PartialEq)]
pub struct Sequence {
    /// The file name without directory and extension.
    pub name: String,
    /// A mirrored copy (training only).
    pub mirrored: bool,
    pub frames: usize,
    /// frames x D, row-major (standardised once in a [`Dataset`]).
    pub pose: Vec<f32>,
    /// frames x C, row-major (standardised once in a [`Dataset`]).
    pub control: Vec<f32>,
}

/// A batch, channels first (row-major): what the training loop takes.
pub use crate::train::TrainBatch as Batch;

/// Standardised training and validation sequences with their window lists.
#[derive(Clone, Debug)]
pub struct Dataset {
    pub config: DatasetConfig,
    /// Training sequences (mirrored copies follow their originals).
    pub train: Vec<Sequence>,
    pub valid: Vec<Sequence>,
    pub scalers: Scalers,
    /// Pose feature names ("LeftHand.x", ...), D of them.
    pub pose_names: Vec<String>,
    /// The selected joints in feature order (as named in the BVH file).
    pub pose_joints: Vec<String>,
    /// HIERARCHY text of the first training file (empty for [`Dataset::from_sequences`]).
    pub skeleton_hierarchy: String,
    /// One value per BVH channel: the hip-centric first frame of the first training file (the
    /// values of the channels that are not pose features when writing motion back).
    pub constant_frame: Vec<f32>,
    /// Warnings about files that were left out (e.g. a BVH file without a WAV partner).
    pub skipped: Vec<String>,
    /// Features whose training std was below [`STD_FLOOR`] (scale set to 1): pose feature names
    /// or `"mel[k]"` for control.
    pub constant_features: Vec<String>,
    /// Sequences shorter than one window (kept for the statistics, no windows):
    /// "NAME (N frames)", prefixed "valid " for validation sequences.
    pub short_sequences: Vec<String>,
    /// With a style channel: its training values' quantiles at 0%, 5%, ..., 100% (raw units,
    /// mirrored copies included), for the blob.
    pub style_quantiles: Option<[f32; stylegestures_weights::STYLE_QUANTILES]>,
    train_windows: Vec<(usize, usize)>,
    valid_windows: Vec<(usize, usize)>,
}

fn check_sequence(s: &Sequence, d: usize, c: usize) -> Result<()> {
    if s.pose.len() != s.frames.saturating_mul(d) {
        bail!(
            "sequence '{}': pose has {} values, expected {} frames x {d}",
            s.name,
            s.pose.len(),
            s.frames
        );
    }
    if s.control.len() != s.frames.saturating_mul(c) {
        bail!(
            "sequence '{}': control has {} values, expected {} frames x {c}",
            s.name,
            s.control.len(),
            s.frames
        );
    }
    if let Some(i) = s.pose.iter().position(|v| !v.is_finite()) {
        bail!(
            "sequence '{}': pose value at frame {} is not finite",
            s.name,
            i / d.max(1)
        );
    }
    if let Some(i) = s.control.iter().position(|v| !v.is_finite()) {
        bail!(
            "sequence '{}': control value at frame {} is not finite",
            s.name,
            i / c.max(1)
        );
    }
    Ok(())
}

fn window_starts(frames: usize, window: usize, step: usize) -> impl Iterator<Item = usize> {
    let n = if frames >= window && step > 0 {
        (frames - window) / step + 1
    } else {
        0
    };
    (0..n).map(move |i| i * step)
}

/// Uniform integer in `0..n` (`n >= 1`, at most `u32::MAX`), Lemire's method with rejection.
fn below(rng: &mut Pcg32, n: usize) -> usize {
    let n = n.min(u32::MAX as usize) as u64;
    if n <= 1 {
        return 0;
    }
    let threshold = (u32::MAX as u64 + 1 - n) % n;
    loop {
        let m = rng.next_u32() as u64 * n;
        if (m & 0xFFFF_FFFF) >= threshold {
            return (m >> 32) as usize;
        }
    }
}

impl Dataset {
    /// A dataset from raw (unstandardised) sequences: fits the [`Scalers`] on `train` (mirrored
    /// copies, if any, are just more training sequences), standardises `train` and `valid`, and
    /// lists the windows. `pose_names` gives D; `control_dim` is C. Errors on inconsistent
    /// sizes, non-finite values, a bad configuration, or when the training sequences have no
    /// frames at all.
    pub fn from_sequences(
        config: DatasetConfig,
        pose_names: Vec<String>,
        control_dim: usize,
        mut train: Vec<Sequence>,
        mut valid: Vec<Sequence>,
    ) -> Result<Dataset> {
        config.validate()?;
        let d = pose_names.len();
        let c = control_dim;
        if d == 0 {
            bail!("no pose features");
        }
        if c == 0 {
            bail!("no control features");
        }
        for s in train.iter().chain(&valid) {
            check_sequence(s, d, c)?;
        }
        if train.iter().all(|s| s.frames == 0) {
            bail!("the training sequences have no frames");
        }
        let (pose_mean, pose_std, const_pose) = fit(train.iter().map(|s| &s.pose[..]), d);
        let (control_mean, mut control_std, const_ctrl) =
            fit(train.iter().map(|s| &s.control[..]), c);
        for sd in &mut control_std {
            *sd = (*sd as f64 / config.control_gain as f64) as f32;
        }
        for s in train.iter_mut().chain(valid.iter_mut()) {
            standardise(&mut s.pose, &pose_mean, &pose_std);
            standardise(&mut s.control, &control_mean, &control_std);
        }
        let mut constant_features: Vec<String> =
            const_pose.iter().map(|&k| pose_names[k].clone()).collect();
        constant_features.extend(const_ctrl.iter().map(|k| format!("mel[{k}]")));

        let (w, step) = (config.window, config.window_step);
        let index = |seqs: &[Sequence]| -> Vec<(usize, usize)> {
            seqs.iter()
                .enumerate()
                .flat_map(|(i, s)| window_starts(s.frames, w, step).map(move |st| (i, st)))
                .collect()
        };
        let train_windows = index(&train);
        let valid_windows = index(&valid);
        let mut short_sequences = Vec::new();
        for (prefix, seqs) in [("", &train), ("valid ", &valid)] {
            for s in seqs.iter().filter(|s| !s.mirrored && s.frames < w) {
                short_sequences.push(format!("{prefix}{} ({} frames)", s.name, s.frames));
            }
        }
        let mut pose_joints: Vec<String> = Vec::new();
        for n in &pose_names {
            let j = n.rsplit_once('.').map_or(n.as_str(), |(j, _)| j);
            if pose_joints.last().map(|l| l.as_str()) != Some(j) {
                pose_joints.push(j.to_string());
            }
        }
        Ok(Dataset {
            config,
            train,
            valid,
            scalers: Scalers {
                pose_mean,
                pose_std,
                control_mean,
                control_std,
            },
            pose_names,
            pose_joints,
            skeleton_hierarchy: String::new(),
            constant_frame: Vec::new(),
            skipped: Vec::new(),
            constant_features,
            short_sequences,
            style_quantiles: None,
            train_windows,
            valid_windows,
        })
    }

    /// D.
    pub fn pose_dim(&self) -> usize {
        self.scalers.pose_mean.len()
    }

    /// C.
    pub fn control_dim(&self) -> usize {
        self.scalers.control_mean.len()
    }

    /// `seqlen * D + (seqlen + 1 + lookahead) * C`.
    pub fn cond_dim(&self) -> usize {
        self.config.cond_dim(self.pose_dim(), self.control_dim())
    }

    /// T = window - seqlen - lookahead.
    pub fn target_frames(&self) -> usize {
        self.config.target_frames()
    }

    /// Number of training windows (mirrored copies included).
    pub fn train_windows(&self) -> usize {
        self.train_windows.len()
    }

    /// Number of validation windows.
    pub fn valid_windows(&self) -> usize {
        self.valid_windows.len()
    }

    /// The `(sequence, start)` windows of the training (`valid == false`) or validation set.
    pub fn window_list(&self, valid: bool) -> &[(usize, usize)] {
        if valid {
            &self.valid_windows
        } else {
            &self.train_windows
        }
    }

    /// `batch` training windows drawn uniformly with replacement, with pose dropout. All
    /// randomness comes from `rng` (window indices first, then the dropout draws), so the
    /// generator state alone reproduces the stream. With no training windows (or `batch` 0) the
    /// batch is empty.
    pub fn sample_batch(&self, rng: &mut Pcg32, batch: usize) -> Batch {
        let n = self.train_windows.len();
        let picks: Vec<(bool, usize, usize)> = if n == 0 {
            Vec::new()
        } else {
            (0..batch)
                .map(|_| {
                    let (s, st) = self.train_windows[below(rng, n)];
                    (false, s, st)
                })
                .collect()
        };
        self.window_batch(&picks, Some(rng))
    }

    /// Every validation window once, in order, `batch` per batch (the last may be smaller), no
    /// dropout. Empty when there are no validation windows or `batch` is 0.
    pub fn validation_batches(&self, batch: usize) -> Vec<Batch> {
        if batch == 0 {
            return Vec::new();
        }
        let all: Vec<(bool, usize, usize)> = self
            .valid_windows
            .iter()
            .map(|&(s, st)| (true, s, st))
            .collect();
        all.chunks(batch)
            .map(|ch| self.window_batch(ch, None))
            .collect()
    }

    /// Builds a batch from `(valid?, sequence, start)` windows (see the module docs for the
    /// layout). With `dropout` each past-pose slot is zeroed with probability
    /// `config.pose_dropout`, one draw per (batch item, target frame, slot) in that order (no
    /// draws when the rate is 0). Windows that do not fit their sequence are left out, so
    /// `Batch::batch` may be less than `windows.len()`.
    pub fn window_batch(
        &self,
        windows: &[(bool, usize, usize)],
        mut dropout: Option<&mut Pcg32>,
    ) -> Batch {
        let (d, c) = (self.pose_dim(), self.control_dim());
        let (seqlen, lookahead) = (self.config.seqlen, self.config.lookahead);
        let t_n = self.target_frames();
        let cd = self.cond_dim();
        let ok: Vec<(&Sequence, usize)> = windows
            .iter()
            .filter_map(|&(valid, seq, start)| {
                let s = if valid { &self.valid } else { &self.train }.get(seq)?;
                let fits = start.checked_add(self.config.window)? <= s.frames
                    && s.pose.len() == s.frames * d
                    && s.control.len() == s.frames * c;
                fits.then_some((s, start))
            })
            .collect();
        let b_n = ok.len();
        let p = self.config.pose_dropout;
        let mut x = vec![0f32; b_n * d * t_n];
        let mut cond = vec![0f32; b_n * cd * t_n];
        for (b, &(s, start)) in ok.iter().enumerate() {
            let xb = &mut x[b * d * t_n..(b + 1) * d * t_n];
            let cb = &mut cond[b * cd * t_n..(b + 1) * cd * t_n];
            for t in 0..t_n {
                let f0 = start + t;
                let tgt = &s.pose[(f0 + seqlen) * d..(f0 + seqlen + 1) * d];
                for (k, &v) in tgt.iter().enumerate() {
                    xb[k * t_n + t] = v;
                }
                for j in 0..seqlen {
                    let keep = match dropout.as_deref_mut() {
                        Some(rng) if p > 0.0 => rng.uniform() >= p,
                        _ => true,
                    };
                    if keep {
                        let src = &s.pose[(f0 + j) * d..(f0 + j + 1) * d];
                        for (k, &v) in src.iter().enumerate() {
                            cb[(j * d + k) * t_n + t] = v;
                        }
                    }
                }
                let base = seqlen * d;
                for j in 0..seqlen + 1 + lookahead {
                    let src = &s.control[(f0 + j) * c..(f0 + j + 1) * c];
                    for (k, &v) in src.iter().enumerate() {
                        cb[(base + j * c + k) * t_n + t] = v;
                    }
                }
            }
        }
        Batch {
            batch: b_n,
            frames: t_n,
            pose_dim: d,
            cond_dim: cd,
            x,
            cond,
        }
    }

    /// Per pose channel, the root mean square of the standardised pose's change from one
    /// frame to the next over the training sequences (the unit of `pose_noise`; at least
    /// [`STD_FLOOR`]).
    pub fn pose_step_std(&self) -> Vec<f32> {
        let d = self.pose_dim();
        let mut sum = vec![0f64; d];
        let mut n = 0usize;
        for s in &self.train {
            let frames = s.pose.chunks_exact(d);
            for (prev, next) in frames.clone().zip(frames.skip(1)) {
                for (acc, (a, b)) in sum.iter_mut().zip(prev.iter().zip(next)) {
                    *acc += ((b - a) as f64).powi(2);
                }
                n += 1;
            }
        }
        sum.iter()
            .map(|&v| (v / n.max(1) as f64).sqrt().max(STD_FLOOR) as f32)
            .collect()
    }

    /// Standardised control frames (frames x C, row-major) of `audio`, computed as for the
    /// training data (resampled to `config.sample_rate`, the StyleGestures mel recipe).
    pub fn control_for_audio(&self, audio: &Audio) -> Result<Vec<f32>> {
        let cfg = self.config.mel_config()?;
        let c = self.control_dim();
        if cfg.n_mels != c {
            bail!(
                "the mel front end gives {} bands, the dataset's control has {c} features",
                cfg.n_mels
            );
        }
        let mut mel = log_mel(audio, &cfg).context("computing log-mel features")?;
        standardise(
            &mut mel,
            &self.scalers.control_mean,
            &self.scalers.control_std,
        );
        Ok(mel)
    }

    /// Undo the pose standardisation in place (`v * std + mean`, feature `i % D`).
    pub fn destandardise_pose(&self, pose: &mut [f32]) {
        let (mean, std) = (&self.scalers.pose_mean, &self.scalers.pose_std);
        let d = mean.len().max(1);
        for row in pose.chunks_mut(d) {
            for ((v, &mu), &sd) in row.iter_mut().zip(mean).zip(std) {
                *v = (*v as f64 * sd as f64 + mu as f64) as f32;
            }
        }
    }

    /// A human-readable account of the data: sizes, the split, and every warning (skipped
    /// files, sequences without windows, constant features).
    pub fn summary(&self) -> String {
        use std::fmt::Write;
        let mut s = String::new();
        let frames = |v: &[Sequence]| v.iter().map(|q| q.frames).sum::<usize>();
        let _ = writeln!(
            s,
            "training: {} sequences ({} mirrored), {} frames, {} windows",
            self.train.len(),
            self.train.iter().filter(|q| q.mirrored).count(),
            frames(&self.train),
            self.train_windows()
        );
        let _ = writeln!(
            s,
            "validation: {} sequences ({}), {} frames, {} windows",
            self.valid.len(),
            self.valid
                .iter()
                .map(|q| q.name.as_str())
                .collect::<Vec<_>>()
                .join(", "),
            frames(&self.valid),
            self.valid_windows()
        );
        let _ = writeln!(
            s,
            "pose: {} features ({} joints), control: {} features, cond: {}, target frames: {}",
            self.pose_dim(),
            self.pose_joints.len(),
            self.control_dim(),
            self.cond_dim(),
            self.target_frames()
        );
        for w in &self.skipped {
            let _ = writeln!(s, "warning: skipped {w}");
        }
        for w in &self.short_sequences {
            let _ = writeln!(
                s,
                "warning: {w} is shorter than one window ({} frames): no windows",
                self.config.window
            );
        }
        if !self.constant_features.is_empty() {
            let _ = writeln!(
                s,
                "warning: constant in the training data (scale 1): {}",
                self.constant_features.join(", ")
            );
        }
        s
    }
}
