//! Lifelong CartPole (docs/paper_setup.md section 2.8): gym's CartPole physics with Euler
//! integration, but the episode never ends. The cart stops at walls at |x| = 2.4, the pole is put
//! upright again when it falls through the bottom, and the reward is the paper's smooth
//! `r = 1 - x^2 / 11.52 - theta_deg^2 / 288`, which is 0 at gym's old thresholds (2.4 m, 12 deg).

use lifelong_numerics::rng::Xoshiro256PlusPlus;
use std::f64::consts::{PI, TAU};

/// Physical parameters; `Default` is gym's CartPole-v1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CartPoleParams {
    /// m/s^2. gym: 9.8.
    pub gravity: f64,
    /// kg. gym: 1.0.
    pub cart_mass: f64,
    /// kg. gym: 0.1.
    pub pole_mass: f64,
    /// Half the pole's length, m (gym calls it `length`). gym: 0.5.
    pub pole_half_length: f64,
    /// Force of one action, N; negative swaps left and right. gym: 10.0.
    pub force_mag: f64,
    /// Seconds per step. gym: 0.02.
    pub tau: f64,
    /// Wall position, m. gym's termination threshold: 2.4.
    pub x_limit: f64,
}

impl Default for CartPoleParams {
    fn default() -> Self {
        CartPoleParams {
            gravity: 9.8,
            cart_mass: 1.0,
            pole_mass: 0.1,
            pole_half_length: 0.5,
            force_mag: 10.0,
            tau: 0.02,
            x_limit: 2.4,
        }
    }
}

/// A CartPole parameter outside its range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CartPoleParamError {
    /// Not a finite number.
    #[error("{field} is {value}: expected a finite number")]
    NotFinite {
        /// The parameter.
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// Outside the plausible range ([`PLAUSIBLE`]).
    #[error(
        "{field} is {}: expected a value in [{}, {}] (within a factor of 1000 of the reference's)",
        compact(*value),
        compact(*lowest),
        compact(*highest)
    )]
    OutOfRange {
        /// The parameter.
        field: &'static str,
        /// Its value.
        value: f64,
        /// The lowest value taken.
        lowest: f64,
        /// The highest value taken.
        highest: f64,
    },
}

/// The values each parameter may take: within a factor of 1000 of Gym's (gravity 9.8, cart
/// mass 1.0, pole mass 0.1, pole half-length 0.5, force 10, time step 0.02, track half-width
/// 2.4), gravity and force of either sign (an inverted push is one of the paper's shifts). A
/// cart of 1e-300 kg or a force of 1e300 N integrate to infinities within a step, then NaN
/// rewards, while the run goes on.
pub const PLAUSIBLE: [(&str, f64, f64); 7] = [
    ("gravity", -9800.0, 9800.0),
    ("cart_mass", 1e-3, 1e3),
    ("pole_mass", 1e-4, 1e2),
    ("pole_half_length", 5e-4, 5e2),
    ("force_mag", -1e4, 1e4),
    ("tau", 2e-5, 20.0),
    ("x_limit", 2.4e-3, 2.4e3),
];

