//! `lifelong bench`: environment steps per second on one core, and memory per explored patch,
//! against the original Jelly Bean World's measured speed.

use anyhow::{Context, Result};
use lifelong_env::cartpole::{CartPole, CartPoleParams, Push};
use lifelong_env::jellybean::{Action, JellyBean, JellyBeanConfig};
use lifelong_env::shift::ShiftKind;
use lifelong_env::{Env, WorldConfig, WorldKind};
use lifelong_numerics::rng::Xoshiro256PlusPlus;
use lifelong_shift::{Schedule, ScheduledShift, ShiftPlan, ShiftedEnv};
use std::hint::black_box;
use std::time::Instant;

/// The original Jelly Bean World (C++, pinned commit, its own build flags) driven from Python,
/// random actions, measured on this machine: 13,000 to 18,000 steps/s (issue 2).
const JBW_REFERENCE_STEPS_PER_S: (f64, f64) = (13_000.0, 18_000.0);

/// Arguments of `lifelong bench`.
#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    /// What to measure.
    #[arg(value_enum, default_value_t = Target::Env)]
    pub target: Target,
    /// Steps per measurement.
    #[arg(long, default_value_t = 5_000_000)]
    pub steps: u64,
    /// `learning`: the folder of committed runs to compare with (jbw_stationary PPO, corrected).
    #[arg(
        long,
        default_value = "docs/results/reference_fidelity_stationary/runs"
    )]
    pub band: std::path::PathBuf,
    /// `agents` and `kernels`: the Python of a venv with Stable-Baselines3 and torch
    /// (`scripts/peers.sh` makes one and prints it): each CartPole agent's SB3 counterpart, or
    /// each minibatch's PyTorch counterpart, then runs right after ours in this command, and the
    /// ratio is of two figures measured here and now.
    #[arg(long, value_name = "PYTHON")]
    pub peers: Option<std::path::PathBuf>,
}

/// What `lifelong bench` measures.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum Target {
    /// Environment steps per second, and memory per explored patch.
    Env,
    /// Steps per second of the whole node graph, multi-process (and with env and actor composed)
    /// against in-process, for the random walk (`--steps`, at most 1e6) and PPO (1/16 of them).
    Graph,
    /// Round trip of a 64 x 11 x 11 x 3 observation batch over iceoryx2 and over DDS.
    Links,
    /// PPO and DQN end to end in the multi-process graph, with each node's peak memory, against
    /// Stable-Baselines3 run in the same command (`--peers PYTHON`) or else against figures of
    /// an earlier session (said so); and a full million-transition replay buffer.
    Agents,
    /// The wall time Reactive Exploration adds to PPO on JellyBean in the multi-process graph
    /// (target: at most 30%), for the ICM at the paper's 10 passes per rollout and fewer, RND
    /// and the ICM with the reward model.
    Curiosity,
    /// Each network's training minibatch (PPO's CNN and MLP, DQN's, the ICM) against this CPU's
    /// arithmetic limit, which a matrix-product probe measures in the same command, and with
    /// `--peers PYTHON` against PyTorch's for the same minibatch.
    Kernels,
    /// Learning quality: PPO on JellyBean-Base, seeds 1-5, 120,000 steps each, against the
    /// committed 5-seed runs (`--band`): per-seed means, a seed-level test and interval of the
    /// difference, the 20,000-step windows against the committed band, and which seeds are bit
    /// for bit the committed ones. A change that alters how well the learner learns shows here.
    Learning,
}

fn rate(steps: u64, f: impl FnOnce()) -> f64 {
    let t = Instant::now();
    f();
    steps as f64 / t.elapsed().as_secs_f64()
}

/// Prints the measurements.
pub fn run(args: &BenchArgs) -> Result<()> {
    match args.target {
        Target::Env => env(args.steps),
        Target::Graph => graph(args.steps.min(1_000_000)),
        Target::Links => links(),
        Target::Agents => agents(args.peers.as_deref()),
        Target::Curiosity => curiosity(),
        Target::Kernels => crate::kernels::run(args.peers.as_deref()),
        Target::Learning => learning(&args.band),
    }
}

