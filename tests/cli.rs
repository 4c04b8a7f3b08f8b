//! The command line end to end: synth from WAVs as users have them, the exact raw mode,
//! features, inspect, bench, and clear errors for bad input.

mod common;
use common::*;
use std::path::{Path, PathBuf};
use stylegestures::audio::{read_wav, Audio};
use stylegestures::io::npy::{read_npy, write_npy};

/// `import-torch` of the fixture model in `model_dir` to `blob`.
fn import_via_cli(model_dir: &Path, blob: &Path) {
    run_ok(
        exe()
            .arg("import-torch")
            .arg(model_dir.join("state_dict.pth"))
            .arg("--hparams")
            .arg(model_dir.join("config.json"))
            .arg("-o")
            .arg(blob)
            .args(["--sample-rate", "16000"]),
    );
}

fn bvh_frames(path: &Path) -> usize {
    let text = std::fs::read_to_string(path).unwrap();
    let bvh = stylegestures::motion::bvh::Bvh::parse(&text).unwrap();
    bvh.frames()
}

fn speech() -> Audio {
    read_wav(&Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/speech.wav")).unwrap()
}

/// Writes `audio` with the given format and channel count.
fn write_wav(path: &Path, audio: &Audio, bits: u16, float: bool, channels: u16) {
    let spec = hound::WavSpec {
        channels,
        sample_rate: audio.sample_rate,
        bits_per_sample: bits,
        sample_format: if float {
            hound::SampleFormat::Float
        } else {
            hound::SampleFormat::Int
        },
    };
    let mut w = hound::WavWriter::create(path, spec).unwrap();
    for &s in &audio.samples {
        for _ in 0..channels {
            if float {
                w.write_sample(s).unwrap();
            } else {
                let max = (1i64 << (bits - 1)) as f32;
                w.write_sample((s * max).clamp(-max, max - 1.0) as i32)
                    .unwrap();
            }
        }
    }
    w.finalize().unwrap();
}

#[test]
fn synth_bundled_model_one_frame_per_50ms() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.bvh");
    let wav = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/speech.wav");
    run_ok(exe().arg("synth").arg(&wav).arg("-o").arg(&out));
    let a = speech();
    assert_eq!(
        bvh_frames(&out),
        1 + a.samples.len() / 800,
        "one frame per 50 ms, last second kept"
    );
    // Same seed, same motion; another seed, other motion.
    let out2 = dir.path().join("out2.bvh");
    let out3 = dir.path().join("out3.bvh");
    run_ok(exe().arg("synth").arg(&wav).arg("-o").arg(&out2));
    run_ok(
        exe()
            .arg("synth")
            .arg(&wav)
            .arg("-o")
            .arg(&out3)
            .args(["--seed", "7"]),
    );
    let (t1, t2, t3) = (
        std::fs::read(&out).unwrap(),
        std::fs::read(&out2).unwrap(),
        std::fs::read(&out3).unwrap(),
    );
    assert_eq!(t1, t2);
    assert_ne!(t1, t3);
}

#[test]
fn synth_accepts_wavs_as_users_have_them() {
    let dir = tempfile::tempdir().unwrap();
    let base = speech();
    let cases: [(u16, bool, u16, u32); 7] = [
        (16, false, 1, 16000),
        (24, false, 1, 16000),
        (32, false, 1, 16000),
        (32, true, 1, 16000),
        (16, false, 2, 16000),
        (16, false, 1, 22050),
        (24, false, 2, 48000),
    ];
    for (bits, float, ch, rate) in cases {
        let audio = Audio {
            sample_rate: rate,
            samples: stylegestures::audio::resample(&base.samples, base.sample_rate, rate),
        };
        let wav = dir
            .path()
            .join(format!("in_{bits}_{float}_{ch}_{rate}.wav"));
        write_wav(&wav, &audio, bits, float, ch);
        let out = dir.path().join("out.bvh");
        run_ok(exe().arg("synth").arg(&wav).arg("-o").arg(&out));
        let at_model_rate = (audio.samples.len() as f64 * 16000.0 / rate as f64).round() as usize;
        let frames = bvh_frames(&out);
        assert_eq!(
            frames,
            1 + at_model_rate / 800,
            "{bits}-bit float={float} ch={ch} {rate} Hz"
        );
        // 4 s of speech at 20 fps
        assert!((frames as i64 - 81).abs() <= 1);
    }
}

