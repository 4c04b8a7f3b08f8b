//! The radix-2 FFT of the log-mel front end: a complex FFT of `N/2` points over a real frame
//! of `N` samples packed pairwise, then the power spectrum of the real signal. All f32.
//!
//! The twiddles come from one quarter-wave cosine table of `N/4 + 1` values (computed in f64,
//! rounded once), which also gives the front end its Hann window: a quarter of the memory of
//! separate twiddle and window tables, which matters in a microcontroller's RAM.

/// Values of the quarter-wave table for an FFT of real length `n` (a power of two, >= 4).
pub const fn cos_table_len(n: usize) -> usize {
    n / 4 + 1
}

/// `table[j] = cos(2πj / n)` for `j = 0..=n/4`, `n = 4 * (table.len() - 1)`.
pub fn fill_cos_table(table: &mut [f32]) {
    let n = (4 * table.len().saturating_sub(1)) as f64;
    for (j, c) in table.iter_mut().enumerate() {
        *c = libm::cos(2.0 * core::f64::consts::PI * j as f64 / n) as f32;
    }
}

/// `cos(2πi / n)` for any `i < n` from the quarter-wave table (`n = 4 * (table.len() - 1)`).
#[inline]
pub fn cos_at(table: &[f32], i: usize) -> f32 {
    let q = table.len() - 1;
    let n = 4 * q;
    let i = if i > n / 2 { n - i } else { i };
    if i <= q {
        table[i]
    } else {
        -table[2 * q - i]
    }
}

/// Multiplies `buf` (`n` samples) by the periodic Hann window `0.5 - 0.5 cos(2πi / n)`, the
/// cosines from the quarter-wave table (`n = 4 * (table.len() - 1)`): the values of
/// [`cos_at`], taken a quarter wave at a time so that the loops have no branch and vectorise.
pub fn hann_window_in_place(buf: &mut [f32], table: &[f32]) {
    let q = table.len().saturating_sub(1);
    if buf.len() != 4 * q || q == 0 {
        return;
    }
    let hann = |c: f32| 0.5 - 0.5 * c;
    let (first, second) = buf.split_at_mut(2 * q);
    let (q0, q1) = first.split_at_mut(q);
    let (q2, q3) = second.split_at_mut(q);
    // i in [0, q): table[i]; [q, 2q): -table[2q - i]; [2q, 3q): -table[i - 2q];
    // [3q, 4q): table[4q - i]. (At i = q, `cos_at` gives +table[q], cos(π/2) rounded, about
    // 6e-17: 0.5 -/+ half of it is the same f32, 0.5.)
    for (x, c) in q0.iter_mut().zip(&table[..q]) {
        *x *= hann(*c);
    }
    for (x, c) in q1.iter_mut().zip(table[1..].iter().rev()) {
        *x *= hann(-*c);
    }
    for (x, c) in q2.iter_mut().zip(&table[..q]) {
        *x *= hann(-*c);
    }
    for (x, c) in q3.iter_mut().zip(table[1..].iter().rev()) {
        *x *= hann(*c);
    }
}

/// `exp(-2πik/n)` for `k < n/2` as (re, im): (cos, -sin), from the quarter-wave table.
#[inline]
fn twiddle(table: &[f32], k: usize) -> (f32, f32) {
    let q = table.len() - 1;
    if k <= q {
        (table[k], -table[q - k])
    } else {
        (-table[2 * q - k], -table[k - q])
    }
}

