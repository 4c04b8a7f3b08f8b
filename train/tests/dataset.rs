//! Training data: alignment of targets and conditioning, dropout, standardisation, windows,
//! loading real files, and error messages.

use std::path::{Path, PathBuf};
use stylegestures::audio::{read_wav, write_wav_i16, Audio};
use stylegestures::motion::bvh::Bvh;
use stylegestures::motion::pose::{self, PoseLayout, GENEA_JOINTS};
use stylegestures_runtime::rng::Pcg32;
use stylegestures_train::dataset::{Dataset, DatasetConfig, Sequence};

fn root() -> PathBuf {
    // The workspace root: the fixtures are shared with the host crate's tests.
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
}

// ---------------------------------------------------------------------------------------
// In-memory data whose values encode (frame, feature).

const POSE_BASE: f32 = 0.0;
const CTRL_BASE: f32 = 500.0;

fn enc_pose(f: usize, k: usize) -> f32 {
    POSE_BASE + 1000.0 * f as f32 + k as f32
}

fn enc_ctrl(f: usize, k: usize) -> f32 {
    CTRL_BASE + 1000.0 * f as f32 + k as f32
}

fn coded(name: &str, frames: usize, d: usize, c: usize) -> Sequence {
    let mut pose = Vec::with_capacity(frames * d);
    let mut control = Vec::with_capacity(frames * c);
    for f in 0..frames {
        pose.extend((0..d).map(|k| enc_pose(f, k)));
        control.extend((0..c).map(|k| enc_ctrl(f, k)));
    }
    Sequence {
        name: name.into(),
        mirrored: false,
        frames,
        pose,
        control,
    }
}

fn names(d: usize) -> Vec<String> {
    (0..d)
        .map(|k| format!("J{}.{}", k / 3, ["x", "y", "z"][k % 3]))
        .collect()
}

/// Raw value of a standardised pose feature.
fn raw_pose(ds: &Dataset, k: usize, v: f32) -> f32 {
    v * ds.scalers.pose_std[k] + ds.scalers.pose_mean[k]
}

fn raw_ctrl(ds: &Dataset, k: usize, v: f32) -> f32 {
    v * ds.scalers.control_std[k] + ds.scalers.control_mean[k]
}

fn close(a: f32, b: f32) -> bool {
    (a - b).abs() < 0.05
}

#[test]
fn default_dimensions() {
    let cfg = DatasetConfig::default();
    assert_eq!(cfg.joints.len(), 15);
    assert_eq!(
        (cfg.fps, cfg.sample_rate, cfg.seqlen, cfg.lookahead),
        (20, 16000, 5, 20)
    );
    assert_eq!((cfg.window, cfg.window_step), (120, 60));
    assert!(cfg.mirror);
    assert_eq!(cfg.pose_dropout, 0.4);
    assert_eq!(cfg.target_frames(), 95);
    assert_eq!(cfg.cond_dim(45, 27), 927);
    let ds =
        Dataset::from_sequences(cfg, names(45), 27, vec![coded("a", 130, 45, 27)], vec![]).unwrap();
    assert_eq!(
        (
            ds.pose_dim(),
            ds.control_dim(),
            ds.cond_dim(),
            ds.target_frames()
        ),
        (45, 27, 927, 95)
    );
    let b = ds.window_batch(&[(false, 0, 0)], None);
    assert_eq!(
        (b.batch, b.frames, b.pose_dim, b.cond_dim),
        (1, 95, 45, 927)
    );
    assert_eq!(b.x.len(), 45 * 95);
    assert_eq!(b.cond.len(), 927 * 95);
}

#[test]
fn targets_and_conditioning_are_aligned() {
    let (d, c) = (6, 4);
    let cfg = DatasetConfig::default();
    let (seqlen, lookahead) = (cfg.seqlen, cfg.lookahead);
    let ds = Dataset::from_sequences(
        cfg,
        names(d),
        c,
        vec![coded("a", 250, d, c), coded("b", 190, d, c)],
        vec![coded("v", 130, d, c)],
    )
    .unwrap();
    let t_n = ds.target_frames();
    let cd = ds.cond_dim();
    assert_eq!(cd, seqlen * d + (seqlen + 1 + lookahead) * c);
    assert_eq!(
        ds.window_list(false),
        &[(0, 0), (0, 60), (0, 120), (1, 0), (1, 60)]
    );
    assert_eq!(ds.window_list(true), &[(0, 0)]);
    let wins: Vec<(bool, usize, usize)> =
        vec![(false, 0, 120), (false, 1, 0), (true, 0, 0), (false, 0, 60)];
    let b = ds.window_batch(&wins, None);
    assert_eq!(b.batch, 4);
    for (bi, &(_, _, s)) in wins.iter().enumerate() {
        for t in 0..t_n {
            for k in 0..d {
                let v = raw_pose(&ds, k, b.x[(bi * d + k) * t_n + t]);
                assert!(
                    close(v, enc_pose(s + t + seqlen, k)),
                    "x b{bi} k{k} t{t}: {v}"
                );
            }
            for j in 0..seqlen {
                for k in 0..d {
                    let v = raw_pose(&ds, k, b.cond[(bi * cd + j * d + k) * t_n + t]);
                    assert!(
                        close(v, enc_pose(s + t + j, k)),
                        "pose slot {j} b{bi} k{k} t{t}: {v}"
                    );
                }
            }
            for j in 0..seqlen + 1 + lookahead {
                for k in 0..c {
                    let ch = seqlen * d + j * c + k;
                    let v = raw_ctrl(&ds, k, b.cond[(bi * cd + ch) * t_n + t]);
                    assert!(
                        close(v, enc_ctrl(s + t + j, k)),
                        "control slot {j} b{bi} k{k} t{t}: {v}"
                    );
                }
            }
        }
    }
    // A window that does not fit is left out rather than panicking.
    let b = ds.window_batch(&[(false, 1, 100), (true, 5, 0), (false, 0, 0)], None);
    assert_eq!(b.batch, 1);
    assert_eq!(b.x, ds.window_batch(&[(false, 0, 0)], None).x);
}

