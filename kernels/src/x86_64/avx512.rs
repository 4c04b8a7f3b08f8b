//! AVX-512 F + BW: 16 f32 lanes, four independent accumulators (64 columns per step); int8
//! either through `vpmaddwd` + add or, with VNNI, `vpdpwssd`.

use super::prefetch_ahead;
use crate::activation::{gru_cell_with, lstm_cell_with, sigmoid, tanh};
use crate::scalar;
use crate::{float_rows, int_rows4};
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

pub(super) fn matvec_i8(
    values: &[u8],
    scales: &[u8],
    x: &[f32],
    xq: &mut [i16],
    y: &mut [f32],
    accumulate: bool,
) {
    // SAFETY: as in `matvec_f32`, the CPU has AVX-512 F and BW.
    unsafe { matvec_i8_rows(values, scales, x, xq, y, accumulate) }
}

/// The row loop compiled with the variant's features, so that each row's dot inlines.
#[target_feature(enable = "avx512f,avx512bw,avx512vl")]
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
        |_| {},
        |r, x| dot_i8(r, x),
        |r, x| dot4_i8(r, x),
    )
}

pub(super) fn matvec_i8_vnni(
    values: &[u8],
    scales: &[u8],
    x: &[f32],
    xq: &mut [i16],
    y: &mut [f32],
    accumulate: bool,
) {
    // SAFETY: only reachable through `super::avx512vnni()`, which checked AVX-512 F, BW and
    // VNNI.
    unsafe { matvec_i8_vnni_rows(values, scales, x, xq, y, accumulate) }
}

/// The row loop compiled with the variant's features, so that each row's dot inlines.
#[target_feature(enable = "avx512f,avx512bw,avx512vl,avx512vnni")]
fn matvec_i8_vnni_rows(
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
        |_| {},
        |r, x| dot_i8_vnni(r, x),
        |r, x| dot4_i8_vnni(r, x),
    )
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

/// `acc + w * x`, pairwise: `vpmaddwd` then `vpaddd`.
#[target_feature(enable = "avx512f,avx512bw")]
#[inline]
fn mac_madd(acc: __m512i, w: __m512i, x: __m512i) -> __m512i {
    _mm512_add_epi32(acc, _mm512_madd_epi16(w, x))
}

/// `acc + w * x`, pairwise, in one instruction: VNNI's `vpdpwssd`.
#[target_feature(enable = "avx512f,avx512bw,avx512vnni")]
#[inline]
fn mac_vnni(acc: __m512i, w: __m512i, x: __m512i) -> __m512i {
    _mm512_dpwssd_epi32(acc, w, x)
}

/// The lane sums of four accumulators, `[sum(a[0]), .., sum(a[3])]`, by interleaving them
/// (about a third of the instructions of four separate reductions, which short rows feel).
#[target_feature(enable = "avx512f")]
#[inline]
fn reduce4(a: [__m512i; 4]) -> [i32; 4] {
    // Per 128-bit lane: [a0 a1 a0 a1] and [a2 a3 a2 a3] halves summed, then [a0 a1 a2 a3].
    let s01 = _mm512_add_epi32(
        _mm512_unpacklo_epi32(a[0], a[1]),
        _mm512_unpackhi_epi32(a[0], a[1]),
    );
    let s23 = _mm512_add_epi32(
        _mm512_unpacklo_epi32(a[2], a[3]),
        _mm512_unpackhi_epi32(a[2], a[3]),
    );
    let s = _mm512_add_epi32(
        _mm512_unpacklo_epi64(s01, s23),
        _mm512_unpackhi_epi64(s01, s23),
    );
    // The four 128-bit lanes summed.
    let h = _mm256_add_epi32(_mm512_castsi512_si256(s), _mm512_extracti64x4_epi64::<1>(s));
    let q = _mm_add_epi32(_mm256_castsi256_si128(h), _mm256_extracti128_si256::<1>(h));
    let mut out = [0i32; 4];
    // SAFETY: `out` is 16 writable bytes; storeu needs no alignment.
    unsafe { _mm_storeu_si128(out.as_mut_ptr().cast(), q) };
    out
}

