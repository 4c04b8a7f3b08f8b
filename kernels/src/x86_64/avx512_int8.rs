//! AVX-512 int8 dots: weights widened to i16 against the 13-bit activations, multiplied and
//! added pairwise through `vpmaddwd` + add or, with VNNI, `vpdpwssd`. Rows of at most 256
//! columns go sixteen at a time with the activations in registers; longer rows four at a
//! time. The interleaved layout's 8-bit activations go as bytes through VNNI's `vpdpbusd`
//! (without VNNI through the four-row dot, piece by piece). Every path gives the scalar
//! reference's bits.

use super::{each16, prefetch_ahead, prefetch_far};
use crate::{
    int_rows4, int_rows4_interleaved, int_rows4_quantised, interleaved_groups, quantize_8bit_bytes,
    quantize_or_nan_rows, ROWS4_PIECE,
};
use core::arch::x86_64::*;

pub(super) fn matvec_i8(
    values: &[u8],
    scales: &[u8],
    x: &[f32],
    xq: &mut [i16],
    y: &mut [f32],
    accumulate: bool,
) {
    // SAFETY: only reachable through `super::avx512()` / `avx512vnni()`, which checked that
    // the CPU has AVX-512 F, BW and VL.
    unsafe { rows_i8(values, scales, x, xq, y, accumulate) }
}

pub(super) fn matvec_i8_vnni(
    values: &[u8],
    scales: &[u8],
    x: &[f32],
    xq: &mut [i16],
    y: &mut [f32],
    accumulate: bool,
) {
    // SAFETY: only reachable through `super::avx512vnni()`, which checked AVX-512 F, BW, VL
    // and VNNI.
    unsafe { rows_i8_vnni(values, scales, x, xq, y, accumulate) }
}

pub(super) fn matvec_i8_rows4(
    values: &[u8],
    scales: &[u8],
    x: &[f32],
    xq: &mut [i16],
    y: &mut [f32],
    accumulate: bool,
) {
    // SAFETY: only reachable through `super::avx512()`, which checked that the CPU has
    // AVX-512 F, BW and VL.
    unsafe { rows4_pieces(values, scales, x, xq, y, accumulate) }
}

/// The interleaved layout without VNNI: 8-bit activations as i16, each group's block
/// through [`block_madd`].
#[target_feature(enable = "avx512f,avx512bw,avx512vl")]
fn rows4_pieces(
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
        |w, x| block_madd(w, x),
    )
}

/// The four rows' exact sums over one group's block of the interleaved layout: per piece
/// the activations loaded once (two registers, lanes past the block zero), then per row
/// its 64 weights widened to i16 in two halves and multiplied pairwise (`vpmaddwd`).
#[target_feature(enable = "avx512f,avx512bw,avx512vl")]
#[inline]
fn block_madd(w: &[u8], xq: &[i16]) -> [i32; 4] {
    let n = xq.len();
    let pieces = n.div_ceil(ROWS4_PIECE);
    if w.len() < pieces * 4 * ROWS4_PIECE {
        return [0; 4];
    }
    let lanes32 = |m: usize| if m >= 32 { u32::MAX } else { (1u32 << m) - 1 };
    let mut acc = [_mm512_setzero_si512(); 4];
    for k in 0..pieces {
        let c = k * ROWS4_PIECE;
        // SAFETY: the enabled lanes are xq[at .. min(at + 32, n)]; masked-off lanes are not
        // read (and with none enabled, the address is xq's end).
        let xv: [__m512i; 2] = core::array::from_fn(|h| unsafe {
            let at = (c + 32 * h).min(n);
            _mm512_maskz_loadu_epi16(lanes32(n - at), xq.as_ptr().add(at))
        });
        let piece = w.as_ptr().wrapping_add(4 * c);
        for (r, a) in acc.iter_mut().enumerate() {
            for (h, &x) in xv.iter().enumerate() {
                // SAFETY: piece k's four 64-byte rows are inside `w` (checked above).
                *a = unsafe { mac_madd(*a, piece.add(r * ROWS4_PIECE + 32 * h), x) };
            }
        }
    }
    reduce4(acc)
}