/// In-place complex FFT of the `m = buf.len() / 2` points `z[j] = x[2j] + i x[2j+1]` of the
/// real frame `x = buf` (length `N`, a power of two >= 4); `table` is [`fill_cos_table`]'s
/// for that `N`. The result is in split layout: `buf[..m]` holds the real parts of `Z`,
/// `buf[m..]` the imaginary parts. (Packing the reals pairwise, splitting them into real and
/// imaginary halves and the radix-2 bit reversal of the complex points are together one
/// permutation of the `N` reals, the bit reversal over `log2 N` bits, done in place; the
/// split halves give vector code contiguous real and imaginary lanes.)
///
/// Radix-2 decimation in time, with the stages taken two at a time (one pass over the data
/// per pair, and each twiddle looked up once per pass instead of once per butterfly). A pair
/// does exactly the butterflies of its two radix-2 stages, with the same twiddles, so the
/// result is the same bits as one radix-2 stage after another. On x86-64 (with `std`) the
/// AVX-512 form of the same butterflies runs where the CPU has it, else the AVX2 vector form
/// of the stage pairs: every form gives the same bits.
pub fn fft(buf: &mut [f32], table: &[f32]) {
    #[cfg(all(target_arch = "x86_64", feature = "std"))]
    {
        if crate::x86_64::fft::fft_avx512(buf, table) {
            return;
        }
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, the only feature `fft_avx2` is compiled with.
            return unsafe { fft_avx2(buf, table) };
        }
    }
    fft_stages::<{ cfg!(target_feature = "avx2") }>(buf, table)
}

/// [`fft_stages`] in its vector form compiled with AVX2: the stage pairs' lane loops in
/// 8-wide vectors (separate multiplies and adds, never fused: the same bits as without).
#[cfg(all(target_arch = "x86_64", feature = "std"))]
#[target_feature(enable = "avx2")]
fn fft_avx2(buf: &mut [f32], table: &[f32]) {
    fft_stages::<true>(buf, table)
}

/// The FFT's passes. `VECTOR`: the stage pairs run over several values of `j` at a time and
/// the bit reversal has no branch, for a CPU with vector units; without it, one butterfly at
/// a time and a swap only where needed, which takes fewer instructions on a scalar core. Both
/// do the same arithmetic, so give the same bits.
#[inline(always)]
fn fft_stages<const VECTOR: bool>(buf: &mut [f32], table: &[f32]) {
    let m = buf.len() / 2;
    if m < 2 || !buf.len().is_power_of_two() || table.len() != cos_table_len(buf.len()) {
        return;
    }
    if VECTOR {
        bit_reverse_branch_free(buf);
    } else {
        bit_reverse(buf);
    }
    let (re, im) = buf.split_at_mut(m);
    let mut len = 2;
    if m.trailing_zeros() % 2 == 1 {
        radix2_stage(re, im, table, len);
        len *= 2;
    }
    while 2 * len <= m {
        radix2_stage_pair::<VECTOR>(re, im, table, len);
        len *= 4;
    }
}

/// The twiddle `W_len^j = exp(-2πij / len)` of butterfly `j < len / 2` in the stage whose
/// blocks hold `len` complex points: `W_N^(j N / len)`, an index below `N / 2`.
#[inline(always)]
pub(crate) fn stage_twiddle(table: &[f32], m: usize, len: usize, j: usize) -> (f32, f32) {
    twiddle(table, j * (2 * m / len))
}

/// The three twiddles of a stage pair's butterflies at `j` (see [`four_point`]): the first
/// stage's, and the second stage's for `j` and `j + len / 2`.
#[inline(always)]
fn pair_twiddles(table: &[f32], m: usize, len: usize, j: usize) -> [(f32, f32); 3] {
    [
        stage_twiddle(table, m, len, j),
        stage_twiddle(table, m, 2 * len, j),
        stage_twiddle(table, m, 2 * len, j + len / 2),
    ]
}

/// One radix-2 stage on the split points (`re`, `im`): blocks of `len` complex points.
fn radix2_stage(re: &mut [f32], im: &mut [f32], table: &[f32], len: usize) {
    let m = re.len();
    let half = len / 2;
    for j in 0..half {
        let w = stage_twiddle(table, m, len, j);
        for start in (0..m).step_by(len) {
            let (p0, p1) = (start + j, start + j + half);
            let (y0, y1) = bfly(point(re, im, p0), point(re, im, p1), w);
            set_point(re, im, p0, y0);
            set_point(re, im, p1, y1);
        }
    }
}

