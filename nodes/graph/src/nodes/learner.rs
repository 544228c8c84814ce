//! The learner node's shell: rollouts in, policy versions out, `train.csv` and checkpoints
//! written; the loop is [`lifelong_learner::learning::run`] over the run's agent.

use super::wait;
use crate::fit::RunShape;
use crate::link_messages::{IntrinsicMsg, PolicyMsg, RolloutMsg};
use crate::links::Link;
use crate::links::NodeName;
use crate::live_settings::LiveKnobs;
use crate::node_context::{
    Csv, MaybePublisher, NodeContext, NodeError, let_readers_catch_up, topics,
};
use lifelong_bus::link::{Receiver, Sender};
use lifelong_bus::qos;
use lifelong_config::AlgorithmConfig;
use lifelong_env::WorldConfig;
use lifelong_learner::checkpoint;
use lifelong_learner::learning::{IntrinsicRewards, TrainColumns};
use lifelong_learner::replay::ObsStorage;
use lifelong_learner::{
    Agent, AgentPolicy, Dqn, DqnAgent, Mixer, Plan, Ppo, PpoAgent, RandomAgent, RolloutRef,
};
use lifelong_msgs as msgs;
use lifelong_rundir::checkpoints;
use lifelong_rundir::seal::{ActionDigest, Seal};
use lifelong_rundir::{CsvTable, files};

/// The learner node's links.
pub struct LearnerPorts {
    /// Rollouts in.
    pub rollouts: Box<dyn Receiver<RolloutMsg>>,
    /// Policies out.
    pub policy: Box<dyn Sender<PolicyMsg>>,
    /// Intrinsic rewards in from the curiosity node (runs with Reactive Exploration only).
    pub intrinsic: Option<Box<dyn Receiver<IntrinsicMsg>>>,
}

/// Serves the policy and learns from each rollout: the uniform-random baseline (`random`), PPO
/// (one update per rollout, on mixed rewards with curiosity) or DQN (rollouts of `train_freq`
/// steps into the replay buffer), each an agent behind the learner's one loop
/// ([`lifelong_learner::learning`]); PPO's network is recurrent under `lstm`. Writes
/// `train.csv`.
pub fn run_learner(ctx: &NodeContext, ports: LearnerPorts) -> Result<u64, NodeError> {
    let ros = ctx.ros_node(NodeName::Learner)?;
    let progress =
        MaybePublisher::<msgs::Progress>::new(&ros, topics::PROGRESS, qos::signal_writer())?;
    let knobs = LiveKnobs::new(ctx, NodeName::Learner, ros.clone())?;
    // Adam's moments decay into subnormal floats, which x86 computes many times slower.
    lifelong_nn::cpu::flush_subnormals();
    let spec = &ctx.spec;
    let net = lifelong_learner::build::net_for(&spec.config);
    let seed = learner_seed(ctx);
    let (resume, seal) = match resume_checkpoint(ctx)? {
        Some((step, bytes, seal)) => (Some((step, bytes)), seal),
        None => (None, None),
    };
    let plan = Plan {
        rollout_steps: spec.rollout_steps() as u64,
        checkpoint_interval: spec.config.steps.checkpoint_interval,
        resume,
    };
    let kept_rows = seal.map(|s| s.train_rows);
    match &spec.config.algorithm.config {
        AlgorithmConfig::Random => serve(
            ctx,
            ports,
            (progress, knobs),
            RandomAgent::new(seed),
            &plan,
            kept_rows,
        ),
        AlgorithmConfig::Ppo(p) => {
            let mixer = spec
                .config
                .curiosity()
                .map(|(c, _)| Mixer::new(c.alpha, c.beta, c.auto_balance));
            let ppo = Ppo::new(p.clone(), net, seed);
            serve(
                ctx,
                ports,
                (progress, knobs),
                PpoAgent::new(ppo, mixer),
                &plan,
                kept_rows,
            )
        }
        AlgorithmConfig::Dqn(d) => {
            let selection =
                lifelong_learner::build::dqn_selection(d, &spec.config, spec.total_steps);
            let storage = match spec.config.world {
                WorldConfig::JellyBean(_) => ObsStorage::U8,
                WorldConfig::CartPole(_) => ObsStorage::F32,
            };
            let dqn = Dqn::new(d.clone(), net, storage, seed);
            let agent = DqnAgent::new(dqn, selection, spec.config.steps.metrics_interval);
            serve(ctx, ports, (progress, knobs), agent, &plan, kept_rows)
        }
    }
}

