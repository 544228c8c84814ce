//! The messages a run's nodes exchange with the actor and the learner, and their link encoding:
//! the environment's steps to the actor, its actions back, each rollout to the learner (and to
//! the curiosity node), the intrinsic rewards the curiosity node computes for it, and each new
//! policy from the learner to the actor. They are not ROS topics: they go over shared memory,
//! in-memory channels or a DDS link, as [`Wire`] bytes.
//!
//! Decoding checks what a message says of itself (a rollout's `n + 1` observations for `n`
//! actions, a policy's parameter count for its network); whether it fits the run (the world's
//! observation length and actions, the run's network) is the receiving node's check.

use crate::learning::{AgentPolicy, AsRollout, RolloutRef};
use crate::{Body, Epsilon, Head, InputScaling, Memory, NetSpec, Selection};

/// The widest LSTM a policy message may name (its parameters must still fit a message).
const MAX_HIDDEN: usize = 4096;
use lifelong_msgs::wire::{Decoder, Encoder, Wire, WireError, seq_len};

/// Environment to actor, once per step: the observation to act on.
#[derive(Debug, Clone, PartialEq)]
pub struct StepMsg {
    /// The step the observation belongs to (the action will be step `step`'s).
    pub step: u64,
    /// The observation, shifts applied.
    pub obs: Vec<f32>,
    /// Reward of the previous step (`step - 1`); 0 at step 0.
    pub reward: f32,
    /// The previous step ended a soft horizon (done for learning; the world goes on).
    pub horizon_end: bool,
    /// The run is over: `obs` is the last observation and no action is wanted.
    pub last: bool,
    /// A resumed run replays its first steps: the action this step took before (the actor
    /// answers with it instead of asking its policy).
    pub replay_action: Option<u32>,
}

/// Actor to environment: the action for a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ActionMsg {
    /// The step it is for.
    pub step: u64,
    /// The action index.
    pub action: u32,
}

/// Actor to learner and curiosity: one rollout.
#[derive(Debug, Clone, PartialEq)]
pub struct RolloutMsg {
    /// Step of the first transition.
    pub first_step: u64,
    /// Floats per observation.
    pub obs_len: usize,
    /// `n + 1` observations: before each step, then after the last.
    pub obs: Vec<f32>,
    /// `n` actions.
    pub actions: Vec<u32>,
    /// `n` rewards.
    pub rewards: Vec<f32>,
    /// `n` soft-horizon ends (1 = done for learning after this step).
    pub dones: Vec<u8>,
    /// The policy version that acted.
    pub policy_version: u64,
    /// The run ends with this rollout (it may be shorter than n_steps).
    pub last: bool,
}

/// Curiosity to learner, once per rollout: the intrinsic rewards of its transitions.
#[derive(Debug, Clone, PartialEq)]
pub struct IntrinsicMsg {
    /// Step of the rollout's first transition.
    pub first_step: u64,
    /// The state-model reward `r_s` of each transition.
    pub state: Vec<f32>,
    /// The reward-model reward `r_r` of each transition; empty without a reward model.
    pub reward: Vec<f32>,
}

impl RolloutMsg {
    /// An empty rollout of up to `n_steps` transitions that starts from `step`'s observation.
    pub fn starting_at(step: &StepMsg, n_steps: usize, policy_version: u64) -> Self {
        RolloutMsg {
            first_step: step.step,
            obs_len: step.obs.len(),
            obs: step.obs.clone(),
            actions: Vec::with_capacity(n_steps),
            rewards: Vec::with_capacity(n_steps),
            dones: Vec::with_capacity(n_steps),
            policy_version,
            last: false,
        }
    }

    /// Transitions in the rollout.
    pub fn len(&self) -> usize {
        self.rollout().len()
    }

    /// Whether the rollout holds no transition.
    pub fn is_empty(&self) -> bool {
        self.rollout().is_empty()
    }

