//! The actor node's shell: steps in, actions out, rollouts on, policies adopted; the core is
//! [`lifelong_learner::actor::ActorCore`].

use super::wait;
use crate::fit::RunShape;
use crate::link_messages::{ActionMsg, PolicyMsg, RolloutMsg, StepMsg};
use crate::links::Link;
use crate::links::NodeName;
use crate::node_context::{NodeContext, NodeError};
use lifelong_bus::link::{Receiver, Sender};
use lifelong_learner::actor::{ActorCore, ActorError, Observed, Peer};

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
        let action = match core.observe(step).map_err(protocol)? {
            Observed::Act(action) => action,
            Observed::Rollout(rollout) => {
                ports.rollouts.send(&rollout)?;
                if rollout.last {
                    return Ok(rollout.end_step());
                }
                core.adopt(next_policy(&mut ports)?).map_err(protocol)?
            }
        };
        ports.actions.send(&action)?;
    }
}

/// A broken protocol is the transport failing on the link the peer's message came by.
fn protocol(e: ActorError) -> NodeError {
    let link = match e.peer() {
        Peer::Environment => Link::Steps,
        Peer::Learner => Link::Policy,
    };
    lifelong_bus::link::LinkError::Transport {
        link: link.name().into(),
        reason: e.to_string(),
    }
    .into()
}