/// Runs `agent` behind the learner's links and its `train.csv`.
fn serve<A: Agent>(
    ctx: &NodeContext,
    ports: LearnerPorts,
    (progress, knobs): (MaybePublisher<msgs::Progress>, LiveKnobs),
    mut agent: A,
    plan: &Plan,
    kept_rows: Option<u64>,
) -> Result<u64, NodeError> {
    let columns = agent.train_columns();
    let mut node = LearnerNode {
        ctx,
        fit: RunShape::of(&ctx.spec),
        train: train_csv(ctx, &columns, kept_rows)?,
        ports,
        progress,
        knobs,
        actions: ActionDigest::default(),
        config: ctx.spec.config.to_json(),
        train_step_column: columns
            .header
            .iter()
            .position(|h| h == columns.step_column)
            .unwrap_or(0),
        train_header: columns.header.clone(),
    };
    let last = lifelong_learner::learning::run(&mut agent, &mut node, plan)?;
    let_readers_catch_up(&[&node.progress]);
    Ok(last)
}

/// The learner's links and files behind the learner loop's ports.
struct LearnerNode<'a> {
    ctx: &'a NodeContext,
    fit: RunShape,
    ports: LearnerPorts,
    progress: MaybePublisher<msgs::Progress>,
    train: Csv,
    knobs: LiveKnobs,
    /// The actions of every rollout taken in, as the env's action log holds them: what each
    /// checkpoint's seal vouches for.
    actions: ActionDigest,
    /// The config the run learns under, for the seals.
    config: serde_json::Value,
    /// train.csv's columns, and which holds the step, for naming a quantity that diverged.
    train_header: Vec<String>,
    train_step_column: usize,
}

impl lifelong_learner::LearnerPorts for LearnerNode<'_> {
    type Error = NodeError;
    type Rollout = RolloutMsg;

    /// The next rollout, checked against the run before any of it is used.
    fn next_rollout(&mut self, version: u64) -> Result<RolloutMsg, NodeError> {
        let r = wait(self.ports.rollouts.as_mut(), self.ctx, Link::Rollouts)?;
        self.fit
            .rollout(&r)
            .map_err(|reason| NodeError::misfit(Link::Rollouts, reason))?;
        if r.policy_version != version {
            return Err(NodeError::misfit(
                Link::Rollouts,
                format!(
                    "rollout acted by policy version {} while the current one is {version}",
                    r.policy_version
                ),
            ));
        }
        let bytes: Vec<u8> = r.actions.iter().map(|&a| a.min(255) as u8).collect();
        self.actions.push(&bytes);
        Ok(r)
    }

    fn intrinsic(&mut self, r: &RolloutRef<'_>) -> Result<IntrinsicRewards, NodeError> {
        let Some(rx) = self.ports.intrinsic.as_mut() else {
            return Err(NodeError::Unsupported(
                "the learner of a run with curiosity has no intrinsic-reward link".into(),
            ));
        };
        let i = wait(rx.as_mut(), self.ctx, Link::Intrinsic)?;
        let fits = i.first_step == r.first_step
            && i.state.len() == r.len()
            && (i.reward.is_empty() || i.reward.len() == r.len());
        if !fits {
            return Err(NodeError::misfit(
                Link::Intrinsic,
                format!(
                    "intrinsic rewards for {} transitions ({} of the reward model) from step {} while the rollout has {} from step {}",
                    i.state.len(),
                    i.reward.len(),
                    i.first_step,
                    r.len(),
                    r.first_step
                ),
            ));
        }
        Ok(IntrinsicRewards {
            state: i.state,
            reward: i.reward,
        })
    }

    fn send_policy(&mut self, version: u64, policy: Option<AgentPolicy>) -> Result<(), NodeError> {
        Ok(self.ports.policy.send(&PolicyMsg { version, policy })?)
    }

    /// Writes the row, unless a number in it is NaN or infinite: then the learner has diverged,
    /// and the run stops as failed instead of training on (the row is not written, so train.csv
    /// holds finite numbers only).
    fn train_row(&mut self, row: &[&dyn std::fmt::Display]) -> Result<(), NodeError> {
        if let Some(what) = non_finite(row, &self.train_header, self.train_step_column) {
            return Err(NodeError::Diverged(format!(
                "{what}; {}",
                self.knobs.last_change()
            )));
        }
        Ok(self.train.row(row)?)
    }

    fn progress(&mut self, step: u64, metrics: &[(&str, f64)]) {
        publish_progress(self.ctx, &self.progress, step, metrics);
    }

    fn save_checkpoint(&mut self, checkpoint: &[u8], step: u64) -> Result<(), NodeError> {
        self.train.flush()?;
        let spec = &self.ctx.spec;
        let seal = Seal {
            step,
            seed: spec.seed,
            total_steps: spec.total_steps,
            config: self.config.clone(),
            actions: self.actions,
            train_rows: self.train.rows(),
        };
        checkpoints::save(&spec.run_dir, &seal.wrap(checkpoint), step)?;
        tracing::debug!(step, "checkpoint written");
        Ok(())
    }

    fn unloadable_checkpoint(&self, step: u64, e: checkpoint::CheckpointError) -> NodeError {
        NodeError::Unsupported(format!(
            "{}: {e}",
            checkpoints::checkpoint_path(&self.ctx.spec.run_dir, step).display()
        ))
    }

    fn live_changes(&mut self, step: u64) -> Result<Vec<(String, f64)>, NodeError> {
        self.knobs.at(step)
    }
}

