//! The recurrent cells' nonlinearities. The scalar reference uses libm (correctly rounded to
//! within an ulp or so); the SIMD variants, and the scalar one with the `fast-math` feature,
//! use the branch-free approximations below, which vectorise.
//!
//! Error bounds (asserted by `tests/variants.rs` against libm on a grid of 2.4 M points):
//! the polynomial's truncation error is below 5.2e-9 (`(ln 2 / 2)^8 / 8!`), the rest is f32
//! rounding of a few operations, so [`exp`] is within 3 ulp (3.6e-7 relative) over
//! [-87, 88], and [`sigmoid`] and [`tanh`] within 2 ulp of 1 (2.4e-7 absolute). Measured on
//! [-30, 30]: sigmoid 1.19e-7, tanh 1.19e-7 absolute; exp 1.68e-7 relative.

const LOG2E: f32 = core::f32::consts::LOG2_E;
// ln 2 split so that n * LN2_HI is exact for the n that occur (|n| <= 127).
const LN2_HI: f32 = 0.693_145_75;
const LN2_LO: f32 = 1.428_606_8e-6;
/// Adding and removing 1.5 * 2^23 rounds an f32 below 2^22 in magnitude to an integer.
const ROUND: f32 = 12_582_912.0;

/// e^x: `2^n * p(r)` with `x = n ln 2 + r`, `|r| <= ln 2 / 2`, `p` the degree-7 Taylor
/// polynomial. Inputs are clamped to [-87, 88] (so the result stays a normal f32); NaN stays
/// NaN.
#[inline(always)]
pub fn exp(x: f32) -> f32 {
    let (shifted, p) = exp_reduced(x);
    // n is an integer in [-126, 127], and `shifted` (1.5 * 2^23 + n) holds it in its low
    // mantissa bits: 2^n built from them, without a float-to-int cast (a saturating one,
    // which would keep the loops that call this scalar).
    let n_bits = shifted.to_bits().wrapping_sub(ROUND.to_bits());
    let two_n = f32::from_bits(n_bits.wrapping_add(127) << 23);
    p * two_n
}

/// [`exp`]'s range reduction and polynomial: `(1.5 * 2^23 + n, p(r))` for the clamped `x`.
#[inline(always)]
fn exp_reduced(x: f32) -> (f32, f32) {
    let x = x.clamp(-87.0, 88.0);
    let shifted = x * LOG2E + ROUND;
    let n = shifted - ROUND;
    let r = (x - n * LN2_HI) - n * LN2_LO;
    let p = 1.0
        + r * (1.0
            + r * (0.5
                + r * (1.0 / 6.0
                    + r * (1.0 / 24.0
                        + r * (1.0 / 120.0 + r * (1.0 / 720.0 + r * (1.0 / 5040.0)))))));
    (shifted, p)
}

/// 1 / (1 + e^-x).
#[inline(always)]
pub fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + exp(-x))
}

/// (e^2x - 1) / (e^2x + 1), odd by construction.
#[inline(always)]
pub fn tanh(x: f32) -> f32 {
    let a = x.abs();
    let e = exp(2.0 * a);
    let t = 1.0 - 2.0 / (e + 1.0);
    t.copysign(x)
}

/// LSTM, gates (i, f, g, o) in `gates` (4H): `c' = s(f) c + s(i) tanh(g)`,
/// `h' = s(o) tanh(c')`. The caller checked `gates.len() == 4 * h.len() == 4 * c.len()`.
#[inline(always)]
pub(crate) fn lstm_cell_with(
    gates: &[f32],
    c: &mut [f32],
    h: &mut [f32],
    sigmoid: impl Fn(f32) -> f32,
    tanh: impl Fn(f32) -> f32,
) {
    let (gi, rest) = gates.split_at(h.len());
    let (gf, rest) = rest.split_at(h.len());
    let (gg, go) = rest.split_at(h.len());
    let gates = gi.iter().zip(gf).zip(gg).zip(go);
    for ((((i, f), g), o), (cj, hj)) in gates.zip(c.iter_mut().zip(h.iter_mut())) {
        let cn = sigmoid(*f) * *cj + sigmoid(*i) * tanh(*g);
        *cj = cn;
        *hj = sigmoid(*o) * tanh(cn);
    }
}

/// GRU, gates (r, z, n) in `gi` (input part, 3H) and `gh` (hidden part, 3H):
/// `n = tanh(gi_n + r gh_n)`, `h' = (1 - z) n + z h`. The caller checked
/// `gi.len() == gh.len() == 3 * h.len()`.
#[inline(always)]
pub(crate) fn gru_cell_with(
    gi: &[f32],
    gh: &[f32],
    h: &mut [f32],
    sigmoid: impl Fn(f32) -> f32,
    tanh: impl Fn(f32) -> f32,
) {
    let (ir, rest) = gi.split_at(h.len());
    let (iz, inn) = rest.split_at(h.len());
    let (hr, rest) = gh.split_at(h.len());
    let (hz, hn) = rest.split_at(h.len());
    let gates = ir
        .iter()
        .zip(hr)
        .zip(iz.iter().zip(hz))
        .zip(inn.iter().zip(hn));
    for ((((a, b), (c, d)), (e, f)), hj) in gates.zip(h.iter_mut()) {
        let r = sigmoid(a + b);
        let z = sigmoid(c + d);
        let n = tanh(e + r * f);
        *hj = (1.0 - z) * n + z * *hj;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 2^n from the shifted value's mantissa bits is exactly 2^n from a cast of n, over the
    /// whole clamped range and beyond it (every 1/64 from -100 to 100, and NaN stays NaN).
    #[test]
    fn the_exponent_from_mantissa_bits_is_the_cast_s() {
        let by_cast = |x: f32| {
            let (shifted, p) = exp_reduced(x);
            let n = shifted - ROUND;
            p * f32::from_bits(((n as i32 + 127) as u32) << 23)
        };
        for i in -6400..=6400 {
            let x = i as f32 / 64.0;
            assert_eq!(exp(x).to_bits(), by_cast(x).to_bits(), "x {x}");
        }
        assert!(exp(f32::NAN).is_nan());
    }
}
