//! Shared helpers of the integration tests, of the host crate and (through `#[path]`) of the
//! training crate.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;
use stylegestures::flow::export::Quant;
use stylegestures::import::to_blob::{import_torch, ImportOptions, SkeletonChoice};
use stylegestures::io::npy::{read_npz, Array};
use stylegestures_weights::PadMode;

/// The workspace root (the training crate's tests run from `train/`).
pub fn root() -> PathBuf {
    let here = Path::new(env!("CARGO_MANIFEST_DIR"));
    if here.join("tests/fixtures").is_dir() {
        here.to_path_buf()
    } else {
        here.join("..")
    }
}

pub fn fixtures() -> PathBuf {
    root().join("tests/fixtures")
}

pub fn model_dir(name: &str) -> PathBuf {
    fixtures().join("stylegestures").join(name)
}

/// Imports a fixture model (random weights) at `quant`, with the bundled skeleton.
pub fn import_fixture(name: &str, quant: Quant) -> Vec<u8> {
    import_as(name, &model_dir(name).join("config.json"), quant)
}

/// Imports fixture `name`'s weights with another hparams file (f32).
pub fn import_with_hparams(name: &str, hparams: &Path) -> Vec<u8> {
    import_as(name, hparams, Quant::F32)
}

fn import_as(name: &str, hparams: &Path, quant: Quant) -> Vec<u8> {
    let dir = model_dir(name);
    let opts = ImportOptions {
        hparams: hparams.to_path_buf(),
        quant,
        sample_rate: 16000,
        pad: PadMode::Reflect,
        scalers: None,
        skeleton: SkeletonChoice::Bundled,
        notes: String::new(),
    };
    import_torch(&dir.join("state_dict.pth"), &opts).expect("import")
}

pub fn npz(name: &str, file: &str) -> std::collections::BTreeMap<String, Array> {
    read_npz(&model_dir(name).join(file)).expect("read npz")
}

/// Fixture B's control for batch item `b` as an N x C array.
pub fn control_item(fx: &std::collections::BTreeMap<String, Array>, b: usize) -> Array {
    control_item_of(fx, "control", b)
}

/// [`control_item`] of the control stored under `key` (a fixture may hold more than one).
pub fn control_item_of(
    fx: &std::collections::BTreeMap<String, Array>,
    key: &str,
    b: usize,
) -> Array {
    let c = &fx[key];
    let (n, ch) = (c.shape[1], c.shape[2]);
    Array {
        shape: vec![n, ch],
        data: c.data[b * n * ch..(b + 1) * n * ch].to_vec(),
    }
}

/// Fixture B's latents for batch item `b` as frames x D.
pub fn z_item(fx: &std::collections::BTreeMap<String, Array>, b: usize) -> Array {
    let z = &fx["z"];
    let (frames, batch, d) = (z.shape[0], z.shape[1], z.shape[2]);
    let mut data = Vec::with_capacity(frames * d);
    for f in 0..frames {
        let start = (f * batch + b) * d;
        data.extend_from_slice(&z.data[start..start + d]);
    }
    Array {
        shape: vec![frames, d],
        data,
    }
}

/// Fixture B's reference poses for item `b`: frames x D.
pub fn sampled_item(fx: &std::collections::BTreeMap<String, Array>, b: usize) -> Vec<f32> {
    sampled_item_of(fx, "sampled", b)
}

/// [`sampled_item`] of the poses stored under `key`.
pub fn sampled_item_of(
    fx: &std::collections::BTreeMap<String, Array>,
    key: &str,
    b: usize,
) -> Vec<f32> {
    let s = &fx[key];
    let (frames, d) = (s.shape[1], s.shape[2]);
    s.data[b * frames * d..(b + 1) * frames * d].to_vec()
}

pub fn max_abs_diff(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

pub fn std_dev(v: &[f32]) -> f32 {
    let n = v.len() as f64;
    let m = v.iter().map(|&x| x as f64).sum::<f64>() / n;
    (v.iter().map(|&x| (x as f64 - m).powi(2)).sum::<f64>() / n).sqrt() as f32
}

/// The CLI binary under test: `stylegestures` in the host crate's tests,
/// `stylegestures-train` in the training crate's.
pub fn exe() -> Command {
    let exe = option_env!("CARGO_BIN_EXE_stylegestures")
        .or(option_env!("CARGO_BIN_EXE_stylegestures-train"))
        .expect("an integration test of a package with a CLI binary");
    Command::new(exe)
}

/// Runs a command that must succeed; returns its stdout.
pub fn run_ok(cmd: &mut Command) -> String {
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}
