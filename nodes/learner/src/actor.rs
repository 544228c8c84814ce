//! The actor's core: observations in, actions out, rollouts of `n_steps` collected, and in
//! lock-step a new policy adopted after each rollout before the next action, so that no action
//! is ever taken by a stale version. Collecting rollouts belongs with the algorithms (as in SB3,
//! where it is the algorithm's `collect_rollouts`); the actor node is this core behind its links,
//! and it opens none itself: its shell feeds it steps and policies and sends what it returns.

use crate::messages::{ActionMsg, PolicyMsg, RolloutMsg, StepMsg};
use crate::{AgentPolicy, Params, Policy};
use lifelong_env::scripted::RandomPolicy;
use lifelong_numerics::rng::{Xoshiro256PlusPlus, mix64};

/// A step or a policy that breaks the actor's protocol with the environment or the learner.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ActorError {
    /// Policies come in version order, one per rollout.
    #[error("policy version {got} arrived after version {had}")]
    VersionOrder {
        /// The version acting.
        had: u64,
        /// The version that came.
        got: u64,
    },
    /// A replaying policy needs the action the step took before.
    #[error("step {0} has no logged action to replay")]
    NoReplayAction(u64),
    /// A step came while the actor waited for the policy of the next rollout.
    #[error("step {0} arrived before the policy that acts on it")]
    PolicyAwaited(u64),
    /// A policy came with no rollout waiting for it.
    #[error("policy version {0} arrived with no rollout waiting for it")]
    NoRolloutClosed(u64),
}

/// The actor's two peers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Peer {
    /// Sends steps, takes actions.
    Environment,
    /// Takes rollouts, sends policies.
    Learner,
}

impl ActorError {
    /// The peer whose message broke the protocol.
    pub fn peer(&self) -> Peer {
        match self {
            ActorError::VersionOrder { .. } | ActorError::NoRolloutClosed(_) => Peer::Learner,
            ActorError::NoReplayAction(_) | ActorError::PolicyAwaited(_) => Peer::Environment,
        }
    }
}

/// What the actor does with a step.
#[derive(Debug, Clone, PartialEq)]
pub enum Observed {
    /// Send this action to the environment.
    Act(ActionMsg),
    /// Hand this rollout on. Unless it is the last, the step that closed it waits for the next
    /// policy: [`ActorCore::adopt`] acts on it.
    Rollout(RolloutMsg),
}

enum Acting {
    Replay,
    Random(RandomPolicy),
    Net(Box<Policy>),
}

impl Acting {
    fn new(policy: Option<AgentPolicy>, n_actions: usize) -> Self {
        match policy {
            None => Acting::Replay,
            Some(AgentPolicy::Random { seed }) => {
                Acting::Random(RandomPolicy::new(n_actions, seed))
            }
            Some(AgentPolicy::Net {
                net,
                selection,
                params,
                by_hand,
            }) => {
                let params = Params {
                    layout: net.layout(),
                    values: params,
                };
                Acting::Net(Box::new(match by_hand {
                    true => Policy::by_hand(net, params, selection),
                    false => Policy::new(net, &params, selection),
                }))
            }
        }
    }
}

/// The actor's draws (sampling, epsilon coins): a stream per rollout, seeded by the run's seed
/// and the rollout's first step, so that a resumed run draws what the original drew.
fn rollout_rng(seed: u64, first_step: u64) -> Xoshiro256PlusPlus {
    Xoshiro256PlusPlus::seed_from_u64(mix64(seed ^ 0xAC7 ^ first_step.rotate_left(24)))
}

/// The policy acting, the rollout being collected, and the step waiting for a new policy.
pub struct ActorCore {
    n_steps: usize,
    n_actions: usize,
    seed: u64,
    version: u64,
    acting: Acting,
    rng: Xoshiro256PlusPlus,
    rollout: Option<RolloutMsg>,
    waiting: Option<StepMsg>,
}

impl ActorCore {
    /// An actor that acts with `first` (the learner's version 0, or a resumed run's replay),
    /// collects rollouts of `n_steps` transitions and draws from the run's `seed`.
    pub fn new(first: PolicyMsg, n_steps: usize, n_actions: usize, seed: u64) -> Self {
        ActorCore {
            n_steps,
            n_actions,
            seed,
            version: first.version,
            acting: Acting::new(first.policy, n_actions),
            rng: rollout_rng(seed, 0),
            rollout: None,
            waiting: None,
        }
    }

    /// The version of the policy acting.
    pub fn version(&self) -> u64 {
        self.version
    }

    /// Takes the environment's step: the transition it completes joins the rollout; then the
    /// step is acted on, or it closes the rollout.
    pub fn observe(&mut self, step: StepMsg) -> Result<Observed, ActorError> {
        if self.waiting.is_some() {
            return Err(ActorError::PolicyAwaited(step.step));
        }
        let (n_steps, version) = (self.n_steps, self.version);
        let rollout = self
            .rollout
            .get_or_insert_with(|| RolloutMsg::starting_at(&step, n_steps, version));
        if step.step > rollout.first_step {
            // The observation after the previous transition, and that transition's outcome.
            rollout.obs.extend_from_slice(&step.obs);
            rollout.rewards.push(step.reward);
            rollout.dones.push(step.horizon_end as u8);
        }
        if rollout.len() == n_steps || step.last {
            let mut full = self.rollout.take().expect("open rollout");
            full.last = step.last;
            if !step.last {
                self.waiting = Some(step);
            }
            return Ok(Observed::Rollout(full));
        }
        self.act(&step).map(Observed::Act)
    }

