//! `lifelong bench kernels`: each network's training minibatch against this CPU's arithmetic
//! limit, measured in the same command, and with `--peers PYTHON` against PyTorch's time for the
//! same minibatch on one thread (`scripts/peers/torch_kernels.py`), also in the same command.
//!
//! The limit is the minibatch's floating-point operations divided by the fastest rate a
//! matrix-product probe reaches on one thread (each node trains on one thread, so one core is
//! what a minibatch has). Operations are counted by hand from the architectures: a layer's
//! forward pass is 2 x inputs x outputs per sample (per output position for a convolution), and
//! training costs three forward passes (the backward pass computes the gradients of the inputs
//! and of the weights, each as dear as the forward), so the counts are the usual estimate, not a
//! trace.

use anyhow::{Context, Result};
use lifelong_config::algorithm::{CuriosityConfig, DqnConfig, PpoConfig};
use lifelong_curiosity::models::Input;
use lifelong_curiosity::{Reactive, Transitions};
use lifelong_learner::burn::tensor::{Device, Tensor, TensorData};
use lifelong_learner::replay::ObsStorage;
use lifelong_learner::{Body, Dqn, Head, InputScaling, NetSpec, Ppo, Rollout};
use lifelong_numerics::rng::Xoshiro256PlusPlus;
use std::time::Instant;

/// Forward operations per 11 x 11 x 3 image of the paper's CNN body: Conv(3->32, k3, s2) at
/// 5 x 5 positions, Conv(32->64, k3, s2) at 2 x 2, Linear(256 -> 128).
const CNN_BODY: f64 = 2.0 * (25.0 * 32.0 * 27.0 + 4.0 * 64.0 * 288.0 + 256.0 * 128.0);

/// Forward operations per sample of each network, by hand.
fn forward_flop(net: &NetSpec) -> f64 {
    let a = net.n_actions as f64;
    match (net.body, net.head) {
        (Body::Cnn { .. }, Head::ActorCritic) => CNN_BODY + 2.0 * 128.0 * (a + 1.0),
        (Body::Cnn { .. }, Head::Q) => CNN_BODY + 2.0 * 128.0 * a,
        // SB3's MlpPolicy: separate 64-64 tanh nets for the policy and the value.
        (Body::Mlp { obs_len }, Head::ActorCritic) => {
            let o = obs_len as f64;
            2.0 * (2.0 * (o * 64.0 + 64.0 * 64.0) + 64.0 * (a + 1.0))
        }
        (Body::Mlp { obs_len }, Head::Q) => 2.0 * (obs_len as f64 * 64.0 + 64.0 * 64.0 + 64.0 * a),
    }
}

/// The fastest single-thread matrix-product rate (FLOP/s) over a few square sizes, in burn's
/// CPU backend as the networks use it.
fn probe_peak() -> (f64, usize) {
    let device = Device::flex();
    let mut best = (0.0, 0);
    for n in [128usize, 256, 384, 512] {
        let values: Vec<f32> = (0..n * n).map(|i| ((i % 17) as f32 - 8.0) / 8.0).collect();
        let x = Tensor::<2>::from_data(TensorData::new(values.clone(), [n, n]), &device);
        let y = Tensor::<2>::from_data(TensorData::new(values, [n, n]), &device);
        let flop = 2.0 * (n * n * n) as f64;
        let _ = lifelong_nn::params::to_vec(x.clone().matmul(y.clone()));
        let reps = ((2e9 / flop) as usize).clamp(3, 2000);
        let start = Instant::now();
        for _ in 0..reps {
            let _ = lifelong_nn::params::to_vec(x.clone().matmul(y.clone()));
        }
        let rate = flop * reps as f64 / start.elapsed().as_secs_f64();
        if rate > best.0 {
            best = (rate, n);
        }
    }
    best
}

/// The PyTorch counterpart of the minibatches, run by `--peers`.
const TORCH_PEER_SCRIPT: &str = include_str!("../../../scripts/peers/torch_kernels.py");

