//! aarch64 variants. Each is handed out only when the CPU has its features, which is what
//! makes their `unsafe` calls sound.

mod dotprod;
mod neon;

use crate::{Kernels, ROWS4_PIECE};

/// Adds to `tail` the exact products of one piece's four rows (64 bytes apart in `piece`)
/// with the piece's byte activations `xb`, from column `from` on: the columns after a byte
/// variant's last whole vector.
#[inline(always)]
fn piece_tail(piece: &[u8], xb: &[i8], from: usize, tail: &mut [i32; 4]) {
    for (r, t) in tail.iter_mut().enumerate() {
        let row = piece.get(r * ROWS4_PIECE + from..r * ROWS4_PIECE + xb.len());
        for (&w, &x) in row.unwrap_or(&[]).iter().zip(xb.get(from..).unwrap_or(&[])) {
            *t = t.wrapping_add(w as i8 as i32 * x as i32);
        }
    }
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
