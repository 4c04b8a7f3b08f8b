//! The trainer can learn a speech-to-motion coupling at all (a regression test for the whole
//! path: features, pose/feature alignment, standardisation, the control window, mirroring,
//! gradients into the control weights, export and synthesis). On the same data: a zeroed
//! run may be resumed with its control fed only from `control_from_step`, at or before it.
//!
//! Data made here, 24 files x 30 s: the audio is three steady tones (300, 1500 and 5000 Hz,
//! one in each third of the 27 mel bands) over a faint noise floor, each tone's level drawn
//! afresh for every 50 ms frame (uniform in -40..-10 dBFS). The motion is an arms-only
//! skeleton whose six rotation channels follow the three band groups' mean log-mel 100 ms
//! ahead (10 deg per standard deviation; the left arm mirrors the right, so a mirrored copy is
//! the same motion), plus 0.25 deg of white noise. Because the levels are independent from
//! frame to frame, past poses say almost nothing about the next one; the audio says nearly
//! everything. A misaligned frame, a wrong standardisation, a control window that misses the
//! frame 100 ms ahead or a broken gradient would each make the audio useless.
//!
//! Two small models (K 2, H 32, 800 steps, noise of 0.25 sd on the speech inputs in
//! training) train on 23 of the files, one with the speech and one with the speech zeroed.
//! Asserted on the held-out file:
//! - clean held-out nll (every past pose visible): the speech model is ahead by at least one
//!   bit per driven channel, i.e. the speech at least halves each channel's conditional
//!   spread. The ideal margin is about 3 x log2(10 / 0.25) = 16 bits per frame (three
//!   independent drivers; each arm's partner channel is predictable from the other either
//!   way). Measured: -12.90 against -3.14 (margin 9.8; 2026-12-20; with training seed 4 and
//!   data seed 7 instead, -13.07 against -3.15);
//! - samples follow the audio: the six channels' mean correlation with their drivers is at
//!   least 0.8 of the ground truth's (sampled twice and at the mode). Measured: 0.93-0.94 of
//!   the truth's 1.00 (the highest tone's channels 0.83-0.84, the others 0.97-0.98).

use std::f64::consts::TAU;
use std::path::Path;
use stylegestures::audio::{log_mel, Audio};
use stylegestures::flow::export::Quant;
use stylegestures::motion::bvh::{Bvh, Channel};
use stylegestures_runtime::rng::Pcg32;
use stylegestures_train::dataset::DatasetConfig;
use stylegestures_train::train::TrainConfig;
use stylegestures_train::training::{export_run, heldout_nll, run_training, TrainOptions};

const FILES: usize = 24;
const SECONDS: f64 = 30.0;
const SAMPLE_RATE: u32 = 16_000;
/// Control frames per second (the recipe's) and motion frames per second (as captured).
const FPS: usize = 20;
const MOTION_FPS: usize = 60;
const TONES_HZ: [f64; 3] = [300.0, 1500.0, 5000.0];
const LEVEL_DB: std::ops::Range<f64> = -40.0..-10.0;
const NOISE_FLOOR_DB: f64 = -70.0;
/// The recipe's 27 mel bands in thirds; tone k lies in group k.
const GROUPS: [std::ops::Range<usize>; 3] = [0..9, 9..18, 18..27];
/// Motion frame t follows control frame t + AHEAD (100 ms ahead).
const AHEAD: usize = 2;
const SWING_DEG: f64 = 10.0;
const NOISE_DEG: f64 = 0.25;
/// At least one bit per driven channel (six channels).
const MIN_MARGIN_BITS: f64 = 6.0;
/// Noise on the speech inputs in training, in each channel's standard deviations: without it
/// the speech model fits its training files' audio (a copy of a training file scored -16.1
/// bits/frame) far better than new audio from the same generator (-5.9), with it the held-out
/// file scores -12.9 (24 files, 800 steps, 2026-12-20). See the config's `control_noise`.
const CONTROL_NOISE: f64 = 0.25;
/// The samples' correlation with the drivers, relative to the ground truth's.
const MIN_CORRELATION_FRACTION: f64 = 0.8;