/// Steps of each run of the learning benchmark, and its windows.
const LEARNING_STEPS: u64 = 120_000;
const LEARNING_WINDOW: u64 = 20_000;

fn learning(band: &std::path::Path) -> Result<()> {
    use lifelong_report::seed_level::{compare_seeds, draw_seed};
    let committed: Vec<lifelong_report::RunData> = lifelong_report::find_runs(band)
        .with_context(|| format!("--band {}", band.display()))?
        .into_iter()
        .filter(|r| r.experiment == "jbw_stationary" && r.label == "ppo" && !r.is_damaged())
        .map(|r| r.until(LEARNING_STEPS))
        .collect();
    if committed.is_empty() {
        anyhow::bail!(
            "--band {}: no jbw_stationary PPO (corrected) run found: expected the committed runs of docs/results/reference_fidelity_stationary/runs",
            band.display()
        );
    }
    let out = std::env::temp_dir().join(format!("lifelong-bench-learning-{}", std::process::id()));
    std::fs::create_dir_all(&out)?;
    println!(
        "lifelong bench learning: PPO on JellyBean-Base, {LEARNING_STEPS} steps a seed, against {} committed run(s) in {}; this machine's kernel: {}",
        committed.len(),
        band.display(),
        lifelong_nn::kernel::kernel()
    );
    let mut today = Vec::new();
    for seed in committed.iter().map(|r| r.seed) {
        let (rate, dir) = run_child(
            &[
                "jbw_stationary",
                "--algo",
                "ppo",
                "--seed",
                &seed.to_string(),
                "--steps",
                &LEARNING_STEPS.to_string(),
                "--no-ros",
            ],
            &out,
        )?;
        let run = lifelong_report::load_run(&dir)?;
        let earlier = committed
            .iter()
            .find(|r| r.seed == seed)
            .expect("a seed of the band");
        let same = run.rewards == earlier.rewards;
        let first_apart = run
            .rewards
            .iter()
            .zip(&earlier.rewards)
            .find(|(a, b)| a != b)
            .map(|(a, _)| a.0);
        println!(
            "  seed {seed}: mean reward per step {:.4} (committed {:.4}), {rate:.0} steps/s, {}",
            run.mean_after_first_shift(),
            earlier.mean_after_first_shift(),
            match (same, first_apart) {
                (true, _) => "bit for bit the committed run".to_string(),
                (false, Some(step)) => format!("apart from the committed run from step {step}"),
                (false, None) => "rows differ in number".to_string(),
            }
        );
        today.push(run);
    }
    let means = |runs: &[lifelong_report::RunData]| -> Vec<f64> {
        runs.iter().map(|r| r.mean_after_first_shift()).collect()
    };
    let c = compare_seeds(
        &means(&today),
        &means(&committed),
        draw_seed(&["today", "committed"]),
    );
    let (u, p) = c.mann_whitney.unwrap_or((f64::NAN, f64::NAN));
    println!(
        "  today - committed: {:+.4}, 95% Welch [{:+.4}, {:+.4}], bootstrap [{:+.4}, {:+.4}]; exact Mann-Whitney U = {u}, p = {p:.3}",
        c.bootstrap.map_or(f64::NAN, |b| b.estimate),
        c.welch.map_or(f64::NAN, |w| w.interval.low),
        c.welch.map_or(f64::NAN, |w| w.interval.high),
        c.bootstrap.map_or(f64::NAN, |b| b.low),
        c.bootstrap.map_or(f64::NAN, |b| b.high),
    );
    let window = |r: &lifelong_report::RunData, end: u64| {
        let v: Vec<f64> = r
            .rewards
            .iter()
            .filter(|(s, _)| *s > end - LEARNING_WINDOW && *s <= end)
            .map(|(_, x)| *x)
            .collect();
        v.iter().sum::<f64>() / v.len().max(1) as f64
    };
    println!("  window       today's median   committed band (min-max over seeds)");
    let mut inside = 0;
    let windows = LEARNING_STEPS / LEARNING_WINDOW;
    for w in 1..=windows {
        let end = w * LEARNING_WINDOW;
        let now: Vec<f64> = today.iter().map(|r| window(r, end)).collect();
        let then: Vec<f64> = committed.iter().map(|r| window(r, end)).collect();
        let (lo, hi) = then
            .iter()
            .fold((f64::MAX, f64::MIN), |(a, b), &x| (a.min(x), b.max(x)));
        let m = lifelong_report::stats::median(&now);
        inside += usize::from(lo <= m && m <= hi);
        println!(
            "  {:>6}-{:<6} {m:>13.4}   [{lo:.4}, {hi:.4}]{}",
            end - LEARNING_WINDOW,
            end,
            if lo <= m && m <= hi { "" } else { "  outside" }
        );
    }
    println!("  {inside} of {windows} windows' medians inside the committed band");
    let _ = std::fs::remove_dir_all(&out);
    Ok(())
}