    /// The step after the last transition.
    pub fn end_step(&self) -> u64 {
        self.rollout().end_step()
    }
}

/// The learner's view of a rollout message.
impl AsRollout for RolloutMsg {
    fn rollout(&self) -> RolloutRef<'_> {
        RolloutRef {
            first_step: self.first_step,
            obs: &self.obs,
            actions: &self.actions,
            rewards: &self.rewards,
            dones: &self.dones,
            policy_version: self.policy_version,
            last: self.last,
        }
    }
}

/// Learner to actor: a new policy version.
#[derive(Debug, Clone, PartialEq)]
pub struct PolicyMsg {
    /// Increases by one per update.
    pub version: u64,
    /// What the actor acts with, as the learner's agent gives it; `None` while a resumed run
    /// replays its first steps (act as the action log says, until the checkpoint's policy comes).
    pub policy: Option<AgentPolicy>,
}

impl Wire for StepMsg {
    fn encoded_len(&self) -> usize {
        8 + 4 + 1 + 1 + 4 + seq_len(self.obs.len(), 4)
    }
    fn encode(&self, out: &mut Encoder<'_>) {
        out.u64(self.step);
        out.f32(self.reward);
        out.bool(self.horizon_end);
        out.bool(self.last);
        out.u32(self.replay_action.unwrap_or(u32::MAX));
        out.f32s(&self.obs);
    }
    fn decode(d: &mut Decoder<'_>) -> Result<Self, WireError> {
        Ok(StepMsg {
            step: d.u64()?,
            reward: d.f32()?,
            horizon_end: d.bool()?,
            last: d.bool()?,
            replay_action: Some(d.u32()?).filter(|&a| a != u32::MAX),
            obs: d.f32s()?,
        })
    }
}

impl Wire for ActionMsg {
    fn encoded_len(&self) -> usize {
        12
    }
    fn encode(&self, out: &mut Encoder<'_>) {
        out.u64(self.step);
        out.u32(self.action);
    }
    fn decode(d: &mut Decoder<'_>) -> Result<Self, WireError> {
        Ok(ActionMsg {
            step: d.u64()?,
            action: d.u32()?,
        })
    }
}

impl Wire for RolloutMsg {
    fn encoded_len(&self) -> usize {
        8 * 3
            + 1
            + seq_len(self.obs.len(), 4)
            + seq_len(self.actions.len(), 4)
            + seq_len(self.rewards.len(), 4)
            + seq_len(self.dones.len(), 1)
    }
    fn encode(&self, out: &mut Encoder<'_>) {
        out.u64(self.first_step);
        out.u64(self.obs_len as u64);
        out.u64(self.policy_version);
        out.bool(self.last);
        out.f32s(&self.obs);
        out.u32s(&self.actions);
        out.f32s(&self.rewards);
        out.blob(&self.dones);
    }
    fn decode(d: &mut Decoder<'_>) -> Result<Self, WireError> {
        let r = RolloutMsg {
            first_step: d.u64()?,
            obs_len: d.u64()? as usize,
            policy_version: d.u64()?,
            last: d.bool()?,
            obs: d.f32s()?,
            actions: d.u32s()?,
            rewards: d.f32s()?,
            dones: d.blob()?.to_vec(),
        };
        let n = r.actions.len();
        // Checked: obs_len comes from the peer, and a huge one must not wrap into a match.
        let obs_floats = (n + 1).checked_mul(r.obs_len);
        if r.rewards.len() != n || r.dones.len() != n || obs_floats != Some(r.obs.len()) {
            return Err(WireError(format!(
                "rollout of {n} actions with {} rewards, {} dones and {} observation floats of {} each",
                r.rewards.len(),
                r.dones.len(),
                r.obs.len(),
                r.obs_len
            )));
        }
        Ok(r)
    }
}