pub(super) fn matvec_i8_rows4_vnni(
    values: &[u8],
    scales: &[u8],
    x: &[f32],
    xq: &mut [i16],
    y: &mut [f32],
    accumulate: bool,
) {
    // SAFETY: only reachable through `super::avx512vnni()`, which checked AVX-512 F, BW, VL
    // and VNNI.
    unsafe { rows4_vnni(values, scales, x, xq, y, accumulate) }
}

/// The interleaved layout with byte dot products: the activations quantised to bytes (in
/// the i16 scratch), then per piece one load, one XOR and one `vpdpbusd` per row. `vpdpbusd`
/// multiplies unsigned by signed bytes, so the weights go in flipped, `w ^ 0x80 = w + 128`
/// as unsigned, and each row's sum is `sum((w + 128) x) - 128 sum(x)`: exact in i32, so the
/// same bits as the scalar reference.
#[target_feature(enable = "avx512f,avx512bw,avx512vl,avx512vnni")]
fn rows4_vnni(
    values: &[u8],
    scales: &[u8],
    x: &[f32],
    xq: &mut [i16],
    y: &mut [f32],
    accumulate: bool,
) {
    let cols = x.len();
    let Some((xb, x_scale)) = quantize_8bit_bytes(x, xq, y) else {
        return;
    };
    if (1..=SHORT_ROW).contains(&cols) && y.len() >= 16 {
        // One block: sixteen rows at a time with the activations in registers, the last
        // rows % 16 through the group loop below.
        let sixteen = y.len() / 16 * 16;
        let group_bytes = cols.div_ceil(ROWS4_PIECE) * 4 * ROWS4_PIECE;
        let (Some((v16, v_rest)), Some((s16, s_rest))) = (
            values.split_at_checked(sixteen / 4 * group_bytes),
            scales.split_at_checked(sixteen * 4),
        ) else {
            return;
        };
        let (y16, y_rest) = y.split_at_mut(sixteen);
        let x_sum = activation_sum(xb);
        match cols.div_ceil(ROWS4_PIECE) {
            1 => short_rows4_vnni::<1>(v16, s16, xb, x_sum, x_scale, y16, accumulate),
            2 => short_rows4_vnni::<2>(v16, s16, xb, x_sum, x_scale, y16, accumulate),
            3 => short_rows4_vnni::<3>(v16, s16, xb, x_sum, x_scale, y16, accumulate),
            _ => short_rows4_vnni::<4>(v16, s16, xb, x_sum, x_scale, y16, accumulate),
        }
        return interleaved_groups(v_rest, s_rest, xb, x_scale, y_rest, accumulate, |w, xb| {
            block_vnni(w, xb).map(|s| s.wrapping_sub(x_sum.wrapping_mul(128)))
        });
    }
    // sum(x) of the last block seen: every group of a matrix of one block (up to INT_BLOCK
    // columns) reuses it.
    let last_sum = core::cell::Cell::new((core::ptr::null::<i8>(), 0usize, 0i32));
    interleaved_groups(values, scales, xb, x_scale, y, accumulate, |w, xb| {
        let key = (xb.as_ptr(), xb.len());
        let (p, n, s) = last_sum.get();
        let x_sum = if (p, n) == key {
            s
        } else {
            let s = activation_sum(xb);
            last_sum.set((key.0, key.1, s));
            s
        };
        let sums = block_vnni(w, xb);
        sums.map(|s| s.wrapping_sub(x_sum.wrapping_mul(128)))
    })
}

