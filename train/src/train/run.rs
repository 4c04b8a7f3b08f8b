//! The training loop, run folders, likelihood evaluation and the throughput benchmark.

use std::io::Write;
use std::path::Path;
use std::time::Instant;

use anyhow::{bail, ensure, Context, Result};
use burn::module::Module;
use burn::optim::ModuleOptimizer;
use burn::tensor::Device;
use serde_json::json;
use stylegestures_runtime::rng::Pcg32;

use super::checkpoint::{
    load_optimizer, optimizer_bytes, save_to_run, Checkpoint, CHECKPOINT_FILE, NUMBERED_DIR,
};
use super::config::{TrainConfig, TrainDevice};
use super::data::{
    apply_control_noise, apply_noise_floor, apply_pose_dropout, apply_pose_noise,
    apply_pose_offset_noise, mask_validation_batches, zero_control_window, BatchSource,
    RandomSource, TrainBatch, VALIDATION_MASK_SEED,
};
use super::init::{init_params, zero_control_inputs};
use super::model::{read, TrainFlow};
use super::optim::{adam, clip_gradients, scheduled_lr};
use super::step::{batch_tensors, loss_and_grads, model_from};
use stylegestures::flow::params::FlowParams;

/// File name of the JSON-lines log inside a run folder.
pub const LOG_FILE: &str = "log.jsonl";

/// What a call of [`train`] did.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainSummary {
    /// Step the run started from (0, or the checkpoint's step when resumed).
    pub start_step: u64,
    /// Steps completed in total (= `cfg.steps` on success).
    pub final_step: u64,
    /// `(step, loss)` for every step run in this call (step counted from 1).
    pub losses: Vec<(u64, f64)>,
    /// `(step, validation nll)` for every validation in this call, with the past poses masked
    /// as in training (the reference's validation; masks from [`VALIDATION_MASK_SEED`]).
    pub validations: Vec<(u64, f64)>,
    /// The same validations with every past pose visible.
    pub validations_clean: Vec<(u64, f64)>,
    /// Mean training steps per second in this call.
    pub steps_per_s: f64,
}

/// The CPU device (burn's `flex` backend): likelihoods, the benchmark, and training by default.
pub fn device() -> Device {
    Device::flex()
}

/// The device a run trains on.
pub fn train_device(kind: TrainDevice) -> Result<Device> {
    match kind {
        TrainDevice::Cpu => Ok(device()),
        #[cfg(feature = "wgpu")]
        TrainDevice::Wgpu => Ok(Device::wgpu(Default::default())),
        #[cfg(not(feature = "wgpu"))]
        TrainDevice::Wgpu => {
            bail!("this build has no GPU backend: rebuild with `cargo build --release -p stylegestures-train --features wgpu`")
        }
    }
}

fn checkpoint_path(run_dir: &Path) -> std::path::PathBuf {
    run_dir.join(CHECKPOINT_FILE)
}

/// Mean NLL (bits per frame) over `batches`, on the non-autodiff copy of the model.
fn validate(model: &TrainFlow, batches: &[TrainBatch], dev: &Device) -> Result<f64> {
    let valid = model.valid();
    let mut sum = 0.0;
    let mut n = 0usize;
    for b in batches {
        let (x, c) = batch_tensors(&valid, b, dev)?;
        let nll = read(valid.nll(x, c));
        sum += nll.iter().map(|&v| v as f64).sum::<f64>();
        n += nll.len();
    }
    ensure!(n > 0, "no validation data");
    Ok(sum / n as f64)
}

struct Log {
    file: std::fs::File,
}

