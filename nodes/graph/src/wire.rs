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