/// The int8 dot products of one AVX-512 variant, whose multiply-accumulate is `$mac`:
/// `$dot`, the exact i32 sum of one row against one block of `xq`, and `$dot4`, four rows'
/// sums (the activations loaded once for the four rows). 64 columns per step, then the
/// rest 32 at a time through masked loads (the last `n % 32` lanes masked off).
macro_rules! int8_dots {
    ($features:literal, $mac:ident, $dot:ident, $dot4:ident) => {
        #[target_feature(enable = $features)]
        #[inline]
        fn $dot(row: &[u8], xq: &[i16]) -> i32 {
            // Only the last rows % 4 of a matrix come here: one code path is worth the
            // three redundant streams.
            $dot4([row, row, row, row], xq)[0]
        }

        #[target_feature(enable = $features)]
        #[inline]
        fn $dot4(rows: [&[u8]; 4], xq: &[i16]) -> [i32; 4] {
            let n = rows.iter().fold(xq.len(), |n, r| n.min(r.len()));
            let xp = xq.as_ptr();
            let rp = rows.map(|r| r.as_ptr());
            let mut acc = [_mm512_setzero_si512(); 4];
            // A second accumulator per row for the second half of each line, so that each
            // row's two multiply-adds per step do not wait on each other.
            let mut acc2 = [_mm512_setzero_si512(); 4];
            let mut c = 0;
            // 64 columns (one cache line of each row) per step: one prefetch per line.
            while c + 64 <= n {
                // SAFETY: c + 64 <= n: 64 i16 of `xq` and 64 bytes of each row from c are in
                // bounds.
                let (x0, x1) = unsafe {
                    (
                        _mm512_loadu_si512(xp.add(c).cast()),
                        _mm512_loadu_si512(xp.add(c + 32).cast()),
                    )
                };
                for ((a, a2), p) in acc.iter_mut().zip(acc2.iter_mut()).zip(rp) {
                    prefetch_ahead(p.wrapping_add(c));
                    // SAFETY: as above.
                    let (w0, w1) = unsafe {
                        (
                            _mm512_cvtepi8_epi16(_mm256_loadu_si256(p.add(c).cast())),
                            _mm512_cvtepi8_epi16(_mm256_loadu_si256(p.add(c + 32).cast())),
                        )
                    };
                    *a = $mac(*a, w0, x0);
                    *a2 = $mac(*a2, w1, x1);
                }
                c += 64;
            }
            while c < n {
                let k: __mmask32 = if n - c >= 32 {
                    u32::MAX
                } else {
                    (1u32 << (n - c)) - 1
                };
                // SAFETY: only the lanes in bounds (c + 32 <= n, or the n - c < 32 left) are
                // enabled; masked-off lanes are not read (AVX-512 fault suppression).
                let xv = unsafe { _mm512_maskz_loadu_epi16(k, xp.add(c)) };
                for (a, p) in acc.iter_mut().zip(rp) {
                    // SAFETY: as above, for the same columns of each row.
                    let wv = _mm512_cvtepi8_epi16(unsafe {
                        _mm256_maskz_loadu_epi8(k, p.add(c).cast())
                    });
                    *a = $mac(*a, wv, xv);
                }
                c += 32;
            }
            // Exact: i32 sums of one block cannot overflow (see INT_BLOCK).
            let acc = core::array::from_fn(|r| _mm512_add_epi32(acc[r], acc2[r]));
            reduce4(acc)
        }
    };
}

int8_dots!("avx512f,avx512bw,avx512vl", mac_madd, dot_i8, dot4_i8);
int8_dots!(
    "avx512f,avx512bw,avx512vl,avx512vnni",
    mac_vnni,
    dot_i8_vnni,
    dot4_i8_vnni
);
