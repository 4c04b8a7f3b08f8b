//! The bad-input table of docs/bad-input.md, training commands: a training checkpoint
//! (`export`) and a config TOML (`train --config`), each with every fault (missing, empty,
//! truncated, wrong type, absurd sizes, NaN, wrong shapes): exit code 1, one line on stderr
//! naming the file, no output (blob or run folder) left behind, and the message the table
//! shows (`STYLEGESTURES_BLESS=1` rewrites the table). Host commands: tests/bad_input.rs.

#[path = "../../tests/common/mod.rs"]
mod common;
use common::{exe, root, run_ok};
#[path = "../../tests/common/bad_input_table.rs"]
mod bad_input_table;
use bad_input_table::{check_doc_section, normalise, table};
use std::path::{Path, PathBuf};
use std::process::Command;

struct Case {
    input: &'static str,
    fault: &'static str,
    file: PathBuf,
    command: Command,
    out: PathBuf,
}

fn write(path: &Path, bytes: impl AsRef<[u8]>) -> PathBuf {
    std::fs::write(path, bytes).unwrap();
    path.to_path_buf()
}

const TINY: &str = "k = 2\nhidden = 8\nbatch_size = 4\nsteps = 2\nwarmup = 1\nval_every = 0\n\
                    sample_every = 0\nprogress = false\n";

/// A checkpoint with its header JSON edited by `edit`.
fn rewrite_header(ckpt: &[u8], edit: impl Fn(&mut serde_json::Value)) -> Vec<u8> {
    let hlen = u64::from_le_bytes(ckpt[8..16].try_into().unwrap()) as usize;
    let mut h: serde_json::Value = serde_json::from_slice(&ckpt[16..16 + hlen]).unwrap();
    edit(&mut h);
    let text = serde_json::to_vec(&h).unwrap();
    let mut out = ckpt[..8].to_vec();
    out.extend_from_slice(&(text.len() as u64).to_le_bytes());
    out.extend_from_slice(&text);
    out.extend_from_slice(&ckpt[16 + hlen..]);
    out
}

fn cases(dir: &Path, data: &Path, ckpt: &[u8]) -> Vec<Case> {
    let mut cases = Vec::new();
    let out_sgw = dir.join("out.sgw");
    let wav = std::fs::read(root().join("examples/speech.wav")).unwrap();

    // Each bad checkpoint in a run folder of its own, next to the run's data.json.
    let run_with = |name: &str, bytes: &[u8]| -> PathBuf {
        let run = dir.join(name);
        std::fs::create_dir_all(&run).unwrap();
        std::fs::copy(dir.join("run/data.json"), run.join("data.json")).unwrap();
        write(&run.join("checkpoint.sgtrain"), bytes);
        run
    };
    let mut add_ckpt = |fault, path: PathBuf| {
        let mut c = exe();
        c.arg("export").arg(&path).arg("-o").arg(&out_sgw);
        cases.push(Case {
            input: "training checkpoint (`export RUN`)",
            fault,
            command: c,
            file: path,
            out: out_sgw.clone(),
        })
    };
    add_ckpt("missing", dir.join("missing-run"));
    add_ckpt("empty", run_with("empty-run", b""));
    add_ckpt("truncated", run_with("cut-run", &ckpt[..ckpt.len() / 2]));
    add_ckpt("wrong type", run_with("wav-run", &wav));
    let huge = rewrite_header(ckpt, |h| h["tensors"][0][1] = serde_json::json!(1u64 << 40));
    add_ckpt("absurd sizes", run_with("huge-run", &huge));
    let mut nan = ckpt.to_vec();
    let first_tensor = 16 + u64::from_le_bytes(ckpt[8..16].try_into().unwrap()) as usize;
    nan[first_tensor..first_tensor + 4].copy_from_slice(&f32::NAN.to_le_bytes());
    add_ckpt("NaN", run_with("nan-run", &nan));
    let wider = rewrite_header(ckpt, |h| h["hidden"] = serde_json::json!(9));
    add_ckpt("wrong shapes", run_with("wider-run", &wider));

    let run = dir.join("new-run");
    let mut add_cfg = |fault, path: PathBuf| {
        let mut c = exe();
        c.arg("train")
            .arg("--data")
            .arg(data)
            .arg("--out")
            .arg(&run)
            .arg("--config")
            .arg(&path);
        cases.push(Case {
            input: "config TOML (`train --config`)",
            fault,
            command: c,
            file: path,
            out: run.clone(),
        })
    };
    add_cfg("missing", dir.join("missing.toml"));
    // An empty config is valid (every field has a default: the GENEA entry's recipe).
    add_cfg("truncated", write(&dir.join("cut.toml"), &TINY[..14]));
    add_cfg("wrong type", write(&dir.join("speech.toml"), &wav));
    add_cfg(
        "absurd sizes",
        write(
            &dir.join("huge.toml"),
            TINY.replace("hidden = 8", "hidden = 1099511627776"),
        ),
    );
    add_cfg(
        "NaN",
        write(&dir.join("nan.toml"), format!("{TINY}lr = nan\n")),
    );
    add_cfg(
        "wrong shapes",
        write(
            &dir.join("list.toml"),
            TINY.replace("hidden = 8", "hidden = [8, 8]"),
        ),
    );
    cases
}

#[test]
fn every_bad_training_input_is_one_clear_line_and_leaves_no_output() {
    let dir = tempfile::tempdir().unwrap();
    let dir = dir.path().canonicalize().unwrap();
    let data = dir.join("demo");
    run_ok(exe().arg("make-demo-data").arg(&data).args([
        "--files",
        "3",
        "--seconds",
        "9",
        "--procedural",
    ]));
    let cfg = write(&dir.join("tiny.toml"), TINY);
    let run = dir.join("run");
    run_ok(
        exe()
            .arg("train")
            .arg("--data")
            .arg(&data)
            .arg("--out")
            .arg(&run)
            .arg("--config")
            .arg(&cfg),
    );
    let ckpt = std::fs::read(run.join("checkpoint.sgtrain")).unwrap();
    let mut rows = Vec::new();
    for mut case in cases(&dir, &data, &ckpt) {
        let res = case.command.output().unwrap();
        let err = String::from_utf8_lossy(&res.stderr).into_owned();
        let what = format!("{} / {}", case.input, case.fault);
        assert_eq!(res.status.code(), Some(1), "{what}: exit code ({err})");
        assert_eq!(err.trim_end().lines().count(), 1, "{what}: one line: {err}");
        let name = case
            .file
            .file_name()
            .unwrap()
            .to_string_lossy()
            .into_owned();
        assert!(err.contains(&name), "{what}: names {name}: {err}");
        assert!(!case.out.exists(), "{what}: left {}", case.out.display());
        rows.push((
            case.input.to_string(),
            case.fault.to_string(),
            normalise(&err, &dir),
        ));
    }
    check_doc_section("train", &table(&rows));
}