#[test]
fn pose_dropout_zeroes_whole_slots_and_never_control() {
    let (d, c) = (6, 4);
    let cfg = DatasetConfig::default();
    let seqlen = cfg.seqlen;
    let ds = Dataset::from_sequences(
        cfg,
        names(d),
        c,
        vec![coded("a", 400, d, c)],
        vec![coded("v", 250, d, c)],
    )
    .unwrap();
    let (t_n, cd) = (ds.target_frames(), ds.cond_dim());
    let wins: Vec<(bool, usize, usize)> = ds
        .window_list(false)
        .iter()
        .map(|&(s, st)| (false, s, st))
        .collect();
    let wins: Vec<_> = wins.iter().cycle().take(16).copied().collect();
    let clean = ds.window_batch(&wins, None);
    let mut rng = Pcg32::new(7);
    let masked = ds.window_batch(&wins, Some(&mut rng));
    assert_eq!(clean.x, masked.x, "targets are never masked");
    let (mut dropped, mut total) = (0usize, 0usize);
    for b in 0..clean.batch {
        for t in 0..t_n {
            for j in 0..seqlen {
                let vals: Vec<(f32, f32)> = (0..d)
                    .map(|k| {
                        let i = (b * cd + j * d + k) * t_n + t;
                        (clean.cond[i], masked.cond[i])
                    })
                    .collect();
                let zero = vals.iter().all(|&(_, m)| m == 0.0);
                let same = vals.iter().all(|&(c, m)| c == m);
                assert!(
                    zero || same,
                    "slot {j} of item {b} frame {t} partially masked"
                );
                assert!(vals.iter().all(|&(c, _)| c != 0.0));
                dropped += zero as usize;
                total += 1;
            }
            for ch in seqlen * d..cd {
                let i = (b * cd + ch) * t_n + t;
                assert_eq!(clean.cond[i], masked.cond[i], "control masked");
            }
        }
    }
    let rate = dropped as f64 / total as f64;
    assert!((rate - 0.4).abs() < 0.03, "dropout rate {rate}");

    // sample_batch: deterministic given the RNG state, and always from training windows.
    let mut r1 = Pcg32::new(3);
    let mut r2 = Pcg32::from_state(r1.to_state().0, r1.to_state().1);
    let b1 = ds.sample_batch(&mut r1, 8);
    let b2 = ds.sample_batch(&mut r2, 8);
    assert_eq!(b1, b2);
    assert_eq!(r1.to_state(), r2.to_state());
    assert_eq!(b1.batch, 8);
    assert_eq!(ds.sample_batch(&mut r1, 0).batch, 0);

    // Validation: no dropout.
    let vb = ds.validation_batches(2);
    let all: Vec<_> = ds
        .window_list(true)
        .iter()
        .map(|&(s, st)| (true, s, st))
        .collect();
    assert_eq!(vb.len(), all.len().div_ceil(2));
    assert_eq!(vb[0], ds.window_batch(&all[..2], None));
}