impl Log {
    /// Opens RUN/log.jsonl; on resume keeps only the entries up to `keep_until` (the lines a
    /// killed run wrote after its last checkpoint are dropped, so the log stays consistent).
    fn open(run_dir: &Path, keep_until: Option<u64>) -> Result<Log> {
        let path = run_dir.join(LOG_FILE);
        let kept = match keep_until {
            Some(limit) if path.exists() => {
                let text = std::fs::read_to_string(&path)?;
                let mut kept = String::new();
                for line in text.lines() {
                    let v: serde_json::Value = match serde_json::from_str(line) {
                        Ok(v) => v,
                        Err(_) => continue,
                    };
                    if v.get("step")
                        .and_then(|s| s.as_u64())
                        .is_some_and(|s| s <= limit)
                    {
                        kept.push_str(line);
                        kept.push('\n');
                    }
                }
                kept
            }
            _ => String::new(),
        };
        stylegestures::io::files::write_atomic(&path, kept.as_bytes())?;
        let file = std::fs::OpenOptions::new()
            .append(true)
            .open(&path)
            .with_context(|| format!("{}: cannot open", path.display()))?;
        Ok(Log { file })
    }

    fn write(&mut self, v: serde_json::Value) -> Result<()> {
        writeln!(self.file, "{v}")?;
        Ok(())
    }
}

/// Trains a flow on `source` in `run_dir`.
///
/// * A fresh run refuses to start when `run_dir` already holds a checkpoint, unless
///   `cfg.overwrite` is set (then the checkpoint and log are replaced).
/// * `resume: true` continues from `run_dir`'s checkpoint exactly (model, ActNorm flags,
///   Adam state, step, generator): the losses are those of an uninterrupted run. The model
///   part of `cfg` must match the checkpoint's; the rest (steps, intervals) is taken from
///   `cfg`. Without a checkpoint, `resume` starts a fresh run.
/// * Per step: a batch from `source` (pose dropout applied here), the RNN state from zero,
///   forward, mean NLL, backward, clipping, Adam with the Noam rate. The ActNorm layers are
///   initialised from the first batch before step 1.
/// * `on_sample(params, step)` is called every `cfg.sample_every` steps; an error from it
///   aborts the run (after the last checkpoint; nothing else is written).
pub fn train(
    source: &dyn BatchSource,
    cfg: &TrainConfig,
    run_dir: &Path,
    resume: bool,
    on_sample: &mut (dyn FnMut(&FlowParams, u64) -> Result<()> + Send),
) -> Result<TrainSummary> {
    cfg.validate()?;
    with_threads(cfg.threads, || {
        train_here(source, cfg, run_dir, resume, on_sample)
    })?
}

/// Runs `f` on a pool of `threads` threads: burn flex's matrix products and reductions inside
/// it use that many.
pub fn with_threads<R: Send>(threads: usize, f: impl FnOnce() -> R + Send) -> Result<R> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .thread_name(|i| format!("train-{i}"))
        .build()
        .with_context(|| format!("cannot start {threads} training threads"))?;
    Ok(pool.install(f))
}

