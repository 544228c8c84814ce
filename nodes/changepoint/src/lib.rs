//! Changepoints: finding them online, and scoring what was found.
//!
//! - [`detector`] and [`bocpd`]: online detectors over one stream each (Page-Hinkley by
//!   default, Bayesian online changepoint detection as an option), as a config chooses
//!   ([`Detector::new`]) and retunes live; the curiosity node runs one per component it watches
//!   (the models' prediction errors and the world's cheap statistics);
//! - [`scoring`]: detection delay, false alarms and missed shifts against the true shifts (a
//!   run's `detection.csv`).
//!
//! They know no model, world, link or file: samples in, detections out.
#![warn(missing_docs)]

pub mod bocpd;
pub mod detector;
pub mod scoring;

pub use detector::{Detection, Detector, PageHinkley, PageHinkleyConfig};
