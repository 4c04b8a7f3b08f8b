//! The shared suite: every variant this machine can run against the scalar reference, with
//! odd sizes and tails, and the scalar reference against a plain f64 computation.

use stylegestures_kernels::{
    quantize_activations, quantize_activations_8bit, rows4_index, rows4_len, scalar, Kernels,
    ShapeError, ACTIVATION_MAX, ACTIVATION_MAX_8BIT, INT_BLOCK,
};

/// Deterministic values in [-1, 1).
fn values(n: usize, seed: u64) -> Vec<f32> {
    let mut s = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (0..n)
        .map(|_| {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
        })
        .collect()
}

const ROWS: [usize; 5] = [1, 3, 4, 7, 9];
const COLS: [usize; 17] = [
    0, 1, 5, 8, 15, 16, 17, 31, 32, 33, 63, 64, 65, 100, 129, 949, 4097,
];

fn f32_bytes(w: &[f32]) -> Vec<u8> {
    w.iter().flat_map(|v| v.to_le_bytes()).collect()
}

/// Per row, sum |w x|: the scale of a float dot product's rounding error.
fn abs_dots(w: &[f32], x: &[f32], rows: usize) -> Vec<f64> {
    let cols = x.len();
    (0..rows)
        .map(|r| {
            (0..cols)
                .map(|c| (w[r * cols + c] * x[c]).abs() as f64)
                .sum()
        })
        .collect()
}

fn exact_dots(w: &[f32], x: &[f32], rows: usize) -> Vec<f64> {
    let cols = x.len();
    (0..rows)
        .map(|r| {
            (0..cols)
                .map(|c| w[r * cols + c] as f64 * x[c] as f64)
                .sum()
        })
        .collect()
}

/// Float results agree with the exact sum within 1e-6 of sum |w x| (f32 rounding over at most
/// a few thousand terms, accumulated in several lanes, is far below that).
fn assert_close(got: &[f32], exact: &[f64], scale: &[f64], what: &str) {
    for (r, ((g, e), s)) in got.iter().zip(exact).zip(scale).enumerate() {
        let tol = 1e-6 * s + 1e-30;
        assert!(
            (*g as f64 - e).abs() <= tol,
            "{what}, row {r}: {g} vs {e} (tolerance {tol})"
        );
    }
}

#[test]
fn the_machine_s_variants_are_all_tested() {
    let names: Vec<_> = Kernels::available().map(|k| k.name()).collect();
    assert_eq!(names[0], "scalar");
    #[cfg(target_arch = "x86_64")]
    {
        if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
            assert!(names.contains(&"avx2"), "{names:?}");
        }
        if std::is_x86_feature_detected!("avx512bw") {
            assert!(names.contains(&"avx512"), "{names:?}");
        }
        if std::is_x86_feature_detected!("avx512vnni") {
            assert!(names.contains(&"avx512vnni"), "{names:?}");
        }
    }
    #[cfg(target_arch = "aarch64")]
    {
        assert!(names.contains(&"neon"), "{names:?}");
        if std::arch::is_aarch64_feature_detected!("dotprod") {
            assert!(names.contains(&"neon-dotprod"), "{names:?}");
        }
    }
    assert_eq!(Kernels::best().name(), *names.last().unwrap());
    eprintln!("variants: {names:?}");
}

#[test]
fn f32_every_variant_matches_the_exact_sum() {
    for rows in ROWS {
        for cols in COLS {
            let w = values(rows * cols, 1 + cols as u64);
            let x = values(cols, 2 + rows as u64);
            let (exact, scale) = (exact_dots(&w, &x, rows), abs_dots(&w, &x, rows));
            let wb = f32_bytes(&w);
            for k in Kernels::available() {
                let mut y = vec![0.5f32; rows];
                k.matvec_f32(&wb, &x, &mut y, false).unwrap();
                assert_close(
                    &y,
                    &exact,
                    &scale,
                    &format!("{} f32 {rows}x{cols}", k.name()),
                );
                // accumulate adds to what is there
                let mut y2 = vec![1.0f32; rows];
                k.matvec_f32(&wb, &x, &mut y2, true).unwrap();
                let shifted: Vec<f64> = exact.iter().map(|e| e + 1.0).collect();
                let s2: Vec<f64> = scale.iter().map(|s| s + 1.0).collect();
                assert_close(
                    &y2,
                    &shifted,
                    &s2,
                    &format!("{} f32 acc {rows}x{cols}", k.name()),
                );
            }
        }
    }
}