/// The radix-2 stages of `len` and `2 len` points per block in one pass: for each 2 len
/// block and `j < len / 2`, the four points `j`, `j + len/2`, `j + len` and `j + 3 len/2`
/// go through their two first-stage butterflies and then their two second-stage ones.
#[inline(always)]
fn radix2_stage_pair<const VECTOR: bool>(
    re: &mut [f32],
    im: &mut [f32],
    table: &[f32],
    len: usize,
) {
    let m = re.len();
    let half = len / 2;
    if !VECTOR || half < 4 {
        for j in 0..half {
            let w = pair_twiddles(table, m, len, j);
            for start in (0..m).step_by(2 * len) {
                let p = [0, half, len, len + half].map(|o| start + j + o);
                let z = four_point(p.map(|i| point(re, im, i)), w);
                for (i, z) in p.into_iter().zip(z) {
                    set_point(re, im, i, z);
                }
            }
        }
        return;
    }
    match half {
        4 => stage_pair_lanes::<4>(re, im, table, len),
        _ => stage_pair_lanes::<LANES>(re, im, table, len),
    }
}

/// [`radix2_stage_pair`] for `len / 2 >= L`: `L` values of `j` at a time (half is a power of
/// two, so a multiple of L), their twiddles looked up once, then for every block the four
/// quarters' points, contiguous in the split layout, which the compiler turns into vector
/// arithmetic.
#[inline(always)]
fn stage_pair_lanes<const L: usize>(re: &mut [f32], im: &mut [f32], table: &[f32], len: usize) {
    let m = re.len();
    let half = len / 2;
    for j0 in (0..half).step_by(L) {
        let mut w = [[[0f32; L]; 2]; 3];
        for t in 0..L {
            for (wk, (wr, wi)) in w.iter_mut().zip(pair_twiddles(table, m, len, j0 + t)) {
                wk[0][t] = wr;
                wk[1][t] = wi;
            }
        }
        for start in (0..m).step_by(2 * len) {
            let at = [0, half, len, len + half].map(|o| start + j0 + o);
            four_point_lanes(re, im, at, &w);
        }
    }
}

/// `j` values per vectorised chunk of a stage pair: eight f32 lanes (AVX2, two NEON registers).
const LANES: usize = 8;

/// A stage pair's butterflies for `L` consecutive `j`: quarter `i` of a block holds the
/// points `at[i]..at[i] + L`; `w[k]` the twiddles of [`four_point`] as (re, im) lane arrays.
#[inline(always)]
fn four_point_lanes<const L: usize>(
    re: &mut [f32],
    im: &mut [f32],
    at: [usize; 4],
    w: &[[[f32; L]; 2]; 3],
) {
    let lanes = |v: &[f32], s: usize| -> [f32; L] {
        let mut out = [0f32; L];
        if let Some(src) = v.get(s..s + L) {
            out.copy_from_slice(src);
        }
        out
    };
    let r = at.map(|s| lanes(re, s));
    let i = at.map(|s| lanes(im, s));
    let mut out_re = [[0f32; L]; 4];
    let mut out_im = [[0f32; L]; 4];
    for t in 0..L {
        let z = four_point(
            [0, 1, 2, 3].map(|q| (r[q][t], i[q][t])),
            [0, 1, 2].map(|k| (w[k][0][t], w[k][1][t])),
        );
        for (q, (zr, zi)) in z.into_iter().enumerate() {
            out_re[q][t] = zr;
            out_im[q][t] = zi;
        }
    }
    for (q, s) in at.into_iter().enumerate() {
        if let (Some(dr), Some(di)) = (re.get_mut(s..s + L), im.get_mut(s..s + L)) {
            dr.copy_from_slice(&out_re[q]);
            di.copy_from_slice(&out_im[q]);
        }
    }
}

