//! The learner's one loop, for every algorithm: send policy version 0, then for each rollout
//! learn (or, while a resumed run replays its logged actions, only rebuild), checkpoint at the
//! cadence and at the end, and send the next version. What differs between algorithms is an
//! [`Agent`] (SB3's split: one base loop, `train` per algorithm); where rollouts come from and
//! where policies, rows and checkpoints go is a [`LearnerPorts`] (the node's links and files, or
//! a test's vectors). Nothing here opens a link or a file.

use crate::checkpoint::CheckpointError;
use crate::nets::NetSpec;
use crate::policy::Selection;
use std::fmt::Display;

/// The transitions of one rollout: `n + 1` observations (before each step, then after the last),
/// `n` actions, rewards and soft-horizon ends. The ports check them against the run before the
/// learner sees them (observation length, action range, the acting version).
#[derive(Debug, Clone, Copy)]
pub struct RolloutRef<'a> {
    /// Step of the first transition.
    pub first_step: u64,
    /// `n + 1` observations, flat.
    pub obs: &'a [f32],
    /// `n` actions.
    pub actions: &'a [u32],
    /// `n` rewards.
    pub rewards: &'a [f32],
    /// `n` soft-horizon ends (1 = done for learning after this step).
    pub dones: &'a [u8],
    /// The policy version that acted.
    pub policy_version: u64,
    /// The run ends with this rollout.
    pub last: bool,
}

impl RolloutRef<'_> {
    /// Transitions in the rollout.
    pub fn len(&self) -> usize {
        self.actions.len()
    }

    /// Whether the rollout holds no transition.
    pub fn is_empty(&self) -> bool {
        self.actions.is_empty()
    }

    /// The step after the last transition.
    pub fn end_step(&self) -> u64 {
        self.first_step + self.len() as u64
    }
}

/// What a port hands the learner as a rollout (the message it received, kept whole).
pub trait AsRollout {
    /// The rollout's transitions.
    fn rollout(&self) -> RolloutRef<'_>;
}

/// The curiosity node's rewards for one rollout's transitions, checked at the port to be as many
/// as the rollout's.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct IntrinsicRewards {
    /// The state-model reward `r_s` of each transition.
    pub state: Vec<f32>,
    /// The reward-model reward `r_r` of each transition; empty without a reward model.
    pub reward: Vec<f32>,
}

/// What the actor acts with.
#[derive(Debug, Clone, PartialEq)]
pub enum AgentPolicy {
    /// Uniformly random actions from this seed.
    Random {
        /// Seed of the actor's sampling.
        seed: u64,
    },
    /// A network, its parameters and the rule that turns its outputs into actions.
    Net {
        /// The network.
        net: NetSpec,
        /// How actions are chosen.
        selection: Selection,
        /// The parameters, flat, in the network's layout.
        params: Vec<f32>,
        /// The actor computes SB3's MLP actor-critic with [`crate::mlp_by_hand::forward`]
        /// rather than burn (what the learner's `gradients: by_hand` evaluates with).
        by_hand: bool,
    },
}

/// `train.csv` as an agent writes it: its columns, and which column holds the step a row
/// belongs to (what a resumed run cuts the old file at).
#[derive(Debug, Clone, PartialEq)]
pub struct TrainColumns {
    /// The header.
    pub header: Vec<String>,
    /// The column of the row's step.
    pub step_column: &'static str,
    /// Whether a row at the resume step itself belongs to the checkpoint (DQN's rows are written
    /// at the step they end; PPO's and the random policy's at the step their rollout starts).
    pub keeps_row_at_resume_step: bool,
}

