//! The curiosity/changepoint node's core, per rollout:
//!
//! 1. with Reactive Exploration, [`CuriosityCore::score`]: the models score the rollout as they
//!    are (the intrinsic rewards the learner waits for) and each model's mean prediction error
//!    feeds a rise-only detector;
//! 2. [`CuriosityCore::train`]: the models learn from the rollout (while the learner updates the
//!    policy) and give the row of `curiosity.csv`;
//! 3. always, [`CuriosityCore::watch`]: the world's cheap statistics over windows of at least
//!    [`WINDOW`] steps feed two-sided detectors.
//!
//! It opens no link and no file: the node shell sends, writes and publishes what it returns.

use crate::reactive::{Losses, Reactive, Scores, Transitions};
use crate::world_stats::{RolloutView, WorldStats};
use lifelong_changepoint::{Detection, Detector};
use lifelong_config::ChangepointConfig;
use lifelong_nn::math::mean_of;
use lifelong_rundir::{CsvWriter, RunDirError};

/// Statistics are taken over windows of at least this many steps, whatever the rollout length
/// (DQN hands over 4 steps at a time).
pub const WINDOW: usize = 2048;

/// A rollout as the core reads it.
#[derive(Debug, Clone, Copy)]
pub struct Rollout<'a> {
    /// Step of the first transition.
    pub first_step: u64,
    /// `n + 1` observations and the `n` actions and rewards between them.
    pub view: RolloutView<'a>,
    /// The run ends with this rollout.
    pub last: bool,
}

impl Rollout<'_> {
    fn len(&self) -> usize {
        self.view.actions.len()
    }

    fn end_step(&self) -> u64 {
        self.first_step + self.len() as u64
    }

    fn transitions(&self) -> Transitions<'_> {
        Transitions {
            obs: self.view.obs,
            actions: self.view.actions,
            rewards: self.view.rewards,
        }
    }
}

/// One detector evaluation: a row of `detector_signals.csv`, and of `changepoints.csv` when it
/// detects.
#[derive(Debug, Clone, PartialEq)]
pub struct Signal {
    /// The step at the end of the rollout or window the value is of.
    pub step: u64,
    /// The detector's name.
    pub detector: &'static str,
    /// The watched component.
    pub component: String,
    /// The value fed.
    pub value: f64,
    /// What the detector made of it.
    pub detection: Detection,
}

/// What the models make of a rollout before they learn from it.
#[derive(Debug, Clone, PartialEq)]
pub struct Scored {
    /// Per-transition rewards and errors; the node may move the rewards out (to the learner)
    /// before [`CuriosityCore::train`], which reads only the means below and the predictions.
    pub scores: Scores,
    /// Mean state-model reward `r_s` of the rollout.
    pub state_reward_mean: f64,
    /// Mean reward-model reward `r_r` of the rollout.
    pub model_reward_mean: f64,
    /// The models' error signals, detected.
    pub signals: Vec<Signal>,
}

/// A row of `curiosity.csv` ([`CuriosityCore::curiosity_header`]).
#[derive(Debug, Clone, PartialEq)]
pub struct CuriosityRow {
    /// The step at the end of the rollout.
    pub step: u64,
    /// Its first step.
    pub first_step: u64,
    /// Its transitions.
    pub steps: usize,
    /// The mean prediction error of each model component.
    pub errors: Vec<f64>,
    /// Mean state-model reward `r_s`.
    pub state_reward_mean: f64,
    /// Mean reward-model reward `r_r`.
    pub model_reward_mean: f64,
    /// Training losses.
    pub losses: Losses,
    /// JellyBean with a reward model: what it expects a green and a red item to pay.
    pub items: Option<(f64, f64)>,
}

impl CuriosityRow {
    /// Writes the row.
    pub fn write(&self, csv: &mut CsvWriter) -> Result<(), RunDirError> {
        let mut row: Vec<&dyn std::fmt::Display> = vec![&self.step, &self.first_step, &self.steps];
        row.extend(self.errors.iter().map(|v| v as &dyn std::fmt::Display));
        let l = &self.losses;
        row.extend([
            &self.state_reward_mean as &dyn std::fmt::Display,
            &self.model_reward_mean,
            &l.forward,
            &l.inverse,
            &l.rnd,
            &l.reward,
        ]);
        if let Some((green, red)) = &self.items {
            row.extend([green as &dyn std::fmt::Display, red]);
        }
        csv.row(&row)
    }
}

struct Models {
    reactive: Reactive,
    detectors: Vec<Detector>,
    components: Vec<String>,
}

/// The steps gathered until a window is long enough.
struct Window {
    first_step: u64,
    obs_len: usize,
    obs: Vec<f32>,
    actions: Vec<u32>,
    rewards: Vec<f32>,
    last: bool,
}

