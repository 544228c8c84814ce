//! The learning algorithms of lifelong: PPO and DQN with Stable-Baselines3's defaults, on burn's
//! `flex` backend (pure-Rust CPU).
//!
//! Pure libraries: no transport, no files. The learner node feeds rollouts in and sends
//! [`Params`] out; the actor node wraps them in a [`Policy`].
//!
//! - [`nets`]: the JellyBean CNN (im2col), SB3's MlpPolicy, the Q-nets, SB3's initialisation.
//! - [`ppo`]: GAE with the soft horizon, the clipped loss, the update loop.
//! - [`dqn`] and [`replay`]: the replay ring (each observation stored once), epsilon schedules,
//!   Huber loss, target network.
//! - [`adam`]: PyTorch's Adam and the global gradient-norm clip SB3 uses (burn's clips per tensor).
//! - [`checkpoint`]: learner state to bytes and back.

pub mod adam;
pub mod checkpoint;
pub mod dqn;
pub mod init;
pub mod nets;
pub mod params;
pub mod policy;
pub mod ppo;
pub mod replay;

pub use burn;
pub use dqn::{Dqn, Epsilon};
pub use nets::{Body, Head, InputScaling, NetSpec};
pub use params::Params;
pub use policy::{Policy, Selection};
pub use ppo::{Ppo, Rollout};
