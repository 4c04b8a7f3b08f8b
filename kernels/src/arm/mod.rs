//! 32-bit Arm variants (Cortex-M). Handed out only when the build says the CPU has their
//! instructions, which is what makes their `unsafe` sound.

mod dsp;

use crate::Kernels;

/// The Cortex-M4/M7 DSP extension (SMLAD, SXTB16) for int8; float kernels and cells are the
/// scalar ones. Every ARMv7E-M core has the extension, but stable Rust does not expose
/// `target_feature = "dsp"`, so the build opts in with the `cortex-m-dsp` feature (only for
/// a thumbv7em target: on a core without the extension its instructions fault).
pub(crate) fn dsp() -> Option<Kernels> {
    cfg!(feature = "cortex-m-dsp").then_some(Kernels {
        name: "cortex-m-dsp",
        f32: crate::scalar::matvec_f32,
        f16: crate::scalar::matvec_f16,
        i8: dsp::matvec_i8,
        i8_rows4: dsp::matvec_i8_rows4,
        lstm: crate::scalar::lstm_cell,
        gru: crate::scalar::gru_cell,
        sum_words: crate::scalar::sum_words,
    })
}
