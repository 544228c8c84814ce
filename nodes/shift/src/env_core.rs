//! The environment node's core: a shifted world stepped for a run of known length, the shift
//! events that count (a state computed for the step after the last one never acts), and the
//! rows of `metrics.csv`. It opens no link and no file: the node shell and `lifelong walk` step
//! it and write what it returns, so both write the same metrics.

use crate::driver::{ShiftedEnv, Transition, WorldMismatch};
use crate::plan::{InjectError, ShiftEvent, ShiftPlan};
use lifelong_env::{Env, EnvError, StepOutcome};
use lifelong_msgs as msgs;
use lifelong_rundir::{CsvWriter, RunDirError, files};

/// One row of `metrics.csv`: the rewards of a window of steps and the world's state at its end.
#[derive(Debug, Clone, PartialEq)]
pub struct MetricsRow {
    /// Steps done at the end of the window.
    pub step: u64,
    /// Sum of the window's rewards.
    pub reward_sum: f64,
    /// Mean reward per step of the window.
    pub reward_mean: f64,
    /// What the world adds.
    pub world: WorldMetrics,
}

/// The columns of a metrics row that depend on the world.
#[derive(Debug, Clone, PartialEq)]
pub enum WorldMetrics {
    /// JellyBean: items collected in the window, and the reward weight in force after it
    /// (1 as configured, -1 inverted, between them during a gradual inversion).
    JellyBean {
        /// Green items collected.
        bananas: u64,
        /// Red items collected.
        onions: u64,
        /// The reward weight of the next step.
        reward_weight: f64,
    },
    /// CartPole: pole resets so far and the physics in force after the window.
    CartPole {
        /// Times the pole fell and was set upright again, since step 0.
        pole_resets: u64,
        /// Cart mass (kg).
        cart_mass: f64,
        /// Half the pole's length (m).
        pole_half_length: f64,
        /// Force of a push (N).
        force_mag: f64,
    },
}

impl MetricsRow {
    /// Writes the row into a CSV made with [`EnvCore::metrics_header`].
    pub fn write(&self, csv: &mut CsvWriter) -> Result<(), RunDirError> {
        let (step, sum, mean) = (&self.step, &self.reward_sum, &self.reward_mean);
        match &self.world {
            WorldMetrics::JellyBean {
                bananas,
                onions,
                reward_weight,
            } => csv.row(&[step, sum, mean, bananas, onions, reward_weight]),
            WorldMetrics::CartPole {
                pole_resets,
                cart_mass,
                pole_half_length,
                force_mag,
            } => csv.row(&[
                step,
                sum,
                mean,
                pole_resets,
                cart_mass,
                pole_half_length,
                force_mag,
            ]),
        }
    }
}

/// Rewards and items since the last metrics row.
#[derive(Debug, Clone, Copy, Default)]
struct Window {
    steps: u64,
    reward: f64,
    bananas: u64,
    onions: u64,
}

impl Window {
    fn add(&mut self, outcome: &StepOutcome) {
        self.steps += 1;
        self.reward += outcome.reward;
        self.bananas += u64::from(outcome.bananas);
        self.onions += u64::from(outcome.onions);
    }
}

/// What one step gives.
#[derive(Debug, Clone, PartialEq)]
pub struct Stepped {
    /// The step's transition.
    pub transition: Transition,
    /// The metrics row that this step completes: every `metrics_interval` steps, and at the last
    /// step a row for the steps since the previous one.
    pub metrics: Option<MetricsRow>,
}

/// A [`ShiftedEnv`] stepped for a run of `total_steps`, with its metrics window and the shift
/// events waiting to be logged.
#[derive(Debug, Clone)]
pub struct EnvCore {
    world: ShiftedEnv,
    total_steps: u64,
    metrics_interval: u64,
    window: Window,
    reward_sum: f64,
    events: Vec<ShiftEvent>,
}

