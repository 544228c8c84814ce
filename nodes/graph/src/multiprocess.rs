//! Multi-process mode: each node a process of its own, each link over iceoryx2 shared memory or
//! DDS (`transport.links`). The loops are the ones in-process mode runs and the ports come from
//! the same table (the crate's `wiring` module); only the links' medium differs.

use crate::links::{Link, LinkTransport, NodeName};
use crate::node_context::{NodeContext, NodeError};
use crate::nodes::*;
use crate::wiring::{LinkMessage, MemoryLinks, NodePorts, PortSource};
use lifelong_bus::link::{Receiver, Sender};
use lifelong_bus::shm::{ShmNode, Waiting};
use lifelong_config::{LinkMedia, LinkMedium};
use std::time::Duration;

/// Makes the ports of one node, each over its link's medium.
struct Maker {
    media: LinkMedia,
    shm: Option<ShmNode>,
    dds: Option<crate::node_context::SharedRosNode>,
    /// How long a sender waits for its readers.
    patience: Duration,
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
            patience: ctx.spec.patience,
        })
    }

    /// The medium `link` travels over.
    fn medium(&self, link: Link) -> LinkMedium {
        self.media.medium(link.setting())
    }
}

impl PortSource for Maker {
    fn sender<T: LinkMessage>(&mut self, link: Link) -> Result<Box<dyn Sender<T>>, NodeError> {
        let (name, readers, p) = (link.name(), link.readers().len(), self.patience);
        Ok(match (self.medium(link), &self.shm, &self.dds) {
            (LinkMedium::Shm, Some(s), _) => Box::new(s.sender::<T>(name, readers, p)?),
            (LinkMedium::Dds, _, Some(n)) => {
                Box::new(lifelong_bus::dds_link::sender::<T>(n, name, p)?)
            }
            _ => unreachable!("Maker::new made the ports every medium in use needs"),
        })
    }

    fn receiver<T: LinkMessage>(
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

/// One node's ports in a process of several: the links between the process's own nodes in
/// memory, the rest over the run's media.
struct InProcess<'a> {
    nodes: &'a [NodeName],
    memory: &'a mut MemoryLinks,
    medium: Maker,
}

impl PortSource for InProcess<'_> {
    fn sender<T: LinkMessage>(&mut self, link: Link) -> Result<Box<dyn Sender<T>>, NodeError> {
        match link.within(self.nodes) {
            true => self.memory.sender(link),
            false => self.medium.sender(link),
        }
    }

    fn receiver<T: LinkMessage>(
        &mut self,
        link: Link,
        waiting: Waiting,
    ) -> Result<Box<dyn Receiver<T>>, NodeError> {
        match link.within(self.nodes) {
            true => self.memory.receiver(link, waiting),
            false => self.medium.receiver(link, waiting),
        }
    }
}

fn transport_error(reason: &str) -> NodeError {
    lifelong_bus::link::LinkError::Transport {
        link: "transport".into(),
        reason: reason.into(),
    }
    .into()
}

/// Runs one node's loop on its ports; a one-line summary of what it did.
fn run_ports(ctx: &NodeContext, ports: NodePorts) -> Result<String, NodeError> {
    Ok(match ports {
        NodePorts::Env(p) => {
            let r = run_env(ctx, p)?;
            format!(
                "{} steps, reward sum {}, {} shift events",
                r.steps, r.reward_sum, r.events
            )
        }
        NodePorts::Actor(p) => format!("acted until step {}", run_actor(ctx, p)?),
        NodePorts::Learner(p) => format!("last policy version {}", run_learner(ctx, p)?),
        NodePorts::Curiosity(p) => format!("{} changepoints", run_curiosity(ctx, p)?),
        NodePorts::Scheduler(p) => format!("{} commands handled", run_scheduler(ctx, p)?),
    })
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

/// Runs the nodes of one process, each with the context `context(name)` makes: the links
/// between them in memory, as in-process mode has them, the rest over `transport`. All but the
/// last node run as threads; a failure stops them all, and the first failure is the one
/// reported (a node stopped by it reports only that).
pub fn run_process(
    nodes: &[NodeName],
    context: impl Fn(NodeName) -> NodeContext,
    transport: &LinkTransport,
) -> Result<String, NodeError> {
    if let [name] = nodes {
        // One node: nothing in memory, and its summary as `run_node` gives it.
        return run_node(*name, &context(*name), transport);
    }
    let Some((&last, others)) = nodes.split_last() else {
        return Ok(String::new());
    };
    let mut memory = MemoryLinks::default();
    let mut wired = Vec::with_capacity(nodes.len());
    for &name in nodes {
        let ctx = context(name);
        let mut src = InProcess {
            nodes,
            memory: &mut memory,
            medium: Maker::new(name, &ctx, transport)?,
        };
        let ports = crate::wiring::ports(name, &mut src, &ctx)?;
        wired.push((ctx, ports));
    }
    let (last_ctx, last_ports) = wired.pop().expect("one context per node");
    let live = last_ctx.live.clone();
    let threads: Vec<_> = others
        .iter()
        .zip(wired)
        .map(|(&name, (ctx, ports))| {
            let run = move || run_ports(&ctx, ports);
            (name, crate::inprocess::spawn(name.as_str(), &live, run))
        })
        .collect();
    let mine = run_ports(&last_ctx, last_ports);
    if mine.is_err() {
        // The others would wait for messages that never come.
        live.stop.store(true, std::sync::atomic::Ordering::Relaxed);
    }
    let mut results: Vec<(NodeName, Result<String, NodeError>)> = threads
        .into_iter()
        .map(|(name, h)| (name, crate::inprocess::join(h)))
        .collect();
    results.push((last, mine));
    if let Some(i) = results
        .iter()
        .position(|(_, r)| matches!(r, Err(e) if !matches!(e, NodeError::Stopped)))
        .or_else(|| results.iter().position(|(_, r)| r.is_err()))
    {
        return results.swap_remove(i).1;
    }
    let summaries: Vec<String> = results
        .into_iter()
        .map(|(name, r)| format!("{name}: {}", r.expect("no failure is left")))
        .collect();
    Ok(summaries.join("; "))
}

/// Runs node `name` of the run in this process, its links over `transport`. Returns a one-line
/// summary of what it did.
pub fn run_node(
    name: NodeName,
    ctx: &NodeContext,
    transport: &LinkTransport,
) -> Result<String, NodeError> {
    let mut medium = Maker::new(name, ctx, transport)?;
    let ports = crate::wiring::ports(name, &mut medium, ctx)?;
    run_ports(ctx, ports)
}
