//! AVX2 + FMA + F16C: 8 f32 lanes, four independent accumulators (32 columns per step).

use super::prefetch_ahead;
use crate::activation::{gru_cell_with, lstm_cell_with, sigmoid, tanh};
use crate::scalar;
use crate::{float_rows, int_rows, int_rows4_interleaved, ROWS4_PIECE};
use core::arch::x86_64::*;

pub(super) fn matvec_f32(w: &[u8], x: &[f32], y: &mut [f32], accumulate: bool) {
    // SAFETY: this function is only reachable through `super::avx2()`, which checked that the
    // CPU has AVX2, FMA and F16C.
    unsafe { matvec_f32_rows(w, x, y, accumulate) }
}

/// The row loop compiled with the variant's features, so that each row's dot inlines.
#[target_feature(enable = "avx2,fma")]
fn matvec_f32_rows(w: &[u8], x: &[f32], y: &mut [f32], accumulate: bool) {
    float_rows(w, 4, x, y, accumulate, |r, x| dot_f32(r, x))
}

pub(super) fn matvec_f16(w: &[u8], x: &[f32], y: &mut [f32], accumulate: bool) {
    // SAFETY: as in `matvec_f32`, the CPU has AVX2, FMA and F16C.
    unsafe { matvec_f16_rows(w, x, y, accumulate) }
}

/// The row loop compiled with the variant's features, so that each row's dot inlines.
#[target_feature(enable = "avx2,fma,f16c")]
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
    // SAFETY: as in `matvec_f32`, the CPU has AVX2.
    unsafe { matvec_i8_rows(values, scales, x, xq, y, accumulate) }
}

/// The row loop compiled with the variant's features, so that each row's dot inlines.
#[target_feature(enable = "avx2")]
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
    // SAFETY: as in `matvec_f32`, the CPU has AVX2.
    unsafe { matvec_i8_rows4_pieces(values, scales, x, xq, y, accumulate) }
}

/// The interleaved layout: 8-bit activations, each group's block through [`block_i8_rows4`].
#[target_feature(enable = "avx2")]
fn matvec_i8_rows4_pieces(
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
        |_| {},
        |w, x| block_i8_rows4(w, x),
    )
}

/// The four rows' exact sums over one group's block of the interleaved layout (256 bytes per
/// piece): each row's 64 bytes widened to i16 and multiplied pairwise (`vpmaddwd`) with the
/// piece's activations, loaded once for the four rows. Past the block's last column the
/// activations read as zero (a zeroed copy), so the padding's weights count for nothing.
#[target_feature(enable = "avx2")]
#[inline]
fn block_i8_rows4(w: &[u8], xq: &[i16]) -> [i32; 4] {
    let n = xq.len();
    let pieces = n.div_ceil(ROWS4_PIECE);
    if w.len() < pieces * 4 * ROWS4_PIECE {
        return [0; 4];
    }
    let mut acc = [_mm256_setzero_si256(); 4];
    for k in 0..pieces {
        let c = k * ROWS4_PIECE;
        let mut last = [0i16; ROWS4_PIECE];
        let xs = match xq.get(c..c + ROWS4_PIECE) {
            Some(xs) => xs,
            None => {
                last[..n - c].copy_from_slice(&xq[c..]);
                &last
            }
        };
        // SAFETY: `xs` is 64 i16: four loads of 16.
        let xv: [__m256i; 4] =
            core::array::from_fn(|j| unsafe { _mm256_loadu_si256(xs.as_ptr().add(16 * j).cast()) });
        let piece = w.as_ptr().wrapping_add(4 * c);
        prefetch_ahead(piece);
        for (r, a) in acc.iter_mut().enumerate() {
            for (j, &x) in xv.iter().enumerate() {
                // SAFETY: piece k's four 64-byte rows are inside `w` (checked above): 16
                // bytes of row r from column 16 j.
                let wv = unsafe {
                    _mm256_cvtepi8_epi16(_mm_loadu_si128(
                        piece.add(r * ROWS4_PIECE + 16 * j).cast(),
                    ))
                };
                *a = _mm256_add_epi32(*a, _mm256_madd_epi16(wv, x));
            }
        }
    }
    acc.map(|a| hsum_epi32(a))
}