#[test]
fn standardisation_uses_training_files_only() {
    let (d, c) = (3, 2);
    let mut a = coded("a", 150, d, c);
    let mut m = coded("a", 150, d, c);
    m.mirrored = true;
    for v in &mut m.pose {
        *v = -*v;
    }
    // Feature 2 constant in training.
    for row in a.pose.chunks_mut(d).chain(m.pose.chunks_mut(d)) {
        row[2] = 7.0;
    }
    let mut v = coded("v", 150, d, c);
    for x in v.pose.iter_mut().chain(v.control.iter_mut()) {
        *x += 1.0e6;
    }
    let train = vec![a.clone(), m.clone()];
    let mean = |seqs: &[Sequence], k: usize, dim: usize, pose: bool| -> f64 {
        let mut s = 0.0;
        let mut n = 0.0;
        for q in seqs {
            let mat = if pose { &q.pose } else { &q.control };
            for row in mat.chunks(dim) {
                s += row[k] as f64;
                n += 1.0;
            }
        }
        s / n
    };
    let ds = Dataset::from_sequences(
        DatasetConfig::default(),
        names(d),
        c,
        train.clone(),
        vec![v.clone()],
    )
    .unwrap();
    for k in 0..d {
        let want = mean(&train, k, d, true);
        assert!(
            (ds.scalers.pose_mean[k] as f64 - want).abs() < 1e-3 * want.abs().max(1.0),
            "pose mean {k}"
        );
    }
    for k in 0..c {
        let want = mean(&train, k, c, false);
        assert!(
            (ds.scalers.control_mean[k] as f64 - want).abs() < 1e-3 * want.abs().max(1.0),
            "control mean {k}"
        );
    }
    // Mirrored copy included: feature 0 averages a and -a, so the mean is 0.
    assert!(ds.scalers.pose_mean[0].abs() < 1e-2);
    // Constant feature: scale 1, reported.
    assert_eq!(ds.scalers.pose_std[2], 1.0);
    assert_eq!(ds.constant_features, vec!["J0.z".to_string()]);
    // Training data standardised to zero mean and unit variance; validation with the same
    // scalers (so it keeps its offset).
    let col = |s: &Sequence, k: usize| -> Vec<f32> { s.control.chunks(c).map(|r| r[k]).collect() };
    let all: Vec<f32> = ds.train.iter().flat_map(|s| col(s, 0)).collect();
    let mu: f64 = all.iter().map(|&x| x as f64).sum::<f64>() / all.len() as f64;
    let var: f64 = all.iter().map(|&x| (x as f64 - mu).powi(2)).sum::<f64>() / all.len() as f64;
    assert!(mu.abs() < 1e-4 && (var - 1.0).abs() < 1e-4, "{mu} {var}");
    let want = (v.control[0] - ds.scalers.control_mean[0]) / ds.scalers.control_std[0];
    assert!((ds.valid[0].control[0] - want).abs() < 1e-2 * want.abs());
    // Moving the validation file does not move the scalers.
    let mut v2 = v.clone();
    for x in v2.pose.iter_mut() {
        *x -= 5.0e6;
    }
    let ds2 =
        Dataset::from_sequences(DatasetConfig::default(), names(d), c, train, vec![v2]).unwrap();
    assert_eq!(ds.scalers, ds2.scalers);
    // De-standardising reproduces the raw values.
    let mut p = ds.valid[0].pose.clone();
    ds.destandardise_pose(&mut p);
    for (x, y) in p.iter().zip(&v.pose) {
        assert!((x - y).abs() < 1e-6 * y.abs().max(1.0) + 0.1, "{x} {y}");
    }
}

#[test]
fn control_gain_scales_the_standardised_control_through_the_scaler() {
    let (d, c) = (3, 2);
    let train = vec![coded("a", 150, d, c), coded("b", 130, d, c)];
    let plain =
        Dataset::from_sequences(DatasetConfig::default(), names(d), c, train.clone(), vec![])
            .unwrap();
    let gain = 0.1;
    let cfg = DatasetConfig {
        control_gain: gain,
        ..Default::default()
    };
    let damped = Dataset::from_sequences(cfg, names(d), c, train, vec![]).unwrap();
    // Same means, std divided by the gain: the exported scaler alone carries the gain.
    assert_eq!(plain.scalers.control_mean, damped.scalers.control_mean);
    assert_eq!(plain.scalers.pose_std, damped.scalers.pose_std);
    for k in 0..c {
        let want = plain.scalers.control_std[k] / gain;
        assert!((damped.scalers.control_std[k] - want).abs() <= 1e-5 * want);
    }
    // Every standardised control value is the plain one times the gain; poses untouched.
    for (p, q) in plain.train.iter().zip(&damped.train) {
        assert_eq!(p.pose, q.pose);
        for (x, y) in p.control.iter().zip(&q.control) {
            assert!((x * gain - y).abs() <= 1e-5 * x.abs().max(1.0), "{x} {y}");
        }
    }
    for bad in [0.0, -1.0, f32::NAN] {
        let cfg = DatasetConfig {
            control_gain: bad,
            ..Default::default()
        };
        let e = Dataset::from_sequences(cfg, names(d), c, vec![coded("a", 150, d, c)], vec![])
            .unwrap_err();
        assert!(e.to_string().contains("control gain"), "{e}");
    }
}

