//! Training survives faults: killed with SIGKILL at random moments (checkpoint writes
//! included) and resumed, it logs exactly the losses of an uninterrupted run; with the file
//! size limited (`ulimit -f`), `train` and `export` stop with a clear error and leave the
//! previous checkpoint or output file as it was.
//!
//! `STYLEGESTURES_KILLS=N` sets the number of kills (default 20, the short form CI runs).
#![cfg(unix)]

#[path = "../../tests/common/mod.rs"]
mod common;
use common::{exe, run_ok};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;
use stylegestures_runtime::rng::Pcg32;
use stylegestures_train::train::checkpoint::Checkpoint;

const STEPS: u64 = 40;

fn demo_data(dir: &Path) -> PathBuf {
    let data = dir.join("demo");
    run_ok(exe().arg("make-demo-data").arg(&data).args([
        "--files",
        "3",
        "--seconds",
        "9",
        "--procedural",
    ]));
    data
}

/// A tiny model that checkpoints every step, so that many kills land in a checkpoint write.
fn config(dir: &Path) -> PathBuf {
    let p = dir.join("tiny.toml");
    std::fs::write(
        &p,
        format!(
            "k = 2\nhidden = 8\nbatch_size = 4\nsteps = {STEPS}\nwarmup = 10\nlog_every = 1\n\
             val_every = 5\ncheckpoint_every = 1\nkeep_checkpoints = 3\nsample_every = 0\n\
             progress = false\n"
        ),
    )
    .unwrap();
    p
}

fn train_cmd(data: &Path, run: &Path, cfg: &Path) -> Command {
    let mut c = exe();
    c.arg("train")
        .arg("--data")
        .arg(data)
        .arg("--out")
        .arg(run)
        .arg("--config")
        .arg(cfg)
        .stdout(Stdio::null())
        .stderr(Stdio::null());
    c
}

/// Every logged training loss and validation nll, by step; a step logged twice is an error.
fn logged(run: &Path) -> (BTreeMap<u64, f64>, BTreeMap<u64, f64>) {
    let text = std::fs::read_to_string(run.join("log.jsonl")).unwrap();
    let (mut losses, mut vals) = (BTreeMap::new(), BTreeMap::new());
    for line in text.lines() {
        let v: serde_json::Value = serde_json::from_str(line)
            .unwrap_or_else(|e| panic!("a broken log line {line:?}: {e}"));
        let step = v["step"].as_u64().unwrap();
        for (key, map) in [("loss", &mut losses), ("val_nll", &mut vals)] {
            if let Some(x) = v[key].as_f64() {
                assert!(
                    map.insert(step, x).is_none(),
                    "step {step}: {key} logged twice"
                );
            }
        }
    }
    (losses, vals)
}

