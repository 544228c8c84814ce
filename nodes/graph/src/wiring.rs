//! Who talks to whom, over what: each node's ports made from its links, written once for every
//! mode. A [`PortSource`] makes one end of a link: [`MemoryLinks`] in memory (in-process mode,
//! and the links inside a process that holds both their ends, such as env and actor composed),
//! the multi-process maker over shared memory or DDS. Which node writes and which read each link
//! is the link table's ([`Link::writer`], [`Link::readers`]); how each reader waits is decided
//! here, once.

use crate::link_messages::{ActionMsg, ControlMsg, IntrinsicMsg, PolicyMsg, RolloutMsg, StepMsg};
use crate::links::{Link, NodeName};
use crate::node_context::{NodeContext, NodeError};
use crate::nodes::{ActorPorts, CuriosityPorts, EnvPorts, LearnerPorts, SchedulerPorts};
use lifelong_bus::link::{MemReceiver, MemSender, Receiver, Sender, mem_link};
use lifelong_bus::shm::Waiting;
use lifelong_bus::wire::Wire;
use std::any::Any;
use std::collections::HashMap;

/// A message that may travel on a link of any medium.
pub(crate) trait LinkMessage: Wire + Clone + Send + 'static {}
impl<T: Wire + Clone + Send + 'static> LinkMessage for T {}

/// Makes the ends of links.
pub(crate) trait PortSource {
    /// The writing end of `link`.
    fn sender<T: LinkMessage>(&mut self, link: Link) -> Result<Box<dyn Sender<T>>, NodeError>;
    /// A reading end of `link`, waiting as `waiting` says where the medium can choose.
    fn receiver<T: LinkMessage>(
        &mut self,
        link: Link,
        waiting: Waiting,
    ) -> Result<Box<dyn Receiver<T>>, NodeError>;
}

/// Links in memory: each made whole on the first request of either end, with as many readers as
/// the link table gives it, and its ends handed out one at a time.
#[derive(Default)]
pub(crate) struct MemoryLinks {
    senders: HashMap<Link, Box<dyn Any + Send>>,
    receivers: HashMap<Link, Box<dyn Any + Send>>,
}

impl MemoryLinks {
    fn open<T: LinkMessage>(&mut self, link: Link) {
        // Both ends go in together and stay (a taken writer leaves `None`).
        if let std::collections::hash_map::Entry::Vacant(writer) = self.senders.entry(link) {
            let (tx, rx) = mem_link::<T>(link.name(), link.readers().len());
            writer.insert(Box::new(Some(tx)));
            self.receivers.insert(link, Box::new(rx));
        }
    }
}

fn taken(link: Link, end: &str) -> NodeError {
    lifelong_bus::link::LinkError::Transport {
        link: link.name().into(),
        reason: format!("its {end} was asked for more often than the link table has it"),
    }
    .into()
}

impl PortSource for MemoryLinks {
    fn sender<T: LinkMessage>(&mut self, link: Link) -> Result<Box<dyn Sender<T>>, NodeError> {
        self.open::<T>(link);
        let slot = self.senders.get_mut(&link).and_then(|s| s.downcast_mut());
        match slot.and_then(Option::<MemSender<T>>::take) {
            Some(tx) => Ok(Box::new(tx)),
            None => Err(taken(link, "writer")),
        }
    }

