//! Motion: BVH files ([`bvh`]), rotations ([`rotation`]), the pose feature layout
//! ([`pose`]), poses back to BVH ([`from_poses`]), statistics ([`stats`]), the GENEA
//! measures ([`genea`]) and drawing ([`render`]).

pub mod bvh;
pub mod from_poses;
pub mod genea;
pub mod pose;
pub mod render;
pub mod rotation;
pub mod stats;