/// Weights read in place where aligned (a version-5 blob) and decoded from bytes where not
/// give the same bits: the same sums in the same order.
#[test]
fn float_weights_at_any_alignment_give_the_same_bits() {
    for (rows, cols) in [(3, 17), (8, 64), (5, 100)] {
        let w = values(rows * cols, 5 + cols as u64);
        let x = values(cols, 6 + rows as u64);
        let f32b = f32_bytes(&w);
        let f16b: Vec<u8> = w
            .iter()
            .flat_map(|v| half::f16::from_f32(*v).to_bits().to_le_bytes())
            .collect();
        for k in Kernels::available() {
            for (bytes, f16) in [(&f32b, false), (&f16b, true)] {
                let mut results = Vec::new();
                let mut buf = vec![0u8; bytes.len() + 64 + 4];
                // The first 64-byte aligned place in the buffer, then 1, 2 and 3 bytes on: the
                // first is aligned for f32 and f16, the second and fourth for neither.
                let aligned = buf.as_ptr().align_offset(64);
                for offset in aligned..aligned + 4 {
                    buf[offset..offset + bytes.len()].copy_from_slice(bytes);
                    let wb = &buf[offset..offset + bytes.len()];
                    let mut y = vec![0f32; rows];
                    if f16 {
                        k.matvec_f16(wb, &x, &mut y, false).unwrap();
                    } else {
                        k.matvec_f32(wb, &x, &mut y, false).unwrap();
                    }
                    results.push(y.iter().map(|v| v.to_bits()).collect::<Vec<_>>());
                }
                let what = format!(
                    "{} {} {rows}x{cols}",
                    k.name(),
                    if f16 { "f16" } else { "f32" }
                );
                assert!(
                    results.windows(2).all(|p| p[0] == p[1]),
                    "{what}: {results:?}"
                );
            }
        }
    }
}

#[test]
fn f16_every_variant_matches_the_exact_sum() {
    // 16 and 37 rows, 112 and 128 columns: AVX-512's sixteen-row path for short rows, its
    // largest register counts, then the rows left one at a time.
    for rows in ROWS.into_iter().chain([16, 37]) {
        for cols in COLS.into_iter().chain([112, 128]) {
            let w: Vec<f32> = values(rows * cols, 3 + cols as u64)
                .into_iter()
                .map(|v| half::f16::from_f32(v).to_f32())
                .collect();
            let wb: Vec<u8> = w
                .iter()
                .flat_map(|v| half::f16::from_f32(*v).to_bits().to_le_bytes())
                .collect();
            let x = values(cols, 4 + rows as u64);
            let (exact, scale) = (exact_dots(&w, &x, rows), abs_dots(&w, &x, rows));
            for k in Kernels::available() {
                let mut y = vec![0f32; rows];
                k.matvec_f16(&wb, &x, &mut y, false).unwrap();
                assert_close(
                    &y,
                    &exact,
                    &scale,
                    &format!("{} f16 {rows}x{cols}", k.name()),
                );
                // Accumulating adds the same products to what is there.
                let mut y2 = vec![0.5f32; rows];
                k.matvec_f16(&wb, &x, &mut y2, true).unwrap();
                let shifted: Vec<f64> = exact.iter().map(|e| e + 0.5).collect();
                let scale2: Vec<f64> = scale.iter().map(|s| s + 0.5).collect();
                assert_close(
                    &y2,
                    &shifted,
                    &scale2,
                    &format!("{} f16 acc {rows}x{cols}", k.name()),
                );
            }
        }
    }
}