/// A number as a person reads it in a message: plain in [1e-4, 1e6), else with an exponent
/// (`1e300`, not three hundred digits).
pub fn compact(v: f64) -> String {
    if v == 0.0 || !v.is_finite() || (1e-4..1e6).contains(&v.abs()) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// The plausible range `(lowest, highest)` of parameter `field` ([`PLAUSIBLE`]).
pub fn plausible(field: &str) -> Option<(f64, f64)> {
    PLAUSIBLE
        .iter()
        .find(|(f, _, _)| *f == field)
        .map(|&(_, lo, hi)| (lo, hi))
}

/// Checks one parameter's value against [`PLAUSIBLE`].
pub fn check_param(field: &'static str, value: f64) -> Result<(), CartPoleParamError> {
    if !value.is_finite() {
        return Err(CartPoleParamError::NotFinite { field, value });
    }
    match plausible(field) {
        Some((lowest, highest)) if !(lowest..=highest).contains(&value) => {
            Err(CartPoleParamError::OutOfRange {
                field,
                value,
                lowest,
                highest,
            })
        }
        _ => Ok(()),
    }
}

impl CartPoleParams {
    /// Checks that every parameter is finite and within its plausible range ([`PLAUSIBLE`]).
    pub fn validate(&self) -> Result<(), CartPoleParamError> {
        let all = [
            ("gravity", self.gravity),
            ("cart_mass", self.cart_mass),
            ("pole_mass", self.pole_mass),
            ("pole_half_length", self.pole_half_length),
            ("force_mag", self.force_mag),
            ("tau", self.tau),
            ("x_limit", self.x_limit),
        ];
        for (field, value) in all {
            check_param(field, value)?;
        }
        Ok(())
    }
}

/// The two actions, as in gym.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Push {
    /// Push with `-force_mag`.
    Left = 0,
    /// Push with `+force_mag`.
    Right = 1,
}

impl Push {
    /// The action with index `index`, if there is one.
    pub fn from_index(index: usize) -> Option<Push> {
        match index {
            0 => Some(Push::Left),
            1 => Some(Push::Right),
            _ => None,
        }
    }
}

/// State `[x, x_dot, theta, theta_dot]`: m, m/s, rad in [0, 2 pi) with 0 upright, rad/s.
pub type CartPoleState = [f64; 4];

/// The lifelong CartPole system.
#[derive(Debug, Clone)]
pub struct CartPole {
    params: CartPoleParams,
    state: CartPoleState,
    rng: Xoshiro256PlusPlus,
    pole_resets: u64,
}

impl CartPole {
    /// A new system with gym's start state: each component uniform in (-0.05, 0.05).
    pub fn new(params: CartPoleParams, seed: u64) -> Result<Self, CartPoleParamError> {
        params.validate()?;
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let mut state = [0.0; 4];
        for s in &mut state {
            *s = rng.uniform(-0.05, 0.05);
        }
        state[2] = state[2].rem_euclid(TAU);
        Ok(CartPole {
            params,
            state,
            rng,
            pole_resets: 0,
        })
    }

    /// Replaces the state (theta is wrapped into [0, 2 pi)).
    pub fn set_state(&mut self, mut state: CartPoleState) {
        state[2] = state[2].rem_euclid(TAU);
        self.state = state;
    }

    /// The current state.
    pub fn state(&self) -> CartPoleState {
        self.state
    }

    /// The parameters in force.
    pub fn params(&self) -> &CartPoleParams {
        &self.params
    }

    /// Changes the parameters from the next step on (the path dynamics shifts take).
    pub fn set_params(&mut self, params: CartPoleParams) -> Result<(), CartPoleParamError> {
        params.validate()?;
        self.params = params;
        Ok(())
    }

    /// How often the pole has fallen through the bottom and been put upright.
    pub fn pole_resets(&self) -> u64 {
        self.pole_resets
    }

    /// The observation: the state as f32.
    pub fn observe(&self, out: &mut [f32]) {
        assert_eq!(out.len(), 4, "CartPole observations have 4 components");
        for (o, s) in out.iter_mut().zip(self.state) {
            *o = s as f32;
        }
    }