#[target_feature(enable = "avx2")]
#[inline]
fn hsum_ps(v: __m256) -> f32 {
    let s = _mm_add_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps(v, 1));
    let s = _mm_add_ps(s, _mm_movehl_ps(s, s));
    let s = _mm_add_ss(s, _mm_shuffle_ps(s, s, 1));
    _mm_cvtss_f32(s)
}

#[target_feature(enable = "avx2")]
#[inline]
fn hsum_epi32(v: __m256i) -> i32 {
    let s = _mm_add_epi32(_mm256_castsi256_si128(v), _mm256_extracti128_si256(v, 1));
    let s = _mm_add_epi32(s, _mm_shuffle_epi32(s, 0b01_00_11_10));
    let s = _mm_add_epi32(s, _mm_shuffle_epi32(s, 0b10_11_00_01));
    _mm_cvtsi128_si32(s)
}

/// `row` holds `x.len()` little-endian f32 (checked by the caller's chunking).
#[target_feature(enable = "avx2,fma")]
#[inline]
fn dot_f32(row: &[u8], x: &[f32]) -> f32 {
    let n = x.len().min(row.len() / 4);
    let (rp, xp) = (row.as_ptr(), x.as_ptr());
    let mut acc = [_mm256_setzero_ps(); 4];
    let mut c = 0;
    while c + 32 <= n {
        for (k, a) in acc.iter_mut().enumerate() {
            let i = c + 8 * k;
            // One prefetch per 64-byte line (two steps of 8 f32).
            if k % 2 == 0 {
                prefetch_ahead(rp.wrapping_add(4 * i));
            }
            // SAFETY: i + 8 <= n, so 8 f32 of `x` and 32 bytes of `row` from element i are
            // in bounds; loadu has no alignment requirement.
            let (wv, xv) = unsafe {
                (
                    _mm256_loadu_ps(rp.add(4 * i).cast()),
                    _mm256_loadu_ps(xp.add(i)),
                )
            };
            *a = _mm256_fmadd_ps(wv, xv, *a);
        }
        c += 32;
    }
    while c + 8 <= n {
        // SAFETY: c + 8 <= n, as above.
        let (wv, xv) = unsafe {
            (
                _mm256_loadu_ps(rp.add(4 * c).cast()),
                _mm256_loadu_ps(xp.add(c)),
            )
        };
        acc[0] = _mm256_fmadd_ps(wv, xv, acc[0]);
        c += 8;
    }
    let s = _mm256_add_ps(_mm256_add_ps(acc[0], acc[1]), _mm256_add_ps(acc[2], acc[3]));
    hsum_ps(s) + scalar::dot_f32(&row[4 * c..], &x[c..])
}

/// `row` holds `x.len()` little-endian f16.
#[target_feature(enable = "avx2,fma,f16c")]
#[inline]
fn dot_f16(row: &[u8], x: &[f32]) -> f32 {
    let n = x.len().min(row.len() / 2);
    let (rp, xp) = (row.as_ptr(), x.as_ptr());
    let mut acc = [_mm256_setzero_ps(); 4];
    let mut c = 0;
    while c + 32 <= n {
        for (k, a) in acc.iter_mut().enumerate() {
            let i = c + 8 * k;
            // One prefetch per 64-byte line (a whole step of 32 f16).
            if k == 0 {
                prefetch_ahead(rp.wrapping_add(2 * i));
            }
            // SAFETY: i + 8 <= n: 16 bytes of `row` and 8 f32 of `x` from element i are in
            // bounds; unaligned loads.
            let (wv, xv) = unsafe {
                (
                    _mm256_cvtph_ps(_mm_loadu_si128(rp.add(2 * i).cast())),
                    _mm256_loadu_ps(xp.add(i)),
                )
            };
            *a = _mm256_fmadd_ps(wv, xv, *a);
        }
        c += 32;
    }
    while c + 8 <= n {
        // SAFETY: c + 8 <= n, as above.
        let (wv, xv) = unsafe {
            (
                _mm256_cvtph_ps(_mm_loadu_si128(rp.add(2 * c).cast())),
                _mm256_loadu_ps(xp.add(c)),
            )
        };
        acc[0] = _mm256_fmadd_ps(wv, xv, acc[0]);
        c += 8;
    }
    let s = _mm256_add_ps(_mm256_add_ps(acc[0], acc[1]), _mm256_add_ps(acc[2], acc[3]));
    hsum_ps(s) + scalar::dot_f16(&row[2 * c..], &x[c..])
}

