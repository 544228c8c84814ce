//! The worlds of lifelong RL and what shifts do to them.
//!
//! - [`jellybean::JellyBean`]: JellyBean-Base, an infinite grid of green (+1) and red (-1) items
//!   seen through an 11 x 11 x 3 egocentric image.
//! - [`cartpole::CartPole`]: CartPole that never ends, with live physical parameters.
//! - [`shift::ShiftState`]: every shift in force at a step (reward inversions, image rotations and
//!   colour swaps, CartPole parameter changes), composed in order.
//! - [`Env`]: either world behind one step/observe interface, taking the shift state per step.
//!
//! Nothing here knows about time or transport: schedules live in `lifelong-shift`, nodes in their
//! own crates.
//!
//! ```
//! use lifelong_env::{Env, WorldConfig};
//! use lifelong_env::cartpole::CartPoleParams;
//! use lifelong_env::shift::{CartPoleTargets, ShiftKind, ShiftState};
//!
//! let mut env = Env::new(&WorldConfig::CartPole(CartPoleParams::default()), 1).unwrap();
//! // A heavier cart with inverted force, fully applied.
//! let mut shifted = ShiftState::identity();
//! let targets = CartPoleTargets { cart_mass: Some(2.0), force_mag: Some(-10.0), ..Default::default() };
//! shifted.push(&ShiftKind::cartpole_params(targets).unwrap(), 1.0);
//! let mut obs = vec![0.0; env.obs_len()];
//! let outcome = env.step(1, &shifted).unwrap();
//! env.observe(&shifted, &mut obs);
//! // Near upright and centred, the reward is close to its maximum of 1.
//! assert!(outcome.reward > 0.9 && outcome.reward <= 1.0);
//! assert_eq!(env.step(2, &shifted).unwrap_err().to_string(), "action 2 does not exist: expected 0 to 1");
//! ```
#![warn(missing_docs)]

pub mod cartpole;
pub mod jellybean;
pub mod scripted;
pub mod shift;

use cartpole::{CartPole, CartPoleParamError, CartPoleParams, Push};
use jellybean::{Action, JellyBean, JellyBeanConfig, JellyBeanConfigError};
use shift::ShiftState;

/// Which world.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum WorldKind {
    /// JellyBean-Base.
    JellyBean,
    /// Lifelong CartPole.
    CartPole,
}

impl WorldKind {
    /// The world's name in configs and messages.
    pub fn name(self) -> &'static str {
        match self {
            WorldKind::JellyBean => "jellybean",
            WorldKind::CartPole => "cartpole",
        }
    }

    /// The world named `name`, if any.
    pub fn from_name(name: &str) -> Option<WorldKind> {
        match name {
            "jellybean" => Some(WorldKind::JellyBean),
            "cartpole" => Some(WorldKind::CartPole),
            _ => None,
        }
    }
}

impl std::fmt::Display for WorldKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A world and its parameters.
#[derive(Debug, Clone, PartialEq)]
pub enum WorldConfig {
    /// JellyBean-Base.
    JellyBean(JellyBeanConfig),
    /// Lifelong CartPole with its unshifted parameters.
    CartPole(CartPoleParams),
}

impl WorldConfig {
    /// Which world this configures.
    pub fn kind(&self) -> WorldKind {
        match self {
            WorldConfig::JellyBean(_) => WorldKind::JellyBean,
            WorldConfig::CartPole(_) => WorldKind::CartPole,
        }
    }

    /// Length of an observation vector.
    pub fn obs_len(&self) -> usize {
        match self {
            WorldConfig::JellyBean(c) => c.obs_len(),
            WorldConfig::CartPole(_) => 4,
        }
    }

    /// Number of discrete actions.
    pub fn n_actions(&self) -> usize {
        match self {
            WorldConfig::JellyBean(_) => Action::ALL.len(),
            WorldConfig::CartPole(_) => 2,
        }
    }
}

