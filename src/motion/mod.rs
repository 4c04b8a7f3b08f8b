//! Motion: BVH files ([`bvh`]), rotations ([`rotation`]), the pose feature layout
//! ([`pose`]), statistics ([`stats`]), the GENEA measures ([`genea`]) and drawing
//! ([`render`]). (A model's poses become BVH in `flow::to_bvh`, next to the model.)

pub mod bvh;

pub mod genea;
pub mod pose;
pub mod render;
pub mod rotation;
pub mod stats;
