//! `make-demo-data`: layout, audio, motion and reproducibility of the synthetic speaker.

use std::path::Path;
use std::time::Instant;
use stylegestures::import::to_blob::GENEA_SKELETON_BVH;
use stylegestures::motion::bvh::Bvh;
use stylegestures::motion::pose::GENEA_JOINTS;
use stylegestures_train::demo::{make_demo_data, DemoOptions, DemoReport};

fn espeak_present() -> bool {
    std::process::Command::new("espeak-ng")
        .arg("--version")
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false)
}

fn opts(seed: u64, force_procedural: bool) -> DemoOptions {
    DemoOptions {
        files: 3,
        seconds_per_file: 10.0,
        seed,
        sample_rate: 16000,
        force_procedural,
        // The motion checks below are on the generated gestures; the capture noise has its
        // own test.
        pose_noise_deg: 0.0,
        style_variation: false,
        full_body: false,
    }
}

fn names_in(dir: &Path, ext: &str) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .expect("read dir")
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter(|p| p.extension().and_then(|x| x.to_str()) == Some(ext))
        .filter_map(|p| p.file_stem().map(|s| s.to_string_lossy().into_owned()))
        .collect();
    v.sort();
    v
}

fn read_i16(path: &Path) -> (hound::WavSpec, Vec<f64>) {
    let mut r = hound::WavReader::open(path).expect("open wav");
    let spec = r.spec();
    let s: Vec<f64> = r
        .samples::<i16>()
        .map(|x| x.expect("sample") as f64 / 32768.0)
        .collect();
    (spec, s)
}

/// Angle difference in degrees, wrapped to [-180, 180).
fn wrap(d: f64) -> f64 {
    (d + 180.0).rem_euclid(360.0) - 180.0
}

#[derive(Default)]
struct Figures {
    phrase_motion: f64,
    phrase_frames: usize,
    pause_motion: f64,
    pause_frames: usize,
    speech_ms: f64,
    speech_n: usize,
    pause_ms: f64,
    pause_n: usize,
}

