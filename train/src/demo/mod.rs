//! `make-demo-data`: a synthetic speaker whose ground truth we know, because no licensed
//! gesture data can be shipped.
//!
//! For each file the generator
//! 1. says random phrases (one or two sentences from [`speech::SENTENCES`]) with espeak-ng,
//!    each with a random English voice and variant, rate 120-200 wpm, pitch 30-70, extra word
//!    gap 0-30 ms and level around -22 dBFS (sd 4 dB, -32..-14), separated by pauses of
//!    0.2-3 s ([`mix::sample_pause`]) after a 0.3-1 s lead-in, until the file's length is
//!    reached (phrases are only placed where they end at least 0.3 s before the end);
//!    where espeak-ng is missing (or `force_procedural`), [`procedural`] speech-like audio
//!    is used instead, with a warning;
//! 2. mixes in a low, varied noise floor ([`mix::NoiseFloor`]), so pauses are not digital
//!    zeros;
//! 3. analyses the mix at 60 fps (loudness and onsets, [`analysis`]) and generates the motion
//!    on the GENEA upper-body skeleton ([`gesture`]): per phrase a random choice of hand(s),
//!    stroke shape and ready pose, beat strokes at onsets with loudness-dependent amplitude,
//!    idle sway and hands at rest in pauses, and white capture noise on every rotation
//!    channel ([`DemoOptions::pose_noise_deg`]);
//!    with the full body ([`DemoOptions::full_body`], `--body full`), before the capture noise,
//!    [`lower_body`] rewrites the hips and legs: slow sideways weight shifts of the hips over
//!    the feet, a small step (10-30 cm, a turn of up to 20 deg, 0.8-1.2 s, one foot then the
//!    other) every 6-15 s, preferably at a phrase start or in a pause, and feet planted on the
//!    floor in between, by two-bone leg IK; nothing above the hips changes;
//! 4. writes `audio/NAME.wav` (16-bit mono), `bvh/NAME.bvh` (60 fps), and for the set
//!    `heldout.txt`, `manifest.json` (the ground truth: phrases, voices, hands, shapes,
//!    strokes, and with the full body the weight shift and the steps) and `README.md`.
//!
//! Everything random comes from [`Pcg32`] seeded from the seed and the file index (separate
//! streams for the phrase plan, the audio noise, the gestures, the capture noise and the lower
//! body), so a seed gives the same files bit for bit, given the same espeak-ng version, and the
//! upper-body data (the default) are those of versions without the lower body.

pub mod analysis;
pub mod gesture;
pub mod lower_body;
pub mod mix;
pub mod procedural;
pub mod speech;

use anyhow::{bail, Context, Result};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use stylegestures_runtime::rng::Pcg32;

use gesture::{AudioTrack, PhraseGesture};
use mix::NoiseFloor;
use speech::PhraseSpec;
use stylegestures::motion::bvh::Bvh;

/// Motion frame rate (as the GENEA data).
pub const FPS: f64 = 60.0;
/// Lead-in silence before the first phrase, seconds.
const LEAD_MIN_S: f64 = 0.3;
const LEAD_MAX_S: f64 = 1.0;
/// The last phrase ends at least this long before the end of the file.
const TAIL_MIN_S: f64 = 0.3;

/// Options of [`make_demo_data`].
#[derive(Clone, Debug, PartialEq)]
pub struct DemoOptions {
    /// Number of files (default 24).
    pub files: usize,
    /// Length of each file, seconds (default 40; at least 2).
    pub seconds_per_file: f32,
    pub seed: u64,
    /// Output audio rate (default 16000, the model's).
    pub sample_rate: u32,
    /// Use the procedural speech even where espeak-ng is installed.
    pub force_procedural: bool,
    /// Standard deviation (degrees) of the white "measurement" noise added to every rotation
    /// channel of every frame, as motion capture has (default 0.1). Without it the idle
    /// channels are exact sines that a flow can predict to arbitrary precision, and training
    /// spends its steps on that instead of on the speech-driven strokes.
    pub pose_noise_deg: f64,
    /// Draw a gesture speed and spatial extent per phrase besides the ready pose (for style
    /// models of hand velocity and radius; off by default, so the bundled data stay as they
    /// were). See [`gesture`].
    pub style_variation: bool,
    /// Also animate the lower body: weight shifts, occasional small steps and planted feet
    /// (two-bone leg IK; see [`lower_body`]), drawn from a random stream of their own. Off by
    /// default: the upper-body data are then bit for bit those of earlier versions.
    pub full_body: bool,
}

impl Default for DemoOptions {
    fn default() -> Self {
        DemoOptions {
            files: 24,
            seconds_per_file: 40.0,
            seed: 1,
            sample_rate: 16000,
            force_procedural: false,
            pose_noise_deg: DEFAULT_POSE_NOISE_DEG,
            style_variation: false,
            full_body: false,
        }
    }
}

