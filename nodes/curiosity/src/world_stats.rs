//! Per-rollout statistics that reveal shifts even under a random policy, the streams the
//! changepoint detectors watch before (and beside) the ICM:
//!
//! - JellyBean colour histogram: the share of each colour in the views. Colour-Swap and GW-Swap
//!   move it; rotations and reward inversions do not.
//! - JellyBean reward per item colour: the mean reward of stepping onto a cell that looked green
//!   (or red). A reward inversion flips it; the total reward of a random walk does not change
//!   (the two items are symmetric), so the total alone detects nothing.
//! - JellyBean motion-model error: a fixed model predicts the next view as the current one moved
//!   by the action (shifted one row on a step forward, turned on a turn). It is exact in the
//!   stationary world, and wrong when the image is rotated or swapped by quadrant.
//! - CartPole dynamics-model error: the median distance between the next state and the one gym's
//!   equations with the world's own parameters predict. Exact until the dynamics shift.

use lifelong_env::cartpole::{CartPole, CartPoleParams, Push};

/// A rollout as the curiosity node reads it from shared memory.
#[derive(Debug, Clone, Copy)]
pub struct RolloutView<'a> {
    /// `n + 1` observations, each `obs_len` floats: the one before each step, then the last.
    pub obs: &'a [f32],
    /// Floats per observation.
    pub obs_len: usize,
    /// `n` actions.
    pub actions: &'a [u32],
    /// `n` rewards.
    pub rewards: &'a [f32],
}

impl RolloutView<'_> {
    fn len(&self) -> usize {
        self.actions.len()
    }

    fn obs_at(&self, t: usize) -> &[f32] {
        &self.obs[t * self.obs_len..(t + 1) * self.obs_len]
    }
}

/// The colours the histogram counts (the agent's blue is always at the centre and is left out).
pub const COLOURS: [(&str, [f32; 3]); 7] = [
    ("black", [0.0, 0.0, 0.0]),
    ("green", [0.0, 1.0, 0.0]),
    ("red", [1.0, 0.0, 0.0]),
    ("white", [1.0, 1.0, 1.0]),
    ("cyan", [0.0, 1.0, 1.0]),
    ("yellow", [1.0, 1.0, 0.0]),
    ("magenta", [1.0, 0.0, 1.0]),
];

/// Statistics of JellyBean rollouts with views of `side` x `side` cells.
#[derive(Debug, Clone)]
pub struct JellyBeanStats {
    side: usize,
}

impl JellyBeanStats {
    /// For views of `side` x `side` (odd).
    pub fn new(side: usize) -> Self {
        JellyBeanStats { side }
    }

    /// Component names, in the order [`JellyBeanStats::compute`] returns values.
    pub fn components() -> Vec<String> {
        let mut names: Vec<String> = COLOURS
            .iter()
            .map(|(c, _)| format!("colour_histogram/{c}"))
            .collect();
        names.push("reward_per_item/green".into());
        names.push("reward_per_item/red".into());
        names.push("motion_model_error".into());
        names
    }

    /// One value per component; NaN where the rollout gives no sample (no green cell stepped on).
    pub fn compute(&self, r: &RolloutView<'_>) -> Vec<f64> {
        let side = self.side;
        let centre = (side * side) / 2;
        let mut counts = [0u64; COLOURS.len()];
        let mut pixels = 0u64;
        for t in 0..=r.len() {
            for (k, px) in r.obs_at(t).chunks_exact(3).enumerate() {
                if k == centre {
                    continue;
                }
                pixels += 1;
                if let Some(c) = COLOURS.iter().position(|(_, rgb)| px == rgb) {
                    counts[c] += 1;
                }
            }
        }
        let mut out: Vec<f64> = counts
            .iter()
            .map(|&c| c as f64 / pixels.max(1) as f64)
            .collect();

        // Reward of stepping forward onto a cell that looked green or red.
        let (green, red) = self.mean_by_item_ahead(r, r.rewards);
        out.push(green);
        out.push(red);
        out.push(self.motion_model_error(r));
        out
    }