const ARMS_ONLY: &str = "HIERARCHY
ROOT Hips
{
\tOFFSET 0.0 0.0 0.0
\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
\tJOINT RightArm
\t{
\t\tOFFSET -18.0 50.0 0.0
\t\tCHANNELS 3 Zrotation Xrotation Yrotation
\t\tEnd Site
\t\t{
\t\t\tOFFSET -30.0 0.0 0.0
\t\t}
\t}
\tJOINT LeftArm
\t{
\t\tOFFSET 18.0 50.0 0.0
\t\tCHANNELS 3 Zrotation Xrotation Yrotation
\t\tEnd Site
\t\t{
\t\t\tOFFSET 30.0 0.0 0.0
\t\t}
\t}
}
MOTION
Frames: 0
Frame Time: 0.0166667
";

/// The tones with a fresh level per control frame. Frame f's level holds over the 50 ms
/// centred on its STFT window (the window is centred on sample `f * hop`), with 5 ms ramps
/// so that the steps do not click across the spectrum.
fn tone_audio(rng: &mut Pcg32) -> Audio {
    let hop = (SAMPLE_RATE as usize) / FPS;
    let n = (SECONDS * SAMPLE_RATE as f64) as usize;
    let frames = n / hop + 2;
    let levels: Vec<[f64; 3]> = (0..frames)
        .map(|_| {
            core::array::from_fn(|_| {
                let db = LEVEL_DB.start + (LEVEL_DB.end - LEVEL_DB.start) * rng.uniform() as f64;
                10f64.powf(db / 20.0)
            })
        })
        .collect();
    let ramp = SAMPLE_RATE as f64 * 0.005;
    let floor = 10f64.powf(NOISE_FLOOR_DB / 20.0);
    let mut spare = None;
    let samples = (0..n)
        .map(|i| {
            // Position in frames, with frame f spanning [f - 0.5, f + 0.5) hops.
            let pos = i as f64 / hop as f64 + 0.5;
            let f = pos.floor() as usize;
            let into = (pos - f as f64) * hop as f64;
            // Raised-cosine blend from the previous frame's level over the first `ramp` samples.
            let w = if into < ramp {
                0.5 - 0.5 * (std::f64::consts::PI * into / ramp).cos()
            } else {
                1.0
            };
            let t = i as f64 / SAMPLE_RATE as f64;
            let tones: f64 = (0..3)
                .map(|k| {
                    let prev = levels[f.saturating_sub(1)][k];
                    let amp = prev + w * (levels[f][k] - prev);
                    amp * (TAU * TONES_HZ[k] * t).sin()
                })
                .sum();
            (tones + floor * rng.normal(&mut spare) as f64) as f32
        })
        .collect();
    Audio {
        sample_rate: SAMPLE_RATE,
        samples,
    }
}

/// Per control frame, the mean log-mel of each band group, as the trainer computes it.
fn group_means(audio: &Audio) -> Vec<[f64; 3]> {
    let cfg = DatasetConfig::default().mel_config().unwrap();
    let mel = log_mel(audio, &cfg).unwrap();
    mel.chunks_exact(cfg.n_mels)
        .map(|f| {
            GROUPS
                .clone()
                .map(|g| f[g.clone()].iter().map(|&v| v as f64).sum::<f64>() / g.len() as f64)
        })
        .collect()
}

/// The six driven channels' columns in the arms-only skeleton, with each one's driver (band
/// group) and sign: the left arm mirrors the right (X kept, Y and Z negated).
fn driven_columns(bvh: &Bvh) -> [(usize, usize, f64); 6] {
    use Channel::{Xrotation, Yrotation, Zrotation};
    let col = |joint: &str, c: Channel| {
        let j = bvh.joint_index(joint).unwrap();
        bvh.joints[j].channel_index(c).unwrap()
    };
    [
        (col("RightArm", Zrotation), 0, 1.0),
        (col("LeftArm", Zrotation), 0, -1.0),
        (col("RightArm", Yrotation), 1, 1.0),
        (col("LeftArm", Yrotation), 1, -1.0),
        (col("RightArm", Xrotation), 2, 1.0),
        (col("LeftArm", Xrotation), 2, 1.0),
    ]
}

