//! The AVX-512 form of the front end's FFT and power spectrum ([`crate::fft`]). Every
//! butterfly and bin is the scalar one's products and sums in the same order, unfused, so
//! the results are the same bits; only the data movement differs:
//! - the bit reversal is 16 x 16 transposes of tiles of the frame, into a stack copy;
//! - the first four stages (blocks of 2 to 16 points) run inside one 16-lane register each,
//!   a partner permute and blends putting each butterfly's two points side by side;
//! - the later stages run 16 butterflies at a time over contiguous lanes of the split layout,
//!   their twiddles read from one table of the last stage's, strided;
//! - the power spectrum pairs bins `k` and `N/2 - k` with reversing permutes.
//!
//! Frames of [`MIN_N`] to [`MAX_N`] samples take this path; others the portable one.

use crate::fft::{cos_table_len, real_power_pairs, reverse_low_bits, stage_twiddle};
use core::arch::x86_64::*;

/// Largest real length of the vector path: its scratch (`2 MAX_N` f32, 32 KB)
/// lives on the stack.
const MAX_N: usize = 4096;
/// Smallest: 16 rows of 16 columns for the bit reversal's tiles.
const MIN_N: usize = 256;

/// Whether the vector path takes a frame of `n` samples with this cosine table: a power of
/// two in [`MIN_N`]..=[`MAX_N`], the table made for it, and a CPU with AVX-512 F.
fn takes(n: usize, table: &[f32]) -> bool {
    (MIN_N..=MAX_N).contains(&n)
        && n.is_power_of_two()
        && table.len() == cos_table_len(n)
        && std::is_x86_feature_detected!("avx512f")
}

/// [`crate::fft::fft`] on a CPU with AVX-512 F, for a frame it takes; `false` (nothing done)
/// otherwise.
pub(crate) fn fft_avx512(buf: &mut [f32], table: &[f32]) -> bool {
    let n = buf.len();
    if !takes(n, table) {
        return false;
    }
    // SAFETY: the CPU has AVX-512 F, the only feature `fft_split` is compiled with.
    // (Scratch sized for the frame, since zeroing it is a tenth of the time.)
    unsafe {
        if n <= 2048 {
            fft_split::<2048, 1024>(buf, table)
        } else {
            fft_split::<MAX_N, { MAX_N / 2 }>(buf, table)
        }
    };
    true
}

/// [`crate::fft::real_power_in_place`] on a CPU with AVX-512 F, for a frame it takes;
/// `false` (nothing done) otherwise.
pub(crate) fn real_power_avx512(z: &mut [f32], table: &[f32]) -> bool {
    if !takes(z.len(), table) {
        return false;
    }
    // SAFETY: the CPU has AVX-512 F, the only feature `power_split` is compiled with.
    let first = unsafe { power_split(z, table) };
    real_power_pairs(z, table, first);
    true
}

/// 16 f32 from `s[at..at + 16]`.
#[target_feature(enable = "avx512f")]
#[inline]
fn load(s: &[f32], at: usize) -> __m512 {
    let v = &s[at..at + 16];
    // SAFETY: `v` is 16 f32; loadu needs no alignment.
    unsafe { _mm512_loadu_ps(v.as_ptr()) }
}

/// Writes `x` to `s[at..at + 16]`.
#[target_feature(enable = "avx512f")]
#[inline]
fn store(s: &mut [f32], at: usize, x: __m512) {
    let v = &mut s[at..at + 16];
    // SAFETY: `v` is 16 writable f32; storeu needs no alignment.
    unsafe { _mm512_storeu_ps(v.as_mut_ptr(), x) }
}

#[target_feature(enable = "avx512f")]
#[inline]
fn lanes_i32(v: [i32; 16]) -> __m512i {
    // SAFETY: `v` is 64 readable bytes; loadu needs no alignment.
    unsafe { _mm512_loadu_si512(v.as_ptr().cast()) }
}

/// The butterflies' products: `w b` as (re, im), as [`crate::fft`]'s `bfly` forms them.
#[target_feature(enable = "avx512f")]
#[inline]
fn times(br: __m512, bi: __m512, wr: __m512, wi: __m512) -> (__m512, __m512) {
    let tr = _mm512_sub_ps(_mm512_mul_ps(br, wr), _mm512_mul_ps(bi, wi));
    let ti = _mm512_add_ps(_mm512_mul_ps(br, wi), _mm512_mul_ps(bi, wr));
    (tr, ti)
}

