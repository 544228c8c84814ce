//! The settings a researcher may turn while a run goes on: each is a ROS 2 parameter of the node
//! that uses it, named by its config path, checked as the config checks it.
//!
//! | parameter | node | runs |
//! |---|---|---|
//! | `algorithm.ent_coef` | learner | PPO |
//! | `algorithm.curiosity.alpha` | learner | PPO with curiosity |
//! | `algorithm.curiosity.beta` | learner | PPO with curiosity and a reward model |
//! | `changepoint.threshold` | curiosity | all |
//! | `changepoint.drift` | curiosity | Page-Hinkley |
//! | `changepoint.hazard` | curiosity | BOCPD |
//!
//! A node applies a change at its next rollout boundary and logs it with that step, so a resumed
//! run can apply it again at the same step.
//!
//! ```
//! use lifelong_config::live::{LiveSettings, Owner};
//! use lifelong_config::{ExperimentConfig, Overrides, load_str};
//!
//! let yaml = "world: {kind: jellybean}\nalgorithm: {preset: ppo_icm}\n";
//! let config = load_str(yaml, "x.yaml", "x", &Overrides::default()).unwrap();
//! let mut learner = LiveSettings::of(&config, Owner::Learner);
//! assert_eq!(learner.names(), ["algorithm.ent_coef", "algorithm.curiosity.alpha"]);
//! assert_eq!(learner.value("algorithm.curiosity.alpha"), Some(0.85));
//! assert!(learner.set("algorithm.curiosity.alpha", 0.5).is_ok());
//! assert_eq!(
//!     learner.set("algorithm.ent_coef", -1.0).unwrap_err(),
//!     "algorithm.ent_coef: found -1: expected a number in [0, 10]"
//! );
//! ```

use crate::algorithm::AlgorithmConfig;
use crate::experiment::{DetectorKind, ExperimentConfig};
use crate::yaml::Range;

/// The node a live setting belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Owner {
    /// The learner (PPO's loss, the reward mix).
    Learner,
    /// The curiosity/changepoint node (the detectors).
    Curiosity,
}

/// One live setting and its value now.
#[derive(Debug, Clone, PartialEq)]
pub struct LiveSetting {
    /// Its config path, which is also the ROS parameter's name.
    pub name: &'static str,
    /// What it must lie in.
    pub range: Range,
    /// Its value now.
    pub value: f64,
    /// What it is and when a change takes effect, for `ros2 param describe`.
    pub description: &'static str,
}

impl LiveSetting {
    /// The values it takes, in words, for `ros2 param describe`.
    pub fn constraints(&self) -> String {
        match self.name {
            ALPHA | BETA => format!(
                "{}, with algorithm.curiosity.alpha + algorithm.curiosity.beta at most 1",
                self.range.expected()
            ),
            _ => self.range.expected(),
        }
    }
}

/// The live settings of one node of a run, with their values now (none by default).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LiveSettings {
    settings: Vec<LiveSetting>,
}

/// `algorithm.ent_coef`.
pub const ENT_COEF: &str = "algorithm.ent_coef";
/// `algorithm.curiosity.alpha`.
pub const ALPHA: &str = "algorithm.curiosity.alpha";
/// `algorithm.curiosity.beta`.
pub const BETA: &str = "algorithm.curiosity.beta";
/// `changepoint.threshold`.
pub const THRESHOLD: &str = "changepoint.threshold";
/// `changepoint.drift`.
pub const DRIFT: &str = "changepoint.drift";
/// `changepoint.hazard`.
pub const HAZARD: &str = "changepoint.hazard";

impl LiveSettings {
    /// The live settings `owner` has in a run of `config`, at the config's values.
    pub fn of(config: &ExperimentConfig, owner: Owner) -> Self {
        let mut settings = Vec::new();
        let mut add = |name, range, value, description| {
            settings.push(LiveSetting {
                name,
                range,
                value,
                description,
            });
        };
        // Both nodes apply a change at the next rollout boundary (and log it in params.csv).
        match owner {
            Owner::Learner => {
                if let AlgorithmConfig::Ppo(p) = &config.algorithm.config {
                    add(
                        ENT_COEF,
                        crate::algorithm::COEFFICIENT,
                        p.ent_coef,
                        "PPO's entropy coefficient (SB3 ent_coef); a change applies from the next rollout",
                    );
                    if let Some(c) = &p.curiosity {
                        add(
                            ALPHA,
                            Range::Probability,
                            c.alpha,
                            "weight of the curiosity reward in the mixed reward (the extrinsic weight is 1 - alpha - beta); a change applies from the next rollout",
                        );
                        // Without a reward model at the start there is no r_r to weigh.
                        if c.beta > 0.0 {
                            add(
                                BETA,
                                Range::Probability,
                                c.beta,
                                "weight of the reward model's error in the mixed reward; a change applies from the next rollout",
                            );
                        }
                    }
                }
            }
            Owner::Curiosity => {
                let c = &config.changepoint;
                match c.detector {
                    DetectorKind::PageHinkley => {
                        add(
                            THRESHOLD,
                            c.threshold_range(),
                            c.threshold(),
                            "Page-Hinkley threshold (lambda) of every detector of this run; a change applies from the next rollout",
                        );
                        add(
                            DRIFT,
                            Range::NonNegative,
                            c.drift,
                            "Page-Hinkley drift (delta) of every detector of this run; a change applies from the next rollout",
                        );
                    }
                    DetectorKind::Bocpd => {
                        add(
                            THRESHOLD,
                            c.threshold_range(),
                            c.threshold(),
                            "BOCPD's detection threshold on the probability of a changepoint, for every detector of this run; a change applies from the next rollout",
                        );
                        add(
                            HAZARD,
                            Range::UnitOpen,
                            c.hazard,
                            "BOCPD's hazard rate (prior probability of a changepoint per evaluation); a change applies from the next rollout",
                        );
                    }
                }
            }
        }
        LiveSettings { settings }
    }

