//! Host side of stylegestures, for inference: audio and BVH I/O, import of StyleGestures
//! checkpoints, export to the weight blob, synthesis, evaluation, and the functions behind
//! the `stylegestures` CLI. No training stack: training (burn), the data set pipeline and
//! the synthetic demo speaker live in the `stylegestures-train` crate (`train/`), which
//! depends on this one, never the other way round.
//!
//! By topic:
//! * [`io`]: `.npy` arrays, atomic files, printing, progress bars;
//! * [`audio`]: WAV reading, resampling, the log-mel feature recipe;
//! * [`motion`]: BVH files, rotations, the pose feature layout, resampling, motion statistics,
//!   the GENEA measures and their plot, style features, drawing, the browser viewer;
//! * [`flow`]: the flow's parameters, the f64 likelihood, export and quantisation to the blob,
//!   synthesis and streaming, poses to BVH, inspect, bench, evaluate, style response;
//! * [`import`]: original PyTorch checkpoints (pickle, zip, hparams, state dict to flow, blob);
//! * [`cli`]: what the command lines share (handing training commands to their binary).
//!
//! What may use what (`tests/layering.rs` checks it): `io` and `cli` use nothing else of the
//! crate; `audio` uses `io` (atomic writes); `motion` uses `io` and `audio` (beats and sound
//! tracks); `flow` uses those
//! three; `import` uses `flow` (to build blobs), `motion` and `io`. The runtime and the
//! weight format (other crates) never use this one.

pub mod audio;
pub mod cli;
pub mod flow;
pub mod import;
pub mod io;
pub mod motion;
