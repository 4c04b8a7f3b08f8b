//! Runs a StyleGestures model on an (emulated) Cortex-M4F and prints every pose over
//! semihosting, exactly, for `tests/cortex_m.rs` to compare with the host.
//!
//! Inputs, baked in at build time from `data/` (written by the host test):
//! - `model.sgw`: the weight blob, read zero-copy from flash;
//! - `control.f32`: N x C standardised control frames, little-endian f32;
//! - `latents.f32`: one D-vector per generated frame, little-endian f32.
//!
//! Output, one line each:
//! - `INFO ...` (sizes, arena use; informational),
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

static MODEL: &[u8] = include_bytes!("../data/model.sgw");
static CONTROL: &[u8] = include_bytes!("../data/control.f32");
static LATENTS: &[u8] = include_bytes!("../data/latents.f32");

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

    // SAFETY: the only reference ever made to ARENA, taken once here in `main`, which
    // never returns; no interrupt handler touches it.
    let arena: &'static mut [f32; ARENA_CAP] = unsafe { &mut *core::ptr::addr_of_mut!(ARENA) };
    let mut synth = match Synthesizer::new(&model, &mut arena[..need], 0) {
        Ok(sy) => sy,
        Err(e) => fail(&mut out, format_args!("Synthesizer::new: {e}")),
    };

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
        let r = synth.push_control_with_latent(&frame[..c], latent, &mut |p: PoseFrame<'_>| {
            line.clear();
            let mut ok = write!(line, "POSE {} {}", p.index, p.generated as u8).is_ok();
            for v in p.standardised {
                ok &= write!(line, " {:08x}", v.to_bits()).is_ok();
            }
            ok &= line.write_str("\n").is_ok();
            bad_line |= !ok;
            emit(&mut out, &line);
            poses += 1;
        });
        if let Err(e) = r {
            fail(&mut out, format_args!("control frame {i}: {e}"));
        }
        if bad_line {
            fail(&mut out, format_args!("a POSE line overflowed its buffer"));
        }
    }
    if used != latents {
        fail(&mut out, format_args!("used {used} of {latents} latents"));
    }
    line.clear();
    let _ = writeln!(line, "DONE {poses}");
    emit(&mut out, &line);
    debug::exit(debug::EXIT_SUCCESS);
    loop {
        cortex_m::asm::bkpt();
    }
}