/// Where the learner's inputs come from and its outputs go: the node's links and files.
pub trait LearnerPorts {
    /// Why a port failed (a link closed, a message that does not fit the run, a full disk).
    type Error;
    /// A received rollout.
    type Rollout: AsRollout;
    /// The next rollout, acted by `version` (a rollout of another version is an error).
    fn next_rollout(&mut self, version: u64) -> Result<Self::Rollout, Self::Error>;
    /// The intrinsic rewards of `rollout`'s transitions (Reactive Exploration only).
    fn intrinsic(&mut self, rollout: &RolloutRef<'_>) -> Result<IntrinsicRewards, Self::Error>;
    /// Policy `version` for the actor; `None` while a resumed run replays its action log.
    fn send_policy(&mut self, version: u64, policy: Option<AgentPolicy>)
    -> Result<(), Self::Error>;
    /// A row of `train.csv`, in the agent's [`TrainColumns`].
    fn train_row(&mut self, row: &[&dyn Display]) -> Result<(), Self::Error>;
    /// Live statistics at `step` (best effort: a ROS topic, never an error).
    fn progress(&mut self, step: u64, metrics: &[(&str, f64)]);
    /// Stores the checkpoint of `step`, after the train rows before it are on disk.
    fn save_checkpoint(&mut self, checkpoint: &[u8], step: u64) -> Result<(), Self::Error>;
    /// The error for a checkpoint of `step` that the agent cannot load.
    fn unloadable_checkpoint(&self, step: u64, error: CheckpointError) -> Self::Error;
    /// The live settings (`lifelong_config::live`) to change before the rollout that starts at
    /// `step` is learned: what was asked for since the last rollout, and on resume what the
    /// logged run changed at this step. The port logs them; none by default.
    fn live_changes(&mut self, step: u64) -> Result<Vec<(String, f64)>, Self::Error> {
        let _ = step;
        Ok(Vec::new())
    }
}

/// Where in the learner's loop a rollout is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Update {
    /// The policy version that acted (and that the learner holds).
    pub version: u64,
    /// The rollout lies within a resumed run's replay: the checkpoint already holds what it
    /// taught, so the agent only rebuilds what the checkpoint does not hold (DQN's replay
    /// buffer, the reward mixer's running scales) and writes no row.
    pub replay: bool,
}

/// One learning algorithm behind the loop: random, PPO (with or without curiosity's rewards),
/// DQN and its ablations.
pub trait Agent {
    /// The columns of its `train.csv`.
    fn train_columns(&self) -> TrainColumns;
    /// Policy `version` as the actor needs it.
    fn policy(&self, version: u64) -> AgentPolicy;
    /// Takes in one rollout: learns from it (or rebuilds, see [`Update::replay`]), writing its
    /// train rows and live statistics through `ports`.
    fn learn<P: LearnerPorts>(
        &mut self,
        rollout: &RolloutRef<'_>,
        update: Update,
        ports: &mut P,
    ) -> Result<(), P::Error>;
    /// Its state, as bytes ([`crate::checkpoint`]).
    fn checkpoint(&self) -> Vec<u8>;
    /// Loads a checkpoint; says what was loaded, for the log.
    fn restore(&mut self, checkpoint: &[u8]) -> Result<String, CheckpointError>;
    /// The step a checkpoint taken after `rollout` is filed under.
    fn checkpoint_step(&self, rollout: &RolloutRef<'_>) -> u64 {
        rollout.end_step()
    }
    /// Changes a live setting (`lifelong_config::live`) from the next update on; says why not
    /// for one this agent does not have.
    fn retune(&mut self, name: &str, value: f64) -> Result<(), String> {
        let _ = value;
        Err(format!("{name}: not a live setting of this learner"))
    }
}

/// The run as the learner's loop needs it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Plan {
    /// Steps per rollout.
    pub rollout_steps: u64,
    /// Steps between checkpoints.
    pub checkpoint_interval: u64,
    /// A resumed run: the step of the checkpoint it starts from, and the checkpoint.
    pub resume: Option<(u64, Vec<u8>)>,
}

impl Plan {
    /// Whether a rollout ending at `end_step` is followed by a checkpoint: the first rollout end
    /// at or after each multiple of the checkpoint interval. (The env flushes its action log at
    /// the same ends, so a checkpoint never refers to actions not yet on disk.)
    pub fn is_checkpoint_boundary(&self, end_step: u64) -> bool {
        checkpoint_boundary(end_step, self.rollout_steps, self.checkpoint_interval)
    }

    /// Whether a rollout ending at `end_step` is one the resumed run replays.
    pub fn replays(&self, end_step: u64) -> bool {
        self.resume.as_ref().is_some_and(|(t, _)| end_step <= *t)
    }
}

/// [`Plan::is_checkpoint_boundary`] for nodes that have no plan (the env).
pub fn checkpoint_boundary(end_step: u64, rollout_steps: u64, interval: u64) -> bool {
    let n = rollout_steps.max(1);
    let every = interval.max(1);
    end_step.is_multiple_of(n) && end_step >= n && end_step / every > (end_step - n) / every
}

