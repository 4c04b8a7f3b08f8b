//! The training workflow end to end on a tiny synthetic dataset: make-demo-data -> train ->
//! resume -> export -> synth, and the likelihood of a checkpoint equals that of its blob.

#[path = "../../tests/common/mod.rs"]
mod common;
use common::{exe, run_ok};
use std::path::Path;
use stylegestures::io::npy::write_npy;

/// A tiny model; lr 0.02 (20x the default) so that six steps move the couplings' output
/// layers far enough from zero for the pose masks to change the likelihood measurably.
fn tiny_config(dir: &Path, steps: u64) -> std::path::PathBuf {
    let p = dir.join("tiny.toml");
    std::fs::write(
        &p,
        format!("k = 2\nhidden = 8\nbatch_size = 4\nsteps = {steps}\nlr = 0.02\nwarmup = 10\nlog_every = 1\nval_every = 2\ncheckpoint_every = 2\nsample_every = 4\nprogress = false\n"),
    )
    .unwrap();
    p
}

/// Three 9 s files of the procedural demo speaker (no espeak-ng needed) in `data`.
fn tiny_demo_data(data: &Path) {
    run_ok(exe().arg("make-demo-data").arg(data).args([
        "--files",
        "3",
        "--seconds",
        "9",
        "--procedural",
    ]));
}

/// `stylegestures-train train --data DATA --out RUN --config CFG`.
fn train_cmd(data: &Path, run: &Path, cfg: &Path) -> std::process::Command {
    let mut c = exe();
    c.arg("train")
        .arg("--data")
        .arg(data)
        .arg("--out")
        .arg(run)
        .arg("--config")
        .arg(cfg);
    c
}

