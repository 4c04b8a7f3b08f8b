//! Runs a StyleGestures model on an (emulated) Cortex-M4F and prints every pose over
//! semihosting, exactly, for `tests/cortex_m.rs` to compare with the host.
//!
//! Inputs, baked in at build time from `data/` (written by the host test):
//! - `model.sgw`: the weight blob, read zero-copy from flash;
//! - `control.f32`: N x C standardised control frames, little-endian f32;
//! - `latents.f32`: one D-vector per generated frame, little-endian f32;
//! - `pcm.f32`: mono PCM at the model's rate. When it is not empty the firmware synthesises
//!   from it instead (`push_pcm` in chunks of 333 samples, then `finish`; latents sampled
//!   with seed 0) and ignores the control frames and latents.
//!
//! Output, one line each:
//! - `INFO ...` (sizes, arena use; informational),
//! - `TICKS <calibration> <per-frame...>`: SysTick ticks (core clock) of a 100 000-iteration
//!   `asm::delay` loop, then of each push that generated a pose; under `qemu -icount`, ticks
//!   count instructions, so the host converts with the calibration loop,
//! - `POSE <index> <generated 0|1> <D hex words>`: the standardised pose, each value as the
//!   8 hex digits of its f32 bits,
//! - `DONE <poses>`, then a successful semihosting exit; or `ERROR <message>` and a failing
//!   exit.
#![no_std]
#![no_main]

use core::fmt::Write;
use cortex_m_rt::entry;
use cortex_m_semihosting::{debug, hio};
use panic_semihosting as _;
use stylegestures_runtime::{Model, PoseFrame, Synthesizer};

/// Bytes at a 64-byte aligned address, as a version-5 blob's payloads expect to be read in
/// place (typed) by the kernels.
#[repr(C, align(64))]
struct Aligned<T: ?Sized>(T);

static MODEL: &[u8] = &ALIGNED_MODEL.0;
static ALIGNED_MODEL: &Aligned<[u8]> = &Aligned(*include_bytes!("../data/model.sgw"));
static CONTROL: &[u8] = include_bytes!("../data/control.f32");
static LATENTS: &[u8] = include_bytes!("../data/latents.f32");
static PCM: &[u8] = include_bytes!("../data/pcm.f32");

/// Most generated frames whose ticks are reported.
const MAX_TIMED: usize = 128;

/// SysTick as a free-running 24-bit down-counter on the core clock.
fn start_systick(syst: &mut cortex_m::peripheral::SYST) {
    syst.set_clock_source(cortex_m::peripheral::syst::SystClkSource::Core);
    syst.set_reload(0x00FF_FFFF);
    syst.clear_current();
    syst.enable_counter();
}

/// Ticks since `since` (a down-counter reading), modulo 2^24.
fn ticks_since(since: u32) -> u32 {
    since.wrapping_sub(cortex_m::peripheral::SYST::get_current()) & 0x00FF_FFFF
}

/// f32 values reserved for the synthesizer's arena (in .bss: 256 KiB of the 4 MiB RAM;
/// small_gru needs about 13 k values).
const ARENA_CAP: usize = 64 * 1024;
static mut ARENA: [f32; ARENA_CAP] = [0.0; ARENA_CAP];

/// Most values a pose or a control frame may have here (sizes the stack buffers).
const MAX_DIM: usize = 256;

/// One output line, assembled in place and written with a single semihosting call.
struct Line {
    buf: [u8; 16 + 9 * MAX_DIM + 64],
    len: usize,
}

impl Line {
    const fn new() -> Self {
        Line {
            buf: [0; 16 + 9 * MAX_DIM + 64],
            len: 0,
        }
    }
    fn clear(&mut self) {
        self.len = 0;
    }
    fn bytes(&self) -> &[u8] {
        &self.buf[..self.len]
    }
}

impl Write for Line {
    fn write_str(&mut self, s: &str) -> core::fmt::Result {
        let end = self.len + s.len();
        if end > self.buf.len() {
            return Err(core::fmt::Error);
        }
        self.buf[self.len..end].copy_from_slice(s.as_bytes());
        self.len = end;
        Ok(())
    }
}

fn emit(out: &mut hio::HostStream, line: &Line) {
    // A failed write to the host is not recoverable; the host test then sees no DONE.
    let _ = out.write_all(line.bytes());
}

fn fail(out: &mut hio::HostStream, args: core::fmt::Arguments<'_>) -> ! {
    let mut line = Line::new();
    let _ = line.write_str("ERROR ");
    let _ = line.write_fmt(args);
    let _ = line.write_str("\n");
    emit(out, &line);
    debug::exit(debug::EXIT_FAILURE);
    loop {
        cortex_m::asm::bkpt();
    }
}