#[cfg(unix)]
#[test]
fn a_file_size_limit_is_a_clear_error_and_keeps_the_last_output() {
    // With `ulimit -f` below the BVH's size the write fails (EFBIG, SIGXFSZ caught): synth
    // says which file and why, and the previous output is untouched.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.bvh");
    let wav = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/speech.wav");
    run_ok(exe().arg("synth").arg(&wav).arg("-o").arg(&out));
    let before = std::fs::read(&out).unwrap();
    assert!(before.len() > 32 * 1024, "the BVH is larger than the limit");
    let res = std::process::Command::new("sh")
        .arg("-c")
        .arg("ulimit -f 32 && exec \"$0\" synth \"$1\" -o \"$2\" --seed 3")
        .arg(exe().get_program())
        .arg(&wav)
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&res.stderr);
    assert!(!res.status.success(), "synth succeeded past the limit");
    assert_eq!(
        res.status.code(),
        Some(1),
        "an error exit, not a signal: {err}"
    );
    assert!(
        err.contains("out.bvh: cannot write") && err.contains("File too large"),
        "names the file and the cause: {err}"
    );
    assert_eq!(
        std::fs::read(&out).unwrap(),
        before,
        "the old output changed"
    );
    assert!(!std::fs::read_dir(dir.path()).unwrap().any(|e| e
        .unwrap()
        .file_name()
        .to_string_lossy()
        .ends_with(".tmp")));
}

#[test]
fn bad_input_gives_one_line_error_and_no_output() {
    let dir = tempfile::tempdir().unwrap();
    let text = dir.path().join("notes.wav");
    std::fs::write(&text, "this is not audio\n").unwrap();
    let empty = dir.path().join("empty.wav");
    write_wav(
        &empty,
        &Audio {
            sample_rate: 16000,
            samples: vec![],
        },
        16,
        false,
        1,
    );
    let truncated = dir.path().join("truncated.wav");
    write_wav(&truncated, &speech(), 16, false, 1);
    let bytes = std::fs::read(&truncated).unwrap();
    std::fs::write(&truncated, &bytes[..bytes.len() / 2]).unwrap();
    let missing = dir.path().join("missing.wav");
    for (input, problem) in [
        (&missing, "cannot open"),
        (&text, "WAV"),
        (&empty, "no audio"),
        (&truncated, "truncated"),
    ] {
        let out = dir.path().join("out.bvh");
        let res = exe()
            .arg("synth")
            .arg(input)
            .arg("-o")
            .arg(&out)
            .output()
            .unwrap();
        assert!(!res.status.success(), "{}", input.display());
        let err = String::from_utf8_lossy(&res.stderr);
        assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
        assert!(
            err.contains(&*input.display().to_string()),
            "names the file: {err}"
        );
        assert!(
            err.contains(problem),
            "says what is wrong ({problem}): {err}"
        );
        assert!(!out.exists(), "no partial output for {}", input.display());
        let leftovers: Vec<PathBuf> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect();
        assert!(leftovers
            .iter()
            .all(|p| !p.to_string_lossy().ends_with(".tmp")));
    }
}