    /// The mean of `values` (one per transition) over the steps forward onto a cell that looked
    /// green, and over those onto a cell that looked red; NaN where there is none. With the
    /// rewards: what an item pays; with the reward model's predictions: what it expects one to.
    pub fn mean_by_item_ahead(&self, r: &RolloutView<'_>, values: &[f32]) -> (f64, f64) {
        let side = self.side;
        let front = (side * side) / 2 + 1; // (i = r, j = r + 1): one cell ahead
        let (mut green, mut red) = ((0.0, 0u64), (0.0, 0u64));
        for (t, &v) in values.iter().enumerate().take(r.len()) {
            if r.actions[t] != 0 {
                continue;
            }
            let px = &r.obs_at(t)[front * 3..front * 3 + 3];
            if px == [0.0, 1.0, 0.0] {
                green = (green.0 + v as f64, green.1 + 1);
            } else if px == [1.0, 0.0, 0.0] {
                red = (red.0 + v as f64, red.1 + 1);
            }
        }
        let mean = |(sum, n): (f64, u64)| if n == 0 { f64::NAN } else { sum / n as f64 };
        (mean(green), mean(red))
    }

    /// Mean share of view cells the fixed motion model gets wrong.
    fn motion_model_error(&self, r: &RolloutView<'_>) -> f64 {
        let side = self.side as i64;
        let h = side / 2;
        let (mut wrong, mut compared) = (0u64, 0u64);
        for t in 0..r.len() {
            let (now, next) = (r.obs_at(t), r.obs_at(t + 1));
            let px = |o: &[f32], i: i64, j: i64| {
                let k = ((i * side + j) * 3) as usize;
                [o[k], o[k + 1], o[k + 2]]
            };
            for i in 0..side {
                for j in 0..side {
                    let (di, dj) = (i - h, j - h);
                    // Where cell (di, dj) of the current view appears in the next one.
                    let (ni, nj) = match r.actions[t] {
                        0 => (di, dj - 1),
                        1 => (dj, -di),
                        _ => (-dj, di),
                    };
                    let out_of_view = ni.abs() > h || nj.abs() > h;
                    // The agent's old and new cells differ by its own colour and what it collected.
                    let agent = (di, dj) == (0, 0) || (ni, nj) == (0, 0);
                    if out_of_view || agent {
                        continue;
                    }
                    compared += 1;
                    if px(now, i, j) != px(next, ni + h, nj + h) {
                        wrong += 1;
                    }
                }
            }
        }
        wrong as f64 / compared.max(1) as f64
    }
}

/// Statistics of CartPole rollouts.
#[derive(Debug, Clone)]
pub struct CartPoleStats {
    nominal: CartPoleParams,
}

impl CartPoleStats {
    /// Predicts with `nominal`, the world's unshifted parameters.
    pub fn new(nominal: CartPoleParams) -> Self {
        CartPoleStats { nominal }
    }

    /// Component names, in the order [`CartPoleStats::compute`] returns values.
    pub fn components() -> Vec<String> {
        vec!["reward_mean".into(), "dynamics_model_error".into()]
    }

