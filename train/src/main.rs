//! The `stylegestures-train` command line: argument parsing and printing only; the work is in
//! the library. Synthesis and everything else that needs no training stack is in the
//! `stylegestures` binary, which hands these commands on to this one.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use std::path::{Path, PathBuf};
use stylegestures::flow::export::Quant;
use stylegestures::io::files as fsutil;
use stylegestures::out;
use stylegestures_train::{demo, train, training};

#[derive(Parser)]
#[command(
    name = "stylegestures-train",
    version,
    about = "Training for stylegestures: demo data, train, export, held-out and checkpoint likelihoods"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Train a model on a BVH + WAV dataset (DIR/bvh/NAME.bvh with DIR/audio/NAME.wav).
    Train {
        #[arg(long)]
        data: PathBuf,
        /// Run folder: config, log.jsonl, checkpoint, samples/.
        #[arg(long)]
        out: PathBuf,
        /// TOML config (defaults: the GENEA entry, K 16, H 512, batch 80, 80k steps), or a
        /// StyleGestures hparams JSON.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Continue from the run's latest checkpoint, exactly as if never interrupted.
        #[arg(long)]
        resume: bool,
        /// Override the config's number of steps.
        #[arg(long)]
        steps: Option<u64>,
        /// Ablation: replace the speech features by zeros.
        #[arg(long)]
        zero_control: bool,
        /// Override the config's device: cpu (burn flex, one thread) or wgpu (GPU; needs a
        /// build with `--features wgpu`).
        #[arg(long, value_enum)]
        device: Option<train::TrainDevice>,
        /// Override the config's CPU threads (default 1). The run's numbers are the same with
        /// any count, so a run may be resumed with another.
        #[arg(long)]
        threads: Option<usize>,
        /// Override the config's batch_chunks (default 1): each batch in this many parts,
        /// run at the same time with --threads 2 or more (2 and 2: about 1.6x faster). The
        /// numbers depend on it, so resume a run with the count it started with.
        #[arg(long)]
        batch_chunks: Option<usize>,
        /// Override the config's body: upper (the 15 upper-body joints, hip-centric) or full
        /// (legs and the root's travel over the floor; needs a root with position channels).
        #[arg(long, value_enum)]
        body: Option<stylegestures::motion::root::Body>,
    },
    /// Held-out NLL (bits per frame) of a run's latest checkpoint on its data set's held-out
    /// files, prepared as in training; prints JSON.
    HeldoutNll {
        run: PathBuf,
        /// The data folder the run was trained on.
        #[arg(long)]
        data: PathBuf,
        /// Probability of masking each past pose, as in training. Default: the run's own
        /// (0.4 in the GENEA config), which with the default seed reproduces the logged
        /// `val_nll`; 0 scores with every past pose visible (the logged `val_nll_clean`).
        #[arg(long)]
        pose_dropout: Option<f64>,
        /// Seed of the dropout masks (the same seed gives two runs the same masks).
        #[arg(long, default_value_t = train::VALIDATION_MASK_SEED)]
        seed: u64,
    },
    /// Export a training run's latest checkpoint as a weight blob.
    Export {
        run: PathBuf,
        #[arg(short, long)]
        output: PathBuf,
        #[arg(long, value_enum, default_value_t = Quant::Int8)]
        quant: Quant,
        /// The temperature `synth` and `evaluate` use when not given one (recorded in the
        /// blob; `inspect` shows it). 1 samples the learnt distribution, 0 its mode.
        #[arg(long, default_value_t = 1.0)]
        temperature: f32,
    },
    /// Write a synthetic speaker's speech WAVs and matching gesture BVHs (a training test bed).
    MakeDemoData {
        dir: PathBuf,
        /// Number of WAV/BVH pairs.
        #[arg(long, default_value_t = 24)]
        files: usize,
        /// Length of each file in seconds.
        #[arg(long, default_value_t = 40.0)]
        seconds: f32,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Audio sample rate of the WAVs.
        #[arg(long, default_value_t = 16000)]
        sample_rate: u32,
        /// Use the procedural speech-like audio even where espeak-ng is installed.
        #[arg(long)]
        procedural: bool,
        /// White noise (degrees, standard deviation) on every rotation channel, like the
        /// jitter of motion capture.
        #[arg(long, default_value_t = demo::DEFAULT_POSE_NOISE_DEG)]
        pose_noise_deg: f64,
        /// Also vary gesture speed and spatial extent per phrase (recorded in
        /// manifest.json), for style models of hand velocity or radius (`style =
        /// "velocity"` or `"radius"`); the ready pose varies hand height either way.
        #[arg(long)]
        style_variation: bool,
        /// What moves: the upper body only (the default, as in the bundled data) or the full
        /// body, which adds weight shifts, occasional small steps and planted feet. The steps
        /// are listed in manifest.json; the audio, gestures, arms, spine and head are the same
        /// either way.
        #[arg(long, value_enum, default_value_t = stylegestures::motion::root::Body::Upper)]
        body: stylegestures::motion::root::Body,
    },
    /// Likelihood (bits per frame, per sequence) of poses X (B x D x T .npy) given COND
    /// (B x cond x T), from a training run folder / checkpoint file or a weight blob.
    Nll {
        #[arg(long)]
        model: PathBuf,
        #[arg(long)]
        x: PathBuf,
        #[arg(long)]
        cond: PathBuf,
    },
    /// Seconds per training step on random data (K 4, H 64, batch 80, 95 frames unless
    /// --config), with the original PyTorch code's figure for scale.
    Bench {
        /// Config of the training benchmark (TOML or hparams JSON).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Training steps to time (after one warm-up step).
        #[arg(long, default_value_t = 5)]
        train_steps: usize,
        /// CPU threads (default: the config's, 1).
        #[arg(long)]
        threads: Option<usize>,
        /// Parts of each batch, run at the same time with --threads (default: the config's, 1).
        #[arg(long)]
        batch_chunks: Option<usize>,
        /// Accepted for `stylegestures bench --train`, which hands its arguments on.
        #[arg(long, hide = true)]
        train: bool,
        #[arg(long)]
        json: bool,
    },
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Train {
            data,
            out,
            config,
            resume,
            steps,
            zero_control,
            device,
            threads,
            batch_chunks,
            body,
        } => {
            let mut cfg = match &config {
                Some(p) => train::TrainConfig::from_file(p)?,
                None => train::TrainConfig::default(),
            };
            if let Some(d) = device {
                cfg.device = d;
            }
            if let Some(n) = threads {
                cfg.threads = n;
            }
            if let Some(n) = batch_chunks {
                cfg.batch_chunks = n;
            }
            if let Some(b) = body {
                cfg.body = b;
            }
            cfg.validate()?;
            let opts = training::TrainOptions {
                resume,
                zero_control,
                steps,
            };
            let s = training::run_training(&data, &out, &cfg, &opts)?;
            eprintln!(
                "trained steps {}..{} ({:.2} steps/s); run in {}",
                s.start_step,
                s.final_step,
                s.steps_per_s,
                out.display()
            );
        }
        Command::HeldoutNll {
            run,
            data,
            pose_dropout,
            seed,
        } => {
            let r = training::heldout_nll(&run, &data, pose_dropout, seed)?;
            out!("{}", serde_json::to_string(&r)?);
        }
        Command::Export {
            run,
            output,
            quant,
            temperature,
        } => {
            let blob = training::export_run(&run, quant, temperature)?;
            fsutil::write_atomic(&output, &blob)?;
            eprintln!("wrote {} ({} bytes)", output.display(), blob.len());
        }
        Command::MakeDemoData {
            dir,
            files,
            seconds,
            seed,
            sample_rate,
            procedural,
            pose_noise_deg,
            style_variation,
            body,
        } => {
            let opts = demo::DemoOptions {
                files,
                seconds_per_file: seconds,
                seed,
                sample_rate,
                force_procedural: procedural,
                pose_noise_deg,
                style_variation,
                full_body: body == stylegestures::motion::root::Body::Full,
            };
            let r = demo::make_demo_data(&dir, &opts)?;
            eprintln!(
                "wrote {} files ({:.0} s of speech) to {} using {}",
                r.files,
                r.total_seconds,
                dir.display(),
                r.espeak_version.as_deref().map_or(
                    "the procedural fallback (espeak-ng not used)".to_string(),
                    |v| format!("espeak-ng {v}")
                )
            );
        }
        Command::Nll { model, x, cond } => {
            let input = stylegestures::flow::likelihood::NllInputs::read(&x, &cond)?;
            let nll = nll_of(&model, &input)?;
            out!("{}", serde_json::json!({ "nll": nll }));
        }
        Command::Bench {
            config,
            train_steps,
            threads,
            batch_chunks,
            json,
            ..
        } => bench_train(config.as_deref(), train_steps, threads, batch_chunks, json)?,
    }
    Ok(())
}

