//! The [`Agent`]s behind the learner's loop: the uniform-random baseline, PPO (optionally on
//! rewards mixed with curiosity's) and DQN. Each owns its algorithm's state and its train.csv
//! row; versions, replay and checkpoint cadence are the loop's ([`crate::learning`]).

use crate::checkpoint::{self, CheckpointError};
use crate::dqn::Dqn;
use crate::learning::{Agent, AgentPolicy, LearnerPorts, RolloutRef, TrainColumns, Update};
use crate::mix::Mixer;
use crate::nets::NetSpec;
use crate::policy::Selection;
use crate::ppo::Plasticity;
use crate::ppo::{Ppo, Rollout};
use lifelong_nn::math::mean_of;
use lifelong_numerics::rng::mix64;

/// Uniformly random actions, a fresh seed per version: the paper's floor. It learns nothing; its
/// train.csv row is the rollout's reward and horizon ends.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RandomAgent {
    seed: u64,
}

impl RandomAgent {
    /// Version `v` acts with seed `mix64(seed ^ v)`.
    pub fn new(seed: u64) -> Self {
        RandomAgent { seed }
    }
}

impl Agent for RandomAgent {
    fn train_columns(&self) -> TrainColumns {
        TrainColumns {
            header: [
                "policy_version",
                "first_step",
                "steps",
                "reward_mean",
                "horizon_ends",
            ]
            .map(String::from)
            .to_vec(),
            step_column: "first_step",
            keeps_row_at_resume_step: false,
        }
    }

    fn policy(&self, version: u64) -> AgentPolicy {
        AgentPolicy::Random {
            seed: mix64(self.seed ^ version),
        }
    }

    fn learn<P: LearnerPorts>(
        &mut self,
        r: &RolloutRef<'_>,
        update: Update,
        ports: &mut P,
    ) -> Result<(), P::Error> {
        if update.replay {
            return Ok(());
        }
        let mean = mean_of(r.rewards);
        let ends = r.dones.iter().filter(|&&d| d == 1).count();
        ports.train_row(&[&r.policy_version, &r.first_step, &r.len(), &mean, &ends])?;
        ports.progress(
            r.end_step(),
            &[
                ("rollout/reward_mean", mean),
                ("train/policy_version", update.version as f64),
            ],
        );
        Ok(())
    }

    fn checkpoint(&self) -> Vec<u8> {
        // No state: the checkpoint only marks where a resume may start.
        checkpoint::random_marker()
    }

    fn restore(&mut self, checkpoint: &[u8]) -> Result<String, CheckpointError> {
        checkpoint::verify(checkpoint)?;
        Ok("the random policy (no state)".into())
    }
}

/// PPO, one update per rollout; with Reactive Exploration it learns from the rewards of a
/// [`Mixer`] over the extrinsic and the curiosity node's rewards.
#[derive(Debug)]
pub struct PpoAgent {
    /// The algorithm's state.
    pub ppo: Ppo,
    mixer: Option<Mixer>,
}

impl PpoAgent {
    /// PPO alone (`mixer` `None`) or with curiosity's rewards mixed in.
    pub fn new(ppo: Ppo, mixer: Option<Mixer>) -> Self {
        PpoAgent { ppo, mixer }
    }
}

impl Agent for PpoAgent {
    fn train_columns(&self) -> TrainColumns {
        let mut header = vec![
            "policy_version",
            "first_step",
            "steps",
            "reward_mean",
            "policy_loss",
            "value_loss",
            "entropy_loss",
            "approx_kl",
            "clip_fraction",
            "grad_norm",
            "explained_variance",
            "gradient_steps",
        ];
        if self.mixer.is_some() {
            header.extend([
                "state_reward_mean",
                "model_reward_mean",
                "mixed_reward_mean",
            ]);
        }
        let mut header: Vec<String> = header.into_iter().map(String::from).collect();
        if self.ppo.diagnoses() {
            header.extend(Plasticity::columns(&self.ppo.weight_names()));
        }
        TrainColumns {
            header,
            step_column: "first_step",
            keeps_row_at_resume_step: false,
        }
    }

    fn policy(&self, _version: u64) -> AgentPolicy {
        AgentPolicy::Net {
            net: self.ppo.net,
            selection: Selection::Sample,
            params: self.ppo.params.values.clone(),
            by_hand: self.ppo.by_hand(),
        }
    }