/// Checks one generated set; returns its figures.
fn check_set(dir: &Path, o: &DemoOptions, report: &DemoReport) -> Figures {
    assert_eq!(report.files, o.files);
    let audio = names_in(&dir.join("audio"), "wav");
    let bvh = names_in(&dir.join("bvh"), "bvh");
    assert_eq!(audio.len(), o.files, "{audio:?}");
    assert_eq!(audio, bvh);
    assert_eq!(audio[0], "demo_000");
    assert!(dir.join("README.md").is_file());
    let readme = std::fs::read_to_string(dir.join("README.md")).expect("readme");
    assert!(readme.contains(&format!("seed: {}", o.seed)));

    let held = std::fs::read_to_string(dir.join("heldout.txt")).expect("heldout");
    let held: Vec<&str> = held.lines().filter(|l| !l.trim().is_empty()).collect();
    assert!(!held.is_empty());
    for h in &held {
        assert!(audio.iter().any(|a| a == h), "held-out {h} not a file");
    }
    assert!(held.len() < o.files || o.files == 1);

    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("manifest.json")).expect("man"))
            .expect("manifest parses");
    assert_eq!(
        manifest["speech_source"].as_str(),
        Some(if report.used_espeak {
            "espeak-ng"
        } else {
            "procedural"
        })
    );
    let entries = manifest["entries"].as_array().expect("entries");
    assert_eq!(entries.len(), o.files);

    let skel = Bvh::parse(GENEA_SKELETON_BVH).expect("skeleton");
    let mut fig = Figures::default();
    for e in entries {
        let name = e["name"].as_str().expect("name");
        let phrases: Vec<(f64, f64)> = e["phrases"]
            .as_array()
            .expect("phrases")
            .iter()
            .map(|p| {
                let s = p["start_s"].as_f64().expect("start");
                let t = p["end_s"].as_f64().expect("end");
                assert!(t > s && s >= 0.0);
                for k in ["hands", "stroke_shape", "voice", "text"] {
                    assert!(p[k].is_string(), "{k}");
                }
                assert!(p["rate_wpm"].is_u64() && p["pitch"].is_u64());
                (s, t)
            })
            .collect();
        assert!(!phrases.is_empty(), "{name} has no phrases");
        for w in phrases.windows(2) {
            let gap = w[1].0 - w[0].1;
            assert!((0.199..=3.001).contains(&gap), "pause {gap}");
        }
        let dist = |t: f64| -> f64 {
            phrases
                .iter()
                .map(|&(s, e)| {
                    if t < s {
                        s - t
                    } else if t > e {
                        t - e
                    } else {
                        0.0
                    }
                })
                .fold(f64::INFINITY, f64::min)
        };

        // Audio.
        let (spec, x) = read_i16(&dir.join("audio").join(format!("{name}.wav")));
        assert_eq!(spec.sample_rate, 16000);
        assert_eq!(spec.channels, 1);
        assert_eq!(spec.bits_per_sample, 16);
        let duration = x.len() as f64 / 16000.0;
        assert!((duration - o.seconds_per_file as f64).abs() < 1e-3);
        let win = 800; // 50 ms
        for (k, w) in x.chunks(win).enumerate() {
            let ms = w.iter().map(|v| v * v).sum::<f64>() / w.len() as f64;
            assert!(ms > 0.0, "{name}: window {k} is digital silence");
            let (a, b) = (k as f64 * 0.05, (k as f64 + 1.0) * 0.05);
            if phrases.iter().any(|&(s, e)| a >= s && b <= e) {
                fig.speech_ms += ms;
                fig.speech_n += 1;
            } else if dist(a) > 0.05
                && dist(b) > 0.05
                && phrases.iter().all(|&(s, e)| b < s || a > e)
            {
                fig.pause_ms += ms;
                fig.pause_n += 1;
            }
        }

        // Motion.
        let b = Bvh::from_file(dir.join("bvh").join(format!("{name}.bvh"))).expect("bvh");
        for j in GENEA_JOINTS {
            assert!(b.joint_index(j).is_some(), "{name}: no joint {j}");
        }
        assert!((b.fps() - 60.0).abs() < 1e-6, "fps {}", b.fps());
        assert!(
            (b.frames() as f64 - duration * 60.0).abs() <= 1.0,
            "{} frames for {duration} s",
            b.frames()
        );
        assert_eq!(b.num_channels, skel.num_channels);
        let neutral = skel.frame(0);
        let mut arm_cols = Vec::new();
        for j in GENEA_JOINTS {
            let ji = b.joint_index(j).expect("joint");
            let cols = b.joints[ji].rotation_columns().expect("3 rotations");
            for f in 0..b.frames() {
                for &c in &cols {
                    let d = wrap(b.frame(f)[c] - neutral[c]);
                    assert!(d.abs() < 90.0, "{name} {j} frame {f}: {d} deg from neutral");
                }
            }
            if j.ends_with("ForeArm") || j.ends_with("Hand") {
                arm_cols.extend(cols);
            }
        }
        for f in 1..b.frames() {
            let m = arm_cols
                .iter()
                .map(|&c| wrap(b.frame(f)[c] - b.frame(f - 1)[c]).abs())
                .sum::<f64>()
                / arm_cols.len() as f64;
            let t = f as f64 / 60.0;
            let d = dist(t);
            if d == 0.0 {
                fig.phrase_motion += m;
                fig.phrase_frames += 1;
            } else if d >= 0.6 {
                fig.pause_motion += m;
                fig.pause_frames += 1;
            }
        }
    }
    fig
}