/// The drivers of every file, standardised over all files: `drivers[file][frame][group]`.
fn standardise(per_file: &[Vec<[f64; 3]>]) -> Vec<Vec<[f64; 3]>> {
    let all: Vec<[f64; 3]> = per_file.iter().flatten().copied().collect();
    let n = all.len() as f64;
    let mean: [f64; 3] = core::array::from_fn(|k| all.iter().map(|v| v[k]).sum::<f64>() / n);
    let sd: [f64; 3] = core::array::from_fn(|k| {
        (all.iter().map(|v| (v[k] - mean[k]).powi(2)).sum::<f64>() / n).sqrt()
    });
    per_file
        .iter()
        .map(|g| {
            g.iter()
                .map(|v| core::array::from_fn(|k| (v[k] - mean[k]) / sd[k]))
                .collect()
        })
        .collect()
}

/// Writes `DIR/audio/*.wav`, `DIR/bvh/*.bvh` and `DIR/heldout.txt` (the last file); returns
/// the held-out file's name and its standardised drivers per control frame.
fn make_data(dir: &Path) -> (String, Vec<[f64; 3]>) {
    std::fs::create_dir_all(dir.join("audio")).unwrap();
    std::fs::create_dir_all(dir.join("bvh")).unwrap();
    let mut rng = Pcg32::new(501);
    let names: Vec<String> = (0..FILES).map(|i| format!("tones_{i:02}")).collect();
    let audio: Vec<Audio> = names.iter().map(|_| tone_audio(&mut rng)).collect();
    let drivers = standardise(&audio.iter().map(group_means).collect::<Vec<_>>());
    let template = Bvh::parse(ARMS_ONLY).unwrap();
    let columns = driven_columns(&template);
    let mut spare = None;
    for ((name, a), d) in names.iter().zip(&audio).zip(&drivers) {
        stylegestures::audio::write_wav_i16(&dir.join("audio").join(format!("{name}.wav")), a)
            .unwrap();
        let frames = (SECONDS * MOTION_FPS as f64) as usize;
        let mut bvh = template.clone();
        bvh.motion.clear();
        for f in 0..frames {
            let i = (f * FPS / MOTION_FPS + AHEAD).min(d.len() - 1);
            let mut row = vec![0.0; template.num_channels];
            row[1] = 95.0;
            for &(c, group, sign) in &columns {
                row[c] = sign * SWING_DEG * d[i][group] + NOISE_DEG * rng.normal(&mut spare) as f64;
            }
            bvh.motion.extend_from_slice(&row);
        }
        bvh.write_file(dir.join("bvh").join(format!("{name}.bvh")))
            .unwrap();
    }
    let held = names.last().unwrap().clone();
    std::fs::write(dir.join("heldout.txt"), format!("{held}\n")).unwrap();
    (held, drivers.last().unwrap().clone())
}

fn correlation(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let (ma, mb) = (
        a.iter().sum::<f64>() / n as f64,
        b.iter().sum::<f64>() / n as f64,
    );
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma).powi(2);
        sbb += (y - mb).powi(2);
    }
    sab / (saa * sbb).sqrt().max(1e-12)
}

