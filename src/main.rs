//! The `stylegestures` command line: argument parsing only; the work is in the library.

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use std::path::PathBuf;
use stylegestures::export::Quant;
use stylegestures::{bench, fsutil, import_model, inspect, npyio, synthesis};

#[derive(Parser)]
#[command(
    name = "stylegestures",
    version,
    about = "Speech to upper-body gesture motion (StyleGestures / MoGlow), one frame at a time"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum Pad {
    Constant,
    Reflect,
}

impl From<Pad> for stylegestures_weights::PadMode {
    fn from(p: Pad) -> Self {
        match p {
            Pad::Constant => stylegestures_weights::PadMode::Constant,
            Pad::Reflect => stylegestures_weights::PadMode::Reflect,
        }
    }
}

#[derive(Subcommand)]
enum Command {
    /// Synthesise gestures: SPEECH.wav -> OUT.bvh, or the exact mode --control-npy -> --raw-out.
    Synth {
        /// Speech audio (any rate, 8/16/24/32-bit or float, mono or stereo).
        speech: Option<PathBuf>,
        /// Output BVH (20 fps, one frame per 50 ms of audio).
        #[arg(short, long)]
        output: Option<PathBuf>,
        /// Weight blob (.sgw); without it the bundled default model is used.
        #[arg(long)]
        model: Option<PathBuf>,
        /// Latent standard deviation: lower is calmer, 0 gives the mode.
        #[arg(long, default_value_t = 1.0)]
        temperature: f32,
        /// Seed of the latent sampler: the same seed gives the same motion.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Standardised control features (N x C .npy), used exactly as given, no padding.
        #[arg(long, conflicts_with = "speech")]
        control_npy: Option<PathBuf>,
        /// Latents, one per generated frame ((N - F - L) x D .npy), instead of sampling.
        #[arg(long, requires = "control_npy")]
        z_npy: Option<PathBuf>,
        /// Write the standardised poses ((N - F) x D .npy) here.
        #[arg(long)]
        raw_out: Option<PathBuf>,
    },
    /// Log-mel features of a WAV (frames x 27, natural log), as the model sees them before standardising.
    Features {
        speech: PathBuf,
        #[arg(short, long)]
        output: PathBuf,
        /// Resample to this rate first (default: the file's own rate, which must be a multiple of 20).
        #[arg(long)]
        sample_rate: Option<u32>,
        /// STFT padding at the ends: reflect (librosa < 0.10, StyleGestures) or constant (zeros).
        #[arg(long, value_enum, default_value_t = Pad::Reflect)]
        pad: Pad,
    },
    /// Describe a weight blob: dimensions, features, scalers, skeleton, sizes.
    Inspect {
        model: PathBuf,
        #[arg(long)]
        json: bool,
    },
    /// Import an original StyleGestures PyTorch checkpoint (state dict or trainer save_*.pkg).
    ImportTorch {
        checkpoint: PathBuf,
        /// The StyleGestures hparams JSON the model was trained with.
        #[arg(long)]
        hparams: PathBuf,
        #[arg(short, long)]
        output: PathBuf,
        #[arg(long, value_enum, default_value_t = Quant::F32)]
        quant: Quant,
        /// Audio rate the model's features were made at (GENEA audio is 44.1 kHz).
        #[arg(long, default_value_t = 44100)]
        sample_rate: u32,
        /// STFT padding the training features used.
        #[arg(long, value_enum, default_value_t = Pad::Reflect)]
        pad: Pad,
        /// Means and standard deviations (JSON or .npz with pose_mean, pose_std, control_mean, control_std).
        #[arg(long)]
        scalers: Option<PathBuf>,
        /// Skeleton BVH with the model's joints (default: the bundled GENEA-style skeleton).
        #[arg(long)]
        skeleton: Option<PathBuf>,
        /// Store no skeleton.
        #[arg(long, conflicts_with = "skeleton")]
        no_skeleton: bool,
        /// Free-text provenance stored in the blob.
        #[arg(long, default_value = "")]
        notes: String,
    },
    /// Likelihood (bits per frame, per sequence) of poses X (B x D x T .npy) given COND (B x cond x T).
    Nll {
        /// A weight blob, or a training run folder / checkpoint file.
        #[arg(long)]
        model: PathBuf,
        #[arg(long)]
        x: PathBuf,
        #[arg(long)]
        cond: PathBuf,
    },
    /// Train a model on a BVH + WAV dataset (DIR/bvh/NAME.bvh with DIR/audio/NAME.wav).
    #[cfg(feature = "train")]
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
        device: Option<stylegestures::train::TrainDevice>,
    },
    /// Held-out NLL (bits per frame) of a run's latest checkpoint on its data set's held-out
    /// files, prepared as in training; prints JSON.
    #[cfg(feature = "train")]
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
        #[arg(long, default_value_t = stylegestures::train::VALIDATION_MASK_SEED)]
        seed: u64,
    },
    /// Export a training run's latest checkpoint as a weight blob.
    #[cfg(feature = "train")]
    Export {
        run: PathBuf,
        #[arg(short, long)]
        output: PathBuf,
        #[arg(long, value_enum, default_value_t = Quant::Int8)]
        quant: Quant,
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
        #[arg(long, default_value_t = stylegestures::demo::DEFAULT_POSE_NOISE_DEG)]
        pose_noise_deg: f64,
    },
    /// Per-frame latency, real-time factor, arena and weight bytes of a model.
    Bench {
        #[arg(long)]
        model: Option<PathBuf>,
        #[arg(long, default_value_t = 200)]
        frames: usize,
        #[arg(long, default_value_t = 20)]
        warmup: usize,
        #[arg(long)]
        json: bool,
        /// Benchmark training steps instead (K 4, H 64, batch 80, 95 frames unless --config).
        #[cfg(feature = "train")]
        #[arg(long)]
        train: bool,
        /// Config of the training benchmark (TOML or hparams JSON).
        #[cfg(feature = "train")]
        #[arg(long)]
        config: Option<PathBuf>,
        /// Training steps to time (after one warm-up step).
        #[cfg(feature = "train")]
        #[arg(long, default_value_t = 5)]
        train_steps: usize,
    },
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Synth {
            speech,
            output,
            model,
            temperature,
            seed,
            control_npy,
            z_npy,
            raw_out,
        } => {
            let bytes = synthesis::load_model_bytes(model.as_deref())?;
            let m = synthesis::model(&bytes)?;
            let poses = if let Some(c) = &control_npy {
                let control = npyio::read_npy(c)?;
                let z = z_npy.as_deref().map(npyio::read_npy).transpose()?;
                synthesis::synth_control(&m, &control, z.as_ref(), seed, temperature)
                    .with_context(|| format!("{}", c.display()))?
            } else {
                let Some(speech) = &speech else {
                    bail!("give a speech WAV (or --control-npy)")
                };
                if output.is_none() && raw_out.is_none() {
                    bail!("give an output file with -o OUT.bvh (or --raw-out P.npy)");
                }
                synthesis::synth_wav(&m, speech, seed, temperature)?
            };
            if let Some(raw) = &raw_out {
                npyio::write_npy(raw, &[poses.frames(), poses.dim], &poses.standardised)?;
            }
            if let Some(out) = &output {
                let text = stylegestures::bvh_out::poses_to_bvh(&m, &poses)?;
                fsutil::write_atomic(out, text.as_bytes())?;
                eprintln!("wrote {} frames to {}", poses.frames(), out.display());
            } else if raw_out.is_none() {
                bail!("give an output: -o OUT.bvh and/or --raw-out P.npy");
            }
        }
        Command::Features {
            speech,
            output,
            sample_rate,
            pad,
        } => {
            let audio = stylegestures::audio::read_wav(&speech)?;
            let rate = sample_rate.unwrap_or(audio.sample_rate);
            let cfg = stylegestures::features::stylegestures_mel_config(rate, pad.into())
                .with_context(|| format!("{}", speech.display()))?;
            let mel = stylegestures::audio::log_mel(&audio, &cfg)
                .with_context(|| format!("{}", speech.display()))?;
            npyio::write_npy(&output, &[mel.len() / cfg.n_mels, cfg.n_mels], &mel)?;
        }
        Command::Inspect { model, json } => {
            let bytes = synthesis::load_model_bytes(Some(&model))?;
            let m = synthesis::model(&bytes)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&inspect::describe(&m))?);
            } else {
                print!("{}", inspect::describe_text(&m));
            }
        }
        Command::ImportTorch {
            checkpoint,
            hparams,
            output,
            quant,
            sample_rate,
            pad,
            scalers,
            skeleton,
            no_skeleton,
            notes,
        } => {
            let opts = import_model::ImportOptions {
                hparams,
                quant,
                sample_rate,
                pad: pad.into(),
                scalers,
                skeleton: if no_skeleton {
                    import_model::SkeletonChoice::None
                } else {
                    skeleton.map_or(
                        import_model::SkeletonChoice::Bundled,
                        import_model::SkeletonChoice::File,
                    )
                },
                notes,
            };
            let blob = import_model::import_torch(&checkpoint, &opts)?;
            fsutil::write_atomic(&output, &blob)?;
            eprintln!("wrote {} ({} bytes)", output.display(), blob.len());
        }
        Command::Nll { model, x, cond } => {
            let xa = npyio::read_npy(&x)?;
            let ca = npyio::read_npy(&cond)?;
            let (b, t) = match (xa.shape.as_slice(), ca.shape.as_slice()) {
                ([b, _, t], [b2, _, t2]) if b == b2 && t == t2 => (*b, *t),
                _ => bail!(
                    "X must be B x D x T and COND B x cond x T with the same B and T (got {:?} and {:?})",
                    xa.shape,
                    ca.shape
                ),
            };
            let nll = nll_of(&model, &xa.data, &ca.data, b, t)?;
            println!("{}", serde_json::json!({ "nll": nll }));
        }
        #[cfg(feature = "train")]
        Command::Train {
            data,
            out,
            config,
            resume,
            steps,
            zero_control,
            device,
        } => {
            let mut cfg = match &config {
                Some(p) => stylegestures::train::TrainConfig::from_file(p)?,
                None => stylegestures::train::TrainConfig::default(),
            };
            if let Some(d) = device {
                cfg.device = d;
                cfg.validate()?;
            }
            let opts = stylegestures::training::TrainOptions {
                resume,
                zero_control,
                steps,
            };
            let s = stylegestures::training::run_training(&data, &out, &cfg, &opts)?;
            eprintln!(
                "trained steps {}..{} ({:.2} steps/s); run in {}",
                s.start_step,
                s.final_step,
                s.steps_per_s,
                out.display()
            );
        }
        #[cfg(feature = "train")]
        Command::HeldoutNll {
            run,
            data,
            pose_dropout,
            seed,
        } => {
            let r = stylegestures::training::heldout_nll(&run, &data, pose_dropout, seed)?;
            println!("{}", serde_json::to_string(&r)?);
        }
        #[cfg(feature = "train")]
        Command::Export { run, output, quant } => {
            let blob = stylegestures::training::export_run(&run, quant)?;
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
        } => {
            let opts = stylegestures::demo::DemoOptions {
                files,
                seconds_per_file: seconds,
                seed,
                sample_rate,
                force_procedural: procedural,
                pose_noise_deg,
            };
            let r = stylegestures::demo::make_demo_data(&dir, &opts)?;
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
        #[cfg(feature = "train")]
        Command::Bench {
            train: true,
            config,
            train_steps,
            json,
            ..
        } => bench_train(config.as_deref(), train_steps, json)?,
        Command::Bench {
            model,
            frames,
            warmup,
            json,
            ..
        } => {
            let bytes = synthesis::load_model_bytes(model.as_deref())?;
            let m = synthesis::model(&bytes)?;
            let r = bench::bench(&m, frames, warmup)?;
            if json {
                println!("{}", r.to_json(&m));
            } else {
                println!("frames                 {}", r.frames);
                println!("per-frame ms (median)  {:.4}", r.per_frame_ms_median);
                println!(
                    "per-frame ms (p10/p90) {:.4} / {:.4}",
                    r.per_frame_ms_p10, r.per_frame_ms_p90
                );
                println!("real-time factor       {:.5}  (compute / audio time; < 1 is faster than real time)", r.real_time_factor);
                println!("arena bytes            {}", r.arena_bytes);
                println!("weight bytes           {}", r.weights_bytes);
            }
        }
    }
    Ok(())
}