    fn learn<P: LearnerPorts>(
        &mut self,
        r: &RolloutRef<'_>,
        update: Update,
        ports: &mut P,
    ) -> Result<(), P::Error> {
        // The last rollout of a run is not learned from: no policy would act on the result.
        if r.last {
            return Ok(());
        }
        // Values and log-probabilities need no rewards: computed while the curiosity node
        // scores the rollout.
        let extrinsic = Rollout {
            first_step: r.first_step,
            obs: r.obs,
            actions: r.actions,
            rewards: r.rewards,
            dones: r.dones,
        };
        let evaluated = (!update.replay).then(|| self.ppo.evaluate(&extrinsic));
        // The curiosity node scores every rollout but the last, replayed ones too (the mixer's
        // running scales are rebuilt on the way).
        let mixed = match &mut self.mixer {
            Some(m) => {
                let i = ports.intrinsic(r)?;
                let mixed = m.mix(r.rewards, &i.state, &i.reward);
                Some((i, mixed))
            }
            None => None,
        };
        let Some(evaluated) = evaluated else {
            return Ok(());
        };
        let mean = mean_of(r.rewards);
        let started = std::time::Instant::now();
        let s = self.ppo.learn_evaluated(
            &Rollout {
                rewards: mixed.as_ref().map_or(r.rewards, |(_, m)| m),
                ..extrinsic
            },
            evaluated,
        );
        let seconds = started.elapsed().as_secs_f64();
        let len = r.len();
        let mut row: Vec<&dyn std::fmt::Display> = vec![
            &r.policy_version,
            &r.first_step,
            &len,
            &mean,
            &s.policy_loss,
            &s.value_loss,
            &s.entropy_loss,
            &s.approx_kl,
            &s.clip_fraction,
            &s.grad_norm,
            &s.explained_variance,
            &s.gradient_steps,
        ];
        let means = mixed
            .as_ref()
            .map(|(i, m)| [mean_of(&i.state), mean_of(&i.reward), mean_of(m)]);
        if let Some(means) = &means {
            row.extend(means.iter().map(|m| m as &dyn std::fmt::Display));
        }
        let health = s.plasticity.as_ref().map(Plasticity::values);
        if let Some(values) = &health {
            row.extend(values.iter().map(|v| v as &dyn std::fmt::Display));
        }
        ports.train_row(&row)?;
        ports.progress(
            r.end_step(),
            &[
                ("rollout/reward_mean", mean),
                ("train/policy_version", (update.version + 1) as f64),
                ("train/value_loss", s.value_loss),
                ("train/approx_kl", s.approx_kl),
                // Wall time stays out of train.csv, which is a pure function of config and seed.
                ("time/update_seconds", seconds),
            ],
        );
        Ok(())
    }

    fn checkpoint(&self) -> Vec<u8> {
        checkpoint::save_ppo(&self.ppo)
    }

    fn restore(&mut self, checkpoint: &[u8]) -> Result<String, CheckpointError> {
        checkpoint::load_ppo(&mut self.ppo, checkpoint)?;
        Ok(format!("PPO after {} updates", self.ppo.updates))
    }

    fn retune(&mut self, name: &str, value: f64) -> Result<(), String> {
        use lifelong_config::live::{ALPHA, BETA, ENT_COEF};
        match (name, self.mixer.as_mut()) {
            (ENT_COEF, _) => self.ppo.config.ent_coef = value,
            (ALPHA, Some(m)) => m.alpha = value,
            (BETA, Some(m)) => m.beta = value,
            _ => return Err(format!("{name}: not a live setting of this PPO learner")),
        }
        Ok(())
    }
}

/// DQN: each rollout (`train_freq` steps) goes into the replay buffer step by step, training on
/// SB3's schedule; a train.csv row every `metrics_interval` environment steps averages the
/// gradient steps since the last.
#[derive(Debug)]
pub struct DqnAgent {
    /// The algorithm's state.
    pub dqn: Dqn,
    selection: Selection,
    metrics_interval: u64,
    window: Window,
}

/// Sums of the gradient steps' statistics since the last train.csv row.
#[derive(Debug, Clone, Copy, Default)]
struct Window {
    loss: f64,
    q: f64,
    norm: f64,
    n: u64,
}

impl DqnAgent {
    /// DQN acting by `selection`, a train.csv row every `metrics_interval` steps.
    pub fn new(dqn: Dqn, selection: Selection, metrics_interval: u64) -> Self {
        DqnAgent {
            dqn,
            selection,
            metrics_interval: metrics_interval.max(1),
            window: Window::default(),
        }
    }

    fn epsilon(&self, t: u64) -> f64 {
        match self.selection {
            Selection::EpsilonGreedy { epsilon, .. } => epsilon.at(t),
            _ => f64::NAN,
        }
    }

