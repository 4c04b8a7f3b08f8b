//! NEON: 4 f32 lanes, four independent accumulators (16 columns per step); f16 widened with
//! the scalar variant's exact bit conversion; int8 widened to i16 and multiplied into i32
//! with `smlal`.

use crate::activation::{gru_cell_with, lstm_cell_with, sigmoid, tanh};
use crate::scalar;
use crate::{float_rows, int_rows};
use core::arch::aarch64::*;

pub(super) fn matvec_f32(w: &[u8], x: &[f32], y: &mut [f32], accumulate: bool) {
    // SAFETY: only reachable through `super::neon()`, which checked that the CPU has NEON.
    unsafe { matvec_f32_rows(w, x, y, accumulate) }
}

/// The row loop compiled with the variant's features, so that each row's dot inlines.
#[target_feature(enable = "neon")]
fn matvec_f32_rows(w: &[u8], x: &[f32], y: &mut [f32], accumulate: bool) {
    float_rows(w, 4, x, y, accumulate, |r, x| dot_f32(r, x))
}

pub(super) fn matvec_f16(w: &[u8], x: &[f32], y: &mut [f32], accumulate: bool) {
    // SAFETY: as in `matvec_f32`, the CPU has NEON.
    unsafe { matvec_f16_rows(w, x, y, accumulate) }
}

/// The row loop compiled with the variant's features, so that each row's dot inlines.
#[target_feature(enable = "neon")]
fn matvec_f16_rows(w: &[u8], x: &[f32], y: &mut [f32], accumulate: bool) {
    float_rows(w, 2, x, y, accumulate, |r, x| dot_f16(r, x))
}

pub(super) fn matvec_i8(
    values: &[u8],
    scales: &[u8],
    x: &[f32],
    xq: &mut [i16],
    y: &mut [f32],
    accumulate: bool,
) {
    // SAFETY: as in `matvec_f32`, the CPU has NEON.
    unsafe { matvec_i8_rows(values, scales, x, xq, y, accumulate) }
}

/// The row loop compiled with the variant's features, so that each row's dot inlines.
#[target_feature(enable = "neon")]
fn matvec_i8_rows(
    values: &[u8],
    scales: &[u8],
    x: &[f32],
    xq: &mut [i16],
    y: &mut [f32],
    accumulate: bool,
) {
    int_rows(values, scales, x, xq, y, accumulate, |r, x| dot_i8(r, x))
}

pub(super) fn matvec_i8_rows4(
    values: &[u8],
    scales: &[u8],
    x: &[f32],
    xq: &mut [i16],
    y: &mut [f32],
    accumulate: bool,
) {
    // SAFETY: as in `matvec_f32`, the CPU has NEON.
    unsafe { matvec_i8_rows4_pieces(values, scales, x, xq, y, accumulate) }
}

/// The interleaved layout ([`super::rows4_bytes`]): byte products by `smull` (they fit i16),
/// pairwise into i32 by `sadalp`.
#[target_feature(enable = "neon")]
fn matvec_i8_rows4_pieces(
    values: &[u8],
    scales: &[u8],
    x: &[f32],
    xq: &mut [i16],
    y: &mut [f32],
    accumulate: bool,
) {
    super::rows4_bytes(values, scales, x, xq, y, accumulate, |a, w, x| {
        let a = vpadalq_s16(a, vmull_s8(vget_low_s8(w), vget_low_s8(x)));
        vpadalq_s16(a, vmull_high_s8(w, x))
    })
}

/// `row` holds `x.len()` little-endian f32 (checked by the caller's chunking).
#[target_feature(enable = "neon")]
#[inline]
fn dot_f32(row: &[u8], x: &[f32]) -> f32 {
    let n = x.len().min(row.len() / 4);
    let (rp, xp) = (row.as_ptr(), x.as_ptr());
    let mut acc = [vdupq_n_f32(0.0); 4];
    let mut c = 0;
    while c + 16 <= n {
        for (k, a) in acc.iter_mut().enumerate() {
            let i = c + 4 * k;
            // SAFETY: i + 4 <= n: 16 bytes of `row` and 4 f32 of `x` from element i are in
            // bounds; the byte load has no alignment requirement, `x` is f32-aligned.
            let (wv, xv) = unsafe {
                (
                    vreinterpretq_f32_u8(vld1q_u8(rp.add(4 * i))),
                    vld1q_f32(xp.add(i)),
                )
            };
            *a = vfmaq_f32(*a, wv, xv);
        }
        c += 16;
    }
    let s = vaddq_f32(vaddq_f32(acc[0], acc[1]), vaddq_f32(acc[2], acc[3]));
    vaddvq_f32(s) + scalar::dot_f32(&row[4 * c..], &x[c..])
}

