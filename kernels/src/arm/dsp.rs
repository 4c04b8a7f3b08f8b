//! int8 with the ARMv7E-M DSP instructions: SXTB16 sign-extends bytes 0 and 2 (or, rotated by
//! 8, bytes 1 and 3) of a weight word into two i16 lanes, and SMLAD adds both lane products
//! of two words to an accumulator. So the activations are arranged once per vector as
//! (x0, x2), (x1, x3) per group of four, and each four weights take one load, two SXTB16,
//! two activation loads and two SMLAD. The sums are exact i32 as in every variant, so the
//! results are the scalar reference's bits.

use crate::{int_rows4, int_rows4_interleaved, ROWS4_PIECE};

/// `acc + lo(a) lo(b) + hi(a) hi(b)`, lanes signed 16-bit.
#[inline(always)]
fn smlad(a: u32, b: u32, acc: i32) -> i32 {
    let out: i32;
    // SAFETY: `dsp()` hands this variant out only in a build for a DSP-extension core
    // (`cortex-m-dsp`); the instruction reads three registers and writes one (and the sticky
    // Q flag, which nothing reads), touching no memory.
    unsafe {
        core::arch::asm!(
            "smlad {out}, {a}, {b}, {acc}",
            out = lateout(reg) out,
            a = in(reg) a,
            b = in(reg) b,
            acc = in(reg) acc,
            options(pure, nomem, nostack, preserves_flags),
        );
    }
    out
}

/// Bytes 0 and 2 of `w`, sign-extended into the low and high i16 lanes.
#[inline(always)]
fn sxtb16(w: u32) -> u32 {
    let out: u32;
    // SAFETY: as for `smlad`: a register-only instruction of the DSP extension.
    unsafe {
        core::arch::asm!(
            "sxtb16 {out}, {w}",
            out = lateout(reg) out,
            w = in(reg) w,
            options(pure, nomem, nostack, preserves_flags),
        );
    }
    out
}

/// Bytes 1 and 3 of `w`, sign-extended into the low and high i16 lanes.
#[inline(always)]
fn sxtb16_ror8(w: u32) -> u32 {
    let out: u32;
    // SAFETY: as for `smlad`: a register-only instruction of the DSP extension.
    unsafe {
        core::arch::asm!(
            "sxtb16 {out}, {w}, ror #8",
            out = lateout(reg) out,
            w = in(reg) w,
            options(pure, nomem, nostack, preserves_flags),
        );
    }
    out
}

/// Two i16 as one word, the first in the low half.
#[inline(always)]
fn pair(lo: i16, hi: i16) -> u32 {
    (lo as u16 as u32) | ((hi as u16 as u32) << 16)
}

/// Within each whole group of four: (x0, x1, x2, x3) -> (x0, x2, x1, x3); a tail stays.
fn arrange(xq: &mut [i16]) {
    for g in xq.chunks_exact_mut(4) {
        g.swap(1, 2);
    }
}

/// Exact dot of int8 weights with activations arranged by [`arrange`] (the block starts on a
/// group boundary; its tail of fewer than four is in natural order).
fn dot_i8(row: &[u8], xq: &[i16]) -> i32 {
    let mut acc = 0i32;
    let groups = row.chunks_exact(4);
    let tail = groups.remainder();
    let xs = xq.chunks_exact(4);
    let x_tail = xs.remainder();
    for (w, x) in groups.zip(xs) {
        let w = u32::from_le_bytes([w[0], w[1], w[2], w[3]]);
        acc = smlad(sxtb16(w), pair(x[0], x[1]), acc); // w0 x0 + w2 x2
        acc = smlad(sxtb16_ror8(w), pair(x[2], x[3]), acc); // w1 x1 + w3 x3
    }
    for (&w, &x) in tail.iter().zip(x_tail) {
        acc = acc.wrapping_add(w as i8 as i32 * x as i32);
    }
    acc
}

pub(super) fn matvec_i8(
    values: &[u8],
    scales: &[u8],
    x: &[f32],
    xq: &mut [i16],
    y: &mut [f32],
    accumulate: bool,
) {
    let dot4 = |r: [&[u8]; 4], x: &[i16]| {
        [
            dot_i8(r[0], x),
            dot_i8(r[1], x),
            dot_i8(r[2], x),
            dot_i8(r[3], x),
        ]
    };
    int_rows4(values, scales, x, xq, y, accumulate, arrange, dot_i8, dot4)
}

/// The interleaved layout: 8-bit activations arranged as for [`dot_i8`] (pieces start on
/// groups of four), each row's accumulator carried across its pieces.
pub(super) fn matvec_i8_rows4(
    values: &[u8],
    scales: &[u8],
    x: &[f32],
    xq: &mut [i16],
    y: &mut [f32],
    accumulate: bool,
) {
    int_rows4_interleaved(
        values,
        scales,
        x,
        xq,
        y,
        accumulate,
        arrange,
        block_i8_rows4,
    )
}

/// The little-endian words of `p` (a multiple of four bytes long).
fn words(p: &[u8]) -> impl Iterator<Item = u32> + '_ {
    p.chunks_exact(4)
        .map(|w| u32::from_le_bytes([w[0], w[1], w[2], w[3]]))
}

/// The four rows' exact sums over one group's block of the interleaved layout: per four
/// columns, the two arranged activation words loaded once for the four rows (64 bytes apart),
/// then per row one weight word, two SXTB16 and two SMLAD.
fn block_i8_rows4(bytes: &[u8], xq: &[i16]) -> [i32; 4] {
    let mut acc = [0i32; 4];
    for (piece, xp) in bytes
        .chunks_exact(4 * ROWS4_PIECE)
        .zip(xq.chunks(ROWS4_PIECE))
    {
        let (p0, rest) = piece.split_at(ROWS4_PIECE);
        let (p1, rest) = rest.split_at(ROWS4_PIECE);
        let (p2, p3) = rest.split_at(ROWS4_PIECE);
        let xs = xp.chunks_exact(4);
        let x_tail = xs.remainder();
        let columns = xs
            .zip(words(p0))
            .zip(words(p1))
            .zip(words(p2))
            .zip(words(p3));
        for ((((x, w0), w1), w2), w3) in columns {
            let (x02, x13) = (pair(x[0], x[1]), pair(x[2], x[3]));
            for (a, w) in acc.iter_mut().zip([w0, w1, w2, w3]) {
                *a = smlad(sxtb16(w), x02, *a);
                *a = smlad(sxtb16_ror8(w), x13, *a);
            }
        }
        let done = xp.len() - x_tail.len();
        for (a, row) in acc.iter_mut().zip([p0, p1, p2, p3]) {
            for (&w, &x) in row[done..].iter().zip(x_tail) {
                *a = a.wrapping_add(w as i8 as i32 * x as i32);
            }
        }
    }
    acc
}