#[test]
fn import_then_raw_synth_reproduces_reference() {
    let dir = tempfile::tempdir().unwrap();
    for name in ["small_lstm", "small_gru"] {
        let m = model_dir(name);
        let blob = dir.path().join(format!("{name}.sgw"));
        import_via_cli(&m, &blob);
        let fx = npz(name, "fixture_b_reverse.npz");
        for b in 0..2 {
            let c = dir.path().join("c.npy");
            let z = dir.path().join("z.npy");
            let raw = dir.path().join("raw.npy");
            let control = control_item(&fx, b);
            let latents = z_item(&fx, b);
            write_npy(&c, &control.shape, &control.data).unwrap();
            write_npy(&z, &latents.shape, &latents.data).unwrap();
            run_ok(
                exe()
                    .arg("synth")
                    .arg("--model")
                    .arg(&blob)
                    .arg("--control-npy")
                    .arg(&c)
                    .arg("--z-npy")
                    .arg(&z)
                    .arg("--raw-out")
                    .arg(&raw),
            );
            let poses = read_npy(&raw).unwrap();
            assert_eq!(poses.shape, vec![35, 45]);
            let err = max_abs_diff(&poses.data[5 * 45..], &sampled_item(&fx, b));
            assert!(err <= 1e-4, "{name} item {b}: {err}");
        }
    }
}

#[test]
fn features_match_librosa_reference() {
    let dir = tempfile::tempdir().unwrap();
    let mel = fixtures().join("melref");
    for pad in ["constant", "reflect"] {
        let out = dir.path().join("mel.npy");
        run_ok(
            exe()
                .arg("features")
                .arg(mel.join("arctic_a0007.wav"))
                .arg("-o")
                .arg(&out)
                .args(["--pad", pad]),
        );
        let ours = read_npy(&out).unwrap();
        let reference = read_npy(&mel.join(format!("arctic_a0007.{pad}.logmel.npy"))).unwrap();
        assert_eq!(ours.shape, reference.shape);
        let err = max_abs_diff(&ours.data, &reference.data);
        assert!(err <= 1e-4, "{pad}: {err}");
    }
}

