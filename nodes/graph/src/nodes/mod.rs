//! The five node loops. Each takes its links as traits and its ROS node from the context, so the
//! same loop runs as a thread (in-process mode) or as a process of its own.
//!
//! One file per node, each a screen or so: the environment, the shift scheduler, the actor, the
//! learner and the curiosity node.

mod actor;
mod curiosity;
mod env;
mod learner;
mod scheduler;

pub use actor::{ActorPorts, run_actor};
pub use curiosity::{CuriosityPorts, run_curiosity};
pub use env::{EnvPorts, EnvReport, run_env};
pub use learner::{LearnerPorts, run_learner};
pub use scheduler::{SchedulerPorts, run_scheduler};

use crate::links::Link;
use crate::run::{NodeContext, NodeError};
use lifelong_bus::link::Receiver;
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
            return Err(NodeError::Silent {
                link,
                peer: link.writer(),
                seconds: ctx.spec.patience.as_secs(),
            });
        }
    }
}
