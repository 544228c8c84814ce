//! Learning, end to end through the node graph (in-process, no ROS): PPO and DQN must beat the
//! uniform-random policy by a wide, stated margin within a budget that fits CI. The random
//! baseline runs on the same world and seed in the same test, so the margin is measured, not
//! assumed. Longer runs live in `lifelong bench learn` and the examples.

use lifelong_config::{Overrides, load_str};
use lifelong_graph::{Live, RunSpec, run_in_process};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

fn run(name: &str, yaml: &str, algo: Option<&str>, steps: u64, seed: u64) -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "lifelong-learning-{name}-{seed}-{}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let overrides = Overrides {
        algorithm_preset: algo.map(String::from),
        ..Default::default()
    };
    let config = load_str(yaml, "test.yaml", name, &overrides).unwrap();
    let spec = RunSpec {
        namespace: RunSpec::default_namespace(&config.name, seed),
        seed,
        total_steps: steps,
        run_dir: dir.clone(),
        patience: Duration::from_secs(60),
        resume_step: None,
        config,
    };
    let report = run_in_process(spec, None, Arc::new(Live::default()), None);
    assert!(report.failures().is_empty(), "{:?}", report.failures());
    dir
}

/// Mean reward per step over the last `last_steps` steps, from metrics.csv (1000-step rows).
fn tail_mean(dir: &Path, last_steps: u64) -> f64 {
    let text = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    let rows: Vec<(u64, f64)> = text
        .lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[0].parse().unwrap(), f[1].parse().unwrap())
        })
        .collect();
    let end = rows.last().unwrap().0;
    let mut prev = 0;
    let (mut sum, mut steps) = (0.0, 0);
    for (step, reward_sum) in rows {
        if step > end - last_steps {
            sum += reward_sum;
            steps += step - prev;
        }
        prev = step;
    }
    sum / steps as f64
}

const CARTPOLE: &str = "
world: {kind: cartpole}
algorithm: ppo
";

const JELLYBEAN: &str = "
world: {kind: jellybean}
algorithm: ppo
";

/// DQN with SB3's defaults except a run short enough for CI: learning from step 1,000 (SB3:
/// 50,000), target copied every 1,000 steps (10,000), lr 5e-4 (1e-4), epsilon over 20%.
const CARTPOLE_DQN: &str = "
world: {kind: cartpole}
algorithm:
  preset: dqn
  learning_starts: 1000
  target_update_interval: 1000
  exploration_fraction: 0.2
  learning_rate: 0.0005
";

#[test]
fn ppo_balances_lifelong_cartpole_far_better_than_random() {
    // 20 PPO updates. Reward per step is 1 upright and centred, about -111 with the pole down.
    let steps = 40_960;
    let random = tail_mean(
        &run("cp-random", CARTPOLE, Some("random"), steps, 1),
        10_000,
    );
    let ppo = tail_mean(&run("cp-ppo", CARTPOLE, None, steps, 1), 10_000);
    println!("cartpole, last 10,000 of {steps} steps: random {random:.2}, ppo {ppo:.2}");
    assert!(random < -12.0, "the random baseline moved: {random}");
    assert!(
        ppo > random + 5.0,
        "PPO {ppo:.2} is not 5 reward/step above random {random:.2}"
    );
}

#[test]
fn ppo_collects_green_items_on_jellybean() {
    // A random walk collects as many red items as green (mean reward about 0); PPO with the CNN
    // learns to steer for green within 20 updates.
    let steps = 40_960;
    let random = tail_mean(
        &run("jbw-random", JELLYBEAN, Some("random"), steps, 1),
        10_000,
    );
    let ppo = tail_mean(&run("jbw-ppo", JELLYBEAN, None, steps, 1), 10_000);
    println!("jellybean, last 10,000 of {steps} steps: random {random:.3}, ppo {ppo:.3}");
    assert!(random.abs() < 0.03, "the random baseline moved: {random}");
    assert!(
        ppo > random + 0.08,
        "PPO {ppo:.3} is not 0.08 reward/step above random {random:.3}"
    );
}

#[test]
fn dqn_learns_lifelong_cartpole() {
    let steps = 60_000;
    let random = tail_mean(
        &run("cp-dqn-random", CARTPOLE_DQN, Some("random"), steps, 2),
        10_000,
    );
    let dqn = tail_mean(&run("cp-dqn", CARTPOLE_DQN, None, steps, 2), 10_000);
    println!("cartpole, last 10,000 of {steps} steps: random {random:.2}, dqn {dqn:.2}");
    assert!(
        dqn > random + 5.0,
        "DQN {dqn:.2} is not 5 reward/step above random {random:.2}"
    );
}