fn curiosity() -> Result<()> {
    let out = std::env::temp_dir().join(format!("lifelong-bench-curiosity-{}", std::process::id()));
    std::fs::create_dir_all(&out)?;
    let variants = [
        ("ppo", "ppo"),
        ("ppo_icm (10 passes, the paper's schedule)", "ppo_icm"),
        (
            "ppo_icm, 10 passes of consecutive runs",
            "{preset: ppo_icm, curiosity: {minibatches: consecutive}}",
        ),
        (
            "ppo_icm, 3 passes",
            "{preset: ppo_icm, curiosity: {epochs: 3}}",
        ),
        (
            "ppo_icm, 2 passes",
            "{preset: ppo_icm, curiosity: {epochs: 2}}",
        ),
        ("ppo_icm_rm (ICM + reward model, 10 passes)", "ppo_icm_rm"),
        ("ppo_rnd (10 passes)", "ppo_rnd"),
    ];
    println!(
        "lifelong bench curiosity: PPO on JellyBean-Base, multi-process graph, 30,720 steps each; wall time against PPO (target: PPO+ICM at most 1.30x)"
    );
    let mut ppo_rate = None;
    for (i, (name, algorithm)) in variants.iter().enumerate() {
        let config = out.join(format!("variant{i}.yaml"));
        std::fs::write(
            &config,
            format!(
                "name: bench_curiosity_{i}\nworld: {{kind: jellybean}}\nalgorithm: {algorithm}\n"
            ),
        )?;
        let path = config.display().to_string();
        let (rate, _) = run_child(&[path.as_str(), "--steps", "30720"], &out)?;
        let base = *ppo_rate.get_or_insert(rate);
        println!(
            "  {name:<46} {rate:>7.0} steps/s  wall time {:.2}x PPO's",
            base / rate
        );
    }
    let _ = std::fs::remove_dir_all(&out);
    Ok(())
}

/// One `lifelong run` as a child process; returns its steps/s and its run directory.
fn run_child(args: &[&str], out: &std::path::Path) -> Result<(f64, std::path::PathBuf)> {
    let exe = std::env::current_exe()?;
    let o = std::process::Command::new(exe)
        .arg("run")
        .args(args)
        .arg("--force")
        .arg("--out")
        .arg(out)
        .output()?;
    let text = String::from_utf8_lossy(&o.stdout);
    let rate: Option<f64> = text.lines().find_map(|l| {
        l.split_once(" steps/s")
            .and_then(|(head, _)| head.rsplit('(').next()?.parse().ok())
    });
    let dir = text
        .lines()
        .find_map(|l| l.strip_prefix("results: "))
        .map(std::path::PathBuf::from);
    match (rate, dir) {
        (Some(rate), Some(dir)) if o.status.success() => Ok((rate, dir)),
        _ => anyhow::bail!(
            "lifelong run {} failed: {text}{}",
            args.join(" "),
            String::from_utf8_lossy(&o.stderr)
        ),
    }
}