    /// Mean reward and the median one-step prediction error of the nominal physics.
    pub fn compute(&self, r: &RolloutView<'_>) -> Vec<f64> {
        let reward_mean = r.rewards.iter().map(|&x| x as f64).sum::<f64>() / r.len().max(1) as f64;
        let mut model = CartPole::new(self.nominal, 0).expect("nominal parameters are valid");
        let mut errors: Vec<f64> = (0..r.len())
            .map(|t| {
                let s = r.obs_at(t);
                model.set_state([s[0] as f64, s[1] as f64, s[2] as f64, s[3] as f64]);
                model.step(if r.actions[t] == 1 {
                    Push::Right
                } else {
                    Push::Left
                });
                let predicted = model.state();
                let next = r.obs_at(t + 1);
                // Angles compare on the circle (theta wraps at 2 pi).
                let dtheta = (predicted[2] - next[2] as f64).rem_euclid(std::f64::consts::TAU);
                let dtheta = dtheta.min(std::f64::consts::TAU - dtheta);
                ((predicted[0] - next[0] as f64).powi(2)
                    + (predicted[1] - next[1] as f64).powi(2)
                    + dtheta.powi(2)
                    + (predicted[3] - next[3] as f64).powi(2))
                .sqrt()
            })
            .collect();
        // The median ignores the few steps where the walls stop the cart or the pole is reset.
        errors.sort_by(|a, b| a.total_cmp(b));
        let median = errors.get(errors.len() / 2).copied().unwrap_or(f64::NAN);
        vec![reward_mean, median]
    }
}

