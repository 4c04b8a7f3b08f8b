//! x86-64 variants. Each is handed out only when the CPU has its features, which is what makes
//! their `unsafe` calls sound.

mod avx2;
mod avx512;

use crate::Kernels;

/// Whether the CPU has all of the named features: detected at run time with `std`, else as
/// compiled in (`-C target-feature` / `target-cpu`).
macro_rules! has {
    ($($f:tt),+) => {{
        #[cfg(feature = "std")]
        let yes = true $(&& std::is_x86_feature_detected!($f))+;
        #[cfg(not(feature = "std"))]
        let yes = true $(&& cfg!(target_feature = $f))+;
        yes
    }};
}

/// AVX2 with FMA and F16C (Haswell, Zen 1 and later).
pub(crate) fn avx2() -> Option<Kernels> {
    has!("avx2", "fma", "f16c").then_some(Kernels {
        name: "avx2",
        f32: avx2::matvec_f32,
        f16: avx2::matvec_f16,
        i8: avx2::matvec_i8,
        lstm: avx2::lstm_cell,
        gru: avx2::gru_cell,
    })
}

/// AVX-512 F, BW and VL (Skylake-SP, Zen 4 and later).
pub(crate) fn avx512() -> Option<Kernels> {
    has!("avx512f", "avx512bw", "avx512vl").then_some(Kernels {
        name: "avx512",
        f32: avx512::matvec_f32,
        f16: avx512::matvec_f16,
        i8: avx512::matvec_i8,
        lstm: avx512::lstm_cell,
        gru: avx512::gru_cell,
    })
}

/// AVX-512 with VNNI: int8 through `vpdpwssd` (multiply and accumulate in one instruction).
pub(crate) fn avx512vnni() -> Option<Kernels> {
    has!("avx512f", "avx512bw", "avx512vl", "avx512vnni").then_some(Kernels {
        name: "avx512vnni",
        f32: avx512::matvec_f32,
        f16: avx512::matvec_f16,
        i8: avx512::matvec_i8_vnni,
        lstm: avx512::lstm_cell,
        gru: avx512::gru_cell,
    })
}