/// The first field of a train.csv row that is NaN or infinite, in words (its column and the
/// row's step); `None` when every field is finite (or no number).
fn non_finite(
    row: &[&dyn std::fmt::Display],
    header: &[String],
    step_column: usize,
) -> Option<String> {
    row.iter().enumerate().find_map(|(i, field)| {
        let text = field.to_string();
        matches!(text.as_str(), "NaN" | "inf" | "-inf").then(|| {
            let column = header.get(i).map_or("?", String::as_str);
            let step = row
                .get(step_column)
                .map(|s| s.to_string())
                .unwrap_or_default();
            format!("train.csv's {column} is {text} in the update of the rollout at step {step}")
        })
    })
}

fn publish_progress(
    ctx: &NodeContext,
    out: &MaybePublisher<msgs::Progress>,
    step: u64,
    metrics: &[(&str, f64)],
) {
    out.publish(msgs::Progress {
        stamp: msgs::Time::from_step(step),
        run: ctx.spec.namespace.clone(),
        node: "learner".into(),
        step,
        metrics: metrics
            .iter()
            .map(|(name, value)| msgs::Metric {
                name: (*name).into(),
                value: *value,
            })
            .collect(),
    });
}

/// A resumed run's checkpoint: its step, the learner's bytes, and its seal (if it has one).
type ResumeFrom = (u64, Vec<u8>, Option<Seal>);

/// The checkpoint a resumed run starts from: the learner's bytes, and the seal around them (the
/// launcher checked it against the run directory before the nodes started).
fn resume_checkpoint(ctx: &NodeContext) -> Result<Option<ResumeFrom>, NodeError> {
    let Some(step) = ctx.spec.resume_step else {
        return Ok(None);
    };
    let path = checkpoints::checkpoint_path(&ctx.spec.run_dir, step);
    let bytes = std::fs::read(&path).map_err(|source| NodeError::Io {
        path: path.clone(),
        source,
    })?;
    let (seal, inner) = Seal::open(&bytes)
        .map_err(|reason| NodeError::Unsupported(format!("{}: {reason}", path.display())))?;
    Ok(Some((step, inner.to_vec(), seal)))
}

/// `train.csv`: fresh, or on resume the rows the checkpoint already covers, then new rows. A
/// sealed checkpoint says how many rows it covers; an older one is taken to cover the rows whose
/// step column is before the resume step (or at it, where the agent keeps that row).
fn train_csv(
    ctx: &NodeContext,
    columns: &TrainColumns,
    sealed_rows: Option<u64>,
) -> Result<Csv, NodeError> {
    let Some(t) = ctx.spec.resume_step else {
        return ctx.csv(files::TRAIN, &columns.header);
    };
    let covered = |old: &CsvTable, row: usize| {
        if let Some(rows) = sealed_rows {
            return Ok((row as u64) < rows);
        }
        let [step] = old.columns([columns.step_column])?;
        let s: u64 = old.number(row, step)?;
        Ok(s < t || (columns.keeps_row_at_resume_step && s == t))
    };
    let path = ctx.spec.run_dir.join(files::TRAIN);
    Ok(Csv::resume(&path, &columns.header, covered)?)
}

fn learner_seed(ctx: &NodeContext) -> u64 {
    lifelong_numerics::rng::mix64(ctx.spec.seed ^ 0xAC70)
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_nan_or_infinite_train_number_is_named_by_column_and_step() {
        let header: Vec<String> = ["policy_version", "first_step", "loss", "entropy"]
            .map(String::from)
            .to_vec();
        let fine: [&dyn std::fmt::Display; 4] = [&3, &6144, &0.25, &-1.1];
        assert_eq!(super::non_finite(&fine, &header, 1), None);
        let nan: [&dyn std::fmt::Display; 4] = [&3, &6144, &f64::NAN, &f64::INFINITY];
        assert_eq!(
            super::non_finite(&nan, &header, 1).as_deref(),
            Some("train.csv's loss is NaN in the update of the rollout at step 6144")
        );
        let inf: [&dyn std::fmt::Display; 4] = [&3, &6144, &0.25, &f32::NEG_INFINITY];
        assert_eq!(
            super::non_finite(&inf, &header, 1).as_deref(),
            Some("train.csv's entropy is -inf in the update of the rollout at step 6144")
        );
    }
}
