//! What arrives on a link, checked against the run before a node uses any of it. Within one
//! machine the peers are this run's own nodes, but a DDS link may reach another host, and a
//! message that does not fit (an observation of another length, an action the world does not
//! have, a network of another shape) would otherwise panic deep in a slice or a tensor. A misfit
//! is a [`crate::NodeError::Misfit`] naming the link, the peer and what did not fit.

use crate::link_messages::{ActionMsg, PolicyMsg, RolloutMsg, StepMsg};
use crate::node_context::RunSpec;
use lifelong_learner::AgentPolicy;
use lifelong_learner::NetSpec;

/// The sizes every message of a run must have.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunShape {
    /// Floats per observation.
    pub obs_len: usize,
    /// Actions of the world (valid actions are `0..n_actions`).
    pub n_actions: usize,
    /// The most transitions a rollout may hold.
    pub rollout_steps: usize,
    /// The network the learner trains and the actor runs.
    pub net: NetSpec,
}

impl RunShape {
    /// The shape of `spec`'s run.
    pub fn of(spec: &RunSpec) -> Self {
        RunShape {
            obs_len: spec.config.world.obs_len(),
            n_actions: spec.config.world.n_actions(),
            rollout_steps: spec.rollout_steps(),
            net: lifelong_learner::build::net_for(&spec.config),
        }
    }

    fn action(&self, what: &str, a: u32) -> Result<(), String> {
        if (a as usize) < self.n_actions {
            Ok(())
        } else {
            Err(format!(
                "{what} {a}: expected an action below {} (the world's actions)",
                self.n_actions
            ))
        }
    }

    /// A rollout: observations of the world's length, `n + 1` of them for `n` transitions of at
    /// most `rollout_steps`, each action one of the world's.
    pub fn rollout(&self, r: &RolloutMsg) -> Result<(), String> {
        let n = r.len();
        if r.obs_len != self.obs_len {
            return Err(format!(
                "rollout from step {} with observations of {} floats: expected {}",
                r.first_step, r.obs_len, self.obs_len
            ));
        }
        if n > self.rollout_steps {
            return Err(format!(
                "rollout from step {} of {n} transitions: expected at most {}",
                r.first_step, self.rollout_steps
            ));
        }
        if r.rewards.len() != n
            || r.dones.len() != n
            || (n + 1).checked_mul(self.obs_len) != Some(r.obs.len())
        {
            return Err(format!(
                "rollout from step {} of {n} actions with {} rewards, {} horizon ends and {} observation floats: expected {n}, {n} and {}",
                r.first_step,
                r.rewards.len(),
                r.dones.len(),
                r.obs.len(),
                (n + 1) * self.obs_len
            ));
        }
        if let Some(&a) = r.actions.iter().find(|&&a| a as usize >= self.n_actions) {
            self.action(&format!("rollout from step {} has action", r.first_step), a)?;
        }
        Ok(())
    }

    /// An observation for the actor (and a logged action to replay, if any).
    pub fn step(&self, s: &StepMsg) -> Result<(), String> {
        if s.obs.len() != self.obs_len {
            return Err(format!(
                "step {} with an observation of {} floats: expected {}",
                s.step,
                s.obs.len(),
                self.obs_len
            ));
        }
        match s.replay_action {
            Some(a) => self.action(&format!("step {} replays action", s.step), a),
            None => Ok(()),
        }
    }

    /// An action for the env.
    pub fn action_msg(&self, a: &ActionMsg) -> Result<(), String> {
        self.action(&format!("step {} has action", a.step), a.action)
    }