    /// The settings' names, in a fixed order.
    pub fn names(&self) -> Vec<&'static str> {
        self.settings.iter().map(|s| s.name).collect()
    }

    /// The settings.
    pub fn iter(&self) -> impl Iterator<Item = &LiveSetting> {
        self.settings.iter()
    }

    /// Whether there is none.
    pub fn is_empty(&self) -> bool {
        self.settings.is_empty()
    }

    /// The value of `name` now, if it is one of these settings.
    pub fn value(&self, name: &str) -> Option<f64> {
        self.settings
            .iter()
            .find(|s| s.name == name)
            .map(|s| s.value)
    }

    /// Why `value` cannot be given to `name` now, if it cannot: an unknown name, a value out of
    /// range, or alpha + beta above 1.
    pub fn check(&self, name: &str, value: f64) -> Result<(), String> {
        let Some(setting) = self.settings.iter().find(|s| s.name == name) else {
            return Err(format!(
                "{name}: not a live setting of this node: expected one of {}",
                self.names().join(", ")
            ));
        };
        if !setting.range.contains(value) {
            return Err(format!(
                "{name}: found {}: expected {}",
                crate::yaml::compact(value),
                setting.range.expected()
            ));
        }
        let other = match name {
            ALPHA => Some((BETA, self.value(BETA).unwrap_or(0.0))),
            BETA => Some((ALPHA, self.value(ALPHA).unwrap_or(0.0))),
            _ => None,
        };
        if let Some((other, weight)) = other
            && value + weight > 1.0
        {
            return Err(format!(
                "{name}: found {value}, with {other} at {weight}: expected the two to add up to at most 1 (the extrinsic weight is 1 - alpha - beta)"
            ));
        }
        Ok(())
    }

    /// Sets `name` to `value` if [`check`](Self::check) allows it; returns the old value.
    pub fn set(&mut self, name: &str, value: f64) -> Result<f64, String> {
        self.check(name, value)?;
        let s = self
            .settings
            .iter_mut()
            .find(|s| s.name == name)
            .expect("check found it");
        Ok(std::mem::replace(&mut s.value, value))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Overrides, load_str};

    fn config(yaml: &str) -> ExperimentConfig {
        load_str(yaml, "x.yaml", "x", &Overrides::default()).unwrap()
    }

    #[test]
    fn each_node_has_the_settings_its_run_uses() {
        let dqn = config("world: {kind: cartpole}\nalgorithm: {preset: dqn}\n");
        assert!(LiveSettings::of(&dqn, Owner::Learner).is_empty());
        let curiosity = LiveSettings::of(&dqn, Owner::Curiosity);
        assert_eq!(curiosity.names(), [THRESHOLD, DRIFT]);
        assert_eq!(curiosity.value(THRESHOLD), Some(10.0));
        assert_eq!(curiosity.value(DRIFT), Some(0.5));

        let bocpd = config(
            "world: {kind: jellybean}\nalgorithm: {preset: ppo_icm_rm}\nchangepoint: {detector: bocpd}\n",
        );
        let learner = LiveSettings::of(&bocpd, Owner::Learner);
        assert_eq!(learner.names(), [ENT_COEF, ALPHA, BETA]);
        let curiosity = LiveSettings::of(&bocpd, Owner::Curiosity);
        assert_eq!(curiosity.names(), [THRESHOLD, HAZARD]);
        assert_eq!(curiosity.value(THRESHOLD), Some(0.8));
        assert_eq!(curiosity.value(HAZARD), Some(1.0 / 250.0));
    }

    #[test]
    fn a_change_is_checked_as_the_config_checks_it() {
        let c = config(
            "world: {kind: jellybean}\nalgorithm: {preset: ppo_icm_rm}\nchangepoint: {detector: bocpd, threshold: 0.9}\n",
        );
        let mut learner = LiveSettings::of(&c, Owner::Learner);
        let (alpha, beta) = (learner.value(ALPHA).unwrap(), learner.value(BETA).unwrap());
        // The weights must leave room for the extrinsic reward, as in the config.
        let too_much = 1.0 - beta + 0.05;
        let refused = learner.set(ALPHA, too_much).unwrap_err();
        assert!(
            refused.contains("expected the two to add up to at most 1"),
            "{refused}"
        );
        assert_eq!(learner.value(ALPHA), Some(alpha));
        assert_eq!(learner.set(ALPHA, 0.5), Ok(alpha));
        assert_eq!(learner.value(ALPHA), Some(0.5));
        assert!(learner.set(ENT_COEF, f64::NAN).is_err());
        assert!(
            learner
                .set(HAZARD, 0.1)
                .unwrap_err()
                .contains("not a live setting")
        );

        let mut curiosity = LiveSettings::of(&c, Owner::Curiosity);
        assert_eq!(curiosity.value(THRESHOLD), Some(0.9));
        // BOCPD's threshold is a posterior mass.
        assert_eq!(
            curiosity.set(THRESHOLD, 1.5).unwrap_err(),
            "changepoint.threshold: found 1.5: expected a number in (0, 1)"
        );
        assert_eq!(curiosity.set(HAZARD, 0.01), Ok(1.0 / 250.0));
    }

    #[test]
    fn no_reward_model_at_the_start_means_no_beta_to_turn() {
        let c = config("world: {kind: jellybean}\nalgorithm: {preset: ppo_icm}\n");
        let learner = LiveSettings::of(&c, Owner::Learner);
        assert_eq!(learner.value(BETA), None);
        assert!(learner.check(BETA, 0.1).is_err());
    }
}