/// The peer script, carried in the binary so the benchmark runs from any folder.
const SB3_PEER_SCRIPT: &str = include_str!("../../../scripts/peers/sb3_agents.py");

/// What the SB3 peer measured.
struct PeerFigure {
    peer: String,
    steps_per_s: f64,
    peak_rss_mib: f64,
}

/// Runs a peer script with `python` and returns the JSON objects it printed, one a line (the
/// peer scripts hide CUDA and keep torch to one thread); a failure shows all it printed.
pub(crate) fn peer_lines(
    python: &std::path::Path,
    script: &std::path::Path,
    args: &[String],
) -> Result<Vec<serde_json::Value>> {
    let o = std::process::Command::new(python)
        .arg(script)
        .args(args)
        .output()
        .with_context(|| format!("cannot start the peer with {}", python.display()))?;
    let text = String::from_utf8_lossy(&o.stdout);
    let failed = || {
        anyhow::anyhow!(
            "the peer ({} {} {}) failed: {text}{}",
            python.display(),
            script.display(),
            args.join(" "),
            String::from_utf8_lossy(&o.stderr)
        )
    };
    if !o.status.success() {
        return Err(failed());
    }
    text.lines()
        .filter(|l| l.starts_with('{'))
        .map(|l| serde_json::from_str(l).map_err(|_| failed()))
        .collect()
}

/// Runs SB3's counterpart of an agent with `python`.
fn run_peer(
    python: &std::path::Path,
    script: &std::path::Path,
    args: &[String],
) -> Result<PeerFigure> {
    let lines = peer_lines(python, script, args)?;
    let v = lines
        .last()
        .with_context(|| format!("the SB3 peer printed no result ({})", args.join(" ")))?;
    let number = |k: &str| {
        v[k].as_f64()
            .with_context(|| format!("the SB3 peer's line lacks {k}: {v}"))
    };
    Ok(PeerFigure {
        peer: v["peer"]
            .as_str()
            .unwrap_or("stable-baselines3")
            .to_string(),
        steps_per_s: number("steps_per_s")?,
        peak_rss_mib: number("peak_rss_mib")?,
    })
}

/// One agent of `bench agents`: our run's arguments, the SB3 counterpart's (None: no peer that
/// `--peers` installs, i.e. SB3 on the original Jelly Bean World), the target ratio, and the
/// fallback: SB3 2.9.2's env steps/s (torch 2.15, CPU, one env, default hyperparameters) as
/// measured in an earlier session on that session's machine (issue 4). The figures of another
/// day and machine make a ratio that can be off by half (SB3 PPO CartPole ran 1,069-1,076 steps/s
/// on a later machine), so `--peers` measures SB3 in the same command.
struct AgentCase {
    name: &'static str,
    ours: Vec<String>,
    peer: Option<Vec<String>>,
    target: f64,
    /// None where no earlier measurement exists (sb3-contrib's RecurrentPPO).
    constant: Option<f64>,
}

