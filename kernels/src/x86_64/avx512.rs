//! AVX-512 F + BW: 16 f32 lanes, four independent accumulators (64 columns per step), and
//! the recurrent cells. The int8 dots are in `avx512_int8`.

use super::prefetch_ahead;
use crate::activation::{gru_cell_with, lstm_cell_with, sigmoid, tanh};
use crate::float_rows;
use crate::scalar;
use core::arch::x86_64::*;

pub(super) fn matvec_f32(w: &[u8], x: &[f32], y: &mut [f32], accumulate: bool) {
    // SAFETY: only reachable through `super::avx512()` / `avx512vnni()`, which checked that
    // the CPU has AVX-512 F and BW.
    unsafe { matvec_f32_rows(w, x, y, accumulate) }
}

/// The row loop compiled with the variant's features, so that each row's dot inlines.
#[target_feature(enable = "avx512f")]
fn matvec_f32_rows(w: &[u8], x: &[f32], y: &mut [f32], accumulate: bool) {
    float_rows(w, 4, x, y, accumulate, |r, x| dot_f32(r, x))
}

pub(super) fn matvec_f16(w: &[u8], x: &[f32], y: &mut [f32], accumulate: bool) {
    // SAFETY: as in `matvec_f32`, the CPU has AVX-512 F and BW (and VL, which both variants
    // check).
    unsafe { matvec_f16_rows(w, x, y, accumulate) }
}

/// The row loop compiled with the variant's features, so that each row's dot inlines.
#[target_feature(enable = "avx512f,avx512bw,avx512vl")]
fn matvec_f16_rows(w: &[u8], x: &[f32], y: &mut [f32], accumulate: bool) {
    float_rows(w, 2, x, y, accumulate, |r, x| dot_f16(r, x))
}

/// `row` holds `x.len()` little-endian f32 (checked by the caller's chunking).
#[target_feature(enable = "avx512f")]
#[inline]
fn dot_f32(row: &[u8], x: &[f32]) -> f32 {
    let n = x.len().min(row.len() / 4);
    let (rp, xp) = (row.as_ptr(), x.as_ptr());
    let mut acc = [_mm512_setzero_ps(); 4];
    let mut c = 0;
    while c + 64 <= n {
        for (k, a) in acc.iter_mut().enumerate() {
            let i = c + 16 * k;
            prefetch_ahead(rp.wrapping_add(4 * i));
            // SAFETY: i + 16 <= n, so 16 f32 of `x` and 64 bytes of `row` from element i are
            // in bounds; loadu has no alignment requirement.
            let (wv, xv) = unsafe {
                (
                    _mm512_loadu_ps(rp.add(4 * i).cast()),
                    _mm512_loadu_ps(xp.add(i)),
                )
            };
            *a = _mm512_fmadd_ps(wv, xv, *a);
        }
        c += 64;
    }
    while c + 16 <= n {
        // SAFETY: c + 16 <= n, as above.
        let (wv, xv) = unsafe {
            (
                _mm512_loadu_ps(rp.add(4 * c).cast()),
                _mm512_loadu_ps(xp.add(c)),
            )
        };
        acc[0] = _mm512_fmadd_ps(wv, xv, acc[0]);
        c += 16;
    }
    // A scalar tail, not masked lanes as in `dot_f16`: masked lanes were 5% faster on the
    // K 4 / H 64 f32 model but change the last bits of every f32 product, and the int8
    // models keep one f32 tensor per step (the 1x1 map's folded inverse): the bundled
    // model's synthesis would then differ in its last bits from what its documented figures
    // were measured with.
    let s = _mm512_add_ps(_mm512_add_ps(acc[0], acc[1]), _mm512_add_ps(acc[2], acc[3]));
    _mm512_reduce_add_ps(s) + scalar::dot_f32(&row[4 * c..], &x[c..])
}