/// Runs the learner until the run's last rollout; returns the last policy version sent.
pub fn run<A: Agent, P: LearnerPorts>(
    agent: &mut A,
    ports: &mut P,
    plan: &Plan,
) -> Result<u64, P::Error> {
    if let Some((step, checkpoint)) = &plan.resume {
        let loaded = agent
            .restore(checkpoint)
            .map_err(|e| ports.unloadable_checkpoint(*step, e))?;
        tracing::info!(step, "resuming: {loaded}");
    }
    // The policy that acts from step `s` on is a replay while step `s + 1` is still replayed.
    let policy = |agent: &A, version: u64, from_step: u64| {
        (!plan.replays(from_step + 1)).then(|| agent.policy(version))
    };
    let mut version = 0;
    ports.send_policy(version, policy(agent, version, 0))?;
    loop {
        let received = ports.next_rollout(version)?;
        let rollout = received.rollout();
        let replay = plan.replays(rollout.end_step());
        for (name, value) in ports.live_changes(rollout.first_step)? {
            // The port checked the value against the run's settings; an agent that still has
            // no such setting changes nothing, and says so.
            if let Err(reason) = agent.retune(&name, value) {
                tracing::warn!("live setting not changed: {reason}");
            }
        }
        agent.learn(&rollout, Update { version, replay }, ports)?;
        if rollout.last {
            ports.save_checkpoint(&agent.checkpoint(), agent.checkpoint_step(&rollout))?;
            return Ok(version);
        }
        if !replay && plan.is_checkpoint_boundary(rollout.end_step()) {
            ports.save_checkpoint(&agent.checkpoint(), agent.checkpoint_step(&rollout))?;
        }
        version += 1;
        ports.send_policy(version, policy(agent, version, rollout.end_step()))?;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agents::RandomAgent;

    /// A rollout as a port would hand it over.
    struct Held {
        first_step: u64,
        obs: Vec<f32>,
        actions: Vec<u32>,
        rewards: Vec<f32>,
        dones: Vec<u8>,
        version: u64,
        last: bool,
    }

    impl AsRollout for Held {
        fn rollout(&self) -> RolloutRef<'_> {
            RolloutRef {
                first_step: self.first_step,
                obs: &self.obs,
                actions: &self.actions,
                rewards: &self.rewards,
                dones: &self.dones,
                policy_version: self.version,
                last: self.last,
            }
        }
    }

    /// Ports over vectors: rollouts of `n` steps up to `total`, each acted by the version asked
    /// for; what the loop sends is recorded.
    #[derive(Default)]
    struct Recorder {
        n: u64,
        total: u64,
        next_step: u64,
        /// (version, a replay?)
        policies: Vec<(u64, bool)>,
        rows: Vec<Vec<String>>,
        checkpoints: Vec<u64>,
        /// Live changes to hand out: (step, name, value).
        changes: Vec<(u64, String, f64)>,
    }

    impl LearnerPorts for Recorder {
        type Error = String;
        type Rollout = Held;
        fn next_rollout(&mut self, version: u64) -> Result<Held, String> {
            let first_step = self.next_step;
            let len = self.n.min(self.total - first_step) as usize;
            self.next_step += len as u64;
            Ok(Held {
                first_step,
                obs: vec![0.0; len + 1],
                actions: vec![0; len],
                rewards: (0..len).map(|i| i as f32).collect(),
                dones: vec![0; len],
                version,
                last: self.next_step == self.total,
            })
        }
        fn intrinsic(&mut self, _: &RolloutRef<'_>) -> Result<IntrinsicRewards, String> {
            Err("no curiosity here".into())
        }
        fn send_policy(&mut self, version: u64, p: Option<AgentPolicy>) -> Result<(), String> {
            self.policies.push((version, p.is_none()));
            Ok(())
        }
        fn train_row(&mut self, row: &[&dyn Display]) -> Result<(), String> {
            self.rows.push(row.iter().map(|c| c.to_string()).collect());
            Ok(())
        }
        fn progress(&mut self, _: u64, _: &[(&str, f64)]) {}
        fn save_checkpoint(&mut self, _: &[u8], step: u64) -> Result<(), String> {
            self.checkpoints.push(step);
            Ok(())
        }
        fn unloadable_checkpoint(&self, step: u64, e: CheckpointError) -> String {
            format!("{step}: {e}")
        }
        fn live_changes(&mut self, step: u64) -> Result<Vec<(String, f64)>, String> {
            Ok(self
                .changes
                .iter()
                .filter(|c| c.0 == step)
                .map(|c| (c.1.clone(), c.2))
                .collect())
        }
    }

    /// The random agent, with a log of the live changes it took and of how many it had taken
    /// when it learned each rollout.
    struct Tuned {
        inner: RandomAgent,
        retunes: Vec<(String, f64)>,
        learned: Vec<(u64, usize)>,
    }

    impl Agent for Tuned {
        fn train_columns(&self) -> TrainColumns {
            self.inner.train_columns()
        }
        fn policy(&self, version: u64) -> AgentPolicy {
            self.inner.policy(version)
        }
        fn learn<P: LearnerPorts>(
            &mut self,
            rollout: &RolloutRef<'_>,
            update: Update,
            ports: &mut P,
        ) -> Result<(), P::Error> {
            self.learned.push((rollout.first_step, self.retunes.len()));
            self.inner.learn(rollout, update, ports)
        }
        fn checkpoint(&self) -> Vec<u8> {
            self.inner.checkpoint()
        }
        fn restore(&mut self, checkpoint: &[u8]) -> Result<String, CheckpointError> {
            self.inner.restore(checkpoint)
        }
        fn retune(&mut self, name: &str, value: f64) -> Result<(), String> {
            if name == "refused" {
                return self.inner.retune(name, value);
            }
            self.retunes.push((name.to_string(), value));
            Ok(())
        }
    }

    fn recorder(n: u64, total: u64) -> Recorder {
        Recorder {
            n,
            total,
            ..Default::default()
        }
    }

    #[test]
    fn checkpoint_boundaries_by_hand() {
        // Rollouts of 2048, a checkpoint every 5000: the first rollout end at or past each
        // multiple of 5000, i.e. 6144 and 10240; never between, never a partial rollout.
        let ends: Vec<u64> = (1..=6)
            .map(|k| k * 2048)
            .filter(|&e| checkpoint_boundary(e, 2048, 5000))
            .collect();
        assert_eq!(ends, [6144, 10240]);
        assert!(!checkpoint_boundary(5000, 2048, 5000));
        assert!(
            checkpoint_boundary(2048, 2048, 1),
            "every rollout when the interval is 1"
        );
    }

    #[test]
    fn a_fresh_run_sends_a_version_per_rollout_and_checkpoints_at_the_cadence_and_the_end() {
        let mut ports = recorder(4, 12);
        let plan = Plan {
            rollout_steps: 4,
            checkpoint_interval: 8,
            resume: None,
        };
        let last = run(&mut RandomAgent::new(7), &mut ports, &plan).unwrap();
        assert_eq!(last, 2);
        assert_eq!(ports.policies, [(0, false), (1, false), (2, false)]);
        assert_eq!(ports.checkpoints, [8, 12]);
        // One row per rollout: version, first step, steps, mean of 0..4 = 1.5, no horizon end.
        let firsts: Vec<&str> = ports.rows.iter().map(|r| r[1].as_str()).collect();
        assert_eq!(firsts, ["0", "4", "8"]);
        assert_eq!(ports.rows[0], ["0", "0", "4", "1.5", "0"]);
    }

    #[test]
    fn a_resumed_run_replays_up_to_its_checkpoint_then_learns() {
        // Resumed from the checkpoint at 8: the rollouts ending at 4 and 8 are replayed (no
        // row, no checkpoint, the actor replays the log), the one from 8 is acted and learned.
        let mut ports = recorder(4, 12);
        let plan = Plan {
            rollout_steps: 4,
            checkpoint_interval: 8,
            resume: Some((8, crate::checkpoint::random_marker())),
        };
        run(&mut RandomAgent::new(7), &mut ports, &plan).unwrap();
        assert_eq!(ports.policies, [(0, true), (1, true), (2, false)]);
        assert_eq!(ports.checkpoints, [12]);
        assert_eq!(ports.rows.len(), 1);
        assert_eq!(ports.rows[0][1], "8");
    }

    #[test]
    fn a_checkpoint_the_agent_cannot_load_is_the_ports_error() {
        let mut ports = recorder(4, 12);
        let plan = Plan {
            rollout_steps: 4,
            checkpoint_interval: 8,
            resume: Some((8, b"not a checkpoint".to_vec())),
        };
        let e = run(&mut RandomAgent::new(7), &mut ports, &plan).unwrap_err();
        assert!(e.starts_with("8: not a lifelong checkpoint"), "{e}");
        assert!(
            ports.policies.is_empty(),
            "nothing sent before the checkpoint loads"
        );
    }

    #[test]
    fn a_live_change_reaches_the_agent_before_the_rollout_of_its_step() {
        let mut ports = recorder(4, 12);
        ports.changes = vec![
            (4, "algorithm.ent_coef".into(), 0.01),
            (4, "refused".into(), 1.0),
            (8, "algorithm.ent_coef".into(), 0.0),
        ];
        let plan = Plan {
            rollout_steps: 4,
            checkpoint_interval: 8,
            resume: None,
        };
        let mut agent = Tuned {
            inner: RandomAgent::new(7),
            retunes: Vec::new(),
            learned: Vec::new(),
        };
        run(&mut agent, &mut ports, &plan).unwrap();
        // The random agent has no live settings: its refusal changes nothing and stops nothing.
        assert!(RandomAgent::new(7).retune("refused", 1.0).is_err());
        assert_eq!(agent.learned, [(0, 0), (4, 1), (8, 2)]);
        assert_eq!(agent.retunes[1], ("algorithm.ent_coef".to_string(), 0.0));
    }
}