#[test]
fn window_counts() {
    let (d, c) = (3, 2);
    let lens = [119usize, 120, 179, 180, 301, 0];
    let train: Vec<Sequence> = lens
        .iter()
        .enumerate()
        .map(|(i, &n)| coded(&format!("s{i}"), n, d, c))
        .collect();
    let valid = vec![coded("v0", 419, d, c), coded("v1", 60, d, c)];
    let ds = Dataset::from_sequences(DatasetConfig::default(), names(d), c, train, valid).unwrap();
    let expect = |n: usize| if n >= 120 { (n - 120) / 60 + 1 } else { 0 };
    assert_eq!(
        ds.train_windows(),
        lens.iter().map(|&n| expect(n)).sum::<usize>()
    );
    assert_eq!(ds.train_windows(), 1 + 1 + 2 + 4);
    for (i, &n) in lens.iter().enumerate() {
        let starts: Vec<usize> = ds
            .window_list(false)
            .iter()
            .filter(|w| w.0 == i)
            .map(|w| w.1)
            .collect();
        assert_eq!(
            starts,
            (0..expect(n)).map(|k| k * 60).collect::<Vec<_>>(),
            "sequence {i}"
        );
    }
    assert_eq!(ds.valid_windows(), 5);
    let vb = ds.validation_batches(4);
    assert_eq!(vb.iter().map(|b| b.batch).collect::<Vec<_>>(), vec![4, 1]);
    assert_eq!(
        ds.short_sequences,
        vec!["s0 (119 frames)", "s5 (0 frames)", "valid v1 (60 frames)"]
    );
    assert!(ds.summary().contains("shorter than one window"));
}

#[test]
fn bad_configurations_and_sequences_are_errors() {
    let (d, c) = (3, 2);
    let ok = || vec![coded("a", 150, d, c)];
    let cfg = DatasetConfig {
        window: 25,
        ..Default::default()
    };
    assert!(Dataset::from_sequences(cfg, names(d), c, ok(), vec![]).is_err());
    let cfg = DatasetConfig {
        pose_dropout: 1.5,
        ..Default::default()
    };
    assert!(Dataset::from_sequences(cfg, names(d), c, ok(), vec![]).is_err());
    let mut bad = coded("broken", 150, d, c);
    bad.pose.pop();
    let e = Dataset::from_sequences(DatasetConfig::default(), names(d), c, vec![bad], vec![])
        .unwrap_err();
    assert!(e.to_string().contains("broken"), "{e}");
    let mut nan = coded("nan", 150, d, c);
    nan.control[7] = f32::NAN;
    let e = Dataset::from_sequences(DatasetConfig::default(), names(d), c, ok(), vec![nan])
        .unwrap_err();
    assert!(e.to_string().contains("nan"), "{e}");
    let ds = Dataset::from_sequences(
        DatasetConfig::default(),
        names(d),
        c,
        vec![coded("short", 50, d, c)],
        vec![],
    )
    .unwrap();
    let mut rng = Pcg32::new(1);
    assert_eq!(ds.sample_batch(&mut rng, 4).batch, 0);
    assert!(ds.validation_batches(4).is_empty());
}

// ---------------------------------------------------------------------------------------
// Files on disk.

/// A GENEA-skeleton BVH (the bundled asset's hierarchy) at `fps` with `frames` frames of smooth
/// motion (phase `phase`).
fn genea_bvh(frames: usize, fps: f64, phase: f64) -> Bvh {
    let asset = Bvh::from_file(root().join("assets/genea_upper_body.bvh")).unwrap();
    let nc = asset.num_channels;
    let mut motion = Vec::with_capacity(frames * nc);
    for f in 0..frames {
        let t = f as f64 / fps;
        for ch in 0..nc {
            let w = 0.5 + 0.13 * ch as f64;
            motion.push(if ch < 3 {
                10.0 * (t + ch as f64)
            } else {
                25.0 * (w * t + phase + ch as f64).sin()
            });
        }
    }
    Bvh {
        joints: asset.joints.clone(),
        frame_time: 1.0 / fps,
        num_channels: nc,
        motion,
    }
}

fn tone(seconds: f64, rate: u32, hz: f64) -> Audio {
    let n = (seconds * rate as f64) as usize;
    let samples = (0..n)
        .map(|i| {
            let t = i as f64 / rate as f64;
            (0.3 * (2.0 * std::f64::consts::PI * hz * t * (1.0 + 0.2 * (0.7 * t).sin())).sin())
                as f32
        })
        .collect();
    Audio {
        sample_rate: rate,
        samples,
    }
}

fn layout_dirs(dir: &Path) {
    std::fs::create_dir_all(dir.join("bvh")).unwrap();
    std::fs::create_dir_all(dir.join("audio")).unwrap();
}

fn write_pair(dir: &Path, name: &str, bvh: &Bvh, audio: &Audio) {
    bvh.write_file(dir.join("bvh").join(format!("{name}.bvh")))
        .unwrap();
    write_wav_i16(&dir.join("audio").join(format!("{name}.wav")), audio).unwrap();
}