#[test]
fn inspect_and_bench_report_the_model() {
    let text = run_ok(
        exe()
            .args(["inspect"])
            .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("models/default.sgw")),
    );
    assert!(
        text.contains("flow_steps") && text.contains("features.pad"),
        "{text}"
    );
    let temperature =
        stylegestures::flow::synthesis::model(stylegestures::flow::synthesis::DEFAULT_MODEL)
            .unwrap()
            .default_temperature();
    assert!(
        text.contains(&format!("default_temperature      {temperature}\n")),
        "inspect shows the blob's default temperature: {text}"
    );
    // The algorithmic latency from the blob's look-ahead and front end: F hops, half the FFT
    // window (frames are centred) and one hop of input.
    let m = stylegestures::flow::synthesis::model(stylegestures::flow::synthesis::DEFAULT_MODEL)
        .unwrap();
    let (mel, f) = (m.mel_config(), m.sizes().lookahead);
    let (hop, half_window) = (mel.hop as f64, (mel.n_fft / 2) as f64);
    let want_ms = (f as f64 * hop + half_window + hop) * 1000.0 / mel.sample_rate as f64;
    let shown = text
        .lines()
        .find_map(|l| l.strip_prefix("algorithmic_latency_ms"))
        .expect("inspect shows the latency")
        .trim();
    assert!(
        (shown.parse::<f64>().unwrap() - want_ms).abs() <= 0.05, // shown to 0.1 ms
        "{shown} vs {want_ms}"
    );
    let coupling =
        match stylegestures::flow::synthesis::model(stylegestures::flow::synthesis::DEFAULT_MODEL)
            .unwrap()
            .blob()
            .coupling
        {
            stylegestures_weights::CouplingScale::Sigmoid => "sigmoid(h + 2)".to_string(),
            stylegestures_weights::CouplingScale::Exp { bound } => format!("exp({bound} tanh"),
        };
    assert!(
        text.contains(&format!("coupling_scale           {coupling}")),
        "inspect shows the coupling scale: {text}"
    );
    let json = run_ok(exe().args([
        "bench",
        "--frames",
        "20",
        "--seconds",
        "0",
        "--warmup",
        "2",
        "--json",
    ]));
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(
        v["frames"], 20,
        "--seconds 0 times exactly --frames: {json}"
    );
    for k in [
        "per_frame_ms_median",
        "real_time_factor",
        "arena_bytes",
        "weights_bytes",
        "read_floor_ms",
        "read_gb_per_s",
    ] {
        assert!(v[k].as_f64().is_some_and(|x| x > 0.0), "{k} in {json}");
    }
    // The front end alone, under its own input name.
    let front = run_ok(exe().args([
        "bench",
        "--input",
        "front-end",
        "--frames",
        "20",
        "--seconds",
        "0",
        "--warmup",
        "2",
        "--json",
    ]));
    let f: serde_json::Value = serde_json::from_str(&front).unwrap();
    assert_eq!(f["input"], "front-end", "{front}");
    assert!(
        f["per_frame_ms_median"].as_f64().is_some_and(|x| x > 0.0),
        "{front}"
    );
    // A random model of a reference size, on every kernel variant: one object each.
    let json = run_ok(exe().args([
        "bench",
        "--preset",
        "small",
        "--quant",
        "f16",
        "--kernels",
        "all",
        "--frames",
        "5",
        "--seconds",
        "0",
        "--warmup",
        "1",
        "--json",
    ]));
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    let runs = v.as_array().expect("an array with --kernels all");
    let names: Vec<_> = stylegestures_runtime::Kernels::available()
        .map(|k| k.name())
        .collect();
    assert_eq!(runs.len(), names.len(), "{json}");
    for (r, name) in runs.iter().zip(&names) {
        assert_eq!(r["kernels"], *name);
        assert_eq!(
            (r["flow_steps"].as_u64(), r["hidden"].as_u64()),
            (Some(4), Some(64))
        );
        assert_eq!(r["weights"], "f16");
    }
    // --seconds keeps timing past --frames until the timed frames add up to it (a frame of
    // the bundled model takes well under 0.1 s, so two cannot fill 0.2 s).
    let json = run_ok(exe().args(["bench", "--frames", "2", "--seconds", "0.2", "--json"]));
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert!(v["frames"].as_u64().is_some_and(|n| n > 2), "{json}");
    for (arg, says) in [
        ("--seconds=-1", "--seconds -1"),
        ("--frames=0", "--frames 0"),
    ] {
        let err = exe().args(["bench", arg]).output().unwrap();
        assert!(!err.status.success(), "{arg}");
        let msg = String::from_utf8_lossy(&err.stderr);
        assert!(msg.contains(says), "{arg}: {msg}");
    }
    let err = exe()
        .args(["bench", "--kernels", "sse9", "--frames", "2"])
        .output()
        .unwrap();
    assert!(!err.status.success());
    let msg = String::from_utf8_lossy(&err.stderr);
    assert!(
        msg.contains("--kernels sse9: not available") && msg.contains("scalar"),
        "{msg}"
    );
}

#[test]
fn a_closed_stdout_ends_quietly_not_in_a_panic() {
    // `stylegestures bench --kernels all | head -1`: the reader is gone before the output.
    let mut child = exe()
        .args([
            "bench",
            "--kernels",
            "all",
            "--frames",
            "5",
            "--seconds",
            "0",
            "--warmup",
            "1",
        ])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_eq!(out.status.code(), Some(141), "{stderr}");
}

