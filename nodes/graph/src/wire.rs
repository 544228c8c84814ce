//! The messages that travel between the nodes of a run (not ROS topics: these are the per-step
//! and per-rollout data that go over shared memory or in-memory channels).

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
        self.actions.len()
    }

    /// Whether the rollout holds no transition.
    pub fn is_empty(&self) -> bool {
        self.actions.is_empty()
    }

    /// The step after the last transition.
    pub fn end_step(&self) -> u64 {
        self.first_step + self.len() as u64
    }
}

/// What the actor should act with.
#[derive(Debug, Clone, PartialEq)]
pub enum PolicyKind {
    /// Uniformly random actions from this seed (the paper's floor, labelled `random`).
    Random {
        /// Seed of the actor's sampling.
        seed: u64,
    },
}

/// Learner to actor: a new policy version.
#[derive(Debug, Clone, PartialEq)]
pub struct PolicyMsg {
    /// Increases by one per update.
    pub version: u64,
    /// The policy.
    pub kind: PolicyKind,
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
        8 + 4 + 1 + 1 + seq_len(self.obs.len(), 4)
    }
    fn encode(&self, out: &mut Encoder<'_>) {
        out.u64(self.step);
        out.f32(self.reward);
        out.bool(self.horizon_end);
        out.bool(self.last);
        out.f32s(&self.obs);
    }
    fn decode(d: &mut Decoder<'_>) -> Result<Self, WireError> {
        Ok(StepMsg {
            step: d.u64()?,
            reward: d.f32()?,
            horizon_end: d.bool()?,
            last: d.bool()?,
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
        if r.rewards.len() != n || r.dones.len() != n || r.obs.len() != (n + 1) * r.obs_len {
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

impl Wire for PolicyMsg {
    fn encoded_len(&self) -> usize {
        8 + 4 + 8
    }
    fn encode(&self, out: &mut Encoder<'_>) {
        out.u64(self.version);
        match self.kind {
            PolicyKind::Random { seed } => {
                out.u32(0);
                out.u64(seed);
            }
        }
    }
    fn decode(d: &mut Decoder<'_>) -> Result<Self, WireError> {
        let version = d.u64()?;
        match d.u32()? {
            0 => Ok(PolicyMsg {
                version,
                kind: PolicyKind::Random { seed: d.u64()? },
            }),
            k => Err(WireError(format!("policy kind {k}"))),
        }
    }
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
    }

    #[test]
    fn every_link_message_round_trips_and_truncation_is_an_error() {
        round_trip(StepMsg {
            step: 7,
            obs: vec![0.0, 1.0, 0.5],
            reward: -1.0,
            horizon_end: true,
            last: false,
        });
        round_trip(ActionMsg { step: 9, action: 2 });
        round_trip(RolloutMsg {
            first_step: 2048,
            obs_len: 2,
            obs: vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0],
            actions: vec![0, 1],
            rewards: vec![0.5, -0.5],
            dones: vec![0, 1],
            policy_version: 3,
            last: true,
        });
        round_trip(PolicyMsg {
            version: 4,
            kind: PolicyKind::Random { seed: 99 },
        });
        round_trip(ControlMsg::Inject(ShiftCommand {
            request_id: "x".into(),
            shift: lifelong_msgs::ShiftSpec::rotation(90),
            ..Default::default()
        }));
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
}
