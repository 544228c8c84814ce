//! Multi-process mode: each node a process of its own, each link over iceoryx2 shared memory or
//! DDS (`transport.links`). The loops are the ones in-process mode runs; only the links differ.

use crate::links::Link;
use crate::nodes::*;
use crate::run::{NodeContext, NodeError};
use crate::wire::{ActionMsg, ControlMsg, IntrinsicMsg, PolicyMsg, RolloutMsg, StepMsg};
use lifelong_bus::link::{Receiver, Sender};
use lifelong_bus::shm::{ShmNode, Waiting};
use lifelong_config::{LinkMedia, LinkMedium};
use std::fmt;
use std::str::FromStr;

/// The five nodes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NodeName {
    /// The world.
    Env,
    /// Schedules and injections.
    ShiftScheduler,
    /// Acting and rollouts.
    Actor,
    /// Learning.
    Learner,
    /// Curiosity and changepoints.
    Curiosity,
}

impl NodeName {
    /// All nodes, in start order (receivers of the first messages first).
    pub const ALL: [NodeName; 5] = [
        NodeName::ShiftScheduler,
        NodeName::Learner,
        NodeName::Curiosity,
        NodeName::Actor,
        NodeName::Env,
    ];

    /// The ROS node name.
    pub fn as_str(self) -> &'static str {
        match self {
            NodeName::Env => "env",
            NodeName::ShiftScheduler => "shift_scheduler",
            NodeName::Actor => "actor",
            NodeName::Learner => "learner",
            NodeName::Curiosity => "curiosity",
        }
    }
}

impl fmt::Display for NodeName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for NodeName {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        NodeName::ALL
            .into_iter()
            .find(|n| n.as_str() == s)
            .ok_or_else(|| format!("no node is named {s:?}: expected one of env, shift_scheduler, actor, learner, curiosity"))
    }
}

/// How the links of a multi-process run travel: each over iceoryx2 shared memory under the
/// run's prefix (one host) or over ROS topics `<ns>/link/<name>` (nodes may be on several hosts).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LinkTransport {
    /// The run's iceoryx2 prefix; needed when any link uses shared memory.
    pub shm_prefix: Option<String>,
    /// Each link's medium.
    pub media: LinkMedia,
}

/// Makes the ports of one node, each over its link's medium.
struct Maker {
    media: LinkMedia,
    shm: Option<ShmNode>,
    dds: Option<crate::run::SharedRosNode>,
}

impl Maker {
    fn new(name: NodeName, ctx: &NodeContext, t: &LinkTransport) -> Result<Self, NodeError> {
        let shm = match (t.media.uses(LinkMedium::Shm), &t.shm_prefix) {
            (false, _) => None,
            (true, Some(prefix)) => Some(ShmNode::new(prefix, name.as_str())?),
            (true, None) => {
                return Err(transport_error("shared-memory links need the run's prefix"));
            }
        };
        let dds = match t.media.uses(LinkMedium::Dds) {
            false => None,
            // The process's one ROS node, whose spinner runs (ros_node starts it): the link
            // writers learn their readers through it (see DdsSender).
            true => Some(
                ctx.ros_node(name)?
                    .ok_or_else(|| transport_error("links over dds need ROS on"))?,
            ),
        };
        Ok(Maker {
            media: t.media,
            shm,
            dds,
        })
    }

    /// The medium `link` travels over.
    fn medium(&self, link: Link) -> LinkMedium {
        self.media.medium(link.setting())
    }

    fn sender<T: lifelong_bus::wire::Wire + 'static>(
        &mut self,
        link: Link,
        readers: usize,
        p: std::time::Duration,
    ) -> Result<Box<dyn Sender<T>>, NodeError> {
        let name = link.name();
        Ok(match (self.medium(link), &self.shm, &self.dds) {
            (LinkMedium::Shm, Some(s), _) => Box::new(s.sender::<T>(name, readers, p)?),
            (LinkMedium::Dds, _, Some(n)) => {
                Box::new(lifelong_bus::dds_link::sender::<T>(n, name, p)?)
            }
            _ => unreachable!("Maker::new made the ports every medium in use needs"),
        })
    }

    fn receiver<T: lifelong_bus::wire::Wire + Send + 'static>(
        &mut self,
        link: Link,
        waiting: Waiting,
    ) -> Result<Box<dyn Receiver<T>>, NodeError> {
        let name = link.name();
        Ok(match (self.medium(link), &self.shm, &self.dds) {
            (LinkMedium::Shm, Some(s), _) => Box::new(s.receiver::<T>(name, waiting)?),
            (LinkMedium::Dds, _, Some(n)) => {
                Box::new(lifelong_bus::dds_link::receiver::<T>(n, name)?)
            }
            _ => unreachable!("Maker::new made the ports every medium in use needs"),
        })
    }
}

