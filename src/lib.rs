//! Host side of stylegestures: audio and BVH I/O, import of StyleGestures checkpoints,
//! export to the weight blob, and the functions behind the CLI.

pub mod audio;
pub mod bench;
pub mod bvh;
pub mod bvh_out;
pub mod dataset;
pub mod demo;
pub mod export;
pub mod features;
pub mod flow_params;
pub mod fsutil;
pub mod import;
pub mod import_model;
pub mod inspect;
pub mod likelihood;
pub mod npyio;
pub mod pose;
pub mod rotation;
pub mod synthesis;
pub mod torch_flow;
#[cfg(feature = "train")]
pub mod train;
#[cfg(feature = "train")]
pub mod training;
