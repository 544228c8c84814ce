//! In-process mode: the five nodes as threads of one process, wired with in-memory links. The
//! node loops are the same ones the multi-process graph runs.

use crate::links::Link;
use crate::nodes::*;
use crate::run::{Live, NodeContext, NodeError, RunSpec};
use crate::wire::{ActionMsg, ControlMsg, IntrinsicMsg, PolicyMsg, RolloutMsg, StepMsg};
use lifelong_bus::RosContext;
use lifelong_bus::link::{Receiver, mem_link};
use lifelong_msgs::ShiftCommand;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::thread::JoinHandle;

/// How each node ended.
#[derive(Debug)]
pub struct GraphReport {
    /// The environment's report, or why it failed.
    pub env: Result<EnvReport, NodeError>,
    /// Steps the actor saw.
    pub actor: Result<u64, NodeError>,
    /// The learner's last policy version.
    pub learner: Result<u64, NodeError>,
    /// Changepoints detected.
    pub curiosity: Result<usize, NodeError>,
    /// Commands handled.
    pub scheduler: Result<usize, NodeError>,
}

impl GraphReport {
    /// Each failed node with its error; empty when all finished.
    pub fn failures(&self) -> Vec<(&'static str, String)> {
        let mut out = Vec::new();
        let mut check = |name, r: Result<(), &NodeError>| {
            if let Err(e) = r {
                out.push((name, e.to_string()));
            }
        };
        check("env", self.env.as_ref().map(|_| ()));
        check("actor", self.actor.as_ref().map(|_| ()));
        check("learner", self.learner.as_ref().map(|_| ()));
        check("curiosity", self.curiosity.as_ref().map(|_| ()));
        check("shift_scheduler", self.scheduler.as_ref().map(|_| ()));
        out
    }
}

/// Runs node loop `f` in a thread named `name`; a failure stops the other nodes of the run.
pub(crate) fn spawn<T: Send + 'static>(
    name: &'static str,
    live: &Arc<Live>,
    f: impl FnOnce() -> Result<T, NodeError> + Send + 'static,
) -> JoinHandle<Result<T, NodeError>> {
    let live = live.clone();
    std::thread::Builder::new()
        .name(name.into())
        .spawn(move || {
            let r = f();
            if let Err(e) = &r
                && !matches!(e, NodeError::Stopped)
            {
                tracing::error!("node {name} failed: {e}");
                // One node down stops the rest: their peers would wait forever.
                live.stop.store(true, Ordering::Relaxed);
            }
            r
        })
        .expect("threads can be spawned")
}

/// A node thread's result, a panic as an error.
pub(crate) fn join<T>(h: JoinHandle<Result<T, NodeError>>) -> Result<T, NodeError> {
    h.join().unwrap_or_else(|_| {
        Err(NodeError::Link(
            lifelong_bus::link::LinkError::Disconnected("a node thread panicked".into()),
        ))
    })
}

/// Runs the graph to the end. `commands` lets the caller inject shifts without ROS.
pub fn run_in_process(
    spec: RunSpec,
    ros: Option<RosContext>,
    live: Arc<Live>,
    commands: Option<Box<dyn Receiver<ShiftCommand>>>,
) -> GraphReport {
    let ctx = NodeContext::in_process(spec, ros, live.clone());
    let (steps_tx, mut steps_rx) = mem_link::<StepMsg>(Link::Steps.name(), 1);
    let (actions_tx, mut actions_rx) = mem_link::<ActionMsg>(Link::Actions.name(), 1);
    let (rollouts_tx, mut rollouts_rx) = mem_link::<RolloutMsg>(Link::Rollouts.name(), 2);
    let (policy_tx, mut policy_rx) = mem_link::<PolicyMsg>(Link::Policy.name(), 1);
    let (to_env_tx, mut to_env_rx) = mem_link::<ControlMsg>(Link::ControlToEnv.name(), 1);
    let (to_sched_tx, mut to_sched_rx) = mem_link::<ControlMsg>(Link::ControlToScheduler.name(), 1);
    let (intrinsic_tx, intrinsic_rx) = if ctx.spec.config.curiosity().is_some() {
        let (tx, mut rx) = mem_link::<IntrinsicMsg>(Link::Intrinsic.name(), 1);
        (
            Some(Box::new(tx) as Box<dyn lifelong_bus::link::Sender<IntrinsicMsg>>),
            Some(Box::new(rx.remove(0)) as Box<dyn Receiver<IntrinsicMsg>>),
        )
    } else {
        (None, None)
    };

    let env_ports = EnvPorts {
        steps: Box::new(steps_tx),
        actions: Box::new(actions_rx.remove(0)),
        control_in: Box::new(to_env_rx.remove(0)),
        control_out: Box::new(to_sched_tx),
    };
    let actor_ports = ActorPorts {
        steps: Box::new(steps_rx.remove(0)),
        actions: Box::new(actions_tx),
        rollouts: Box::new(rollouts_tx),
        policy: Box::new(policy_rx.remove(0)),
    };
    let learner_ports = LearnerPorts {
        rollouts: Box::new(rollouts_rx.remove(0)),
        policy: Box::new(policy_tx),
        intrinsic: intrinsic_rx,
    };
    let curiosity_ports = CuriosityPorts {
        rollouts: Box::new(rollouts_rx.remove(0)),
        intrinsic: intrinsic_tx,
    };
    let scheduler_ports = SchedulerPorts {
        control_out: Box::new(to_env_tx),
        control_in: Box::new(to_sched_rx.remove(0)),
        local_commands: commands,
    };

    let c = ctx.clone();
    let scheduler = spawn("shift_scheduler", &live, move || {
        run_scheduler(&c, scheduler_ports)
    });
    let c = ctx.clone();
    let learner = spawn("learner", &live, move || run_learner(&c, learner_ports));
    let c = ctx.clone();
    let curiosity = spawn("curiosity", &live, move || {
        run_curiosity(&c, curiosity_ports)
    });
    let c = ctx.clone();
    let actor = spawn("actor", &live, move || run_actor(&c, actor_ports));
    let c = ctx;
    let env = spawn("env", &live, move || run_env(&c, env_ports));
    GraphReport {
        env: join(env),
        actor: join(actor),
        learner: join(learner),
        curiosity: join(curiosity),
        scheduler: join(scheduler),
    }
}
