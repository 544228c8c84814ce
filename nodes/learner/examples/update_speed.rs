//! Times one PPO update (10 epochs x 32 minibatches of 64) on random rollouts, CNN and MLP,
//! the MLP's by burn's autodiff and by hand, and DQN gradient steps:
//! `cargo build --release --workspace --examples` (the workspace's features), then
//! `target/release/examples/update_speed`.
//! `PARTS=1` splits one CNN minibatch into parameter upload, forward, backward, gradient
//! gathering and Adam.

use lifelong_config::algorithm::{DqnConfig, PpoConfig};
use lifelong_learner::replay::ObsStorage;
use lifelong_learner::{Body, Dqn, Head, NetSpec, Ppo, Rollout};
use std::time::Instant;

fn main() {
    // As in the nodes: one thread, the machine's other cores belong to the other nodes.
    lifelong_nn::cpu::one_thread_per_node();
    if std::env::var("PARTS").is_ok() {
        return parts();
    }
    run()
}

fn run() {
    lifelong_nn::cpu::flush_subnormals();
    use lifelong_config::algorithm::Gradients;
    for (name, body, n_actions, gradients) in [
        ("cnn", Body::Cnn { side: 11 }, 3, Gradients::Autodiff),
        (
            "mlp (autodiff)",
            Body::Mlp { obs_len: 4 },
            2,
            Gradients::Autodiff,
        ),
        (
            "mlp (by hand)",
            Body::Mlp { obs_len: 4 },
            2,
            Gradients::ByHand,
        ),
    ] {
        let net = NetSpec {
            body,
            head: Head::ActorCritic,
            n_actions,
            input_scaling: lifelong_learner::InputScaling::AsIs,
            memory: None,
        };
        let n = 2048;
        let len = net.obs_len();
        let mut rng = lifelong_numerics::rng::Xoshiro256PlusPlus::seed_from_u64(1);
        let obs: Vec<f32> = (0..(n + 1) * len).map(|_| rng.below(2) as f32).collect();
        let actions: Vec<u32> = (0..n).map(|_| rng.below(n_actions as u64) as u32).collect();
        let rewards: Vec<f32> = (0..n).map(|_| rng.below(3) as f32 - 1.0).collect();
        let dones = vec![0u8; n];
        let config = PpoConfig {
            gradients,
            ..PpoConfig::default()
        };
        let mut ppo = Ppo::new(config, net, 1);
        let r = Rollout {
            first_step: 0,
            obs: &obs,
            actions: &actions,
            rewards: &rewards,
            dones: &dones,
        };
        for round in 0..3 {
            let t = Instant::now();
            let s = ppo.learn(&r);
            let dt = t.elapsed().as_secs_f64();
            println!(
                "ppo {name} update {round}: {dt:.3} s ({:.3} ms per minibatch), value loss {:.3}",
                dt * 1e3 / s.gradient_steps as f64,
                s.value_loss
            );
        }
        if ppo.by_hand() {
            // The minibatch's arithmetic alone: loss and gradient by hand, then the clip and
            // Adam over the flat vector.
            let rows = 64;
            let acts: Vec<i64> = actions[..rows].iter().map(|&a| a as i64).collect();
            let zeros = vec![0.0f32; rows];
            let m = lifelong_learner::mlp_by_hand::Minibatch {
                obs: &obs[..rows * len],
                actions: &acts,
                old_log_prob: &zeros,
                advantages: &rewards[..rows],
                returns: &rewards[..rows],
            };
            let t = Instant::now();
            let mut g = Vec::new();
            for _ in 0..2000 {
                g = lifelong_learner::mlp_by_hand::loss_and_gradient(
                    &net,
                    &ppo.params,
                    &m,
                    0.2,
                    0.0,
                    0.5,
                )
                .grad;
            }
            let grad_us = t.elapsed().as_secs_f64() * 1e6 / 2000.0;
            let t = Instant::now();
            for _ in 0..2000 {
                lifelong_nn::adam::clip_global_norm(&mut g, 0.5);
                ppo.adam.step(&mut ppo.params.values, &g);
            }
            let adam_us = t.elapsed().as_secs_f64() * 1e6 / 2000.0;
            println!(
                "ppo {name}: loss and gradient {grad_us:.1} us, clip and Adam {adam_us:.1} us per minibatch"
            );
        }
        let qnet = NetSpec {
            head: Head::Q,
            ..net
        };
        let cfg = DqnConfig {
            buffer_size: 10_000,
            learning_starts: 0,
            ..Default::default()
        };
        let mut dqn = Dqn::new(cfg, qnet, ObsStorage::U8, 1);
        dqn.start(&obs[..len]);
        for i in 0..n {
            dqn.replay.push(
                actions[i],
                rewards[i],
                false,
                &obs[(i + 1) * len..(i + 2) * len],
            );
        }
        let t = Instant::now();
        for _ in 0..500 {
            dqn.train_step();
        }
        println!(
            "dqn {name}: {:.3} ms per gradient step",
            t.elapsed().as_secs_f64() * 1e3 / 500.0
        );
    }
}

#[allow(dead_code)]
pub fn parts() {
    use burn::tensor::Device;
    use lifelong_learner::burn;
    use lifelong_nn::params::flat_grads;
    let net = NetSpec {
        body: Body::Cnn { side: 11 },
        head: Head::ActorCritic,
        n_actions: 3,
        input_scaling: lifelong_learner::InputScaling::AsIs,
        memory: None,
    };
    let mut rng = lifelong_numerics::rng::Xoshiro256PlusPlus::seed_from_u64(1);
    let mut params = net.init(&mut rng);
    let d = Device::flex().autodiff();
    let x: Vec<f32> = (0..64 * 363).map(|_| rng.below(2) as f32).collect();
    let mut adam = lifelong_nn::adam::Adam::new(params.len(), 3e-4, 1e-5);
    let mut t = [0.0f64; 5];
    for _ in 0..200 {
        let s = Instant::now();
        let p = params.to_tensors(&d, true);
        t[0] += s.elapsed().as_secs_f64();
        let s = Instant::now();
        let out = net.forward(&p, &x, &d);
        let l = out.actions.sum() + out.value.unwrap().sum();
        t[1] += s.elapsed().as_secs_f64();
        let s = Instant::now();
        let g = l.backward();
        t[2] += s.elapsed().as_secs_f64();
        let s = Instant::now();
        let fg = flat_grads(&p, &params.layout, &g);
        t[3] += s.elapsed().as_secs_f64();
        let s = Instant::now();
        adam.step(&mut params.values, &fg);
        t[4] += s.elapsed().as_secs_f64();
    }
    println!(
        "ms per call: to_tensors {:.3} forward {:.3} backward {:.3} grads {:.3} adam {:.3}",
        t[0] * 5.0,
        t[1] * 5.0,
        t[2] * 5.0,
        t[3] * 5.0,
        t[4] * 5.0
    );
}