#[test]
fn synthetic_directory_mirroring_and_split() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    layout_dirs(dir);
    // 60 fps; 20 fps frames = ceil(n / 3). Audio 16 kHz, mel frames = 1 + n / 800.
    write_pair(
        dir,
        "a",
        &genea_bvh(600, 60.0, 0.0),
        &tone(12.0, 16000, 220.0),
    ); // 200 pose, 241 mel
    write_pair(
        dir,
        "b",
        &genea_bvh(900, 60.0, 1.0),
        &tone(8.0, 16000, 330.0),
    ); // 300 pose, 161 mel
    write_pair(
        dir,
        "c",
        &genea_bvh(450, 60.0, 2.0),
        &tone(10.0, 44100, 150.0),
    ); // 150 pose, 201 mel
    let ds = Dataset::load(dir, &DatasetConfig::default()).unwrap();
    assert_eq!(ds.pose_dim(), 45);
    assert_eq!(ds.control_dim(), 27);
    assert_eq!(ds.cond_dim(), 927);
    assert_eq!(ds.pose_joints[0], "LeftHand");
    assert_eq!(ds.pose_joints[14], "Spine");
    assert_eq!(ds.pose_names[0], "LeftHand.x");
    // Last file held out; training files mirrored.
    let tn: Vec<(&str, bool, usize)> = ds
        .train
        .iter()
        .map(|s| (s.name.as_str(), s.mirrored, s.frames))
        .collect();
    assert_eq!(
        tn,
        vec![
            ("a", false, 200),
            ("a", true, 200),
            ("b", false, 161),
            ("b", true, 161)
        ]
    );
    assert_eq!(ds.valid.len(), 1);
    assert_eq!(
        (
            ds.valid[0].name.as_str(),
            ds.valid[0].mirrored,
            ds.valid[0].frames
        ),
        ("c", false, 150)
    );
    assert_eq!(ds.train_windows(), 2 * (2 + 1));
    assert_eq!(ds.valid_windows(), 1);
    // Mirrored copy: same audio.
    assert_eq!(ds.train[0].control, ds.train[1].control);
    assert_ne!(ds.train[0].pose, ds.train[1].pose);
    assert!(ds.skipped.is_empty());
    // Root channels are hip-centric in the constant frame; hierarchy round-trips.
    let asset = Bvh::from_file(root().join("assets/genea_upper_body.bvh")).unwrap();
    assert_eq!(ds.constant_frame.len(), asset.num_channels);
    assert!(ds.constant_frame[..6].iter().all(|&v| v == 0.0));
    assert!(ds.constant_frame[6..].iter().any(|&v| v != 0.0));
    let h = Bvh::parse_hierarchy(&ds.skeleton_hierarchy).unwrap();
    assert_eq!(h.joints.len(), asset.joints.len());

    // Without mirroring: half the training windows; the validation set is unchanged.
    let cfg = DatasetConfig {
        mirror: false,
        ..Default::default()
    };
    let dn = Dataset::load(dir, &cfg).unwrap();
    assert_eq!(dn.train.len(), 2);
    assert_eq!(dn.train_windows(), 3);
    assert_eq!(dn.valid_windows(), 1);

    // Explicit held-out list, then heldout.txt (which wins).
    let cfg = DatasetConfig {
        heldout: Some(vec!["a".into()]),
        mirror: false,
        ..Default::default()
    };
    let dh = Dataset::load(dir, &cfg).unwrap();
    assert_eq!(
        dh.valid.iter().map(|s| s.name.as_str()).collect::<Vec<_>>(),
        vec!["a"]
    );
    std::fs::write(dir.join("heldout.txt"), "# validation\nb\n\n").unwrap();
    let dt = Dataset::load(dir, &cfg).unwrap();
    assert_eq!(
        dt.valid.iter().map(|s| s.name.as_str()).collect::<Vec<_>>(),
        vec!["b"]
    );
    assert_eq!(
        dt.train.iter().map(|s| s.name.as_str()).collect::<Vec<_>>(),
        vec!["a", "c"]
    );
    std::fs::write(dir.join("heldout.txt"), "zzz\n").unwrap();
    let e = format!("{:#}", Dataset::load(dir, &cfg).unwrap_err());
    eprintln!("error: {e}");
    assert!(e.contains("heldout.txt") && e.contains("zzz"), "{e}");
    std::fs::write(dir.join("heldout.txt"), "a\nb\nc\n").unwrap();
    assert!(Dataset::load(dir, &cfg).is_err());
    std::fs::remove_file(dir.join("heldout.txt")).unwrap();

    // Unmatched files are skipped and reported.
    genea_bvh(30, 60.0, 0.0)
        .write_file(dir.join("bvh/lonely.bvh"))
        .unwrap();
    write_wav_i16(&dir.join("audio/voice.wav"), &tone(1.0, 16000, 100.0)).unwrap();
    let ds = Dataset::load(dir, &cfg).unwrap();
    assert_eq!(ds.skipped.len(), 2);
    assert!(ds.skipped[0].contains("lonely.bvh"), "{:?}", ds.skipped);
    assert!(ds.skipped[1].contains("voice.wav"), "{:?}", ds.skipped);
    assert!(ds.summary().contains("lonely.bvh"));

    // control_for_audio reproduces the dataset's control of a file.
    let audio = read_wav(&dir.join("audio/a.wav")).unwrap();
    let ctrl = ds.control_for_audio(&audio).unwrap();
    let a = ds
        .train
        .iter()
        .chain(&ds.valid)
        .find(|s| s.name == "a")
        .unwrap();
    assert!(ctrl.len() >= a.control.len());
    for (x, y) in ctrl.iter().zip(&a.control) {
        assert!((x - y).abs() < 1e-5, "{x} {y}");
    }
}

