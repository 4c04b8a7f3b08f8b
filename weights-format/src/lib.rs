//! The stylegestures weight blob: a postcard-encoded [`Blob`] followed by a CRC-32.
//!
//! Decoding is zero-copy (tensor data stay `&[u8]` slices of the input) and works without
//! an allocator. [`Blob::from_bytes`] checks magic, version and checksum, decodes, and then
//! validates every shape against the model dimensions with checked arithmetic, so that no
//! byte string makes it panic. Encoding (`Blob::to_vec`, [`OwnedTensor`]) needs `alloc`.
//!
//! Where things are: `schema.rs` (the blob's types, per format version), `tensor.rs` (typed
//! views of tensor bytes), `validate.rs` (shapes against dimensions), `align.rs` (aligned payloads, version 5), [`size`] (checked size
//! arithmetic), `crc.rs`, `error.rs`. Depends on postcard, serde, heapless and half only, and on no
//! other crate of the workspace; every other crate uses it.
#![no_std]
#![forbid(unsafe_code)]

#[cfg(feature = "alloc")]
extern crate alloc;

mod align;
mod crc;
mod error;
mod schema;
pub mod size;
mod tensor;
mod validate;

pub use align::{ALIGNED_SINCE_VERSION, PAYLOAD_ALIGN};
pub use crc::crc32;
pub use error::{Error, Result};
pub use schema::*;
#[cfg(feature = "alloc")]
pub use tensor::OwnedTensor;
pub use tensor::{rows4_index, rows4_len, DType, Tensor, TensorData, ROWS4_MIN_COLS, ROWS4_PIECE};
pub use validate::ModelSizes;