#[test]
fn demo_data_train_export_synth() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("demo");
    tiny_demo_data(&data);
    let cfg = tiny_config(dir.path(), 4);
    let run = dir.path().join("run");
    run_ok(&mut train_cmd(&data, &run, &cfg));
    assert!(run.join("checkpoint.sgtrain").exists() && run.join("data.json").exists());
    assert!(
        run.join("samples/step_0000004.bvh").exists(),
        "a sample of held-out speech was written"
    );
    let log = std::fs::read_to_string(run.join("log.jsonl")).unwrap();
    assert!(
        log.lines().any(|l| l.contains("val_nll")),
        "validation nll is logged"
    );
    // A second train without --resume refuses to clobber the run.
    let again = train_cmd(&data, &run, &cfg).output().unwrap();
    assert!(!again.status.success());
    // Resume to 6 steps.
    let cfg6 = tiny_config(dir.path(), 6);
    run_ok(train_cmd(&data, &run, &cfg6).arg("--resume"));

    let blob = dir.path().join("m.sgw");
    run_ok(exe().arg("export").arg(&run).arg("-o").arg(&blob).args([
        "--quant",
        "f32",
        "--temperature",
        "0.6",
    ]));
    // The exported blob synthesises (what `stylegestures synth --model` does; that binary is
    // the host crate's, tested in tests/cli.rs).
    let wav = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../examples/speech.wav"
    ));
    let bytes = std::fs::read(&blob).unwrap();
    let model = stylegestures::flow::synthesis::model(&bytes).unwrap();
    assert_eq!(
        model.default_temperature(),
        0.6,
        "export records --temperature"
    );
    let poses = stylegestures::flow::synthesis::synth_wav(&model, wav, 0, 1.0).unwrap();
    let text = stylegestures::flow::to_bvh::poses_to_bvh(&model, &poses).unwrap();
    let bvh = stylegestures::motion::bvh::Bvh::parse(&text).unwrap();
    assert_eq!(bvh.frames(), 81);

    // A numbered checkpoint exports too (its data.json is in the run folder above it), and
    // its blob is the one of the latest checkpoint when that is the same step.
    let numbered = run.join("checkpoints/step_0000006.sgtrain");
    assert!(numbered.exists(), "the last 3 checkpoints are kept");
    let from_numbered = dir.path().join("m6.sgw");
    run_ok(
        exe()
            .arg("export")
            .arg(&numbered)
            .arg("-o")
            .arg(&from_numbered)
            .args(["--quant", "f32", "--temperature", "0.6"]),
    );
    assert_eq!(std::fs::read(&from_numbered).unwrap(), bytes);

    // A failed export leaves an existing file untouched.
    let before = std::fs::read(&blob).unwrap();
    let bad = exe()
        .arg("export")
        .arg(dir.path().join("no-such-run"))
        .arg("-o")
        .arg(&blob)
        .output()
        .unwrap();
    assert!(!bad.status.success());
    assert_eq!(std::fs::read(&blob).unwrap(), before);

    // nll from the checkpoint (burn) equals nll from the exported blob (host f64).
    let (b, t, d, c) = (2usize, 7usize, 45usize, 927usize);
    let mut rng = stylegestures_runtime::rng::Pcg32::new(3);
    let mut spare = None;
    let x: Vec<f32> = (0..b * d * t).map(|_| rng.normal(&mut spare)).collect();
    let cond: Vec<f32> = (0..b * c * t).map(|_| rng.normal(&mut spare)).collect();
    let (xp, cp) = (dir.path().join("x.npy"), dir.path().join("c.npy"));
    write_npy(&xp, &[b, d, t], &x).unwrap();
    write_npy(&cp, &[b, c, t], &cond).unwrap();
    let parse = |s: String| -> Vec<f64> {
        let v: serde_json::Value = serde_json::from_str(&s).unwrap();
        v["nll"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect()
    };
    let from_ckpt = parse(run_ok(
        exe()
            .arg("nll")
            .arg("--model")
            .arg(&run)
            .arg("--x")
            .arg(&xp)
            .arg("--cond")
            .arg(&cp),
    ));
    let from_blob = parse(run_ok(
        exe()
            .arg("nll")
            .arg("--model")
            .arg(&blob)
            .arg("--x")
            .arg(&xp)
            .arg("--cond")
            .arg(&cp),
    ));
    assert_eq!(
        from_ckpt.len(),
        b,
        "one nll per sequence from the checkpoint"
    );
    assert_eq!(from_blob.len(), b, "one nll per sequence from the blob");
    for (a, bb) in from_ckpt.iter().zip(&from_blob) {
        assert!(((a - bb) / bb).abs() < 1e-4, "checkpoint {a} vs blob {bb}");
    }
    // X of the wrong pose width: an error naming the shapes, from both kinds of model.
    let x44: Vec<f32> = vec![0.1; b * 44 * t];
    write_npy(&xp, &[b, 44, t], &x44).unwrap();
    for m in [&run, &blob] {
        let out = exe()
            .arg("nll")
            .arg("--model")
            .arg(m)
            .arg("--x")
            .arg(&xp)
            .arg("--cond")
            .arg(&cp)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{}: {err}", m.display());
        assert!(
            !err.contains("panicked") && err.contains("45"),
            "{}: {err}",
            m.display()
        );
    }

    // A damaged checkpoint is an error, never a panic: sizes from the file are checked before
    // any arithmetic on them, and tensors against the dimensions.
    let ckpt = std::fs::read(run.join("checkpoint.sgtrain")).unwrap();
    use stylegestures_train::train::checkpoint::Checkpoint;
    Checkpoint::from_bytes(&ckpt).expect("the real one reads");
    let mut huge = ckpt.clone();
    huge[8..16].copy_from_slice(&u64::MAX.to_le_bytes());
    let e = Checkpoint::from_bytes(&huge)
        .err()
        .expect("a header length past the end");
    assert!(format!("{e:#}").contains("truncated"), "{e:#}");
    for n in (0..ckpt.len()).step_by(ckpt.len() / 40 + 1) {
        assert!(
            Checkpoint::from_bytes(&ckpt[..n]).is_err(),
            "cut to {n} bytes"
        );
    }
    // The header's JSON rewritten: a tensor length near usize::MAX, and a hidden size that the
    // tensors do not have.
    let hlen = u64::from_le_bytes(ckpt[8..16].try_into().unwrap()) as usize;
    let header: serde_json::Value = serde_json::from_slice(&ckpt[16..16 + hlen]).unwrap();
    let rewrite = |edit: &dyn Fn(&mut serde_json::Value)| -> Vec<u8> {
        let mut h = header.clone();
        edit(&mut h);
        let text = serde_json::to_vec(&h).unwrap();
        let mut out = ckpt[..8].to_vec();
        out.extend_from_slice(&(text.len() as u64).to_le_bytes());
        out.extend_from_slice(&text);
        out.extend_from_slice(&ckpt[16 + hlen..]);
        out
    };
    let long = rewrite(&|h| h["tensors"][0][1] = serde_json::json!(u64::MAX / 2));
    let e = Checkpoint::from_bytes(&long)
        .err()
        .expect("a tensor longer than the file");
    assert!(format!("{e:#}").contains("truncated (tensor"), "{e:#}");
    let wider = rewrite(&|h| h["hidden"] = serde_json::json!(9));
    let e = Checkpoint::from_bytes(&wider)
        .err()
        .expect("tensors of another hidden size");
    assert!(
        format!("{e:#}").contains("do not match its dimensions"),
        "{e:#}"
    );

    // heldout-nll with its defaults is the (masked) validation nll the run logged at its last
    // step, with --pose-dropout 0 the clean one; another seed gives other masks, reproducibly.
    let log = std::fs::read_to_string(run.join("log.jsonl")).unwrap();
    let logged = |key: &str| -> f64 {
        log.lines()
            .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
            .filter(|v| v["step"] == 6)
            .find_map(|v| v[key].as_f64())
            .unwrap_or_else(|| panic!("{key} at step 6"))
    };
    let (val_masked, val_clean) = (logged("val_nll"), logged("val_nll_clean"));
    let heldout = |extra: &[&str]| -> f64 {
        let s = run_ok(
            exe()
                .arg("heldout-nll")
                .arg(&run)
                .arg("--data")
                .arg(&data)
                .args(extra),
        );
        let v: serde_json::Value = serde_json::from_str(&s).unwrap();
        v["nll"].as_f64().unwrap()
    };
    let default = heldout(&[]);
    // The same computation on the same data and masks, so 1e-9 (JSON keeps an f64 exactly).
    assert!(
        ((default - val_masked) / val_masked).abs() < 1e-9,
        "heldout-nll {default} vs logged val_nll {val_masked}"
    );
    let clean = heldout(&["--pose-dropout", "0"]);
    assert!(
        ((clean - val_clean) / val_clean).abs() < 1e-9,
        "heldout-nll --pose-dropout 0: {clean} vs logged val_nll_clean {val_clean}"
    );
    // The masks must matter by far more than 1e-9, or these checks could not tell the masked
    // nll from the clean one: after six steps they move it by ~2e-5 relative.
    let differ = |a: f64, b: f64| ((a - b) / b).abs();
    eprintln!(
        "masked {default} clean {clean}: relative difference {:.2e}",
        differ(clean, default)
    );
    assert!(
        differ(clean, default) > 1e-6,
        "pose dropout changed the nll by only {:.1e} relative ({clean} vs {default})",
        differ(clean, default)
    );
    let other_seed = heldout(&["--seed", "5"]);
    assert!(other_seed.is_finite());
    eprintln!(
        "seed 5 {other_seed}: relative difference {:.2e}",
        differ(other_seed, default)
    );
    assert!(
        differ(other_seed, default) > 1e-7,
        "another mask seed changed the nll by only {:.1e} relative",
        differ(other_seed, default)
    );
    assert_eq!(other_seed, heldout(&["--seed", "5"]));
    let bad = exe()
        .arg("heldout-nll")
        .arg(&run)
        .arg("--data")
        .arg(dir.path().join("nowhere"))
        .output()
        .unwrap();
    assert!(!bad.status.success());
}