#[test]
fn f16_conversion_is_exact_for_finite_values() {
    for bits in 0u16..=0xFFFF {
        let want = half::f16::from_bits(bits);
        if want.is_finite() {
            assert_eq!(
                scalar::f16_to_f32(bits).to_bits(),
                want.to_f32().to_bits(),
                "{bits:#06x}"
            );
        }
    }
    // Through every variant's kernel: a one-hot x picks out each half of a row exactly.
    let halves: Vec<u16> = (0u16..=0xFFFF)
        .filter(|b| half::f16::from_bits(*b).is_finite())
        .step_by(7)
        .take(64 * 3 + 5)
        .collect();
    let wb: Vec<u8> = halves.iter().flat_map(|h| h.to_le_bytes()).collect();
    for k in Kernels::available() {
        for c in [0, 17, 64, halves.len() - 1] {
            let mut x = vec![0f32; halves.len()];
            x[c] = 1.0;
            let mut y = [0f32];
            k.matvec_f16(&wb, &x, &mut y, false).unwrap();
            assert_eq!(
                y[0],
                half::f16::from_bits(halves[c]).to_f32(),
                "{} column {c}",
                k.name()
            );
        }
    }
}

/// Int8 weights (the values, and per-row scales in [0.001, 0.01)) for a rows x cols matrix.
fn int8_matrix(rows: usize, cols: usize, seed: u64) -> (Vec<u8>, Vec<u8>, Vec<f32>) {
    let q: Vec<u8> = values(rows * cols, seed)
        .into_iter()
        .map(|v| ((v * 128.0).floor().clamp(-128.0, 127.0) as i8) as u8)
        .collect();
    let s: Vec<f32> = values(rows, seed + 100)
        .into_iter()
        .map(|v| 0.0055 + 0.0045 * v)
        .collect();
    (q, f32_bytes(&s), s)
}

#[test]
fn int8_every_variant_is_bit_identical_to_scalar() {
    // 16, 37 and 48 rows: AVX-512's groups of sixteen, then of four, then single rows; 192
    // to 257 columns: its sixteen-row path's last register counts and the first long row.
    for rows in ROWS.into_iter().chain([16, 37, 48]) {
        for cols in COLS
            .into_iter()
            .chain([192, 255, 256, 257, 4096, 8192 + 33])
        {
            let (q, sb, s) = int8_matrix(rows, cols, 5 + cols as u64);
            let x: Vec<f32> = values(cols, 6 + rows as u64)
                .iter()
                .map(|v| 3.0 * v)
                .collect();
            let mut scratch = vec![0i16; cols];
            let mut reference = vec![0f32; rows];
            Kernels::SCALAR
                .matvec_i8(&q, &sb, &x, &mut scratch, &mut reference, false)
                .unwrap();
            // The scalar result is the exact integer sum, scaled.
            let mut xq = vec![0i16; cols];
            let x_scale = quantize_activations(&x, &mut xq).unwrap();
            for r in 0..rows {
                let exact: f64 = (0..cols)
                    .map(|c| (q[r * cols + c] as i8) as f64 * xq[c] as f64)
                    .sum::<f64>()
                    * s[r] as f64
                    * x_scale as f64;
                let scale: f64 = (0..cols)
                    .map(|c| ((q[r * cols + c] as i8) as f64 * xq[c] as f64).abs())
                    .sum::<f64>()
                    * s[r] as f64
                    * x_scale as f64;
                assert!(
                    (reference[r] as f64 - exact).abs() <= 1e-6 * scale + 1e-30,
                    "scalar int8 {rows}x{cols} row {r}: {} vs {exact}",
                    reference[r]
                );
            }
            let mut reference_acc = vec![0.25f32; rows];
            Kernels::SCALAR
                .matvec_i8(&q, &sb, &x, &mut scratch, &mut reference_acc, true)
                .unwrap();
            for k in Kernels::available() {
                let mut y = vec![0f32; rows];
                k.matvec_i8(&q, &sb, &x, &mut scratch, &mut y, false)
                    .unwrap();
                assert_eq!(
                    y.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                    reference.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                    "{} int8 {rows}x{cols}",
                    k.name()
                );
                let mut y = vec![0.25f32; rows];
                k.matvec_i8(&q, &sb, &x, &mut scratch, &mut y, true)
                    .unwrap();
                assert_eq!(
                    y.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                    reference_acc
                        .iter()
                        .map(|v| v.to_bits())
                        .collect::<Vec<_>>(),
                    "{} int8 accumulated {rows}x{cols}",
                    k.name()
                );
            }
        }
    }
}

