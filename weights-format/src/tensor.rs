//! Tensors as stored in the blob: a row-major matrix whose elements are f32, f16 or int8
//! with one f32 scale per row, or (format version 7) an int8 matrix interleaved per four
//! rows. Data stay borrowed byte slices (little endian).

use crate::{Error, Result};
use serde::{Deserialize, Serialize};

/// The element type of a stored tensor.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DType {
    F32,
    F16,
    I8,
}

/// Stored elements. `I8` values dequantise as `values[r][c] as f32 * scales[r]`.
///
/// `I8Rows4` (format version 7) holds the same int8 values and scales with the rows
/// interleaved per four, for kernels that read one stream: the rows padded to a multiple of
/// four and each row to a multiple of [`ROWS4_PIECE`] columns; group `r / 4`, then piece
/// `c / 64`, then row `r % 4`, then column `c % 64` ([`rows4_index`]). Its products take
/// activations quantised to 8 bits (13 bits for `I8`): that is what lets a CPU with byte dot
/// products multiply a cache line of weights in one instruction.
#[derive(Serialize, Deserialize, Debug, Clone, Copy, PartialEq)]
pub enum TensorData<'a> {
    F32(&'a [u8]),
    F16(&'a [u8]),
    I8 { scales: &'a [u8], values: &'a [u8] },
    I8Rows4 { scales: &'a [u8], values: &'a [u8] },
}

/// Columns of one piece of the [`TensorData::I8Rows4`] layout (a cache line of each row).
pub const ROWS4_PIECE: usize = 64;
/// Int8 matrices of at least this many columns are written as [`TensorData::I8Rows4`];
/// narrower ones stay row-major (padded to a piece they would grow more than 1.5x).
pub const ROWS4_MIN_COLS: usize = 43;

/// Bytes of the values of a `rows x cols` [`TensorData::I8Rows4`] matrix, `None` on overflow.
pub fn rows4_len(rows: usize, cols: usize) -> Option<usize> {
    rows.div_ceil(4)
        .checked_mul(cols.div_ceil(ROWS4_PIECE))?
        .checked_mul(4 * ROWS4_PIECE)
}

/// Where row `r`, column `c` of a `cols`-column [`TensorData::I8Rows4`] matrix is stored (the
/// caller keeps `r` and `c` in range; `None` on overflow).
pub fn rows4_index(cols: usize, r: usize, c: usize) -> Option<usize> {
    let pieces = cols.div_ceil(ROWS4_PIECE);
    (r / 4)
        .checked_mul(pieces)?
        .checked_add(c / ROWS4_PIECE)?
        .checked_mul(4)?
        .checked_add(r % 4)?
        .checked_mul(ROWS4_PIECE)?
        .checked_add(c % ROWS4_PIECE)
}

/// A row-major `rows x cols` matrix (a vector is `rows x 1`).
#[derive(Serialize, Deserialize, Debug, Clone, Copy, PartialEq)]
pub struct Tensor<'a> {
    pub rows: u32,
    pub cols: u32,
    #[serde(borrow)]
    pub data: TensorData<'a>,
}

impl<'a> Tensor<'a> {
    pub fn dtype(&self) -> DType {
        match self.data {
            TensorData::F32(_) => DType::F32,
            TensorData::F16(_) => DType::F16,
            TensorData::I8 { .. } | TensorData::I8Rows4 { .. } => DType::I8,
        }
    }

    /// Number of elements, checked.
    pub fn numel(&self) -> Result<usize> {
        (self.rows as usize)
            .checked_mul(self.cols as usize)
            .ok_or(Error::SizeOverflow)
    }

    /// Bytes of weight data (values and scales).
    pub fn byte_len(&self) -> usize {
        match self.data {
            TensorData::F32(b) | TensorData::F16(b) => b.len(),
            TensorData::I8 { scales, values } | TensorData::I8Rows4 { scales, values } => {
                scales.len() + values.len()
            }
        }
    }

    /// Checks that the byte lengths match the shape.
    pub fn check_storage(&self) -> Result<()> {
        let n = self.numel()?;
        let ok = match self.data {
            TensorData::F32(b) => Some(b.len()) == n.checked_mul(4),
            TensorData::F16(b) => Some(b.len()) == n.checked_mul(2),
            TensorData::I8 { scales, values } => {
                values.len() == n && Some(scales.len()) == (self.rows as usize).checked_mul(4)
            }
            TensorData::I8Rows4 { scales, values } => {
                Some(values.len()) == rows4_len(self.rows as usize, self.cols as usize)
                    && Some(scales.len()) == (self.rows as usize).checked_mul(4)
            }
        };
        if ok {
            Ok(())
        } else {
            Err(Error::BadTensor("byte length does not match the shape"))
        }
    }