/// How many temporary files (an atomic write under way, or cut short) the run folder holds.
fn temporaries(run: &Path) -> usize {
    [run.to_path_buf(), run.join("checkpoints")]
        .iter()
        .filter_map(|d| std::fs::read_dir(d).ok())
        .flatten()
        .filter(|e| {
            e.as_ref()
                .is_ok_and(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
        })
        .count()
}

#[test]
fn killed_and_resumed_training_equals_an_uninterrupted_run() {
    let kills: usize = std::env::var("STYLEGESTURES_KILLS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(20);
    let dir = tempfile::tempdir().unwrap();
    let data = demo_data(dir.path());
    let cfg = config(dir.path());

    let reference = dir.path().join("reference");
    let t0 = Instant::now();
    assert!(train_cmd(&data, &reference, &cfg)
        .status()
        .unwrap()
        .success());
    let full_run = t0.elapsed();
    let (want_losses, want_vals) = logged(&reference);
    assert_eq!(want_losses.len() as u64, STEPS);

    // Kill at a random moment of a run's life, resume, again, until `kills` kills landed;
    // then let it finish.
    let run = dir.path().join("killed");
    let mut rng = Pcg32::new(2026);
    let (mut landed, mut mid_write, mut attempts) = (0, 0, 0);
    while landed < kills {
        attempts += 1;
        assert!(attempts < 20 * kills + 100, "kills keep missing the run");
        let mut child = train_cmd(&data, &run, &cfg)
            .arg("--resume")
            .spawn()
            .unwrap();
        let started = Instant::now();
        if attempts % 2 == 0 {
            // A random moment.
            std::thread::sleep(full_run.mul_f64(rng.next_u32() as f64 / u32::MAX as f64));
        } else {
            // While a checkpoint is being written: as soon as its temporary file appears.
            let skip = rng.next_u32() % 10;
            let mut seen = 0;
            while started.elapsed() < full_run && child.try_wait().unwrap().is_none() {
                if temporaries(&run) > 0 {
                    seen += 1;
                    if seen > skip {
                        break;
                    }
                    while temporaries(&run) > 0 {}
                }
            }
        }
        if child.try_wait().unwrap().is_some() {
            // It finished first: start over, so later kills still land mid-run.
            std::fs::remove_dir_all(&run).unwrap();
            continue;
        }
        child.kill().unwrap(); // SIGKILL
        child.wait().unwrap();
        landed += 1;
        mid_write += usize::from(temporaries(&run) > 0);
    }
    let status = train_cmd(&data, &run, &cfg)
        .arg("--resume")
        .status()
        .unwrap();
    assert!(status.success(), "the last resume failed");
    eprintln!(
        "{landed} kills landed ({attempts} tries), {mid_write} left a checkpoint half-written; \
         an uninterrupted run takes {full_run:?}"
    );

    let (losses, vals) = logged(&run);
    assert_eq!(
        losses, want_losses,
        "losses differ from the uninterrupted run"
    );
    assert_eq!(
        vals, want_vals,
        "validations differ from the uninterrupted run"
    );
    // The final state: the same parameters, random state and step (the optimiser record's
    // byte order is burn's own, so the files are compared by content, not byte for byte).
    let load = |r: &Path| Checkpoint::load(&r.join("checkpoint.sgtrain")).unwrap();
    let (got, want) = (load(&run), load(&reference));
    assert_eq!(got.step, want.step);
    assert_eq!(got.rng, want.rng, "the random state differs");
    assert!(got.params == want.params, "the final parameters differ");
    assert_eq!(got.initialised, want.initialised);
    // The numbered checkpoints: the last 3, and no temporary file left behind.
    let names: Vec<String> = std::fs::read_dir(run.join("checkpoints"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect::<std::collections::BTreeSet<_>>()
        .into_iter()
        .collect();
    assert_eq!(
        names,
        [
            "step_0000038.sgtrain",
            "step_0000039.sgtrain",
            "step_0000040.sgtrain"
        ]
    );
    assert_eq!(temporaries(&run), 0, "temporary files left behind");
    assert!(
        mid_write >= kills / 4,
        "only {mid_write} of {landed} kills landed in a checkpoint write"
    );
}

/// Runs `cmd` under `ulimit -f` (in the shell's blocks) and returns its stderr.
fn under_file_limit(blocks: u64, cmd: &Command) -> (bool, String) {
    let mut line = String::new();
    for a in std::iter::once(cmd.get_program()).chain(cmd.get_args()) {
        line.push_str(" '");
        line.push_str(&a.to_string_lossy().replace('\'', r"'\''"));
        line.push('\'');
    }
    let out = Command::new("sh")
        .arg("-c")
        .arg(format!("ulimit -f {blocks} && exec{line}"))
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn a_file_size_limit_is_a_clear_error_and_keeps_the_last_files() {
    let dir = tempfile::tempdir().unwrap();
    let data = demo_data(dir.path());
    let cfg = config(dir.path());
    let run = dir.path().join("run");
    let mut short = train_cmd(&data, &run, &cfg);
    short.arg("--steps").arg("3");
    assert!(short.status().unwrap().success());
    let ckpt = run.join("checkpoint.sgtrain");
    let before = std::fs::read(&ckpt).unwrap();
    assert!(
        before.len() > 64 * 1024,
        "the checkpoint is larger than the limit"
    );

    // 64 blocks (32 or 64 KiB, by the shell): the log fits, a checkpoint does not.
    let (ok, err) = under_file_limit(64, train_cmd(&data, &run, &cfg).arg("--resume"));
    assert!(!ok, "train succeeded past the file size limit");
    assert!(
        err.contains("checkpoint.sgtrain: cannot write") && err.contains("File too large"),
        "train's error names the file and the cause: {err}"
    );
    assert_eq!(
        std::fs::read(&ckpt).unwrap(),
        before,
        "the checkpoint changed"
    );

    let blob = dir.path().join("m.sgw");
    run_ok(
        exe()
            .arg("export")
            .arg(&run)
            .arg("-o")
            .arg(&blob)
            .args(["--quant", "f32"]),
    );
    let blob_before = std::fs::read(&blob).unwrap();
    assert!(blob_before.len() > 64 * 1024);
    let mut export = exe();
    export
        .arg("export")
        .arg(&run)
        .arg("-o")
        .arg(&blob)
        .args(["--quant", "f32"]);
    let (ok, err) = under_file_limit(64, &export);
    assert!(!ok, "export succeeded past the file size limit");
    assert!(
        err.contains("m.sgw: cannot write") && err.contains("File too large"),
        "export's error names the file and the cause: {err}"
    );
    assert_eq!(
        std::fs::read(&blob).unwrap(),
        blob_before,
        "the blob changed"
    );
    let leftovers: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");
}