/// Look-ahead F from 0 (no future speech, latency of the front end only) to 20 (the
/// reference's second) trains, exports, records F in the blob and synthesises every frame.
#[test]
fn every_lookahead_from_0_to_20_trains_exports_and_synthesises() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("demo");
    tiny_demo_data(&data);
    let wav = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../examples/speech.wav"
    ));
    for f in [0usize, 7, 20] {
        let cfg = dir.path().join(format!("f{f}.toml"));
        std::fs::write(
            &cfg,
            format!("k = 1\nhidden = 4\nbatch_size = 2\nsteps = 2\nlookahead = {f}\nlog_every = 1\nval_every = 2\nprogress = false\n"),
        )
        .unwrap();
        let run = dir.path().join(format!("run{f}"));
        run_ok(&mut train_cmd(&data, &run, &cfg));
        let blob = dir.path().join(format!("f{f}.sgw"));
        run_ok(exe().arg("export").arg(&run).arg("-o").arg(&blob));
        let bytes = std::fs::read(&blob).unwrap();
        let model = stylegestures::flow::synthesis::model(&bytes).unwrap();
        assert_eq!(model.sizes().lookahead, f, "the blob records F");
        let latency = stylegestures::flow::stream::latency_s(&model);
        let want = (f as f64 + 1.0) * 0.05 + 1024.0 / 16000.0;
        assert!(
            (latency - want).abs() < 1e-9,
            "F {f}: latency {latency} s, want {want}"
        );
        let poses = stylegestures::flow::synthesis::synth_wav(&model, wav, 0, 1.0).unwrap();
        assert_eq!(
            poses.frames(),
            81,
            "F {f}: one pose per 50 ms of the 4 s of speech"
        );
        assert!(poses.features.iter().all(|v| v.is_finite()));
    }
}