impl Wire for IntrinsicMsg {
    fn encoded_len(&self) -> usize {
        8 + seq_len(self.state.len(), 4) + seq_len(self.reward.len(), 4)
    }
    fn encode(&self, out: &mut Encoder<'_>) {
        out.u64(self.first_step);
        out.f32s(&self.state);
        out.f32s(&self.reward);
    }
    fn decode(d: &mut Decoder<'_>) -> Result<Self, WireError> {
        let m = IntrinsicMsg {
            first_step: d.u64()?,
            state: d.f32s()?,
            reward: d.f32s()?,
        };
        if !m.reward.is_empty() && m.reward.len() != m.state.len() {
            return Err(WireError(format!(
                "intrinsic rewards for {} transitions with {} reward-model rewards",
                m.state.len(),
                m.reward.len()
            )));
        }
        Ok(m)
    }
}

impl Wire for PolicyMsg {
    fn encoded_len(&self) -> usize {
        8 + 4
            + match &self.policy {
                Some(AgentPolicy::Random { .. }) => 8,
                None => 0,
                Some(AgentPolicy::Net {
                    net,
                    selection,
                    params,
                    ..
                }) => net_len(net) + selection_len(selection) + seq_len(params.len(), 4),
            }
    }
    fn encode(&self, out: &mut Encoder<'_>) {
        out.u64(self.version);
        match &self.policy {
            Some(AgentPolicy::Random { seed }) => {
                out.u32(0);
                out.u64(*seed);
            }
            None => out.u32(2),
            Some(AgentPolicy::Net {
                net,
                selection,
                params,
                by_hand,
            }) => {
                // A net the actor computes by hand is a kind of its own, so that the other
                // policies' bytes stay what they were.
                out.u32(if *by_hand { 3 } else { 1 });
                encode_net(net, out);
                encode_selection(selection, out);
                out.f32s(params);
            }
        }
    }
    fn decode(d: &mut Decoder<'_>) -> Result<Self, WireError> {
        let version = d.u64()?;
        let policy = match d.u32()? {
            0 => Some(AgentPolicy::Random { seed: d.u64()? }),
            kind @ (1 | 3) => {
                let net = decode_net(d)?;
                let selection = decode_selection(d)?;
                let params = d.f32s()?;
                let want: usize = net.layout().iter().map(|p| p.len()).sum();
                if params.len() != want {
                    return Err(WireError(format!(
                        "policy of {} parameters for a network of {want}",
                        params.len()
                    )));
                }
                Some(AgentPolicy::Net {
                    net,
                    selection,
                    params,
                    by_hand: kind == 3,
                })
            }
            2 => None,
            k => return Err(WireError(format!("policy kind {k}"))),
        };
        Ok(PolicyMsg { version, policy })
    }
}

/// Body tag and size, head tag (and the memory's two sizes), actions, input scaling (and its
/// divisor when it is not 255).
fn net_len(net: &NetSpec) -> usize {
    let divisor = match net.input_scaling {
        InputScaling::DividedBy(d) if d != 255 => 4,
        _ => 0,
    };
    let memory = if net.memory.is_some() { 8 } else { 0 };
    4 + 8 + 4 + memory + 4 + 4 + divisor
}

fn encode_net(net: &NetSpec, out: &mut Encoder<'_>) {
    match net.body {
        Body::Cnn { side } => {
            out.u32(0);
            out.u64(side as u64);
        }
        Body::Mlp { obs_len } => {
            out.u32(1);
            out.u64(obs_len as u64);
        }
    }
    // A recurrent actor-critic is a head of its own, so that the other nets' bytes stay
    // what they were before memory existed.
    match (net.head, net.memory) {
        (Head::ActorCritic, None) => out.u32(0),
        (Head::Q, _) => out.u32(1),
        (Head::ActorCritic, Some(m)) => {
            out.u32(2);
            out.u32(m.hidden as u32);
            out.u32(m.sequence_length as u32);
        }
    }
    out.u32(net.n_actions as u32);
    // 255 keeps the tag it had before other divisors existed.
    match net.input_scaling {
        InputScaling::AsIs => out.u32(0),
        InputScaling::DividedBy(255) => out.u32(1),
        InputScaling::DividedBy(d) => {
            out.u32(2);
            out.u32(d);
        }
    }
}

