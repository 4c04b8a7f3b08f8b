//! x86-64 variants. Each is handed out only when the CPU has its features, which is what makes
//! their `unsafe` calls sound.

mod avx2;
mod avx512;
mod avx512_int8;
#[cfg(feature = "std")]
pub(crate) mod fft;

use crate::Kernels;
use core::arch::x86_64::{_mm_prefetch, _MM_HINT_T0, _MM_HINT_T1};

/// How far ahead of the bytes being read the weight stream is prefetched, near into the L1
/// (T0) and far into the L2 (T1). Rows follow each other in memory, so these are distances
/// along the matrix, whatever its row length. The far one hides DRAM latency for a model
/// bigger than the caches (the L1's fill buffers alone cap the misses in flight); the near
/// one, L2 latency for one that fits there. Measured on a Zen 4, K 16 / H 512 int8: near
/// only (4 rows) 8.2-9.9 ms per frame, far only at 12 rows 5.3-5.7, at 16-64 KB 4.3-5.2; the
/// K 4 / H 64 f16 model 0.085 ms with the near one, 0.11-0.12 with the far one only.
const PREFETCH_NEAR: usize = 2 * 1024;
const PREFETCH_FAR: usize = 16 * 1024;

/// Prefetches the weight bytes [`PREFETCH_NEAR`] and [`PREFETCH_FAR`] after `at`. A prefetch
/// is only a hint and dereferences nothing, so an address past the matrix's end is harmless.
#[target_feature(enable = "sse")]
#[inline]
fn prefetch_ahead(at: *const u8) {
    _mm_prefetch::<_MM_HINT_T0>(at.wrapping_add(PREFETCH_NEAR).cast());
    _mm_prefetch::<_MM_HINT_T1>(at.wrapping_add(PREFETCH_FAR).cast());
}

/// Prefetches the weight bytes [`PREFETCH_FAR`] after `at` into the L2 only: for the
/// interleaved int8 layout, one stream that the hardware prefetcher follows into the L1.
#[target_feature(enable = "sse")]
#[inline]
fn prefetch_far(at: *const u8) {
    _mm_prefetch::<_MM_HINT_T1>(at.wrapping_add(PREFETCH_FAR).cast());
}

/// `[f(0), f(1), .., f(15)]`, written out: the sixteen-row dots' sums then stay in registers,
/// where `core::array::from_fn`'s loop kept them on the stack.
#[inline(always)]
fn each16<T>(mut f: impl FnMut(usize) -> T) -> [T; 16] {
    [
        f(0),
        f(1),
        f(2),
        f(3),
        f(4),
        f(5),
        f(6),
        f(7),
        f(8),
        f(9),
        f(10),
        f(11),
        f(12),
        f(13),
        f(14),
        f(15),
    ]
}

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
        i8_rows4: avx2::matvec_i8_rows4,
        lstm: avx2::lstm_cell,
        gru: avx2::gru_cell,
        sum_words: avx2::sum_words,
    })
}

/// AVX-512 F, BW and VL (Skylake-SP, Zen 4 and later).
pub(crate) fn avx512() -> Option<Kernels> {
    has!("avx512f", "avx512bw", "avx512vl").then_some(Kernels {
        name: "avx512",
        f32: avx512::matvec_f32,
        f16: avx512::matvec_f16,
        i8: avx512_int8::matvec_i8,
        i8_rows4: avx512_int8::matvec_i8_rows4,
        lstm: avx512::lstm_cell,
        gru: avx512::gru_cell,
        sum_words: avx512::sum_words,
    })
}

/// AVX-512 with VNNI: int8 through `vpdpwssd` (multiply and accumulate in one instruction).
pub(crate) fn avx512vnni() -> Option<Kernels> {
    has!("avx512f", "avx512bw", "avx512vl", "avx512vnni").then_some(Kernels {
        name: "avx512vnni",
        f32: avx512::matvec_f32,
        f16: avx512::matvec_f16,
        i8: avx512_int8::matvec_i8_vnni,
        i8_rows4: avx512_int8::matvec_i8_rows4_vnni,
        lstm: avx512::lstm_cell,
        gru: avx512::gru_cell,
        sum_words: avx512::sum_words,
    })
}