#[test]
fn nll_command_matches_reference() {
    let dir = tempfile::tempdir().unwrap();
    let m = model_dir("small_gru");
    let blob = dir.path().join("m.sgw");
    import_via_cli(&m, &blob);
    let fx = npz("small_gru", "fixture_a_forward.npz");
    let (x, c) = (dir.path().join("x.npy"), dir.path().join("c.npy"));
    write_npy(&x, &fx["x"].shape, &fx["x"].data).unwrap();
    write_npy(&c, &fx["cond"].shape, &fx["cond"].data).unwrap();
    let out = run_ok(
        exe()
            .arg("nll")
            .arg("--model")
            .arg(&blob)
            .arg("--x")
            .arg(&x)
            .arg("--cond")
            .arg(&c),
    );
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let nll: Vec<f64> = v["nll"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!(nll.len(), 3);
    for (o, r) in nll.iter().zip(&fx["nll"].data) {
        assert!(((o - *r as f64) / *r as f64).abs() <= 1e-4);
    }
}

#[test]
fn training_commands_are_handed_to_the_training_binary() {
    // With the training binary given (here `echo`, which prints what it was handed), every
    // training invocation reaches it with its arguments, unchanged.
    for args in [
        &["train", "--data", "d", "--out", "r"][..],
        &["make-demo-data", "d", "--files", "2"],
        &["export", "r", "-o", "m.sgw"],
        &["heldout-nll", "r", "--data", "d"],
        &["bench", "--train", "--train-steps", "2"],
    ] {
        let out = run_ok(exe().env("STYLEGESTURES_TRAIN_EXE", "echo").args(args));
        assert_eq!(out.trim(), args.join(" "));
    }
    // `nll` of a run folder is the training binary's; of a blob, this one's.
    let run = tempfile::tempdir().unwrap();
    let run_arg = run.path().to_str().unwrap();
    let out = run_ok(
        exe()
            .env("STYLEGESTURES_TRAIN_EXE", "echo")
            .args(["nll", "--model", run_arg, "--x", "x.npy", "--cond", "c.npy"]),
    );
    assert!(out.starts_with("nll --model"), "{out}");
    // Without it: a clear error that says how to build it, and no panic.
    let missing = exe()
        .env("STYLEGESTURES_TRAIN_EXE", run.path().join("no-such-binary"))
        .args(["train", "--data", "d", "--out", "r"])
        .output()
        .unwrap();
    assert_eq!(missing.status.code(), Some(2));
    let err = String::from_utf8_lossy(&missing.stderr);
    assert!(
        err.contains("cargo build --release -p stylegestures-train"),
        "{err}"
    );
}

#[test]
fn evaluate_scores_speech_with_pauses_and_refuses_without_any() {
    // [3 s quiet, speech, 3 s quiet, speech, 3 s quiet]: pause frames 0.75 s from speech exist.
    let s = speech();
    let quiet = vec![0.0005f32; 3 * s.sample_rate as usize];
    let mut samples = quiet.clone();
    for _ in 0..2 {
        samples.extend_from_slice(&s.samples);
        samples.extend_from_slice(&quiet);
    }
    let dir = tempfile::tempdir().unwrap();
    let wav = dir.path().join("paused.wav");
    stylegestures::audio::write_wav_i16(
        &wav,
        &Audio {
            sample_rate: s.sample_rate,
            samples,
        },
    )
    .unwrap();
    let json = run_ok(
        exe()
            .args(["evaluate", "--seeds", "2", "--json", "--wav"])
            .arg(&wav),
    );
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    let ratios = v[0]["model"].as_array().unwrap();
    assert_eq!(ratios.len(), 2);
    assert!(ratios.iter().all(|r| r.as_f64().unwrap() > 0.0));
    assert!(v[0]["ground_truth"].is_null());
    // Speech without pauses has no ratio: an error naming the file, not a number.
    let plain = dir.path().join("plain.wav");
    stylegestures::audio::write_wav_i16(&plain, &s).unwrap();
    let out = exe()
        .arg("evaluate")
        .arg("--wav")
        .arg(&plain)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("plain.wav") && err.contains("too few"),
        "{err}"
    );
    // Nothing to score: a usage error.
    assert!(!exe().arg("evaluate").output().unwrap().status.success());
}

