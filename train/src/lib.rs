//! Training for stylegestures, kept apart so that synthesis builds without it: the data set
//! pipeline ([`dataset`]), the synthetic demo speaker ([`demo`]), the MoGlow flow on burn with
//! its optimiser, checkpoints and loop ([`train`]), and the glue behind the
//! `stylegestures-train` commands ([`training`]: train, export, held-out nll).
//!
//! Depends on the host crate `stylegestures` (BVH, audio, features, the blob export) and the
//! runtime; nothing depends on this crate but its own binary and tests.

pub mod dataset;
pub mod demo;
pub mod train;
#[cfg(feature = "trainer")]
pub mod training;
