//! The portable reference variant: plain Rust (no `unsafe` here; aligned weights are viewed
//! as typed slices through [`crate::typed`]). Fixed-width chunks with
//! independent accumulators let the compiler vectorise it for whatever the build targets.

use crate::activation::{gru_cell_with, lstm_cell_with};
use crate::typed::{f32s, u16s};
use crate::{float_rows, int_rows, int_rows4_interleaved, typed_rows, ROWS4_PIECE};

const LANES: usize = 8;

/// `sum_i value(row[i]) * x[i]`: `LANES` independent accumulators, then the tail. Every
/// float dot below sums in this order, so bytes and typed weights give the same bits.
#[inline(always)]
fn dot_lanes<E>(row: &[E], x: &[f32], value: impl Fn(&E) -> f32) -> f32 {
    let mut acc = [0f32; LANES];
    let rows = row.chunks_exact(LANES);
    let xs = x.chunks_exact(LANES);
    let (row_tail, x_tail) = (rows.remainder(), xs.remainder());
    for (r, xv) in rows.zip(xs) {
        for l in 0..LANES {
            acc[l] += value(&r[l]) * xv[l];
        }
    }
    let mut sum = acc.iter().sum::<f32>();
    for (r, xv) in row_tail.iter().zip(x_tail) {
        sum += value(r) * xv;
    }
    sum
}

/// Dot product of one f32 row (little-endian bytes) with `x`.
#[inline]
pub fn dot_f32(row: &[u8], x: &[f32]) -> f32 {
    dot_lanes(row.as_chunks::<4>().0, x, |b| f32::from_le_bytes(*b))
}

/// As [`dot_f32`] with the row already typed (aligned weights).
#[inline]
pub fn dot_f32_typed(row: &[f32], x: &[f32]) -> f32 {
    dot_lanes(row, x, |v| *v)
}

/// Half to single precision without branches, so the loop vectorises: the exponent and
/// mantissa bits moved into f32 position and scaled by 2^112 give every normal and subnormal
/// half exactly (infinities and NaNs, which export never writes, become large finite values).
#[inline]
pub fn f16_to_f32(h: u16) -> f32 {
    let magnitude = f32::from_bits(((h & 0x7FFF) as u32) << 13) * f32::from_bits(0x7780_0000);
    f32::from_bits(magnitude.to_bits() | (((h & 0x8000) as u32) << 16))
}

/// Dot product of one f16 row (little-endian bytes) with `x`.
#[inline]
pub fn dot_f16(row: &[u8], x: &[f32]) -> f32 {
    dot_lanes(row.as_chunks::<2>().0, x, |b| {
        f16_to_f32(u16::from_le_bytes(*b))
    })
}

/// As [`dot_f16`] with the row already typed (aligned weights).
#[inline]
pub fn dot_f16_typed(row: &[u16], x: &[f32]) -> f32 {
    dot_lanes(row, x, |h| f16_to_f32(*h))
}

/// Exact i32 dot product of int8 weights with quantised activations (one block).
#[inline]
pub fn dot_i8(row: &[u8], xq: &[i16]) -> i32 {
    let mut acc = [0i32; LANES];
    let rows = row.chunks_exact(LANES);
    let xs = xq.chunks_exact(LANES);
    let (row_tail, x_tail) = (rows.remainder(), xs.remainder());
    for (r, xv) in rows.zip(xs) {
        for l in 0..LANES {
            acc[l] = acc[l].wrapping_add(r[l] as i8 as i32 * xv[l] as i32);
        }
    }
    let mut sum = acc.iter().fold(0i32, |a, &b| a.wrapping_add(b));
    for (r, xv) in row_tail.iter().zip(x_tail) {
        sum = sum.wrapping_add(*r as i8 as i32 * *xv as i32);
    }
    sum
}

pub(crate) fn matvec_f32(w: &[u8], x: &[f32], y: &mut [f32], accumulate: bool) {
    match f32s(w) {
        Some(w) => typed_rows(w, x, y, accumulate, dot_f32_typed),
        None => float_rows(w, 4, x, y, accumulate, dot_f32),
    }
}

pub(crate) fn matvec_f16(w: &[u8], x: &[f32], y: &mut [f32], accumulate: bool) {
    match u16s(w) {
        Some(w) => typed_rows(w, x, y, accumulate, dot_f16_typed),
        None => float_rows(w, 2, x, y, accumulate, dot_f16),
    }
}