/// One in-register stage of blocks of `2h` points (`h` = 1, 2, 4 or 8) on 16 points: lane
/// `i` and its partner `i ^ h` form a butterfly, the lanes with bit `h` set (`b_lanes`)
/// holding its second point; `perm` maps each lane to its partner, `w` the twiddles by lane.
#[target_feature(enable = "avx512f")]
#[inline]
fn stage_in_register(
    (vr, vi): (__m512, __m512),
    perm: __m512i,
    b_lanes: __mmask16,
    (wr, wi): (__m512, __m512),
) -> (__m512, __m512) {
    let (ur, ui) = (
        _mm512_permutexvar_ps(perm, vr),
        _mm512_permutexvar_ps(perm, vi),
    );
    // Each lane's butterfly inputs: a (first point) and b (second).
    let (ar, ai) = (
        _mm512_mask_blend_ps(b_lanes, vr, ur),
        _mm512_mask_blend_ps(b_lanes, vi, ui),
    );
    let (br, bi) = (
        _mm512_mask_blend_ps(b_lanes, ur, vr),
        _mm512_mask_blend_ps(b_lanes, ui, vi),
    );
    let (tr, ti) = times(br, bi, wr, wi);
    // a + w b in the first points' lanes, a - w b in the second points'.
    (
        _mm512_mask_sub_ps(_mm512_add_ps(ar, tr), b_lanes, ar, tr),
        _mm512_mask_sub_ps(_mm512_add_ps(ai, ti), b_lanes, ai, ti),
    )
}

/// The 16 x 16 transpose of `r`: lane `i` of output `c` is lane `c` of `r[i]`.
#[target_feature(enable = "avx512f")]
#[inline]
fn transpose16(r: [__m512; 16]) -> [__m512; 16] {
    // Pairs of rows interleaved by element, then by element pair, within 128-bit lanes:
    // v[4g + e] holds, in 128-bit lane L, column 4L + e of rows 4g..4g + 4.
    let t: [__m512; 16] = core::array::from_fn(|i| {
        let (a, b) = (r[i & !1], r[i | 1]);
        if i % 2 == 0 {
            _mm512_unpacklo_ps(a, b)
        } else {
            _mm512_unpackhi_ps(a, b)
        }
    });
    let v: [__m512; 16] = core::array::from_fn(|i| {
        let (g, e) = (i / 4, i % 4);
        let (a, b) = (
            _mm512_castps_pd(t[4 * g + e / 2]),
            _mm512_castps_pd(t[4 * g + e / 2 + 2]),
        );
        _mm512_castpd_ps(if e % 2 == 0 {
            _mm512_unpacklo_pd(a, b)
        } else {
            _mm512_unpackhi_pd(a, b)
        })
    });
    // Then, for each e, the 4 x 4 transpose of the 128-bit lanes of v[e], v[4 + e], ...
    let mut out = [_mm512_setzero_ps(); 16];
    for e in 0..4 {
        let (v0, v1, v2, v3) = (v[e], v[4 + e], v[8 + e], v[12 + e]);
        let x0 = _mm512_shuffle_f32x4::<0b01_00_01_00>(v0, v1);
        let x1 = _mm512_shuffle_f32x4::<0b11_10_11_10>(v0, v1);
        let x2 = _mm512_shuffle_f32x4::<0b01_00_01_00>(v2, v3);
        let x3 = _mm512_shuffle_f32x4::<0b11_10_11_10>(v2, v3);
        out[e] = _mm512_shuffle_f32x4::<0b10_00_10_00>(x0, x2);
        out[4 + e] = _mm512_shuffle_f32x4::<0b11_01_11_01>(x0, x2);
        out[8 + e] = _mm512_shuffle_f32x4::<0b10_00_10_00>(x1, x3);
        out[12 + e] = _mm512_shuffle_f32x4::<0b11_01_11_01>(x1, x3);
    }
    out
}

/// The even lanes of `a` then those of `b`: `[a0, a2, .., a14, b0, .., b14]`.
#[target_feature(enable = "avx512f")]
#[inline]
fn evens(a: __m512, b: __m512) -> __m512 {
    let idx = lanes_i32(core::array::from_fn(|i| 2 * i as i32));
    _mm512_permutex2var_ps(a, idx, b)
}

/// `table[at + 2t]` for lanes `t`, or with `backward`, `table[at - 2t]`.
#[target_feature(enable = "avx512f")]
#[inline]
fn every_other(table: &[f32], at: usize, backward: bool) -> __m512 {
    if backward {
        let reverse = lanes_i32(core::array::from_fn(|i| 15 - i as i32));
        // The odd lanes of `table[at - 31..at + 1]`: `at - 30, at - 28, .., at`, reversed.
        let idx = lanes_i32(core::array::from_fn(|i| 2 * i as i32 + 1));
        let odd = _mm512_permutex2var_ps(load(table, at - 31), idx, load(table, at - 15));
        reversed(reverse, odd)
    } else {
        evens(load(table, at), load(table, at + 16))
    }
}

