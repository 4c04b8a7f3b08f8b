//! The MoGlow flow on the host: its parameters ([`params`]), the independent f64 likelihood
//! ([`likelihood`], with [`linalg`]), export and quantisation to the weight blob ([`export`]),
//! synthesis and streaming through the runtime ([`synthesis`], [`stream`]), the poses as BVH
//! on the model's skeleton ([`to_bvh`]), and the commands
//! that describe, time and score a model ([`inspect`], [`bench`](mod@bench), [`evaluate`],
//! [`style_response`]).

pub mod bench;
pub mod evaluate;
pub mod export;
pub mod inspect;
pub mod likelihood;
pub mod linalg;
pub mod params;
pub mod stream;
pub mod style_response;
pub mod synthesis;
pub mod to_bvh;
