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

/// In-place radix-2 complex FFT of `buf.len() / 2` interleaved (re, im) points, for the real
/// length `N = buf.len()`; `table` is [`fill_cos_table`]'s for that `N`.
pub fn fft(buf: &mut [f32], table: &[f32]) {
    let m = buf.len() / 2;
    if m < 2 || table.len() != cos_table_len(buf.len()) {
        return;
    }
    bit_reverse(buf, m);
    let q = table.len() - 1;
    let mut len = 2;
    while len <= m {
        let half = len / 2;
        // W_len^j = W_N^(j * N / len): index k = j * stride runs over 0..N/2; the first
        // quarter-wave branch holds for j <= split.
        let stride = 2 * m / len;
        let split = (q / stride).min(half - 1);
        for block in buf.chunks_exact_mut(2 * len) {
            let (a, b) = block.split_at_mut(len);
            for j in 0..=split {
                let k = j * stride;
                butterfly(a, b, j, table[k], -table[q - k]);
            }
            for j in split + 1..half {
                let k = j * stride;
                butterfly(a, b, j, -table[2 * q - k], -table[k - q]);
            }
        }
        len *= 2;
    }
}

#[inline(always)]
fn butterfly(a: &mut [f32], b: &mut [f32], j: usize, wr: f32, wi: f32) {
    let (br, bi) = (b[2 * j], b[2 * j + 1]);
    let tr = br * wr - bi * wi;
    let ti = br * wi + bi * wr;
    let (ar, ai) = (a[2 * j], a[2 * j + 1]);
    a[2 * j] = ar + tr;
    a[2 * j + 1] = ai + ti;
    b[2 * j] = ar - tr;
    b[2 * j + 1] = ai - ti;
}

fn bit_reverse(buf: &mut [f32], m: usize) {
    let shift = usize::BITS - m.trailing_zeros();
    for i in 0..m {
        let j = i.reverse_bits() >> shift;
        if i < j {
            buf.swap(2 * i, 2 * j);
            buf.swap(2 * i + 1, 2 * j + 1);
        }
    }
}

/// `|X[k]|^2` for `k = 0..=N/2` of the real signal whose samples were packed pairwise as
/// complex values `z[j] = x[2j] + i x[2j+1]` and transformed by [`fft`] into `z` (`table` as
/// for [`fft`]), written over `z` itself (no second buffer: RAM is scarce on a device):
/// read bin `k` with [`power_at`]. Bins `k` and `N/2 - k` are made from the same two complex
/// values, so each pair is computed together and stored where those values were.
pub fn real_power_in_place(z: &mut [f32], table: &[f32]) {
    let m = z.len() / 2;
    if m < 2 || table.len() != cos_table_len(z.len()) {
        return;
    }
    let (z0r, z0i) = (z[0], z[1]);
    z[0] = (z0r + z0i) * (z0r + z0i);
    z[1] = (z0r - z0i) * (z0r - z0i);
    for k in 1..=m / 2 {
        let (ar, ai) = (z[2 * k], z[2 * k + 1]);
        let (cr, ci) = (z[2 * (m - k)], z[2 * (m - k) + 1]);
        let pk = bin_power(table, k, (ar, ai), (cr, ci));
        let pmk = bin_power(table, m - k, (cr, ci), (ar, ai));
        z[2 * k] = pk;
        z[2 * (m - k)] = pmk;
    }
}

/// Bin `k` of [`real_power_in_place`]'s output (`k <= z.len() / 2`).
#[inline]
pub fn power_at(z: &[f32], k: usize) -> f32 {
    if k == z.len() / 2 {
        z[1]
    } else {
        z[2 * k]
    }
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
