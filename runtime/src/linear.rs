//! Matrix-vector products on blob tensors, through the model's kernel variant
//! (stylegestures-kernels), with the int8 activation scratch borrowed from the arena.

use crate::{Error, Result};
use stylegestures_kernels::Kernels;
use stylegestures_weights::{Tensor, TensorData};

/// The kernel variant and the scratch its int8 path quantises activations into.
pub(crate) struct Linear<'s> {
    pub kernels: Kernels,
    pub scratch: &'s mut [i16],
}

impl Linear<'_> {
    /// `y = W x`, or `y += W x` when `accumulate`. Shapes were validated at load; a mismatch
    /// is still an error, never a panic.
    pub fn matvec(
        &mut self,
        w: &Tensor<'_>,
        x: &[f32],
        y: &mut [f32],
        accumulate: bool,
    ) -> Result<()> {
        let k = &self.kernels;
        match w.data {
            TensorData::F32(b) => k.matvec_f32(b, x, y, accumulate),
            TensorData::F16(b) => k.matvec_f16(b, x, y, accumulate),
            TensorData::I8 { scales, values } => {
                k.matvec_i8(values, scales, x, self.scratch, y, accumulate)
            }
            TensorData::I8Rows4 { scales, values } => {
                k.matvec_i8_rows4(values, scales, x, self.scratch, y, accumulate)
            }
        }
        .map_err(|_| Error::BadConfig("a weight tensor does not fit its input"))
    }
}

impl Linear<'_> {
    /// Runs a recurrent cell kernel (sizes validated at load; a mismatch is an error).
    pub fn cell(
        &self,
        f: impl FnOnce(&Kernels) -> core::result::Result<(), stylegestures_kernels::ShapeError>,
    ) -> Result<()> {
        f(&self.kernels).map_err(|_| Error::BadConfig("gate sizes do not fit the cell state"))
    }
}

/// `y += v` for an f32 vector tensor (validated to be f32 of length `y.len()`).
pub fn add_vector(v: &Tensor<'_>, y: &mut [f32]) {
    if let TensorData::F32(b) = v.data {
        for (yv, c) in y.iter_mut().zip(b.chunks_exact(4)) {
            *yv += f32::from_le_bytes([c[0], c[1], c[2], c[3]]);
        }
    }
}

/// Element `i` of an f32 vector tensor (0 when out of range, which validation excludes).
#[inline]
pub fn vector_at(v: &Tensor<'_>, i: usize) -> f32 {
    v.get(i).unwrap_or(0.0)
}
