//! Allocation-free, `no_std` StyleGestures synthesis: load a weight blob zero-copy, push
//! PCM audio or control frames in, get poses out, one frame at a time, with every buffer
//! in a caller-provided `&mut [f32]` arena.
#![no_std]
#![forbid(unsafe_code)]

mod error;
pub mod frontend;

pub use error::{Error, Result};
pub use stylegestures_weights as weights;