/// The four butterflies of a stage pair on points `j`, `j + len/2`, `j + len`, `j + 3 len/2`
/// with twiddles `w[0]` (first stage) and `w[1]`, `w[2]` (second stage, for `j` and
/// `j + len/2`).
#[inline(always)]
fn four_point(p: [(f32, f32); 4], w: [(f32, f32); 3]) -> [(f32, f32); 4] {
    let (y0, y1) = bfly(p[0], p[1], w[0]);
    let (y2, y3) = bfly(p[2], p[3], w[0]);
    let (z0, z2) = bfly(y0, y2, w[1]);
    let (z1, z3) = bfly(y1, y3, w[2]);
    [z0, z1, z2, z3]
}

#[inline(always)]
fn point(re: &[f32], im: &[f32], i: usize) -> (f32, f32) {
    (re[i], im[i])
}

#[inline(always)]
fn set_point(re: &mut [f32], im: &mut [f32], i: usize, (r, j): (f32, f32)) {
    re[i] = r;
    im[i] = j;
}

/// The butterfly: `(a + w b, a - w b)`. Every vector form computes these same products and
/// sums in this order, unfused, so that all give the same bits.
#[inline(always)]
fn bfly(
    (ar, ai): (f32, f32),
    (br, bi): (f32, f32),
    (wr, wi): (f32, f32),
) -> ((f32, f32), (f32, f32)) {
    let tr = br * wr - bi * wi;
    let ti = br * wi + bi * wr;
    ((ar + tr, ai + ti), (ar - tr, ai - ti))
}

/// `i` with its low `bits` bits reversed (`bits >= 1`).
#[inline(always)]
pub(crate) fn reverse_low_bits(i: usize, bits: u32) -> usize {
    i.reverse_bits() >> (usize::BITS - bits)
}

/// Permutes the `N` reals so that each goes to its bit-reversed position (over `log2 N`
/// bits): [`fft`]'s packing, split and bit reversal in one.
fn bit_reverse(buf: &mut [f32]) {
    let bits = buf.len().trailing_zeros();
    for i in 0..buf.len() {
        let j = reverse_low_bits(i, bits);
        if i < j {
            buf.swap(i, j);
        }
    }
}

/// [`bit_reverse`] without a branch (on a fast core it would be mispredicted about every
/// other element): both elements rewritten, swapped only when `i < j` so each pair is swapped
/// once.
#[inline(always)]
fn bit_reverse_branch_free(buf: &mut [f32]) {
    let bits = buf.len().trailing_zeros();
    let last = buf.len() - 1;
    for i in 0..buf.len() {
        let j = reverse_low_bits(i, bits).min(last);
        let (a, b) = (buf[i], buf[j]);
        let swap = i < j;
        buf[i] = if swap { b } else { a };
        buf[j] = if swap { a } else { b };
    }
}

/// `|X[k]|^2` for `k = 0..=N/2` of the real signal whose samples [`fft`] transformed into
/// `Z` (split layout, `table` as for [`fft`]), written over `z` itself (no second buffer:
/// RAM is scarce on a device): bin `k` ends up at `z[k]` (`k < N/2` over the real parts,
/// `N/2` over the first imaginary one; [`power_at`] reads it). Bins `k` and `N/2 - k` are
/// made from the same two complex values, so each pair is computed together and stored where
/// those values' real parts were.
pub fn real_power_in_place(z: &mut [f32], table: &[f32]) {
    #[cfg(all(target_arch = "x86_64", feature = "std"))]
    if crate::x86_64::fft::real_power_avx512(z, table) {
        return;
    }
    real_power_pairs(z, table, 1)
}