fn run_mode(force_procedural: bool) {
    let a = tempfile::tempdir().expect("tmp");
    let b = tempfile::tempdir().expect("tmp");
    let c = tempfile::tempdir().expect("tmp");
    let o = opts(7, force_procedural);
    let t0 = Instant::now();
    let ra = make_demo_data(a.path(), &o).expect("make");
    let secs = t0.elapsed().as_secs_f64();
    assert_eq!(ra.used_espeak, !force_procedural && espeak_present());
    assert!((ra.total_seconds - 30.0).abs() < 1e-2);
    let fig = check_set(a.path(), &o, &ra);

    let speech_rms = (fig.speech_ms / fig.speech_n.max(1) as f64).sqrt();
    let pause_rms = (fig.pause_ms / fig.pause_n.max(1) as f64).sqrt();
    assert!(
        fig.speech_n > 20 && fig.pause_n > 10,
        "{} {}",
        fig.speech_n,
        fig.pause_n
    );
    let snr_db = 20.0 * (speech_rms / pause_rms).log10();
    assert!(snr_db > 20.0, "speech only {snr_db} dB above the pauses");

    assert!(
        fig.phrase_frames > 300 && fig.pause_frames > 30,
        "{} {}",
        fig.phrase_frames,
        fig.pause_frames
    );
    let mp = fig.phrase_motion / fig.phrase_frames as f64;
    let mq = fig.pause_motion / fig.pause_frames as f64;
    let ratio = mp / mq.max(1e-12);
    eprintln!(
        "mode {}: espeak {:?}; {:.2} s for {:.0} s of data ({:.2} s per minute); speech {snr_db:.1} dB \
         above pauses; arm motion {mp:.4} deg/frame in phrases, {mq:.4} in pauses (>= 0.6 s from \
         speech): ratio {ratio:.1} ({} / {} frames)",
        if force_procedural { "procedural" } else { "default" },
        ra.espeak_version,
        secs,
        ra.total_seconds,
        secs * 60.0 / ra.total_seconds,
        fig.phrase_frames,
        fig.pause_frames,
    );
    assert!(ratio > 2.0, "motion ratio {ratio}");

    // Same seed: identical files; another seed: different.
    let rb = make_demo_data(b.path(), &o).expect("make again");
    assert_eq!(ra, rb);
    let mut files = vec![
        "heldout.txt".to_string(),
        "manifest.json".into(),
        "README.md".into(),
    ];
    for i in 0..o.files {
        files.push(format!("audio/demo_{i:03}.wav"));
        files.push(format!("bvh/demo_{i:03}.bvh"));
    }
    for f in &files {
        let x = std::fs::read(a.path().join(f)).expect("read a");
        let y = std::fs::read(b.path().join(f)).expect("read b");
        assert!(x == y, "{f} differs between runs with the same seed");
    }
    let _ = make_demo_data(c.path(), &opts(8, force_procedural)).expect("make other seed");
    for i in 0..o.files {
        for f in [
            format!("audio/demo_{i:03}.wav"),
            format!("bvh/demo_{i:03}.bvh"),
        ] {
            let x = std::fs::read(a.path().join(&f)).expect("read a");
            let y = std::fs::read(c.path().join(&f)).expect("read c");
            assert!(x != y, "{f} is the same for seeds 7 and 8");
        }
    }
    // No temporary files left behind.
    for d in [
        a.path(),
        a.path().join("audio").as_path(),
        a.path().join("bvh").as_path(),
    ] {
        for e in std::fs::read_dir(d).expect("dir").flatten() {
            let n = e.file_name().to_string_lossy().into_owned();
            assert!(!n.starts_with('.'), "left over {n}");
        }
    }
}