/// Interleaved rows of `xb.len()` columns, more than `64 (NC - 1)` and at most `64 NC`,
/// sixteen (four groups, one run of bytes) at a time with the activations in `NC` registers:
/// per row its pieces' loads, XORs and `vpdpbusd`s, then per sixteen rows one [`reduce16`],
/// the `128 sum(x)` correction and the vector epilogue. The same integer sums and float
/// operations per row as [`interleaved_groups`] with one block, so the same bits. `y.len()`
/// is a multiple of 16, and `values` and `scales` hold its rows.
#[target_feature(enable = "avx512f,avx512bw,avx512vl,avx512vnni")]
#[inline]
fn short_rows4_vnni<const NC: usize>(
    values: &[u8],
    scales: &[u8],
    xb: &[i8],
    x_sum: i32,
    x_scale: f32,
    y: &mut [f32],
    accumulate: bool,
) {
    let n = xb.len();
    let group = NC * 4 * ROWS4_PIECE;
    if n <= ROWS4_PIECE * (NC - 1)
        || n > ROWS4_PIECE * NC
        || values.len() < y.len() / 4 * group
        || scales.len() < y.len() * 4
    {
        return;
    }
    // SAFETY: piece k's enabled lanes are xb[64 k .. min(64 k + 64, n)]; masked-off lanes are
    // not read.
    let x_regs: [__m512i; NC] = core::array::from_fn(|k| unsafe {
        _mm512_maskz_loadu_epi8(
            lanes64(n - ROWS4_PIECE * k),
            xb.as_ptr().add(ROWS4_PIECE * k),
        )
    });
    let flip = _mm512_set1_epi8(i8::MIN);
    let correction = _mm512_set1_epi32(x_sum.wrapping_mul(128));
    let xs = _mm512_set1_ps(x_scale);
    for (g, out) in y.chunks_exact_mut(16).enumerate() {
        let base = values.as_ptr().wrapping_add(g * 4 * group);
        let dot = |row: usize| {
            let rows = base.wrapping_add(row / 4 * group + row % 4 * ROWS4_PIECE);
            let mut a = _mm512_setzero_si512();
            for (k, &x) in x_regs.iter().enumerate() {
                // SAFETY: this row's piece k lies in the sixteen rows' bytes (checked above).
                let w = unsafe { _mm512_loadu_si512(rows.add(k * 4 * ROWS4_PIECE).cast()) };
                a = _mm512_dpbusd_epi32(a, _mm512_xor_si512(w, flip), x);
            }
            a
        };
        let t = _mm512_sub_epi32(reduce16(each16(dot)), correction);
        store16(out, _mm512_cvtepi32_ps(t), scales, g, xs, accumulate);
    }
}

/// The mask of the first `n` of 64 byte lanes.
#[inline(always)]
fn lanes64(n: usize) -> __mmask64 {
    if n >= 64 {
        u64::MAX
    } else {
        (1u64 << n) - 1
    }
}

/// `sum(x)` of one block of byte activations, exact in i32 (`vpdpbusd` against ones).
#[target_feature(enable = "avx512f,avx512bw,avx512vl,avx512vnni")]
#[inline]
fn activation_sum(xb: &[i8]) -> i32 {
    let ones = _mm512_set1_epi8(1);
    let mut acc = _mm512_setzero_si512();
    let mut c = 0;
    while c < xb.len() {
        // SAFETY: the enabled lanes are xb[c .. min(c + 64, len)]; masked-off lanes are not
        // read.
        let xv = unsafe { _mm512_maskz_loadu_epi8(lanes64(xb.len() - c), xb.as_ptr().add(c)) };
        acc = _mm512_dpbusd_epi32(acc, ones, xv);
        c += ROWS4_PIECE;
    }
    _mm512_reduce_add_epi32(acc)
}

/// The four rows' `sum((w + 128) x)` over one group's block: `w` holds 256 bytes per piece
/// (rows 0-3, 64 columns each), `xb` the block's activations (lanes past its end read as 0,
/// so the padding's weights count for nothing).
#[target_feature(enable = "avx512f,avx512bw,avx512vl,avx512vnni")]
#[inline]
fn block_vnni(w: &[u8], xb: &[i8]) -> [i32; 4] {
    let n = xb.len();
    let pieces = n.div_ceil(ROWS4_PIECE);
    if w.len() < pieces * 4 * ROWS4_PIECE {
        return [0; 4];
    }
    let flip = _mm512_set1_epi8(i8::MIN);
    let mut acc = [_mm512_setzero_si512(); 4];
    let wp = w.as_ptr();
    for k in 0..pieces {
        let c = k * ROWS4_PIECE;
        // SAFETY: the enabled lanes are xb[c .. min(c + 64, n)]; masked-off lanes are not
        // read.
        let xv = unsafe { _mm512_maskz_loadu_epi8(lanes64(n - c), xb.as_ptr().add(c)) };
        let piece = wp.wrapping_add(4 * c);
        prefetch_far(piece);
        for (r, a) in acc.iter_mut().enumerate() {
            let line = piece.wrapping_add(r * ROWS4_PIECE);
            // SAFETY: piece k's four 64-byte rows are inside `w` (checked above).
            let wv = unsafe { _mm512_loadu_si512(line.cast()) };
            *a = _mm512_dpbusd_epi32(*a, _mm512_xor_si512(wv, flip), xv);
        }
    }
    reduce4(acc)
}