/// [`real_power_in_place`] for the bin pairs from `first` on (the vector form hands over
/// the rest of its lanes here), plus bins `0` and `N/2`, which come from `Z[0]` alone.
pub(crate) fn real_power_pairs(z: &mut [f32], table: &[f32], first: usize) {
    let m = z.len() / 2;
    if m < 2 || table.len() != cos_table_len(z.len()) {
        return;
    }
    let (re, im) = z.split_at_mut(m);
    let (z0r, z0i) = (re[0], im[0]);
    re[0] = (z0r + z0i) * (z0r + z0i);
    im[0] = (z0r - z0i) * (z0r - z0i);
    for k in first.max(1)..=m / 2 {
        let a = (re[k], im[k]);
        let c = (re[m - k], im[m - k]);
        let pk = bin_power(table, k, a, c);
        let pmk = bin_power(table, m - k, c, a);
        re[k] = pk;
        re[m - k] = pmk;
    }
}

/// Bin `k` of [`real_power_in_place`]'s output (`k <= z.len() / 2`).
#[inline]
pub fn power_at(z: &[f32], k: usize) -> f32 {
    z[k]
}

/// `|X[k]|^2` from `Z[k]` and `Z[m-k]`.
#[inline(always)]
fn bin_power(table: &[f32], k: usize, (ar, ai): (f32, f32), (cr, ci): (f32, f32)) -> f32 {
    let (br, bi) = (cr, -ci);
    // Even part E = (Z[k] + conj Z[m-k]) / 2, odd part O = (Z[k] - conj Z[m-k]) / 2i.
    let (er, ei) = (0.5 * (ar + br), 0.5 * (ai + bi));
    let (or, oi) = (0.5 * (ai - bi), -0.5 * (ar - br));
    let (wr, wi) = twiddle(table, k);
    let xr = er + (or * wr - oi * wi);
    let xi = ei + (or * wi + oi * wr);
    xr * xr + xi * xi
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The plain radix-2 FFT, one stage after another: what [`fft`] must equal bit for bit.
    fn fft_one_stage_at_a_time(buf: &mut [f32], table: &[f32]) {
        let m = buf.len() / 2;
        bit_reverse(buf);
        let (re, im) = buf.split_at_mut(m);
        let mut len = 2;
        while len <= m {
            radix2_stage(re, im, table, len);
            len *= 2;
        }
    }

    #[test]
    fn stage_pairs_give_the_same_bits_as_single_stages() {
        let mut state = 12345u32;
        let mut buf = [0f32; 8192];
        let mut want = [0f32; 8192];
        let mut table = [0f32; 2049];
        // Odd and even numbers of stages (m = 2 ... 4096 complex points).
        for n in [4usize, 8, 16, 32, 64, 128, 512, 2048, 8192] {
            let table = &mut table[..cos_table_len(n)];
            fill_cos_table(table);
            for v in buf[..n].iter_mut() {
                state ^= state << 13;
                state ^= state >> 17;
                state ^= state << 5;
                *v = (state >> 8) as f32 / (1 << 23) as f32 - 1.0;
            }
            want[..n].copy_from_slice(&buf[..n]);
            let (mut scalar, mut vector) = (want, want);
            fft(&mut buf[..n], table);
            fft_stages::<false>(&mut scalar[..n], table);
            fft_stages::<true>(&mut vector[..n], table);
            fft_one_stage_at_a_time(&mut want[..n], table);
            // `fft` as dispatched on this CPU, and both forms of the passes.
            for got in [&buf, &scalar, &vector] {
                for (i, (a, b)) in got[..n].iter().zip(&want[..n]).enumerate() {
                    assert_eq!(a.to_bits(), b.to_bits(), "n {n} element {i}: {a} vs {b}");
                }
            }
        }
    }

    /// The vector form of the power spectrum (where this CPU has one) against the portable
    /// loop, bit for bit, over the whole buffer.
    #[test]
    fn every_form_of_the_power_spectrum_gives_the_same_bits() {
        let mut state = 777u32;
        let mut table = [0f32; 2049];
        for n in [4usize, 16, 32, 64, 128, 2048, 4096, 8192] {
            let table = &mut table[..cos_table_len(n)];
            fill_cos_table(table);
            let mut z = [0f32; 8192];
            for v in z[..n].iter_mut() {
                state ^= state << 13;
                state ^= state >> 17;
                state ^= state << 5;
                *v = (state >> 8) as f32 / (1 << 23) as f32 - 1.0;
            }
            fft(&mut z[..n], table);
            let mut portable = z;
            real_power_in_place(&mut z[..n], table);
            real_power_pairs(&mut portable[..n], table, 1);
            for (i, (a, b)) in z[..n].iter().zip(&portable[..n]).enumerate() {
                assert_eq!(a.to_bits(), b.to_bits(), "n {n} element {i}: {a} vs {b}");
            }
        }
    }

    #[test]
    fn the_window_is_cos_at_s_hann_bit_for_bit() {
        for n in [4usize, 8, 64, 2048] {
            let mut table = [0f32; 513];
            let table = &mut table[..cos_table_len(n)];
            fill_cos_table(table);
            let mut buf = [0f32; 2048];
            let buf = &mut buf[..n];
            buf.iter_mut()
                .enumerate()
                .for_each(|(i, x)| *x = 1.0 + i as f32 / 7.0);
            let want: [f32; 2048] = core::array::from_fn(|i| {
                (1.0 + i as f32 / 7.0) * (0.5 - 0.5 * if i < n { cos_at(table, i) } else { 0.0 })
            });
            hann_window_in_place(buf, table);
            for (i, (a, b)) in buf.iter().zip(&want).enumerate() {
                assert_eq!(a.to_bits(), b.to_bits(), "n {n} sample {i}: {a} vs {b}");
            }
        }
    }

    #[test]
    fn the_quarter_wave_table_gives_every_cosine_and_twiddle() {
        for n in [4usize, 8, 64, 2048] {
            let mut table = [0f32; 513];
            let table = &mut table[..cos_table_len(n)];
            fill_cos_table(table);
            for i in 0..n {
                let want = libm::cos(2.0 * core::f64::consts::PI * i as f64 / n as f64);
                // One f32 rounding of the f64 value, of a symmetric angle's.
                assert!(
                    (cos_at(table, i) as f64 - want).abs() <= 6e-8,
                    "n {n} i {i}"
                );
            }
            for k in 0..n / 2 {
                let phi = -2.0 * core::f64::consts::PI * k as f64 / n as f64;
                let (re, im) = twiddle(table, k);
                assert!((re as f64 - libm::cos(phi)).abs() <= 6e-8, "n {n} k {k}");
                assert!((im as f64 - libm::sin(phi)).abs() <= 6e-8, "n {n} k {k}");
            }
        }
    }

    #[test]
    fn power_spectrum_matches_a_naive_dft() {
        for n in [4usize, 8, 16, 64, 256] {
            let x: [f32; 256] = core::array::from_fn(|i| ((i * 37 % 17) as f32 - 8.0) / 8.0);
            let x = &x[..n];
            let mut table = [0f32; 65];
            let table = &mut table[..cos_table_len(n)];
            fill_cos_table(table);
            let mut z = [0f32; 256];
            z[..n].copy_from_slice(x);
            fft(&mut z[..n], table);
            real_power_in_place(&mut z[..n], table);
            for k in 0..=n / 2 {
                let p = power_at(&z[..n], k);
                let (mut re, mut im) = (0f64, 0f64);
                for (t, &v) in x.iter().enumerate() {
                    let phi = -2.0 * core::f64::consts::PI * (k * t) as f64 / n as f64;
                    re += v as f64 * libm::cos(phi);
                    im += v as f64 * libm::sin(phi);
                }
                let want = re * re + im * im;
                // f32 butterflies: relative 1e-5 of the frame's energy scale.
                let scale = n as f64 * n as f64;
                assert!(
                    (p as f64 - want).abs() <= 1e-5 * scale,
                    "n {n} bin {k}: {p} vs {want}"
                );
            }
        }
    }
}