/// The FFT of a frame of at most `S` samples; `H` = `S / 2`.
#[target_feature(enable = "avx512f")]
fn fft_split<const S: usize, const H: usize>(buf: &mut [f32], table: &[f32]) {
    let n = buf.len();
    let m = n / 2;
    let q = table.len() - 1;
    let col_bits = n.trailing_zeros() - 4;
    let cols = n / 16;

    // Element 16a + b of the bit-reversed frame is element rev(b) * N/16 + rev(a) of `buf`
    // (rev over 4 and log2 N - 4 bits): with `buf` as 16 rows of N/16, a 16 x 16 tile of
    // rows rev(0), .., rev(15) and columns x..x + 16, transposed, gives the bit-reversed
    // blocks a = rev(x), .., rev(x + 15). Block a's imaginary half is block a + m/16, which
    // is column rev(a) + 1: so the tile's columns 2u and 2u + 1 are the real and imaginary
    // parts of one block of 16 points, which goes through the first four stages in registers.
    let mut perm = [_mm512_setzero_si512(); 4];
    let mut b_lanes = [0u16; 4];
    let mut w = [(_mm512_setzero_ps(), _mm512_setzero_ps()); 4];
    for (s, h) in [1usize, 2, 4, 8].into_iter().enumerate() {
        let (mut p, mut wr, mut wi) = ([0i32; 16], [0f32; 16], [0f32; 16]);
        for i in 0..16 {
            p[i] = (i ^ h) as i32;
            (wr[i], wi[i]) = stage_twiddle(table, m, 2 * h, i % h);
            if i & h != 0 {
                b_lanes[s] |= 1 << i;
            }
        }
        perm[s] = lanes_i32(p);
        w[s] = (load(&wr, 0), load(&wi, 0));
    }
    let mut split = [0f32; S];
    for x in (0..cols).step_by(16) {
        let rows = core::array::from_fn(|b| load(buf, reverse_low_bits(b, 4) * cols + x));
        let columns = transpose16(rows);
        for u in 0..8 {
            let a = reverse_low_bits(x + 2 * u, col_bits);
            let mut v = (columns[2 * u], columns[2 * u + 1]);
            for s in 0..4 {
                v = stage_in_register(v, perm[s], b_lanes[s], w[s]);
            }
            store(&mut split, 16 * a, v.0);
            store(&mut split, m + 16 * a, v.1);
        }
    }

    // Each later stage's twiddles in one contiguous run: stage 2h's W_2h^j (j < h) at
    // offset m - 2h. The last stage's (h = m/2) from the quarter-wave table, W_m^j =
    // twiddle(2j) = (table[2j], -table[q - 2j]) for 2j <= q, else (-table[2q - 2j],
    // -table[2j - q]); each earlier stage's, the even ones of the next.
    let (mut tw_re, mut tw_im) = ([0f32; H], [0f32; H]);
    for j in (0..m / 2).step_by(16) {
        let (wr, wi) = if 2 * j < q {
            (
                every_other(table, 2 * j, false),
                neg(every_other(table, q - 2 * j, true)),
            )
        } else {
            (
                neg(every_other(table, 2 * q - 2 * j, true)),
                neg(every_other(table, 2 * j - q, false)),
            )
        };
        store(&mut tw_re, j, wr);
        store(&mut tw_im, j, wi);
    }
    let mut h = m / 4;
    while h >= 16 {
        let (from, to) = (m - 4 * h, m - 2 * h);
        for j in (0..h).step_by(16) {
            for tw in [&mut tw_re, &mut tw_im] {
                let e = evens(load(tw, from + 2 * j), load(tw, from + 2 * j + 16));
                store(tw, to + j, e);
            }
        }
        h /= 2;
    }

    // The later stages in place in the copy, the last one from there into `buf`.
    let (re, im) = split.split_at_mut(m);
    let mut h = 16;
    while h < m / 2 {
        let at = m - 2 * h;
        for j in (0..h).step_by(16) {
            let w = (load(&tw_re, at + j), load(&tw_im, at + j));
            for start in (0..m).step_by(2 * h) {
                let (p0, p1) = (start + j, start + j + h);
                let [y0, y1] = butterflies((re, im), [p0, p1], w);
                for (p, (yr, yi)) in [(p0, y0), (p1, y1)] {
                    store(re, p, yr);
                    store(im, p, yi);
                }
            }
        }
        h *= 2;
    }
    let (out_re, out_im) = buf.split_at_mut(m);
    for j in (0..h).step_by(16) {
        let w = (load(&tw_re, j), load(&tw_im, j));
        let [y0, y1] = butterflies((re, im), [j, j + h], w);
        for (p, (yr, yi)) in [(j, y0), (j + h, y1)] {
            store(out_re, p, yr);
            store(out_im, p, yi);
        }
    }
}