/// [`train`] on the current rayon pool.
fn train_here(
    source: &dyn BatchSource,
    cfg: &TrainConfig,
    run_dir: &Path,
    resume: bool,
    on_sample: &mut (dyn FnMut(&FlowParams, u64) -> Result<()> + Send),
) -> Result<TrainSummary> {
    std::fs::create_dir_all(run_dir)
        .with_context(|| format!("{}: cannot create the run folder", run_dir.display()))?;
    // A run killed while writing leaves its temporary files; they are never read.
    for dir in [run_dir.to_path_buf(), run_dir.join(NUMBERED_DIR)] {
        stylegestures::io::files::remove_stale_temporaries(&dir)?;
    }
    let ckpt_path = checkpoint_path(run_dir);
    let have_ckpt = ckpt_path.exists();
    if have_ckpt && !resume && !cfg.overwrite {
        bail!(
            "{} already holds a training checkpoint ({}); resume it, or set `overwrite = true` \
             in the config to start afresh and replace it",
            run_dir.display(),
            ckpt_path.display()
        );
    }
    let dev = train_device(cfg.device)?.autodiff();
    let pose_dim = source.pose_dim();
    let control_dim = source.control_dim();

    let (mut model, mut optim, mut step, mut rng) = if resume && have_ckpt {
        let ck = Checkpoint::load(&ckpt_path)?;
        ensure!(
            ck.config.same_model(cfg),
            "the config describes another model than the checkpoint in {} (k, hidden, cell, \
             prior, df, seqlen, lookahead must match)",
            run_dir.display()
        );
        ensure!(
            ck.params.pose_dim == pose_dim && ck.params.control_dim == control_dim,
            "the data have pose/control dims {pose_dim}/{control_dim}, the checkpoint {}/{}",
            ck.params.pose_dim,
            ck.params.control_dim
        );
        let model = model_from(&ck.params, &ck.initialised, &dev);
        let optim = load_optimizer(adam(cfg), &ck.optimizer)?;
        (model, optim, ck.step, Pcg32::from_state(ck.rng.0, ck.rng.1))
    } else {
        let mut rng = Pcg32::new(cfg.seed);
        let mut params = init_params(cfg, pose_dim, control_dim, &mut rng);
        if cfg.control_from_step > 0 {
            zero_control_inputs(&mut params);
        }
        let model = model_from(&params, &vec![false; cfg.k], &dev);
        (model, adam(cfg), 0u64, rng)
    };
    let start_step = step;
    let mut log = Log::open(run_dir, (resume && have_ckpt).then_some(step))?;
    if step == 0 {
        log.write(json!({"step": 0, "event": "start", "config": cfg}))?;
    } else {
        log.write(json!({"step": step, "event": "resume"}))?;
    }

    let val_clean = if cfg.val_every > 0 {
        source.validation_batches(cfg.batch_size)
    } else {
        Vec::new()
    };
    let mut val_masked = val_clean.clone();
    mask_validation_batches(
        &mut val_masked,
        cfg.seqlen,
        cfg.pose_dropout,
        VALIDATION_MASK_SEED,
    );
    let step_std = source.pose_step_std();
    ensure!(
        step_std.len() == source.pose_dim(),
        "the data source gives {} frame-to-frame deviations for {} pose channels",
        step_std.len(),
        source.pose_dim()
    );
    let clip_value = cfg.effective_clip_value();
    let clip_norm = cfg.effective_clip_norm();

    let bar = if cfg.progress {
        let b = indicatif::ProgressBar::new(cfg.steps);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:30} {pos}/{len} {msg} [{elapsed_precise} < {eta_precise}]",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        b.set_position(step);
        b
    } else {
        indicatif::ProgressBar::hidden()
    };

    let save = |model: &TrainFlow, optim: &ModuleOptimizer, step: u64, rng: &Pcg32| -> Result<()> {
        let ck = Checkpoint {
            step,
            rng: rng.to_state(),
            config: cfg.clone(),
            params: model.to_params(),
            initialised: model.initialised_flags(),
            optimizer: optimizer_bytes(optim)?,
        };
        save_to_run(&ck, run_dir, cfg.keep_checkpoints)
    };

    let mut losses = Vec::new();
    let mut validations = Vec::new();
    let mut validations_clean = Vec::new();
    // Both curves, recorded and logged: masked as in training (the reference's practice) and
    // clean. Returns the masked and clean nll.
    let mut run_validation = |model: &TrainFlow, step: u64, log: &mut Log| -> Result<(f64, f64)> {
        let masked = validate(model, &val_masked, &dev)?;
        let clean = if cfg.pose_dropout > 0.0 {
            validate(model, &val_clean, &dev)?
        } else {
            masked
        };
        log.write(json!({"step": step, "val_nll": masked, "val_nll_clean": clean}))?;
        validations.push((step, masked));
        validations_clean.push((step, clean));
        Ok((masked, clean))
    };
    let t0 = Instant::now();
    let mut window_t = Instant::now();
    let mut window_steps = 0u64;
    let mut last_rate = 0.0;
    let noise_floor = if cfg.noise_floor_db > 0.0 {
        source.noise_floor()
    } else {
        None
    };
    while step < cfg.steps {
        if step == cfg.control_from_step && step > 0 {
            // Where a twin's checkpoint is resumed, its control weights are its untrained
            // initial ones; the control starts from zero weights, as in a run from scratch.
            let mut params = model.to_params();
            if zero_control_inputs(&mut params) {
                model = model_from(&params, &model.initialised_flags(), &dev);
            }
            log.write(json!({"step": step, "event": "control_on"}))?;
        }
        let mut batch = source.train_batch(&mut rng, cfg.batch_size);
        apply_pose_dropout(&mut batch, cfg.seqlen, cfg.pose_dropout, &mut rng);
        apply_pose_noise(&mut batch, cfg.seqlen, cfg.pose_noise, &step_std, &mut rng);
        apply_pose_offset_noise(&mut batch, cfg.seqlen, cfg.pose_offset_noise, &mut rng);
        // The control the model sees has standard deviation `control_gain` (folded into the
        // scalers), so the noise is in units of each channel's std.
        let control_noise = cfg.control_noise * cfg.control_gain;
        if step < cfg.control_from_step {
            // Before `control_from_step`: exactly what the `--zero-control` twin sees, with
            // no random draws for the control's augmentations.
            zero_control_window(&mut batch, cfg.seqlen);
        } else {
            if let Some(floor) = &noise_floor {
                apply_noise_floor(
                    &mut batch,
                    cfg.seqlen,
                    source.control_dim(),
                    floor,
                    cfg.noise_floor_db,
                    &mut rng,
                );
            }
            apply_control_noise(
                &mut batch,
                cfg.seqlen,
                source.control_dim(),
                source.speech_channels(),
                control_noise,
                &mut rng,
            );
        }
        if !model.initialised() {
            let (x, c) = batch_tensors(&model, &batch, &dev)?;
            model.data_init(x, c);
            log.write(json!({"step": step, "event": "actnorm_init"}))?;
            // The starting point of the validation curve.
            if step == 0 && cfg.val_every > 0 && !val_clean.is_empty() {
                run_validation(&model, 0, &mut log)?;
            }
        }
        let lr = scheduled_lr(cfg, step);
        let (loss, mut grads) = loss_and_grads(&model, &batch, cfg.batch_chunks, &dev)?;
        let gnorm = clip_gradients(&model, &mut grads, clip_value, clip_norm);
        model = optim.step(lr, model, grads);
        step += 1;
        window_steps += 1;
        losses.push((step, loss));
        if !loss.is_finite() {
            log.write(json!({"step": step, "loss": loss, "event": "non_finite_loss"}))?;
        }

        let el = window_t.elapsed().as_secs_f64();
        if el >= 2.0 || step == cfg.steps {
            last_rate = window_steps as f64 / el.max(1e-9);
            window_t = Instant::now();
            window_steps = 0;
        }
        bar.set_position(step);
        bar.set_message(format!("loss {loss:.3} lr {lr:.2e} {last_rate:.2} steps/s"));
        if cfg.log_every > 0 && (step % cfg.log_every == 0 || step == 1) {
            let rate = (step - start_step) as f64 / t0.elapsed().as_secs_f64().max(1e-9);
            log.write(
                json!({"step": step, "loss": loss, "lr": lr, "grad_norm": gnorm,
                             "steps_per_s": rate}),
            )?;
        }
        if cfg.val_every > 0 && step % cfg.val_every == 0 && !val_clean.is_empty() {
            let (v, clean) = run_validation(&model, step, &mut log)?;
            bar.println(format!(
                "step {step}: validation nll {v:.4} (past poses masked), {clean:.4} (clean)"
            ));
        }
        if cfg.checkpoint_every > 0 && step % cfg.checkpoint_every == 0 {
            save(&model, &optim, step, &rng)?;
            log.write(json!({"step": step, "event": "checkpoint"}))?;
        }
        if cfg.sample_every > 0 && step % cfg.sample_every == 0 {
            on_sample(&model.to_params(), step)?;
        }
    }
    if start_step < step && (cfg.checkpoint_every == 0 || step % cfg.checkpoint_every != 0) {
        save(&model, &optim, step, &rng)?;
        log.write(json!({"step": step, "event": "checkpoint"}))?;
    }
    bar.finish_and_clear();
    let run = (step - start_step) as f64;
    Ok(TrainSummary {
        start_step,
        final_step: step,
        losses,
        validations,
        validations_clean,
        steps_per_s: run / t0.elapsed().as_secs_f64().max(1e-9),
    })
}