#[test]
fn int8_extremes_do_not_overflow() {
    // Every weight -128, every activation at -4095: the largest block sum there is.
    for cols in [4096, 4097, 3 * 4096] {
        let q = vec![0x80u8; cols];
        let sb = f32_bytes(&[1.0]);
        let x = vec![-1.0f32; cols];
        let mut scratch = vec![0i16; cols];
        let want = 128.0 * cols as f64 / ACTIVATION_MAX as f64 * ACTIVATION_MAX as f64;
        for k in Kernels::available() {
            let mut y = [0f32];
            k.matvec_i8(&q, &sb, &x, &mut scratch, &mut y, false)
                .unwrap();
            assert!(
                ((y[0] as f64 - want) / want).abs() < 1e-6,
                "{} {cols}: {} vs {want}",
                k.name(),
                y[0]
            );
        }
    }
}

/// `q` (row-major, `rows x cols`) in the four-row interleaved layout, its padding filled with
/// `pad` (the kernels must ignore it).
fn interleave(q: &[u8], rows: usize, cols: usize, pad: u8) -> Vec<u8> {
    let mut out = vec![pad; rows4_len(rows, cols).unwrap()];
    for r in 0..rows {
        for c in 0..cols {
            out[rows4_index(cols, r, c)] = q[r * cols + c];
        }
    }
    out
}

/// The interleaved layout's definition, from the plain row-major computation: 8-bit
/// activations, exact i32 sums per block of INT_BLOCK columns moved to f32 in order, then
/// `total * (scale * x_scale)` (the epilogue every int8 path shares).
fn rows4_reference(q: &[u8], s: &[f32], x: &[f32], y: &mut [f32], accumulate: bool) {
    let cols = x.len();
    let mut xq = vec![0i16; cols];
    let Some(x_scale) = quantize_activations_8bit(x, &mut xq) else {
        y.iter_mut().for_each(|v| *v = f32::NAN);
        return;
    };
    for (r, yv) in y.iter_mut().enumerate() {
        let mut total = 0f32;
        for start in (0..cols).step_by(INT_BLOCK) {
            let end = (start + INT_BLOCK).min(cols);
            let block: i32 = (start..end)
                .map(|c| (q[r * cols + c] as i8) as i32 * xq[c] as i32)
                .sum();
            total += block as f32;
        }
        let d = total * (s[r] * x_scale);
        *yv = if accumulate { *yv + d } else { d };
    }
}

fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|v| v.to_bits()).collect()
}

#[test]
fn int8_rows4_every_variant_gives_the_layout_s_definition() {
    // Rows: partial groups; columns: empty, partial and whole pieces, more than one block.
    for rows in ROWS.into_iter().chain([16, 37]) {
        for cols in COLS
            .into_iter()
            .chain([127, 128, 256, 257, 4096, 8192 + 33])
        {
            let (q, sb, s) = int8_matrix(rows, cols, 15 + cols as u64);
            let w = interleave(&q, rows, cols, 0x5A);
            let x: Vec<f32> = values(cols, 16 + rows as u64)
                .iter()
                .map(|v| 3.0 * v)
                .collect();
            let mut scratch = vec![0i16; cols];
            for accumulate in [false, true] {
                let mut want = vec![0.25f32; rows];
                rows4_reference(&q, &s, &x, &mut want, accumulate);
                for k in Kernels::available() {
                    let mut y = vec![0.25f32; rows];
                    k.matvec_i8_rows4(&w, &sb, &x, &mut scratch, &mut y, accumulate)
                        .unwrap();
                    assert_eq!(
                        bits(&y),
                        bits(&want),
                        "{} int8 rows4 {rows}x{cols} (accumulate {accumulate})",
                        k.name()
                    );
                }
            }
        }
    }
}