    /// Adopts the policy that learned from the rollout just handed on, opens the next rollout
    /// at the step that closed it, and acts on that step.
    pub fn adopt(&mut self, policy: PolicyMsg) -> Result<ActionMsg, ActorError> {
        let Some(step) = self.waiting.take() else {
            return Err(ActorError::NoRolloutClosed(policy.version));
        };
        if policy.version != self.version + 1 {
            return Err(ActorError::VersionOrder {
                had: self.version,
                got: policy.version,
            });
        }
        self.version = policy.version;
        self.acting = Acting::new(policy.policy, self.n_actions);
        self.rollout = Some(RolloutMsg::starting_at(&step, self.n_steps, self.version));
        self.rng = rollout_rng(self.seed, step.step);
        self.act(&step)
    }

    fn act(&mut self, step: &StepMsg) -> Result<ActionMsg, ActorError> {
        let action = match (&mut self.acting, step.replay_action) {
            (Acting::Replay, Some(a)) => a,
            (Acting::Replay, None) => return Err(ActorError::NoReplayAction(step.step)),
            (Acting::Random(p), _) => p.act() as u32,
            (Acting::Net(p), _) => p.act(&step.obs, step.step, step.horizon_end, &mut self.rng),
        };
        self.rollout
            .as_mut()
            .expect("a rollout is open while acting")
            .actions
            .push(action);
        Ok(ActionMsg {
            step: step.step,
            action,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn step(t: u64, replay_action: Option<u32>) -> StepMsg {
        StepMsg {
            step: t,
            obs: vec![t as f32; 2],
            reward: t as f32 / 10.0,
            horizon_end: t == 3,
            last: false,
            replay_action,
        }
    }

    fn random(version: u64) -> PolicyMsg {
        PolicyMsg {
            version,
            policy: Some(AgentPolicy::Random { seed: 7 }),
        }
    }

    fn act(core: &mut ActorCore, s: StepMsg) -> ActionMsg {
        match core.observe(s).unwrap() {
            Observed::Act(a) => a,
            Observed::Rollout(r) => panic!("rollout at {}", r.first_step),
        }
    }

    #[test]
    fn a_rollout_holds_n_transitions_and_the_next_policy_acts_on_the_step_that_closed_it() {
        let mut core = ActorCore::new(random(0), 4, 3, 1);
        let actions: Vec<u32> = (0..4)
            .map(|t| act(&mut core, step(t, None)).action)
            .collect();
        let Observed::Rollout(r) = core.observe(step(4, None)).unwrap() else {
            panic!("four transitions close the rollout");
        };
        assert_eq!((r.first_step, r.len(), r.policy_version), (0, 4, 0));
        assert_eq!(r.actions, actions);
        // Five observations (before each step, then after the last), the rewards and dones of
        // the transitions 0..4 as steps 1..=4 report them.
        assert_eq!(r.obs, [0.0, 0.0, 1.0, 1.0, 2.0, 2.0, 3.0, 3.0, 4.0, 4.0]);
        assert_eq!(r.rewards, [0.1, 0.2, 0.3, 0.4]);
        assert_eq!(r.dones, [0, 0, 1, 0]);
        assert!(!r.last);
        // Until the learner answers, no step is taken.
        assert_eq!(
            core.observe(step(5, None)),
            Err(ActorError::PolicyAwaited(5))
        );
        let a = core.adopt(random(1)).unwrap();
        assert_eq!(a.step, 4);
        assert_eq!(core.version(), 1);
        let b = act(&mut core, step(5, None));
        assert_eq!(b.step, 5);
    }

    #[test]
    fn policies_come_in_version_order_and_only_when_asked_for() {
        let mut core = ActorCore::new(random(0), 1, 3, 1);
        assert_eq!(core.adopt(random(1)), Err(ActorError::NoRolloutClosed(1)));
        act(&mut core, step(0, None));
        assert!(matches!(
            core.observe(step(1, None)),
            Ok(Observed::Rollout(_))
        ));
        let e = core.adopt(random(2)).unwrap_err();
        assert_eq!(e, ActorError::VersionOrder { had: 0, got: 2 });
        assert_eq!(e.peer(), Peer::Learner);
    }

    #[test]
    fn a_replaying_policy_answers_with_the_logged_action() {
        let replay = PolicyMsg {
            version: 0,
            policy: None,
        };
        let mut core = ActorCore::new(replay, 8, 3, 1);
        assert_eq!(act(&mut core, step(0, Some(2))).action, 2);
        assert_eq!(act(&mut core, step(1, Some(0))).action, 0);
        let e = core.observe(step(2, None)).unwrap_err();
        assert_eq!(e, ActorError::NoReplayAction(2));
        assert_eq!(e.peer(), Peer::Environment);
    }

    #[test]
    fn the_last_step_closes_a_short_rollout() {
        let mut core = ActorCore::new(random(0), 8, 3, 1);
        act(&mut core, step(0, None));
        act(&mut core, step(1, None));
        let last = StepMsg {
            last: true,
            ..step(2, None)
        };
        let Observed::Rollout(r) = core.observe(last).unwrap() else {
            panic!("the last step closes the rollout");
        };
        assert!(r.last);
        assert_eq!((r.len(), r.end_step()), (2, 2));
    }

    #[test]
    fn the_same_seed_and_steps_draw_the_same_actions() {
        let run = || {
            let mut core = ActorCore::new(random(0), 3, 3, 9);
            let mut out = Vec::new();
            for t in 0..10 {
                match core.observe(step(t, None)).unwrap() {
                    Observed::Act(a) => out.push(a.action),
                    Observed::Rollout(_) => {
                        out.push(core.adopt(random(core.version() + 1)).unwrap().action)
                    }
                }
            }
            out
        };
        assert_eq!(run(), run());
    }
}
