//! Motion: BVH files ([`bvh`]), rotations ([`rotation`]), the pose feature layout
//! ([`pose`]), statistics ([`stats`]), the GENEA measures ([`genea`]) and their plot ([`plot`]), resampling to another
//! frame rate ([`resample`]), drawing ([`render`]) and the browser viewer ([`view`]). (A model's poses become BVH in `flow::to_bvh`, next to the model.)

pub mod bvh;

pub mod genea;
pub mod plot;
pub mod pose;
pub mod render;
pub mod resample;
pub mod root;
pub mod rotation;
pub mod stats;
pub mod style;
pub mod view;