pub(crate) fn matvec_i8(
    values: &[u8],
    scales: &[u8],
    x: &[f32],
    xq: &mut [i16],
    y: &mut [f32],
    accumulate: bool,
) {
    int_rows(values, scales, x, xq, y, accumulate, dot_i8)
}

/// The four-row interleaved layout ([`crate::rows4_index`]), 8-bit activations.
pub(crate) fn matvec_i8_rows4(
    values: &[u8],
    scales: &[u8],
    x: &[f32],
    xq: &mut [i16],
    y: &mut [f32],
    accumulate: bool,
) {
    int_rows4_interleaved(values, scales, x, xq, y, accumulate, |_| {}, block_i8_rows4)
}

/// The four rows' exact sums over one group's block of the interleaved layout: per piece and
/// column, the activation loaded once for the four rows (64 bytes apart), one accumulator
/// per row.
#[inline]
pub fn block_i8_rows4(bytes: &[u8], xq: &[i16]) -> [i32; 4] {
    let mut acc = [0i32; 4];
    for (piece, xp) in bytes
        .chunks_exact(4 * ROWS4_PIECE)
        .zip(xq.chunks(ROWS4_PIECE))
    {
        let (rows, _) = piece.as_chunks::<ROWS4_PIECE>();
        let [r0, r1, r2, r3] = rows else {
            continue;
        };
        let columns = xp.iter().zip(r0).zip(r1).zip(r2).zip(r3);
        for ((((&x, &w0), &w1), &w2), &w3) in columns {
            let x = x as i32;
            for (a, w) in acc.iter_mut().zip([w0, w1, w2, w3]) {
                *a = a.wrapping_add(w as i8 as i32 * x);
            }
        }
    }
    acc
}

/// [`dot_i8`] of four rows against the same activations.
#[inline]
pub fn dot4_i8(rows: [&[u8]; 4], xq: &[i16]) -> [i32; 4] {
    rows.map(|r| dot_i8(r, xq))
}

/// The reference nonlinearities: libm's, or with `fast-math` the vectorising approximations
/// of [`crate::activation`] (what the SIMD variants use).
#[cfg(not(feature = "fast-math"))]
mod nonlinear {
    #[inline(always)]
    pub fn sigmoid(x: f32) -> f32 {
        1.0 / (1.0 + libm::expf(-x))
    }
    #[inline(always)]
    pub fn tanh(x: f32) -> f32 {
        libm::tanhf(x)
    }
}
#[cfg(feature = "fast-math")]
mod nonlinear {
    pub use crate::activation::{sigmoid, tanh};
}

pub(crate) fn lstm_cell(gates: &[f32], c: &mut [f32], h: &mut [f32]) {
    lstm_cell_with(gates, c, h, nonlinear::sigmoid, nonlinear::tanh)
}

pub(crate) fn gru_cell(gi: &[f32], gh: &[f32], h: &mut [f32]) {
    gru_cell_with(gi, gh, h, nonlinear::sigmoid, nonlinear::tanh)
}

/// See [`crate::Kernels::sum_words`]: eight independent lanes, which the compiler vectorises
/// for whatever the build targets.
pub fn sum_words(bytes: &[u8]) -> u64 {
    let mut lanes = [0u64; 8];
    let mut lines = bytes.chunks_exact(64);
    for line in &mut lines {
        for (l, w) in lanes.iter_mut().zip(line.as_chunks::<8>().0) {
            *l = l.wrapping_add(u64::from_le_bytes(*w));
        }
    }
    sum_tail(
        lines.remainder(),
        lanes.iter().fold(0, |a, &l| a.wrapping_add(l)),
    )
}

/// `sum` plus the words, then the single bytes, of what a loop over lines left: the SIMD
/// variants' tail too.
pub(crate) fn sum_tail(tail: &[u8], sum: u64) -> u64 {
    let (words, bytes) = tail.as_chunks::<8>();
    let sum = words
        .iter()
        .fold(sum, |a, w| a.wrapping_add(u64::from_le_bytes(*w)));
    bytes.iter().fold(sum, |a, &b| a.wrapping_add(b as u64))
}