    /// One Euler step of gym's equations, then the walls, the reward and the pole reset.
    ///
    /// The reward is computed after the walls and before the pole reset, so the step on which the
    /// pole falls through the bottom is paid for where the pole was, not where it is put back.
    pub fn step(&mut self, push: Push) -> f64 {
        let p = &self.params;
        let [mut x, mut x_dot, theta, mut theta_dot] = self.state;
        let force = match push {
            Push::Right => p.force_mag,
            Push::Left => -p.force_mag,
        };
        let total_mass = p.cart_mass + p.pole_mass;
        let pole_mass_length = p.pole_mass * p.pole_half_length;
        let (sin, cos) = theta.sin_cos();
        let temp = (force + pole_mass_length * theta_dot * theta_dot * sin) / total_mass;
        let theta_acc = (p.gravity * sin - cos * temp)
            / (p.pole_half_length * (4.0 / 3.0 - p.pole_mass * cos * cos / total_mass));
        let x_acc = temp - pole_mass_length * theta_acc * cos / total_mass;
        // gym's "euler" integrator: positions move with the old velocities.
        x += p.tau * x_dot;
        x_dot += p.tau * x_acc;
        let raw_theta = theta + p.tau * theta_dot;
        theta_dot += p.tau * theta_acc;

        if x.abs() > p.x_limit {
            // A wall: the cart stops there (its acceleration is recomputed next step anyway).
            x = p.x_limit.copysign(x);
            x_dot = 0.0;
        }
        // One step turns the pole by far less than pi, so it fell through the bottom exactly when
        // theta and raw_theta lie on different sides of pi within [0, 2 pi).
        let fell_through_bottom =
            (0.0..TAU).contains(&raw_theta) && ((theta < PI) != (raw_theta < PI));
        let new_theta = raw_theta.rem_euclid(TAU);
        let reward = reward(x, new_theta);
        if fell_through_bottom {
            self.pole_resets += 1;
            self.state = [
                x,
                x_dot,
                self.rng.uniform(-0.05, 0.05).rem_euclid(TAU),
                self.rng.uniform(-0.05, 0.05),
            ];
        } else {
            self.state = [x, x_dot, new_theta, theta_dot];
        }
        reward
    }
}