/// `acc + w * x` for the 32 int8 weights at `p` widened to i16, pairwise: `vpmaddwd` then
/// `vpaddd`.
///
/// # Safety
/// 32 bytes from `p` are readable, and the CPU has AVX-512 F and BW.
#[target_feature(enable = "avx512f,avx512bw")]
#[inline]
unsafe fn mac_madd(acc: __m512i, p: *const u8, x: __m512i) -> __m512i {
    // SAFETY: the caller's guarantee.
    let w = _mm512_cvtepi8_epi16(unsafe { _mm256_loadu_si256(p.cast()) });
    _mm512_add_epi32(acc, _mm512_madd_epi16(w, x))
}

/// As [`mac_madd`] with only the weights of lanes in `k` read (the others zero).
///
/// # Safety
/// The bytes of the lanes in `k` are readable, and the CPU has AVX-512 F and BW.
#[target_feature(enable = "avx512f,avx512bw")]
#[inline]
unsafe fn mac_madd_masked(acc: __m512i, p: *const u8, k: __mmask32, x: __m512i) -> __m512i {
    // SAFETY: the caller's guarantee; masked-off lanes are not read.
    let w = _mm512_cvtepi8_epi16(unsafe { _mm256_maskz_loadu_epi8(k, p.cast()) });
    _mm512_add_epi32(acc, _mm512_madd_epi16(w, x))
}

/// `acc + w * x` for the 32 int8 weights at `p`, through the `vpdpwssd` intrinsic: for the
/// four-row dots, whose loop-carried sums LLVM leaves as they are written, and whose loads
/// it schedules better than the assembly forms below allow.
///
/// # Safety
/// 32 bytes from `p` are readable, and the CPU has AVX-512 F, BW and VNNI.
#[target_feature(enable = "avx512f,avx512bw,avx512vnni")]
#[inline]
unsafe fn mac_vnni_intrinsic(acc: __m512i, p: *const u8, x: __m512i) -> __m512i {
    // SAFETY: the caller's guarantee.
    let w = _mm512_cvtepi8_epi16(unsafe { _mm256_loadu_si256(p.cast()) });
    _mm512_dpwssd_epi32(acc, w, x)
}

/// As [`mac_vnni_intrinsic`] with only the weights of lanes in `k` read (the others zero).
///
/// # Safety
/// The bytes of the lanes in `k` are readable, and the CPU has AVX-512 F, BW and VNNI.
#[target_feature(enable = "avx512f,avx512bw,avx512vnni")]
#[inline]
unsafe fn mac_vnni_intrinsic_masked(
    acc: __m512i,
    p: *const u8,
    k: __mmask32,
    x: __m512i,
) -> __m512i {
    // SAFETY: the caller's guarantee; masked-off lanes are not read.
    let w = _mm512_cvtepi8_epi16(unsafe { _mm256_maskz_loadu_epi8(k, p.cast()) });
    _mm512_dpwssd_epi32(acc, w, x)
}

// The VNNI forms for the sixteen-row dot of short rows are assembly, load and widening
// included, for two reasons. LLVM's machine combiner splits chains of `vpdpwssd` into `vpmaddwd` + `vpaddd` (a shorter critical path,
// twice the vector instructions in loops bound by their throughput); and with the
// multiply-add alone opaque, its scheduler hoisted the sixteen-row loop's weight loads above
// them all and spilled the widened weights to the stack. Not `pure`: the blocks keep their
// order, each row's loads next to its multiply-adds.

/// `acc + w * x` for the 32 int8 weights at `p` widened to i16, pairwise, in one
/// multiply-add: VNNI's `vpdpwssd`.
///
/// # Safety
/// 32 bytes from `p` are readable, and the CPU has AVX-512 F, BW and VNNI.
#[target_feature(enable = "avx512f,avx512bw,avx512vnni")]
#[inline]
unsafe fn mac_vnni(acc: __m512i, p: *const u8, x: __m512i) -> __m512i {
    let mut acc = acc;
    let _w: __m512i;
    // SAFETY: the caller's guarantee: 32 readable bytes at `p`, and the features.
    unsafe {
        core::arch::asm!(
            "vpmovsxbw {w:z}, ymmword ptr [{p}]",
            "vpdpwssd {acc:z}, {w:z}, {x:z}",
            p = in(reg) p,
            w = out(zmm_reg) _w,
            acc = inout(zmm_reg) acc,
            x = in(zmm_reg) x,
            options(readonly, nostack, preserves_flags),
        );
    }
    acc
}

