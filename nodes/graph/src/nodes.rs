//! The five node loops. Each takes its links as traits and its ROS node from the context, so the
//! same loop runs as a thread (in-process mode) or as a process of its own.

use crate::actor::{ActorCore, Observed};
use crate::fit::RunShape;
use crate::links::Link;
use crate::live::LiveKnobs;
use crate::multiprocess::NodeName;
use crate::run::{Csv, MaybePublisher, NodeContext, NodeError, let_readers_catch_up, topics};
use crate::wire::{ActionMsg, ControlMsg, IntrinsicMsg, PolicyMsg, RolloutMsg, StepMsg};
use lifelong_bus::link::{Receiver, Sender};
use lifelong_bus::qos;
use lifelong_config::AlgorithmConfig;
use lifelong_curiosity::stats::{self, RolloutView};
use lifelong_curiosity::{CuriosityCore, Rollout, Signal};
use lifelong_env::{Env, WorldConfig};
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
use lifelong_shift::{Answer, EnvCore, SchedulerCore, ShiftPlan};
use std::sync::atomic::Ordering;
use std::time::Duration;

/// How often a waiting node checks the stop flag.
const POLL: Duration = Duration::from_millis(50);

/// Waits for a message, checking the stop flag, up to the run's patience. Time the process did
/// not run (suspended with SIGSTOP, a laptop asleep: a poll that came back far later than asked)
/// does not count, so a graph stopped and continued as a whole goes on where it was.
fn wait<T>(rx: &mut dyn Receiver<T>, ctx: &NodeContext, link: Link) -> Result<T, NodeError> {
    let mut deadline = std::time::Instant::now() + ctx.spec.patience;
    loop {
        if ctx.live.stopped() {
            return Err(NodeError::Stopped);
        }
        let asked = std::time::Instant::now();
        if let Some(m) = rx.recv_timeout(POLL)? {
            return Ok(m);
        }
        let overshoot = asked.elapsed().saturating_sub(POLL);
        if overshoot > Duration::from_secs(1) {
            deadline += overshoot;
        }
        if std::time::Instant::now() > deadline {
            return Err(lifelong_bus::link::LinkError::Timeout {
                link: link.name().into(),
                seconds: ctx.spec.patience.as_secs(),
            }
            .into());
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Environment

/// The environment node's links. In every ports struct the receivers come first: fields drop
/// in order, and a DDS sender waits for its readers to leave when dropped.
pub struct EnvPorts {
    /// Actions in, one per step.
    pub actions: Box<dyn Receiver<ActionMsg>>,
    /// Injections in from the scheduler.
    pub control_in: Box<dyn Receiver<ControlMsg>>,
    /// Observations out, one per step.
    pub steps: Box<dyn Sender<StepMsg>>,
    /// Replies out to the scheduler.
    pub control_out: Box<dyn Sender<ControlMsg>>,
}

/// What the environment node reports at the end.
#[derive(Debug, Clone, PartialEq)]
pub struct EnvReport {
    /// Steps taken.
    pub steps: u64,
    /// Sum of rewards.
    pub reward_sum: f64,
    /// Shift events logged (scheduled and injected).
    pub events: usize,
}

/// Steps the world in lock-step with the actor, applies shifts at their exact steps, answers
/// injections, and writes `metrics.csv` and `shifts.csv`.
pub fn run_env(ctx: &NodeContext, mut ports: EnvPorts) -> Result<EnvReport, NodeError> {
    let spec = &ctx.spec;
    let config = &spec.config;
    let fit = RunShape::of(spec);
    let ros = ctx.ros_node(NodeName::Env)?;
    let events_out =
        MaybePublisher::<msgs::ShiftEvent>::new(&ros, topics::SHIFT_EVENTS, qos::signal_writer())?;
    let progress_out =
        MaybePublisher::<msgs::Progress>::new(&ros, topics::PROGRESS, qos::signal_writer())?;
    // Should `/clock` exist in this participant with another type (a user's node beside ours),
    // there is no sim time rather than a failed run.
    let clock_out = MaybePublisher::<msgs::Clock>::new(&ros, topics::CLOCK, qos::signal())
        .unwrap_or_else(|e| {
            tracing::warn!("no /clock: {e}");
            MaybePublisher::none()
        });

    let plan = ShiftPlan::new(config.world.kind(), config.shifts.clone())
        .expect("the config checked its shifts");
    let env = Env::new(&config.world, spec.seed)?;
    let mut core = EnvCore::new(
        env,
        plan,
        config.soft_horizon,
        spec.total_steps,
        config.metrics_interval,
    )
    .expect("plan and world come from one config");
    let mut metrics = ctx.csv(files::METRICS, core.metrics_header())?;
    let mut shifts = ctx.tailed_csv(files::SHIFTS, &files::SHIFTS_HEADER)?;
    let mut logged = 0;
    let mut log_events = |core: &mut EnvCore, shifts: &mut Csv| -> Result<(), NodeError> {
        for e in core.take_events() {
            logged += 1;
            shifts.text_row(&e.csv_fields())?;
            tracing::info!(
                step = e.step,
                "shift {} {} (intensity {})",
                e.name,
                e.kind.name(),
                e.intensity
            );
            events_out.publish(e.to_msg());
        }
        Ok(())
    };
    log_events(&mut core, &mut shifts)?;

    // The action log (one byte per step) is what a resumed run replays its first steps from.
    let log_path = spec.run_dir.join(files::ACTIONS);
    let replay: Vec<u8> = match spec.resume_step {
        Some(t) => {
            let mut log = std::fs::read(&log_path).map_err(|source| NodeError::Io {
                path: log_path.clone(),
                source,
            })?;
            if (log.len() as u64) < t {
                return Err(NodeError::Unsupported(format!(
                    "{} holds {} actions: resuming at step {t} needs that many",
                    log_path.display(),
                    log.len()
                )));
            }
            log.truncate(t as usize);
            log
        }
        None => Vec::new(),
    };
    let log_io = |source| NodeError::Io {
        path: log_path.clone(),
        source,
    };
    // On resume the log keeps its first t actions (the ones replayed, and rewritten unchanged as
    // the replay goes): a resume that fails later loses none of them.
    let log_file = std::fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(false)
        .open(&log_path)
        .and_then(|f| f.set_len(replay.len() as u64).map(|()| f))
        .map_err(log_io)?;
    let mut action_log = std::io::BufWriter::new(log_file);

    let mut obs = vec![0.0f32; core.world().env().obs_len()];
    core.observe(&mut obs);
    let (mut reward, mut horizon_end) = (0.0f32, false);
    for t in 0..spec.total_steps {
        while let Some(msg) = ports.control_in.try_recv()? {
            if let ControlMsg::Inject(command) = msg {
                let result = core.inject(&command).map_err(|e| e.to_string());
                ports.control_out.send(&ControlMsg::InjectReply {
                    request_id: command.request_id.clone(),
                    result,
                })?;
            }
        }
        let replay_action = replay.get(t as usize).map(|&a| a as u32);
        ports.steps.send(&StepMsg {
            step: t,
            obs: obs.clone(),
            reward,
            horizon_end,
            last: false,
            replay_action,
        })?;
        let action = wait(ports.actions.as_mut(), ctx, Link::Actions)?;
        fit.action_msg(&action)
            .map_err(|reason| NodeError::misfit(Link::Actions, reason))?;
        if action.step != t || replay_action.is_some_and(|a| a != action.action) {
            return Err(lifelong_bus::link::LinkError::Transport {
                link: Link::Actions.name().into(),
                reason: format!(
                    "action {} for step {} arrived at step {t} (replaying {replay_action:?})",
                    action.action, action.step
                ),
            }
            .into());
        }
        // Actions are indices below 256 (3 for JellyBean, 2 for CartPole; the world checks).
        std::io::Write::write_all(&mut action_log, &[action.action.min(255) as u8])
            .map_err(log_io)?;
        let stepped = core.step(action.action as usize, &mut obs)?;
        reward = stepped.transition.outcome.reward as f32;
        // A world's numbers out of range (a CartPole that integrated to infinities) stop the
        // run at the step, rather than feeding NaN to every node after it.
        if !reward.is_finite() || obs.iter().any(|v| !v.is_finite()) {
            return Err(NodeError::Diverged(format!(
                "the world's reward ({reward}) or observation is not finite after step {t}"
            )));
        }
        horizon_end = stepped.transition.horizon_end;
        if core.has_events() {
            log_events(&mut core, &mut shifts)?;
        }
        let done = t + 1;
        ctx.live.step.store(done, Ordering::Relaxed);
        if spec.is_checkpoint_boundary(done) {
            std::io::Write::flush(&mut action_log).map_err(log_io)?;
        }
        if let Some(row) = stepped.metrics {
            row.write(&mut metrics)?;
            ctx.live
                .reward_milli
                .store((row.reward_mean * 1000.0).round() as i64, Ordering::Relaxed);
            clock_out.publish(msgs::Clock {
                clock: msgs::Time::from_step(done),
            });
            progress_out.publish(msgs::Progress {
                stamp: msgs::Time::from_step(done),
                run: spec.namespace.clone(),
                node: "env".into(),
                step: done,
                metrics: vec![msgs::Metric {
                    name: "rollout/reward_mean".into(),
                    value: row.reward_mean,
                }],
            });
        }
    }
    std::io::Write::flush(&mut action_log).map_err(log_io)?;
    ports.steps.send(&StepMsg {
        step: spec.total_steps,
        obs,
        reward,
        horizon_end,
        last: true,
        replay_action: None,
    })?;
    ports.control_out.send(&ControlMsg::Finished)?;
    metrics.flush()?;
    shifts.flush()?;
    let_readers_catch_up(&[&events_out, &progress_out, &clock_out]);
    Ok(EnvReport {
        steps: spec.total_steps,
        reward_sum: core.reward_sum(),
        events: logged,
    })
}

// ---------------------------------------------------------------------------------------------
// Actor

/// The actor node's links.
pub struct ActorPorts {
    /// Observations in.
    pub steps: Box<dyn Receiver<StepMsg>>,
    /// Policies in from the learner.
    pub policy: Box<dyn Receiver<PolicyMsg>>,
    /// Actions out.
    pub actions: Box<dyn Sender<ActionMsg>>,
    /// Rollouts out (to the learner and the curiosity node).
    pub rollouts: Box<dyn Sender<RolloutMsg>>,
}

/// Acts with the learner's current policy, collects rollouts of n_steps and hands them on; in
/// lock-step it waits for the policy that learned from a rollout before acting again, so it never
/// acts on a stale version ([`ActorCore`]).
pub fn run_actor(ctx: &NodeContext, mut ports: ActorPorts) -> Result<u64, NodeError> {
    // No topics of its own, but on the ROS graph like the other four (`ros2 node list`) and
    // logging to /rosout.
    let _ros = ctx.ros_node(NodeName::Actor)?;
    let fit = RunShape::of(&ctx.spec);
    let next_policy = |ports: &mut ActorPorts| -> Result<PolicyMsg, NodeError> {
        let p = wait(ports.policy.as_mut(), ctx, Link::Policy)?;
        fit.policy(&p)
            .map_err(|reason| NodeError::misfit(Link::Policy, reason))?;
        Ok(p)
    };
    let mut core = ActorCore::new(
        next_policy(&mut ports)?,
        ctx.spec.rollout_steps(),
        ctx.spec.config.world.n_actions(),
        ctx.spec.seed,
    );
    loop {
        let step = wait(ports.steps.as_mut(), ctx, Link::Steps)?;
        fit.step(&step)
            .map_err(|reason| NodeError::misfit(Link::Steps, reason))?;
        let action = match core.observe(step)? {
            Observed::Act(action) => action,
            Observed::Rollout(rollout) => {
                ports.rollouts.send(&rollout)?;
                if rollout.last {
                    return Ok(rollout.end_step());
                }
                core.adopt(next_policy(&mut ports)?)?
            }
        };
        ports.actions.send(&action)?;
    }
}

// ---------------------------------------------------------------------------------------------
// Learner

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
/// ([`lifelong_learner::learning`]). Writes `train.csv`. What is not built yet (LSTM) is
/// refused by name, never silently replaced.
pub fn run_learner(ctx: &NodeContext, ports: LearnerPorts) -> Result<u64, NodeError> {
    let ros = ctx.ros_node(NodeName::Learner)?;
    let progress =
        MaybePublisher::<msgs::Progress>::new(&ros, topics::PROGRESS, qos::signal_writer())?;
    if let Some(reason) = lifelong_learner::build::unsupported(&ctx.spec.config) {
        return Err(NodeError::Unsupported(reason));
    }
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
        checkpoint_interval: spec.config.checkpoint_interval,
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
            let agent = DqnAgent::new(dqn, selection, spec.config.metrics_interval);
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
    lifelong_env::rng::mix64(ctx.spec.seed ^ 0xAC70)
}

// ---------------------------------------------------------------------------------------------
// Curiosity / changepoints

/// The curiosity node's links.
pub struct CuriosityPorts {
    /// Rollouts in.
    pub rollouts: Box<dyn Receiver<RolloutMsg>>,
    /// Intrinsic rewards out to the learner (runs with Reactive Exploration only).
    pub intrinsic: Option<Box<dyn Sender<IntrinsicMsg>>>,
}

/// Where each detector evaluation goes: `detector_signals.csv` (all), `changepoints.csv`
/// (detections), the Changepoint topic (all), and the launcher's progress line.
struct Signals<'a> {
    ctx: &'a NodeContext,
    all: Csv,
    found: Csv,
    out: MaybePublisher<msgs::Changepoint>,
    detections: usize,
}

impl Signals<'_> {
    fn report(&mut self, signals: &[Signal]) -> Result<(), NodeError> {
        for s in signals {
            let (step, name, component, value, d) =
                (s.step, s.detector, &s.component, s.value, s.detection);
            self.all.row(&[
                &step,
                &name,
                component,
                &value,
                &d.score,
                &d.threshold,
                &(d.detected as u8),
            ])?;
            if d.detected {
                self.detections += 1;
                self.found
                    .row(&[&step, &name, component, &value, &d.score, &d.threshold])?;
                tracing::info!(step, "changepoint in {component} (score {:.2})", d.score);
                *self.ctx.live.last_changepoint.lock().expect("not poisoned") =
                    Some((step, component.clone()));
            }
            self.out.publish(msgs::Changepoint {
                stamp: msgs::Time::from_step(step),
                step,
                detector: name.into(),
                component: component.clone(),
                score: d.score,
                threshold: d.threshold,
                detected: d.detected,
            });
        }
        Ok(())
    }
}

/// Runs the changepoint detectors, and with Reactive Exploration the curiosity models
/// ([`CuriosityCore`]): per rollout, with curiosity, the intrinsic rewards go to the learner
/// (it waits for them) before anything else, and the models train while the learner updates
/// the policy. Writes `detector_signals.csv`, `changepoints.csv` and, with curiosity,
/// `curiosity.csv`.
pub fn run_curiosity(ctx: &NodeContext, mut ports: CuriosityPorts) -> Result<usize, NodeError> {
    let ros = ctx.ros_node(NodeName::Curiosity)?;
    let config = &ctx.spec.config;
    let fit = RunShape::of(&ctx.spec);
    // The curiosity models train with Adam too: without this their updates slow down by a
    // third once the second moments turn subnormal (measured in the node: Adam 26% of its time).
    lifelong_nn::cpu::flush_subnormals();
    let mut core = CuriosityCore::new(
        stats::for_world(&config.world),
        &config.changepoint,
        lifelong_curiosity::Reactive::for_run(config, ctx.spec.seed),
    );
    let mut curiosity_csv = match core.curiosity_header() {
        Some(header) => Some(ctx.csv(files::CURIOSITY, &header)?),
        None => None,
    };
    let mut signals = Signals {
        ctx,
        all: ctx.csv(files::DETECTOR_SIGNALS, &files::DETECTOR_SIGNALS_HEADER)?,
        found: ctx.tailed_csv(files::CHANGEPOINTS, &files::CHANGEPOINTS_HEADER)?,
        out: MaybePublisher::<msgs::Changepoint>::new(
            &ros,
            topics::CHANGEPOINT,
            qos::signal_writer(),
        )?,
        detections: 0,
    };
    let mut knobs = LiveKnobs::new(ctx, NodeName::Curiosity, ros.clone())?;
    loop {
        let next = wait(ports.rollouts.as_mut(), ctx, Link::Rollouts)?;
        fit.rollout(&next)
            .map_err(|reason| NodeError::misfit(Link::Rollouts, reason))?;
        for (name, value) in knobs.at(next.first_step)? {
            if let Err(reason) = core.retune(&name, value) {
                tracing::warn!("live setting not changed: {reason}");
            }
        }
        let rollout = Rollout {
            first_step: next.first_step,
            view: RolloutView {
                obs: &next.obs,
                obs_len: next.obs_len,
                actions: &next.actions,
                rewards: &next.rewards,
            },
            last: next.last,
        };
        if let Some(mut scored) = core.score(&rollout) {
            // The learner waits for these: sent before anything else. Training needs only their
            // means, which the core took when it scored, so the rewards move into the message.
            if !next.last
                && let Some(tx) = ports.intrinsic.as_mut()
            {
                tx.send(&IntrinsicMsg {
                    first_step: next.first_step,
                    state: std::mem::take(&mut scored.scores.state),
                    reward: std::mem::take(&mut scored.scores.reward),
                })?;
            }
            signals.report(&scored.signals)?;
            if !next.last
                && let Some(row) = core.train(&rollout, &scored)
                && let Some(csv) = curiosity_csv.as_mut()
            {
                row.write(csv)?;
            }
        }
        signals.report(&core.watch(&rollout))?;
        if next.last {
            signals.all.flush()?;
            signals.found.flush()?;
            if let Some(csv) = curiosity_csv.as_mut() {
                csv.flush()?;
            }
            let_readers_catch_up(&[&signals.out]);
            return Ok(signals.detections);
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Shift scheduler

/// The shift scheduler's links.
pub struct SchedulerPorts {
    /// Replies in from the environment.
    pub control_in: Box<dyn Receiver<ControlMsg>>,
    /// Injections out to the environment.
    pub control_out: Box<dyn Sender<ControlMsg>>,
    /// Commands from inside the process (tests, the launcher), besides the ROS topic.
    pub local_commands: Option<Box<dyn Receiver<msgs::ShiftCommand>>>,
}

/// Publishes the shift plan, takes ShiftCommands on `<ns>/shift/inject`, has the environment
/// apply them at an exact step, answers each with a CommandResult on `<ns>/shift/result`, and
/// writes `commands.csv`.
pub fn run_scheduler(ctx: &NodeContext, mut ports: SchedulerPorts) -> Result<usize, NodeError> {
    let spec = &ctx.spec;
    let ros = ctx.ros_node(NodeName::ShiftScheduler)?;
    let schedule_out =
        MaybePublisher::<msgs::ShiftSchedule>::new(&ros, topics::SHIFT_SCHEDULE, qos::state())?;
    let results_out =
        MaybePublisher::<msgs::CommandResult>::new(&ros, topics::SHIFT_RESULT, qos::control())?;
    let commands_in = match &ros {
        Some(n) => Some(
            n.lock()
                .unwrap_or_else(|e| e.into_inner())
                .subscription::<msgs::ShiftCommand>(topics::SHIFT_INJECT, qos::inject())?,
        ),
        None => None,
    };
    let plan = ShiftPlan::new(spec.config.world.kind(), spec.config.shifts.clone())
        .expect("the config checked its shifts");
    let mut core = SchedulerCore::new(plan, &spec.namespace);
    schedule_out.publish(core.schedule());
    let mut log = ctx.tailed_csv(files::COMMANDS, &files::COMMANDS_HEADER)?;
    let mut answer = |a: Answer| -> Result<(), NodeError> {
        if a.repeat {
            tracing::info!(
                "shift command {:?} came again: answered again as before",
                a.command.request_id
            );
            results_out.publish(a.result);
            return Ok(());
        }
        if let Some(schedule) = &a.schedule {
            schedule_out.publish(schedule.clone());
        }
        if a.result.accepted {
            tracing::info!(
                "shift command {:?} accepted: takes effect at step {}",
                a.command.request_id,
                a.result.effective_step
            );
        } else {
            tracing::warn!(
                "shift command {:?} rejected: {}",
                a.command.request_id,
                a.result.reason
            );
        }
        if a.result.accepted {
            crate::fault::point(crate::fault::SCHEDULER_ACCEPTED_UNLOGGED);
        }
        // On disk before the answer goes out: a scheduler killed in between leaves the row, so
        // a resume still sees the accepted command.
        a.write(&mut log)?;
        results_out.publish(a.result);
        Ok(())
    };
    loop {
        if ctx.live.stopped() {
            return Err(NodeError::Stopped);
        }
        let mut incoming = Vec::new();
        if let Some(sub) = &commands_in {
            while let Some(c) = sub.try_take() {
                incoming.push(c);
            }
        }
        if let Some(local) = &mut ports.local_commands {
            while let Some(c) = local.try_recv()? {
                incoming.push(c);
            }
        }
        for command in incoming {
            tracing::info!(
                "shift command {:?}: {} at step {}",
                command.request_id,
                command.shift.kind,
                command.at_step
            );
            if let Some(at_once) = core.submit(command) {
                answer(at_once)?;
            }
        }
        while let Some(command) = core.next_to_send() {
            ports.control_out.send(&ControlMsg::Inject(command))?;
        }
        match ports.control_in.recv_timeout(Duration::from_millis(5))? {
            Some(ControlMsg::InjectReply { request_id, result }) => {
                if let Some(a) = core.reply(&request_id, result) {
                    answer(a)?;
                }
            }
            Some(ControlMsg::Finished) => {
                for a in core.finish() {
                    answer(a)?;
                }
                log.flush()?;
                let_readers_catch_up(&[&schedule_out, &results_out]);
                return Ok(core.answered());
            }
            Some(ControlMsg::Inject(_)) | None => {}
        }
    }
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