    fn receiver<T: LinkMessage>(
        &mut self,
        link: Link,
        _waiting: Waiting,
    ) -> Result<Box<dyn Receiver<T>>, NodeError> {
        self.open::<T>(link);
        let ends = self.receivers.get_mut(&link).and_then(|r| r.downcast_mut());
        match ends.filter(|e: &&mut Vec<MemReceiver<T>>| !e.is_empty()) {
            Some(ends) => Ok(Box::new(ends.remove(0))),
            None => Err(taken(link, "reader")),
        }
    }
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

/// The environment's ports. Steps and actions are the lock-step pair: their readers never sleep.
pub(crate) fn env_ports(src: &mut impl PortSource) -> Result<EnvPorts, NodeError> {
    Ok(EnvPorts {
        actions: src.receiver::<ActionMsg>(Link::Actions, Waiting::Eager)?,
        steps: src.sender::<StepMsg>(Link::Steps)?,
        control_in: src.receiver::<ControlMsg>(Link::ControlToEnv, Waiting::Patient)?,
        control_out: src.sender::<ControlMsg>(Link::ControlToScheduler)?,
    })
}

/// The actor's ports.
pub(crate) fn actor_ports(
    src: &mut impl PortSource,
    ctx: &NodeContext,
) -> Result<ActorPorts, NodeError> {
    Ok(ActorPorts {
        steps: src.receiver::<StepMsg>(Link::Steps, Waiting::Eager)?,
        actions: src.sender::<ActionMsg>(Link::Actions)?,
        policy: src.receiver::<PolicyMsg>(Link::Policy, handover(ctx))?,
        rollouts: src.sender::<RolloutMsg>(Link::Rollouts)?,
    })
}

/// The learner's ports; intrinsic rewards come only with Reactive Exploration.
pub(crate) fn learner_ports(
    src: &mut impl PortSource,
    ctx: &NodeContext,
) -> Result<LearnerPorts, NodeError> {
    Ok(LearnerPorts {
        rollouts: src.receiver::<RolloutMsg>(Link::Rollouts, handover(ctx))?,
        policy: src.sender::<PolicyMsg>(Link::Policy)?,
        intrinsic: match ctx.spec.config.curiosity().is_some() {
            true => Some(src.receiver::<IntrinsicMsg>(Link::Intrinsic, Waiting::Patient)?),
            false => None,
        },
    })
}

/// The curiosity node's ports.
pub(crate) fn curiosity_ports(
    src: &mut impl PortSource,
    ctx: &NodeContext,
) -> Result<CuriosityPorts, NodeError> {
    Ok(CuriosityPorts {
        rollouts: src.receiver::<RolloutMsg>(Link::Rollouts, curiosity_rollouts(ctx))?,
        intrinsic: match ctx.spec.config.curiosity().is_some() {
            true => Some(src.sender::<IntrinsicMsg>(Link::Intrinsic)?),
            false => None,
        },
    })
}

/// The shift scheduler's ports; commands from the caller (not ROS) are the caller's to add.
pub(crate) fn scheduler_ports(src: &mut impl PortSource) -> Result<SchedulerPorts, NodeError> {
    Ok(SchedulerPorts {
        control_in: src.receiver::<ControlMsg>(Link::ControlToScheduler, Waiting::Patient)?,
        control_out: src.sender::<ControlMsg>(Link::ControlToEnv)?,
        local_commands: None,
    })
}

/// A node's ports.
pub(crate) enum NodePorts {
    /// The environment's.
    Env(EnvPorts),
    /// The actor's.
    Actor(ActorPorts),
    /// The learner's.
    Learner(LearnerPorts),
    /// The curiosity node's.
    Curiosity(CuriosityPorts),
    /// The shift scheduler's.
    Scheduler(SchedulerPorts),
}

/// Node `name`'s ports from `src`.
pub(crate) fn ports(
    name: NodeName,
    src: &mut impl PortSource,
    ctx: &NodeContext,
) -> Result<NodePorts, NodeError> {
    Ok(match name {
        NodeName::Env => NodePorts::Env(env_ports(src)?),
        NodeName::Actor => NodePorts::Actor(actor_ports(src, ctx)?),
        NodeName::Learner => NodePorts::Learner(learner_ports(src, ctx)?),
        NodeName::Curiosity => NodePorts::Curiosity(curiosity_ports(src, ctx)?),
        NodeName::ShiftScheduler => NodePorts::Scheduler(scheduler_ports(src)?),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_link_is_read_by_the_nodes_whose_ports_read_it() {
        // The table's readers are the nodes whose port functions take a reading end: asking
        // memory for one end more than the table has must fail, and for exactly as many succeed.
        for link in Link::ALL {
            let mut m = MemoryLinks::default();
            for _ in link.readers() {
                assert!(
                    m.receiver::<StepMsg>(link, Waiting::Eager).is_ok(),
                    "{link:?}"
                );
            }
            assert!(
                m.receiver::<StepMsg>(link, Waiting::Eager).is_err(),
                "{link:?}"
            );
            assert!(m.sender::<StepMsg>(link).is_ok());
            assert!(m.sender::<StepMsg>(link).is_err());
        }
    }

    #[test]
    fn a_memory_link_carries_every_message_to_every_reader() {
        let mut m = MemoryLinks::default();
        let mut learner = m
            .receiver::<ActionMsg>(Link::Rollouts, Waiting::Eager)
            .unwrap();
        let mut tx = m.sender::<ActionMsg>(Link::Rollouts).unwrap();
        let mut curiosity = m
            .receiver::<ActionMsg>(Link::Rollouts, Waiting::Eager)
            .unwrap();
        let a = ActionMsg { step: 3, action: 1 };
        tx.send(&a).unwrap();
        let patience = std::time::Duration::from_secs(1);
        assert_eq!(learner.recv_timeout(patience).unwrap(), Some(a));
        assert_eq!(curiosity.recv_timeout(patience).unwrap(), Some(a));
    }

    #[test]
    fn the_links_within_env_and_actor_are_the_lock_step_pair() {
        let within: Vec<Link> = Link::ALL
            .into_iter()
            .filter(|l| l.within(&[NodeName::Env, NodeName::Actor]))
            .collect();
        assert_eq!(within, [Link::Steps, Link::Actions]);
        for link in Link::ALL {
            assert!(link.within(&NodeName::ALL), "{link:?}");
            assert!(!link.readers().contains(&link.writer()), "{link:?}");
        }
    }
}
