//! Host side of stylegestures, for inference: audio and BVH I/O, import of StyleGestures
//! checkpoints, export to the weight blob, synthesis, evaluation, and the functions behind
//! the `stylegestures` CLI. No training stack: training (burn), the data set pipeline and
//! the synthetic demo speaker live in the `stylegestures-train` crate (`train/`), which
//! depends on this one, never the other way round.

pub mod audio;
pub mod bench;
pub mod bvh;
pub mod bvh_out;
pub mod evaluate;
pub mod export;
pub mod features;
pub mod flow_params;
pub mod fsutil;
pub mod genea;
pub mod handoff;
pub mod import;
pub mod import_model;
pub mod inspect;
pub mod likelihood;
pub mod linalg;
pub mod motion_stats;
pub mod npyio;
pub mod pose;
pub mod progress;
pub mod render;
pub mod rotation;
pub mod stdout;
pub mod stream;
pub mod synthesis;
pub mod torch_flow;
