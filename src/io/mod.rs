//! Files and terminals: `.npy` arrays ([`npy`]), atomic writes and name lists ([`files`]),
//! printing that survives a closed pipe ([`stdout`]), progress bars ([`progress`]), model
//! bytes at an aligned address ([`aligned`]).

pub mod aligned;
pub mod files;
pub mod npy;
pub mod progress;
pub mod stdout;
