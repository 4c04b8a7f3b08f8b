//! aarch64 variants. Each is handed out only when the CPU has its features, which is what
//! makes their `unsafe` calls sound.

mod neon;

use crate::Kernels;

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
        lstm: neon::lstm_cell,
        gru: neon::gru_cell,
    })
}