fn agents(peers: Option<&std::path::Path>) -> Result<()> {
    let out = std::env::temp_dir().join(format!("lifelong-bench-agents-{}", std::process::id()));
    std::fs::create_dir_all(&out)?;
    let script = out.join("sb3_agents.py");
    std::fs::write(&script, SB3_PEER_SCRIPT)?;
    // DQN measured while it trains (SB3 waits 50,000 steps before its first gradient step; the
    // waiting phase runs at the random policy's speed and says nothing about the learner).
    let dqn_cartpole = out.join("dqn_cartpole.yaml");
    std::fs::write(
        &dqn_cartpole,
        "name: bench_dqn_cartpole\nworld: {kind: cartpole}\nalgorithm: {preset: dqn, learning_starts: 1000}\n",
    )?;
    let dqn_jbw = out.join("dqn_jbw.yaml");
    std::fs::write(
        &dqn_jbw,
        "name: bench_dqn_jbw\nworld: {kind: jellybean}\nalgorithm: {preset: dqn, learning_starts: 1000}\n",
    )?;
    let strings = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    let cases = [
        AgentCase {
            name: "PPO, CNN, JellyBean (SB3 on the original JBW)",
            ours: strings(&["jbw_stationary", "--algo", "ppo", "--steps", "30720"]),
            peer: None,
            target: 4.0,
            constant: Some(840.0),
        },
        AgentCase {
            name: "PPO, MLP, CartPole",
            ours: strings(&["cartpole_stationary", "--algo", "ppo", "--steps", "61440"]),
            peer: Some(strings(&["ppo", "61440"])),
            target: 3.0,
            constant: Some(1_717.0),
        },
        AgentCase {
            name: "PPO-LSTM, MLP, CartPole (sb3-contrib RecurrentPPO)",
            ours: strings(&[
                "cartpole_stationary",
                "--algo",
                "ppo_lstm",
                "--steps",
                "30720",
            ]),
            peer: Some(strings(&["ppo_lstm", "30720"])),
            target: 3.0,
            constant: None,
        },
        AgentCase {
            name: "DQN, MLP, CartPole",
            ours: vec![
                dqn_cartpole.display().to_string(),
                "--steps".into(),
                "60000".into(),
            ],
            peer: Some(strings(&["dqn", "60000", "1000"])),
            target: 3.0,
            constant: Some(2_061.0),
        },
        AgentCase {
            name: "DQN, CNN, JellyBean (SB3 on the original JBW)",
            ours: vec![
                dqn_jbw.display().to_string(),
                "--steps".into(),
                "20000".into(),
            ],
            peer: None,
            target: 0.0,
            constant: Some(800.0),
        },
    ];
    match peers {
        Some(python) => println!(
            "lifelong bench agents: multi-process graph, ROS on (loopback); each CartPole agent's SB3 counterpart ({}) runs right after it in this command",
            python.display()
        ),
        None => println!(
            "lifelong bench agents: multi-process graph, ROS on (loopback), against SB3 figures of an earlier session and machine (constants, not measured here: `--peers \"$(scripts/peers.sh)\"` measures SB3 in this command)"
        ),
    }
    for case in &cases {
        let a: Vec<&str> = case.ours.iter().map(String::as_str).collect();
        let (rate, dir) = run_child(&a, &out)?;
        let usage = lifelong_rundir::CsvTable::read(&dir.join(lifelong_rundir::files::RESOURCES))?;
        let [node, mib] = usage.columns(["node", "peak_rss_mib"])?;
        let mut total = 0.0;
        let mut parts = Vec::new();
        for r in 0..usage.len() {
            total += usage.number::<f64>(r, mib)?;
            parts.push(format!("{} {}", usage.text(r, node), usage.text(r, mib)));
        }
        let goal = if case.target > 0.0 {
            format!(", target {:.0}x", case.target)
        } else {
            String::new()
        };
        let name = case.name;
        match (peers, &case.peer) {
            (Some(python), Some(peer_args)) => {
                let peer = run_peer(python, &script, peer_args)?;
                println!(
                    "  {name:<48} {rate:>7.0} steps/s, SB3 {:>7.0} steps/s here: {:.1}x{goal}",
                    peer.steps_per_s,
                    rate / peer.steps_per_s
                );
                println!(
                    "      peak MiB: ours {total:.0} over five processes ({}); SB3 {:.0} in one ({})",
                    parts.join(", "),
                    peer.peak_rss_mib,
                    peer.peer
                );
            }
            (peers, _) => {
                let why = if peers.is_some() {
                    " (SB3 on the original Jelly Bean World needs its build, which --peers does not install)"
                } else {
                    ""
                };
                match case.constant {
                    Some(constant) => println!(
                        "  {name:<48} {rate:>7.0} steps/s  {:.1}x the constant {constant:.0}{goal}{why}",
                        rate / constant
                    ),
                    None => println!(
                        "  {name:<48} {rate:>7.0} steps/s  (no earlier figure of the peer: --peers measures it)"
                    ),
                }
                println!(
                    "      peak MiB per node: {} (sum {total:.0})",
                    parts.join(", ")
                );
            }
        }
    }
    // A full replay buffer, filled for real (untouched pages would not count).
    let rss = || -> f64 {
        std::fs::read_to_string("/proc/self/status")
            .ok()
            .and_then(|s| {
                s.lines()
                    .find_map(|l| l.strip_prefix("VmRSS:"))
                    .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<f64>().ok())
            })
            .unwrap_or(0.0)
            / 1024.0
    };
    let before = rss();
    let mut replay = lifelong_learner::replay::Replay::new(
        1_000_000,
        363,
        lifelong_learner::replay::ObsStorage::U8,
    );
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
    let mut obs = vec![0.0f32; 363];
    replay.start(&obs);
    for _ in 0..1_000_000 {
        for o in obs.iter_mut().step_by(7) {
            *o = rng.below(2) as f32;
        }
        replay.push(rng.below(3) as u32, 0.0, false, &obs);
    }
    println!(
        "  DQN replay, 1,000,000 JellyBean transitions, full: {:.0} MiB resident ({} MiB computed; two f32 copies would be 2,769)",
        rss() - before,
        replay.bytes() / (1 << 20)
    );
    let _ = std::fs::remove_dir_all(&out);
    Ok(())
}

