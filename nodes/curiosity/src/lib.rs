//! What the curiosity/changepoint node computes. Today: changepoint detection
//! ([`detector::PageHinkley`]) over per-rollout statistics that reveal every kind of shift even
//! under a random policy ([`stats`]). The ICM, reward model, RND, RIDE and NovelD come next
//! (issue 5) and feed the same detectors.
#![warn(missing_docs)]

pub mod detector;
pub mod stats;

pub use detector::{Detection, PageHinkley, PageHinkleyConfig};