#[test]
fn int8_rows4_is_within_its_activation_step_of_the_exact_product() {
    // The dequantised weights times the f32 activations: the 8-bit activations are off by at
    // most max|x| / 254 each, so a row is off by at most sum|w s| max|x| / 254 (plus f32
    // rounding, far below).
    let (rows, cols) = (9, 949);
    let (q, sb, s) = int8_matrix(rows, cols, 3);
    let w = interleave(&q, rows, cols, 0);
    let x: Vec<f32> = values(cols, 4).iter().map(|v| 2.0 * v).collect();
    let max = x.iter().fold(0f32, |m, v| m.max(v.abs())) as f64;
    let mut scratch = vec![0i16; cols];
    let mut y = vec![0f32; rows];
    Kernels::SCALAR
        .matvec_i8_rows4(&w, &sb, &x, &mut scratch, &mut y, false)
        .unwrap();
    for r in 0..rows {
        let wr = |c: usize| (q[r * cols + c] as i8) as f64 * s[r] as f64;
        let exact: f64 = (0..cols).map(|c| wr(c) * x[c] as f64).sum();
        let bound: f64 =
            (0..cols).map(|c| wr(c).abs()).sum::<f64>() * max / (2.0 * ACTIVATION_MAX_8BIT as f64);
        assert!(
            (y[r] as f64 - exact).abs() <= bound * 1.001 + 1e-6,
            "row {r}: {} vs {exact} (bound {bound})",
            y[r]
        );
    }
}

#[test]
fn int8_rows4_extremes_non_finite_and_shapes() {
    // Every weight -128 (flipped for VNNI to 0), every activation at -127: the largest block
    // sum, and more than one block.
    for cols in [4096, 4097, 3 * 4096] {
        let w = interleave(&vec![0x80u8; cols], 1, cols, 0x80);
        let sb = f32_bytes(&[1.0]);
        let x = vec![-1.0f32; cols];
        let mut scratch = vec![0i16; cols];
        let want = 128.0 * cols as f64;
        for k in Kernels::available() {
            let mut y = [0f32];
            k.matvec_i8_rows4(&w, &sb, &x, &mut scratch, &mut y, false)
                .unwrap();
            assert!(
                ((y[0] as f64 - want) / want).abs() < 1e-6,
                "{} {cols}: {} vs {want}",
                k.name(),
                y[0]
            );
        }
    }
    let (q, sb, _) = int8_matrix(6, 5, 9);
    let w = interleave(&q, 6, 5, 0);
    let mut scratch = [0i16; 5];
    for k in Kernels::available() {
        let mut y = vec![0f32; 6];
        let x = [1.0, 2.0, f32::NAN, 0.0, 1.0];
        k.matvec_i8_rows4(&w, &sb, &x, &mut scratch, &mut y, true)
            .unwrap();
        assert!(y.iter().all(|v| v.is_nan()), "{}", k.name());
        let x = [0f32; 5];
        assert_eq!(
            k.matvec_i8_rows4(&w[1..], &sb, &x, &mut scratch, &mut y, false),
            Err(ShapeError::Layout)
        );
        assert_eq!(
            k.matvec_i8_rows4(&w, &sb[4..], &x, &mut scratch, &mut y, false),
            Err(ShapeError::Scales)
        );
        assert_eq!(
            k.matvec_i8_rows4(&w, &sb, &x, &mut scratch[..4], &mut y, false),
            Err(ShapeError::Scratch)
        );
    }
}

#[test]
fn activation_quantisation_error_is_bounded() {
    for n in [1, 7, 100, 949] {
        let x: Vec<f32> = values(n, n as u64).iter().map(|v| 7.0 * v).collect();
        let mut xq = vec![0i16; n];
        let scale = quantize_activations(&x, &mut xq).unwrap();
        let max = x.iter().fold(0f32, |m, v| m.max(v.abs()));
        for (v, q) in x.iter().zip(&xq) {
            assert!(q.unsigned_abs() <= ACTIVATION_MAX as u16);
            // half a step, plus f32 rounding of the scale
            assert!(
                (v - *q as f32 * scale).abs() <= max / (2.0 * ACTIVATION_MAX as f32) * 1.001,
                "{v} -> {q}"
            );
        }
    }
    let mut xq = [7i16; 3];
    assert_eq!(quantize_activations(&[0.0; 3], &mut xq), Some(0.0));
    assert_eq!(xq, [0; 3]);
    assert_eq!(quantize_activations(&[1.0, f32::NAN], &mut xq[..2]), None);
    assert_eq!(quantize_activations(&[f32::INFINITY], &mut xq[..1]), None);
}