fn graph(steps: u64) -> Result<()> {
    let out = std::env::temp_dir().join(format!("lifelong-bench-graph-{}", std::process::id()));
    std::fs::create_dir_all(&out)?;
    let preset = "jbw_reward_inversion_abrupt_1e5";
    println!(
        "lifelong bench graph: {preset}, ROS on (loopback); target: multi-process at least 0.9 of in-process"
    );
    // The same experiment with env and actor composed into one process.
    let text = lifelong_config::presets::experiment(preset).context("the preset exists")?;
    let composed = out.join(format!("{preset}.yaml"));
    std::fs::write(
        &composed,
        format!("name: {preset}\n{text}\ntransport: {{compose: [env, actor]}}\n"),
    )?;
    let composed = composed.display().to_string();
    // The random walk is the transport's worst case (a step costs about as much as one
    // observation's round trip between two processes); PPO is what the graph is for: it acts
    // with the CNN at every step and learns from each rollout of 2048.
    let ppo_steps = (steps / 16).max(2048);
    for (algo, steps) in [("random", steps), ("ppo", ppo_steps)] {
        println!("  {algo}, {steps} steps:");
        let steps_arg = steps.to_string();
        let mut rates = Vec::new();
        for (mode, config, extra) in [
            ("multi-process", preset, None),
            ("env+actor composed", composed.as_str(), None),
            ("in-process", preset, Some("--in-process")),
        ] {
            let mut args = vec![config, "--algo", algo, "--steps", &steps_arg];
            args.extend(extra);
            let (rate, _) = run_child(&args, &out)?;
            println!("    {mode:<20} {rate:>10.0} steps/s");
            rates.push(rate);
        }
        println!(
            "    multi-process / in-process: {:.2}; with env and actor composed: {:.2}",
            rates[0] / rates[2],
            rates[1] / rates[2]
        );
    }
    let _ = std::fs::remove_dir_all(&out);
    Ok(())
}

/// A float batch for the DDS leg of the link benchmark (not a lifelong_msgs message).
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
struct FloatBatch {
    data: Vec<f32>,
}

impl lifelong_msgs::RosMessage for FloatBatch {
    const PACKAGE: &'static str = "lifelong_bench";
    const NAME: &'static str = "FloatBatch";
    fn fields() -> Vec<lifelong_msgs::FieldDesc> {
        vec![lifelong_msgs::FieldDesc {
            name: "data",
            ros_type: "float32[]".into(),
        }]
    }
    fn constants() -> Vec<lifelong_msgs::ConstantDesc> {
        Vec::new()
    }
}

