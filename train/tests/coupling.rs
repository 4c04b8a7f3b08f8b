//! The trainer can learn a speech-to-motion coupling at all (a regression test for the whole
//! path: features, pose/feature alignment, standardisation, the control window, mirroring,
//! gradients into the control weights, export and synthesis).
//!
//! Data: `make-demo-data` audio (8 files x 30 s, seed 501) with every BVH replaced by a still
//! pose plus 0.25 deg of white noise, except that RightArm's Z rotation is the rest value plus
//! 40 deg x the loudness envelope 100 ms ahead (0 below -50 dBFS, 1 above -20 dBFS, a 100 ms
//! moving mean). Nothing in the past poses predicts it; all of it is in the audio.
//!
//! A small model (K 2, H 32) trained briefly with the speech must make samples that follow
//! the audio. Mirroring makes the side ambiguous (a mirrored copy raises the LEFT arm), so
//! either arm counts. If this fails, something between the audio and the weights is broken.
//!
//! The clean held-out nll of the same model trained with the speech zeroed is printed beside
//! the speech model's, not asserted: it turned out chaotic here (2026-12-20). This run, with
//! the same seed and data, gave speech 117.08 against zeroed 125.47 bits/frame before a
//! change of the last bits of the LSTM's tanh (590cb04) and 123.66 against 125.97 after it
//! (bitwise the same with gemm's AVX-512 kernels on or off); other seeds and recipes gave
//! margins from -19 to +15 bits: 800 steps overfit the 7 training files (both nlls rise, the
//! speech model's more), 24 files bring both near the still channels' noise. The 44 still
//! channels' white noise is most of either nll, and the speech model pays several bits for
//! fitting it with its extra inputs, about what the one driven channel gains with its past
//! visible. The samples' |correlation| with the loudness was 0.92-0.99 in every one of those
//! runs where it was measured, so that is what is asserted.

use std::path::Path;
use stylegestures::audio::Audio;
use stylegestures::flow::export::Quant;
use stylegestures::motion::bvh::Bvh;
use stylegestures_runtime::rng::Pcg32;
use stylegestures_train::demo::analysis::frame_loudness_db;
use stylegestures_train::demo::{make_demo_data, DemoOptions};
use stylegestures_train::train::TrainConfig;
use stylegestures_train::training::{export_run, heldout_nll, run_training, TrainOptions};

const MOTION_FPS: f64 = 60.0;
const ARM_SWING_DEG: f64 = 40.0;
const NOISE_DEG: f64 = 0.25;
/// The samples' correlation with the loudness envelope, relative to the ground truth's.
const MIN_CORRELATION_FRACTION: f64 = 0.8;

/// The envelope the arm follows at each of `frames` motion frames: the loudness (the demo
/// speaker's: dBFS in a 40 ms window) mapped to [0, 1], averaged over 100 ms, taken 100 ms
/// ahead.
fn envelope(audio: &Audio, frames: usize) -> Vec<f64> {
    let loud_db = frame_loudness_db(&audio.samples, audio.sample_rate, MOTION_FPS, frames);
    let unit: Vec<f64> = loud_db
        .iter()
        .map(|&l| ((l + 50.0) / 30.0).clamp(0.0, 1.0))
        .collect();
    let width = (0.1 * MOTION_FPS) as usize;
    let ahead = (0.1 * MOTION_FPS) as usize;
    (0..unit.len())
        .map(|f| {
            let a = (f + ahead).min(unit.len() - 1);
            let b = (a + width).min(unit.len());
            unit[a..b].iter().sum::<f64>() / (b - a).max(1) as f64
        })
        .collect()
}

fn correlation(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len()) as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma).powi(2);
        sbb += (y - mb).powi(2);
    }
    sab / (saa * sbb).sqrt().max(1e-12)
}

/// The Z rotation of `joint` in every frame of `bvh`.
fn z_rotation(bvh: &Bvh, joint: &str) -> Vec<f64> {
    let j = bvh.joint_index(joint).expect(joint);
    let col = bvh.joints[j]
        .channel_index(stylegestures::motion::bvh::Channel::Zrotation)
        .expect("Zrotation");
    (0..bvh.frames()).map(|f| bvh.frame(f)[col]).collect()
}