/// As [`mac_vnni`] with only the weights of lanes in `k` read (the others zero).
///
/// # Safety
/// The bytes of the lanes in `k` are readable, and the CPU has AVX-512 F, BW and VNNI.
#[target_feature(enable = "avx512f,avx512bw,avx512vnni")]
#[inline]
unsafe fn mac_vnni_masked(acc: __m512i, p: *const u8, k: __mmask32, x: __m512i) -> __m512i {
    let mut acc = acc;
    let (_b, _w): (__m256i, __m512i);
    // SAFETY: the caller's guarantee; the masked byte load (`vmovdqu8`, AVX-512 fault
    // suppression) reads only the lanes in `k` and zeroes the others.
    unsafe {
        core::arch::asm!(
            "vmovdqu8 {b:y} {{{k}}}{{z}}, ymmword ptr [{p}]",
            "vpmovsxbw {w:z}, {b:y}",
            "vpdpwssd {acc:z}, {w:z}, {x:z}",
            p = in(reg) p,
            k = in(kreg) k,
            b = out(ymm_reg) _b,
            w = out(zmm_reg) _w,
            acc = inout(zmm_reg) acc,
            x = in(zmm_reg) x,
            options(readonly, nostack, preserves_flags),
        );
    }
    acc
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

/// The lane sums of sixteen accumulators as one vector, lane r the sum of `a[r]`: a
/// transposing tree of 45 instructions (against 52 for four [`reduce4`]s, whose sums then
/// still go one at a time through the scalar epilogue).
#[target_feature(enable = "avx512f")]
#[inline]
fn reduce16(a: [__m512i; 16]) -> __m512i {
    // Per 128-bit lane, pairs of rows interleaved: [a0+a2, b0+b2, a1+a3, b1+b3].
    let p: [__m512i; 8] = core::array::from_fn(|i| {
        let (a, b) = (a[2 * i], a[2 * i + 1]);
        _mm512_add_epi32(_mm512_unpacklo_epi32(a, b), _mm512_unpackhi_epi32(a, b))
    });
    // Per 128-bit lane, four rows' partial sums in order.
    let q: [__m512i; 4] = core::array::from_fn(|j| {
        let (a, b) = (p[2 * j], p[2 * j + 1]);
        _mm512_add_epi32(_mm512_unpacklo_epi64(a, b), _mm512_unpackhi_epi64(a, b))
    });
    // Sum the four 128-bit lanes of each q while packing them: lane j of the result is
    // rows 4j..4j+3.
    let lanes = |a: __m512i, b: __m512i| {
        _mm512_add_epi32(
            _mm512_shuffle_i32x4::<0x88>(a, b),
            _mm512_shuffle_i32x4::<0xDD>(a, b),
        )
    };
    lanes(lanes(q[0], q[1]), lanes(q[2], q[3]))
}

/// The epilogue of sixteen rows: `out = t * (scale * x_scale)` (or `out +=`), the scalar
/// loop's operations per lane. Group `g`'s scales are bytes `64 g .. 64 g + 64` of `scales`.
#[target_feature(enable = "avx512f")]
#[inline]
fn store16(out: &mut [f32], t: __m512, scales: &[u8], g: usize, x_scale: __m512, accumulate: bool) {
    let (Some(s), true) = (scales.get(64 * g..64 * g + 64), out.len() == 16) else {
        return;
    };
    // SAFETY: `s` is 64 bytes and `out` 16 f32; unaligned loads and stores.
    unsafe {
        let mut d = _mm512_mul_ps(
            t,
            _mm512_mul_ps(_mm512_loadu_ps(s.as_ptr().cast()), x_scale),
        );
        if accumulate {
            d = _mm512_add_ps(_mm512_loadu_ps(out.as_ptr()), d);
        }
        _mm512_storeu_ps(out.as_mut_ptr(), d);
    }
}

/// Sixteen rows' unreduced sums over at most `32 $nc` columns, row r at `$rows + r *
/// $stride`, against the activations in `$xv`; `$tail` masks the last chunk. A macro rather
/// than a function so that it inlines into its caller's target features (an `#[inline]`
/// function returning the array of sums was called, the array copied through memory); one
/// call per row through `each16`, so that the sums stay in registers. The caller vouches
/// that every enabled lane is inside its row of the weights.
macro_rules! sixteen_dots {
    ($mac:ident, $mac_masked:ident, $rows:expr, $stride:expr, $xv:expr, $nc:expr, $tail:expr) => {{
        let (rows, stride, xv, tail): (*const u8, usize, &[__m512i; $nc], __mmask32) =
            ($rows, $stride, $xv, $tail);
        let dot = |r: usize| {
            let row = rows.wrapping_add(r * stride);
            let mut a = _mm512_setzero_si512();
            for (k, &x) in xv.iter().enumerate() {
                if k % 2 == 0 {
                    prefetch_ahead(row.wrapping_add(32 * k));
                }
                // SAFETY: the enabled lanes are inside this row (the caller's guarantee).
                a = unsafe {
                    if k + 1 == $nc {
                        $mac_masked(a, row.add(32 * k), tail, x)
                    } else {
                        $mac(a, row.add(32 * k), x)
                    }
                };
            }
            a
        };
        super::each16(dot)
    }};
}

/// Four rows' unreduced sums against one block of `xq` (the activations loaded once for the
/// four rows), through the multiply-accumulate `$mac`: 64 columns per step, then the rest
/// 32 at a time through masked loads (the last `n % 32` lanes masked off). A macro so that it
/// inlines into each caller's target features.
macro_rules! dot4_sums {
    ($mac:ident, $mac_masked:ident, $rows:expr, $xq:expr) => {{
        let (rows, xq): ([&[u8]; 4], &[i16]) = ($rows, $xq);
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
                unsafe {
                    *a = $mac(*a, p.add(c), x0);
                    *a2 = $mac(*a2, p.add(c + 32), x1);
                }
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
                *a = unsafe { $mac_masked(*a, p.add(c), k, xv) };
            }
            c += 32;
        }
        // Exact: i32 sums of one block cannot overflow (see INT_BLOCK).
        let sums: [__m512i; 4] = core::array::from_fn(|r| _mm512_add_epi32(acc[r], acc2[r]));
        sums
    }};
}