impl lifelong_bus::wire::Wire for FloatBatch {
    fn encoded_len(&self) -> usize {
        lifelong_bus::wire::seq_len(self.data.len(), 4)
    }
    fn encode(&self, out: &mut lifelong_bus::wire::Encoder<'_>) {
        out.f32s(&self.data);
    }
    fn decode(
        d: &mut lifelong_bus::wire::Decoder<'_>,
    ) -> Result<Self, lifelong_bus::wire::WireError> {
        Ok(FloatBatch { data: d.f32s()? })
    }
}

fn percentiles(mut us: Vec<f64>) -> (f64, f64) {
    us.sort_by(|a, b| a.total_cmp(b));
    (us[us.len() / 2], us[us.len() * 99 / 100])
}

fn links() -> Result<()> {
    use lifelong_bus::link::{Receiver, Sender};
    use lifelong_bus::shm::{ShmNode, Waiting};
    use std::time::Duration;
    let batch = FloatBatch {
        data: vec![0.5; 64 * 11 * 11 * 3],
    };
    let rounds = 2000;
    println!(
        "lifelong bench links: round trip of a 64x11x11x3 f32 batch ({} KB), {rounds} rounds, two threads",
        batch.data.len() * 4 / 1000
    );

    let prefix = format!("lifelong_bench_{}_", std::process::id());
    let patience = Duration::from_secs(10);
    let shm = {
        let a = ShmNode::new(&prefix, "ping")?;
        let mut tx = a.sender::<FloatBatch>("ping", 1, patience)?;
        let mut rx = a.receiver::<FloatBatch>("pong", Waiting::Eager)?;
        let p = prefix.clone();
        let echo = std::thread::spawn(move || -> Result<()> {
            let b = ShmNode::new(&p, "pong")?;
            let mut rx = b.receiver::<FloatBatch>("ping", Waiting::Eager)?;
            let mut tx = b.sender::<FloatBatch>("pong", 1, patience)?;
            for _ in 0..rounds {
                tx.send(&rx.recv(patience, "ping")?)?;
            }
            Ok(())
        });
        let mut us = Vec::with_capacity(rounds);
        for _ in 0..rounds {
            let t = Instant::now();
            tx.send(&batch)?;
            black_box(rx.recv(patience, "pong")?);
            us.push(t.elapsed().as_secs_f64() * 1e6);
        }
        echo.join()
            .map_err(|_| anyhow::anyhow!("echo thread panicked"))??;
        percentiles(us)
    };
    lifelong_bus::shm::remove_run(&prefix)?;

    let dds = {
        // Two participants, as two processes would have.
        let domain = lifelong_bus::domain_id(None)?;
        let ctx_a = lifelong_bus::RosContext::new(domain, &[std::net::Ipv4Addr::LOCALHOST])?;
        let ctx_b = lifelong_bus::RosContext::new(domain, &[std::net::Ipv4Addr::LOCALHOST])?;
        let ns = format!("/bench_links/p{}", std::process::id());
        let mut a = ctx_a.node(&ns, "ping")?;
        let mut b = ctx_b.node(&ns, "pong")?;
        let ping_pub = a.publisher::<FloatBatch>("ping", lifelong_bus::qos::signal())?;
        let pong_sub = a.subscription::<FloatBatch>("pong", lifelong_bus::qos::signal())?;
        let ping_sub = b.subscription::<FloatBatch>("ping", lifelong_bus::qos::signal())?;
        let pong_pub = b.publisher::<FloatBatch>("pong", lifelong_bus::qos::signal())?;
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let s = stop.clone();
        let echo = std::thread::spawn(move || {
            while !s.load(std::sync::atomic::Ordering::Relaxed) {
                match ping_sub.try_take() {
                    Some(m) => {
                        let _ = pong_pub.publish(m);
                    }
                    None => std::thread::yield_now(),
                }
            }
        });
        // Discovery: publish until the first answer comes back.
        let warm = Instant::now();
        loop {
            ping_pub.publish(batch.clone())?;
            std::thread::sleep(Duration::from_millis(20));
            if pong_sub.try_take().is_some() {
                break;
            }
            anyhow::ensure!(
                warm.elapsed() < Duration::from_secs(20),
                "DDS peers did not discover each other"
            );
        }
        while pong_sub.try_take().is_some() {}
        let mut us = Vec::with_capacity(rounds / 4);
        for _ in 0..rounds / 4 {
            let t = Instant::now();
            ping_pub.publish(batch.clone())?;
            loop {
                if let Some(m) = pong_sub.try_take() {
                    black_box(m);
                    break;
                }
                anyhow::ensure!(
                    t.elapsed() < Duration::from_secs(5),
                    "a DDS round trip was lost"
                );
                std::thread::yield_now();
            }
            us.push(t.elapsed().as_secs_f64() * 1e6);
        }
        stop.store(true, std::sync::atomic::Ordering::Relaxed);
        let _ = echo.join();
        percentiles(us)
    };
    println!(
        "  iceoryx2 shared memory  p50 {:>8.1} us   p99 {:>8.1} us",
        shm.0, shm.1
    );
    println!(
        "  DDS (RustDDS, loopback) p50 {:>8.1} us   p99 {:>8.1} us",
        dds.0, dds.1
    );
    println!(
        "  iceoryx2 is {:.1}x faster at p50 (target: at least 4x, and under 100 us)",
        dds.0 / shm.0
    );
    Ok(())
}