fn decode_net(d: &mut Decoder<'_>) -> Result<NetSpec, WireError> {
    let (tag, size) = (d.u32()?, d.u64()? as usize);
    let body = match (tag, size) {
        (0, 3..=1023) => Body::Cnn { side: size },
        (1, 1..=1_000_000) => Body::Mlp { obs_len: size },
        _ => return Err(WireError(format!("network body {tag} of size {size}"))),
    };
    let (head, memory) = match d.u32()? {
        0 => (Head::ActorCritic, None),
        1 => (Head::Q, None),
        2 => {
            let (hidden, sequence_length) = (d.u32()? as usize, d.u32()? as usize);
            if !(1..=MAX_HIDDEN).contains(&hidden) || sequence_length == 0 {
                return Err(WireError(format!(
                    "an LSTM of {hidden} units over sequences of {sequence_length}"
                )));
            }
            let memory = Memory {
                hidden,
                sequence_length,
            };
            (Head::ActorCritic, Some(memory))
        }
        k => return Err(WireError(format!("network head {k}"))),
    };
    let n_actions = d.u32()? as usize;
    if !(1..=1024).contains(&n_actions) {
        return Err(WireError(format!("{n_actions} actions")));
    }
    let input_scaling = match d.u32()? {
        0 => InputScaling::AsIs,
        1 => InputScaling::DividedBy(255),
        2 => match d.u32()? {
            d @ 2..=65_535 => InputScaling::DividedBy(d),
            d => return Err(WireError(format!("input divisor {d}"))),
        },
        k => return Err(WireError(format!("input scaling {k}"))),
    };
    Ok(NetSpec {
        body,
        head,
        n_actions,
        input_scaling,
        memory,
    })
}

fn selection_len(s: &Selection) -> usize {
    4 + match s {
        Selection::Sample => 0,
        Selection::EpsilonGreedy { epsilon, .. } => {
            8 + match epsilon {
                Epsilon::Linear { .. } => 4 + 8 * 4,
                Epsilon::Informed { .. } => 4 + 8 * 2,
            }
        }
        Selection::Softmax { .. } => 16,
    }
}

fn encode_selection(s: &Selection, out: &mut Encoder<'_>) {
    match *s {
        Selection::Sample => out.u32(0),
        Selection::EpsilonGreedy {
            epsilon,
            learning_starts,
        } => {
            out.u32(1);
            out.u64(learning_starts);
            match epsilon {
                Epsilon::Linear {
                    initial,
                    last,
                    fraction,
                    total_steps,
                } => {
                    out.u32(0);
                    out.u64(initial.to_bits());
                    out.u64(last.to_bits());
                    out.u64(fraction.to_bits());
                    out.u64(total_steps);
                }
                Epsilon::Informed { period, last } => {
                    out.u32(1);
                    out.u64(period);
                    out.u64(last.to_bits());
                }
            }
        }
        Selection::Softmax {
            temperature,
            learning_starts,
        } => {
            out.u32(2);
            out.u64(temperature.to_bits());
            out.u64(learning_starts);
        }
    }
}