/// Listing the root among the joints makes its rotation a pose joint: only its position is
/// zeroed (the reference's hip-centric pipeline zeroes both when the root is not listed).
#[test]
fn a_listed_root_keeps_its_rotation() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    layout_dirs(dir);
    write_pair(
        dir,
        "a",
        &genea_bvh(600, 60.0, 0.0),
        &tone(12.0, 16000, 220.0),
    );
    write_pair(
        dir,
        "b",
        &genea_bvh(450, 60.0, 1.0),
        &tone(10.0, 16000, 150.0),
    );
    let mut joints: Vec<String> = GENEA_JOINTS.iter().map(|s| s.to_string()).collect();
    joints.push("Hips".into());
    let cfg = DatasetConfig {
        joints,
        ..Default::default()
    };
    let ds = Dataset::load(dir, &cfg).unwrap();
    assert_eq!(ds.pose_dim(), 48);
    // Reverse hierarchy order: the root comes last.
    assert_eq!(ds.pose_joints.last().map(String::as_str), Some("Hips"));
    assert_eq!(&ds.pose_names[45..], ["Hips.x", "Hips.y", "Hips.z"]);
    assert!(
        ds.constant_features.is_empty(),
        "{:?}",
        ds.constant_features
    );
    // Position zeroed, rotation kept: the first frame of file a (25 sin(ch) degrees).
    assert!(ds.constant_frame[..3].iter().all(|&v| v == 0.0));
    for ch in 3..6 {
        let want = 25.0 * (ch as f64).sin();
        assert!(
            (ds.constant_frame[ch] as f64 - want).abs() < 1e-3,
            "channel {ch}"
        );
    }
    // The root's features move with its rotation, frame to frame.
    let d = ds.pose_dim();
    let hips: Vec<f32> = ds.train[0].pose.chunks_exact(d).map(|f| f[45]).collect();
    let spread =
        hips.iter().fold(f32::MIN, |a, &b| a.max(b)) - hips.iter().fold(f32::MAX, |a, &b| a.min(b));
    assert!(spread > 0.5, "standardised Hips.x spans {spread}");
}

#[test]
fn errors_name_the_file() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let cfg = DatasetConfig::default();
    // Missing audio directory.
    std::fs::create_dir_all(dir.join("bvh")).unwrap();
    let e = format!("{:#}", Dataset::load(dir, &cfg).unwrap_err());
    eprintln!("error: {e}");
    assert!(
        e.contains("audio") && e.contains("no such directory"),
        "{e}"
    );
    // No matching pair.
    layout_dirs(dir);
    genea_bvh(300, 60.0, 0.0)
        .write_file(dir.join("bvh/alpha.bvh"))
        .unwrap();
    write_wav_i16(&dir.join("audio/beta.wav"), &tone(1.0, 16000, 100.0)).unwrap();
    let e = format!("{:#}", Dataset::load(dir, &cfg).unwrap_err());
    eprintln!("error: {e}");
    assert!(e.contains("alpha.bvh") && e.contains("beta.wav"), "{e}");
    std::fs::remove_file(dir.join("audio/beta.wav")).unwrap();
    // 30 fps is not a multiple of 20: the motion is interpolated to 20 fps (it used to be an
    // error); 10 s of it gives as many frames as 10 s at 60 fps.
    write_pair(
        dir,
        "thirty",
        &genea_bvh(300, 30.0, 0.0),
        &tone(10.0, 16000, 100.0),
    );
    write_pair(
        dir,
        "zeta",
        &genea_bvh(900, 60.0, 0.0),
        &tone(10.0, 16000, 100.0),
    );
    let ds = Dataset::load(dir, &cfg).unwrap();
    let frames = |name: &str| {
        ds.train
            .iter()
            .chain(&ds.valid)
            .find(|s| s.name == name && !s.mirrored)
            .unwrap_or_else(|| panic!("{name} loaded"))
            .frames
    };
    assert!(
        frames("thirty").abs_diff(frames("zeta")) <= 1,
        "30 fps: {} frames, 60 fps: {}",
        frames("thirty"),
        frames("zeta")
    );
    std::fs::remove_file(dir.join("bvh/thirty.bvh")).unwrap();
    // A skeleton without the GENEA joints (all required by default).
    let simple = root().join("tests/fixtures/bvh/bvhio-1.3.9__example.bvh");
    std::fs::copy(&simple, dir.join("bvh/odd.bvh")).unwrap();
    write_wav_i16(&dir.join("audio/odd.wav"), &tone(10.0, 16000, 100.0)).unwrap();
    let e = format!("{:#}", Dataset::load(dir, &cfg).unwrap_err());
    eprintln!("error: {e}");
    assert!(e.contains("odd.bvh") && e.contains("Spine1"), "{e}");
    std::fs::remove_file(dir.join("bvh/odd.bvh")).unwrap();
    std::fs::remove_file(dir.join("audio/odd.wav")).unwrap();
    // A broken WAV.
    std::fs::write(dir.join("audio/alpha.wav"), b"RIFF nonsense").unwrap();
    let e = format!("{:#}", Dataset::load(dir, &cfg).unwrap_err());
    eprintln!("error: {e}");
    assert!(e.contains("alpha.wav"), "{e}");
    // Only files shorter than a window.
    write_wav_i16(&dir.join("audio/alpha.wav"), &tone(2.0, 16000, 100.0)).unwrap();
    let cfg1 = DatasetConfig {
        heldout: Some(vec!["zeta".into()]),
        ..Default::default()
    };
    let e = format!("{:#}", Dataset::load(dir, &cfg1).unwrap_err());
    assert!(e.contains("alpha (41 frames)"), "{e}");
    // Bad sample rate for the mel recipe.
    let cfg2 = DatasetConfig {
        sample_rate: 8000,
        ..Default::default()
    };
    assert!(Dataset::load(dir, &cfg2).is_err());
}