#[test]
fn non_finite_activations_give_nan_rows_in_int8() {
    // 2 rows (the four-row path's single rows) and 18 (AVX-512's sixteen-row path too).
    for rows in [2, 18] {
        let (q, sb, _) = int8_matrix(rows, 5, 9);
        let mut scratch = [0i16; 5];
        for k in Kernels::available() {
            for accumulate in [false, true] {
                let mut y = vec![0f32; rows];
                k.matvec_i8(
                    &q,
                    &sb,
                    &[1.0, 2.0, f32::NAN, 0.0, 1.0],
                    &mut scratch,
                    &mut y,
                    accumulate,
                )
                .unwrap();
                assert!(y.iter().all(|v| v.is_nan()), "{} {rows} rows", k.name());
            }
        }
    }
}

#[test]
fn wrong_shapes_are_errors() {
    let k = Kernels::best();
    let mut y = [0f32; 3];
    let x = [0f32; 4];
    assert_eq!(
        k.matvec_f32(&[0; 47], &x, &mut y, false),
        Err(ShapeError::Weights)
    );
    assert_eq!(
        k.matvec_f16(&[0; 25], &x, &mut y, false),
        Err(ShapeError::Weights)
    );
    let mut scratch = [0i16; 4];
    assert_eq!(
        k.matvec_i8(&[0; 12], &[0; 8], &x, &mut scratch, &mut y, false),
        Err(ShapeError::Scales)
    );
    assert_eq!(
        k.matvec_i8(&[0; 12], &[0; 12], &x, &mut scratch[..3], &mut y, false),
        Err(ShapeError::Scratch)
    );
    assert!(k
        .matvec_i8(&[0; 12], &[0; 12], &x, &mut scratch, &mut y, false)
        .is_ok());
}

/// Largest |approximation - libm| over a grid of `n` points in [lo, hi].
fn max_error(
    lo: f32,
    hi: f32,
    n: usize,
    f: impl Fn(f32) -> f32,
    reference: impl Fn(f32) -> f32,
    relative: bool,
) -> f64 {
    let mut worst = 0f64;
    for i in 0..=n {
        let x = lo + (hi - lo) * (i as f32 / n as f32);
        let (a, b) = (f(x) as f64, reference(x) as f64);
        let e = if relative {
            ((a - b) / b).abs()
        } else {
            (a - b).abs()
        };
        worst = worst.max(e);
    }
    worst
}

#[test]
fn approximate_nonlinearities_are_within_their_stated_error() {
    use stylegestures_kernels::activation::{exp, sigmoid, tanh};
    let n = 2_400_000;
    let e_sig = max_error(
        -30.0,
        30.0,
        n,
        sigmoid,
        |x| 1.0 / (1.0 + libm::expf(-x)),
        false,
    );
    let e_tanh = max_error(-30.0, 30.0, n, tanh, libm::tanhf, false);
    let e_exp = max_error(-87.0, 88.0, n, exp, libm::expf, true);
    eprintln!(
        "max error: sigmoid {e_sig:.3e} abs, tanh {e_tanh:.3e} abs, exp {e_exp:.3e} relative"
    );
    // The bounds documented in kernels/src/activation.rs.
    assert!(e_sig <= 2.4e-7, "sigmoid {e_sig}");
    assert!(e_tanh <= 2.4e-7, "tanh {e_tanh}");
    assert!(e_exp <= 3.6e-7, "exp {e_exp}");
    // Beyond the clamp range, and NaN.
    assert_eq!(sigmoid(-200.0), 1.0 / (1.0 + exp(200.0)));
    assert!(sigmoid(-200.0) < 1e-37 && sigmoid(200.0) == 1.0);
    assert_eq!((tanh(50.0), tanh(-50.0)), (1.0, -1.0));
    assert!(sigmoid(f32::NAN).is_nan() && tanh(f32::NAN).is_nan() && exp(f32::NAN).is_nan());
}