    /// A policy for the actor: a network, if any, of the run's shape.
    pub fn policy(&self, p: &PolicyMsg) -> Result<(), String> {
        match &p.policy {
            Some(AgentPolicy::Net { net, .. }) if *net != self.net => Err(format!(
                "policy version {} for a network {net:?}: expected {:?}",
                p.version, self.net
            )),
            Some(AgentPolicy::Net { params, .. }) => {
                let want: usize = self.net.layout().iter().map(|l| l.len()).sum();
                if params.len() == want {
                    Ok(())
                } else {
                    Err(format!(
                        "policy version {} of {} parameters: expected {want}",
                        p.version,
                        params.len()
                    ))
                }
            }
            _ => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use lifelong_learner::{Body, Head, InputScaling, Selection};

    /// CartPole's shape: 4 floats, 2 actions, PPO's MLP; rollouts of at most 8 steps.
    fn cartpole() -> RunShape {
        RunShape {
            obs_len: 4,
            n_actions: 2,
            rollout_steps: 8,
            net: NetSpec {
                body: Body::Mlp { obs_len: 4 },
                head: Head::ActorCritic,
                n_actions: 2,
                input_scaling: InputScaling::AsIs,
                memory: None,
            },
        }
    }

    fn rollout(n: usize) -> RolloutMsg {
        RolloutMsg {
            first_step: 16,
            obs_len: 4,
            obs: vec![0.0; (n + 1) * 4],
            actions: vec![1; n],
            rewards: vec![0.0; n],
            dones: vec![0; n],
            policy_version: 3,
            last: false,
        }
    }

    #[test]
    fn a_rollout_of_the_runs_shape_fits_even_the_empty_last_one() {
        assert_eq!(cartpole().rollout(&rollout(8)), Ok(()));
        assert_eq!(cartpole().rollout(&rollout(0)), Ok(()));
    }

    #[test]
    fn each_misfit_of_a_rollout_is_named() {
        let shape = cartpole();
        let mut r = rollout(2);
        r.obs_len = 5;
        r.obs = vec![0.0; 15];
        let e = shape.rollout(&r).unwrap_err();
        assert!(e.contains("observations of 5 floats: expected 4"), "{e}");

        let e = shape.rollout(&rollout(9)).unwrap_err();
        assert!(e.contains("of 9 transitions: expected at most 8"), "{e}");

        let mut r = rollout(3);
        r.actions[2] = 2;
        let e = shape.rollout(&r).unwrap_err();
        assert!(
            e.contains("has action 2: expected an action below 2"),
            "{e}"
        );

        // The in-memory links do not decode, so the lengths are checked here too.
        let mut r = rollout(3);
        r.rewards.pop();
        let e = shape.rollout(&r).unwrap_err();
        assert!(e.contains("with 2 rewards"), "{e}");
    }

    #[test]
    fn steps_actions_and_policies_that_do_not_fit() {
        let shape = cartpole();
        let step = |obs: usize, replay_action| StepMsg {
            step: 5,
            obs: vec![0.0; obs],
            reward: 0.0,
            horizon_end: false,
            last: false,
            replay_action,
        };
        assert_eq!(shape.step(&step(4, Some(1))), Ok(()));
        assert!(
            shape
                .step(&step(3, None))
                .unwrap_err()
                .contains("3 floats: expected 4")
        );
        assert!(
            shape
                .step(&step(4, Some(7)))
                .unwrap_err()
                .contains("replays action 7")
        );
        let a = ActionMsg { step: 5, action: 2 };
        assert!(
            shape
                .action_msg(&a)
                .unwrap_err()
                .contains("step 5 has action 2")
        );

        let want: usize = shape.net.layout().iter().map(|l| l.len()).sum();
        let policy = |net: NetSpec, n: usize| PolicyMsg {
            version: 1,
            policy: Some(AgentPolicy::Net {
                net,
                selection: Selection::Sample,
                params: vec![0.0; n],
                by_hand: false,
            }),
        };
        assert_eq!(shape.policy(&policy(shape.net, want)), Ok(()));
        let e = shape.policy(&policy(shape.net, want - 1)).unwrap_err();
        assert!(e.contains(&format!("expected {want}")), "{e}");
        let other = NetSpec {
            n_actions: 3,
            ..shape.net
        };
        assert!(
            shape
                .policy(&policy(other, want))
                .unwrap_err()
                .contains("for a network")
        );
        let random = PolicyMsg {
            version: 1,
            policy: Some(AgentPolicy::Random { seed: 1 }),
        };
        assert_eq!(shape.policy(&random), Ok(()));
    }
}