/// The 16 butterflies of points `p[0]..` and `p[1]..` with twiddles `w`.
#[target_feature(enable = "avx512f")]
#[inline]
fn butterflies(
    (re, im): (&[f32], &[f32]),
    p: [usize; 2],
    (wr, wi): (__m512, __m512),
) -> [(__m512, __m512); 2] {
    let (ar, ai) = (load(re, p[0]), load(im, p[0]));
    let (tr, ti) = times(load(re, p[1]), load(im, p[1]), wr, wi);
    [
        (_mm512_add_ps(ar, tr), _mm512_add_ps(ai, ti)),
        (_mm512_sub_ps(ar, tr), _mm512_sub_ps(ai, ti)),
    ]
}

/// The bin pairs `k`, `m - k` of 16 `k` at a time, for `k` from 1 while all 16 stay below
/// `m / 2`; returns the first `k` left to the portable loop.
#[target_feature(enable = "avx512f")]
fn power_split(z: &mut [f32], table: &[f32]) -> usize {
    let m = z.len() / 2;
    let q = m / 2;
    let (re, im) = z.split_at_mut(m);
    let reverse = lanes_i32(core::array::from_fn(|i| 15 - i as i32));
    let rev = |v: __m512| reversed(reverse, v);
    let half = _mm512_set1_ps(0.5);
    let minus_half = _mm512_set1_ps(-0.5);
    let mut k = 1;
    while k + 16 <= q {
        // Lanes t: Z[k + t] as a, Z[m - k - t] as c; twiddle(k + t) = (cos, -sin) and
        // twiddle(m - k - t) = (-cos, -sin), with cos = table[k + t], sin = table[q - k - t].
        let top = m - k - 15;
        let (ar, ai) = (load(re, k), load(im, k));
        let (cr, ci) = (rev(load(re, top)), rev(load(im, top)));
        let cos = load(table, k);
        let sin = rev(load(table, q - k - 15));
        let (neg_sin, neg_cos) = (neg(sin), neg(cos));
        let pk = bin_power(ar, ai, cr, ci, (cos, neg_sin), half, minus_half);
        let pmk = bin_power(cr, ci, ar, ai, (neg_cos, neg_sin), half, minus_half);
        store(re, k, pk);
        store(re, top, rev(pmk));
        k += 16;
    }
    k
}

/// The lanes of `v` in reverse order (`reverse` holds 15, 14, .., 0).
#[target_feature(enable = "avx512f")]
#[inline]
fn reversed(reverse: __m512i, v: __m512) -> __m512 {
    _mm512_permutexvar_ps(reverse, v)
}

/// `-v`, exactly as f32 negation does it (the sign bit flipped, zeros included).
#[target_feature(enable = "avx512f")]
#[inline]
fn neg(v: __m512) -> __m512 {
    _mm512_castsi512_ps(_mm512_xor_si512(
        _mm512_castps_si512(v),
        _mm512_set1_epi32(i32::MIN),
    ))
}

/// [`crate::fft`]'s `bin_power` for 16 bins: `|X[k]|^2` from `Z[k]` (a), `Z[m-k]` (c) and
/// the twiddle of `k`.
#[target_feature(enable = "avx512f")]
#[inline]
fn bin_power(
    ar: __m512,
    ai: __m512,
    cr: __m512,
    ci: __m512,
    (wr, wi): (__m512, __m512),
    half: __m512,
    minus_half: __m512,
) -> __m512 {
    let (br, bi) = (cr, neg(ci));
    let (er, ei) = (
        _mm512_mul_ps(half, _mm512_add_ps(ar, br)),
        _mm512_mul_ps(half, _mm512_add_ps(ai, bi)),
    );
    let (or, oi) = (
        _mm512_mul_ps(half, _mm512_sub_ps(ai, bi)),
        _mm512_mul_ps(minus_half, _mm512_sub_ps(ar, br)),
    );
    let xr = _mm512_add_ps(
        er,
        _mm512_sub_ps(_mm512_mul_ps(or, wr), _mm512_mul_ps(oi, wi)),
    );
    let xi = _mm512_add_ps(
        ei,
        _mm512_add_ps(_mm512_mul_ps(or, wi), _mm512_mul_ps(oi, wr)),
    );
    _mm512_add_ps(_mm512_mul_ps(xr, xr), _mm512_mul_ps(xi, xi))
}