/// Default [`DemoOptions::pose_noise_deg`].
pub const DEFAULT_POSE_NOISE_DEG: f64 = 0.1;

/// What [`make_demo_data`] wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct DemoReport {
    pub files: usize,
    /// Total audio length, seconds.
    pub total_seconds: f64,
    pub used_espeak: bool,
    pub espeak_version: Option<String>,
}

/// File name stem of file `i`: `demo_000`, `demo_001`, ...
pub fn file_name(i: usize) -> String {
    format!("demo_{i:03}")
}

/// Number of held-out files: the last 12.5% (rounded), at least 1.
pub fn heldout_count(files: usize) -> usize {
    ((files as f64 * 0.125).round() as usize).clamp(1, files.max(1))
}

fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Seed of random stream `stream` of file `file`.
fn stream_seed(seed: u64, file: usize, stream: u64) -> u64 {
    splitmix64(splitmix64(seed ^ splitmix64(file as u64)) ^ stream)
}

fn r4(x: f64) -> f64 {
    (x * 1e4).round() / 1e4
}

#[derive(Serialize)]
struct StrokeJson {
    onset_s: f64,
    amplitude: f64,
    loudness_dbfs: f64,
}

#[derive(Serialize)]
struct PhraseJson {
    start_s: f64,
    end_s: f64,
    text: String,
    voice: String,
    female: bool,
    rate_wpm: u32,
    pitch: u32,
    word_gap_10ms: u32,
    level_dbfs: f64,
    hands: &'static str,
    stroke_shape: &'static str,
    ready_pose_deg: [f64; 6],
    min_stroke_gap_s: f64,
    /// Only with style variation.
    #[serde(skip_serializing_if = "Option::is_none")]
    speed: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    extent: Option<f64>,
    strokes: Vec<StrokeJson>,
}

/// One step of the lower body (full body only). Displacements are in the world frame (X the
/// speaker's initial left, Z initially forward).
#[derive(Serialize)]
struct StepJson {
    start_s: f64,
    end_s: f64,
    /// The foot that moves first ("right" or "left").
    lead_foot: &'static str,
    dx_cm: f64,
    dz_cm: f64,
    turn_deg: f64,
    lift_cm: f64,
}

/// The lower-body ground truth of a file (full body only).
#[derive(Serialize)]
struct LowerBodyJson {
    hip_drop_cm: f64,
    weight_shift_peak_cm: f64,
    weight_shift_periods_s: [f64; 2],
    bob_cm: f64,
    steps: Vec<StepJson>,
}

impl LowerBodyJson {
    fn new(lb: &lower_body::LowerBody) -> Self {
        LowerBodyJson {
            hip_drop_cm: r4(lb.hip_drop_cm),
            weight_shift_peak_cm: r4(lb.shift.peak_cm),
            weight_shift_periods_s: lb.shift.periods_s.map(r4),
            bob_cm: r4(lb.shift.bob_cm),
            steps: lb
                .steps
                .iter()
                .map(|s| StepJson {
                    start_s: r4(s.start_s),
                    end_s: r4(s.end_s()),
                    lead_foot: lower_body::SIDE_NAMES.get(s.lead).copied().unwrap_or("?"),
                    dx_cm: r4(s.dx_cm()),
                    dz_cm: r4(s.dz_cm()),
                    turn_deg: r4(s.turn_deg()),
                    lift_cm: r4(s.lift_cm),
                })
                .collect(),
        }
    }
}

#[derive(Serialize)]
struct NoiseJson {
    level_dbfs: f64,
    hum_hz: f64,
    hum_rel_db: f64,
    wander_hz: f64,
    wander_db: f64,
}

#[derive(Serialize)]
struct FileJson {
    name: String,
    audio: String,
    bvh: String,
    heldout: bool,
    duration_s: f64,
    samples: usize,
    frames: usize,
    noise_floor: NoiseJson,
    phrases: Vec<PhraseJson>,
    /// Only with the full body (so the upper-body manifest is as it was).
    #[serde(skip_serializing_if = "Option::is_none")]
    lower_body: Option<LowerBodyJson>,
}

#[derive(Serialize)]
struct ManifestJson {
    generator: &'static str,
    format_version: u32,
    seed: u64,
    files: usize,
    seconds_per_file: f64,
    sample_rate: u32,
    fps: f64,
    speech_source: &'static str,
    espeak_version: Option<String>,
    heldout: Vec<String>,
    pause_range_s: [f64; 2],
    arm_pose_parameters: [&'static str; 6],
    /// "full" with the lower body; absent for the upper body (as before).
    #[serde(skip_serializing_if = "Option::is_none")]
    body: Option<&'static str>,
    entries: Vec<FileJson>,
}

/// Everything the file workers share.
struct Ctx<'a> {
    opts: &'a DemoOptions,
    skel: Bvh,
    voices: Vec<(String, String, bool)>,
    use_espeak: bool,
    tmp: PathBuf,
    audio_dir: PathBuf,
    bvh_dir: PathBuf,
    heldout_from: usize,
}