impl Window {
    fn of(r: &Rollout<'_>) -> Self {
        Window {
            first_step: r.first_step,
            obs_len: r.view.obs_len,
            obs: r.view.obs.to_vec(),
            actions: r.view.actions.to_vec(),
            rewards: r.view.rewards.to_vec(),
            last: r.last,
        }
    }

    /// Appends `r`, which starts from the observation the window ends with.
    fn extend(&mut self, r: &Rollout<'_>) {
        let obs = r.view.obs;
        self.obs
            .extend_from_slice(&obs[r.view.obs_len.min(obs.len())..]);
        self.actions.extend_from_slice(r.view.actions);
        self.rewards.extend_from_slice(r.view.rewards);
        self.last = r.last;
    }

    fn rollout(&self) -> Rollout<'_> {
        Rollout {
            first_step: self.first_step,
            view: RolloutView {
                obs: &self.obs,
                obs_len: self.obs_len,
                actions: &self.actions,
                rewards: &self.rewards,
            },
            last: self.last,
        }
    }
}

/// The detectors of a run, and with Reactive Exploration its curiosity models.
pub struct CuriosityCore {
    stats: Box<dyn WorldStats>,
    components: Vec<String>,
    detectors: Vec<Detector>,
    models: Option<Models>,
    window: Option<Window>,
}

impl CuriosityCore {
    /// Detectors as `changepoint` configures them on `stats`, and on the error signals of
    /// `reactive` when given.
    pub fn new(
        stats: Box<dyn WorldStats>,
        changepoint: &ChangepointConfig,
        reactive: Option<Reactive>,
    ) -> Self {
        let components = stats.components();
        let detectors = components
            .iter()
            .map(|_| Detector::new(changepoint, false))
            .collect();
        let models = reactive.map(|reactive| {
            let components = reactive.components();
            Models {
                detectors: components
                    .iter()
                    .map(|_| Detector::new(changepoint, true))
                    .collect(),
                components,
                reactive,
            }
        });
        CuriosityCore {
            stats,
            components,
            detectors,
            models,
            window: None,
        }
    }

    /// Changes a live setting of every detector (`lifelong_config::live`: the changepoint
    /// threshold, drift or hazard) from the next sample on.
    pub fn retune(&mut self, name: &str, value: f64) -> Result<(), String> {
        let models = self.models.iter_mut().flat_map(|m| m.detectors.iter_mut());
        for d in self.detectors.iter_mut().chain(models) {
            d.retune(name, value)?;
        }
        Ok(())
    }

    /// Whether the run has curiosity models.
    pub fn has_models(&self) -> bool {
        self.models.is_some()
    }

    /// The columns of `curiosity.csv`, for a run with curiosity models.
    pub fn curiosity_header(&self) -> Option<Vec<String>> {
        let m = self.models.as_ref()?;
        let mut header: Vec<String> = ["step", "first_step", "steps"].map(String::from).to_vec();
        header.extend(m.components.iter().cloned());
        header.extend(
            [
                "state_reward_mean",
                "model_reward_mean",
                "forward_loss",
                "inverse_loss",
                "rnd_loss",
                "reward_loss",
            ]
            .map(String::from),
        );
        if self.has_item_columns() {
            // What the reward model expects a green and a red item to pay (Figure 11).
            header.extend(
                ["reward_model/predicted_green", "reward_model/predicted_red"].map(String::from),
            );
        }
        Some(header)
    }

    fn has_item_columns(&self) -> bool {
        self.models
            .as_ref()
            .is_some_and(|m| m.reactive.reward_model.is_some())
            && self.stats.has_items()
    }

    /// Scores a rollout with the models as they are and detects on their errors; nothing
    /// without models or transitions.
    pub fn score(&mut self, r: &Rollout<'_>) -> Option<Scored> {
        let m = self.models.as_mut()?;
        if r.len() == 0 {
            return None;
        }
        let scores = m.reactive.score(&r.transitions());
        let step = r.end_step();
        let signals = scores
            .errors
            .iter()
            .zip(m.detectors.iter_mut())
            .map(|((component, value), detector)| Signal {
                step,
                detector: detector.name(),
                component: component.clone(),
                value: *value,
                detection: detector.update(*value),
            })
            .collect();
        Some(Scored {
            state_reward_mean: mean_of(&scores.state),
            model_reward_mean: mean_of(&scores.reward),
            scores,
            signals,
        })
    }

