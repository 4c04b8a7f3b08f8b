//! Allocation-free, `no_std` StyleGestures synthesis: load a weight blob zero-copy, push
//! PCM audio or control frames in, get poses out, one frame at a time, with every buffer
//! in a caller-provided `&mut [f32]` arena.
//!
//! Where things are: [`Model`] (`model.rs`: the blob's tensors bound to sizes checked with
//! checked arithmetic), [`Synthesizer`] (`synth.rs`: the per-frame loop and the stream's life
//! cycle), [`frontend`] (PCM to log-mel: filterbank, sample history and padding, the stream),
//! `flow.rs` (the reverse flow steps), `rnn.rs` (LSTM/GRU state), `linear.rs` (weight-type
//! dispatch to the kernels), `arena.rs` (carving the caller's arena), `math.rs` (libm scalar
//! maths), [`rng`] (the PCG32 latent sampler), [`Error`].
//!
//! Depends on the weight format (`stylegestures-weights`) and the kernels
//! (`stylegestures-kernels`), plus libm, bytemuck and half; the host crate, the training crate and the Cortex-M
//! firmware use it. It never panics on any input and holds no `unsafe` (kernels do).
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
pub use synth::{PoseFrame, Synthesizer, WARM_UP_FRAMES};