/// The statistics of one world, as the changepoint node uses them: named components, one value
/// each per window of steps.
pub trait WorldStats: Send {
    /// Component names, in the order [`WorldStats::compute`] returns values.
    fn components(&self) -> Vec<String>;
    /// One value per component; NaN where the window gives no sample.
    fn compute(&self, r: &RolloutView<'_>) -> Vec<f64>;
    /// The mean of `values` (one per transition) over the steps onto a green item and over
    /// those onto a red one, in worlds that have items ([`JellyBeanStats::mean_by_item_ahead`]).
    fn mean_by_item(&self, _r: &RolloutView<'_>, _values: &[f32]) -> Option<(f64, f64)> {
        None
    }
    /// Whether [`WorldStats::mean_by_item`] gives values.
    fn has_items(&self) -> bool {
        false
    }
}

impl WorldStats for JellyBeanStats {
    fn components(&self) -> Vec<String> {
        JellyBeanStats::components()
    }
    fn compute(&self, r: &RolloutView<'_>) -> Vec<f64> {
        JellyBeanStats::compute(self, r)
    }
    fn mean_by_item(&self, r: &RolloutView<'_>, values: &[f32]) -> Option<(f64, f64)> {
        Some(self.mean_by_item_ahead(r, values))
    }
    fn has_items(&self) -> bool {
        true
    }
}

impl WorldStats for CartPoleStats {
    fn components(&self) -> Vec<String> {
        CartPoleStats::components()
    }
    fn compute(&self, r: &RolloutView<'_>) -> Vec<f64> {
        CartPoleStats::compute(self, r)
    }
}

/// The statistics of `world`.
pub fn for_world(world: &lifelong_env::WorldConfig) -> Box<dyn WorldStats> {
    match world {
        lifelong_env::WorldConfig::JellyBean(c) => Box::new(JellyBeanStats::new(c.view_side())),
        lifelong_env::WorldConfig::CartPole(p) => Box::new(CartPoleStats::new(*p)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use lifelong_env::jellybean::JellyBeanConfig;
    use lifelong_env::scripted::RandomPolicy;
    use lifelong_env::shift::{CartPoleTargets, ShiftKind, ShiftState};
    use lifelong_env::{Env, WorldConfig};

    /// A random-policy rollout of `n` steps under `state`.
    fn rollout(
        world: &WorldConfig,
        state: &ShiftState,
        n: usize,
        seed: u64,
    ) -> (Vec<f32>, Vec<u32>, Vec<f32>, usize) {
        let mut env = Env::new(world, seed).unwrap();
        let mut policy = RandomPolicy::new(env.n_actions(), seed + 100);
        let len = env.obs_len();
        let mut obs = vec![0.0; len];
        env.observe(state, &mut obs);
        let (mut all, mut actions, mut rewards) = (obs.clone(), Vec::new(), Vec::new());
        for _ in 0..n {
            let a = policy.act();
            rewards.push(env.step(a, state).unwrap().reward as f32);
            actions.push(a as u32);
            env.observe(state, &mut obs);
            all.extend_from_slice(&obs);
        }
        (all, actions, rewards, len)
    }

    fn jellybean_stats(state: &ShiftState) -> Vec<f64> {
        let world = WorldConfig::JellyBean(JellyBeanConfig::default());
        let (obs, actions, rewards, len) = rollout(&world, state, 2048, 5);
        JellyBeanStats::new(11).compute(&RolloutView {
            obs: &obs,
            obs_len: len,
            actions: &actions,
            rewards: &rewards,
        })
    }

    fn with(kind: ShiftKind) -> ShiftState {
        let mut s = ShiftState::identity();
        s.push(&kind, 1.0);
        s
    }

    #[test]
    fn each_jellybean_shift_moves_the_statistic_meant_to_reveal_it() {
        let names = JellyBeanStats::components();
        let idx = |n: &str| names.iter().position(|x| x == n).unwrap();
        let base = jellybean_stats(&ShiftState::identity());
        // At least the world's empty share (0.787), more where the walker has eaten its surroundings.
        let black = base[idx("colour_histogram/black")];
        assert!((0.78..0.9).contains(&black), "{base:?}");
        assert_eq!(
            base[idx("reward_per_item/green")],
            1.0,
            "stepping onto green always pays +1"
        );
        assert_eq!(base[idx("reward_per_item/red")], -1.0);
        assert_eq!(
            base[idx("motion_model_error")],
            0.0,
            "the motion model is exact unshifted"
        );

        let inverted = jellybean_stats(&with(ShiftKind::RewardInversion));
        assert_eq!(inverted[idx("reward_per_item/green")], -1.0);
        assert_eq!(
            inverted[idx("colour_histogram/black")],
            base[idx("colour_histogram/black")]
        );

        let rotated = jellybean_stats(&with(ShiftKind::rotation(180).unwrap()));
        assert_eq!(
            rotated[idx("colour_histogram/green")],
            base[idx("colour_histogram/green")],
            "rotation keeps colours"
        );
        // Most neighbours are both black, so even a wrong model matches most cells: 0 -> ~0.09.
        assert!(rotated[idx("motion_model_error")] > 0.03, "{rotated:?}");

        let swapped = jellybean_stats(&with(ShiftKind::ColourSwap));
        assert!(swapped[idx("colour_histogram/black")] < 0.3, "{swapped:?}");
        assert!(swapped[idx("motion_model_error")] > 0.03, "{swapped:?}");

        let gw = jellybean_stats(&with(ShiftKind::GreenWhiteSwap));
        assert!(gw[idx("colour_histogram/green")] > 0.7, "{gw:?}");
    }

    #[test]
    fn cartpole_model_error_is_zero_until_the_dynamics_shift() {
        let world = WorldConfig::CartPole(CartPoleParams::default());
        let stats = CartPoleStats::new(CartPoleParams::default());
        let (obs, actions, rewards, len) = rollout(&world, &ShiftState::identity(), 2048, 1);
        let base = stats.compute(&RolloutView {
            obs: &obs,
            obs_len: len,
            actions: &actions,
            rewards: &rewards,
        });
        assert!(base[1] < 1e-5, "f32 rounding only: {base:?}");
        let inverted = with(
            ShiftKind::cartpole_params(CartPoleTargets {
                cart_mass: Some(2.0),
                pole_half_length: Some(1.0),
                force_mag: Some(-10.0),
            })
            .unwrap(),
        );
        let (obs, actions, rewards, len) = rollout(&world, &inverted, 2048, 1);
        let shifted = stats.compute(&RolloutView {
            obs: &obs,
            obs_len: len,
            actions: &actions,
            rewards: &rewards,
        });
        assert!(shifted[1] > 1e-3, "{shifted:?}");
    }
}