    /// Trains the models on the rollout that [`CuriosityCore::score`] scored.
    pub fn train(&mut self, r: &Rollout<'_>, scored: &Scored) -> Option<CuriosityRow> {
        let items = if self.has_item_columns() {
            self.stats.mean_by_item(&r.view, &scored.scores.predicted)
        } else {
            None
        };
        let m = self.models.as_mut()?;
        let started = std::time::Instant::now();
        let losses = m.reactive.train(&r.transitions());
        tracing::debug!(
            step = r.end_step(),
            "curiosity models trained in {:.3} s",
            started.elapsed().as_secs_f64()
        );
        let s = &scored.scores;
        Some(CuriosityRow {
            step: r.end_step(),
            first_step: r.first_step,
            steps: r.len(),
            errors: s.errors.iter().map(|(_, v)| *v).collect(),
            state_reward_mean: scored.state_reward_mean,
            model_reward_mean: scored.model_reward_mean,
            losses,
            items,
        })
    }

    /// Adds a rollout to the statistics' window; once the window holds [`WINDOW`] steps, or the
    /// run ends, its statistics feed the detectors. A value a window cannot give (NaN) is
    /// skipped.
    pub fn watch(&mut self, r: &Rollout<'_>) -> Vec<Signal> {
        match self.window.take() {
            // A rollout long enough on its own is read where it lies.
            None if r.len() >= WINDOW || r.last => self.evaluate(r),
            None => {
                self.window = Some(Window::of(r));
                Vec::new()
            }
            Some(mut w) => {
                w.extend(r);
                if w.actions.len() < WINDOW && !w.last {
                    self.window = Some(w);
                    return Vec::new();
                }
                self.evaluate(&w.rollout())
            }
        }
    }

    fn evaluate(&mut self, r: &Rollout<'_>) -> Vec<Signal> {
        if r.len() == 0 {
            return Vec::new();
        }
        let step = r.end_step();
        let values = self.stats.compute(&r.view);
        self.components
            .iter()
            .zip(&mut self.detectors)
            .zip(values)
            .filter(|(_, value)| value.is_finite())
            .map(|((component, detector), value)| Signal {
                step,
                detector: detector.name(),
                component: component.clone(),
                value,
                detection: detector.update(value),
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world_stats::CartPoleStats;
    use lifelong_env::cartpole::CartPoleParams;

    /// CartPole rollouts of `n` steps at rest: every observation zero, reward `reward`.
    struct Steps {
        obs: Vec<f32>,
        actions: Vec<u32>,
        rewards: Vec<f32>,
    }

    fn steps(n: usize, reward: f32) -> Steps {
        Steps {
            obs: vec![0.0; (n + 1) * 4],
            actions: vec![0; n],
            rewards: vec![reward; n],
        }
    }

    fn rollout(s: &Steps, first_step: u64, last: bool) -> Rollout<'_> {
        Rollout {
            first_step,
            view: RolloutView {
                obs: &s.obs,
                obs_len: 4,
                actions: &s.actions,
                rewards: &s.rewards,
            },
            last,
        }
    }

    fn cartpole() -> CuriosityCore {
        CuriosityCore::new(
            Box::new(CartPoleStats::new(CartPoleParams::default())),
            &ChangepointConfig::default(),
            None,
        )
    }

    #[test]
    fn short_rollouts_gather_into_windows_of_at_least_2048_steps() {
        let mut core = cartpole();
        let four = steps(4, 1.0);
        let mut at = Vec::new();
        for k in 0..1024u64 {
            let signals = core.watch(&rollout(&four, 4 * k, false));
            at.extend(signals.iter().map(|s| s.step));
            if !signals.is_empty() {
                let names: Vec<_> = signals.iter().map(|s| s.component.as_str()).collect();
                assert_eq!(names, ["reward_mean", "dynamics_model_error"]);
                assert_eq!(signals[0].value, 1.0, "the window's mean reward");
            }
        }
        // 512 rollouts of 4 fill a window: evaluated at steps 2048 and 4096.
        assert_eq!(at, [2048, 2048, 4096, 4096]);
    }

    #[test]
    fn the_last_rollout_closes_a_short_window_and_a_long_rollout_needs_none() {
        let mut core = cartpole();
        let long = steps(2048, 0.5);
        let signals = core.watch(&rollout(&long, 0, false));
        assert_eq!(signals.len(), 2);
        assert_eq!((signals[0].step, signals[0].value), (2048, 0.5));
        let short = steps(10, 1.0);
        assert!(core.watch(&rollout(&short, 2048, false)).is_empty());
        let signals = core.watch(&rollout(&short, 2058, true));
        assert_eq!((signals[0].step, signals[0].value), (2068, 1.0));
    }

    #[test]
    fn without_models_there_is_nothing_to_score_or_train() {
        let mut core = cartpole();
        assert!(!core.has_models());
        assert_eq!(core.curiosity_header(), None);
        let s = steps(8, 1.0);
        assert_eq!(core.score(&rollout(&s, 0, false)), None);
    }
}
