//! aarch64 variants. Each is handed out only when the CPU has its features, which is what
//! makes their `unsafe` calls sound.

mod dotprod;
mod neon;

use crate::{interleaved_groups, quantize_8bit_bytes, Kernels, ROWS4_PIECE};
use core::arch::aarch64::*;

/// The interleaved layout for the NEON variants: the 8-bit activations as bytes (in the i16
/// scratch), then per group's block, per 16 columns, one activation load and per row one
/// weight load and `mac(acc, w, x)` (the variant's exact byte multiply-accumulate into four
/// i32 lanes), each row's lanes summed once per block; the last `len % 16` columns of a
/// piece one by one. Inlined into each variant's `#[target_feature]` function.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn rows4_bytes(
    values: &[u8],
    scales: &[u8],
    x: &[f32],
    xq: &mut [i16],
    y: &mut [f32],
    accumulate: bool,
    mac: impl Fn(int32x4_t, int8x16_t, int8x16_t) -> int32x4_t,
) {
    let Some((xb, x_scale)) = quantize_8bit_bytes(x, xq, y) else {
        return;
    };
    interleaved_groups(values, scales, xb, x_scale, y, accumulate, |w, xb| {
        block_bytes(w, xb, &mac)
    })
}

/// The four rows' exact sums over one group's block (256 bytes per piece, rows 64 bytes
/// apart), as [`rows4_bytes`] says.
#[inline(always)]
fn block_bytes(
    w: &[u8],
    xb: &[i8],
    mac: impl Fn(int32x4_t, int8x16_t, int8x16_t) -> int32x4_t,
) -> [i32; 4] {
    let n = xb.len();
    let pieces = n.div_ceil(ROWS4_PIECE);
    if w.len() < pieces * 4 * ROWS4_PIECE {
        return [0; 4];
    }
    // SAFETY (every intrinsic below): NEON is part of every aarch64 target.
    let mut acc = [unsafe { vdupq_n_s32(0) }; 4];
    let mut tail = [0i32; 4];
    for k in 0..pieces {
        let c = k * ROWS4_PIECE;
        let xp = &xb[c..(c + ROWS4_PIECE).min(n)];
        let full = xp.len() / 16 * 16;
        let piece = &w[4 * c..4 * c + 4 * ROWS4_PIECE];
        let mut j = 0;
        while j < full {
            // SAFETY: j + 16 <= xp.len(): 16 activations from j.
            let xv = unsafe { vld1q_s8(xp.as_ptr().add(j)) };
            for (r, a) in acc.iter_mut().enumerate() {
                // SAFETY: j + 16 <= 64: 16 bytes of row r's piece, inside `piece`.
                let wv = unsafe { vld1q_s8(piece.as_ptr().add(r * ROWS4_PIECE + j).cast()) };
                *a = mac(*a, wv, xv);
            }
            j += 16;
        }
        for (r, t) in tail.iter_mut().enumerate() {
            let row = &piece[r * ROWS4_PIECE + full..r * ROWS4_PIECE + xp.len()];
            for (&wv, &xv) in row.iter().zip(&xp[full..]) {
                *t = t.wrapping_add(wv as i8 as i32 * xv as i32);
            }
        }
    }
    // SAFETY: as above.
    core::array::from_fn(|r| unsafe { vaddvq_s32(acc[r]) }.wrapping_add(tail[r]))
}

/// Advanced SIMD (every aarch64 Linux CPU has it; detected at run time with `std`, else as
/// compiled in).
pub(crate) fn neon() -> Option<Kernels> {
    #[cfg(feature = "std")]
    let yes = std::arch::is_aarch64_feature_detected!("neon");
    #[cfg(not(feature = "std"))]
    let yes = cfg!(target_feature = "neon");
    yes.then_some(Kernels {
        name: "neon",
        f32: neon::matvec_f32,
        f16: neon::matvec_f16,
        i8: neon::matvec_i8,
        i8_rows4: neon::matvec_i8_rows4,
        lstm: neon::lstm_cell,
        gru: neon::gru_cell,
        sum_words: crate::scalar::sum_words,
    })
}

/// NEON with the dot-product extension (ARMv8.2 `dotprod`): the plain NEON variant with its
/// int8 products by `sdot` (detected at run time with `std`, else as compiled in).
pub(crate) fn neon_dotprod() -> Option<Kernels> {
    #[cfg(feature = "std")]
    let yes = std::arch::is_aarch64_feature_detected!("neon")
        && std::arch::is_aarch64_feature_detected!("dotprod");
    #[cfg(not(feature = "std"))]
    let yes = cfg!(all(target_feature = "neon", target_feature = "dotprod"));
    yes.then_some(Kernels {
        name: "neon-dotprod",
        f32: neon::matvec_f32,
        f16: neon::matvec_f16,
        i8: dotprod::matvec_i8,
        i8_rows4: dotprod::matvec_i8_rows4,
        lstm: neon::lstm_cell,
        gru: neon::gru_cell,
        sum_words: crate::scalar::sum_words,
    })
}
