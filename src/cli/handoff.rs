//! The training commands live in the `stylegestures-train` binary, so that this crate (and
//! the synthesis a user builds first) never compiles the training stack. `stylegestures
//! train ...` and the others are handed on to that binary, found next to this one (where
//! `cargo build --workspace` puts it), through `STYLEGESTURES_TRAIN_EXE`, or on `PATH`; where
//! it is not built, the user is told how to build it.

use std::ffi::{OsStr, OsString};
use std::path::{Path, PathBuf};

/// Commands that are wholly the training binary's.
pub const TRAINING_COMMANDS: [&str; 4] = ["train", "export", "heldout-nll", "make-demo-data"];
/// The training binary's name.
pub const TRAINING_EXE: &str = "stylegestures-train";

/// Whether `args` (with the program name first) is a training invocation: a training
/// command, `bench --train`, or `nll` of a training run folder / checkpoint.
pub fn is_training_invocation(args: &[OsString]) -> bool {
    let Some(command) = args.get(1).and_then(|a| a.to_str()) else {
        return false;
    };
    let rest = &args[2..];
    match command {
        c if TRAINING_COMMANDS.contains(&c) => true,
        "bench" => rest.iter().any(|a| a == "--train"),
        "nll" => model_arg(rest).is_some_and(|m| is_training_run(Path::new(m))),
        _ => false,
    }
}

/// Whether `path` is a training run folder or checkpoint file (`*.sgtrain`), not a blob.
pub fn is_training_run(path: &Path) -> bool {
    path.is_dir() || path.extension().is_some_and(|e| e == "sgtrain")
}

/// The value of `--model` (as `--model V` or `--model=V`).
fn model_arg(args: &[OsString]) -> Option<&OsStr> {
    let mut it = args.iter();
    while let Some(a) = it.next() {
        if a == "--model" {
            return it.next().map(OsString::as_os_str);
        }
        if let Some(v) = a.to_str().and_then(|s| s.strip_prefix("--model=")) {
            return Some(OsStr::new(v));
        }
    }
    None
}

/// Where the training binary is: `STYLEGESTURES_TRAIN_EXE`, else next to this executable,
/// else the first on `PATH`.
pub fn training_exe() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("STYLEGESTURES_TRAIN_EXE") {
        return Some(PathBuf::from(p));
    }
    let name = format!("{TRAINING_EXE}{}", std::env::consts::EXE_SUFFIX);
    let sibling = std::env::current_exe()
        .ok()
        .and_then(|e| e.parent().map(|d| d.join(&name)));
    if let Some(s) = sibling.filter(|s| s.is_file()) {
        return Some(s);
    }
    std::env::var_os("PATH").and_then(|path| {
        std::env::split_paths(&path)
            .map(|d| d.join(&name))
            .find(|p| p.is_file())
    })
}

/// Runs a training invocation of this process's arguments with the training binary and
/// returns its exit code; `None` when the arguments are not a training invocation.
pub fn hand_off_training_command() -> Option<i32> {
    let args: Vec<OsString> = std::env::args_os().collect();
    if !is_training_invocation(&args) {
        return None;
    }
    let command = args[1].to_string_lossy().into_owned();
    let how_to_build = format!(
        "build it with `cargo build --release -p {TRAINING_EXE}` (or run \
         `cargo run --release -p {TRAINING_EXE} -- {command} ...`)"
    );
    let Some(exe) = training_exe() else {
        eprintln!(
            "error: `{command}` is a training command, run by the {TRAINING_EXE} binary, which \
             was not found next to this one or on PATH; {how_to_build}"
        );
        return Some(2);
    };
    match std::process::Command::new(&exe).args(&args[1..]).status() {
        Ok(status) => Some(status.code().unwrap_or(1)),
        Err(e) => {
            eprintln!(
                "error: cannot run the training binary {}: {e}; {how_to_build}",
                exe.display()
            );
            Some(2)
        }
    }
}
