//! The learning algorithms of lifelong: PPO and DQN with Stable-Baselines3's defaults, on burn's
//! `flex` backend (pure-Rust CPU).
//!
//! Pure libraries: no transport, no files. The learner node runs [`learning::run`] over one of
//! the [`agents`] with its links and files behind [`learning::LearnerPorts`]; the actor node
//! runs [`actor::ActorCore`], which wraps the parameters it is sent in a [`Policy`].
//!
//! - [`learning`]: the one learner loop (versions, replay on resume, checkpoint cadence) and the
//!   [`learning::Agent`] trait; [`agents`]: random, PPO (optionally on mixed rewards), DQN.
//! - [`mix`]: the reward PPO learns from under Reactive Exploration, optionally auto-balanced.
//! - [`nets`]: the JellyBean CNN, SB3's MlpPolicy, the Q-nets, with SB3's initialisation, on the
//!   shared layers, parameters, Adam and initialisation of [`lifelong_nn`].
//! - [`recurrent`]: PPO-LSTM's layer and where its state starts from zero.
//! - [`mlp_by_hand`]: SB3's MLP actor-critic and PPO's loss on it with the gradient written out
//!   (burn's autodiff checks it).
//! - [`ppo`]: GAE with the soft horizon, the clipped loss, the update loop; [`plasticity`]: the
//!   dormant units, feature rank and norms its updates report.
//! - [`dqn`] and [`replay`]: the replay ring (each observation stored once), epsilon schedules,
//!   Huber loss, target network.
//! - [`actor`]: the actor's core, which acts with the newest policy and collects the rollouts;
//!   [`messages`]: what actor and learner exchange with the environment and each other, and
//!   its link encoding.
//! - [`checkpoint`]: learner state to bytes and back; [`build`]: from an experiment config to
//!   the network, DQN's action selection, and what is refused by name.

pub mod actor;
pub mod agents;
pub mod build;
pub mod checkpoint;
pub mod dqn;
pub mod learning;
pub mod messages;
pub mod mix;
pub mod mlp_by_hand;
pub mod nets;
pub mod plasticity;
pub mod policy;
pub mod ppo;
pub mod recurrent;
pub mod replay;

pub use agents::{DqnAgent, PpoAgent, RandomAgent};
pub use burn;
pub use dqn::{Dqn, Epsilon};
pub use learning::{Agent, AgentPolicy, LearnerPorts, Plan, RolloutRef};
pub use lifelong_nn::Params;
pub use mix::Mixer;
pub use nets::{Body, Head, InputScaling, NetSpec};
pub use policy::{Policy, Selection};
pub use ppo::{Ppo, Rollout};
pub use recurrent::Memory;