/// The parameters and config of a run folder's latest checkpoint (for export).
pub fn load_run_params(run_dir: &Path) -> Result<(FlowParams, TrainConfig)> {
    let path = if run_dir.is_file() {
        run_dir.to_path_buf()
    } else {
        checkpoint_path(run_dir)
    };
    ensure!(
        path.exists(),
        "{} holds no training checkpoint",
        run_dir.display()
    );
    let ck = Checkpoint::load(&path)?;
    Ok((ck.params, ck.config))
}

/// NLL (bits per frame) per sequence of `x` `[b, D, t]` given `cond` `[b, cond, t]`.
pub fn nll_of_params(params: &FlowParams, x: &[f32], cond: &[f32], b: usize, t: usize) -> Vec<f64> {
    let dev = device();
    let model = TrainFlow::from_params(params, &dev);
    let (x, c) = model.inputs(x, cond, b, t, &dev);
    read(model.nll(x, c))
        .into_iter()
        .map(|v| v as f64)
        .collect()
}

/// Mean NLL (bits per frame) over every sequence of `batches`, computed as a run's validation
/// is (one model, built once).
pub fn mean_nll_of_batches(params: &FlowParams, batches: &[TrainBatch]) -> Result<f64> {
    let dev = device().autodiff();
    let model = model_from(params, &vec![true; params.steps.len()], &dev);
    validate(&model, batches, &dev)
}

