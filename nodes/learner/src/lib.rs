//! The learning algorithms of lifelong: PPO and DQN with Stable-Baselines3's defaults, on burn's
//! `flex` backend (pure-Rust CPU).
//!
//! Pure libraries: no transport, no files. The learner node runs [`learning::run`] over one of
//! the [`agents`] with its links and files behind [`learning::LearnerPorts`]; the actor node
//! wraps the parameters it sends in a [`Policy`].
//!
//! - [`learning`]: the one learner loop (versions, replay on resume, checkpoint cadence) and the
//!   [`learning::Agent`] trait; [`agents`]: random, PPO (optionally on mixed rewards), DQN.
//! - [`mix`]: the reward PPO learns from under Reactive Exploration, optionally auto-balanced.
//! - [`math`]: the log-softmax, shuffle and explained variance the learner and curiosity share.
//! - [`nets`]: the JellyBean CNN (im2col), SB3's MlpPolicy, the Q-nets, SB3's initialisation.
//! - [`ppo`]: GAE with the soft horizon, the clipped loss, the update loop.
//! - [`dqn`] and [`replay`]: the replay ring (each observation stored once), epsilon schedules,
//!   Huber loss, target network.
//! - [`adam`]: PyTorch's Adam and the global gradient-norm clip SB3 uses (burn's clips per tensor).
//! - [`checkpoint`]: learner state to bytes and back.

pub mod adam;
pub mod agents;
pub mod checkpoint;
pub mod dqn;
pub mod init;
pub mod learning;
pub mod math;
pub mod mix;
pub mod nets;
pub mod params;
pub mod policy;
pub mod ppo;
pub mod replay;

pub use agents::{DqnAgent, PpoAgent, RandomAgent};
pub use burn;
pub use dqn::{Dqn, Epsilon};
pub use learning::{Agent, AgentPolicy, LearnerPorts, Plan, RolloutRef};
pub use mix::Mixer;
pub use nets::{Body, Head, InputScaling, NetSpec};
pub use params::Params;
pub use policy::{Policy, Selection};
pub use ppo::{Ppo, Rollout};