type FileResult = Result<(FileJson, f64)>;
type PhraseItem<'a> = ((&'a (Placed, Vec<f32>), &'a (f64, f64)), PhraseGesture);

/// One synthesised phrase placed in the file.
struct Placed {
    spec: PhraseSpec,
    start: usize,
    len: usize,
}

fn synth(ctx: &Ctx, spec: &PhraseSpec, sub_seed: u64, tmp_name: &str) -> Result<Vec<f32>> {
    let sr = ctx.opts.sample_rate;
    let mut x = if ctx.use_espeak {
        let (raw, rate) = speech::espeak_synth(spec, &ctx.tmp.join(tmp_name))?;
        let margin = (rate as usize) / 100;
        let trimmed = speech::trim_silence(&raw, margin);
        stylegestures::audio::resample(trimmed, rate, sr)
    } else {
        let raw = procedural::synth_phrase(spec, &mut Pcg32::new(sub_seed), sr);
        speech::trim_silence(&raw, sr as usize / 100).to_vec()
    };
    speech::normalize_level(&mut x, spec.level_dbfs);
    Ok(x)
}

fn encode_wav(samples: &[f32], sample_rate: u32) -> Result<Vec<u8>> {
    let spec = hound::WavSpec {
        channels: 1,
        sample_rate,
        bits_per_sample: 16,
        sample_format: hound::SampleFormat::Int,
    };
    let mut cur = std::io::Cursor::new(Vec::with_capacity(samples.len() * 2 + 44));
    {
        let mut w = hound::WavWriter::new(&mut cur, spec)?;
        for &x in samples {
            w.write_sample((x * 32768.0).round().clamp(-32768.0, 32767.0) as i16)?;
        }
        w.finalize()?;
    }
    Ok(cur.into_inner())
}

/// Generates file `i`; returns its manifest entry and duration.
fn make_file(ctx: &Ctx, i: usize) -> FileResult {
    let opts = ctx.opts;
    let sr = opts.sample_rate;
    let name = file_name(i);
    let seconds = opts.seconds_per_file as f64;
    let total_n = (seconds * sr as f64).round() as usize;
    let mut plan = Pcg32::new(stream_seed(opts.seed, i, 0));
    let mut noise_rng = Pcg32::new(stream_seed(opts.seed, i, 1));

    // 1. Phrases and pauses.
    let mut placed: Vec<(Placed, Vec<f32>)> = Vec::new();
    let mut t = speech::uniform(&mut plan, LEAD_MIN_S, LEAD_MAX_S);
    let mut misses = 0;
    let mut attempt = 0usize;
    while misses < 4 && t + 0.5 + TAIL_MIN_S < seconds {
        let spec = speech::random_phrase(&mut plan, &ctx.voices);
        let sub_seed = (plan.next_u32() as u64) << 32 | plan.next_u32() as u64;
        let audio = synth(ctx, &spec, sub_seed, &format!("{name}_{attempt}.wav"))?;
        attempt += 1;
        let len = audio.len();
        let len_s = len as f64 / sr as f64;
        if len == 0 || t + len_s + TAIL_MIN_S > seconds {
            misses += 1;
            continue;
        }
        let start = (t * sr as f64).round() as usize;
        placed.push((Placed { spec, start, len }, audio));
        t = start as f64 / sr as f64 + len_s + mix::sample_pause(&mut plan);
    }

    // 2. Noise floor and mix.
    let noise = NoiseFloor::random(&mut noise_rng);
    let mut signal = noise.render(&mut noise_rng, total_n, sr);
    for (p, audio) in &placed {
        mix::mix_into(&mut signal, audio, p.start);
    }
    for v in signal.iter_mut() {
        *v = v.clamp(-1.0, 32767.0 / 32768.0);
    }

    // 3. Analysis and motion.
    let duration = total_n as f64 / sr as f64;
    let frames = (duration * FPS).round() as usize;
    let loud = analysis::frame_loudness_db(&signal, sr, FPS, frames);
    let strength = analysis::onset_strength(&loud);
    let noise_db = analysis::quantile(&loud, 0.1);
    let times: Vec<(f64, f64)> = placed
        .iter()
        .map(|(p, _)| {
            let s = p.start as f64 / sr as f64;
            (s, s + p.len as f64 / sr as f64)
        })
        .collect();
    let track = AudioTrack {
        loud_db: &loud,
        strength: &strength,
        noise_db,
    };
    let Motion {
        bvh,
        gestures,
        lower,
    } = make_motion(&ctx.skel, &times, &track, frames, opts, i)?;

    // 4. Files.
    let wav_path = ctx.audio_dir.join(format!("{name}.wav"));
    stylegestures::io::files::write_atomic(&wav_path, &encode_wav(&signal, sr)?)?;
    let bvh_path = ctx.bvh_dir.join(format!("{name}.bvh"));
    stylegestures::io::files::write_atomic(&bvh_path, bvh.to_bvh_string().as_bytes())?;

    let phrases = placed
        .iter()
        .zip(&times)
        .zip(gestures)
        .map(|((pa, &(s, e)), g): PhraseItem| {
            let p = &pa.0;
            PhraseJson {
                start_s: r4(s),
                end_s: r4(e),
                text: p.spec.text.clone(),
                voice: if ctx.use_espeak {
                    p.spec.voice()
                } else {
                    format!("procedural-{}", if p.spec.female { "f" } else { "m" })
                },
                female: p.spec.female,
                rate_wpm: p.spec.rate_wpm,
                pitch: p.spec.pitch,
                word_gap_10ms: p.spec.word_gap,
                level_dbfs: r4(p.spec.level_dbfs),
                hands: g.hands.name(),
                stroke_shape: g.shape.name(),
                ready_pose_deg: g.ready_pose_deg.map(r4),
                min_stroke_gap_s: r4(g.min_stroke_gap_s),
                speed: g.style.map(|st| r4(st.speed)),
                extent: g.style.map(|st| r4(st.extent)),
                strokes: g
                    .strokes
                    .iter()
                    .map(|s| StrokeJson {
                        onset_s: r4(s.onset_s),
                        amplitude: r4(s.amplitude),
                        loudness_dbfs: r4(s.loudness_dbfs),
                    })
                    .collect(),
            }
        })
        .collect();
    let entry = FileJson {
        audio: format!("audio/{name}.wav"),
        bvh: format!("bvh/{name}.bvh"),
        heldout: i >= ctx.heldout_from,
        name,
        duration_s: r4(duration),
        samples: total_n,
        frames,
        noise_floor: NoiseJson {
            level_dbfs: r4(noise.level_dbfs),
            hum_hz: noise.hum_hz,
            hum_rel_db: r4(noise.hum_rel_db),
            wander_hz: r4(noise.wander_hz),
            wander_db: r4(noise.wander_db),
        },
        phrases,
        lower_body: lower.as_ref().map(LowerBodyJson::new),
    };
    Ok((entry, duration))
}