/// Seconds per training step (forward, backward, clipping, Adam) on random data with the
/// model of `cfg` (pose 45, control 27), after one warm-up step, on `cfg.threads` threads.
pub fn bench_train_steps(
    cfg: &TrainConfig,
    batch: usize,
    frames: usize,
    steps: usize,
) -> Result<Vec<f64>> {
    with_threads(cfg.threads, || bench_here(cfg, batch, frames, steps))?
}

fn bench_here(cfg: &TrainConfig, batch: usize, frames: usize, steps: usize) -> Result<Vec<f64>> {
    let (pose_dim, control_dim) = (45, 27);
    let src = RandomSource {
        pose_dim,
        control_dim,
        cond_dim: cfg.cond_dim(pose_dim, control_dim),
        frames,
    };
    let dev = device().autodiff();
    let mut rng = Pcg32::new(cfg.seed);
    let params = init_params(cfg, pose_dim, control_dim, &mut rng);
    let mut model = model_from(&params, &vec![false; cfg.k], &dev);
    let mut optim = adam(cfg);
    let mut times = Vec::with_capacity(steps);
    for i in 0..=steps {
        let b = src.batch(&mut rng, batch);
        let t0 = Instant::now();
        if !model.initialised() {
            let (x, c) = batch_tensors(&model, &b, &dev)?;
            model.data_init(x, c);
        }
        let (_, mut grads) = loss_and_grads(&model, &b, cfg.batch_chunks, &dev)?;
        clip_gradients(
            &model,
            &mut grads,
            cfg.effective_clip_value(),
            cfg.effective_clip_norm(),
        );
        model = optim.step(scheduled_lr(cfg, i as u64), model, grads);
        // Force the update to finish before the clock stops.
        let _ = read(model.steps[0].actnorm.bias.val());
        if i > 0 {
            times.push(t0.elapsed().as_secs_f64());
        }
    }
    Ok(times)
}
