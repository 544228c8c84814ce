//! When shifts happen. A [`Schedule`] gives a shift's intensity as a pure function of the
//! environment step; a [`ShiftPlan`] composes a run's scheduled shifts in order and takes
//! injected ones ([`ShiftPlan::inject`], the path ROS `ShiftCommand`s take); a [`ShiftedEnv`]
//! steps a world under a plan and reports a [`ShiftEvent`] for every shift that takes effect;
//! an [`EnvCore`] is the environment node's core (a run's steps, its events and `metrics.csv`
//! rows), which the node and `lifelong walk` share; a [`SchedulerCore`] is the scheduler node's
//! (commands queued, forwarded a few at a time, and answered); a [`walk`] steps a world under
//! its plan with a scripted policy and sums what it saw per phase.
//!
//! ```
//! use lifelong_env::{Env, WorldConfig, jellybean::JellyBeanConfig, shift::ShiftKind};
//! use lifelong_shift::{Schedule, ScheduledShift, ShiftPlan, ShiftedEnv};
//!
//! // Rewards inverted on [100, 200), [300, 400), ...
//! let inversion = ScheduledShift {
//!     name: "reward_inversion".into(),
//!     kind: ShiftKind::RewardInversion,
//!     schedule: Schedule::Toggle { period: 100 },
//! };
//! let plan = ShiftPlan::new(lifelong_env::WorldKind::JellyBean, vec![inversion]).unwrap();
//! let env = Env::new(&WorldConfig::JellyBean(JellyBeanConfig::default()), 1).unwrap();
//! let mut events = Vec::new();
//! let mut world = ShiftedEnv::new(env, plan, &mut events).unwrap();
//! let mut obs = vec![0.0; world.env().obs_len()];
//! for _ in 0..250 {
//!     world.step(0, &mut obs, &mut events).unwrap();
//! }
//! let steps: Vec<u64> = events.iter().map(|e| e.step).collect();
//! assert_eq!(steps, [100, 200]);
//! assert_eq!(world.state().reward_weight(), 1.0); // step 250 lies in [200, 300): original rewards
//! ```
#![warn(missing_docs)]

pub mod control;
mod driver;
mod env_core;
mod plan;
mod schedule;
mod scheduler;
mod spec;
pub mod walk;

pub use driver::{SOFT_HORIZON, ShiftedEnv, Transition, WorldMismatch};
pub use env_core::{EnvCore, MetricsRow, Stepped, WorldMetrics};
pub use plan::{
    InjectError, MAX_INJECTED, MAX_REQUEST_ID, PlanError, ScheduledShift, ShiftEvent, ShiftPlan,
    Source,
};
pub use schedule::{Schedule, ScheduleError};
pub use scheduler::{Answer, IN_FLIGHT, MAX_QUEUED, SchedulerCore};
pub use spec::{SpecError, kind_from_spec, spec_from_kind};