/// The motion of one file and its ground truth.
struct Motion {
    bvh: Bvh,
    gestures: Vec<PhraseGesture>,
    /// With the full body only.
    lower: Option<lower_body::LowerBody>,
}

/// The motion of file `i`: the gestures (random stream 2), with the full body the lower body
/// (stream 4, a stream of its own so the upper-body data are unchanged), then the capture
/// noise (stream 3; the lower body comes first so the noise is on the legs too).
fn make_motion(
    skel: &Bvh,
    times: &[(f64, f64)],
    track: &AudioTrack,
    frames: usize,
    opts: &DemoOptions,
    i: usize,
) -> Result<Motion> {
    let mut gesture_rng = Pcg32::new(stream_seed(opts.seed, i, 2));
    let (mut bvh, gestures) = gesture::generate(
        skel,
        times,
        track,
        FPS,
        frames,
        opts.style_variation,
        &mut gesture_rng,
    )?;
    let lower = if opts.full_body {
        let mut lower_rng = Pcg32::new(stream_seed(opts.seed, i, 4));
        Some(lower_body::generate(&mut bvh, times, FPS, &mut lower_rng)?)
    } else {
        None
    };
    let mut capture_rng = Pcg32::new(stream_seed(opts.seed, i, 3));
    gesture::add_measurement_noise(&mut bvh, opts.pose_noise_deg, &mut capture_rng);
    Ok(Motion {
        bvh,
        gestures,
        lower,
    })
}

