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

/// The row loop compiled with the variant's features, so that each row's dot inlines: rows of
/// at most [`F16_SHORT_ROW`] columns sixteen at a time ([`f16_short_rows`]), the rest one at
/// a time.
#[target_feature(enable = "avx512f,avx512bw,avx512vl")]
fn matvec_f16_rows(w: &[u8], x: &[f32], y: &mut [f32], accumulate: bool) {
    let cols = x.len();
    if cols == 0 || cols > F16_SHORT_ROW || y.len() < 16 {
        return float_rows(w, 2, x, y, accumulate, |r, x| dot_f16(r, x));
    }
    let sixteen = y.len() / 16 * 16;
    let (y16, y_rest) = y.split_at_mut(sixteen);
    let (w16, w_rest) = w.split_at(sixteen * cols * 2);
    match cols.div_ceil(16) {
        1 => f16_short_rows::<1>(w16, x, y16, accumulate),
        2 => f16_short_rows::<2>(w16, x, y16, accumulate),
        3 => f16_short_rows::<3>(w16, x, y16, accumulate),
        4 => f16_short_rows::<4>(w16, x, y16, accumulate),
        5 => f16_short_rows::<5>(w16, x, y16, accumulate),
        6 => f16_short_rows::<6>(w16, x, y16, accumulate),
        7 => f16_short_rows::<7>(w16, x, y16, accumulate),
        _ => f16_short_rows::<8>(w16, x, y16, accumulate),
    }
    float_rows(w_rest, 2, x, y_rest, accumulate, |r, x| dot_f16(r, x))
}

/// Rows of f16 weights at most this long go sixteen at a time, their activations in (at most
/// eight) registers.
const F16_SHORT_ROW: usize = 128;

/// Rows of `x.len()` f16 columns (more than `16 (NC - 1)`, at most `16 NC`), sixteen at a
/// time with the activations in `NC` registers for the whole matrix: per row only its
/// weights' conversions and multiply-adds (one sum per row), then one [`reduce16`] and a
/// vector store per sixteen rows. On rows this short the one-row dot's four-way reduction
/// and scalar store cost as much as the products. `y.len()` is a multiple of 16, and `w` holds
/// its rows.
#[target_feature(enable = "avx512f,avx512bw,avx512vl")]
#[inline]
fn f16_short_rows<const NC: usize>(w: &[u8], x: &[f32], y: &mut [f32], accumulate: bool) {
    let n = x.len();
    if n <= 16 * (NC - 1) || n > 16 * NC || w.len() < y.len() * n * 2 {
        return;
    }
    let tail: __mmask16 = u16::MAX >> (16 * NC - n);
    let mask = |k: usize| if k + 1 == NC { tail } else { u16::MAX };
    // SAFETY: chunk k's enabled lanes are elements 16k .. min(16k + 16, n) of `x`, in
    // bounds; masked-off lanes are not read.
    let xv: [__m512; NC] =
        core::array::from_fn(|k| unsafe { _mm512_maskz_loadu_ps(mask(k), x.as_ptr().add(16 * k)) });
    for (g, out) in y.chunks_exact_mut(16).enumerate() {
        let rows = w.as_ptr().wrapping_add(g * 16 * n * 2);
        let dot = |r: usize| {
            let row = rows.wrapping_add(r * n * 2);
            let mut a = _mm512_setzero_ps();
            for (k, &xk) in xv.iter().enumerate() {
                if k % 2 == 0 {
                    prefetch_ahead(row.wrapping_add(32 * k));
                }
                // SAFETY: row r of group g is bytes 2n (16 g + r) .. + 2n of `w` (checked
                // above); chunk k's enabled lanes are its elements below n.
                let wv = _mm512_cvtph_ps(unsafe {
                    _mm256_maskz_loadu_epi16(mask(k), row.add(32 * k).cast())
                });
                a = _mm512_fmadd_ps(wv, xk, a);
            }
            a
        };
        let acc = super::each16(dot);
        let mut d = reduce16(acc);
        // SAFETY: `out` is 16 f32; unaligned load and store.
        unsafe {
            if accumulate {
                d = _mm512_add_ps(_mm512_loadu_ps(out.as_ptr()), d);
            }
            _mm512_storeu_ps(out.as_mut_ptr(), d);
        }
    }
}

/// The lane sums of sixteen float accumulators as one vector, lane r the sum of `a[r]`: a
/// transposing tree (pairs of rows interleaved, then four rows per 128-bit lane, then the
/// four 128-bit lanes summed while packing).
#[target_feature(enable = "avx512f")]
#[inline]
fn reduce16(a: [__m512; 16]) -> __m512 {
    let p: [__m512; 8] = core::array::from_fn(|i| {
        let (a, b) = (a[2 * i], a[2 * i + 1]);
        _mm512_add_ps(_mm512_unpacklo_ps(a, b), _mm512_unpackhi_ps(a, b))
    });
    let q: [__m512; 4] = core::array::from_fn(|j| {
        let (a, b) = (_mm512_castps_pd(p[2 * j]), _mm512_castps_pd(p[2 * j + 1]));
        _mm512_add_ps(
            _mm512_castpd_ps(_mm512_unpacklo_pd(a, b)),
            _mm512_castpd_ps(_mm512_unpackhi_pd(a, b)),
        )
    });
    let lanes = |a: __m512, b: __m512| {
        _mm512_add_ps(
            _mm512_shuffle_f32x4::<0x88>(a, b),
            _mm512_shuffle_f32x4::<0xDD>(a, b),
        )
    };
    lanes(lanes(q[0], q[1]), lanes(q[2], q[3]))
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
            // One prefetch per 64-byte line (two steps of 16 f16).
            if k % 2 == 0 {
                prefetch_ahead(rp.wrapping_add(2 * i));
            }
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