fn decode_selection(d: &mut Decoder<'_>) -> Result<Selection, WireError> {
    let f = |d: &mut Decoder<'_>, what: &str| -> Result<f64, WireError> {
        let v = f64::from_bits(d.u64()?);
        if v.is_finite() {
            Ok(v)
        } else {
            Err(WireError(format!("{what} is {v}")))
        }
    };
    Ok(match d.u32()? {
        0 => Selection::Sample,
        1 => {
            let learning_starts = d.u64()?;
            let epsilon = match d.u32()? {
                0 => Epsilon::Linear {
                    initial: f(d, "initial epsilon")?,
                    last: f(d, "final epsilon")?,
                    fraction: f(d, "exploration fraction")?,
                    total_steps: d.u64()?,
                },
                1 => Epsilon::Informed {
                    period: d.u64()?,
                    last: f(d, "final epsilon")?,
                },
                k => return Err(WireError(format!("epsilon schedule {k}"))),
            };
            Selection::EpsilonGreedy {
                epsilon,
                learning_starts,
            }
        }
        2 => {
            let temperature = f(d, "temperature")?;
            if temperature <= 0.0 {
                return Err(WireError(format!("temperature {temperature}")));
            }
            Selection::Softmax {
                temperature,
                learning_starts: d.u64()?,
            }
        }
        k => return Err(WireError(format!("action selection {k}"))),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn policy_of_the_wrong_size_is_refused() {
        let net = NetSpec {
            body: Body::Mlp { obs_len: 4 },
            head: Head::ActorCritic,
            n_actions: 2,
            input_scaling: InputScaling::AsIs,
            memory: None,
        };
        let m = PolicyMsg {
            version: 1,
            policy: Some(AgentPolicy::Net {
                net,
                selection: Selection::Sample,
                params: vec![0.0; 10],
                by_hand: false,
            }),
        };
        let e = PolicyMsg::from_bytes(&m.to_bytes())
            .unwrap_err()
            .to_string();
        assert!(e.contains("10 parameters"), "{e}");
    }

    #[test]
    fn an_lstm_of_no_units_or_no_steps_is_refused() {
        let net = NetSpec {
            body: Body::Mlp { obs_len: 4 },
            head: Head::ActorCritic,
            n_actions: 2,
            input_scaling: InputScaling::AsIs,
            memory: Some(Memory {
                hidden: 3,
                sequence_length: 8,
            }),
        };
        let m = |net: NetSpec| PolicyMsg {
            version: 1,
            policy: Some(AgentPolicy::Net {
                net,
                selection: Selection::Sample,
                params: vec![0.0; net.layout().iter().map(|p| p.len()).sum()],
                by_hand: false,
            }),
        };
        assert_eq!(PolicyMsg::from_bytes(&m(net).to_bytes()).unwrap(), m(net));
        for (hidden, sequence_length) in [(0, 8), (3, 0)] {
            let bad = NetSpec {
                memory: Some(Memory {
                    hidden,
                    sequence_length,
                }),
                ..net
            };
            let e = PolicyMsg::from_bytes(&m(bad).to_bytes())
                .unwrap_err()
                .to_string();
            assert!(
                e.contains(&format!(
                    "an LSTM of {hidden} units over sequences of {sequence_length}"
                )),
                "{e}"
            );
        }
    }

    #[test]
    fn inconsistent_rollout_is_refused() {
        let mut r = RolloutMsg {
            first_step: 0,
            obs_len: 2,
            obs: vec![0.0; 4],
            actions: vec![1],
            rewards: vec![0.0],
            dones: vec![0],
            policy_version: 0,
            last: false,
        };
        assert!(RolloutMsg::from_bytes(&r.to_bytes()).is_ok());
        r.rewards.push(1.0);
        assert!(
            RolloutMsg::from_bytes(&r.to_bytes())
                .unwrap_err()
                .to_string()
                .contains("2 rewards")
        );
    }

    #[test]
    fn intrinsic_rewards_of_two_lengths_are_refused() {
        let m = IntrinsicMsg {
            first_step: 0,
            state: vec![0.5, 1.5],
            reward: vec![0.25],
        };
        let e = IntrinsicMsg::from_bytes(&m.to_bytes())
            .unwrap_err()
            .to_string();
        assert!(e.contains("2 transitions with 1 reward-model"), "{e}");
    }
}