/// Why a world could not be made or stepped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum EnvError {
    /// A bad JellyBean parameter.
    #[error(transparent)]
    JellyBean(#[from] JellyBeanConfigError),
    /// A bad CartPole parameter (also from a shift that moved it out of range).
    #[error(transparent)]
    CartPole(#[from] CartPoleParamError),
    /// An action index the world does not have.
    #[error("action {action} does not exist: expected 0 to {}", n_actions - 1)]
    InvalidAction {
        /// The index given.
        action: usize,
        /// How many actions the world has.
        n_actions: usize,
    },
}

/// What one step gave.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepOutcome {
    /// The reward, shifts included.
    pub reward: f64,
    /// JellyBean: bananas collected by this step.
    pub bananas: u32,
    /// JellyBean: onions collected by this step.
    pub onions: u32,
}

/// Either world, stepped with the shift state of each step.
#[derive(Debug, Clone)]
pub enum Env {
    /// JellyBean-Base, with a scratch image for rotations.
    JellyBean(JellyBean, Vec<f32>),
    /// Lifelong CartPole and its unshifted parameters.
    CartPole(CartPole, CartPoleParams),
}

impl Env {
    /// A new world for `seed`.
    pub fn new(config: &WorldConfig, seed: u64) -> Result<Self, EnvError> {
        Ok(match config {
            WorldConfig::JellyBean(c) => {
                Env::JellyBean(JellyBean::new(c.clone(), seed)?, vec![0.0; c.obs_len()])
            }
            WorldConfig::CartPole(p) => Env::CartPole(CartPole::new(*p, seed)?, *p),
        })
    }

    /// Which world this is.
    pub fn kind(&self) -> WorldKind {
        match self {
            Env::JellyBean(..) => WorldKind::JellyBean,
            Env::CartPole(..) => WorldKind::CartPole,
        }
    }

    /// Length of an observation vector.
    pub fn obs_len(&self) -> usize {
        match self {
            Env::JellyBean(w, _) => w.config().obs_len(),
            Env::CartPole(..) => 4,
        }
    }

    /// The observation's shape: `[side, side, 3]` or `[4]`.
    pub fn obs_shape(&self) -> Vec<usize> {
        match self {
            Env::JellyBean(w, _) => vec![w.config().view_side(), w.config().view_side(), 3],
            Env::CartPole(..) => vec![4],
        }
    }

    /// Number of discrete actions.
    pub fn n_actions(&self) -> usize {
        match self {
            Env::JellyBean(..) => Action::ALL.len(),
            Env::CartPole(..) => 2,
        }
    }

    /// Takes action `action` under `shifts`: their reward weight scales item rewards, their
    /// CartPole parameters drive this step's physics.
    pub fn step(&mut self, action: usize, shifts: &ShiftState) -> Result<StepOutcome, EnvError> {
        let invalid = EnvError::InvalidAction {
            action,
            n_actions: self.n_actions(),
        };
        match self {
            Env::JellyBean(world, _) => {
                let action = Action::from_index(action).ok_or(invalid)?;
                let c = world.step(action);
                let reward = shifts.reward_weight() * (c.bananas as f64 - c.onions as f64);
                Ok(StepOutcome {
                    reward,
                    bananas: c.bananas,
                    onions: c.onions,
                })
            }
            Env::CartPole(pole, base) => {
                let push = Push::from_index(action).ok_or(invalid)?;
                let params = shifts.cartpole_params(base);
                if params != *pole.params() {
                    pole.set_params(params)?;
                }
                let reward = shifts.reward_weight() * pole.step(push);
                Ok(StepOutcome {
                    reward,
                    ..Default::default()
                })
            }
        }
    }

    /// Writes the observation seen under `shifts` (image shifts applied) into `out`.
    pub fn observe(&mut self, shifts: &ShiftState, out: &mut [f32]) {
        match self {
            Env::JellyBean(world, scratch) => {
                world.observe(out);
                if shifts.transforms_images() {
                    shifts.transform_image(out, world.config().view_side(), scratch);
                }
            }
            Env::CartPole(pole, _) => pole.observe(out),
        }
    }
}