fn transport_error(reason: &str) -> NodeError {
    lifelong_bus::link::LinkError::Transport {
        link: "transport".into(),
        reason: reason.into(),
    }
    .into()
}

/// Whether rollouts come every few steps (DQN's 4) rather than every few thousand (PPO's 2048).
fn short_rollouts(ctx: &NodeContext) -> bool {
    ctx.spec.rollout_steps() < 512
}

/// How the learner's rollout reader and the actor's policy reader wait. Short rollouts put them
/// on the lock-step path: they must answer within microseconds, not after an event wake-up
/// (tens of microseconds, docs/dependencies.md section 3).
fn handover(ctx: &NodeContext) -> Waiting {
    match short_rollouts(ctx) {
        true => Waiting::Eager,
        false => Waiting::Patient,
    }
}

/// How the curiosity node waits for rollouts: woken for each long one (with Reactive
/// Exploration the learner waits for its scores), napping between short ones, which nothing
/// waits for.
fn curiosity_rollouts(ctx: &NodeContext) -> Waiting {
    match short_rollouts(ctx) {
        true => Waiting::Napping,
        false => Waiting::Patient,
    }
}

/// The environment's ports: its per-step links as given (over a medium, or in memory when
/// composed with the actor), its control links over the run's.
fn env_ports(
    m: &mut Maker,
    actions: Box<dyn Receiver<ActionMsg>>,
    steps: Box<dyn Sender<StepMsg>>,
    p: std::time::Duration,
) -> Result<EnvPorts, NodeError> {
    Ok(EnvPorts {
        actions,
        control_in: m.receiver::<ControlMsg>(Link::ControlToEnv, Waiting::Patient)?,
        steps,
        control_out: m.sender::<ControlMsg>(Link::ControlToScheduler, 1, p)?,
    })
}

/// The actor's ports: its per-step links as given, policy and rollouts over the run's links.
fn actor_ports(
    m: &mut Maker,
    ctx: &NodeContext,
    steps: Box<dyn Receiver<StepMsg>>,
    actions: Box<dyn Sender<ActionMsg>>,
) -> Result<ActorPorts, NodeError> {
    Ok(ActorPorts {
        steps,
        policy: m.receiver::<PolicyMsg>(Link::Policy, handover(ctx))?,
        actions,
        rollouts: m.sender::<RolloutMsg>(Link::Rollouts, 2, ctx.spec.patience)?,
    })
}

fn env_summary(r: &EnvReport) -> String {
    format!(
        "{} steps, reward sum {}, {} shift events",
        r.steps, r.reward_sum, r.events
    )
}

/// The processes of a multi-process run, in start order (receivers of the first messages
/// first): one per node, except that `transport.compose: [env, actor]` makes env and actor one.
pub fn processes(config: &lifelong_config::ExperimentConfig) -> Vec<Vec<NodeName>> {
    let mut out: Vec<Vec<NodeName>> = Vec::new();
    for name in NodeName::ALL {
        match (config.compose_env_actor, name) {
            (true, NodeName::Env) => {} // joins the actor's process
            (true, NodeName::Actor) => out.push(vec![NodeName::Env, NodeName::Actor]),
            _ => out.push(vec![name]),
        }
    }
    out
}

/// A process's name: its nodes joined by `+` (`env+actor`), the form [`parse_process`] reads.
pub fn process_name(nodes: &[NodeName]) -> String {
    nodes
        .iter()
        .map(|n| n.as_str())
        .collect::<Vec<_>>()
        .join("+")
}

/// The nodes of a process named as [`process_name`] writes it: one node, or `env+actor`.
pub fn parse_process(text: &str) -> Result<Vec<NodeName>, String> {
    let nodes = text
        .split('+')
        .map(str::parse)
        .collect::<Result<Vec<NodeName>, String>>()?;
    match nodes.as_slice() {
        [_] | [NodeName::Env, NodeName::Actor] | [NodeName::Actor, NodeName::Env] => Ok(nodes),
        _ => Err(format!(
            "{text:?}: a process runs one node, or env+actor (transport.compose)"
        )),
    }
}

/// Runs the nodes of one process, each with the context `context(name)` makes: one node as
/// [`run_node`] does, or env and actor as two threads whose per-step links are in memory.
pub fn run_process(
    nodes: &[NodeName],
    context: impl Fn(NodeName) -> NodeContext,
    transport: &LinkTransport,
) -> Result<String, NodeError> {
    match nodes {
        [name] => run_node(*name, &context(*name), transport),
        _ => run_env_with_actor(context(NodeName::Env), context(NodeName::Actor), transport),
    }
}

