//! Import of original StyleGestures (PyTorch) checkpoints and hparams, without Python.
//!
//! * [`pickle`]: a small non-executing pickle reader producing a [`pickle::Value`] tree.
//! * [`torch`]: `torch.save` zip checkpoints -> [`StateDict`] of `f32` tensors.
//! * [`hparams`]: the StyleGestures hparams JSON -> [`Hparams`].
//! * [`state_dict`]: a state dict's tensors -> the flow's parameters.
//! * [`to_blob`]: a checkpoint and its hparams -> a weight blob (`import-torch`).

pub mod hparams;
pub mod pickle;
pub mod state_dict;
pub mod to_blob;
pub mod torch;

pub use hparams::{Distribution, Hparams, NetworkModel};
pub use pickle::{PickleError, Value as PickleValue};
pub use torch::{load_state_dict, load_state_dict_from_bytes, StateDict, TorchTensor};
