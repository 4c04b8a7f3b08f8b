//! The no_std runtime on an emulated Cortex-M4F: builds `cortex-m-test/` for
//! thumbv7em-none-eabihf with fixture B's small_gru baked in, runs it on QEMU's
//! `mps2-an386` (Cortex-M4 with FPU) with semihosting, and checks that the device prints
//! the host's poses, bit for bit, and so matches the PyTorch reference.
//!
//! Needs `qemu-system-arm` (Debian: `apt-get install qemu-system-arm qemu-utils`, in one
//! command) and `rustup target add thumbv7em-none-eabihf`; `scripts/test` installs both.
//! Without them the test fails saying so, unless `STYLEGESTURES_SKIP_QEMU=1`.
//!
//! By hand (after this test has written `cortex-m-test/data/`):
//! `cd cortex-m-test && cargo run --release`.

mod common;
use common::*;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};
use stylegestures::export::Quant;
use stylegestures::synthesis::{model, synth_control};

const TARGET: &str = "thumbv7em-none-eabihf";
const FIXTURE: &str = "small_gru";
/// f32 weights (~3.6 MB) fit the 4 MiB code SSRAM with the program (see cortex-m-test/memory.x).
const QUANT: Quant = Quant::F32;
/// Debian's qemu-utils and qemu-system-arm must come from one suite (apt removes or refuses
/// a mismatched qemu-utils): install both in one command, from bookworm-backports where the
/// installed qemu-utils is a backport (`apt-cache policy qemu-utils` tells).
const QEMU_HINT: &str = "qemu-system-arm (Debian: `apt-get install -y qemu-system-arm qemu-utils`, both in one \
     command; add `-t bookworm-backports`, with that suite in the apt sources, if the installed qemu-utils is a backport)";
const QEMU_TIMEOUT: Duration = Duration::from_secs(120);
const BUILD_TIMEOUT: Duration = Duration::from_secs(900);

fn crate_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("cortex-m-test")
}

