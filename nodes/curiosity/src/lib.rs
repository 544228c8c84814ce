//! What the curiosity/changepoint node computes:
//!
//! - [`models`] and [`reactive`]: Reactive Exploration (docs/paper_setup.md section 4): the ICM,
//!   the reward model, RND, RIDE and NovelD, scored and trained once per rollout (the learner
//!   mixes their rewards into its own: `lifelong_learner::mix`);
//! - [`detector`] and [`bocpd`]: online changepoint detectors (Page-Hinkley by default, BOCPD as
//!   an option) over the models' prediction errors and over cheap statistics ([`stats`]) that
//!   reveal every kind of shift even under a random policy;
//! - [`curiosity_core`]: the node's core, per rollout: score, train, watch (no link, no file);
//! - [`evaluation`]: detection delay, false alarms and missed shifts against the true shifts.
#![warn(missing_docs)]

pub mod bocpd;
pub mod curiosity_core;
pub mod detector;
pub mod evaluation;
pub mod models;
pub mod reactive;
pub mod stats;

pub use curiosity_core::{CuriosityCore, CuriosityRow, Rollout, Scored, Signal};
pub use detector::{Detection, Detector, PageHinkley, PageHinkleyConfig};
pub use reactive::{Reactive, Transitions};
