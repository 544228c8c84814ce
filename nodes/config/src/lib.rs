//! Experiment configs: YAML files in `launch_configs/` naming a world, its shifts with their
//! schedules, an algorithm (a preset, optionally with overrides), seeds, the step budget, the
//! output directory and the transport. [`load_file`] checks everything and reports every problem
//! at once, each with its file, line, column, field path and what was expected.
//!
//! ```
//! use lifelong_config::{ConfigError, Overrides, load_str};
//!
//! let yaml = "
//! world: {kind: jellybean}
//! shifts:
//!   - kind: rotation
//!     degrees: 45
//!     schedule: {kind: toggle, period: -5}
//! algorithm: {preset: ppo_icm, curiosity: {alpha: 0.9, beta: 0.2}}
//! ";
//! let Err(ConfigError::Invalid(problems)) = load_str(yaml, "x.yaml", "x", &Overrides::default()) else { panic!() };
//! let messages: Vec<String> = problems.iter().map(|p| p.to_string()).collect();
//! assert_eq!(messages, [
//!     "x.yaml:5:14: shifts[0].degrees: rotation of 45 degrees: expected a multiple of 90 (..., -90, 0, 90, 180, 270, ...)",
//!     "x.yaml:6:38: shifts[0].schedule.period: found the integer -5: expected a whole number >= 1",
//!     "x.yaml:7:12: algorithm: curiosity.alpha + curiosity.beta is 0.9 + 0.2 = 1.1: expected at most 1 (the extrinsic weight is 1 - alpha - beta)",
//! ]);
//! ```
#![warn(missing_docs)]

pub mod algorithm;
mod experiment;
pub mod fidelity;
pub mod figure;
pub mod live;
pub mod presets;
pub mod settings;
pub mod yaml;

pub use algorithm::AlgorithmConfig;
pub use experiment::{
    Algorithm, ChangepointConfig, ConfigError, DetectorKind, ExperimentConfig, LinkMedia,
    LinkMedium, LinkSetting, Overrides, RosConfig, StepSettings, TransportMode, load_file,
    load_str,
};
pub use fidelity::Fidelity;
pub use yaml::Problem;
