//! In-process mode: the five nodes as threads of one process, wired with in-memory links. The
//! node loops are the same ones the multi-process graph runs.

use crate::node_context::{Live, NodeContext, NodeError, RunSpec};
use crate::nodes::*;
use crate::wiring::{self, MemoryLinks};
use lifelong_bus::RosContext;
use lifelong_bus::link::Receiver;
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
    // Every end of every link is in this process: the in-memory table cannot run short of one.
    let mut links = MemoryLinks::default();
    let wired = "the link table has an end for each port";
    let scheduler_ports = SchedulerPorts {
        local_commands: commands,
        ..wiring::scheduler_ports(&mut links).expect(wired)
    };
    let learner_ports = wiring::learner_ports(&mut links, &ctx).expect(wired);
    let curiosity_ports = wiring::curiosity_ports(&mut links, &ctx).expect(wired);
    let actor_ports = wiring::actor_ports(&mut links, &ctx).expect(wired);
    let env_ports = wiring::env_ports(&mut links).expect(wired);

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
