//! Host side of stylegestures: audio and BVH I/O, import of StyleGestures checkpoints,
//! export to the weight blob, and the functions behind the CLI.

pub mod audio;
pub mod bvh;
pub mod import;
pub mod pose;
pub mod rotation;
pub mod export;
pub mod flow_params;
pub mod fsutil;
pub mod npyio;
pub mod torch_flow;
pub mod bench;
pub mod inspect;
pub mod synthesis;
pub mod bvh_out;
pub mod import_model;
pub mod features;