/// Little-endian f32 number `i` of `bytes`.
fn f32_at(bytes: &[u8], i: usize) -> f32 {
    let b = &bytes[4 * i..4 * i + 4];
    f32::from_le_bytes([b[0], b[1], b[2], b[3]])
}

/// A pose kept during a timed push and printed after it, so that formatting and semihosting
/// are not counted.
struct Stash {
    index: u64,
    generated: bool,
    len: usize,
    values: [f32; MAX_DIM],
    full: bool,
    /// More than one pose in one push (not expected: each push makes at most one).
    overflow: bool,
}

impl Stash {
    const fn new() -> Self {
        Stash {
            index: 0,
            generated: false,
            len: 0,
            values: [0.0; MAX_DIM],
            full: false,
            overflow: false,
        }
    }

    fn keep(&mut self, p: &PoseFrame<'_>) {
        if self.full {
            self.overflow = true;
            return;
        }
        let n = p.standardised.len().min(MAX_DIM);
        self.values[..n].copy_from_slice(&p.standardised[..n]);
        self.len = n;
        self.index = p.index;
        self.generated = p.generated;
        self.full = true;
    }

    /// Prints the kept pose; false if its line overflowed.
    fn write(&self, out: &mut hio::HostStream, line: &mut Line) -> bool {
        write_pose(
            out,
            line,
            self.index,
            self.generated,
            &self.values[..self.len],
        )
    }
}

/// `POSE <index> <generated> <hex values>`; false if the line overflowed.
fn write_pose(
    out: &mut hio::HostStream,
    line: &mut Line,
    index: u64,
    generated: bool,
    values: &[f32],
) -> bool {
    line.clear();
    let mut ok = write!(line, "POSE {} {}", index, generated as u8).is_ok();
    for v in values {
        ok &= write!(line, " {:08x}", v.to_bits()).is_ok();
    }
    ok &= line.write_str("\n").is_ok();
    emit(out, line);
    ok
}

/// `TICKS <calibration> <t0> <t1> ...`
fn report_ticks(out: &mut hio::HostStream, calibration: u32, ticks: &[u32]) {
    let mut line = Line::new();
    let _ = write!(line, "TICKS {calibration}");
    for t in ticks {
        let _ = write!(line, " {t}");
    }
    let _ = line.write_str("\n");
    emit(out, &line);
}