/// Writes the demo data set into `dir` (see the module docs). Shows a progress bar.
pub fn make_demo_data(dir: &Path, opts: &DemoOptions) -> Result<DemoReport> {
    if opts.files == 0 {
        bail!("make-demo-data: the number of files must be at least 1");
    }
    let secs = opts.seconds_per_file;
    if !secs.is_finite() || !(2.0..=3600.0).contains(&secs) {
        bail!("make-demo-data: seconds per file must be between 2 and 3600, got {secs}");
    }
    if !(8000..=192_000).contains(&opts.sample_rate) {
        bail!(
            "make-demo-data: sample rate must be between 8000 and 192000 Hz, got {}",
            opts.sample_rate
        );
    }
    if !(opts.pose_noise_deg.is_finite() && (0.0..=10.0).contains(&opts.pose_noise_deg)) {
        bail!(
            "make-demo-data: pose noise must be between 0 and 10 degrees, got {}",
            opts.pose_noise_deg
        );
    }
    let audio_dir = dir.join("audio");
    let bvh_dir = dir.join("bvh");
    for d in [dir, &audio_dir, &bvh_dir] {
        std::fs::create_dir_all(d).with_context(|| format!("{}: cannot create", d.display()))?;
    }
    let tmp = dir.join(format!(".demo-tmp-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).with_context(|| format!("{}: cannot create", tmp.display()))?;
    let result = make_in(dir, opts, &tmp, audio_dir, bvh_dir);
    let _ = std::fs::remove_dir_all(&tmp);
    result
}

fn make_in(
    dir: &Path,
    opts: &DemoOptions,
    tmp: &Path,
    audio_dir: PathBuf,
    bvh_dir: PathBuf,
) -> Result<DemoReport> {
    let skel = Bvh::parse(stylegestures::import::to_blob::GENEA_SKELETON_BVH)
        .context("bundled GENEA skeleton")?;

    // Speech engine.
    let version = if opts.force_procedural {
        None
    } else {
        speech::espeak_version()
    };
    let mut voices = Vec::new();
    if version.is_some() {
        voices = speech::probe_voices(tmp);
    }
    let use_espeak = version.is_some() && !voices.is_empty();
    if opts.force_procedural {
        eprintln!(
            "note: make-demo-data: procedural speech-like audio forced by option (not espeak-ng)"
        );
    } else if version.is_none() {
        eprintln!(
            "warning: make-demo-data: {} not found; falling back to PROCEDURAL speech-like audio, \
             which is not intelligible speech: a model trained on it will respond poorly to real \
             voices. Install espeak-ng (Debian: apt-get install espeak-ng) and run again.",
            speech::ESPEAK_BIN
        );
    } else if !use_espeak {
        eprintln!(
            "warning: make-demo-data: {} found but none of its English voices work; falling back \
             to PROCEDURAL speech-like audio",
            speech::ESPEAK_BIN
        );
    }
    if !use_espeak {
        voices = vec![
            ("procedural".into(), "m".into(), false),
            ("procedural".into(), "f".into(), true),
        ];
    }

    let heldout_n = heldout_count(opts.files);
    let ctx = Ctx {
        opts,
        skel,
        voices,
        use_espeak,
        tmp: tmp.to_path_buf(),
        audio_dir,
        bvh_dir,
        heldout_from: opts.files - heldout_n,
    };

    let pb = indicatif::ProgressBar::new(opts.files as u64);
    if let Ok(style) = indicatif::ProgressStyle::with_template(
        "make-demo-data {bar:40} {pos}/{len} files {elapsed}",
    ) {
        pb.set_style(style);
    }
    let workers = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
        .clamp(1, 8)
        .min(opts.files);
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<FileResult>>> =
        Mutex::new((0..opts.files).map(|_| None).collect());
    std::thread::scope(|s| {
        for _ in 0..workers {
            s.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::SeqCst);
                if i >= opts.files {
                    break;
                }
                let r = make_file(&ctx, i);
                let failed = r.is_err();
                if let Ok(mut v) = results.lock() {
                    if let Some(slot) = v.get_mut(i) {
                        *slot = Some(r);
                    }
                }
                pb.inc(1);
                if failed {
                    // Stop handing out work; others finish their current file.
                    next.store(opts.files, Ordering::SeqCst);
                }
            });
        }
    });
    pb.finish_and_clear();
    let results = results
        .into_inner()
        .map_err(|_| anyhow::anyhow!("make-demo-data: a worker panicked"))?;
    let mut entries = Vec::with_capacity(opts.files);
    let mut total = 0f64;
    for (i, r) in results.into_iter().enumerate() {
        match r {
            Some(Ok((e, d))) => {
                total += d;
                entries.push(e);
            }
            Some(Err(e)) => return Err(e.context(format!("generating {}", file_name(i)))),
            None => bail!("make-demo-data: {} was not generated", file_name(i)),
        }
    }

    let heldout: Vec<String> = (ctx.heldout_from..opts.files).map(file_name).collect();
    let mut held_txt = heldout.join("\n");
    held_txt.push('\n');
    stylegestures::io::files::write_atomic(&dir.join("heldout.txt"), held_txt.as_bytes())?;

    let espeak_version = if use_espeak { version } else { None };
    let manifest = ManifestJson {
        generator: "stylegestures make-demo-data",
        format_version: 1,
        seed: opts.seed,
        files: opts.files,
        seconds_per_file: opts.seconds_per_file as f64,
        sample_rate: opts.sample_rate,
        fps: FPS,
        speech_source: if use_espeak {
            "espeak-ng"
        } else {
            "procedural"
        },
        espeak_version: espeak_version.clone(),
        heldout: heldout.clone(),
        pause_range_s: [mix::PAUSE_MIN_S, mix::PAUSE_MAX_S],
        arm_pose_parameters: [
            "shoulder_flexion",
            "shoulder_abduction",
            "humeral_twist",
            "elbow_flexion",
            "wrist_flexion",
            "wrist_deviation",
        ],
        body: opts.full_body.then_some("full"),
        entries,
    };
    let json = serde_json::to_string_pretty(&manifest)?;
    stylegestures::io::files::write_atomic(&dir.join("manifest.json"), json.as_bytes())?;
    let readme = readme_text(
        opts,
        use_espeak,
        espeak_version.as_deref(),
        total,
        &heldout,
        ctx.voices.len(),
    );
    stylegestures::io::files::write_atomic(&dir.join("README.md"), readme.as_bytes())?;

    Ok(DemoReport {
        files: opts.files,
        total_seconds: total,
        used_espeak: use_espeak,
        espeak_version,
    })
}

