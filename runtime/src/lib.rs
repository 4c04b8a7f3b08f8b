//! Allocation-free, `no_std` StyleGestures synthesis: load a weight blob zero-copy, push
//! PCM audio or control frames in, get poses out, one frame at a time, with every buffer
//! in a caller-provided `&mut [f32]` arena.
#![no_std]
#![forbid(unsafe_code)]

mod arena;
mod error;
mod flow;
pub mod frontend;
mod linear;
mod math;
mod model;
pub mod rng;
mod rnn;
mod synth;

pub use error::{Error, Result};
pub use model::Model;
pub use stylegestures_kernels::Kernels;
pub use stylegestures_weights as weights;
pub use synth::{PoseFrame, Synthesizer};