#[test]
fn capture_noise_is_white_with_the_requested_sigma_and_nothing_else_changes() {
    let clean_dir = tempfile::tempdir().expect("tmp");
    let noisy_dir = tempfile::tempdir().expect("tmp");
    let base = DemoOptions {
        files: 1,
        seconds_per_file: 20.0,
        seed: 11,
        force_procedural: true,
        ..DemoOptions::default()
    };
    let clean = DemoOptions {
        pose_noise_deg: 0.0,
        ..base.clone()
    };
    let again_dir = tempfile::tempdir().expect("tmp");
    make_demo_data(clean_dir.path(), &clean).expect("clean");
    make_demo_data(noisy_dir.path(), &base).expect("noisy");
    make_demo_data(again_dir.path(), &base).expect("noisy again");
    let bvh_bytes = |d: &Path| std::fs::read(d.join("bvh/demo_000.bvh")).expect("bvh");
    assert_eq!(
        bvh_bytes(noisy_dir.path()),
        bvh_bytes(again_dir.path()),
        "the noise must be reproducible"
    );
    let wav = |d: &Path| std::fs::read(d.join("audio/demo_000.wav")).expect("wav");
    assert_eq!(
        wav(clean_dir.path()),
        wav(noisy_dir.path()),
        "the audio must not change"
    );
    let bvh = |d: &Path| Bvh::from_file(d.join("bvh/demo_000.bvh")).expect("bvh");
    let (a, b) = (bvh(clean_dir.path()), bvh(noisy_dir.path()));
    assert_eq!(a.frames(), b.frames());
    let mut rot = vec![false; a.num_channels];
    for j in &a.joints {
        for c in j.rotation_columns().into_iter().flatten() {
            rot[c] = true;
        }
    }
    let (mut n, mut sum, mut sq, mut lag1) = (0.0, 0.0, 0.0, 0.0);
    for f in 0..a.frames() {
        for (c, &is_rotation) in rot.iter().enumerate().take(a.num_channels) {
            let d = wrap(b.frame(f)[c] - a.frame(f)[c]);
            if !is_rotation {
                assert!(
                    d.abs() < 1e-9,
                    "frame {f} channel {c}: not a rotation, changed by {d}"
                );
                continue;
            }
            n += 1.0;
            sum += d;
            sq += d * d;
            if f > 0 {
                lag1 += d * wrap(b.frame(f - 1)[c] - a.frame(f - 1)[c]);
            }
        }
    }
    let mean = sum / n;
    let sd = (sq / n - mean * mean).sqrt();
    let want = base.pose_noise_deg;
    assert!(
        (sd - want).abs() < 0.03 * want,
        "noise sd {sd} deg, want {want}"
    );
    assert!(mean.abs() < 0.01 * want, "noise mean {mean}");
    // White: neighbouring frames uncorrelated.
    let r1 = lag1 / n / (sd * sd);
    assert!(r1.abs() < 0.02, "lag-1 correlation {r1}");
    let bad = DemoOptions {
        pose_noise_deg: f64::NAN,
        ..base
    };
    assert!(make_demo_data(tempfile::tempdir().expect("tmp").path(), &bad).is_err());
}

#[test]
fn demo_data_with_espeak_if_present() {
    if !espeak_present() {
        eprintln!("espeak-ng not installed: the default mode falls back to procedural speech");
    }
    run_mode(false);
}

#[test]
fn demo_data_procedural() {
    run_mode(true);
}

#[test]
fn rejects_bad_options() {
    let d = tempfile::tempdir().expect("tmp");
    let mut o = opts(1, true);
    o.files = 0;
    assert!(make_demo_data(d.path(), &o).is_err());
    let mut o = opts(1, true);
    o.seconds_per_file = f32::NAN;
    assert!(make_demo_data(d.path(), &o).is_err());
    let mut o = opts(1, true);
    o.sample_rate = 0;
    assert!(make_demo_data(d.path(), &o).is_err());
    // One file is held out and still written.
    let mut o = opts(1, true);
    o.files = 1;
    o.seconds_per_file = 3.0;
    let r = make_demo_data(d.path(), &o).expect("one file");
    assert_eq!(r.files, 1);
    let held = std::fs::read_to_string(d.path().join("heldout.txt")).expect("heldout");
    assert_eq!(held.trim(), "demo_000");
}

/// The default set (24 x 40 s), for timing: `cargo test --release --test demo -- --ignored
/// --nocapture` (`DEMO_OUT=DIR` keeps the files, `DEMO_PROCEDURAL=1` forces the fallback).
#[test]
#[ignore]
fn default_set_timing() {
    let d = tempfile::tempdir().expect("tmp");
    // DEMO_OUT=DIR keeps the set in DIR for inspection.
    let keep = std::env::var_os("DEMO_OUT").map(std::path::PathBuf::from);
    let dir = keep.as_deref().unwrap_or(d.path());
    let o = DemoOptions {
        force_procedural: std::env::var_os("DEMO_PROCEDURAL").is_some(),
        ..DemoOptions::default()
    };
    let t0 = Instant::now();
    let r = make_demo_data(dir, &o).expect("make");
    let secs = t0.elapsed().as_secs_f64();
    let fig = check_set(dir, &o, &r);
    eprintln!(
        "default set: {:.1} s for {:.0} s of data ({:.2} s per minute), espeak {:?}, motion ratio {:.1}",
        secs,
        r.total_seconds,
        secs * 60.0 / r.total_seconds,
        r.espeak_version,
        (fig.phrase_motion / fig.phrase_frames.max(1) as f64)
            / (fig.pause_motion / fig.pause_frames.max(1) as f64).max(1e-12)
    );
}