/// Rewrites every demo BVH as the still pose, the noise and the loudness-driven arm.
fn make_oracle_motion(dir: &Path) {
    let mut rng = Pcg32::new(9);
    let mut spare = None;
    for entry in std::fs::read_dir(dir.join("audio")).unwrap() {
        let wav = entry.unwrap().path();
        let name = wav.file_stem().unwrap().to_str().unwrap().to_string();
        let bvh_path = dir.join("bvh").join(format!("{name}.bvh"));
        let mut bvh = Bvh::from_file(&bvh_path).unwrap();
        let audio = stylegestures::audio::read_wav(&wav).unwrap();
        let env = envelope(&audio, bvh.frames());
        let still = bvh.frame(0).to_vec();
        let rot_cols: Vec<usize> = bvh
            .joints
            .iter()
            .filter_map(|j| j.rotation_columns())
            .flatten()
            .collect();
        let arm = bvh.joint_index("RightArm").unwrap();
        let arm_z = bvh.joints[arm]
            .channel_index(stylegestures::motion::bvh::Channel::Zrotation)
            .unwrap();
        for (f, e) in env.iter().enumerate() {
            let row = bvh.frame_mut(f);
            row.copy_from_slice(&still);
            for &c in &rot_cols {
                row[c] += NOISE_DEG * rng.normal(&mut spare) as f64;
            }
            row[arm_z] += ARM_SWING_DEG * e;
        }
        bvh.write_file(&bvh_path).unwrap();
    }
}

#[test]
fn trainer_learns_a_strong_audio_coupling() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    let opts = DemoOptions {
        files: 8,
        seconds_per_file: 30.0,
        seed: 501,
        ..DemoOptions::default()
    };
    make_demo_data(&data, &opts).unwrap();
    make_oracle_motion(&data);

    let cfg = TrainConfig {
        k: 2,
        hidden: 32,
        batch_size: 20,
        steps: 400,
        warmup: 100,
        log_every: 50,
        val_every: 0,
        checkpoint_every: 0,
        sample_every: 0,
        progress: false,
        seed: 3,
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
    // Printed, not asserted (see the module doc).
    eprintln!("clean held-out nll: speech {speech:.2}, zeroed {zero:.2} bits/frame");

    // Samples on a held-out file follow its loudness envelope (either arm).
    let held = std::fs::read_to_string(data.join("heldout.txt")).unwrap();
    let name = held.split_whitespace().next().unwrap();
    let wav = data.join("audio").join(format!("{name}.wav"));
    let truth = Bvh::from_file(data.join("bvh").join(format!("{name}.bvh"))).unwrap();
    let audio = stylegestures::audio::read_wav(&wav).unwrap();
    let env60 = envelope(&audio, truth.frames());
    let truth_corr = correlation(&z_rotation(&truth, "RightArm"), &env60);
    let blob = export_run(&speech_run, Quant::F32, 1.0).unwrap();
    let model = stylegestures::flow::synthesis::model(&blob).unwrap();
    for (seed, temperature) in [(0, 1.0), (1, 1.0), (0, 0.0)] {
        let poses =
            stylegestures::flow::synthesis::synth_wav(&model, &wav, seed, temperature).unwrap();
        let text = stylegestures::flow::to_bvh::poses_to_bvh(&model, &poses).unwrap();
        let out = Bvh::parse(&text).unwrap();
        // Output frame i is at i / fps of the model; compare with the envelope there.
        let step = MOTION_FPS / out.fps();
        let env: Vec<f64> = (0..out.frames())
            .map(|i| env60[((i as f64 * step).round() as usize).min(env60.len() - 1)])
            .collect();
        let corr = ["RightArm", "LeftArm"]
            .map(|j| correlation(&z_rotation(&out, j), &env).abs())
            .into_iter()
            .fold(0.0, f64::max);
        eprintln!(
            "seed {seed}, temperature {temperature}: |correlation| {corr:.3} (ground truth {truth_corr:.3})"
        );
        assert!(
            corr >= MIN_CORRELATION_FRACTION * truth_corr,
            "samples do not follow the audio: |correlation| {corr:.3}, ground truth {truth_corr:.3}"
        );
    }
}
