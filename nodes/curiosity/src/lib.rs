//! What the curiosity/changepoint node computes:
//!
//! - [`models`] and [`reactive`]: Reactive Exploration (docs/paper_setup.md section 4): the ICM,
//!   the reward model, RND, RIDE and NovelD, scored and trained once per rollout (the learner
//!   mixes their rewards into its own: `lifelong_learner::mix`);
//! - [`world_stats`]: cheap statistics of each world's transitions that reveal every kind of shift
//!   even under a random policy;
//! - [`curiosity_core`]: the node's core, per rollout: score, train, and watch the models'
//!   prediction errors and the statistics with `lifelong-changepoint`'s detectors (no link, no
//!   file).
#![warn(missing_docs)]

pub mod curiosity_core;
pub mod models;
pub mod reactive;
pub mod world_stats;

pub use curiosity_core::{CuriosityCore, CuriosityRow, Rollout, Scored, Signal};
pub use reactive::{Reactive, Transitions};