/// PyTorch's seconds per minibatch, by case, as the peer script measured them in this command.
fn torch_times(python: &std::path::Path) -> Result<std::collections::BTreeMap<String, f64>> {
    let script =
        std::env::temp_dir().join(format!("lifelong-torch-kernels-{}.py", std::process::id()));
    std::fs::write(&script, TORCH_PEER_SCRIPT)
        .with_context(|| format!("cannot write {}", script.display()))?;
    let lines = crate::bench::peer_lines(python, &script, &[]);
    let _ = std::fs::remove_file(&script);
    lines?
        .into_iter()
        .map(|v| match (v["case"].as_str(), v["seconds"].as_f64()) {
            (Some(case), Some(seconds)) => Ok((case.to_string(), seconds)),
            _ => anyhow::bail!("the PyTorch peer's line lacks case or seconds: {v}"),
        })
        .collect()
}

/// One row: a minibatch's measured time against its limit.
struct Row {
    /// Its case in the PyTorch peer.
    case: &'static str,
    name: &'static str,
    flop: f64,
    seconds: f64,
    target: f64,
}

fn random_obs(rng: &mut Xoshiro256PlusPlus, n: usize) -> Vec<f32> {
    (0..n).map(|_| rng.below(2) as f32).collect()
}

/// Seconds per PPO minibatch (the second of two updates of a 2048-step rollout: the first warms
/// the allocator), and the net.
fn ppo_minibatch(net: NetSpec) -> f64 {
    let n = 2048;
    let len = net.obs_len();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
    let obs = random_obs(&mut rng, (n + 1) * len);
    let actions: Vec<u32> = (0..n)
        .map(|_| rng.below(net.n_actions as u64) as u32)
        .collect();
    let rewards: Vec<f32> = (0..n).map(|_| rng.below(3) as f32 - 1.0).collect();
    let dones = vec![0u8; n];
    let rollout = Rollout {
        first_step: 0,
        obs: &obs,
        actions: &actions,
        rewards: &rewards,
        dones: &dones,
    };
    let mut ppo = Ppo::new(PpoConfig::default(), net, 1);
    ppo.learn(&rollout);
    let start = Instant::now();
    let stats = ppo.learn(&rollout);
    start.elapsed().as_secs_f64() / stats.gradient_steps.max(1) as f64
}

/// Seconds per DQN gradient step (minibatch of 32, SB3's) on a filled buffer.
fn dqn_minibatch(net: NetSpec) -> f64 {
    let len = net.obs_len();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(2);
    let config = DqnConfig {
        buffer_size: 10_000,
        learning_starts: 0,
        ..Default::default()
    };
    let storage = match net.body {
        Body::Cnn { .. } => ObsStorage::U8,
        Body::Mlp { .. } => ObsStorage::F32,
    };
    let mut dqn = Dqn::new(config, net, storage, 2);
    dqn.start(&random_obs(&mut rng, len));
    for _ in 0..4096 {
        let a = rng.below(net.n_actions as u64) as u32;
        let next = random_obs(&mut rng, len);
        dqn.replay.push(a, rng.below(3) as f32 - 1.0, false, &next);
    }
    for _ in 0..50 {
        dqn.train_step();
    }
    let steps = 400;
    let start = Instant::now();
    for _ in 0..steps {
        dqn.train_step();
    }
    start.elapsed().as_secs_f64() / steps as f64
}

/// Seconds per ICM minibatch (64 transitions: 128 images through the encoder) over one
/// 2048-step rollout at the paper's 10 passes.
fn icm_minibatch() -> f64 {
    let n = 2048;
    let len = 363;
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
    let obs = random_obs(&mut rng, (n + 1) * len);
    let actions: Vec<u32> = (0..n).map(|_| rng.below(3) as u32).collect();
    let rewards: Vec<f32> = (0..n).map(|_| rng.below(3) as f32 - 1.0).collect();
    let t = Transitions {
        obs: &obs,
        actions: &actions,
        rewards: &rewards,
    };
    let mut icm = Reactive::new(
        CuriosityConfig::default(),
        Input::Image { side: 11 },
        3,
        10,
        64,
        3,
    );
    icm.train(&t);
    let start = Instant::now();
    let losses = icm.train(&t);
    start.elapsed().as_secs_f64() / losses.steps.max(1) as f64
}