/// nll from a run folder / checkpoint (burn), or from a blob (the host's f64 oracle).
fn nll_of(model: &Path, input: &stylegestures::flow::likelihood::NllInputs) -> Result<Vec<f64>> {
    let (x, cond, b, t) = (&input.x, &input.cond, input.batch, input.frames);
    if stylegestures::cli::handoff::is_training_run(model) {
        let (params, _) = train::load_run_params(model)?;
        // The training model asserts its shapes: check them here, with an error.
        let (d, c) = (params.pose_dim, params.cond_dim());
        anyhow::ensure!(
            x.len() == b * d * t && cond.len() == b * c * t,
            "{}: this model needs X as B x {d} x T and COND as B x {c} x T (got {} and {} values for B {b}, T {t})",
            model.display(),
            x.len(),
            cond.len()
        );
        return Ok(train::nll_of_params(&params, x, cond, b, t));
    }
    let bytes = stylegestures::flow::synthesis::load_model_bytes(Some(model))?;
    let m = stylegestures::flow::synthesis::model(&bytes)?;
    stylegestures::flow::likelihood::nll(&m, x, cond, b, t)
        .with_context(|| format!("{}", model.display()))
}

/// Seconds per training step on random data, with the original PyTorch figure for scale.
fn bench_train(
    config: Option<&Path>,
    steps: usize,
    threads: Option<usize>,
    batch_chunks: Option<usize>,
    json: bool,
) -> Result<()> {
    let mut cfg = match config {
        Some(p) => train::TrainConfig::from_file(p)?,
        None => train::TrainConfig {
            k: 4,
            hidden: 64,
            batch_size: 80,
            window: 95,
            ..Default::default()
        },
    };
    cfg.progress = false;
    if let Some(n) = threads {
        cfg.threads = n;
    }
    if let Some(n) = batch_chunks {
        cfg.batch_chunks = n;
    }
    cfg.validate()?;
    let steps = steps.max(1);
    let mut t = train::bench_train_steps(&cfg, cfg.batch_size, cfg.window, steps)?;
    t.sort_by(|a, b| a.total_cmp(b));
    let median = t[t.len() / 2];
    if json {
        out!(
            "{}",
            serde_json::json!({"train_step_s_median": median, "steps": t.len(), "threads": cfg.threads, "batch_chunks": cfg.batch_chunks, "k": cfg.k, "hidden": cfg.hidden, "batch": cfg.batch_size, "frames": cfg.window, "pytorch_reference_s": training::PYTORCH_STEP_S})
        );
    } else {
        out!("training step (K {}, H {}, batch {}, {} frames, {} thread{}, {} batch chunk{}): median {:.3} s over {} steps ({:.2} steps/s)", cfg.k, cfg.hidden, cfg.batch_size, cfg.window, cfg.threads, if cfg.threads == 1 { "" } else { "s" }, cfg.batch_chunks, if cfg.batch_chunks == 1 { "" } else { "s" }, median, t.len(), 1.0 / median);
        let [lo, hi] = training::PYTORCH_STEP_S;
        out!("original PyTorch code, 1 thread (K 4, H 64, batch 80, 95 frames), on the project's earlier AMD EPYC machine: {lo:.2}-{hi:.2} s per step");
    }
    Ok(())
}

fn main() {
    stylegestures::io::files::report_file_size_limit();
    if let Err(e) = run(Cli::parse()) {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