    /// The network the agent learns.
    pub fn net(&self) -> NetSpec {
        self.dqn.net
    }

    /// Takes in a rollout's transitions one by one (training on SB3's schedule, or under a
    /// replay only refilling the buffer) and returns the train.csv rows that fell due. Not
    /// generic over the ports, so this per-step loop is compiled (and optimised) here.
    pub fn take_in(&mut self, r: &RolloutRef<'_>, replay: bool) -> Vec<DqnRow> {
        let obs_len = self.dqn.net.obs_len();
        if !self.dqn.replay.started() {
            self.dqn.start(&r.obs[..obs_len]);
        }
        let mut rows = Vec::new();
        for i in 0..r.len() {
            let next = &r.obs[(i + 1) * obs_len..(i + 2) * obs_len];
            let (action, reward, done) = (r.actions[i], r.rewards[i], r.dones[i] == 1);
            if replay {
                // Rebuilds the replay buffer, which the checkpoint does not hold; the steps,
                // weights and optimiser come from the checkpoint. (Under prioritised replay
                // the priorities restart at the maximum: not exact.)
                self.dqn.push(action, reward, done, next);
                continue;
            }
            if let Some(s) = self.dqn.observe(action, reward, done, next) {
                let w = &mut self.window;
                w.loss += s.loss;
                w.q += s.q_mean;
                w.norm += s.grad_norm;
                w.n += 1;
            }
            if self.dqn.steps.is_multiple_of(self.metrics_interval) {
                let w = std::mem::take(&mut self.window);
                let k = w.n.max(1) as f64;
                rows.push(DqnRow {
                    step: self.dqn.steps,
                    gradient_steps: self.dqn.updates,
                    loss: w.loss / k,
                    q_mean: w.q / k,
                    grad_norm: w.norm / k,
                    epsilon: self.epsilon(self.dqn.steps),
                    replay_size: self.dqn.replay.len(),
                });
            }
        }
        rows
    }
}

/// A train.csv row of DQN: the means over the gradient steps of one `metrics_interval`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DqnRow {
    /// Environment steps so far.
    pub step: u64,
    /// Gradient steps so far.
    pub gradient_steps: u64,
    /// Mean Huber loss.
    pub loss: f64,
    /// Mean Q of the chosen actions.
    pub q_mean: f64,
    /// Mean gradient norm before clipping.
    pub grad_norm: f64,
    /// Epsilon at `step` (NaN when actions are not epsilon-greedy).
    pub epsilon: f64,
    /// Transitions in the replay buffer.
    pub replay_size: usize,
}

impl Agent for DqnAgent {
    fn train_columns(&self) -> TrainColumns {
        TrainColumns {
            header: [
                "step",
                "gradient_steps",
                "loss",
                "q_mean",
                "grad_norm",
                "epsilon",
                "replay_size",
            ]
            .map(String::from)
            .to_vec(),
            step_column: "step",
            keeps_row_at_resume_step: true,
        }
    }

    fn policy(&self, _version: u64) -> AgentPolicy {
        // Before learning starts the weights do not change; the actor still gets each version
        // so it never wonders whether it is behind.
        AgentPolicy::Net {
            net: self.dqn.net,
            selection: self.selection,
            params: self.dqn.params.values.clone(),
            by_hand: false,
        }
    }

    fn learn<P: LearnerPorts>(
        &mut self,
        r: &RolloutRef<'_>,
        update: Update,
        ports: &mut P,
    ) -> Result<(), P::Error> {
        for row in self.take_in(r, update.replay) {
            ports.train_row(&[
                &row.step,
                &row.gradient_steps,
                &row.loss,
                &row.q_mean,
                &row.grad_norm,
                &row.epsilon,
                &row.replay_size,
            ])?;
            ports.progress(
                row.step,
                &[
                    ("train/loss", row.loss),
                    ("train/q_mean", row.q_mean),
                    ("rollout/exploration_rate", row.epsilon),
                ],
            );
        }
        Ok(())
    }

    fn checkpoint(&self) -> Vec<u8> {
        checkpoint::save_dqn(&self.dqn)
    }

    fn restore(&mut self, checkpoint: &[u8]) -> Result<String, CheckpointError> {
        checkpoint::load_dqn(&mut self.dqn, checkpoint)?;
        Ok(format!("DQN after {} gradient steps", self.dqn.updates))
    }

    /// DQN files its checkpoints under its own step count (exact when the checkpoint interval
    /// is a multiple of metrics_interval, the default: no train.csv window is open then).
    fn checkpoint_step(&self, _rollout: &RolloutRef<'_>) -> u64 {
        self.dqn.steps
    }
}