/// `style = "height"` trains a model whose control has the style channel after the mel
/// bands; the blob records it with the training quantiles, and synthesis follows the value.
#[test]
fn a_style_model_trains_exports_and_is_steered() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("demo");
    tiny_demo_data(&data);
    let cfg = dir.path().join("style.toml");
    std::fs::write(
        &cfg,
        "k = 1\nhidden = 4\nbatch_size = 2\nsteps = 2\nstyle = \"height\"\nlog_every = 1\nval_every = 2\nprogress = false\n",
    )
    .unwrap();
    let run = dir.path().join("run");
    run_ok(&mut train_cmd(&data, &run, &cfg));
    let blob = dir.path().join("style.sgw");
    run_ok(exe().arg("export").arg(&run).arg("-o").arg(&blob));
    let bytes = std::fs::read(&blob).unwrap();
    let model = stylegestures::flow::synthesis::model(&bytes).unwrap();
    assert_eq!(model.sizes().control, 28, "27 mel bands and the style");
    let style = model.style().expect("the blob records the style channel");
    assert_eq!(style.kind, stylegestures_weights::StyleKind::Height);
    let q = style.quantiles.expect("and the training quantiles");
    assert!(q.windows(2).all(|w| w[0] <= w[1]) && q[20] > q[0], "{q:?}");
    // The demo speaker's right hand moves up and down: its height spreads.
    let wav = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../examples/speech.wav"
    ));
    let audio = stylegestures::audio::read_wav(wav).unwrap();
    let synth = |q: f32| {
        let s = stylegestures::flow::synthesis::StyleInput::Quantile(q);
        stylegestures::flow::synthesis::synth_audio_progress(
            &model,
            &audio,
            0,
            1.0,
            Some(&s),
            &mut |_, _| {},
        )
        .unwrap()
        .features
    };
    assert_ne!(synth(0.15), synth(0.85), "the style value reaches the flow");
}