#[entry]
fn main() -> ! {
    let mut out = match hio::hstdout() {
        Ok(o) => o,
        Err(()) => {
            debug::exit(debug::EXIT_FAILURE);
            loop {
                cortex_m::asm::bkpt();
            }
        }
    };

    let model = match Model::from_bytes(MODEL) {
        Ok(m) => m,
        Err(e) => fail(&mut out, format_args!("loading the model: {e}")),
    };
    let s = *model.sizes();
    let (c, d) = (s.control, s.pose);
    if c > MAX_DIM || d > MAX_DIM {
        fail(
            &mut out,
            format_args!("control {c} or pose {d} values exceed MAX_DIM {MAX_DIM}"),
        );
    }
    if !CONTROL.len().is_multiple_of(4 * c) || !LATENTS.len().is_multiple_of(4 * d) {
        fail(
            &mut out,
            format_args!("control.f32 / latents.f32 are not whole frames of {c} / {d} f32"),
        );
    }
    let frames = CONTROL.len() / (4 * c);
    let latents = LATENTS.len() / (4 * d);
    let need = model.arena_len();
    if need > ARENA_CAP {
        fail(
            &mut out,
            format_args!("arena needs {need} f32, have {ARENA_CAP}"),
        );
    }

    let Some(mut core) = cortex_m::Peripherals::take() else {
        fail(&mut out, format_args!("core peripherals already taken"))
    };
    start_systick(&mut core.SYST);
    // Calibration: asm::delay(n) runs a known number of instructions per iteration.
    let t = cortex_m::peripheral::SYST::get_current();
    cortex_m::asm::delay(100_000);
    let calibration = ticks_since(t);

    let mut line = Line::new();
    // cortex-m-rt enables the FPU (CP10/CP11 full access) before `main` on -eabihf targets.
    // SAFETY: a plain read of the architectural CPACR register.
    let cpacr = unsafe { core::ptr::read_volatile(0xE000_ED88 as *const u32) };
    let _ = writeln!(
        line,
        "INFO CPACR {cpacr:#010x} (FPU {})",
        if cpacr & 0x00F0_0000 == 0x00F0_0000 {
            "enabled"
        } else {
            "DISABLED"
        }
    );
    emit(&mut out, &line);
    line.clear();
    let _ = writeln!(
        line,
        "INFO blob {} B, control {frames} x {c}, latents {latents} x {d}, seqlen {}, lookahead {}, arena {need} f32",
        MODEL.len(),
        s.seqlen,
        s.lookahead
    );
    emit(&mut out, &line);
    line.clear();
    let _ = writeln!(line, "INFO kernels {}", model.kernels().name());
    emit(&mut out, &line);

    // SAFETY: the only reference ever made to ARENA, taken once here in `main`, which
    // never returns; no interrupt handler touches it.
    let arena: &'static mut [f32; ARENA_CAP] = unsafe { &mut *core::ptr::addr_of_mut!(ARENA) };
    let mut synth = match Synthesizer::new(&model, &mut arena[..need], 0) {
        Ok(sy) => sy,
        Err(e) => fail(&mut out, format_args!("Synthesizer::new: {e}")),
    };

    let mut ticks = [0u32; MAX_TIMED];
    let mut timed = 0usize;
    let mut record = |dt: u32, generated: bool| {
        if generated && timed < MAX_TIMED {
            ticks[timed] = dt;
            timed += 1;
        }
    };
    if !PCM.is_empty() {
        if !PCM.len().is_multiple_of(4) {
            fail(&mut out, format_args!("pcm.f32 is not whole f32 samples"));
        }
        let n = PCM.len() / 4;
        let mut chunk = [0f32; 333];
        let mut poses = 0u64;
        let mut bad_line = false;
        let mut start = 0;
        while start < n {
            let len = (n - start).min(chunk.len());
            for (k, v) in chunk[..len].iter_mut().enumerate() {
                *v = f32_at(PCM, start + k);
            }
            let mut stash = Stash::new();
            let t = cortex_m::peripheral::SYST::get_current();
            let r = synth.push_pcm(&chunk[..len], &mut |p: PoseFrame<'_>| stash.keep(&p));
            record(ticks_since(t), stash.full && stash.generated);
            if let Err(e) = r {
                fail(&mut out, format_args!("PCM at sample {start}: {e}"));
            }
            if stash.overflow {
                fail(
                    &mut out,
                    format_args!("more than one pose from one PCM push"),
                );
            }
            if stash.full {
                bad_line |= !stash.write(&mut out, &mut line);
                poses += 1;
            }
            start += len;
        }
        let r = synth.finish(&mut |p: PoseFrame<'_>| {
            bad_line |= !write_pose(&mut out, &mut line, p.index, p.generated, p.standardised);
            poses += 1;
        });
        if let Err(e) = r {
            fail(&mut out, format_args!("finish: {e}"));
        }
        if bad_line {
            fail(&mut out, format_args!("a POSE line overflowed its buffer"));
        }
        report_ticks(&mut out, calibration, &ticks[..timed]);
        line.clear();
        let _ = writeln!(line, "DONE {poses}");
        emit(&mut out, &line);
        debug::exit(debug::EXIT_SUCCESS);
        loop {
            cortex_m::asm::bkpt();
        }
    }

    let mut frame = [0f32; MAX_DIM];
    let mut z = [0f32; MAX_DIM];
    let zero = [0f32; MAX_DIM];
    let mut used = 0usize;
    let mut poses = 0u64;
    let mut bad_line = false;
    for i in 0..frames {
        for (k, v) in frame[..c].iter_mut().enumerate() {
            *v = f32_at(CONTROL, i * c + k);
        }
        // Exactly as the host's `synth_control`: a latent for each push that generates.
        let latent: &[f32] = if synth.next_consumes_latent() {
            if used >= latents {
                fail(
                    &mut out,
                    format_args!("ran out of latents at control frame {i}"),
                );
            }
            for (k, v) in z[..d].iter_mut().enumerate() {
                *v = f32_at(LATENTS, used * d + k);
            }
            used += 1;
            &z[..d]
        } else {
            &zero[..d]
        };
        let generates = synth.next_consumes_latent();
        let mut stash = Stash::new();
        let t = cortex_m::peripheral::SYST::get_current();
        let r = synth
            .push_control_with_latent(&frame[..c], latent, &mut |p: PoseFrame<'_>| stash.keep(&p));
        record(ticks_since(t), generates);
        if let Err(e) = r {
            fail(&mut out, format_args!("control frame {i}: {e}"));
        }
        if stash.overflow {
            fail(
                &mut out,
                format_args!("more than one pose from one control frame"),
            );
        }
        if stash.full {
            bad_line |= !stash.write(&mut out, &mut line);
            poses += 1;
        }
        if bad_line {
            fail(&mut out, format_args!("a POSE line overflowed its buffer"));
        }
    }
    if used != latents {
        fail(&mut out, format_args!("used {used} of {latents} latents"));
    }
    report_ticks(&mut out, calibration, &ticks[..timed]);
    line.clear();
    let _ = writeln!(line, "DONE {poses}");
    emit(&mut out, &line);
    debug::exit(debug::EXIT_SUCCESS);
    loop {
        cortex_m::asm::bkpt();
    }
}