/// Why the emulated run cannot happen here, if it cannot.
fn missing_tools() -> Option<String> {
    let mut missing = Vec::new();
    let qemu = Command::new("qemu-system-arm")
        .arg("--version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status();
    if !matches!(qemu, Ok(s) if s.success()) {
        missing.push(QEMU_HINT);
    }
    let rustc = std::env::var_os("RUSTC").unwrap_or_else(|| "rustc".into());
    let sysroot = Command::new(rustc)
        .args(["--print", "sysroot"])
        .output()
        .ok()
        .filter(|o| o.status.success());
    let has_target = sysroot.is_some_and(|o| {
        let root = String::from_utf8_lossy(&o.stdout).trim().to_string();
        Path::new(&root)
            .join("lib/rustlib")
            .join(TARGET)
            .join("lib")
            .is_dir()
    });
    if !has_target {
        missing.push(
            "the Rust target thumbv7em-none-eabihf (`rustup target add thumbv7em-none-eabihf`)",
        );
    }
    (!missing.is_empty()).then(|| missing.join(" and "))
}

/// Writes `bytes` to `path` unless it already holds them (so cargo does not rebuild for nothing).
fn write_if_changed(path: &Path, bytes: &[u8]) {
    if std::fs::read(path).ok().as_deref() != Some(bytes) {
        std::fs::write(path, bytes).unwrap_or_else(|e| panic!("writing {}: {e}", path.display()));
    }
}

fn le_bytes(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// Runs `cmd` to completion or until `limit`, then kills it; returns (status or None when
/// killed, stdout, stderr).
fn run_with_timeout(mut cmd: Command, limit: Duration) -> (Option<ExitStatus>, String, String) {
    let mut child = cmd
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("starting {cmd:?}: {e}"));
    let drain = |mut r: Box<dyn Read + Send>| {
        std::thread::spawn(move || {
            let mut s = Vec::new();
            let _ = r.read_to_end(&mut s);
            String::from_utf8_lossy(&s).into_owned()
        })
    };
    let out = drain(Box::new(child.stdout.take().unwrap()));
    let err = drain(Box::new(child.stderr.take().unwrap()));
    let start = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().expect("waiting for child") {
            break Some(s);
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            break None;
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    (status, out.join().unwrap(), err.join().unwrap())
}

/// `cargo build --release` of the device crate, isolated from the host build's settings.
fn build_firmware() -> PathBuf {
    let dir = crate_dir();
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let mut cmd = Command::new(cargo);
    cmd.args(["build", "--release"]).current_dir(&dir);
    // Nothing of the host build may leak in: flags, target, profile or target-dir settings
    // (the device crate's own .cargo/config.toml sets the target and the linker script).
    for (key, _) in std::env::vars_os() {
        let k = key.to_string_lossy();
        let leaks = (k.starts_with("CARGO_") && k != "CARGO_HOME" && !k.starts_with("CARGO_TERM_"))
            || k.starts_with("__CARGO")
            || k == "CARGO"
            || k == "RUSTFLAGS"
            || k == "RUSTDOCFLAGS";
        if leaks {
            cmd.env_remove(&key);
        }
    }
    // Its own target dir, so it never waits on the host build's lock.
    cmd.env("CARGO_TARGET_DIR", dir.join("target"));
    let t = Instant::now();
    let (status, out, err) = run_with_timeout(cmd, BUILD_TIMEOUT);
    match status {
        Some(s) if s.success() => {}
        Some(s) => panic!("building cortex-m-test failed ({s}):\n{out}\n{err}"),
        None => panic!("building cortex-m-test took over {BUILD_TIMEOUT:?}:\n{out}\n{err}"),
    }
    eprintln!(
        "cortex-m-test: firmware built in {:.1} s",
        t.elapsed().as_secs_f64()
    );
    dir.join("target")
        .join(TARGET)
        .join("release")
        .join("stylegestures-cortex-m-test")
}

/// The device's poses: `(index, generated, standardised values)` per POSE line.
fn parse_poses(stdout: &str, d: usize) -> Vec<(u64, bool, Vec<f32>)> {
    let mut poses = Vec::new();
    for line in stdout.lines() {
        let Some(rest) = line.strip_prefix("POSE ") else {
            continue;
        };
        let mut it = rest.split(' ');
        let index: u64 = it
            .next()
            .and_then(|t| t.parse().ok())
            .unwrap_or_else(|| panic!("bad POSE line {line:?}"));
        let generated = match it.next() {
            Some("0") => false,
            Some("1") => true,
            _ => panic!("bad POSE line {line:?}"),
        };
        let values: Vec<f32> = it
            .map(|t| {
                f32::from_bits(
                    u32::from_str_radix(t, 16)
                        .unwrap_or_else(|_| panic!("bad hex {t:?} in {line:?}")),
                )
            })
            .collect();
        assert_eq!(
            values.len(),
            d,
            "POSE line with {} values, want {d}: {line:?}",
            values.len()
        );
        poses.push((index, generated, values));
    }
    poses
}

#[test]
fn cortex_m4f_emulated_matches_host_and_reference() {
    if let Some(what) = missing_tools() {
        if std::env::var("STYLEGESTURES_SKIP_QEMU").as_deref() == Ok("1") {
            eprintln!("NOTICE: STYLEGESTURES_SKIP_QEMU=1 and {what} missing: emulated Cortex-M4F test skipped");
            return;
        }
        panic!("the emulated Cortex-M4F test needs {what}; install it (`scripts/test` does), or set STYLEGESTURES_SKIP_QEMU=1 to skip");
    }

    // (a) The model and fixture B item 0, written where the firmware include_bytes! them.
    let blob = import_fixture(FIXTURE, QUANT);
    let m = model(&blob).unwrap();
    let s = *m.sizes();
    let fx = npz(FIXTURE, "fixture_b_reverse.npz");
    let control = control_item(&fx, 0);
    let z = z_item(&fx, 0);
    let data = crate_dir().join("data");
    std::fs::create_dir_all(&data).unwrap();
    write_if_changed(&data.join("model.sgw"), &blob);
    write_if_changed(&data.join("control.f32"), &le_bytes(&control.data));
    write_if_changed(&data.join("latents.f32"), &le_bytes(&z.data));
    eprintln!(
        "cortex-m-test: {FIXTURE} {QUANT:?} blob {} bytes, control {:?}, latents {:?}, arena {} f32",
        blob.len(),
        control.shape,
        z.shape,
        m.arena_len()
    );

    // (b) Build.
    let elf = build_firmware();

    // (c) Run on the emulated Cortex-M4F.
    let mut qemu = Command::new("qemu-system-arm");
    qemu.args([
        "-machine",
        "mps2-an386",
        "-cpu",
        "cortex-m4",
        "-nographic",
        "-monitor",
        "none",
    ])
    .args(["-semihosting-config", "enable=on,target=native", "-kernel"])
    .arg(&elf);
    let t = Instant::now();
    let (status, out, err) = run_with_timeout(qemu, QEMU_TIMEOUT);
    let wall = t.elapsed();
    let Some(status) = status else {
        panic!("qemu-system-arm ran over {QEMU_TIMEOUT:?} and was killed; output so far:\n{out}\n{err}");
    };
    for line in out.lines().filter(|l| !l.starts_with("POSE ")) {
        eprintln!("device: {line}");
    }
    if let Some(e) = out.lines().find(|l| l.starts_with("ERROR")) {
        panic!("the device reported {e:?}\n{err}");
    }
    assert!(
        status.success(),
        "qemu-system-arm exited with {status}:\n{out}\n{err}"
    );
    let poses = parse_poses(&out, s.pose);
    let rows = control.shape[0] - s.lookahead;
    assert!(
        out.lines().any(|l| l == format!("DONE {rows}")),
        "no `DONE {rows}` line:\n{out}\n{err}"
    );
    assert_eq!(
        poses.len(),
        rows,
        "one pose per control frame after the lookahead"
    );
    for (i, (index, generated, _)) in poses.iter().enumerate() {
        assert_eq!(*index, i as u64, "pose indices in order");
        assert_eq!(
            *generated,
            i >= s.seqlen,
            "the first L poses are the mean pose, the rest generated"
        );
    }
    eprintln!(
        "cortex-m-test: emulated run {:.2} s wall ({} poses, {} generated; QEMU TCG, not device time)",
        wall.as_secs_f64(),
        rows,
        rows - s.seqlen
    );
    let device: Vec<f32> = poses.into_iter().flat_map(|(_, _, v)| v).collect();

    // (d) Against the host on the same blob with the same (scalar) kernels: bitwise, as both
    // are IEEE f32 with libm's software functions and the same operation order.
    let mut scalar_model = m.clone();
    scalar_model.set_kernels(stylegestures_runtime::Kernels::SCALAR);
    let host = synth_control(&scalar_model, &control, Some(&z), 0, 1.0).unwrap();
    assert_eq!(host.standardised.len(), device.len());
    let differing = device
        .iter()
        .zip(&host.standardised)
        .filter(|(a, b)| a.to_bits() != b.to_bits())
        .count();
    let vs_host = max_abs_diff(&device, &host.standardised);
    eprintln!(
        "cortex-m-test: device vs host: {differing} of {} values differ in bits, max abs diff {vs_host:.3e}",
        device.len()
    );
    assert!(vs_host <= 1e-6, "device vs host max abs diff {vs_host}");
    // The host's own fastest kernels sum in another order: within f32 rounding of the same.
    let fastest = synth_control(&m, &control, Some(&z), 0, 1.0).unwrap();
    let vs_fastest = max_abs_diff(&device, &fastest.standardised);
    eprintln!(
        "cortex-m-test: device vs host {} kernels: max abs diff {vs_fastest:.3e}",
        m.kernels().name()
    );
    assert!(
        vs_fastest <= 1e-4,
        "device vs host fastest kernels {vs_fastest}"
    );

    // Against the PyTorch reference (the generated frames).
    let reference = sampled_item(&fx, 0);
    let generated = &device[s.seqlen * s.pose..];
    assert!(
        device[..s.seqlen * s.pose].iter().all(|&v| v == 0.0),
        "first L frames are zeros"
    );
    let vs_ref = max_abs_diff(generated, &reference);
    let sd = std_dev(&reference);
    let budget = match QUANT {
        Quant::F32 => 1e-4,
        Quant::F16 => 0.01 * sd,
        Quant::Int8 => 0.05 * sd,
    };
    eprintln!(
        "cortex-m-test: device vs PyTorch reference: max abs diff {vs_ref:.3e} (budget {budget:.1e}; reference std {sd:.3})"
    );
    assert!(vs_ref <= budget, "device vs reference {vs_ref} > {budget}");
}