/// Prints each network's minibatch time against the limit this machine's probe measures, and
/// against PyTorch's with `peers` (the Python of `scripts/peers.sh`'s venv).
pub fn run(peers: Option<&std::path::Path>) -> Result<()> {
    // As in the nodes: one thread each, subnormals flushed.
    lifelong_nn::cpu::one_thread_per_node();
    lifelong_nn::cpu::flush_subnormals();
    let kernel = lifelong_nn::kernel::kernel();
    let (peak, size) = probe_peak();
    println!(
        "lifelong bench kernels: one thread, {kernel}; probe: {:.1} GFLOP/s at best ({size} x {size} products)",
        peak / 1e9
    );
    let cnn = NetSpec {
        body: Body::Cnn { side: 11 },
        head: Head::ActorCritic,
        n_actions: 3,
        input_scaling: InputScaling::AsIs,
        memory: None,
    };
    let mlp = NetSpec {
        body: Body::Mlp { obs_len: 4 },
        head: Head::ActorCritic,
        n_actions: 2,
        input_scaling: InputScaling::AsIs,
        memory: None,
    };
    let q = |net: NetSpec| NetSpec {
        head: Head::Q,
        ..net
    };
    // ICM: the encoder (the CNN body) on 128 images; per transition, the forward model
    // [e(s), onehot(a)] (131) -> 128 -> 128 -> 128 and the inverse model [e(s), e(s')] (256) ->
    // 128 -> 128 -> 3.
    let icm_forward = 128.0 * CNN_BODY
        + 64.0
            * 2.0
            * ((131.0 * 128.0 + 2.0 * 128.0 * 128.0)
                + (256.0 * 128.0 + 128.0 * 128.0 + 128.0 * 3.0));
    let rows = [
        Row {
            case: "ppo_cnn",
            name: "PPO, CNN (64 images)",
            flop: 3.0 * 64.0 * forward_flop(&cnn),
            seconds: ppo_minibatch(cnn),
            target: 1.5,
        },
        Row {
            case: "ppo_mlp",
            name: "PPO, MLP (64 states)",
            flop: 3.0 * 64.0 * forward_flop(&mlp),
            seconds: ppo_minibatch(mlp),
            target: 0.0,
        },
        // Online network trained (three passes), target network forward (one).
        Row {
            case: "dqn_cnn",
            name: "DQN, CNN (32 transitions)",
            flop: 4.0 * 32.0 * forward_flop(&q(cnn)),
            seconds: dqn_minibatch(q(cnn)),
            target: 1.5,
        },
        Row {
            case: "dqn_mlp",
            name: "DQN, MLP (32 transitions)",
            flop: 4.0 * 32.0 * forward_flop(&q(mlp)),
            seconds: dqn_minibatch(q(mlp)),
            target: 0.0,
        },
        Row {
            case: "icm",
            name: "ICM (64 transitions, 128 images)",
            flop: 3.0 * icm_forward,
            seconds: icm_minibatch(),
            target: 1.5,
        },
    ];
    // Measured after ours, so that neither runs beside the other.
    let torch = match peers {
        Some(python) => Some(torch_times(python)?),
        None => None,
    };
    println!(
        "  {:<34} {:>9} {:>11} {:>10} {:>9}{}",
        "minibatch",
        "MFLOP",
        "measured",
        "limit",
        "ratio",
        if torch.is_some() {
            "      torch torch/ours"
        } else {
            ""
        }
    );
    for r in rows {
        let limit = r.flop / peak;
        let goal = if r.target > 0.0 {
            format!("  (target {:.1}x)", r.target)
        } else {
            String::new()
        };
        let peer = match torch.as_ref().and_then(|t| t.get(r.case)) {
            Some(t) => format!(" {:>8.3} ms {:>9.2}x", t * 1e3, t / r.seconds),
            None if torch.is_some() => "  (no PyTorch figure)".to_string(),
            None => String::new(),
        };
        println!(
            "  {:<34} {:>9.2} {:>8.3} ms {:>7.3} ms {:>8.1}x{peer}{goal}",
            r.name,
            r.flop / 1e6,
            r.seconds * 1e3,
            limit * 1e3,
            r.seconds / limit
        );
    }
    if torch.is_some() {
        println!("  (PyTorch one thread; torch/ours > 1: ours faster)");
    }
    println!(
        "  (limit: the minibatch's operations at the probe's rate; operations counted by hand, training as three forward passes)"
    );
    Ok(())
}