#[test]
fn recurrent_cells_of_every_variant_match_the_reference() {
    use stylegestures_kernels::activation::{sigmoid, tanh};
    for hidden in [1, 7, 16, 64, 67] {
        let gates: Vec<f32> = values(4 * hidden, hidden as u64)
            .iter()
            .map(|v| 6.0 * v)
            .collect();
        let c0: Vec<f32> = values(hidden, 50 + hidden as u64)
            .iter()
            .map(|v| 2.0 * v)
            .collect();
        let h0 = values(hidden, 60 + hidden as u64);
        // The approximations applied one element at a time.
        let mut c_approx = c0.clone();
        let mut h_approx = h0.clone();
        for j in 0..hidden {
            let (i, f, g, o) = (
                gates[j],
                gates[hidden + j],
                gates[2 * hidden + j],
                gates[3 * hidden + j],
            );
            c_approx[j] = sigmoid(f) * c0[j] + sigmoid(i) * tanh(g);
            h_approx[j] = sigmoid(o) * tanh(c_approx[j]);
        }
        let (mut c_ref, mut h_ref) = (c0.clone(), h0.clone());
        Kernels::SCALAR
            .lstm_cell(&gates, &mut c_ref, &mut h_ref)
            .unwrap();
        let (gi, gh) = (&gates[..3 * hidden], &gates[hidden..]);
        let mut g_ref = h0.clone();
        Kernels::SCALAR.gru_cell(gi, gh, &mut g_ref).unwrap();
        for k in Kernels::available() {
            let (mut c, mut h) = (c0.clone(), h0.clone());
            k.lstm_cell(&gates, &mut c, &mut h).unwrap();
            for j in 0..hidden {
                // 3 sigmoid and 2 tanh errors, through products of values below 1 and |c| < 3
                assert!(
                    (c[j] - c_ref[j]).abs() <= 2e-6 && (h[j] - h_ref[j]).abs() <= 2e-6,
                    "{} lstm {hidden}",
                    k.name()
                );
            }
            if k.name() != "scalar" {
                assert_eq!(
                    (&c, &h),
                    (&c_approx, &h_approx),
                    "{} lstm {hidden}: the approximations, bit for bit",
                    k.name()
                );
            }
            let mut g = h0.clone();
            k.gru_cell(gi, gh, &mut g).unwrap();
            for j in 0..hidden {
                assert!((g[j] - g_ref[j]).abs() <= 2e-6, "{} gru {hidden}", k.name());
            }
        }
        let mut short = vec![0f32; hidden + 1];
        assert_eq!(
            Kernels::best().lstm_cell(&gates, &mut short, &mut h_ref.clone()),
            Err(ShapeError::Gates)
        );
        assert_eq!(
            Kernels::best().gru_cell(gi, &gates, &mut h_ref.clone()),
            Err(ShapeError::Gates)
        );
    }
}

/// The word sum every variant gives is the plain definition's, for every length up to a few
/// of the widest steps and at every alignment (the SIMD loops' steps, lines and tails).
#[test]
fn sum_words_is_the_same_everywhere() {
    let bytes: Vec<u8> = (0..1200u32)
        .map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8)
        .collect();
    for start in 0..8 {
        for len in (0..700).chain([1100, 1192 - start]) {
            let b = &bytes[start..start + len];
            let words = b.chunks_exact(8);
            let tail: u64 = words.remainder().iter().map(|&v| v as u64).sum();
            let want = words.fold(tail, |a, w| {
                a.wrapping_add(u64::from_le_bytes(w.try_into().unwrap()))
            });
            for k in Kernels::available() {
                assert_eq!(
                    k.sum_words(b),
                    want,
                    "{} from {start}, {len} bytes",
                    k.name()
                );
            }
        }
    }
}