/// `row` holds `x.len()` little-endian f16.
#[target_feature(enable = "avx512f,avx512bw,avx512vl")]
#[inline]
fn dot_f16(row: &[u8], x: &[f32]) -> f32 {
    let n = x.len().min(row.len() / 2);
    let (rp, xp) = (row.as_ptr(), x.as_ptr());
    let mut acc = [_mm512_setzero_ps(); 4];
    let mut c = 0;
    while c + 64 <= n {
        for (k, a) in acc.iter_mut().enumerate() {
            let i = c + 16 * k;
            prefetch_ahead(rp.wrapping_add(2 * i));
            // SAFETY: i + 16 <= n: 32 bytes of `row` and 16 f32 of `x` from element i are
            // in bounds; unaligned loads.
            let (wv, xv) = unsafe {
                (
                    _mm512_cvtph_ps(_mm256_loadu_si256(rp.add(2 * i).cast())),
                    _mm512_loadu_ps(xp.add(i)),
                )
            };
            *a = _mm512_fmadd_ps(wv, xv, *a);
        }
        c += 64;
    }
    while c < n {
        // The last n % 16 lanes masked off: no scalar tail (its software f16 conversion cost
        // more than the rest of a 949-column row).
        let k: __mmask16 = if n - c >= 16 {
            u16::MAX
        } else {
            (1u16 << (n - c)) - 1
        };
        // SAFETY: only the lanes of elements below n are enabled, and masked-off lanes are not
        // read (AVX-512 fault suppression).
        let (wv, xv) = unsafe {
            (
                _mm512_cvtph_ps(_mm256_maskz_loadu_epi16(k, rp.add(2 * c).cast())),
                _mm512_maskz_loadu_ps(k, xp.add(c)),
            )
        };
        acc[0] = _mm512_fmadd_ps(wv, xv, acc[0]);
        c += 16;
    }
    let s = _mm512_add_ps(_mm512_add_ps(acc[0], acc[1]), _mm512_add_ps(acc[2], acc[3]));
    _mm512_reduce_add_ps(s)
}

pub(super) fn lstm_cell(gates: &[f32], c: &mut [f32], h: &mut [f32]) {
    // SAFETY: only reachable through `super::avx512()` / `avx512vnni()`, which checked AVX-512 F and BW.
    unsafe { lstm_cell_vectorised(gates, c, h) }
}

pub(super) fn gru_cell(gi: &[f32], gh: &[f32], h: &mut [f32]) {
    // SAFETY: only reachable through `super::avx512()` / `avx512vnni()`, which checked AVX-512 F and BW.
    unsafe { gru_cell_vectorised(gi, gh, h) }
}

/// The approximate nonlinearities, vectorised by the compiler under the variant's features.
#[target_feature(enable = "avx512f")]
fn lstm_cell_vectorised(gates: &[f32], c: &mut [f32], h: &mut [f32]) {
    lstm_cell_with(gates, c, h, sigmoid, tanh)
}

#[target_feature(enable = "avx512f")]
fn gru_cell_vectorised(gi: &[f32], gh: &[f32], h: &mut [f32]) {
    gru_cell_with(gi, gh, h, sigmoid, tanh)
}

pub(super) fn sum_words(bytes: &[u8]) -> u64 {
    // SAFETY: only reachable through `super::avx512()` / `avx512vnni()`, which checked
    // AVX-512 F.
    unsafe { sum_words_zmm(bytes) }
}

/// Four 64-byte loads per step into four accumulators of eight u64 lanes.
#[target_feature(enable = "avx512f")]
fn sum_words_zmm(bytes: &[u8]) -> u64 {
    let mut acc = [_mm512_setzero_si512(); 4];
    let mut blocks = bytes.chunks_exact(256);
    for block in &mut blocks {
        let p = block.as_ptr();
        for (k, a) in acc.iter_mut().enumerate() {
            // SAFETY: `block` is 256 bytes: bytes 64k .. 64k + 64 are in it; unaligned load.
            *a = _mm512_add_epi64(*a, unsafe { _mm512_loadu_si512(p.add(64 * k).cast()) });
        }
    }
    let mut lines = blocks.remainder().chunks_exact(64);
    for line in &mut lines {
        // SAFETY: `line` is 64 bytes.
        acc[0] = _mm512_add_epi64(acc[0], unsafe { _mm512_loadu_si512(line.as_ptr().cast()) });
    }
    let s = _mm512_add_epi64(
        _mm512_add_epi64(acc[0], acc[1]),
        _mm512_add_epi64(acc[2], acc[3]),
    );
    scalar::sum_tail(lines.remainder(), _mm512_reduce_add_epi64(s) as u64)
}