/// `upgrade` rewrites an older blob in today's format: aligned payloads, the same weights, the
/// same motion; a file that is not a blob is a one-line error and no output.
#[test]
fn upgrade_rewrites_an_old_blob_with_the_same_motion() {
    let tmp = tempfile::tempdir().unwrap();
    let mut blob =
        stylegestures_weights::Blob::from_bytes(stylegestures::flow::synthesis::DEFAULT_MODEL)
            .unwrap();
    // Format 4 has no start pose (version 6's section).
    blob.version = 4;
    blob.start_pose = None;
    let old = tmp.path().join("old.sgw");
    std::fs::write(&old, blob.to_vec().unwrap()).unwrap();
    let new = tmp.path().join("new.sgw");
    run_ok(exe().arg("upgrade").arg(&old).arg("-o").arg(&new));
    let bytes = std::fs::read(&new).unwrap();
    let upgraded = stylegestures_weights::Blob::from_bytes(&bytes).unwrap();
    assert_eq!(upgraded.version, stylegestures_weights::FORMAT_VERSION);
    let text = run_ok(exe().arg("inspect").arg(&new));
    assert!(text.contains("aligned_payloads         true"), "{text}");
    let text = run_ok(exe().arg("inspect").arg(&old));
    assert!(text.contains("aligned_payloads         false"), "{text}");
    let wav = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/speech.wav");
    let motion = |model: &Path, out: &str| {
        let path = tmp.path().join(out);
        run_ok(
            exe()
                .arg("synth")
                .arg(&wav)
                .arg("--model")
                .arg(model)
                .arg("-o")
                .arg(&path),
        );
        std::fs::read(path).unwrap()
    };
    assert_eq!(
        motion(&old, "old.bvh"),
        motion(&new, "new.bvh"),
        "the same motion"
    );

    let not_a_blob = tmp.path().join("speech.sgw");
    std::fs::copy(&wav, &not_a_blob).unwrap();
    let out = exe()
        .arg("upgrade")
        .arg(&not_a_blob)
        .arg("-o")
        .arg(tmp.path().join("x.sgw"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success()
            && err.contains("speech.sgw")
            && err.contains("not a stylegestures weight blob"),
        "{err}"
    );
    assert!(!tmp.path().join("x.sgw").exists());
}

/// `upgrade --start-pose-from` records another blob's start pose, only from a model with the
/// same pose features and scalers; the weights and everything else stay.
#[test]
fn upgrade_takes_a_start_pose_only_from_a_model_of_the_same_data() {
    let tmp = tempfile::tempdir().unwrap();
    let default = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/default.sgw");
    let mut plain =
        stylegestures_weights::Blob::from_bytes(stylegestures::flow::synthesis::DEFAULT_MODEL)
            .unwrap();
    plain.start_pose = None;
    let old = tmp.path().join("plain.sgw");
    std::fs::write(&old, plain.to_vec().unwrap()).unwrap();
    let new = tmp.path().join("started.sgw");
    run_ok(
        exe()
            .arg("upgrade")
            .arg(&old)
            .arg("-o")
            .arg(&new)
            .arg("--start-pose-from")
            .arg(&default),
    );
    let bytes = std::fs::read(&new).unwrap();
    assert_eq!(
        bytes,
        stylegestures::flow::synthesis::DEFAULT_MODEL,
        "the bundled model again, bit for bit"
    );
    let text = run_ok(exe().arg("inspect").arg(&new));
    assert!(text.contains("start_pose               recorded"), "{text}");

    // Another model's scalers: refused, naming both files, and nothing written.
    let fixture = tmp.path().join("fixture.sgw");
    std::fs::write(
        &fixture,
        import_fixture("small_lstm", stylegestures::flow::export::Quant::F32),
    )
    .unwrap();
    let out = exe()
        .arg("upgrade")
        .arg(&fixture)
        .arg("-o")
        .arg(tmp.path().join("x.sgw"))
        .arg("--start-pose-from")
        .arg(&default)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success()
            && err.contains("fixture.sgw")
            && err.contains("default.sgw")
            && err.contains("other pose features or pose scalers"),
        "{err}"
    );
    assert!(!tmp.path().join("x.sgw").exists());
}
