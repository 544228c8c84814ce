//! The curiosity models on the real JellyBean-Base world under a random policy: the ICM's
//! forward error jumps when the colours swap, and the reward model learns the item rewards and
//! flips after a reward inversion (docs/paper_setup.md section 6, claim 7).

use lifelong_config::algorithm::{CuriosityConfig, CuriosityMethod, Minibatches};
use lifelong_curiosity::models::Input;
use lifelong_curiosity::{Reactive, Transitions};
use lifelong_env::jellybean::JellyBeanConfig;
use lifelong_env::scripted::RandomPolicy;
use lifelong_env::shift::{ShiftKind, ShiftState};
use lifelong_env::{Env, WorldConfig};

const ROLLOUT: usize = 2048;

/// A random walker in JellyBean-Base that hands out rollouts of consecutive transitions.
struct Walker {
    env: Env,
    policy: RandomPolicy,
    obs: Vec<f32>,
}

struct Batch {
    obs: Vec<f32>,
    actions: Vec<u32>,
    rewards: Vec<f32>,
}

impl Batch {
    fn view(&self) -> Transitions<'_> {
        Transitions {
            obs: &self.obs,
            actions: &self.actions,
            rewards: &self.rewards,
        }
    }
}

impl Walker {
    fn new(seed: u64) -> Self {
        let world = WorldConfig::JellyBean(JellyBeanConfig::default());
        let mut env = Env::new(&world, seed).unwrap();
        let mut obs = vec![0.0; env.obs_len()];
        env.observe(&ShiftState::identity(), &mut obs);
        Walker {
            policy: RandomPolicy::new(env.n_actions(), seed + 100),
            env,
            obs,
        }
    }

    /// The next rollout under `state`; its first observation is observed under `state` too
    /// (the shift starts with this rollout).
    fn rollout(&mut self, state: &ShiftState) -> Batch {
        self.env.observe(state, &mut self.obs);
        let mut b = Batch {
            obs: self.obs.clone(),
            actions: Vec::with_capacity(ROLLOUT),
            rewards: Vec::with_capacity(ROLLOUT),
        };
        for _ in 0..ROLLOUT {
            let a = self.policy.act();
            b.rewards
                .push(self.env.step(a, state).unwrap().reward as f32);
            b.actions.push(a as u32);
            self.env.observe(state, &mut self.obs);
            b.obs.extend_from_slice(&self.obs);
        }
        b
    }
}

fn with(kind: ShiftKind) -> ShiftState {
    let mut s = ShiftState::identity();
    s.push(&kind, 1.0);
    s
}

fn error(r: &Reactive, b: &Batch, name: &str) -> f64 {
    r.score(&b.view())
        .errors
        .iter()
        .find(|(n, _)| n == name)
        .unwrap()
        .1
}

#[test]
fn icm_forward_error_jumps_after_a_colour_swap() {
    forward_error_jumps(Minibatches::Shuffled);
}

#[test]
fn icm_trained_on_consecutive_runs_sees_the_colour_swap_as_well() {
    forward_error_jumps(Minibatches::Consecutive);
}

fn forward_error_jumps(minibatches: Minibatches) {
    lifelong_nn::cpu::flush_subnormals();
    let config = CuriosityConfig {
        method: CuriosityMethod::Icm,
        minibatches,
        ..CuriosityConfig::default()
    };
    let mut icm = Reactive::new(config, Input::Image { side: 11 }, 3, 10, 64, 1);
    let mut walker = Walker::new(1);
    let plain = ShiftState::identity();
    // 8 rollouts (16,384 steps) of the stationary world.
    for _ in 0..8 {
        let b = walker.rollout(&plain);
        icm.train(&b.view());
    }
    let before = walker.rollout(&plain);
    let stationary = error(&icm, &before, "icm/forward_error");
    icm.train(&before.view());
    // The first 2048 steps after the swap, scored before the ICM has seen any of them.
    let after = walker.rollout(&with(ShiftKind::ColourSwap));
    let swapped = error(&icm, &after, "icm/forward_error");
    eprintln!(
        "{minibatches:?}: forward error: stationary {stationary:.4}, after the swap {swapped:.4}"
    );
    assert!(
        swapped > 10.0 * stationary,
        "forward error {stationary} before the swap, {swapped} in the 2048 steps after it: expected more than 10x"
    );
}

/// Share of reward-bearing transitions whose predicted reward has the sign of the reward.
fn sign_agreement(r: &Reactive, b: &Batch) -> (f64, usize) {
    let g = r.predicted_rewards(&b.view());
    let items: Vec<(f32, f32)> = g
        .iter()
        .zip(&b.rewards)
        .filter(|(_, r)| **r != 0.0)
        .map(|(g, r)| (*g, *r))
        .collect();
    let agree = items
        .iter()
        .filter(|(g, r)| g.signum() == r.signum())
        .count();
    (agree as f64 / items.len().max(1) as f64, items.len())
}

#[test]
fn reward_model_learns_item_rewards_and_flips_after_an_inversion() {
    lifelong_nn::cpu::flush_subnormals();
    let config = CuriosityConfig {
        method: CuriosityMethod::Icm,
        alpha: 0.15,
        beta: 0.15,
        ..CuriosityConfig::default()
    };
    let mut rm = Reactive::new(config, Input::Image { side: 11 }, 3, 10, 64, 2);
    let mut walker = Walker::new(2);
    let plain = ShiftState::identity();
    for _ in 0..6 {
        let b = walker.rollout(&plain);
        rm.train(&b.view());
    }
    let b = walker.rollout(&plain);
    let (learned, items) = sign_agreement(&rm, &b);
    eprintln!("before the inversion: sign agreement {learned:.2} on {items} items");
    assert!(
        learned >= 0.9,
        "{learned} of {items} item rewards predicted with their sign"
    );
    rm.train(&b.view());
    let inverted = with(ShiftKind::RewardInversion);
    let b = walker.rollout(&inverted);
    let (flipped_at_once, items) = sign_agreement(&rm, &b);
    eprintln!("first rollout after: {flipped_at_once:.2} on {items} items");
    assert!(
        flipped_at_once <= 0.1,
        "the old rewards are still predicted: {flipped_at_once}"
    );
    rm.train(&b.view());
    for k in 1..=2 {
        let b = walker.rollout(&inverted);
        let (agree, items) = sign_agreement(&rm, &b);
        eprintln!("rollout {k} after: {agree:.2} on {items} items");
        if agree >= 0.9 {
            return;
        }
        rm.train(&b.view());
    }
    panic!("the reward model did not flip within 3 rollouts (6,144 steps) of the inversion");
}