/// The README's section on the lower body (`--body full`).
const LOWER_BODY_README: &str = "8. Lower body (`--body full`; after the gestures, before the capture noise; its own random\n   \
stream, the upper body is the same as without it). The speaker starts at the origin facing +Z.\n   \
The hips stand 1.5-2.5 cm below the neutral 95 cm (knees slightly bent) and shift sideways over\n   \
the feet by the mean of two sines (periods 3-10 s, peak 2-5 cm), dipping 0.2-0.5 cm at the\n   \
full shift; the hips' yaw sway is kept, their sideways sway replaced. Every 6-15 s (the first\n   \
2-9 s in), moved by up to 2.5 s to just before a phrase or just after one, a step of 0.8-1.2 s\n   \
moves the body 10-30 cm (50% sideways, 35% forward or back, 15% any way) and turns it by up to\n   \
+-20 deg: the leading foot swings in the first 45% (lifting 4-6 cm), the other in the last 45%,\n   \
the body eases along (half cosine). Beyond 40 cm from the origin steps head back, and the\n   \
heading stays within +-30 deg. Between swings a foot is planted (flat, toe on the floor); the\n   \
legs are solved by two-bone IK each frame (the hips come down further where a foot would\n   \
otherwise be out of reach), so planted feet do not slide apart from the capture noise.\n\
\n";

