//! The messages that travel between the nodes of a run (not ROS topics: these are the per-step
//! and per-rollout data that go over shared memory or in-memory channels).

use lifelong_learner::learning::{AgentPolicy, AsRollout, RolloutRef};
use lifelong_learner::{Body, Epsilon, Head, InputScaling, NetSpec, Selection};
use lifelong_msgs::ShiftCommand;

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

/// Between the shift scheduler and the environment.
#[derive(Debug, Clone, PartialEq)]
pub enum ControlMsg {
    /// Scheduler to environment: apply this command.
    Inject(ShiftCommand),
    /// Environment to scheduler: the step it takes effect, or why not.
    InjectReply {
        /// The command's id.
        request_id: String,
        /// Effective step, or the reason for refusing.
        result: Result<u64, String>,
    },
    /// Environment to scheduler: the run is over.
    Finished,
}

// ---------------------------------------------------------------------------------------------
// Shared-memory encoding

use lifelong_bus::wire::{Decoder, Encoder, Wire, WireError, seq_len};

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
            }) => {
                out.u32(1);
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
            1 => {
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
                })
            }
            2 => None,
            k => return Err(WireError(format!("policy kind {k}"))),
        };
        Ok(PolicyMsg { version, policy })
    }
}

/// Body tag and size, head tag, actions, input scaling (and its divisor when it is not 255).
fn net_len(net: &NetSpec) -> usize {
    let divisor = match net.input_scaling {
        InputScaling::DividedBy(d) if d != 255 => 4,
        _ => 0,
    };
    4 + 8 + 4 + 4 + 4 + divisor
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
    out.u32(match net.head {
        Head::ActorCritic => 0,
        Head::Q => 1,
    });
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
    let head = match d.u32()? {
        0 => Head::ActorCritic,
        1 => Head::Q,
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

impl ControlMsg {
    fn cdr(command: &ShiftCommand) -> Vec<u8> {
        lifelong_msgs::to_cdr(command).expect("a ShiftCommand always encodes")
    }
}

impl Wire for ControlMsg {
    fn encoded_len(&self) -> usize {
        4 + match self {
            ControlMsg::Inject(c) => seq_len(Self::cdr(c).len(), 1),
            ControlMsg::InjectReply { request_id, result } => {
                seq_len(request_id.len(), 1)
                    + 4
                    + match result {
                        Ok(_) => 8,
                        Err(reason) => seq_len(reason.len(), 1),
                    }
            }
            ControlMsg::Finished => 0,
        }
    }
    fn encode(&self, out: &mut Encoder<'_>) {
        match self {
            ControlMsg::Inject(c) => {
                out.u32(0);
                out.blob(&Self::cdr(c));
            }
            ControlMsg::InjectReply { request_id, result } => {
                out.u32(1);
                out.blob(request_id.as_bytes());
                match result {
                    Ok(step) => {
                        out.u32(0);
                        out.u64(*step);
                    }
                    Err(reason) => {
                        out.u32(1);
                        out.blob(reason.as_bytes());
                    }
                }
            }
            ControlMsg::Finished => out.u32(2),
        }
    }
    fn decode(d: &mut Decoder<'_>) -> Result<Self, WireError> {
        let text = |b: &[u8]| String::from_utf8(b.to_vec()).map_err(|e| WireError(e.to_string()));
        match d.u32()? {
            0 => Ok(ControlMsg::Inject(
                lifelong_msgs::from_cdr(d.blob()?).map_err(|e| WireError(e.to_string()))?,
            )),
            1 => {
                let request_id = text(d.blob()?)?;
                let result = match d.u32()? {
                    0 => Ok(d.u64()?),
                    1 => Err(text(d.blob()?)?),
                    k => return Err(WireError(format!("reply kind {k}"))),
                };
                Ok(ControlMsg::InjectReply { request_id, result })
            }
            2 => Ok(ControlMsg::Finished),
            k => Err(WireError(format!("control kind {k}"))),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn round_trip<T: Wire + PartialEq + std::fmt::Debug>(m: T) {
        let bytes = m.to_bytes();
        assert_eq!(bytes.len(), m.encoded_len());
        assert_eq!(T::from_bytes(&bytes).unwrap(), m);
        for cut in [0, 1, bytes.len() / 2, bytes.len().saturating_sub(1)] {
            if cut < bytes.len() {
                assert!(
                    T::from_bytes(&bytes[..cut]).is_err(),
                    "a {cut}-byte prefix decoded"
                );
            }
        }
        no_mutation_panics::<T>(&bytes);
    }

    /// The bytes a peer process could put on a link, made from a message's valid encoding: cut
    /// short, with bits flipped, with a length prefix made huge, with garbage behind it, or
    /// random; 2000 of them, the same for the same encoding length.
    fn mutations(valid: &[u8]) -> impl Iterator<Item = Vec<u8>> + '_ {
        let mut g = lifelong_env::rng::SplitMix64::new(valid.len() as u64);
        (0..2000).map(move |case| {
            let mut below = |n: usize| (g.next_u64() % n.max(1) as u64) as usize;
            let mut b = valid.to_vec();
            match case % 5 {
                0 => b.truncate(below(b.len() + 1)),
                1 => {
                    for _ in 0..1 + below(4) {
                        let i = below(b.len());
                        if i < b.len() {
                            b[i] ^= 1 << below(8);
                        }
                    }
                }
                2 => {
                    // Every field is 8-byte aligned or follows one: a u64 at any offset is a
                    // length prefix somewhere.
                    if b.len() >= 8 {
                        let at = below(b.len() - 7);
                        let huge = u64::MAX - below(1 << 20) as u64;
                        b[at..at + 8].copy_from_slice(&huge.to_le_bytes());
                    }
                }
                3 => b.extend((0..1 + below(64)).map(|_| below(256) as u8)),
                _ => b = (0..below(256)).map(|_| below(256) as u8).collect(),
            }
            b
        })
    }

    /// A property over [`mutations`]: decoding gives a message or an error, never a panic or an
    /// abort, and a message that decodes encodes to bytes that decode to it again.
    fn no_mutation_panics<T: Wire + PartialEq + std::fmt::Debug>(valid: &[u8]) {
        for (case, b) in mutations(valid).enumerate() {
            if let Ok(m) = T::from_bytes(&b) {
                // Not always the same bytes (CDR padding inside a control message is not read),
                // but a fixed point: the message's encoding decodes to the same encoding.
                let once = m.to_bytes();
                let twice = T::from_bytes(&once)
                    .unwrap_or_else(|e| {
                        panic!("case {case}: {m:?} re-encoded does not decode: {e}")
                    })
                    .to_bytes();
                assert_eq!(once, twice, "case {case}: {m:?}");
            }
        }
    }

    fn a_rollout() -> RolloutMsg {
        RolloutMsg {
            first_step: 2048,
            obs_len: 2,
            obs: vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0],
            actions: vec![0, 1],
            rewards: vec![0.5, -0.5],
            dones: vec![0, 1],
            policy_version: 3,
            last: true,
        }
    }

    fn an_injection() -> ControlMsg {
        ControlMsg::Inject(ShiftCommand {
            request_id: "x".into(),
            shift: lifelong_msgs::ShiftSpec::rotation(90),
            ..Default::default()
        })
    }

    #[test]
    fn every_link_message_round_trips_and_truncation_is_an_error() {
        round_trip(StepMsg {
            step: 7,
            obs: vec![0.0, 1.0, 0.5],
            reward: -1.0,
            horizon_end: true,
            last: false,
            replay_action: None,
        });
        round_trip(StepMsg {
            step: 8,
            obs: vec![1.0],
            reward: 0.0,
            horizon_end: false,
            last: false,
            replay_action: Some(2),
        });
        round_trip(PolicyMsg {
            version: 3,
            policy: None,
        });
        round_trip(ActionMsg { step: 9, action: 2 });
        round_trip(IntrinsicMsg {
            first_step: 4096,
            state: vec![0.5, 1.5],
            reward: vec![],
        });
        round_trip(IntrinsicMsg {
            first_step: 0,
            state: vec![0.5, 1.5],
            reward: vec![0.25, 2.0],
        });
        assert!(
            IntrinsicMsg::from_bytes(
                &IntrinsicMsg {
                    first_step: 0,
                    state: vec![0.5, 1.5],
                    reward: vec![0.25],
                }
                .to_bytes()
            )
            .is_err()
        );
        round_trip(a_rollout());
        round_trip(PolicyMsg {
            version: 4,
            policy: Some(AgentPolicy::Random { seed: 99 }),
        });
        let net = NetSpec {
            body: Body::Mlp { obs_len: 4 },
            head: Head::Q,
            n_actions: 2,
            input_scaling: InputScaling::AsIs,
        };
        let n: usize = net.layout().iter().map(|p| p.len()).sum();
        for selection in [
            Selection::Sample,
            Selection::EpsilonGreedy {
                epsilon: Epsilon::Linear {
                    initial: 1.0,
                    last: 0.05,
                    fraction: 0.1,
                    total_steps: 1000,
                },
                learning_starts: 50,
            },
            Selection::EpsilonGreedy {
                epsilon: Epsilon::Informed {
                    period: 500,
                    last: 0.05,
                },
                learning_starts: 0,
            },
            Selection::Softmax {
                temperature: 0.1,
                learning_starts: 7,
            },
        ] {
            round_trip(PolicyMsg {
                version: 5,
                policy: Some(AgentPolicy::Net {
                    net,
                    selection,
                    params: (0..n).map(|i| i as f32).collect(),
                }),
            });
        }
        // Every input scaling: 255 keeps its one-word tag, other divisors carry theirs.
        let cnn = NetSpec {
            body: Body::Cnn { side: 11 },
            head: Head::ActorCritic,
            n_actions: 3,
            input_scaling: InputScaling::AsIs,
        };
        let n_cnn: usize = cnn.layout().iter().map(|p| p.len()).sum();
        for input_scaling in [
            InputScaling::DividedBy(255),
            InputScaling::DividedBy(16),
            InputScaling::DividedBy(65_535),
        ] {
            round_trip(PolicyMsg {
                version: 6,
                policy: Some(AgentPolicy::Net {
                    net: NetSpec {
                        input_scaling,
                        ..cnn
                    },
                    selection: Selection::Sample,
                    params: vec![0.5; n_cnn],
                }),
            });
        }
        round_trip(an_injection());
        round_trip(ControlMsg::InjectReply {
            request_id: "x".into(),
            result: Ok(100),
        });
        round_trip(ControlMsg::InjectReply {
            request_id: "y".into(),
            result: Err("no".into()),
        });
        round_trip(ControlMsg::Finished);
    }

    #[test]
    fn policy_of_the_wrong_size_is_refused() {
        let net = NetSpec {
            body: Body::Mlp { obs_len: 4 },
            head: Head::ActorCritic,
            n_actions: 2,
            input_scaling: InputScaling::AsIs,
        };
        let m = PolicyMsg {
            version: 1,
            policy: Some(AgentPolicy::Net {
                net,
                selection: Selection::Sample,
                params: vec![0.0; 10],
            }),
        };
        let e = PolicyMsg::from_bytes(&m.to_bytes())
            .unwrap_err()
            .to_string();
        assert!(e.contains("10 parameters"), "{e}");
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

    /// Bytes as they are: puts any bytes on a link.
    struct Raw(Vec<u8>);

    impl Wire for Raw {
        fn encoded_len(&self) -> usize {
            self.0.len()
        }
        fn encode(&self, out: &mut Encoder<'_>) {
            out.bytes(&self.0);
        }
        fn decode(d: &mut Decoder<'_>) -> Result<Self, WireError> {
            Ok(Raw(d.bytes(d.remaining())?.to_vec()))
        }
    }

    /// Over a real shared-memory link, each of `valid`'s [`mutations`] (and `valid` itself) is
    /// taken as [`Wire::from_bytes`] takes it: the same message, or a transport error naming the
    /// link (which fails the run), never a panic; and the link carries the next sample after an
    /// error as before.
    fn shm_link_takes_bytes_as_from_bytes<T>(
        node: &lifelong_bus::shm::ShmNode,
        link: &str,
        valid: &T,
    ) where
        T: Wire + PartialEq + std::fmt::Debug + Send,
    {
        use lifelong_bus::link::{LinkError, Receiver as _, Sender as _};
        let patience = std::time::Duration::from_secs(10);
        let mut to = node.sender::<Raw>(link, 1, patience).unwrap();
        // Declared after the sender, so dropped before it (a sender waits for its readers).
        let mut from = node
            .receiver::<T>(link, lifelong_bus::shm::Waiting::Eager)
            .unwrap();
        let valid = valid.to_bytes();
        for (case, b) in std::iter::once(valid.clone())
            .chain(mutations(&valid))
            .enumerate()
        {
            to.send(&Raw(b.clone())).unwrap();
            match (T::from_bytes(&b), from.recv_timeout(patience)) {
                // As encoded: a NaN the bits made is not equal to itself.
                (Ok(m), Ok(Some(n))) => {
                    assert_eq!(m.to_bytes(), n.to_bytes(), "{link} case {case}: {m:?}")
                }
                (Err(_), Err(LinkError::Transport { link: named, .. })) => {
                    assert_eq!(named, link)
                }
                (want, got) => panic!(
                    "{link} case {case}, {} bytes: from_bytes gives {want:?}, the link {got:?}",
                    b.len()
                ),
            }
        }
    }

    #[test]
    fn a_peers_bytes_on_a_real_shm_link_are_a_message_or_an_error_never_a_panic() {
        /// Removes the link's shared memory however the test ends.
        struct Removed(String);
        impl Drop for Removed {
            fn drop(&mut self) {
                let _ = lifelong_bus::shm::remove_run(&self.0);
            }
        }
        let prefix = lifelong_bus::shm::run_prefix(std::process::id(), 0x5eed_b17e);
        let _removed = Removed(prefix.clone());
        {
            let node = lifelong_bus::shm::ShmNode::new(&prefix, "prop").unwrap();
            let net = NetSpec {
                body: Body::Mlp { obs_len: 4 },
                head: Head::ActorCritic,
                n_actions: 2,
                input_scaling: InputScaling::AsIs,
            };
            let n: usize = net.layout().iter().map(|p| p.len()).sum();
            shm_link_takes_bytes_as_from_bytes(
                &node,
                "steps",
                &StepMsg {
                    step: 7,
                    obs: vec![0.0, 1.0, 0.5],
                    reward: -1.0,
                    horizon_end: true,
                    last: false,
                    replay_action: Some(1),
                },
            );
            shm_link_takes_bytes_as_from_bytes(&node, "actions", &ActionMsg { step: 9, action: 2 });
            shm_link_takes_bytes_as_from_bytes(&node, "rollouts", &a_rollout());
            shm_link_takes_bytes_as_from_bytes(
                &node,
                "policy",
                &PolicyMsg {
                    version: 5,
                    policy: Some(AgentPolicy::Net {
                        net,
                        selection: Selection::Sample,
                        params: (0..n).map(|i| i as f32).collect(),
                    }),
                },
            );
            shm_link_takes_bytes_as_from_bytes(
                &node,
                "intrinsic",
                &IntrinsicMsg {
                    first_step: 0,
                    state: vec![0.5, 1.5],
                    reward: vec![0.25, 2.0],
                },
            );
            shm_link_takes_bytes_as_from_bytes(&node, "control", &an_injection());
        }
        lifelong_bus::shm::remove_run(&prefix).unwrap();
        assert_eq!(lifelong_bus::shm::nodes_left(&prefix).unwrap(), 0);
    }
}
