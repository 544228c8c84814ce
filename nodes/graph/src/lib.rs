//! The five nodes of a lifelong RL run and how they are wired (docs/design.md):
//!
//! ```text
//! shift_scheduler <-ShiftCommand/CommandResult (ROS)-> users, rclpy, `lifelong inject`
//! shift_scheduler --injections--> env --observations--> actor --actions--> env   (per step)
//! actor --rollouts--> learner, curiosity                                           (per rollout)
//! curiosity --intrinsic rewards--> learner               (per rollout, with Reactive Exploration)
//! learner --policy versions--> actor
//! env --ShiftEvent, Progress (ROS)--> anyone;  curiosity --Changepoint (ROS)--> anyone
//! ```
//!
//! Each node loop ([`nodes`]) sees its links only as [`lifelong_bus::link::Sender`] and
//! [`lifelong_bus::link::Receiver`] traits, so one loop serves every mode; [`inprocess`] wires
//! them with in-memory channels. The link messages live with the crates that own them, gathered
//! in [`link_messages`]. Every message a node takes from a link is checked against the run first
//! ([`fit`]). The actor node is [`lifelong_learner::actor::ActorCore`] behind its links, the
//! environment's and the scheduler's are `lifelong_shift::EnvCore` and `SchedulerCore`, the
//! learner node is the learner crate's one loop ([`lifelong_learner::learning`]) behind the
//! node's links and files, its checkpoints `lifelong_rundir::checkpoints`'s.
#![warn(missing_docs)]

pub mod detection;
pub mod fault;
pub mod fit;
pub mod inprocess;
pub mod link_messages;
pub mod links;
pub mod live_settings;
pub mod multiprocess;
pub mod node_context;
pub mod nodes;
mod wiring;

pub use inprocess::{GraphReport, run_in_process};
pub use lifelong_bus::link;
pub use links::{Link, LinkTransport, NodeName};
pub use multiprocess::{parse_process, process_name, processes, run_node, run_process};
pub use node_context::{
    Launch, Live, NodeContext, NodeError, RunSpec, SharedRosNode, Wiring, read_resolved, topics,
    write_resolved,
};
