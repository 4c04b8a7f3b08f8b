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
use stylegestures::flow::export::Quant;
use stylegestures::flow::synthesis::{model, synth_control};

const TARGET: &str = "thumbv7em-none-eabihf";
/// f32 weights (~3.6 MB) fit the 4 MiB code SSRAM with the program (see cortex-m-test/memory.x).
const FIXTURE: &str = "small_gru";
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

/// `cargo build --release` of the device crate with `features`, isolated from the host
/// build's settings.
fn build_firmware(features: &[&str]) -> PathBuf {
    let dir = crate_dir();
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let mut cmd = Command::new(cargo);
    cmd.args(["build", "--release"]).current_dir(&dir);
    if !features.is_empty() {
        cmd.arg("--features").arg(features.join(","));
    }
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

/// One emulated run: what the device printed.
struct DeviceRun {
    poses: Vec<(u64, bool, Vec<f32>)>,
    /// Instructions per timed push (SysTick ticks under `-icount`, scaled by the calibration
    /// loop): each push that generated a pose.
    instructions: Vec<f64>,
    stdout: String,
}

impl DeviceRun {
    fn standardised(&self) -> Vec<f32> {
        self.poses.iter().flat_map(|(_, _, v)| v.clone()).collect()
    }

    /// Median instructions per generated frame.
    fn median_instructions(&self) -> f64 {
        let mut v = self.instructions.clone();
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
    }
}

/// Writes the inputs where the firmware `include_bytes!` them, builds it (with `features`),
/// runs it on QEMU's mps2-an386 with `-icount shift=0` (one instruction per ns of virtual
/// time, so SysTick ticks count instructions) and parses its output.
fn run_on_device(
    blob: &[u8],
    control: &[f32],
    latents: &[f32],
    pcm: &[f32],
    features: &[&str],
    pose_dim: usize,
) -> DeviceRun {
    let data = crate_dir().join("data");
    std::fs::create_dir_all(&data).unwrap();
    write_if_changed(&data.join("model.sgw"), blob);
    write_if_changed(&data.join("control.f32"), &le_bytes(control));
    write_if_changed(&data.join("latents.f32"), &le_bytes(latents));
    write_if_changed(&data.join("pcm.f32"), &le_bytes(pcm));
    let elf = build_firmware(features);
    let mut qemu = Command::new("qemu-system-arm");
    qemu.args([
        "-machine",
        "mps2-an386",
        "-cpu",
        "cortex-m4",
        "-nographic",
        "-monitor",
        "none",
        "-icount",
        "shift=0",
    ])
    .args(["-semihosting-config", "enable=on,target=native", "-kernel"])
    .arg(&elf);
    let t = Instant::now();
    let (status, out, err) = run_with_timeout(qemu, QEMU_TIMEOUT);
    let Some(status) = status else {
        panic!("qemu-system-arm ran over {QEMU_TIMEOUT:?} and was killed; output so far:\n{out}\n{err}");
    };
    for line in out
        .lines()
        .filter(|l| !l.starts_with("POSE ") && !l.starts_with("TICKS "))
    {
        eprintln!("device: {line}");
    }
    if let Some(e) = out.lines().find(|l| l.starts_with("ERROR")) {
        panic!("the device reported {e:?}\n{err}");
    }
    assert!(
        status.success(),
        "qemu-system-arm exited with {status}:\n{out}\n{err}"
    );
    eprintln!(
        "cortex-m-test: emulated run {:.2} s wall (QEMU TCG, not device time)",
        t.elapsed().as_secs_f64()
    );
    let ticks: Vec<f64> = out
        .lines()
        .find_map(|l| l.strip_prefix("TICKS "))
        .expect("a TICKS line")
        .split(' ')
        .map(|t| t.parse().expect("TICKS values are integers"))
        .collect();
    // The calibration loop: cortex-m's asm::delay(100_000) runs 1 + 100_000 / 2 iterations
    // of `subs; bne`, 100_002 instructions.
    let per_tick = 100_002.0 / ticks[0];
    DeviceRun {
        poses: parse_poses(&out, pose_dim),
        instructions: ticks[1..].iter().map(|t| t * per_tick).collect(),
        stdout: out,
    }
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
    let fx = npz(FIXTURE, "fixture_b_reverse.npz");
    let control = control_item(&fx, 0);
    let z = z_item(&fx, 0);

    // (1) f32, the reference's control frames and latents: bit for bit the host's scalar
    // kernels, and the PyTorch reference within the f32 budget.
    let blob = import_fixture(FIXTURE, Quant::F32);
    let m = model(&blob).unwrap();
    let s = *m.sizes();
    eprintln!(
        "cortex-m-test: {FIXTURE} f32 blob {} bytes, control {:?}, latents {:?}, arena {} bytes",
        blob.len(),
        control.shape,
        z.shape,
        4 * m.arena_len()
    );
    let run = run_on_device(&blob, &control.data, &z.data, &[], &[], s.pose);
    let rows = control.shape[0] - s.lookahead;
    assert!(
        run.stdout.lines().any(|l| l == format!("DONE {rows}")),
        "no `DONE {rows}` line:\n{}",
        run.stdout
    );
    assert_eq!(
        run.poses.len(),
        rows,
        "one pose per control frame after the lookahead"
    );
    for (i, (index, generated, _)) in run.poses.iter().enumerate() {
        assert_eq!(*index, i as u64, "pose indices in order");
        assert_eq!(
            *generated,
            i >= s.seqlen,
            "the first L poses are the mean pose, the rest generated"
        );
    }
    let device = run.standardised();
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
        "cortex-m-test: f32 device vs host scalar: {differing} of {} values differ in bits, max abs diff {vs_host:.3e}",
        device.len()
    );
    // The same code and the same software libm on both sides, with no fused multiply-add on
    // either: every value is identical in its bits.
    assert_eq!(
        differing, 0,
        "device vs host scalar: {differing} values differ (max abs diff {vs_host})"
    );
    // The host's own fastest kernels sum in another order: within f32 rounding of the same.
    let fastest = synth_control(&m, &control, Some(&z), 0, 1.0).unwrap();
    let vs_fastest = max_abs_diff(&device, &fastest.standardised);
    eprintln!(
        "cortex-m-test: f32 device vs host {} kernels: max abs diff {vs_fastest:.3e}",
        m.kernels().name()
    );
    assert!(
        vs_fastest <= 1e-4,
        "device vs host fastest kernels {vs_fastest}"
    );
    let reference = sampled_item(&fx, 0);
    let generated = &device[s.seqlen * s.pose..];
    assert!(
        device[..s.seqlen * s.pose].iter().all(|&v| v == 0.0),
        "first L frames are zeros"
    );
    let vs_ref = max_abs_diff(generated, &reference);
    eprintln!(
        "cortex-m-test: f32 device vs PyTorch reference: max abs diff {vs_ref:.3e} (budget 1e-4)"
    );
    assert!(vs_ref <= 1e-4, "device vs reference {vs_ref} > 1e-4");
    let f32_instructions = run.median_instructions();

    // (2) int8 from PCM (three seconds of real speech through the device's front end, latents
    // sampled with seed 0): as the host's scalar kernels (bit for bit: the same code and
    // integer arithmetic), and within the int8 budget of its f32 synthesis of the same audio.
    let speech = stylegestures::audio::read_wav(&root().join("examples/speech.wav")).unwrap();
    let pcm: Vec<f32> = speech.samples[8000..56000].to_vec();
    let audio = stylegestures::audio::Audio {
        sample_rate: speech.sample_rate,
        samples: pcm.clone(),
    };
    let blob8 = import_fixture(FIXTURE, Quant::Int8);
    let m8 = model(&blob8).unwrap();
    let pcm_run = |features: &[&str]| run_on_device(&blob8, &[], &[], &pcm, features, s.pose);
    let run8 = pcm_run(&[]);
    let frames = 1 + pcm.len() / m8.mel_config().hop;
    assert_eq!(
        run8.poses.len(),
        frames,
        "one pose per 50 ms of audio after finish"
    );
    let mut scalar8 = m8.clone();
    scalar8.set_kernels(stylegestures_runtime::Kernels::SCALAR);
    let host8 = stylegestures::flow::synthesis::synth_audio(&scalar8, &audio, 0, 1.0).unwrap();
    let dev8 = run8.standardised();
    assert_eq!(dev8.len(), host8.standardised.len());
    let vs_host8 = max_abs_diff(&dev8, &host8.standardised);
    let differing8 = dev8
        .iter()
        .zip(&host8.standardised)
        .filter(|(a, b)| a.to_bits() != b.to_bits())
        .count();
    eprintln!(
        "cortex-m-test: int8 PCM device vs host scalar: {differing8} values differ in bits, max abs diff {vs_host8:.3e}"
    );
    assert_eq!(
        differing8, 0,
        "int8 PCM device vs host scalar: {differing8} values differ (max abs diff {vs_host8})"
    );
    let host32 = stylegestures::flow::synthesis::synth_audio(&m, &audio, 0, 1.0).unwrap();
    let sd = std_dev(&host32.standardised);
    let vs_f32 = max_abs_diff(&dev8, &host32.standardised);
    eprintln!(
        "cortex-m-test: int8 PCM device vs host f32: max abs diff {vs_f32:.3e} ({:.2}% of std {sd:.3}; budget 5%)",
        100.0 * vs_f32 / sd
    );
    assert!(
        vs_f32 <= 0.05 * sd,
        "int8 device vs f32 host {vs_f32} > 5% of {sd}"
    );

    // (3) The same with the `fast-math` feature (the cells' approximate sigmoid and tanh,
    // within 2.4e-7 of libm; a 1-in-4095 step of an int8 activation can then round the other
    // way, so it is held to the int8 budget, not to bits), against the host's f32 synthesis.
    let fast = pcm_run(&["fast-math"]);
    let dev_fast = fast.standardised();
    let fast_vs_f32 = max_abs_diff(&dev_fast, &host32.standardised);
    let fast_vs_libm = max_abs_diff(&dev_fast, &dev8);
    eprintln!(
        "cortex-m-test: int8 PCM fast-math device vs host f32: max abs diff {fast_vs_f32:.3e} ({:.2}% of std); vs the device with libm {fast_vs_libm:.3e}",
        100.0 * fast_vs_f32 / sd
    );
    assert!(
        fast_vs_f32 <= 0.05 * sd,
        "fast-math int8 device vs f32 host {fast_vs_f32} > 5% of {sd}"
    );
    // (4) int8 on the DSP-extension kernels (SMLAD; the `cortex-m-dsp` feature): exact
    // integer sums like every variant, so bit for bit the host's scalar kernels again.
    assert!(
        run8.stdout.contains("INFO kernels scalar\n"),
        "without the feature the device runs the scalar kernels"
    );
    let dsp = pcm_run(&["cortex-m-dsp"]);
    assert!(
        dsp.stdout.contains("INFO kernels cortex-m-dsp\n"),
        "the device runs the DSP kernels"
    );
    let dev_dsp = dsp.standardised();
    assert_eq!(dev_dsp.len(), host8.standardised.len());
    let differing_dsp = dev_dsp
        .iter()
        .zip(&host8.standardised)
        .filter(|(a, b)| a.to_bits() != b.to_bits())
        .count();
    eprintln!(
        "cortex-m-test: int8 PCM on the DSP kernels vs host scalar: {differing_dsp} values differ in bits"
    );
    assert_eq!(
        differing_dsp, 0,
        "the DSP kernels' int8 differs from the scalar's"
    );
    eprintln!(
        "cortex-m-test: instructions per generated frame (median, emulated M4F): f32 from control {:.0}; int8 from PCM (front end included) {:.0}, with fast-math {:.0}, with the DSP kernels {:.0}; arena {} bytes",
        f32_instructions,
        run8.median_instructions(),
        fast.median_instructions(),
        dsp.median_instructions(),
        4 * m8.arena_len()
    );
    // The device's RAM budget (speed issue): the whole working memory of the int8 model that
    // ran above, front end included, in 40 KB; the tables that stay constant are one
    // quarter-wave cosine table (twiddles and window) plus the mel filters.
    assert!(
        4 * m8.arena_len() <= 40_000,
        "arena {} bytes, over 40 KB",
        4 * m8.arena_len()
    );
}
