//! The bundled default model responds to speech: given real speech with pauses of a few
//! seconds, its arms move clearly more during speech than in the pauses, both at the flow's
//! mode (temperature 0) and when sampling at its default temperature (see docs/training.md,
//! "The bundled model").

use std::path::Path;
use stylegestures::audio::{read_wav, Audio};
use stylegestures::flow::synthesis::{model, synth_audio, DEFAULT_MODEL};
use stylegestures_runtime::rng::Pcg32;

/// `[pause, speech, pause, speech, pause]` with a low noise floor; returns the audio and a
/// per-20-fps-frame label: Some(true) speech, Some(false) pause, None near a boundary.
fn speech_with_pauses() -> (Audio, Vec<Option<bool>>) {
    let speech =
        read_wav(&Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/speech.wav")).unwrap();
    let rate = speech.sample_rate as usize;
    let pause = 4 * rate;
    let mut rng = Pcg32::new(2);
    let mut spare = None;
    let mut samples = Vec::new();
    let mut labels = Vec::new();
    for part in 0..5 {
        let is_speech = part % 2 == 1;
        let n = if is_speech {
            speech.samples.len()
        } else {
            pause
        };
        for i in 0..n {
            let noise = 0.002 * rng.normal(&mut spare);
            samples.push(if is_speech {
                speech.samples[i] + noise
            } else {
                noise
            });
        }
        let frames = n / (rate / 20);
        for f in 0..frames {
            // Leave out the second before and after each boundary: the model looks up to 1 s
            // ahead (0.25 s for the bundled one), and gestures take a moment to start and end.
            let near = f < 20 || f + 20 >= frames;
            labels.push(if near { None } else { Some(is_speech) });
        }
    }
    (
        Audio {
            sample_rate: speech.sample_rate,
            samples,
        },
        labels,
    )
}

/// Mean arm displacement over `lag` frames during speech, divided by the same in the pauses.
fn speech_pause_ratio(
    f: &[f32],
    d: usize,
    arm: &[usize],
    labels: &[Option<bool>],
    lag: usize,
) -> f64 {
    let frames = (f.len() / d).min(labels.len());
    let (mut speech, mut pause) = ((0.0, 0), (0.0, 0));
    for t in lag..frames {
        let motion: f32 = arm
            .iter()
            .map(|&j| (f[t * d + j] - f[(t - lag) * d + j]).abs())
            .sum();
        match labels[t] {
            Some(true) => speech = (speech.0 + motion as f64, speech.1 + 1),
            Some(false) => pause = (pause.0 + motion as f64, pause.1 + 1),
            None => {}
        }
    }
    (speech.0 / speech.1 as f64) / (pause.0 / pause.1 as f64)
}

#[test]
fn arms_move_more_in_speech_than_in_pauses() {
    let m = model(DEFAULT_MODEL).unwrap();
    let names: Vec<&str> = m.blob().features.pose_names.split('\n').collect();
    let arm: Vec<usize> = (0..names.len())
        .filter(|&i| {
            ["Arm", "ForeArm", "Hand"]
                .iter()
                .any(|j| names[i].contains(j))
        })
        .collect();
    assert!(
        arm.len() >= 12,
        "the model names its arm features: {names:?}"
    );
    let (audio, labels) = speech_with_pauses();
    let d = m.sizes().pose;
    // The mode (temperature 0), frame to frame.
    let mode = synth_audio(&m, &audio, 0, 0.0).unwrap();
    let mode_ratio = speech_pause_ratio(&mode.features, d, &arm, &labels, 1);
    // Samples at the model's default temperature, three seeds: displacement over 0.25 s,
    // because the sampled frame-to-frame jitter (the data's capture noise, which the model
    // learnt) is the same in speech and in pauses.
    let sampled: Vec<f64> = (0..3)
        .map(|seed| {
            let p = synth_audio(&m, &audio, seed, m.default_temperature()).unwrap();
            speech_pause_ratio(&p.features, d, &arm, &labels, 5)
        })
        .collect();
    let sampled_mean = sampled.iter().sum::<f64>() / sampled.len() as f64;
    eprintln!(
        "arm motion speech / pause: mode {mode_ratio:.2}; sampled (0.25 s) {sampled:.2?}, \
         mean {sampled_mean:.2}"
    );
    assert!(
        mode_ratio > 3.0,
        "at the mode, arms should move clearly more during speech (ratio {mode_ratio:.2})"
    );
    // The speech-driven model issue's bounds for real speech never heard in training: a
    // mean of at least 2.5 over 3 seeds, no seed below 1.5.
    let lowest = sampled.iter().copied().fold(f64::INFINITY, f64::min);
    assert!(
        sampled_mean >= 2.5 && lowest >= 1.5,
        "sampled motion should move the arms clearly more during speech (ratios {sampled:.2?})"
    );
}

/// The model starts from its data's rest pose and, after its recurrent warm-up, moves on from
/// it no more abruptly than it moves later in the same pause: from the mean pose and zero
/// states, the first sampled frames moved by a gesture's worth (about 30 deg summed over the
/// arm channels, against 3-5 deg a frame later in the pause).
#[test]
fn synthesis_starts_at_rest_without_a_jump() {
    let m = model(DEFAULT_MODEL).unwrap();
    assert!(
        m.blob().start_pose.is_some(),
        "the bundled model records a start pose"
    );
    let names: Vec<&str> = m.blob().features.pose_names.split('\n').collect();
    let arm: Vec<usize> = (0..names.len())
        .filter(|&i| ["Arm", "Hand"].iter().any(|j| names[i].contains(j)))
        .collect();
    let (audio, _) = speech_with_pauses();
    let d = m.sizes().pose;
    let seqlen = m.sizes().seqlen;
    let step = |f: &[f32], t: usize| -> f32 {
        arm.iter()
            .map(|&j| (f[(t + 1) * d + j] - f[t * d + j]).abs())
            .sum()
    };
    for seed in 0..3 {
        let p = synth_audio(&m, &audio, seed, m.default_temperature()).unwrap();
        // The first 4 s are a pause: the first generated frames against frames 1-3.5 s.
        let first: f32 = (seqlen - 1..seqlen + 4)
            .map(|t| step(&p.features, t))
            .sum::<f32>()
            / 5.0;
        let later: f32 = (20..70).map(|t| step(&p.features, t)).sum::<f32>() / 50.0;
        eprintln!("seed {seed}: first frames {first:.4} rad/frame, later in the pause {later:.4}");
        assert!(
            first < 2.0 * later,
            "seed {seed}: the first frames move {first:.4} a frame, the rest of the pause {later:.4}"
        );
    }
}