fn readme_text(
    opts: &DemoOptions,
    use_espeak: bool,
    version: Option<&str>,
    total: f64,
    heldout: &[String],
    voices: usize,
) -> String {
    let source = if use_espeak {
        format!(
            "espeak-ng {} ({voices} voice/variant combinations: English accents {} with variants {})",
            version.unwrap_or("(unknown version)"),
            speech::BASE_VOICES.join(", "),
            speech::VARIANTS
                .iter()
                .map(|(v, _)| *v)
                .collect::<Vec<_>>()
                .join(", ")
        )
    } else {
        "PROCEDURAL speech-like audio (espeak-ng was not used: it was missing or the procedural \
         source was forced). It is not intelligible speech; a model trained on it will respond \
         poorly to real voices."
            .to_string()
    };
    format!(
        "# Synthetic speech-and-gesture demo data\n\
\n\
Written by `stylegestures make-demo-data`. No licensed gesture data can be shipped, so this is a\n\
synthetic speaker whose generative process (below) is known exactly: a test bed for training and\n\
evaluation, not a substitute for motion capture.\n\
\n\
## Parameters\n\
\n\
- seed: {seed}\n\
- files: {files} x {secs} s ({total:.1} s in all), audio {sr} Hz 16-bit mono, motion 60 fps\n\
- speech source: {source}\n\
- held-out files ({nheld}): {held}\n\
\n\
## Layout\n\
\n\
- `audio/NAME.wav`: the speech with its noise floor.\n\
- `bvh/NAME.bvh`: the motion, on the GENEA-style upper-body skeleton (all 15 upper-body joints,\n\
  plus hips and legs {legs}), 60 fps, one frame per 1/60 s of audio.\n\
- `heldout.txt`: the files held out for evaluation (the last 12.5%, at least one).\n\
- `manifest.json`: the ground truth per file: phrase start/end times, text, voice, rate, pitch,\n\
  level, the hand(s), stroke shape, ready pose and the strokes (onset time, amplitude, loudness);\n\
  the noise floor's parameters{lower_manifest}.\n\
\n\
## Audio\n\
\n\
1. A lead-in of 0.3-1 s, then phrases separated by pauses until the file is full. Pauses are a\n\
   mixture: 55% short (log-uniform 0.2-0.8 s), 45% long (log-uniform 0.8-3 s). A phrase is one\n\
   sentence (70%) or two (30%) from a built-in list of {nsent} English sentences (statements,\n\
   questions, exclamations, numbers).\n\
2. Each phrase has its own random voice (English accent and variant), rate 120-200 wpm, pitch\n\
   30-70, extra word gap 0-30 ms (25% of phrases) and RMS level N(-22, 4) dBFS clipped to\n\
   -32..-14 (peak at most 0.95). espeak-ng output is trimmed of its silent ends and resampled to\n\
   {sr} Hz.\n\
3. A noise floor is mixed in everywhere: pink-ish noise at -62..-48 dBFS (per file), its level\n\
   wandering by 0.5-2.5 dB at 0.03-0.2 Hz, and in half the files a faint 50 or 60 Hz hum with\n\
   two harmonics 14-24 dB below the noise. Pauses are therefore never digital zeros.\n\
\n\
## Motion\n\
\n\
Offsets from the skeleton's neutral pose (arms down):\n\
\n\
1. Analysis of the mixed audio at 60 fps: loudness (RMS in a 40 ms window, dBFS) and onset\n\
   strength (rise of the smoothed loudness over 33 ms); onsets are local maxima above 3 dB whose\n\
   following 150 ms reach 12 dB above the noise level (10th percentile loudness).\n\
2. Per phrase, at random: the hand(s) (right 40%, left 25%, both 35%), the stroke shape (beat:\n\
   forearm and wrist flick up; sweep: upper arm swings outward with the palm turning out;\n\
   circle: the hand traces a loop; push: the arm thrusts forward as the elbow extends), a ready\n\
   pose in gesture space, the minimum time between strokes (0.3-0.6 s) and an amplitude scale\n\
   (0.8-1.2). The same audio could thus come with many motions (one-to-many).\n\
3. The active hand(s) rise to the ready pose from 0.2 s before the phrase, hold it until 0.2 s\n\
   after (through pauses under 0.5 s) and return to rest; critically damped smoothing (2 x 70 ms).\n\
   While active, the arm also follows the loudness L syllable by syllable: drive =\n\
   clamp((L - noise - 12 dB) / 25 dB, 0, 1), smoothed 2 x 50 ms, times (10, 6, 0, 18, 6, 0) deg\n\
   of (shoulder flexion, abduction, twist, elbow, wrist flexion, wrist deviation).\n\
4. A stroke at each chosen onset in the phrase: kernel (d/tau)^2 exp(2(1 - d/tau)) (tau 0.18-0.26 s\n\
   by shape) peaking 30 ms after the onset, amplitude clamp((L + 42)/30, 0.15, 1) x scale x\n\
   U(0.85, 1.15) where L is the peak loudness (dBFS) in the 150 ms after the onset. Each stroke\n\
   also nods the head slightly.\n\
5. Always: slow idle sway of hips, spine, neck and head (0.04-0.35 Hz, up to ~3 deg), breathing\n\
   in shoulders and chest, and a slight forward lean while speaking. In pauses this idle motion\n\
   is all that moves; the hands rest.\n\
{style}6. Arm angles are soft-limited to +-85 deg of neutral.\n\
7. Capture noise: white Gaussian noise of {noise} deg (standard deviation) on every rotation\n\
   channel of every frame, as a motion-capture solve has (the idle channels would otherwise be\n\
   exact sines, predictable to any precision).\n\
{lower}\
Same seed, same files, bit for bit (given the same espeak-ng version).\n",
        seed = opts.seed,
        files = opts.files,
        secs = opts.seconds_per_file,
        sr = opts.sample_rate,
        nheld = heldout.len(),
        held = heldout.join(", "),
        nsent = speech::SENTENCES.len(),
        noise = opts.pose_noise_deg,
        legs = if opts.full_body {
            "moving (see Lower body)"
        } else {
            "at rest"
        },
        lower_manifest = if opts.full_body {
            "; the lower body (`lower_body`: hip drop, weight shift, and the steps: start and end\n  \
             time, leading foot, displacement in cm in the world X/Z plane, turn, foot lift)"
        } else {
            ""
        },
        lower = if opts.full_body { LOWER_BODY_README } else { "\n" },
        style = if opts.style_variation {
            "5b. Style variation (`--style-variation`): each phrase also draws a gesture speed\n   \
             (log-uniform 0.5-2; stroke rise times and the minimum time between strokes are\n   \
             divided by it) and a spatial extent (0.5-1.6; the ready pose's and the strokes'\n   \
             shoulder flexion and abduction are multiplied by it, and the ready pose's\n   \
             abduction gets 25 deg per unit above 1 more, at least 0), both in `manifest.json`\n   \
             (`speed`, `extent`; the ready pose recorded is the scaled one).\n"
        } else {
            ""
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fake audio track and phrases of `frames` frames: loudness bursts in the phrases (so
    /// strokes happen), quiet between.
    fn track_data(frames: usize) -> (Vec<(f64, f64)>, Vec<f64>, Vec<f64>) {
        let phrases = vec![(0.7, 3.9), (4.6, 8.8), (10.2, 13.5), (15.0, 19.0)];
        let loud: Vec<f64> = (0..frames)
            .map(|f| {
                let t = f as f64 / FPS;
                let speaking = phrases.iter().any(|&(s, e)| t >= s && t < e);
                if speaking {
                    -30.0 + 8.0 * (2.0 * std::f64::consts::PI * 4.0 * t).sin()
                } else {
                    -60.0
                }
            })
            .collect();
        let strength = analysis::onset_strength(&loud);
        (phrases, loud, strength)
    }

    /// The GENEA skeleton, 20 s of frames and [`track_data`] for them.
    type Setup = (Bvh, usize, Vec<(f64, f64)>, Vec<f64>, Vec<f64>);

    fn setup() -> Setup {
        let skel = Bvh::parse(stylegestures::import::to_blob::GENEA_SKELETON_BVH).expect("skel");
        let frames = 20 * FPS as usize;
        let (phrases, loud, strength) = track_data(frames);
        (skel, frames, phrases, loud, strength)
    }

    fn audio_track<'a>(loud: &'a [f64], strength: &'a [f64]) -> AudioTrack<'a> {
        AudioTrack {
            loud_db: loud,
            strength,
            noise_db: -60.0,
        }
    }

    fn motion(opts: &DemoOptions, i: usize) -> Motion {
        let (skel, frames, phrases, loud, strength) = setup();
        let track = audio_track(&loud, &strength);
        make_motion(&skel, &phrases, &track, frames, opts, i).expect("motion")
    }

    #[test]
    fn upper_body_motion_is_the_old_pipeline_bit_for_bit() {
        // Without the full body, the motion is exactly what make_file made before the lower
        // body existed: the gestures from stream 2, then the capture noise from stream 3.
        let opts = DemoOptions {
            seed: 5,
            ..DemoOptions::default()
        };
        assert!(!opts.full_body, "upper body is the default");
        let m = motion(&opts, 1);
        assert!(m.lower.is_none());
        let (skel, frames, phrases, loud, strength) = setup();
        let track = audio_track(&loud, &strength);
        let mut g = Pcg32::new(stream_seed(5, 1, 2));
        let (mut old, gestures) =
            gesture::generate(&skel, &phrases, &track, FPS, frames, false, &mut g).expect("gen");
        let mut c = Pcg32::new(stream_seed(5, 1, 3));
        gesture::add_measurement_noise(&mut old, opts.pose_noise_deg, &mut c);
        assert_eq!(m.bvh.to_bvh_string(), old.to_bvh_string());
        assert_eq!(m.gestures, gestures);
    }

    #[test]
    fn full_body_changes_only_the_hips_and_legs() {
        let upper = DemoOptions {
            seed: 5,
            ..DemoOptions::default()
        };
        let full = DemoOptions {
            full_body: true,
            ..upper.clone()
        };
        let (a, b) = (motion(&upper, 0), motion(&full, 0));
        assert_eq!(a.gestures, b.gestures);
        let lower = b.lower.as_ref().expect("lower body plan");
        assert!(!lower.steps.is_empty(), "a step in 20 s");
        let moved = [
            "Hips",
            "RightUpLeg",
            "RightLeg",
            "RightFoot",
            "LeftUpLeg",
            "LeftLeg",
            "LeftFoot",
        ];
        for joint in &a.bvh.joints {
            let cols = joint.channel_start..joint.channel_start + joint.channels.len();
            let same = (0..a.bvh.frames())
                .all(|f| cols.clone().all(|c| a.bvh.frame(f)[c] == b.bvh.frame(f)[c]));
            let lower_joint = moved.contains(&joint.name.as_str());
            // The capture noise has the same draws either way, so the upper body is identical.
            assert_eq!(same, !lower_joint, "{}", joint.name);
        }
        // The manifest's lower-body entry lists the steps.
        let json = serde_json::to_value(LowerBodyJson::new(lower)).expect("json");
        assert_eq!(
            json["steps"].as_array().map(|s| s.len()),
            Some(lower.steps.len())
        );
    }

    #[test]
    fn upper_body_readme_is_unchanged_and_full_body_readme_says_how() {
        let upper = DemoOptions::default();
        let full = DemoOptions {
            full_body: true,
            ..DemoOptions::default()
        };
        let a = readme_text(&upper, false, None, 1.0, &[], 2);
        let b = readme_text(&full, false, None, 1.0, &[], 2);
        assert!(a.contains("plus hips and legs at rest), 60 fps"));
        assert!(a.contains("precision).\n\nSame seed"));
        assert!(!a.contains("Lower body"));
        assert!(b.contains("8. Lower body (`--body full`"));
        assert!(b.contains("`lower_body`"));
    }
}