/// Exact i32 sum of `row[c] * xq[c]` (one block): weights widened to i16, `vpmaddwd`.
#[target_feature(enable = "avx2")]
#[inline]
fn dot_i8(row: &[u8], xq: &[i16]) -> i32 {
    let n = xq.len().min(row.len());
    let (rp, xp) = (row.as_ptr(), xq.as_ptr());
    let mut acc = [_mm256_setzero_si256(); 2];
    let mut c = 0;
    while c + 32 <= n {
        for (k, a) in acc.iter_mut().enumerate() {
            let i = c + 16 * k;
            // One prefetch per 64-byte line (every other step of 32 bytes).
            if k == 0 && c % 64 == 0 {
                prefetch_ahead(rp.wrapping_add(i));
            }
            // SAFETY: i + 16 <= n: 16 bytes of `row` and 16 i16 of `xq` from i are in
            // bounds; unaligned loads.
            let (wv, xv) = unsafe {
                (
                    _mm256_cvtepi8_epi16(_mm_loadu_si128(rp.add(i).cast())),
                    _mm256_loadu_si256(xp.add(i).cast()),
                )
            };
            *a = _mm256_add_epi32(*a, _mm256_madd_epi16(wv, xv));
        }
        c += 32;
    }
    let s = hsum_epi32(_mm256_add_epi32(acc[0], acc[1]));
    s.wrapping_add(scalar::dot_i8(&row[c..], &xq[c..]))
}

pub(super) fn lstm_cell(gates: &[f32], c: &mut [f32], h: &mut [f32]) {
    // SAFETY: only reachable through `super::avx2()`, which checked AVX2, FMA and F16C.
    unsafe { lstm_cell_vectorised(gates, c, h) }
}

pub(super) fn gru_cell(gi: &[f32], gh: &[f32], h: &mut [f32]) {
    // SAFETY: only reachable through `super::avx2()`, which checked AVX2, FMA and F16C.
    unsafe { gru_cell_vectorised(gi, gh, h) }
}

/// The approximate nonlinearities, vectorised by the compiler under the variant's features.
#[target_feature(enable = "avx2,fma")]
fn lstm_cell_vectorised(gates: &[f32], c: &mut [f32], h: &mut [f32]) {
    lstm_cell_with(gates, c, h, sigmoid, tanh)
}

#[target_feature(enable = "avx2,fma")]
fn gru_cell_vectorised(gi: &[f32], gh: &[f32], h: &mut [f32]) {
    gru_cell_with(gi, gh, h, sigmoid, tanh)
}

pub(super) fn sum_words(bytes: &[u8]) -> u64 {
    // SAFETY: only reachable through `super::avx2()`, which checked AVX2.
    unsafe { sum_words_ymm(bytes) }
}

/// Four 32-byte loads per step into four accumulators of four u64 lanes.
#[target_feature(enable = "avx2")]
fn sum_words_ymm(bytes: &[u8]) -> u64 {
    let mut acc = [_mm256_setzero_si256(); 4];
    let mut blocks = bytes.chunks_exact(128);
    for block in &mut blocks {
        let p = block.as_ptr();
        for (k, a) in acc.iter_mut().enumerate() {
            // SAFETY: `block` is 128 bytes: bytes 32k .. 32k + 32 are in it; unaligned load.
            *a = _mm256_add_epi64(*a, unsafe { _mm256_loadu_si256(p.add(32 * k).cast()) });
        }
    }
    let s = _mm256_add_epi64(
        _mm256_add_epi64(acc[0], acc[1]),
        _mm256_add_epi64(acc[2], acc[3]),
    );
    let mut lanes = [0u64; 4];
    // SAFETY: `lanes` is 32 writable bytes; storeu needs no alignment.
    unsafe { _mm256_storeu_si256(lanes.as_mut_ptr().cast(), s) };
    let sum = lanes.iter().fold(0u64, |a, &l| a.wrapping_add(l));
    scalar::sum_tail(blocks.remainder(), sum)
}
