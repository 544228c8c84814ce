//! A world stepped under a shift plan: the shift state of step t drives step t's reward and
//! dynamics, and the observation after it is rendered with the state of step t + 1.

use crate::plan::{InjectError, ShiftEvent, ShiftPlan};
use lifelong_env::shift::ShiftState;
use lifelong_env::{Env, EnvError, StepOutcome};
use lifelong_msgs as msgs;

/// docs/paper_setup.md section 1: every 10,000 steps the episode is marked done for learning (GAE
/// bootstrapping, DQN targets), and the world goes on.
pub const SOFT_HORIZON: u64 = 10_000;

/// A plan for one world cannot drive another.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("the shift plan is for the {plan} world, the environment is {env}")]
pub struct WorldMismatch {
    /// The plan's world.
    pub plan: lifelong_env::WorldKind,
    /// The environment's world.
    pub env: lifelong_env::WorldKind,
}

/// One step's result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transition {
    /// The step just taken (0-based).
    pub step: u64,
    /// Reward and items.
    pub outcome: StepOutcome,
    /// The soft horizon ends after this step: done for learning, the world goes on.
    pub horizon_end: bool,
}

/// An [`Env`] under a [`ShiftPlan`], counting global environment steps.
#[derive(Debug, Clone)]
pub struct ShiftedEnv {
    env: Env,
    plan: ShiftPlan,
    /// The next step to take.
    step: u64,
    /// The shift state of `step`.
    state: ShiftState,
    soft_horizon: u64,
}

impl ShiftedEnv {
    /// Puts `env` under `plan`, at step 0. The events of step 0 go to `events`.
    pub fn new(
        env: Env,
        plan: ShiftPlan,
        events: &mut Vec<ShiftEvent>,
    ) -> Result<Self, WorldMismatch> {
        if plan.world() != env.kind() {
            return Err(WorldMismatch {
                plan: plan.world(),
                env: env.kind(),
            });
        }
        let state = plan.state_at(0);
        plan.events_at(0, events);
        Ok(ShiftedEnv {
            env,
            plan,
            step: 0,
            state,
            soft_horizon: SOFT_HORIZON,
        })
    }

    /// Changes the soft horizon (steps per learning episode; > 0).
    pub fn with_soft_horizon(mut self, steps: u64) -> Self {
        assert!(steps > 0, "the soft horizon must be at least one step");
        self.soft_horizon = steps;
        self
    }

    /// The next step to be taken.
    pub fn step_count(&self) -> u64 {
        self.step
    }

    /// The world.
    pub fn env(&self) -> &Env {
        &self.env
    }

    /// The plan.
    pub fn plan(&self) -> &ShiftPlan {
        &self.plan
    }

    /// The shift state of the next step.
    pub fn state(&self) -> &ShiftState {
        &self.state
    }

    /// The observation before the next step.
    pub fn observe(&mut self, out: &mut [f32]) {
        self.env.observe(&self.state, out);
    }

    /// Takes the next step with `action`, then writes the next observation into `obs` and the
    /// events of the new step into `events`.
    pub fn step(
        &mut self,
        action: usize,
        obs: &mut [f32],
        events: &mut Vec<ShiftEvent>,
    ) -> Result<Transition, EnvError> {
        let outcome = self.env.step(action, &self.state)?;
        let step = self.step;
        self.step += 1;
        if self.plan.has_continuous() || self.plan.changes_at(self.step) {
            self.plan.state_into(self.step, &mut self.state);
            self.plan.events_at(self.step, events);
        }
        self.env.observe(&self.state, obs);
        Ok(Transition {
            step,
            outcome,
            horizon_end: (step + 1).is_multiple_of(self.soft_horizon),
        })
    }

    /// Injects a command. The observation of the next step has been rendered already, so the
    /// earliest step it can take effect is the one after.
    pub fn inject(&mut self, command: &msgs::ShiftCommand) -> Result<u64, InjectError> {
        self.plan.inject(command, self.step + 1)
    }
}
