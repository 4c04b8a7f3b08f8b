//! Training of the MoGlow flow with burn (CPU `flex` backend).
//!
//! * [`model`]: the flow as burn modules ([`TrainFlow`]), conversions to and from
//!   [`FlowParams`](stylegestures::flow::params::FlowParams).
//! * [`init`]: random initial parameters (with the QR / LU of `stylegestures::flow::linalg`).
//! * [`optim`]: Adam, the Noam schedule, gradient clipping.
//! * [`config`]: [`TrainConfig`] (TOML or the StyleGestures hparams JSON).
//! * [`data`]: [`BatchSource`], the loop's data interface.
//! * [`checkpoint`]: the checkpoint file; [`run`]: the loop, evaluation and benchmark;
//!   `step`: one step's loss and gradients (whole batch or parallel chunks).

pub mod checkpoint;
pub mod config;
pub mod data;
pub mod init;
#[cfg(feature = "trainer")]
pub mod model;
#[cfg(feature = "trainer")]
pub mod optim;
#[cfg(feature = "trainer")]
pub mod run;
#[cfg(feature = "trainer")]
mod step;

pub use config::{Cell, InvConvInit, PriorKind, TrainConfig, TrainDevice};
pub use data::{
    apply_control_noise, apply_noise_floor, apply_pose_dropout, apply_pose_noise,
    apply_pose_offset_noise, mask_validation_batches, zero_control_window, BatchSource, NoiseFloor,
    RandomSource, TrainBatch, VALIDATION_MASK_SEED,
};
#[cfg(feature = "trainer")]
pub use model::TrainFlow;
#[cfg(feature = "trainer")]
pub use run::{
    bench_train_steps, load_run_params, mean_nll_of_batches, nll_of_params, train, train_device,
    TrainSummary,
};