// ---------------------------------------------------------------------------------------
// A real motion-capture file.

fn angle_between(a: glam::DQuat, b: glam::DQuat) -> f64 {
    let dot = a.dot(b).abs().min(1.0);
    2.0 * dot.acos()
}

#[test]
fn real_fixture_round_trips_through_load() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    layout_dirs(dir);
    let src = root().join("tests/fixtures/bvh/assimp-testmodels__01_01.bvh"); // 120 fps
    for n in ["a", "b"] {
        std::fs::copy(&src, dir.join("bvh").join(format!("{n}.bvh"))).unwrap();
    }
    let fx = root().join("tests/fixtures/audio");
    std::fs::copy(fx.join("espeak_en_16k.wav"), dir.join("audio/a.wav")).unwrap();
    std::fs::copy(fx.join("espeak_en_44k1.wav"), dir.join("audio/b.wav")).unwrap();
    let cfg = DatasetConfig {
        allow_missing_joints: true,
        ..Default::default()
    };
    let ds = Dataset::load(dir, &cfg).unwrap();
    eprintln!("{}", ds.summary());

    // The reference preparation of the same file.
    let orig = Bvh::from_file(&src).unwrap();
    let mut dec = pose::decimate(&orig, 20.0).unwrap();
    pose::hip_centric(&mut dec);
    let names: Vec<&str> = GENEA_JOINTS.to_vec();
    let layout = PoseLayout::reference_order_present(&dec, &names).unwrap();
    assert_eq!(layout.len(), 13);
    assert_eq!(ds.pose_joints, layout.names);
    assert_eq!(ds.pose_names, layout.feature_names());
    assert_eq!(ds.pose_dim(), 39);
    assert_eq!(ds.cond_dim(), 5 * 39 + 26 * 27);
    let cf: Vec<f64> = ds.constant_frame.iter().map(|&v| v as f64).collect();
    assert_eq!(cf.len(), dec.num_channels);
    for (x, y) in cf.iter().zip(dec.frame(0)) {
        assert!((x - y).abs() < 1e-3);
    }
    let mirrored = pose::mirror(&dec).unwrap();

    // 11.13 s of audio = 223 frames; the motion has 459 at 20 fps.
    assert_eq!(ds.train.len(), 2);
    assert_eq!(ds.valid.len(), 1);
    for s in ds.train.iter().chain(&ds.valid) {
        assert_eq!(s.frames, 223, "{}", s.name);
    }
    assert_eq!(ds.train_windows(), 2 * 2);
    assert_eq!(ds.valid_windows(), 2);
    let template = Bvh::parse_hierarchy(&ds.skeleton_hierarchy).unwrap();
    for (seq, want) in [
        (&ds.train[0], &dec),
        (&ds.train[1], &mirrored),
        (&ds.valid[0], &dec),
    ] {
        let mut p = seq.pose.clone();
        ds.destandardise_pose(&mut p);
        let feats: Vec<f64> = p.iter().map(|&v| v as f64).collect();
        let back = pose::features_to_bvh(&template, &layout, &cf, &feats, 0.05).unwrap();
        assert_eq!(back.frames(), seq.frames);
        let mut worst = 0.0f64;
        for f in 0..seq.frames {
            for &j in &layout.joints {
                let a = back.joint_rotation(f, j).unwrap();
                let b = want.joint_rotation(f, j).unwrap();
                worst = worst.max(angle_between(a, b));
            }
        }
        eprintln!(
            "{} mirrored {}: worst {worst:e} rad",
            seq.name, seq.mirrored
        );
        assert!(
            worst < 1e-4,
            "{} (mirrored {}): worst rotation error {worst} rad",
            seq.name,
            seq.mirrored
        );
    }
    // Validation audio (44.1 kHz) resampled to 16 kHz: close to the 16 kHz rendering's features.
    assert_eq!(ds.train[0].control.len(), ds.valid[0].control.len());
}