fn env(n: u64) -> Result<()> {
    println!("lifelong bench: {n} steps per measurement, one thread");

    let mut world = JellyBean::new(JellyBeanConfig::default(), 1)?;
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(2);
    let mut obs = vec![0.0f32; 363];
    let jbw = rate(n, || {
        for _ in 0..n {
            world.step(Action::ALL[rng.below(3) as usize]);
            world.observe(&mut obs);
            black_box(&obs);
        }
    });
    let patches = world.patch_count();
    let bytes_per_patch = world.grid_bytes() as f64 / patches as f64;

    let stacked = ShiftPlan::new(
        WorldKind::JellyBean,
        vec![
            ScheduledShift {
                name: "inv".into(),
                kind: ShiftKind::RewardInversion,
                schedule: Schedule::Toggle { period: 100_000 },
            },
            ScheduledShift {
                name: "gw".into(),
                kind: ShiftKind::GreenWhiteSwap,
                schedule: Schedule::Toggle { period: 50_000 },
            },
            ScheduledShift {
                name: "rot".into(),
                kind: ShiftKind::rotation(180)?,
                schedule: Schedule::Toggle { period: 50_000 },
            },
        ],
    )?;
    let env = Env::new(&WorldConfig::JellyBean(JellyBeanConfig::default()), 1)?;
    let mut events = Vec::new();
    let mut shifted = ShiftedEnv::new(env, stacked, &mut events)?;
    let jbw_shifted = rate(n, || {
        for _ in 0..n {
            let t = shifted
                .step(rng.below(3) as usize, &mut obs, &mut events)
                .expect("valid action");
            black_box(t);
            events.clear();
        }
    });

    let mut pole = CartPole::new(CartPoleParams::default(), 1)?;
    let mut state = [0.0f32; 4];
    let cartpole = rate(n, || {
        for _ in 0..n {
            let push = if rng.next_u64() & 1 == 0 {
                Push::Left
            } else {
                Push::Right
            };
            black_box(pole.step(push));
            pole.observe(&mut state);
            black_box(&state);
        }
    });

    let (lo, hi) = JBW_REFERENCE_STEPS_PER_S;
    println!(
        "  JellyBean, random actions, 11x11x3 observation  {jbw:>12.0} steps/s  ({:.0}x to {:.0}x the original JBW's 13,000-18,000; target 1,000,000)",
        jbw / hi,
        jbw / lo
    );
    println!("  JellyBean under GW-Swap + rotation + inversion  {jbw_shifted:>12.0} steps/s");
    println!(
        "  CartPole, random actions, state observation     {cartpole:>12.0} steps/s  (target 10,000,000)"
    );
    println!(
        "  memory: {patches} patches explored, {bytes_per_patch:.0} bytes per patch (1024 cells of 1 byte + index)"
    );
    Ok(())
}