/// The int8 matrix of one AVX-512 variant, `$rows`, with the multiply-accumulates of its
/// sixteen-row path (`$mac`, `$mac_masked`) and of its four-row dots (`$mac4`,
/// `$mac4_masked`): `$dot`, the exact i32 sum of one row against one block of `xq`, `$dot4`,
/// four rows' sums (the activations loaded once for the four rows; 64 columns per step, then
/// the rest 32 at a time through masked loads), and `$short`, sixteen short rows.
macro_rules! int8_dots {
    ($features:literal, $mac:ident, $mac_masked:ident, $mac4:ident, $mac4_masked:ident, $dot:ident, $dot4:ident, $rows:ident, $short:ident) => {
        /// The int8 matrix: rows of at most [`SHORT_ROW`] columns sixteen at a time through
        /// `$short`; longer rows, and the last `rows % 16`, four at a time through `$dot4`.
        #[target_feature(enable = $features)]
        #[inline]
        fn $rows(
            values: &[u8],
            scales: &[u8],
            x: &[f32],
            xq: &mut [i16],
            y: &mut [f32],
            accumulate: bool,
        ) {
            let cols = x.len();
            if cols == 0 || cols > SHORT_ROW || y.len() < 16 {
                return int_rows4(
                    values,
                    scales,
                    x,
                    xq,
                    y,
                    accumulate,
                    |_| {},
                    |r, x| $dot(r, x),
                    |r, x| $dot4(r, x),
                );
            }
            let Some(x_scale) = quantize_or_nan_rows(x, xq, y) else {
                return;
            };
            let xq = &xq[..cols];
            let sixteen = y.len() / 16 * 16;
            let (y16, y_rest) = y.split_at_mut(sixteen);
            let (v16, v_rest) = values.split_at(sixteen * cols);
            let (s16, s_rest) = scales.split_at(sixteen * 4);
            match cols.div_ceil(32) {
                1 => $short::<1>(v16, s16, xq, x_scale, y16, accumulate),
                2 => $short::<2>(v16, s16, xq, x_scale, y16, accumulate),
                3 => $short::<3>(v16, s16, xq, x_scale, y16, accumulate),
                4 => $short::<4>(v16, s16, xq, x_scale, y16, accumulate),
                5 => $short::<5>(v16, s16, xq, x_scale, y16, accumulate),
                6 => $short::<6>(v16, s16, xq, x_scale, y16, accumulate),
                7 => $short::<7>(v16, s16, xq, x_scale, y16, accumulate),
                _ => $short::<8>(v16, s16, xq, x_scale, y16, accumulate),
            }
            int_rows4_quantised(
                v_rest,
                s_rest,
                xq,
                x_scale,
                y_rest,
                accumulate,
                |r, x| $dot(r, x),
                |r, x| $dot4(r, x),
            );
        }

        /// Rows of `xq.len()` columns, more than `32 (NC - 1)` and at most `32 NC <= SHORT_ROW`,
        /// sixteen at a time with the activations in `NC` registers for the whole matrix:
        /// per row only its weights' loads and multiply-adds, then per sixteen rows one
        /// [`reduce16`] and a vector epilogue (the four-row dot's reduction and scalar
        /// epilogue cost as much as the products on rows this short). The same integer sums
        /// and float operations per row as [`int_rows4_quantised`], so the same bits.
        /// `y.len()` is a multiple of 16, and `values` and `scales` hold its rows.
        #[target_feature(enable = $features)]
        #[inline]
        fn $short<const NC: usize>(
            values: &[u8],
            scales: &[u8],
            xq: &[i16],
            x_scale: f32,
            y: &mut [f32],
            accumulate: bool,
        ) {
            let n = xq.len();
            if n <= 32 * (NC - 1)
                || n > 32 * NC
                || values.len() < y.len() * n
                || scales.len() < y.len() * 4
            {
                return;
            }
            let tail: __mmask32 = u32::MAX >> (32 * NC - n);
            // SAFETY: chunk k's enabled lanes are columns 32k .. min(32k + 32, n) of `xq`, in
            // bounds; masked-off lanes are not read.
            let x_regs: [__m512i; NC] = core::array::from_fn(|k| unsafe {
                _mm512_maskz_loadu_epi16(
                    if k + 1 == NC { tail } else { u32::MAX },
                    xq.as_ptr().add(32 * k),
                )
            });
            let xs = _mm512_set1_ps(x_scale);
            for (g, out) in y.chunks_exact_mut(16).enumerate() {
                // Rows 16 g .. 16 g + 16 (in `values`, checked above): every enabled lane is
                // inside its row.
                let rows = values.as_ptr().wrapping_add(g * 16 * n);
                let acc = sixteen_dots!($mac, $mac_masked, rows, n, &x_regs, NC, tail);
                // 0 + sum (as the scalar loop's first block), then the epilogue.
                store16(
                    out,
                    _mm512_cvtepi32_ps(reduce16(acc)),
                    scales,
                    g,
                    xs,
                    accumulate,
                );
            }
        }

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
            reduce4(dot4_sums!($mac4, $mac4_masked, rows, xq))
        }
    };
}

/// Rows of at most this many columns go sixteen at a time with their activations in (at
/// most eight) registers. Longer rows gained nothing from sixteen at a time: their four-row
/// dots are bound by the multiply-adds, not by the reduction and epilogue.
const SHORT_ROW: usize = 256;

int8_dots!(
    "avx512f,avx512bw,avx512vl",
    mac_madd,
    mac_madd_masked,
    mac_madd,
    mac_madd_masked,
    dot_i8,
    dot4_i8,
    rows_i8,
    short_rows_i8
);
int8_dots!(
    "avx512f,avx512bw,avx512vl,avx512vnni",
    mac_vnni,
    mac_vnni_masked,
    mac_vnni_intrinsic,
    mac_vnni_intrinsic_masked,
    dot_i8_vnni,
    dot4_i8_vnni,
    rows_i8_vnni,
    short_rows_i8_vnni
);
