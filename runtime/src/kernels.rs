//! Matrix-vector kernels, one per stored element type. Shapes are validated when the model
//! is loaded; the loops use fixed-width chunks with independent accumulators so that the
//! compiler can vectorise them.

use stylegestures_weights::{Tensor, TensorData};

const LANES: usize = 8;

#[inline]
fn le_f32(b: &[u8]) -> f32 {
    f32::from_le_bytes([b[0], b[1], b[2], b[3]])
}

/// Dot product of one f32 row (little-endian bytes) with `x`.
#[inline]
fn dot_f32(row: &[u8], x: &[f32]) -> f32 {
    let mut acc = [0f32; LANES];
    let rows = row.chunks_exact(4 * LANES);
    let xs = x.chunks_exact(LANES);
    let (row_tail, x_tail) = (rows.remainder(), xs.remainder());
    for (r, xv) in rows.zip(xs) {
        for l in 0..LANES {
            acc[l] += le_f32(&r[4 * l..4 * l + 4]) * xv[l];
        }
    }
    let mut sum = acc.iter().sum::<f32>();
    for (r, xv) in row_tail.chunks_exact(4).zip(x_tail) {
        sum += le_f32(r) * xv;
    }
    sum
}

/// Half to single precision without branches, so the loop vectorises: the exponent and
/// mantissa bits moved into f32 position and scaled by 2^112 give every normal and subnormal
/// half exactly (infinities and NaNs, which export never writes, become large finite values).
#[inline]
fn f16_to_f32(h: u16) -> f32 {
    let magnitude = f32::from_bits(((h & 0x7FFF) as u32) << 13) * f32::from_bits(0x7780_0000);
    f32::from_bits(magnitude.to_bits() | (((h & 0x8000) as u32) << 16))
}

/// Dot product of one f16 row with `x`.
#[inline]
fn dot_f16(row: &[u8], x: &[f32]) -> f32 {
    let mut acc = [0f32; LANES];
    let rows = row.chunks_exact(2 * LANES);
    let xs = x.chunks_exact(LANES);
    let (row_tail, x_tail) = (rows.remainder(), xs.remainder());
    let h = |b: &[u8]| f16_to_f32(u16::from_le_bytes([b[0], b[1]]));
    for (r, xv) in rows.zip(xs) {
        for l in 0..LANES {
            acc[l] += h(&r[2 * l..2 * l + 2]) * xv[l];
        }
    }
    let mut sum = acc.iter().sum::<f32>();
    for (r, xv) in row_tail.chunks_exact(2).zip(x_tail) {
        sum += h(r) * xv;
    }
    sum
}

/// Dot product of one int8 row with `x` (the row scale is applied by the caller).
#[inline]
fn dot_i8(row: &[u8], x: &[f32]) -> f32 {
    let mut acc = [0f32; LANES];
    let rows = row.chunks_exact(LANES);
    let xs = x.chunks_exact(LANES);
    let (row_tail, x_tail) = (rows.remainder(), xs.remainder());
    for (r, xv) in rows.zip(xs) {
        for l in 0..LANES {
            acc[l] += (r[l] as i8 as f32) * xv[l];
        }
    }
    let mut sum = acc.iter().sum::<f32>();
    for (r, xv) in row_tail.iter().zip(x_tail) {
        sum += (*r as i8 as f32) * xv;
    }
    sum
}

/// `y = W x`, or `y += W x` when `accumulate`. `W` is `y.len() x x.len()` (validated).
pub fn matvec(w: &Tensor<'_>, x: &[f32], y: &mut [f32], accumulate: bool) {
    let cols = w.cols as usize;
    if cols == 0 {
        if !accumulate {
            y.iter_mut().for_each(|v| *v = 0.0);
        }
        return;
    }
    let store = |yv: &mut f32, d: f32| {
        if accumulate {
            *yv += d
        } else {
            *yv = d
        }
    };
    match w.data {
        TensorData::F32(b) => {
            for (yv, row) in y.iter_mut().zip(b.chunks_exact(4 * cols)) {
                store(yv, dot_f32(row, x));
            }
        }
        TensorData::F16(b) => {
            for (yv, row) in y.iter_mut().zip(b.chunks_exact(2 * cols)) {
                store(yv, dot_f16(row, x));
            }
        }
        TensorData::I8 { scales, values } => {
            for ((yv, row), s) in y
                .iter_mut()
                .zip(values.chunks_exact(cols))
                .zip(scales.chunks_exact(4))
            {
                store(yv, dot_i8(row, x) * le_f32(s));
            }
        }
    }
}

/// `y += v` for an f32 vector tensor (validated to be f32 of length `y.len()`).
pub fn add_vector(v: &Tensor<'_>, y: &mut [f32]) {
    if let TensorData::F32(b) = v.data {
        for (yv, c) in y.iter_mut().zip(b.chunks_exact(4)) {
            *yv += le_f32(c);
        }
    }
}

/// Element `i` of an f32 vector tensor (0 when out of range, which validation excludes).
#[inline]
pub fn vector_at(v: &Tensor<'_>, i: usize) -> f32 {
    v.get(i).unwrap_or(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn f32_bytes(v: &[f32]) -> [u8; 4 * 19 * 3] {
        let mut out = [0u8; 4 * 19 * 3];
        for (o, x) in out.chunks_exact_mut(4).zip(v) {
            o.copy_from_slice(&x.to_le_bytes());
        }
        out
    }

    #[test]
    fn f16_conversion_is_exact_for_finite_values() {
        for bits in 0u16..=0xFFFF {
            let want = half::f16::from_bits(bits);
            if want.is_finite() {
                assert_eq!(
                    f16_to_f32(bits).to_bits(),
                    want.to_f32().to_bits(),
                    "{bits:#06x}"
                );
            }
        }
    }

    #[test]
    fn f32_and_i8_matvec_match_naive() {
        // 3 x 19: exercises the 8-lane body and the tail.
        let mut w = [0f32; 57];
        for (i, v) in w.iter_mut().enumerate() {
            *v = ((i * 37 % 23) as f32 - 11.0) / 7.0;
        }
        let x: [f32; 19] = core::array::from_fn(|i| (i as f32 - 9.0) / 5.0);
        let naive: [f32; 3] = core::array::from_fn(|r| (0..19).map(|c| w[r * 19 + c] * x[c]).sum());
        let bytes = f32_bytes(&w);
        let t = Tensor {
            rows: 3,
            cols: 19,
            data: TensorData::F32(&bytes),
        };
        let mut y = [0f32; 3];
        matvec(&t, &x, &mut y, false);
        for r in 0..3 {
            assert!((y[r] - naive[r]).abs() < 1e-5, "{} vs {}", y[r], naive[r]);
        }
        // int8 with exact integers and scale 0.5
        let q: [u8; 57] = core::array::from_fn(|i| ((i as i32 % 9) - 4) as i8 as u8);
        let scales = f32_bytes(&[0.5, 0.5, 0.5]);
        let t = Tensor {
            rows: 3,
            cols: 19,
            data: TensorData::I8 {
                scales: &scales[..12],
                values: &q,
            },
        };
        matvec(&t, &x, &mut y, false);
        for r in 0..3 {
            let want: f32 = (0..19)
                .map(|c| (q[r * 19 + c] as i8 as f32) * 0.5 * x[c])
                .sum();
            assert!((y[r] - want).abs() < 1e-5);
        }
    }
}
