//! Wall time of scoring and training the curiosity models on one 2048-step JellyBean rollout
//! (random walk), per method: what the curiosity node spends per rollout.
//!
//! `cargo run --release -p lifelong-curiosity --example curiosity_speed`

use lifelong_config::algorithm::{CuriosityConfig, CuriosityMethod, Minibatches};
use lifelong_curiosity::models::Input;
use lifelong_curiosity::{Reactive, Transitions};
use lifelong_env::jellybean::JellyBeanConfig;
use lifelong_env::scripted::RandomPolicy;
use lifelong_env::shift::ShiftState;
use lifelong_env::{Env, WorldConfig};
use std::time::Instant;

fn main() {
    // As in the curiosity node: one thread (a pool of two made the ICM 1.7x slower here).
    lifelong_nn::cpu::one_thread_per_node();
    lifelong_nn::cpu::flush_subnormals();
    let world = WorldConfig::JellyBean(JellyBeanConfig::default());
    let mut env = Env::new(&world, 1).unwrap();
    let mut policy = RandomPolicy::new(3, 2);
    let state = ShiftState::identity();
    let mut o = vec![0.0; env.obs_len()];
    env.observe(&state, &mut o);
    let (mut obs, mut actions, mut rewards) = (o.clone(), Vec::new(), Vec::new());
    for _ in 0..2048 {
        let a = policy.act();
        rewards.push(env.step(a, &state).unwrap().reward as f32);
        actions.push(a as u32);
        env.observe(&state, &mut o);
        obs.extend_from_slice(&o);
    }
    let t = Transitions {
        obs: &obs,
        actions: &actions,
        rewards: &rewards,
    };
    for (method, beta, minibatches) in [
        (CuriosityMethod::Icm, 0.0, Minibatches::Shuffled),
        (CuriosityMethod::Icm, 0.0, Minibatches::Consecutive),
        (CuriosityMethod::Icm, 0.15, Minibatches::Shuffled),
        (CuriosityMethod::Rnd, 0.0, Minibatches::Shuffled),
    ] {
        let config = CuriosityConfig {
            method,
            beta,
            minibatches,
            ..CuriosityConfig::default()
        };
        let mut r = Reactive::new(config, Input::Image { side: 11 }, 3, 10, 64, 1);
        r.train(&t);
        let started = Instant::now();
        let s = r.score(&t);
        let score = started.elapsed().as_secs_f64();
        let started = Instant::now();
        let l = r.train(&t);
        let train = started.elapsed().as_secs_f64();
        println!(
            "{method:?} beta {beta} {minibatches:?}: score {:.1} ms, train {:.3} s ({} minibatches, {:.2} ms each); {} state rewards",
            score * 1e3,
            train,
            l.steps,
            train * 1e3 / l.steps as f64,
            s.state.len()
        );
    }
}