/// Per driven channel, the signed correlation of the channel in `bvh` (frame i at time
/// i / fps) with its driver 100 ms ahead.
fn correlations(bvh: &Bvh, drivers: &[[f64; 3]]) -> Vec<f64> {
    let per_control_frame = (bvh.fps() / FPS as f64).round() as usize;
    let frames: Vec<usize> = (0..bvh.frames()).step_by(per_control_frame).collect();
    driven_columns(bvh)
        .iter()
        .map(|&(c, group, sign)| {
            let channel: Vec<f64> = frames.iter().map(|&f| sign * bvh.frame(f)[c]).collect();
            let driver: Vec<f64> = frames
                .iter()
                .map(|&f| {
                    let i = f / per_control_frame + AHEAD;
                    drivers[i.min(drivers.len() - 1)][group]
                })
                .collect();
            correlation(&channel, &driver)
        })
        .collect()
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

#[test]
fn trainer_learns_a_strong_audio_coupling() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    let (held, drivers) = make_data(&data);

    let cfg = TrainConfig {
        k: 2,
        batch_size: 20,
        hidden: 32,
        steps: 800,
        lr: 3e-3,
        warmup: 100,
        log_every: 50,
        val_every: 0,
        checkpoint_every: 0,
        sample_every: 0,
        progress: false,
        seed: 3,
        allow_missing_joints: true,
        lookahead: 5,
        control_noise: CONTROL_NOISE,
        ..TrainConfig::default()
    };
    let speech_run = tmp.path().join("speech");
    let zero_run = tmp.path().join("zero");
    run_training(&data, &speech_run, &cfg, &TrainOptions::default()).unwrap();
    let zeroed = TrainOptions {
        zero_control: true,
        ..TrainOptions::default()
    };
    run_training(&data, &zero_run, &cfg, &zeroed).unwrap();

    // Clean held-out nll: every past pose visible.
    let speech = heldout_nll(&speech_run, &data, Some(0.0), 0).unwrap().nll;
    let zero = heldout_nll(&zero_run, &data, Some(0.0), 0).unwrap().nll;
    eprintln!(
        "clean held-out nll: speech {speech:.2}, zeroed {zero:.2} bits/frame (margin {:.2})",
        zero - speech
    );
    assert!(
        zero - speech >= MIN_MARGIN_BITS,
        "the speech model is not clearly ahead of its zeroed twin: {speech:.2} against {zero:.2} bits/frame"
    );

    // Samples on the held-out file follow its drivers.
    let wav = data.join("audio").join(format!("{held}.wav"));
    let truth = Bvh::from_file(data.join("bvh").join(format!("{held}.bvh"))).unwrap();
    let truth_corr = mean(&correlations(&truth, &drivers));
    let blob = export_run(&speech_run, Quant::F32, 1.0).unwrap();
    let model = stylegestures::flow::synthesis::model(&blob).unwrap();
    for (seed, temperature) in [(0, 1.0), (1, 1.0), (0, 0.0)] {
        let poses =
            stylegestures::flow::synthesis::synth_wav(&model, &wav, seed, temperature).unwrap();
        let text = stylegestures::flow::to_bvh::poses_to_bvh(&model, &poses).unwrap();
        let per_channel = correlations(&Bvh::parse(&text).unwrap(), &drivers);
        let corr = mean(&per_channel);
        eprintln!(
            "seed {seed}, temperature {temperature}: mean correlation {corr:.3} (ground truth {truth_corr:.3}; per channel {per_channel:.3?})"
        );
        assert!(
            corr >= MIN_CORRELATION_FRACTION * truth_corr,
            "samples do not follow the audio: correlation {corr:.3}, ground truth {truth_corr:.3}"
        );
    }
}

#[test]
fn a_zeroed_run_is_fed_only_from_its_switch() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    make_data(&data);
    let cfg = TrainConfig {
        k: 2,
        batch_size: 4,
        hidden: 8,
        steps: 6,
        log_every: 1,
        val_every: 0,
        checkpoint_every: 3,
        sample_every: 0,
        progress: false,
        allow_missing_joints: true,
        lookahead: 5,
        ..TrainConfig::default()
    };
    let twin = tmp.path().join("twin");
    let zeroed = TrainOptions {
        zero_control: true,
        ..TrainOptions::default()
    };
    run_training(&data, &twin, &cfg, &zeroed).unwrap();
    let resume = TrainOptions {
        resume: true,
        ..TrainOptions::default()
    };
    // Fed without `control_from_step`: refused.
    let e = run_training(&data, &twin, &cfg, &resume).unwrap_err();
    assert!(
        format!("{e:#}").contains("started with --zero-control"),
        "{e:#}"
    );
    // Fed from step 3, but the twin's checkpoint is at step 6: refused.
    let fed = TrainConfig {
        control_from_step: 3,
        ..cfg.clone()
    };
    let e = run_training(&data, &twin, &fed, &resume).unwrap_err();
    assert!(
        format!("{e:#}").contains("at step 6 cannot be fed from step 3"),
        "{e:#}"
    );
    // Its step-3 checkpoint: fed from there on, and the run is then an ordinary fed run.
    std::fs::copy(
        twin.join("checkpoints/step_0000003.sgtrain"),
        twin.join("checkpoint.sgtrain"),
    )
    .unwrap();
    let s = run_training(&data, &twin, &fed, &resume).unwrap();
    assert_eq!((s.start_step, s.final_step), (3, 6));
    let log = std::fs::read_to_string(twin.join("log.jsonl")).unwrap();
    assert!(log.contains(r#""event":"control_on""#), "{log}");
    let run_data = std::fs::read_to_string(twin.join("data.json")).unwrap();
    assert!(run_data.contains(r#""zero_control": false"#), "{run_data}");
}