/// nll from a blob, or (with the training stack) from a run folder / checkpoint.
fn nll_of(
    model: &std::path::Path,
    x: &[f32],
    cond: &[f32],
    b: usize,
    t: usize,
) -> Result<Vec<f64>> {
    #[cfg(feature = "train")]
    if model.is_dir() || model.extension().is_some_and(|e| e == "sgtrain") {
        let (params, _) = stylegestures::train::load_run_params(model)?;
        return Ok(stylegestures::train::nll_of_params(&params, x, cond, b, t));
    }
    let bytes = synthesis::load_model_bytes(Some(model))?;
    let m = synthesis::model(&bytes)?;
    stylegestures::likelihood::nll(&m, x, cond, b, t)
}

/// Seconds per training step on random data, with the original PyTorch figure for scale.
#[cfg(feature = "train")]
fn bench_train(config: Option<&std::path::Path>, steps: usize, json: bool) -> Result<()> {
    let mut cfg = match config {
        Some(p) => stylegestures::train::TrainConfig::from_file(p)?,
        None => stylegestures::train::TrainConfig {
            k: 4,
            hidden: 64,
            batch_size: 80,
            window: 95,
            ..Default::default()
        },
    };
    cfg.progress = false;
    let steps = steps.max(1);
    let mut t = stylegestures::train::bench_train_steps(&cfg, cfg.batch_size, cfg.window, steps)?;
    t.sort_by(|a, b| a.total_cmp(b));
    let median = t[t.len() / 2];
    if json {
        println!(
            "{}",
            serde_json::json!({"train_step_s_median": median, "steps": t.len(), "k": cfg.k, "hidden": cfg.hidden, "batch": cfg.batch_size, "frames": cfg.window, "pytorch_reference_s": [1.07, 1.20]})
        );
    } else {
        println!("training step (K {}, H {}, batch {}, {} frames): median {:.3} s over {} steps ({:.2} steps/s)", cfg.k, cfg.hidden, cfg.batch_size, cfg.window, median, t.len(), 1.0 / median);
        println!("original PyTorch code, same machine, 1 thread (K 4, H 64, batch 80, 95 frames): 1.07-1.20 s per step");
    }
    Ok(())
}

fn main() {
    if let Err(e) = run(Cli::parse()) {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