    /// Checks shape and storage.
    pub fn expect_shape(&self, rows: usize, cols: usize, what: &'static str) -> Result<()> {
        if self.rows as usize != rows || self.cols as usize != cols {
            return Err(Error::BadTensor(what));
        }
        self.check_storage()
    }

    /// Element `i` (row-major) as f32, or `None` when out of range. Slow: for set-up and
    /// host tools, not for kernels.
    pub fn get(&self, i: usize) -> Option<f32> {
        match self.data {
            TensorData::F32(b) => {
                let s = b.get(i.checked_mul(4)?..i.checked_mul(4)?.checked_add(4)?)?;
                Some(f32::from_le_bytes([s[0], s[1], s[2], s[3]]))
            }
            TensorData::F16(b) => {
                let s = b.get(i.checked_mul(2)?..i.checked_mul(2)?.checked_add(2)?)?;
                Some(half::f16::from_le_bytes([s[0], s[1]]).to_f32())
            }
            TensorData::I8 { scales, values } | TensorData::I8Rows4 { scales, values } => {
                let cols = self.cols as usize;
                if cols == 0 || i >= self.numel().ok()? {
                    return None;
                }
                let r = i / cols;
                let s = scales.get(r.checked_mul(4)?..r.checked_mul(4)?.checked_add(4)?)?;
                let scale = f32::from_le_bytes([s[0], s[1], s[2], s[3]]);
                let at = match self.data {
                    TensorData::I8Rows4 { .. } => rows4_index(cols, r, i % cols)?,
                    _ => i,
                };
                Some(*values.get(at)? as i8 as f32 * scale)
            }
        }
    }

    /// True when every element (and every scale) is finite.
    pub fn all_finite(&self) -> bool {
        let n = match self.numel() {
            Ok(n) => n,
            Err(_) => return false,
        };
        match self.data {
            TensorData::I8 { scales, .. } | TensorData::I8Rows4 { scales, .. } => scales
                .chunks_exact(4)
                .all(|s| f32::from_le_bytes([s[0], s[1], s[2], s[3]]).is_finite()),
            _ => (0..n).all(|i| self.get(i).is_some_and(f32::is_finite)),
        }
    }
}

#[cfg(feature = "alloc")]
mod owned {
    use super::*;
    use alloc::vec::Vec;

    /// A tensor with owned storage, made on the host by quantising f32 values.
    #[derive(Debug, Clone, PartialEq)]
    pub struct OwnedTensor {
        pub rows: u32,
        pub cols: u32,
        pub dtype: DType,
        /// Int8 only: `values` are in the [`TensorData::I8Rows4`] layout.
        pub rows4: bool,
        pub values: Vec<u8>,
        pub scales: Vec<u8>,
    }

    impl OwnedTensor {
        /// Stores `data` (row-major, `rows * cols` values) as `dtype`. Int8 uses symmetric
        /// per-row scales `max|row| / 127` (a zero row gets scale 0); a matrix of
        /// [`ROWS4_MIN_COLS`] columns or more is laid out as [`TensorData::I8Rows4`] (zero
        /// padding).
        pub fn quantize(rows: usize, cols: usize, data: &[f32], dtype: DType) -> Result<Self> {
            let n = rows.checked_mul(cols).ok_or(Error::SizeOverflow)?;
            if data.len() != n {
                return Err(Error::BadTensor("value count does not match the shape"));
            }
            let rows32 = u32::try_from(rows).map_err(|_| Error::SizeOverflow)?;
            let cols32 = u32::try_from(cols).map_err(|_| Error::SizeOverflow)?;
            let mut values = Vec::new();
            let mut scales = Vec::new();
            match dtype {
                DType::F32 => data
                    .iter()
                    .for_each(|v| values.extend_from_slice(&v.to_le_bytes())),
                DType::F16 => data.iter().for_each(|v| {
                    values.extend_from_slice(&half::f16::from_f32(*v).to_bits().to_le_bytes())
                }),
                DType::I8 => {
                    for r in 0..rows {
                        let row = &data[r * cols..(r + 1) * cols];
                        let max = row.iter().fold(0f32, |m, v| m.max(v.abs()));
                        let scale = max / 127.0;
                        scales.extend_from_slice(&scale.to_le_bytes());
                        for v in row {
                            let q = if scale > 0.0 {
                                (v / scale).round().clamp(-127.0, 127.0)
                            } else {
                                0.0
                            };
                            values.push(q as i8 as u8);
                        }
                    }
                }
            }
            let rows4 = dtype == DType::I8 && cols >= ROWS4_MIN_COLS;
            if rows4 {
                let mut interleaved =
                    alloc::vec![0u8; rows4_len(rows, cols).ok_or(Error::SizeOverflow)?];
                for (r, row) in values.chunks_exact(cols).enumerate() {
                    for (c, &v) in row.iter().enumerate() {
                        let at = rows4_index(cols, r, c).ok_or(Error::SizeOverflow)?;
                        interleaved[at] = v;
                    }
                }
                values = interleaved;
            }
            Ok(OwnedTensor {
                rows: rows32,
                cols: cols32,
                dtype,
                rows4,
                values,
                scales,
            })
        }