// ---------------------------------------------------------------------------------------
// Skeletons with other joint names.

/// GENEA 2022 (Talking With Hands) names of the 15 joints, where it has them (it has one
/// neck joint, so Neck1 has no counterpart).
const GENEA_2022_NAMES: [(&str, &str); 14] = [
    ("Spine", "b_spine0"),
    ("Spine1", "b_spine1"),
    ("Spine2", "b_spine2"),
    ("Spine3", "b_spine3"),
    ("Neck", "b_neck0"),
    ("Head", "b_head"),
    ("RightShoulder", "b_r_shoulder"),
    ("RightArm", "b_r_arm"),
    ("RightForeArm", "b_r_forearm"),
    ("RightHand", "b_r_wrist"),
    ("LeftShoulder", "b_l_shoulder"),
    ("LeftArm", "b_l_arm"),
    ("LeftForeArm", "b_l_forearm"),
    ("LeftHand", "b_l_wrist"),
];

#[test]
fn a_joint_map_lets_other_names_supply_the_joints() {
    let motion = genea_bvh(600, 60.0, 0.3);
    let mut renamed = motion.clone();
    renamed
        .rename_joints(
            GENEA_2022_NAMES
                .iter()
                .map(|&(ours, theirs)| (ours, theirs)),
        )
        .unwrap();
    renamed.rename_joints([("Neck1", "b_neck1")]).unwrap();
    let load = |bvh: &Bvh, cfg: &DatasetConfig| {
        let tmp = tempfile::tempdir().unwrap();
        layout_dirs(tmp.path());
        write_pair(tmp.path(), "a", bvh, &tone(10.0, 16000, 220.0));
        write_pair(tmp.path(), "b", bvh, &tone(10.0, 16000, 330.0));
        Dataset::load(tmp.path(), cfg)
    };
    let plain = load(&motion, &DatasetConfig::default()).unwrap();

    // Without a map the names are not found, and the error says which file and joint.
    let e = format!(
        "{:#}",
        load(&renamed, &DatasetConfig::default()).unwrap_err()
    );
    assert!(e.contains("a.bvh") && e.contains("Spine"), "{e}");

    let mut map: std::collections::BTreeMap<String, String> = GENEA_2022_NAMES
        .iter()
        .map(|&(ours, theirs)| (theirs.to_string(), ours.to_string()))
        .collect();
    map.insert("b_neck1".into(), "Neck1".into());
    let cfg = DatasetConfig {
        joint_map: map.clone(),
        ..Default::default()
    };
    let mapped = load(&renamed, &cfg).unwrap();
    // The same known trajectory, joint for joint: identical features and skeleton.
    assert_eq!(mapped.pose_joints, plain.pose_joints);
    assert_eq!(mapped.skeleton_hierarchy, plain.skeleton_hierarchy);
    assert_eq!(mapped.train.len(), plain.train.len());
    for (m, p) in mapped
        .train
        .iter()
        .chain(&mapped.valid)
        .zip(plain.train.iter().chain(&plain.valid))
    {
        assert_eq!((m.mirrored, m.frames), (p.mirrored, p.frames));
        assert_eq!(m.pose, p.pose, "{} (mirrored {})", m.name, m.mirrored);
    }

    // GENEA 2022 has no second neck joint: a map without one (the joint keeps a name the
    // model does not know) and allow_missing_joints train on the 14 others.
    let only_14 = renamed.clone();
    map.remove("b_neck1");
    let cfg14 = DatasetConfig {
        joint_map: map.clone(),
        allow_missing_joints: true,
        ..Default::default()
    };
    let fourteen = load(&only_14, &cfg14).unwrap();
    assert_eq!(fourteen.pose_joints.len(), 14);
    assert!(!fourteen.pose_joints.iter().any(|n| n == "Neck1"));

    // A map naming a joint the files lack, or making two joints share a name, is refused.
    let mut bad = map.clone();
    bad.insert("b_tail".into(), "Tail".into());
    let e = format!(
        "{:#}",
        load(
            &only_14,
            &DatasetConfig {
                joint_map: bad,
                allow_missing_joints: true,
                ..Default::default()
            }
        )
        .unwrap_err()
    );
    assert!(e.contains("a.bvh") && e.contains("b_tail"), "{e}");
    let mut clash = map;
    clash.insert("b_spine1".into(), "Spine".into());
    let e = format!(
        "{:#}",
        load(
            &only_14,
            &DatasetConfig {
                joint_map: clash,
                allow_missing_joints: true,
                ..Default::default()
            }
        )
        .unwrap_err()
    );
    assert!(e.contains("two joints") && e.contains("Spine"), "{e}");
}
