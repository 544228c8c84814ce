//! The numerics the learner's networks and the curiosity models share, so that neither borrows
//! from the other: networks as functions of one flat parameter vector, PyTorch's and
//! Stable-Baselines3's initialisation, PyTorch's Adam with SB3's global-norm clip, the layers,
//! and the per-thread CPU setup. Pure: no transport, no files.
//!
//! - [`params`]: the flat vector and its layout, to burn tensors and back.
//! - [`init`]: orthogonal (SB3) and fan-in uniform (PyTorch's default) initialisation.
//! - [`adam`]: `torch.optim.Adam` and `clip_grad_norm_` over all parameters at once.
//! - [`layers`]: linear layers and the JellyBean im2col convolutions.
//! - [`math`]: log-softmax, shuffle, explained variance, mean.
//! - [`cpu`]: one rayon thread per node, flush-to-zero.
//! - [`kernel`]: which matrix-product kernel this machine runs, and a fingerprint of its bits.

pub mod adam;
pub mod cpu;
pub mod init;
pub mod kernel;
pub mod layers;
pub mod math;
pub mod params;

pub use adam::Adam;
pub use params::{ParamSpec, Params};