/// Env and actor in one process (`transport.compose`): observations and actions over in-memory
/// channels, as in-process mode, everything else over the run's links.
fn run_env_with_actor(
    env_ctx: NodeContext,
    actor_ctx: NodeContext,
    transport: &LinkTransport,
) -> Result<String, NodeError> {
    use lifelong_bus::link::mem_link;
    let p = env_ctx.spec.patience;
    let (steps_tx, mut steps_rx) = mem_link::<StepMsg>(Link::Steps.name(), 1);
    let (actions_tx, mut actions_rx) = mem_link::<ActionMsg>(Link::Actions.name(), 1);
    let mut env_links = Maker::new(NodeName::Env, &env_ctx, transport)?;
    let mut actor_links = Maker::new(NodeName::Actor, &actor_ctx, transport)?;
    let env_ports = env_ports(
        &mut env_links,
        Box::new(actions_rx.remove(0)),
        Box::new(steps_tx),
        p,
    )?;
    let actor_ports = actor_ports(
        &mut actor_links,
        &actor_ctx,
        Box::new(steps_rx.remove(0)),
        Box::new(actions_tx),
    )?;
    let live = actor_ctx.live.clone();
    let actor = crate::inprocess::spawn("actor", &live, move || run_actor(&actor_ctx, actor_ports));
    let env = run_env(&env_ctx, env_ports);
    if env.is_err() {
        // The actor would wait for steps that never come.
        live.stop.store(true, std::sync::atomic::Ordering::Relaxed);
    }
    let actor = crate::inprocess::join(actor);
    // The first failure is the cause; a node stopped by it reports only that.
    let (env, actor) = match (env, actor) {
        (Err(e), _) if !matches!(e, NodeError::Stopped) => return Err(e),
        (_, Err(e)) if !matches!(e, NodeError::Stopped) => return Err(e),
        (Err(e), _) | (_, Err(e)) => return Err(e),
        (Ok(env), Ok(actor)) => (env, actor),
    };
    Ok(format!("{}; acted until step {actor}", env_summary(&env)))
}

/// Runs node `name` of the run in this process, its links over `transport`. Returns a one-line
/// summary of what it did.
pub fn run_node(
    name: NodeName,
    ctx: &NodeContext,
    transport: &LinkTransport,
) -> Result<String, NodeError> {
    let mut m = Maker::new(name, ctx, transport)?;
    let p = ctx.spec.patience;
    let curiosity = ctx.spec.config.curiosity().is_some();
    match name {
        NodeName::Env => {
            let actions = m.receiver::<ActionMsg>(Link::Actions, Waiting::Eager)?;
            let steps = m.sender::<StepMsg>(Link::Steps, 1, p)?;
            let ports = env_ports(&mut m, actions, steps, p)?;
            Ok(env_summary(&run_env(ctx, ports)?))
        }
        NodeName::Actor => {
            let steps = m.receiver::<StepMsg>(Link::Steps, Waiting::Eager)?;
            let actions = m.sender::<ActionMsg>(Link::Actions, 1, p)?;
            let ports = actor_ports(&mut m, ctx, steps, actions)?;
            Ok(format!("acted until step {}", run_actor(ctx, ports)?))
        }
        NodeName::Learner => {
            let ports = LearnerPorts {
                rollouts: m.receiver::<RolloutMsg>(Link::Rollouts, handover(ctx))?,
                policy: m.sender::<PolicyMsg>(Link::Policy, 1, p)?,
                intrinsic: match curiosity {
                    true => Some(m.receiver::<IntrinsicMsg>(Link::Intrinsic, Waiting::Patient)?),
                    false => None,
                },
            };
            Ok(format!("last policy version {}", run_learner(ctx, ports)?))
        }
        NodeName::Curiosity => {
            let ports = CuriosityPorts {
                rollouts: m.receiver::<RolloutMsg>(Link::Rollouts, curiosity_rollouts(ctx))?,
                intrinsic: match curiosity {
                    true => Some(m.sender::<IntrinsicMsg>(Link::Intrinsic, 1, p)?),
                    false => None,
                },
            };
            Ok(format!("{} changepoints", run_curiosity(ctx, ports)?))
        }
        NodeName::ShiftScheduler => {
            let ports = SchedulerPorts {
                control_in: m.receiver::<ControlMsg>(Link::ControlToScheduler, Waiting::Patient)?,
                control_out: m.sender::<ControlMsg>(Link::ControlToEnv, 1, p)?,
                local_commands: None,
            };
            Ok(format!("{} commands handled", run_scheduler(ctx, ports)?))
        }
    }
}