/// Four halves (as u32 lanes) to f32, exactly as `scalar::f16_to_f32`.
#[target_feature(enable = "neon")]
#[inline]
fn halves_to_f32(h: uint32x4_t) -> float32x4_t {
    let magnitude = vshlq_n_u32::<13>(vandq_u32(h, vdupq_n_u32(0x7FFF)));
    let scaled = vmulq_f32(
        vreinterpretq_f32_u32(magnitude),
        vdupq_n_f32(f32::from_bits(0x7780_0000)),
    );
    let sign = vshlq_n_u32::<16>(vandq_u32(h, vdupq_n_u32(0x8000)));
    vreinterpretq_f32_u32(vorrq_u32(vreinterpretq_u32_f32(scaled), sign))
}

/// `row` holds `x.len()` little-endian f16.
#[target_feature(enable = "neon")]
#[inline]
fn dot_f16(row: &[u8], x: &[f32]) -> f32 {
    let n = x.len().min(row.len() / 2);
    let (rp, xp) = (row.as_ptr(), x.as_ptr());
    let mut acc = [vdupq_n_f32(0.0); 4];
    let mut c = 0;
    while c + 16 <= n {
        for pair in 0..2 {
            let i = c + 8 * pair;
            // SAFETY: i + 8 <= n: 16 bytes of `row` and 8 f32 of `x` from element i are in
            // bounds; the byte load has no alignment requirement, `x` is f32-aligned.
            let (h, x0, x1) = unsafe {
                (
                    vreinterpretq_u16_u8(vld1q_u8(rp.add(2 * i))),
                    vld1q_f32(xp.add(i)),
                    vld1q_f32(xp.add(i + 4)),
                )
            };
            let lo = halves_to_f32(vmovl_u16(vget_low_u16(h)));
            let hi = halves_to_f32(vmovl_high_u16(h));
            acc[2 * pair] = vfmaq_f32(acc[2 * pair], lo, x0);
            acc[2 * pair + 1] = vfmaq_f32(acc[2 * pair + 1], hi, x1);
        }
        c += 16;
    }
    let s = vaddq_f32(vaddq_f32(acc[0], acc[1]), vaddq_f32(acc[2], acc[3]));
    vaddvq_f32(s) + scalar::dot_f16(&row[2 * c..], &x[c..])
}

/// Exact i32 sum of `row[c] * xq[c]` (one block).
#[target_feature(enable = "neon")]
#[inline]
fn dot_i8(row: &[u8], xq: &[i16]) -> i32 {
    let n = xq.len().min(row.len());
    let (rp, xp) = (row.as_ptr(), xq.as_ptr());
    let mut acc = [vdupq_n_s32(0); 4];
    let mut c = 0;
    while c + 16 <= n {
        // SAFETY: c + 16 <= n: 16 bytes of `row` and 16 i16 of `xq` from c are in bounds;
        // the byte load has no alignment requirement, `xq` is i16-aligned.
        let (w, x0, x1) = unsafe {
            (
                vld1q_s8(rp.add(c).cast()),
                vld1q_s16(xp.add(c)),
                vld1q_s16(xp.add(c + 8)),
            )
        };
        let (w0, w1) = (vmovl_s8(vget_low_s8(w)), vmovl_high_s8(w));
        acc[0] = vmlal_s16(acc[0], vget_low_s16(w0), vget_low_s16(x0));
        acc[1] = vmlal_high_s16(acc[1], w0, x0);
        acc[2] = vmlal_s16(acc[2], vget_low_s16(w1), vget_low_s16(x1));
        acc[3] = vmlal_high_s16(acc[3], w1, x1);
        c += 16;
    }
    let s = vaddq_s32(vaddq_s32(acc[0], acc[1]), vaddq_s32(acc[2], acc[3]));
    vaddvq_s32(s).wrapping_add(scalar::dot_i8(&row[c..], &xq[c..]))
}

pub(super) fn lstm_cell(gates: &[f32], c: &mut [f32], h: &mut [f32]) {
    // SAFETY: only reachable through `super::neon()`, which checked NEON.
    unsafe { lstm_cell_vectorised(gates, c, h) }
}

pub(super) fn gru_cell(gi: &[f32], gh: &[f32], h: &mut [f32]) {
    // SAFETY: only reachable through `super::neon()`, which checked NEON.
    unsafe { gru_cell_vectorised(gi, gh, h) }
}

/// The approximate nonlinearities, vectorised by the compiler under the variant's features.
#[target_feature(enable = "neon")]
fn lstm_cell_vectorised(gates: &[f32], c: &mut [f32], h: &mut [f32]) {
    lstm_cell_with(gates, c, h, sigmoid, tanh)
}

#[target_feature(enable = "neon")]
fn gru_cell_vectorised(gi: &[f32], gh: &[f32], h: &mut [f32]) {
    gru_cell_with(gi, gh, h, sigmoid, tanh)
}