impl EnvCore {
    /// `env` under `plan` at step 0 (its events wait in [`EnvCore::take_events`]), for a run of
    /// `total_steps` with a metrics row every `metrics_interval` steps (0 counts as 1).
    pub fn new(
        env: Env,
        plan: ShiftPlan,
        soft_horizon: u64,
        total_steps: u64,
        metrics_interval: u64,
    ) -> Result<Self, WorldMismatch> {
        let mut events = Vec::new();
        let world = ShiftedEnv::new(env, plan, &mut events)?.with_soft_horizon(soft_horizon);
        events.retain(|e| e.step < total_steps);
        Ok(EnvCore {
            world,
            total_steps,
            metrics_interval: metrics_interval.max(1),
            window: Window::default(),
            reward_sum: 0.0,
            events,
        })
    }

    /// The columns of the metrics rows of this world.
    pub fn metrics_header(&self) -> &'static [&'static str] {
        match self.world.env() {
            Env::JellyBean(..) => &files::METRICS_JELLYBEAN,
            Env::CartPole(..) => &files::METRICS_CARTPOLE,
        }
    }

    /// The shifted world.
    pub fn world(&self) -> &ShiftedEnv {
        &self.world
    }

    /// Sum of every reward so far.
    pub fn reward_sum(&self) -> f64 {
        self.reward_sum
    }

    /// The observation before the next step.
    pub fn observe(&mut self, obs: &mut [f32]) {
        self.world.observe(obs);
    }

    /// Takes the next step with `action` and writes the next observation into `obs`. The shift
    /// events it brings wait in [`EnvCore::take_events`].
    pub fn step(&mut self, action: usize, obs: &mut [f32]) -> Result<Stepped, EnvError> {
        let transition = self.world.step(action, obs, &mut self.events)?;
        self.events.retain(|e| e.step < self.total_steps);
        self.reward_sum += transition.outcome.reward;
        self.window.add(&transition.outcome);
        let done = transition.step + 1;
        let metrics = (done.is_multiple_of(self.metrics_interval) || done == self.total_steps)
            .then(|| self.close_window(done));
        Ok(Stepped {
            transition,
            metrics,
        })
    }

    /// Whether shift events wait to be logged.
    pub fn has_events(&self) -> bool {
        !self.events.is_empty()
    }

    /// The shift events since the last call, in order.
    pub fn take_events(&mut self) -> Vec<ShiftEvent> {
        std::mem::take(&mut self.events)
    }

    /// Injects a command; the earliest step it can take effect is the one after the next
    /// ([`ShiftedEnv::inject`]).
    pub fn inject(&mut self, command: &msgs::ShiftCommand) -> Result<u64, InjectError> {
        self.world.inject(command)
    }

    fn close_window(&mut self, done: u64) -> MetricsRow {
        let w = std::mem::take(&mut self.window);
        let world = match self.world.env() {
            Env::JellyBean(..) => WorldMetrics::JellyBean {
                bananas: w.bananas,
                onions: w.onions,
                reward_weight: self.world.state().reward_weight(),
            },
            Env::CartPole(pole, _) => {
                let q = pole.params();
                WorldMetrics::CartPole {
                    pole_resets: pole.pole_resets(),
                    cart_mass: q.cart_mass,
                    pole_half_length: q.pole_half_length,
                    force_mag: q.force_mag,
                }
            }
        };
        MetricsRow {
            step: done,
            reward_sum: w.reward,
            reward_mean: w.reward / w.steps.max(1) as f64,
            world,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Schedule, ScheduledShift};
    use lifelong_env::WorldConfig;
    use lifelong_env::cartpole::CartPoleParams;
    use lifelong_env::jellybean::JellyBeanConfig;
    use lifelong_env::shift::ShiftKind;

    fn jellybean(total_steps: u64, interval: u64, shifts: Vec<ScheduledShift>) -> EnvCore {
        let plan = ShiftPlan::new(lifelong_env::WorldKind::JellyBean, shifts).unwrap();
        let env = Env::new(&WorldConfig::JellyBean(JellyBeanConfig::default()), 3).unwrap();
        EnvCore::new(env, plan, 10_000, total_steps, interval).unwrap()
    }

    fn inversion(period: u64) -> ScheduledShift {
        ScheduledShift {
            name: "reward_inversion".into(),
            kind: ShiftKind::RewardInversion,
            schedule: Schedule::Toggle { period },
        }
    }

    #[test]
    fn a_row_every_interval_and_a_short_one_at_the_end() {
        let mut core = jellybean(25, 10, Vec::new());
        let mut obs = vec![0.0; core.world().env().obs_len()];
        let mut rows = Vec::new();
        let mut rewards = Vec::new();
        for t in 0..25 {
            let s = core.step(t % 3, &mut obs).unwrap();
            rewards.push(s.transition.outcome.reward);
            rows.extend(s.metrics);
        }
        assert_eq!(
            rows.iter().map(|r| r.step).collect::<Vec<_>>(),
            [10, 20, 25]
        );
        // Each row is the sum of its own window, and the mean divides by that window's length.
        let last: f64 = rewards[20..].iter().sum();
        assert_eq!(rows[2].reward_sum, last);
        assert_eq!(rows[2].reward_mean, last / 5.0);
        let all: f64 = rows.iter().map(|r| r.reward_sum).sum();
        assert!((core.reward_sum() - all).abs() < 1e-12);
    }

    #[test]
    fn events_after_the_last_step_are_not_events() {
        // Inverted on [10, 20): the event at 20 would be for a step the run never takes.
        let mut core = jellybean(20, 1000, vec![inversion(10)]);
        assert!(!core.has_events(), "nothing happens at step 0");
        let mut obs = vec![0.0; core.world().env().obs_len()];
        let mut steps = Vec::new();
        for t in 0..20 {
            core.step(t % 3, &mut obs).unwrap();
            steps.extend(core.take_events().iter().map(|e| e.step));
        }
        assert_eq!(steps, [10]);
    }

    #[test]
    fn the_reward_weight_is_that_of_the_next_step() {
        let mut core = jellybean(30, 10, vec![inversion(10)]);
        let mut obs = vec![0.0; core.world().env().obs_len()];
        let weights: Vec<f64> = (0..30)
            .filter_map(|t| core.step(t % 3, &mut obs).unwrap().metrics)
            .map(|r| match r.world {
                WorldMetrics::JellyBean { reward_weight, .. } => reward_weight,
                WorldMetrics::CartPole { .. } => unreachable!("a JellyBean run"),
            })
            .collect();
        // After 10 steps the next step (10) is inverted, after 20 it is not, after 30 it is.
        assert_eq!(weights, [-1.0, 1.0, -1.0]);
    }

    #[test]
    fn cartpole_rows_carry_the_physics() {
        let params = CartPoleParams::default();
        let plan = ShiftPlan::new(lifelong_env::WorldKind::CartPole, Vec::new()).unwrap();
        let env = Env::new(&WorldConfig::CartPole(params), 1).unwrap();
        let mut core = EnvCore::new(env, plan, 10_000, 4, 2).unwrap();
        assert_eq!(core.metrics_header(), &files::METRICS_CARTPOLE);
        let mut obs = vec![0.0; core.world().env().obs_len()];
        let first = core.step(0, &mut obs).unwrap();
        assert_eq!(first.metrics, None);
        let second = core.step(1, &mut obs).unwrap();
        let row = second.metrics.unwrap();
        assert_eq!(row.step, 2);
        assert_eq!(
            row.reward_sum,
            first.transition.outcome.reward + second.transition.outcome.reward
        );
        assert_eq!(
            row.world,
            WorldMetrics::CartPole {
                pole_resets: 0,
                cart_mass: params.cart_mass,
                pole_half_length: params.pole_half_length,
                force_mag: params.force_mag,
            }
        );
    }
}