/// The paper's reward: `1 - x^2 / 11.52 - theta_deg^2 / 288`, with `theta_deg` the angular
/// distance to upright in degrees (0 to 180). The paper prints `11.52 x^2`; the reference code,
/// and the stated zero at x = 2.4, divide.
pub fn reward(x: f64, theta: f64) -> f64 {
    let theta = theta.rem_euclid(TAU);
    let distance = theta.min(TAU - theta).to_degrees();
    1.0 - x * x / 11.52 - distance * distance / 288.0
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at_rest() -> CartPole {
        let mut c = CartPole::new(CartPoleParams::default(), 0).unwrap();
        c.set_state([0.0; 4]);
        c
    }

    #[test]
    fn two_steps_by_hand() {
        // From rest, push right: temp = 10 / 1.1 = 100/11; theta_acc = -(100/11) / (0.5 * 41/33)
        // = -600/41; x_acc = 100/11 + 0.05 * (600/41) / 1.1 = 4400/451.
        let mut c = at_rest();
        let r = c.step(Push::Right);
        let [x, x_dot, theta, theta_dot] = c.state();
        assert_eq!((x, theta), (0.0, 0.0));
        assert!((x_dot - 0.02 * 4400.0 / 451.0).abs() < 1e-12);
        assert!((theta_dot - 0.02 * -600.0 / 41.0).abs() < 1e-12);
        assert_eq!(r, 1.0);
        // Second push: theta is still 0, so the accelerations repeat; positions move by the
        // first step's velocities.
        let r = c.step(Push::Right);
        let [x, x_dot, theta, theta_dot] = c.state();
        assert!((x - 0.02 * 88.0 / 451.0).abs() < 1e-12);
        assert!((x_dot - 2.0 * 88.0 / 451.0).abs() < 1e-12);
        assert!(
            (theta - (TAU - 0.24 / 41.0)).abs() < 1e-12,
            "theta wraps into [0, 2 pi)"
        );
        assert!((theta_dot - -24.0 / 41.0).abs() < 1e-12);
        let deg = (0.24f64 / 41.0).to_degrees();
        let expected = 1.0 - x * x / 11.52 - deg * deg / 288.0;
        assert!((r - expected).abs() < 1e-12);
    }

    #[test]
    fn reward_is_zero_at_the_old_thresholds() {
        assert!((reward(2.4, 0.0) - 0.5).abs() < 1e-12);
        assert!((reward(0.0, 12f64.to_radians()) - 0.5).abs() < 1e-12);
        assert!((reward(0.0, TAU - 12f64.to_radians()) - 0.5).abs() < 1e-12);
        assert!(reward(2.4, 12f64.to_radians()).abs() < 1e-12);
        assert!((reward(0.0, PI) - (1.0 - 180.0 * 180.0 / 288.0)).abs() < 1e-9);
    }

    #[test]
    fn walls_stop_the_cart() {
        let mut c = at_rest();
        c.set_state([2.39, 1.0, 0.0, 0.0]);
        c.step(Push::Right);
        let [x, x_dot, _, _] = c.state();
        assert_eq!((x, x_dot), (2.4, 0.0));
        c.set_state([-2.39, -1.0, 0.0, 0.0]);
        c.step(Push::Left);
        assert_eq!(c.state()[..2], [-2.4, 0.0]);
    }

    #[test]
    fn pole_falling_through_the_bottom_is_reset() {
        let mut c = at_rest();
        c.set_state([0.0, 0.0, PI - 0.001, 1.0]);
        let r = c.step(Push::Right);
        assert_eq!(c.pole_resets(), 1);
        let [_, _, theta, theta_dot] = c.state();
        let off_upright = theta.min(TAU - theta);
        assert!(
            off_upright <= 0.05 && theta_dot.abs() <= 0.05,
            "{theta} {theta_dot}"
        );
        assert!(r < -100.0, "the fall is paid for where the pole was: {r}");
        // Passing upright (0 <-> 2 pi) is not a fall.
        c.set_state([0.0, 0.0, 0.001, -1.0]);
        c.step(Push::Left);
        assert_eq!(c.pole_resets(), 1);
        assert!(c.state()[2] > PI);
        // Neither is swinging within the lower half.
        c.set_state([0.0, 0.0, PI + 0.1, 1.0]);
        c.step(Push::Left);
        assert_eq!(c.pole_resets(), 1);
    }

    #[test]
    fn negative_force_swaps_the_actions() {
        let mut normal = at_rest();
        let mut inverted = at_rest();
        inverted
            .set_params(CartPoleParams {
                force_mag: -10.0,
                ..Default::default()
            })
            .unwrap();
        normal.step(Push::Right);
        inverted.step(Push::Left);
        assert_eq!(normal.state(), inverted.state());
    }

    #[test]
    fn bad_params_are_rejected() {
        let bad = CartPoleParams {
            cart_mass: 0.0,
            ..Default::default()
        };
        assert_eq!(
            CartPole::new(bad, 0).unwrap_err(),
            CartPoleParamError::OutOfRange {
                field: "cart_mass",
                value: 0.0,
                lowest: 1e-3,
                highest: 1e3,
            }
        );
        // Finite but absurd: what integrated to infinities within a step.
        for (field, value) in [("cart_mass", 1e-300), ("force_mag", 1e300)] {
            let e = check_param(field, value).unwrap_err().to_string();
            assert!(
                e.starts_with(&format!("{field} is {value:e}: expected a value in [")),
                "{e}"
            );
        }
        // The paper's shifts are inside: double mass, an inverted push, forces 5 and 20.
        for (field, value) in [
            ("cart_mass", 2.0),
            ("force_mag", -10.0),
            ("force_mag", 20.0),
        ] {
            check_param(field, value).unwrap();
        }
        let bad = CartPoleParams {
            force_mag: f64::NAN,
            ..Default::default()
        };
        assert!(matches!(
            bad.validate(),
            Err(CartPoleParamError::NotFinite {
                field: "force_mag",
                ..
            })
        ));
    }

    #[test]
    fn start_state_is_gyms() {
        for seed in 0..50 {
            let c = CartPole::new(CartPoleParams::default(), seed).unwrap();
            let [x, x_dot, theta, theta_dot] = c.state();
            assert!(x.abs() < 0.05 && x_dot.abs() < 0.05 && theta_dot.abs() < 0.05);
            assert!(!(0.05..=TAU - 0.05).contains(&theta), "{theta}");
        }
    }
}
