//! The `stylegestures` command line: argument parsing only; the work is in the library.

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use std::path::PathBuf;
use stylegestures::flow::export::Quant;
use stylegestures::flow::{bench, evaluate, inspect, synthesis};
use stylegestures::import::to_blob as import_model;
use stylegestures::io::{files as fsutil, npy as npyio};
use stylegestures::out;
use stylegestures_runtime::Kernels;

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

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum StreamFormatArg {
    Jsonl,
    Bvh,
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
        /// Latent standard deviation: lower is calmer, 0 gives the mode. Default: the
        /// model's own (`inspect` shows it; 1 unless its export chose another).
        #[arg(long)]
        temperature: Option<f32>,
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
        /// Also draw the motion: OUT.mp4 (with the speech; needs the system ffmpeg) or
        /// OUT.gif, as `render` does.
        #[arg(long, requires = "speech")]
        render: Option<PathBuf>,
        /// Gesture style of a model with a style channel (`inspect` shows it): a quantile of
        /// its training values such as 0.85q, or a value in the feature's units.
        /// Default: the training mean.
        #[arg(long, requires = "speech", value_parser = clap::value_parser!(synthesis::StyleInput))]
        style: Option<synthesis::StyleInput>,
        /// A style value per output frame (a .npy of N or N x 1 values, N the number of poses).
        #[arg(long, requires = "speech", conflicts_with = "style")]
        style_curve: Option<PathBuf>,
    },
    /// Live synthesis: raw PCM (s16le mono) on stdin, one pose per 50 ms on stdout as soon as
    /// it is made (`arecord -f S16_LE -r 16000 -c 1 | stylegestures stream`).
    Stream {
        /// Weight blob (.sgw); without it the bundled default model is used.
        #[arg(long)]
        model: Option<PathBuf>,
        /// Sample rate of the input; it must be the model's (`inspect` shows it).
        #[arg(long, default_value_t = 16000)]
        rate: u32,
        /// jsonl: {"frame", "time", "channels"} per line; bvh: the skeleton, then one motion
        /// line per frame.
        #[arg(long, value_enum, default_value_t = StreamFormatArg::Jsonl)]
        format: StreamFormatArg,
        /// Seed of the latent sampler.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Latent standard deviation (default: the model's own).
        #[arg(long)]
        temperature: Option<f32>,
        /// Gesture style of a style model, as for synth: a quantile such as 0.85q, or a value.
        #[arg(long, value_parser = clap::value_parser!(synthesis::StyleInput))]
        style: Option<synthesis::StyleInput>,
    },
    /// Draw a BVH's skeleton (forward kinematics, anti-aliased) at its frame rate:
    /// MOTION.bvh -> OUT.mp4 (H.264, the speech as AAC, via the system ffmpeg) or OUT.gif.
    Render {
        motion: PathBuf,
        /// The speech to put in the video (MP4 only).
        #[arg(long)]
        audio: Option<PathBuf>,
        /// Output: .mp4 or .gif.
        #[arg(short, long)]
        output: PathBuf,
        /// A side view next to the front view.
        #[arg(long)]
        side: bool,
        /// Picture height in pixels (each view is 3/4 as wide).
        #[arg(long, default_value_t = 480, value_parser = clap::value_parser!(u16).range(64..=2160))]
        height: u16,
    },
    /// Write one self-contained HTML page that plays MOTION.bvh in a browser, offline
    /// (three.js, embedded with the BVH and the speech): play, pause and seek, in step with the audio.
    View {
        motion: PathBuf,
        /// The speech to play with the motion (any WAV `synth` reads; embedded as 16-bit PCM).
        #[arg(long)]
        audio: Option<PathBuf>,
        /// Output: the HTML page.
        #[arg(short, long)]
        output: PathBuf,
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
    /// Rewrite a weight blob of an older format version in today's (the same weights and
    /// layouts, so the same poses; format 5 stores every tensor 64-byte aligned, so kernels
    /// read it in place; format 6 may record the rest pose synthesis starts from; format 7
    /// may interleave int8 matrices, which only export does).
    Upgrade {
        model: PathBuf,
        #[arg(short, long)]
        output: PathBuf,
        /// Take the start pose (the training data's rest pose) from this blob, which must have
        /// the same pose features and pose scalers: a model trained on the same data.
        #[arg(long, value_name = "MODEL.sgw")]
        start_pose_from: Option<PathBuf>,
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
        /// A weight blob (a training run folder or checkpoint is handed on to
        /// stylegestures-train).
        #[arg(long)]
        model: PathBuf,
        #[arg(long)]
        x: PathBuf,
        #[arg(long)]
        cond: PathBuf,
    },
    /// Does the motion go with the speech? Arm motion over 0.25 s in speech divided by the
    /// same in pauses (>= 0.75 s from speech), for samples of the model and the ground truth.
    ///
    /// With BVH files and --reference: the GENEA objective measures of that motion against
    /// reference motion (jerk, acceleration, speed histograms and their Hellinger distance,
    /// beat consistency with --audio, CCA), no model involved.
    Evaluate {
        /// Generated motion to compare with --reference (GENEA measures).
        #[arg(requires = "reference", conflicts_with_all = ["model", "data", "wav"])]
        motions: Vec<PathBuf>,
        /// Reference motion: a BVH, or a folder of them (sorted by name; file i is paired
        /// with generated file i for CCA).
        #[arg(long)]
        reference: Option<PathBuf>,
        /// The speech of each generated file, in the same order (beat consistency).
        #[arg(long, requires = "reference")]
        audio: Vec<PathBuf>,
        /// Weight blob (.sgw); without it the bundled default model is used.
        #[arg(long)]
        model: Option<PathBuf>,
        /// A make-demo-data-style folder: its held-out files (heldout.txt) are scored, with
        /// their ground-truth BVHs.
        #[arg(long)]
        data: Option<PathBuf>,
        /// More speech files to score (no ground truth); each needs pauses of 1.5 s or more.
        #[arg(long)]
        wav: Vec<PathBuf>,
        /// Samples per file, with seeds 0..N.
        #[arg(long, default_value_t = 3)]
        seeds: u64,
        /// Sampling temperature. Default: the model's own.
        #[arg(long)]
        temperature: Option<f32>,
        #[arg(long)]
        json: bool,
        /// With --wav and a style model: synthesise each file at the 15%, 50% and 85%
        /// quantiles of its style and measure that style on the motion.
        #[arg(long, requires = "wav", conflicts_with_all = ["data", "reference"])]
        style_response: bool,
        /// With --reference: also draw the speed histograms (all joints, then each joint),
        /// generated against reference, to OUT.png or OUT.svg.
        #[arg(long, requires = "reference", value_name = "OUT")]
        plot: Option<PathBuf>,
    },
    /// Per-frame synthesis time, one thread: of a model file, the bundled model, or a random
    /// model of a reference size (--preset). Prints median and spread per kernel variant, and the
    /// time this machine takes to read the model's bytes once: the floor under a frame.
    Bench {
        /// Model file (default: the bundled model, unless --preset).
        #[arg(long, conflicts_with = "preset")]
        model: Option<PathBuf>,
        /// A random model of a reference size: small (K 4, H 64), medium (K 8, H 128), genea
        /// (K 16, H 512, the GENEA 2020 entry).
        #[arg(long, value_enum)]
        preset: Option<bench::Preset>,
        /// Weight precision of the --preset model.
        #[arg(long, value_enum, default_value_t = Quant::Int8, requires = "preset")]
        quant: Quant,
        /// Kernel variant: the fastest this CPU has (default), one by name, or `all` (each
        /// available variant in turn, in one run).
        #[arg(long)]
        kernels: Option<String>,
        /// What each frame starts from: PCM through the log-mel front end (as `synth`), or
        /// a control frame straight into the flow.
        #[arg(long, value_enum, default_value_t = bench::BenchInput::Pcm)]
        input: bench::BenchInput,
        /// Time at least this many frames...
        #[arg(long, default_value_t = 200)]
        frames: usize,
        /// ... and go on until the timed frames have taken this many seconds: a host whose
        /// speed changes within seconds (a virtual machine sharing its cores) is then sampled
        /// over a span, not at one moment. 0 for exactly --frames.
        #[arg(long, default_value_t = 1.0)]
        seconds: f64,
        /// Untimed frames first.
        #[arg(long, default_value_t = 20)]
        warmup: usize,
        #[arg(long)]
        json: bool,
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
            render,
            style,
            style_curve,
        } => {
            let bytes = synthesis::load_model_bytes(model.as_deref())?;
            let m = synthesis::model(&bytes)?;
            let temperature = temperature.unwrap_or(m.default_temperature());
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
                let style = match (&style, &style_curve) {
                    (Some(s), _) => Some(s.clone()),
                    (None, Some(path)) => Some(synthesis::StyleInput::curve_from_npy(path)?),
                    (None, None) => None,
                };
                if style.is_some() && m.style().is_none() {
                    bail!(
                        "--style: {} has no style channel (train it with style = \"height\", \"velocity\" or \"radius\")",
                        model.as_deref().map_or("the bundled model".to_string(), |p| p.display().to_string())
                    );
                }
                let bar = stylegestures::io::progress::bar(0, "synthesising");
                let poses = synthesis::synth_wav_progress(
                    &m,
                    speech,
                    seed,
                    temperature,
                    style.as_ref(),
                    &mut |done, all| {
                        bar.set_length(all as u64);
                        bar.set_position(done as u64);
                    },
                )?;
                bar.finish_and_clear();
                poses
            };
            if let Some(raw) = &raw_out {
                npyio::write_npy(raw, &[poses.frames(), poses.dim], &poses.standardised)?;
            }
            if let Some(out) = &output {
                let text = stylegestures::flow::to_bvh::poses_to_bvh(&m, &poses)?;
                fsutil::write_atomic(out, text.as_bytes())?;
                eprintln!("wrote {} frames to {}", poses.frames(), out.display());
                if let Some(video) = &render {
                    let bvh = stylegestures::motion::bvh::Bvh::parse(&text)?;
                    render_motion(&bvh, speech.as_deref(), video, false, 480)?;
                }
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
            let cfg = stylegestures::audio::features::stylegestures_mel_config(rate, pad.into())
                .with_context(|| format!("{}", speech.display()))?;
            let mel = stylegestures::audio::log_mel(&audio, &cfg)
                .with_context(|| format!("{}", speech.display()))?;
            npyio::write_npy(&output, &[mel.len() / cfg.n_mels, cfg.n_mels], &mel)?;
        }
        Command::Stream {
            model,
            rate,
            format,
            seed,
            temperature,
            style,
        } => {
            let bytes = synthesis::load_model_bytes(model.as_deref())?;
            let m = synthesis::model(&bytes)?;
            if style.is_some() && m.style().is_none() {
                bail!("--style: the model has no style channel");
            }
            let model_rate = m.mel_config().sample_rate;
            if rate != model_rate {
                bail!(
                    "stream takes PCM at the model's rate, {model_rate} Hz (got --rate {rate}); \
                     resample on the way in, e.g. `ffmpeg -i IN -f s16le -ac 1 -ar {model_rate} -`"
                );
            }
            let temperature = temperature.unwrap_or(m.default_temperature());
            eprintln!(
                "stream: s16le mono at {model_rate} Hz in, one pose per {} ms out; latency {:.0} ms",
                1000 / m.blob().features.fps,
                1000.0 * stylegestures::flow::stream::latency_s(&m)
            );
            let format = match format {
                StreamFormatArg::Jsonl => stylegestures::flow::stream::StreamFormat::Jsonl,
                StreamFormatArg::Bvh => stylegestures::flow::stream::StreamFormat::Bvh,
            };
            let stdout = std::io::stdout();
            let mut out = stdout.lock();
            match stylegestures::flow::stream::stream(
                &m,
                std::io::stdin().lock(),
                &mut out,
                format,
                seed,
                temperature,
                style.as_ref(),
            ) {
                Ok(_) => {}
                // The reader went away: stop quietly, as a process killed by SIGPIPE would.
                Err(e)
                    if e.downcast_ref::<std::io::Error>()
                        .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe) =>
                {
                    std::process::exit(141)
                }
                Err(e) => return Err(e),
            }
        }
        Command::Render {
            motion,
            audio,
            output,
            side,
            height,
        } => {
            let bvh = stylegestures::motion::bvh::Bvh::from_file(&motion)?;
            render_motion(&bvh, audio.as_deref(), &output, side, height as usize)?;
        }
        Command::View {
            motion,
            audio,
            output,
        } => {
            let bvh = stylegestures::motion::bvh::Bvh::from_file(&motion)?;
            let speech = audio
                .as_deref()
                .map(stylegestures::audio::read_wav)
                .transpose()?;
            let title = motion.file_name().map_or_else(
                || motion.display().to_string(),
                |n| n.to_string_lossy().into_owned(),
            );
            let page = stylegestures::motion::view::page(&bvh, speech.as_ref(), &title)
                .with_context(|| format!("{}", motion.display()))?;
            stylegestures::io::files::write_atomic(&output, page.as_bytes())?;
            eprintln!(
                "wrote {} ({} frames at {} fps, {} KB): open it in a browser",
                output.display(),
                bvh.frames(),
                bvh.fps(),
                page.len() / 1024
            );
        }
        Command::Evaluate {
            motions,
            reference,
            audio,
            model,
            data,
            wav,
            seeds,
            temperature,
            json,
            plot,
            style_response,
        } => {
            if let Some(reference) = &reference {
                if motions.is_empty() {
                    bail!("evaluate --reference: give the generated BVH files to compare");
                }
                if let Some(plot) = &plot {
                    stylegestures::motion::plot::format_of(plot)?;
                }
                let report = stylegestures::motion::genea::compare(
                    &motions,
                    &stylegestures::motion::genea::bvh_files(reference)?,
                    &audio,
                )?;
                if json {
                    out!("{}", serde_json::to_string_pretty(&report)?);
                } else {
                    out!("{}", report.text().trim_end());
                }
                if let Some(plot) = &plot {
                    stylegestures::motion::plot::write(&report, plot)?;
                    eprintln!("wrote {}", plot.display());
                }
                return Ok(());
            }
            if data.is_none() && wav.is_empty() {
                bail!("evaluate: give --data DIR and/or --wav FILE.wav");
            }
            if seeds == 0 {
                bail!("evaluate: --seeds must be at least 1");
            }
            let bytes = synthesis::load_model_bytes(model.as_deref())?;
            let m = synthesis::model(&bytes)?;
            let temperature = temperature.unwrap_or(m.default_temperature());
            let seeds: Vec<u64> = (0..seeds).collect();
            if style_response {
                let r = stylegestures::flow::style_response::style_response(
                    &m,
                    &wav,
                    &seeds,
                    temperature,
                )?;
                if json {
                    out!("{}", serde_json::to_string_pretty(&r)?);
                } else {
                    out!(
                        "{}",
                        stylegestures::flow::style_response::report_text(&r).trim_end()
                    );
                }
                return Ok(());
            }
            let results = evaluate::evaluate_all(
                &m,
                data.as_deref(),
                &wav,
                &seeds,
                temperature,
                |r| {
                    if !json {
                        out!("{}", r.summary_line());
                    }
                },
                |w, why| eprintln!("{}: skipped: {why}", w.display()),
            )?;
            if json {
                out!("{}", serde_json::to_string_pretty(&results)?);
            } else {
                out!("\n{}", evaluate::summary_text(&results).trim_end());
            }
        }
        Command::Upgrade {
            model,
            output,
            start_pose_from,
        } => {
            let bytes = synthesis::load_model_bytes(Some(&model))?;
            let donor = match &start_pose_from {
                Some(p) => Some(synthesis::load_model_bytes(Some(p))?),
                None => None,
            };
            let (old, blob) = synthesis::upgraded(&bytes, donor.as_deref()).with_context(|| {
                match &start_pose_from {
                    Some(p) => format!("{} (start pose from {})", model.display(), p.display()),
                    None => model.display().to_string(),
                }
            })?;
            fsutil::write_atomic(&output, &blob)?;
            out!(
                "{}: format {old} -> {} ({} -> {} bytes)",
                output.display(),
                stylegestures_weights::FORMAT_VERSION,
                bytes.len(),
                blob.len()
            );
        }
        Command::Inspect { model, json } => {
            let bytes = synthesis::load_model_bytes(Some(&model))?;
            let m = synthesis::model(&bytes)?;
            if json {
                out!("{}", serde_json::to_string_pretty(&inspect::describe(&m))?);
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
            let spinner = stylegestures::io::progress::spinner(&format!(
                "importing {}: reading, folding and quantising",
                checkpoint.display()
            ));
            let blob = import_model::import_torch(&checkpoint, &opts);
            spinner.finish_and_clear();
            let blob = blob?;
            fsutil::write_atomic(&output, &blob)?;
            eprintln!("wrote {} ({} bytes)", output.display(), blob.len());
        }
        Command::Nll { model, x, cond } => {
            let input = stylegestures::flow::likelihood::NllInputs::read(&x, &cond)?;
            let bytes = synthesis::load_model_bytes(Some(&model))?;
            let m = synthesis::model(&bytes)?;
            let nll = stylegestures::flow::likelihood::nll(
                &m,
                &input.x,
                &input.cond,
                input.batch,
                input.frames,
            )?;
            out!("{}", serde_json::json!({ "nll": nll }));
        }
        Command::Bench {
            model,
            preset,
            quant,
            kernels,
            input,
            frames,
            seconds,
            warmup,
            json,
        } => {
            anyhow::ensure!(
                seconds.is_finite() && seconds >= 0.0,
                "--seconds {seconds}: give a duration of 0 or more seconds"
            );
            anyhow::ensure!(frames > 0, "--frames 0: time at least one frame");
            let sampling = bench::Sampling {
                frames,
                seconds,
                warmup,
            };
            let bytes = match preset {
                Some(p) => stylegestures::io::aligned::aligned(&bench::random_blob(p, quant)?),
                None => synthesis::load_model_bytes(model.as_deref())?,
            };
            let mut m = synthesis::model(&bytes)?;
            let variants: Vec<Kernels> = match kernels.as_deref() {
                None => vec![m.kernels()],
                Some("all") => Kernels::available().collect(),
                Some(name) => vec![Kernels::by_name(name).with_context(|| {
                    let names: Vec<_> = Kernels::available().map(|k| k.name()).collect();
                    format!(
                        "--kernels {name}: not available here (this CPU runs: {}, or all)",
                        names.join(", ")
                    )
                })?],
            };
            let mut results = Vec::new();
            for k in variants {
                m.set_kernels(k);
                let r = bench::bench(&m, input, sampling)?;
                if !json {
                    out!("kernels {:<11} median {:.4} ms/frame (p10 {:.4}, p90 {:.4}; {} frames), real-time factor {:.5}", r.kernels, r.per_frame_ms_median, r.per_frame_ms_p10, r.per_frame_ms_p90, r.frames, r.real_time_factor);
                }
                results.push(r.to_json(&m));
            }
            // Measured after the frames, so that the model's bytes are where a frame finds them.
            let floor = bench::read_floor(&bytes, 20);
            for r in &mut results {
                r["read_floor_ms"] = serde_json::json!(floor.ms);
                r["read_gb_per_s"] = serde_json::json!(floor.gb_per_s());
            }
            if json {
                let out = if results.len() == 1 {
                    results.remove(0)
                } else {
                    serde_json::Value::Array(results)
                };
                out!("{out}");
            } else {
                out!("timed at least {frames} frames and {seconds} s after {warmup} warm-up, input {}, one thread; weight bytes {}, arena bytes {}; algorithmic latency {:.0} ms (look-ahead {} frames, plus the front end's half window and hop)", input.name(), m.weight_bytes(), m.arena_len() * 4, stylegestures::flow::stream::latency_ms(&m), m.sizes().lookahead);
                out!("reading the model's {} bytes once takes {:.4} ms here ({:.1} GB/s): the floor under a frame, which reads every weight once", floor.bytes, floor.ms, floor.gb_per_s());
            }
        }
    }
    Ok(())
}

/// `render` and `synth --render`: draws `bvh` into `out` with a progress bar.
fn render_motion(
    bvh: &stylegestures::motion::bvh::Bvh,
    audio: Option<&std::path::Path>,
    out: &std::path::Path,
    side: bool,
    height: usize,
) -> Result<()> {
    let opts = stylegestures::motion::render::RenderOptions { height, side };
    let bar = stylegestures::io::progress::bar(bvh.frames() as u64, "drawing");
    let done =
        stylegestures::motion::render::encode::render_file(bvh, audio, out, opts, &mut |f| {
            bar.set_position(f as u64)
        })?;
    bar.finish_and_clear();
    eprintln!(
        "drew {} frames ({}x{}) to {}",
        done.frames,
        done.width,
        done.height,
        out.display()
    );
    Ok(())
}

fn main() {
    stylegestures::io::files::report_file_size_limit();
    // train, export, heldout-nll, make-demo-data, `bench --train` and `nll` of a run folder
    // are the training binary's: hand them on before parsing.
    if let Some(code) = stylegestures::cli::handoff::hand_off_training_command() {
        std::process::exit(code);
    }
    if let Err(e) = run(Cli::parse()) {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
