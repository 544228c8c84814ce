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
use crate::node_context::{NodeContext, NodeError};
use lifelong_bus::link::Receiver;
use std::time::Duration;

/// How often a waiting node checks the stop flag.
const POLL: Duration = Duration::from_millis(50);

/// How long a peer has been silent, in time this process ran: a check that comes far later
/// than the caller's poll asked for (the process suspended with SIGSTOP, a laptop asleep) moves
/// the last time heard forward by the gap, so a graph stopped and continued as a whole goes on
/// where it was.
struct Silence {
    limit: Duration,
    heard: std::time::Instant,
    checked: std::time::Instant,
}

impl Silence {
    fn new(limit: Duration) -> Self {
        let now = std::time::Instant::now();
        Silence {
            limit,
            heard: now,
            checked: now,
        }
    }

    /// A message came.
    fn heard(&mut self) {
        self.heard = std::time::Instant::now();
    }

    /// Whether the silence has lasted past the limit, `poll` being how long the caller waited
    /// since the last check.
    fn exceeded(&mut self, poll: Duration) -> bool {
        let overshoot = self.checked.elapsed().saturating_sub(poll);
        if overshoot > Duration::from_secs(1) {
            self.heard += overshoot;
        }
        self.checked = std::time::Instant::now();
        self.heard.elapsed() > self.limit
    }
}

/// Waits for a message, checking the stop flag, up to the run's patience (in time the process
/// ran: [`Silence`]).
fn wait<T>(rx: &mut dyn Receiver<T>, ctx: &NodeContext, link: Link) -> Result<T, NodeError> {
    let mut silence = Silence::new(ctx.spec.patience);
    loop {
        if ctx.live.stopped() {
            return Err(NodeError::Stopped);
        }
        if let Some(m) = rx.recv_timeout(POLL)? {
            return Ok(m);
        }
        if silence.exceeded(POLL) {
            return Err(NodeError::Silent {
                link,
                peer: link.writer(),
                seconds: ctx.spec.patience.as_secs(),
            });
        }
    }
}
