//! The radix-2 FFT of the log-mel front end: a complex FFT of `N/2` points over a real frame
//! of `N` samples packed pairwise, then the power spectrum of the real signal. All f32 (the
//! twiddles are computed in f64 and rounded once).

/// `exp(-2πik/N)` for `k < N/2`, interleaved (re, im), `N = tw.len()`.
pub fn fill_twiddles(tw: &mut [f32]) {
    let n = tw.len() as f64;
    for (k, pair) in tw.chunks_exact_mut(2).enumerate() {
        let phi = -2.0 * core::f64::consts::PI * k as f64 / n;
        pair[0] = libm::cos(phi) as f32;
        pair[1] = libm::sin(phi) as f32;
    }
}

/// In-place radix-2 complex FFT of `buf.len() / 2` interleaved (re, im) points.
/// `tw[2k], tw[2k+1]` hold `exp(-2πik/N)` for the real length `N = buf.len()`.
pub fn fft(buf: &mut [f32], tw: &[f32]) {
    let m = buf.len() / 2;
    if m < 2 {
        return;
    }
    bit_reverse(buf, m);
    let mut len = 2;
    while len <= m {
        let half = len / 2;
        // W_len^j = W_N^(j * N / len).
        let stride = 2 * m / len;
        for block in buf.chunks_exact_mut(2 * len) {
            let (a, b) = block.split_at_mut(len);
            for j in 0..half {
                let (wr, wi) = (tw[2 * j * stride], tw[2 * j * stride + 1]);
                let (br, bi) = (b[2 * j], b[2 * j + 1]);
                let tr = br * wr - bi * wi;
                let ti = br * wi + bi * wr;
                let (ar, ai) = (a[2 * j], a[2 * j + 1]);
                a[2 * j] = ar + tr;
                a[2 * j + 1] = ai + ti;
                b[2 * j] = ar - tr;
                b[2 * j + 1] = ai - ti;
            }
        }
        len *= 2;
    }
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

/// `|X[k]|^2` for `k = 0..=N/2` of the real signal whose samples were packed pairwise
/// as complex values `z[j] = x[2j] + i x[2j+1]` and transformed by [`fft`] into `z`.
pub fn real_power(z: &[f32], tw: &[f32], power: &mut [f32]) {
    let m = z.len() / 2;
    let (z0r, z0i) = (z[0], z[1]);
    power[0] = (z0r + z0i) * (z0r + z0i);
    power[m] = (z0r - z0i) * (z0r - z0i);
    for k in 1..m {
        let (ar, ai) = (z[2 * k], z[2 * k + 1]);
        let (br, bi) = (z[2 * (m - k)], -z[2 * (m - k) + 1]);
        // Even part E = (Z[k] + conj Z[m-k]) / 2, odd part O = (Z[k] - conj Z[m-k]) / 2i.
        let (er, ei) = (0.5 * (ar + br), 0.5 * (ai + bi));
        let (or, oi) = (0.5 * (ai - bi), -0.5 * (ar - br));
        let (wr, wi) = (tw[2 * k], tw[2 * k + 1]);
        let xr = er + (or * wr - oi * wi);
        let xi = ei + (or * wi + oi * wr);
        power[k] = xr * xr + xi * xi;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn power_spectrum_matches_a_naive_dft() {
        for n in [2usize, 4, 8, 16, 64, 256] {
            let x: [f32; 256] = core::array::from_fn(|i| ((i * 37 % 17) as f32 - 8.0) / 8.0);
            let x = &x[..n];
            let mut tw = [0f32; 256];
            fill_twiddles(&mut tw[..n]);
            let mut z = [0f32; 256];
            z[..n].copy_from_slice(x);
            fft(&mut z[..n], &tw[..n]);
            let mut power = [0f32; 129];
            real_power(&z[..n], &tw[..n], &mut power[..n / 2 + 1]);
            for (k, &p) in power[..n / 2 + 1].iter().enumerate() {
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
