//! NEON with the dot-product extension (ARMv8.2 `dotprod`): the int8 products by `sdot`, 16
//! signed bytes times 16 signed bytes into four i32 lanes per instruction. Everything else is
//! the plain NEON variant's.
//!
//! `sdot` multiplies bytes, and the quantised activations have 13 bits, so each is split once
//! per vector into a high and a low byte, `x = 128 h + l` with `h = (x + 64) >> 7` in
//! `-32..=32` and `l` in `-64..=63`; a row's sum is `128 sum(w h) + sum(w l)`, exact in i32
//! (the total is what the other variants compute, below 2^31 by `INT_BLOCK`), so the results
//! are the same bits as the scalar reference's.

use crate::int_rows4;
use crate::scalar;
use core::arch::aarch64::*;
use core::arch::asm;

pub(super) fn matvec_i8(
    values: &[u8],
    scales: &[u8],
    x: &[f32],
    xq: &mut [i16],
    y: &mut [f32],
    accumulate: bool,
) {
    // SAFETY: only reachable through `super::neon_dotprod()`, which checked NEON and the
    // dot-product extension.
    unsafe { matvec_i8_rows(values, scales, x, xq, y, accumulate) }
}

/// The row loop compiled with the variant's features, so that each row's dot inlines.
#[target_feature(enable = "neon,dotprod")]
fn matvec_i8_rows(
    values: &[u8],
    scales: &[u8],
    x: &[f32],
    xq: &mut [i16],
    y: &mut [f32],
    accumulate: bool,
) {
    int_rows4(
        values,
        scales,
        x,
        xq,
        y,
        accumulate,
        split_bytes,
        |r, x| dot4([r, r, r, r], x)[0],
        |r, x| dot4(r, x),
    )
}

pub(super) fn matvec_i8_rows4(
    values: &[u8],
    scales: &[u8],
    x: &[f32],
    xq: &mut [i16],
    y: &mut [f32],
    accumulate: bool,
) {
    // SAFETY: only reachable through `super::neon_dotprod()`, which checked NEON and the
    // dot-product extension.
    unsafe { rows4_sdot(values, scales, x, xq, y, accumulate) }
}

/// The interleaved layout ([`super::rows4_bytes`]): the byte activations straight into
/// `sdot` (signed by signed bytes; no split into high and low bytes).
#[target_feature(enable = "neon,dotprod")]
fn rows4_sdot(
    values: &[u8],
    scales: &[u8],
    x: &[f32],
    xq: &mut [i16],
    y: &mut [f32],
    accumulate: bool,
) {
    super::rows4_bytes(values, scales, x, xq, y, accumulate, |a, w, x| {
        sdot(a, w, x)
    })
}

/// Rewrites each full group of 16 quantised activations, in place, as its 16 low bytes then
/// its 16 high bytes (see the module doc); the last `len % 16` stay i16 for the scalar tail.
/// Groups never straddle an `INT_BLOCK` boundary (4096 is a multiple of 16).
fn split_bytes(xq: &mut [i16]) {
    for group in xq.chunks_exact_mut(16) {
        let mut bytes = [0u8; 32];
        for (i, &x) in group.iter().enumerate() {
            let high = (x + 64) >> 7;
            let low = x - 128 * high;
            bytes[i] = low as i8 as u8;
            bytes[16 + i] = high as i8 as u8;
        }
        // Native byte order: the group's memory then holds `bytes` in order.
        for (v, pair) in group.iter_mut().zip(bytes.chunks_exact(2)) {
            *v = i16::from_ne_bytes([pair[0], pair[1]]);
        }
    }
}

/// `acc + sum of four byte products` per lane.
#[target_feature(enable = "neon,dotprod")]
#[inline]
fn sdot(mut acc: int32x4_t, w: int8x16_t, x: int8x16_t) -> int32x4_t {
    // SAFETY: `sdot` reads and writes only these registers (no memory, no stack, no flags),
    // and this function is compiled for CPUs with the dot-product extension.
    unsafe {
        asm!(
            "sdot {acc:v}.4s, {w:v}.16b, {x:v}.16b",
            acc = inout(vreg) acc,
            w = in(vreg) w,
            x = in(vreg) x,
            options(pure, nomem, nostack, preserves_flags)
        );
    }
    acc
}

/// The exact i32 sums of four rows against one block of split activations (a single row
/// passes itself four times: one code path is worth the redundant streams).
#[target_feature(enable = "neon,dotprod")]
#[inline]
fn dot4(rows: [&[u8]; 4], xq: &[i16]) -> [i32; 4] {
    let n = rows.iter().fold(xq.len(), |n, r| n.min(r.len()));
    let full = n / 16 * 16;
    let xb = xq.as_ptr().cast::<i8>();
    let rp = rows.map(|r| r.as_ptr().cast::<i8>());
    let mut low = [vdupq_n_s32(0); 4];
    let mut high = [vdupq_n_s32(0); 4];
    let mut c = 0;
    while c < full {
        // SAFETY: c + 16 <= n <= xq.len(): the group of elements c..c + 16 is the 32 bytes of
        // `xq` from byte 2c (its low then its high bytes, `split_bytes`).
        let (xl, xh) = unsafe { (vld1q_s8(xb.add(2 * c)), vld1q_s8(xb.add(2 * c + 16))) };
        for ((lo, hi), p) in low.iter_mut().zip(high.iter_mut()).zip(rp) {
            // SAFETY: c + 16 <= n <= the row's length: 16 bytes of the row from c.
            let w = unsafe { vld1q_s8(p.add(c)) };
            *lo = sdot(*lo, w, xl);
            *hi = sdot(*hi, w, xh);
        }
        c += 16;
    }
    core::array::from_fn(|i| {
        let (h, l) = (vaddvq_s32(high[i]), vaddvq_s32(low[i]));
        h.wrapping_mul(128)
            .wrapping_add(l)
            .wrapping_add(scalar::dot_i8(&rows[i][c..n], &xq[c..n]))
    })
}