        /// A vector (`len x 1`) kept in f32 whatever the model's quantisation.
        pub fn vector(data: &[f32]) -> Result<Self> {
            Self::quantize(data.len(), 1, data, DType::F32)
        }

        /// The borrowed view that goes into a [`crate::Blob`].
        pub fn view(&self) -> Tensor<'_> {
            let data = match self.dtype {
                DType::F32 => TensorData::F32(&self.values),
                DType::F16 => TensorData::F16(&self.values),
                DType::I8 if self.rows4 => TensorData::I8Rows4 {
                    scales: &self.scales,
                    values: &self.values,
                },
                DType::I8 => TensorData::I8 {
                    scales: &self.scales,
                    values: &self.values,
                },
            };
            Tensor {
                rows: self.rows,
                cols: self.cols,
                data,
            }
        }
    }
}
#[cfg(feature = "alloc")]
pub use owned::OwnedTensor;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn f16_elements_read_as_their_values() {
        let halves: [u16; 5] = [0x3C00, 0xC000, 0x0001, 0x7BFF, 0x7E00];
        let bytes: heapless::Vec<u8, 10> = halves.iter().flat_map(|h| h.to_le_bytes()).collect();
        let t = Tensor {
            rows: 5,
            cols: 1,
            data: TensorData::F16(&bytes),
        };
        assert_eq!(t.get(0), Some(1.0));
        assert_eq!(t.get(1), Some(-2.0));
        assert_eq!(t.get(2), Some(5.960_464_5e-8), "the smallest subnormal");
        assert_eq!(t.get(3), Some(65504.0), "the largest half");
        assert!(t.get(4).is_some_and(f32::is_nan));
    }

    #[cfg(feature = "alloc")]
    #[test]
    fn interleaved_int8_reads_as_its_values_and_checks_its_length() {
        let (rows, cols) = (5, 70);
        let data: alloc::vec::Vec<f32> = (0..rows * cols)
            .map(|i| ((i * 37 % 101) as f32 - 50.0) / 7.0)
            .collect();
        let t = OwnedTensor::quantize(rows, cols, &data, DType::I8).unwrap();
        assert!(t.rows4);
        assert_eq!(
            t.values.len(),
            2 * 2 * 4 * ROWS4_PIECE,
            "two groups of two pieces"
        );
        let view = t.view();
        assert!(matches!(view.data, TensorData::I8Rows4 { .. }));
        view.check_storage().unwrap();
        for (i, &v) in data.iter().enumerate() {
            let scale = f32::from_le_bytes(t.scales[4 * (i / cols)..][..4].try_into().unwrap());
            // within half a quantisation step of the value
            assert!(
                (view.get(i).unwrap() - v).abs() <= 0.5 * scale * 1.0001,
                "{i}"
            );
        }
        assert_eq!(view.get(rows * cols), None);
        let short = Tensor {
            data: TensorData::I8Rows4 {
                scales: &t.scales,
                values: &t.values[1..],
            },
            ..view
        };
        assert!(short.check_storage().is_err());
        let narrow = OwnedTensor::quantize(2, ROWS4_MIN_COLS - 1, &data[..2 * 42], DType::I8);
        assert!(!narrow.unwrap().rows4);
    }

    #[test]
    fn get_out_of_range_is_none() {
        let t = Tensor {
            rows: 1,
            cols: 1,
            data: TensorData::F32(&[0, 0, 128, 63]),
        };
        assert_eq!(t.get(0), Some(1.0));
        assert_eq!(t.get(1), None);
        assert_eq!(t.get(usize::MAX), None);
    }
}