/// Spearman rank correlation (no ties expected in continuous draws).
fn spearman(x: &[f64], y: &[f64]) -> f64 {
    let rank = |v: &[f64]| -> Vec<f64> {
        let mut idx: Vec<usize> = (0..v.len()).collect();
        idx.sort_by(|&a, &b| v[a].total_cmp(&v[b]));
        let mut r = vec![0.0; v.len()];
        for (k, &i) in idx.iter().enumerate() {
            r[i] = k as f64;
        }
        r
    };
    let (rx, ry) = (rank(x), rank(y));
    let n = x.len() as f64;
    let m = (n - 1.0) / 2.0;
    let cov: f64 = rx.iter().zip(&ry).map(|(a, b)| (a - m) * (b - m)).sum();
    let var: f64 = rx.iter().map(|a| (a - m) * (a - m)).sum();
    cov / var
}

#[test]
fn style_variation_shows_in_hand_speed_and_reach_and_leaves_the_audio_alone() {
    use stylegestures::motion::style::{style_feature, Style};
    let base = DemoOptions {
        files: 10,
        seconds_per_file: 30.0,
        seed: 21,
        force_procedural: true,
        pose_noise_deg: 0.0,
        ..DemoOptions::default()
    };
    let styled = DemoOptions {
        style_variation: true,
        ..base.clone()
    };
    let (plain_dir, styled_dir) = (
        tempfile::tempdir().expect("tmp"),
        tempfile::tempdir().expect("tmp"),
    );
    make_demo_data(plain_dir.path(), &base).expect("plain");
    make_demo_data(styled_dir.path(), &styled).expect("styled");
    let manifest = |d: &Path| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(d.join("manifest.json")).expect("manifest"))
            .expect("manifest parses")
    };
    let plain = manifest(plain_dir.path());
    assert!(
        !plain.to_string().contains("\"speed\""),
        "without --style-variation the manifest records no speed"
    );
    let (mut speed, mut extent, mut velocity, mut radius) = (vec![], vec![], vec![], vec![]);
    for e in manifest(styled_dir.path())["entries"]
        .as_array()
        .expect("entries")
    {
        let name = e["name"].as_str().expect("name");
        let wav = |d: &Path| std::fs::read(d.join(format!("audio/{name}.wav"))).expect("wav");
        assert_eq!(
            wav(plain_dir.path()),
            wav(styled_dir.path()),
            "{name}: audio changed"
        );
        let bvh = Bvh::from_file(styled_dir.path().join(format!("bvh/{name}.bvh"))).expect("bvh");
        let fps = 1.0 / bvh.frame_time;
        let v = style_feature(&bvh, Style::Velocity).expect("velocity");
        let r = style_feature(&bvh, Style::Radius).expect("radius");
        for p in e["phrases"].as_array().expect("phrases") {
            let (s, t) = (
                p["speed"].as_f64().expect("speed"),
                p["extent"].as_f64().expect("extent"),
            );
            assert!(
                (0.5..=2.0).contains(&s) && (0.5..=1.6).contains(&t),
                "{s} {t}"
            );
            let a = (p["start_s"].as_f64().unwrap() * fps) as usize;
            let b = ((p["end_s"].as_f64().unwrap() * fps) as usize).min(v.len());
            if b < a + fps as usize {
                continue; // under a second: mostly the rise to the ready pose
            }
            let mean = |x: &[f64]| x[a..b].iter().sum::<f64>() / (b - a) as f64;
            speed.push(s);
            extent.push(t);
            velocity.push(mean(&v));
            radius.push(mean(&r));
        }
    }
    // Two standard errors of a rank correlation under no relation.
    let n = speed.len();
    let chance = 2.0 / ((n - 1) as f64).sqrt();
    let (cv, cr) = (spearman(&speed, &velocity), spearman(&extent, &radius));
    eprintln!("{n} phrases: speed ~ hand velocity {cv:.2}, extent ~ hand radius {cr:.2} (chance {chance:.2})");
    assert!(n >= 20, "only {n} phrases");
    assert!(
        cv > chance,
        "hand velocity does not follow the drawn speed: {cv:.2}"
    );
    assert!(
        cr > chance,
        "hand radius does not follow the drawn extent: {cr:.2}"
    );
}
