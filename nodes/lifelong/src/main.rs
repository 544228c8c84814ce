//! `lifelong`: the command line of the lifelong RL system.

mod bench;
mod ros_tools;
mod run;
mod supervise;
mod sweep;
mod walk;

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use lifelong_config::{ConfigError, ExperimentConfig, Overrides, load_file, load_str, presets};
use lifelong_rundir::{CsvTable, files};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Lifelong (never-reset, non-stationary) reinforcement learning, as ROS 2 nodes.
#[derive(Parser)]
#[command(version, about, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Check experiment configs and report every problem with its line (default: all presets).
    Validate {
        /// Config files or directories of them; none means every preset.
        paths: Vec<PathBuf>,
        /// Check each file with this algorithm preset instead of its own `algorithm`.
        #[arg(long)]
        algo: Option<String>,
        /// Check each file with this fidelity instead of its own (as `lifelong run --fidelity`).
        #[arg(long, value_parser = lifelong_config::Fidelity::parse_flag)]
        fidelity: Option<lifelong_config::Fidelity>,
        /// Print each resolved config as JSON (every default filled in).
        #[arg(long)]
        print: bool,
    },
    /// List the experiment and algorithm presets.
    Presets,
    /// Run one experiment with one seed: the five nodes, ROS 2 topics, a run directory.
    Run(run::RunArgs),
    /// Run one node of a multi-process run (the launcher starts these; start one by hand to
    /// place it yourself). Reads the run from DIR/config.resolved.json.
    Node {
        /// env, shift_scheduler, actor, learner or curiosity; env+actor for a run whose config
        /// composes the two (transport.compose).
        name: String,
        /// The run directory the launcher prepared.
        #[arg(long)]
        run_dir: PathBuf,
    },
    /// Print a run's ROS 2 topic: changepoint, shifts, progress, schedule or results.
    Echo(ros_tools::EchoArgs),
    /// Inject a shift into a running run over ROS 2 and wait for the answer.
    Inject(ros_tools::InjectArgs),
    /// Step a world under an experiment's shifts with a scripted policy and write what it saw.
    Walk(walk::WalkArgs),
    /// Measure the worlds (env), the node graph (graph), the links (links) or the learning agents
    /// against Stable-Baselines3 (agents).
    Bench(bench::BenchArgs),
    /// The main job: validate every preset, run the node graph under reward inversions, let PPO
    /// learn JellyBean-Base, let PPO+ICM see a colour swap, walk both worlds under their shifts,
    /// and print where the results are.
    Demo {
        /// Directory for the run directories.
        #[arg(long, default_value = "runs")]
        out: PathBuf,
    },
    /// Every (algorithm, seed) of an experiment, or every (experiment, algorithm, seed) of a
    /// figure preset, as its own run process, --jobs at a time, each on its own ROS domain and
    /// namespace; finished runs are skipped and interrupted ones resumed when the sweep is run
    /// again. Writes OUT/sweep.csv.
    Sweep(sweep::SweepArgs),
    /// Statistics of the run directories under DIR: per experiment and algorithm the reward after
    /// the first shift (median and IQR across seeds), pairwise Wilcoxon rank-sum tests as in the
    /// paper, and how each signal detected the shifts. Writes DIR/report.md and prints it.
    Report {
        /// A directory of run directories (or one run directory).
        dir: PathBuf,
        /// Only each run's first STEPS steps: to compare runs of different lengths over their
        /// common prefix (the detection summary, over whole runs, is left out).
        #[arg(long, value_name = "STEPS")]
        until: Option<u64>,
    },
}

fn report(dir: &std::path::Path, until: Option<u64>) -> Result<ExitCode> {
    let mut runs = lifelong_report::find_runs(dir)?;
    let mut note = String::new();
    if let Some(steps) = until {
        runs = runs.into_iter().map(|r| r.until(steps)).collect();
        note = format!("Every run up to step {steps} only (`--until {steps}`).\n\n");
    }
    if runs.is_empty() {
        anyhow::bail!(
            "{}: no run directory (a directory with config.resolved.json and metrics.csv) here or two levels below",
            dir.display()
        );
    }
    let (text, files) =
        lifelong_report::report::write(dir, &runs, &note).map_err(|e| anyhow::anyhow!(e))?;
    print!("{text}");
    println!();
    for f in files {
        println!("wrote {}", f.display());
    }
    Ok(ExitCode::SUCCESS)
}

fn main() -> ExitCode {
    use tracing_subscriber::Layer;
    use tracing_subscriber::filter::{LevelFilter, filter_fn};
    use tracing_subscriber::layer::SubscriberExt;
    use tracing_subscriber::util::SubscriberInitExt;
    // RustDDS reports every discovery step at info and warn: RUST_LOG=rustdds=info shows them.
    let filter = tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| {
        tracing_subscriber::EnvFilter::new("info,rustdds=off,ros2_client=error")
    });
    // RUST_LOG chooses what the terminal and logs/ show; /rosout always gets this program's info
    // lines and above, whatever RUST_LOG says.
    let rosout = lifelong_bus::rosout::RosoutLayer
        .with_filter(LevelFilter::INFO)
        .with_filter(filter_fn(|meta| meta.target().starts_with("lifelong")));
    tracing_subscriber::registry()
        .with(
            tracing_subscriber::fmt::layer()
                .with_writer(std::io::stderr)
                .with_filter(filter),
        )
        .with(rosout)
        .init();
    let cli = Cli::parse();
    if matches!(
        cli.command,
        Command::Presets | Command::Validate { .. } | Command::Report { .. } | Command::Echo(_)
    ) {
        // These only print: a closed pipe (`lifelong echo changepoint | head`) ends them
        // quietly, as it ends `cat`, where Rust's default would panic in `println!`. Not for
        // the launcher, sweeps or nodes, which must clean up whatever happens to their terminal.
        // SAFETY: restoring the default disposition of one signal before any thread starts.
        unsafe { libc::signal(libc::SIGPIPE, libc::SIG_DFL) };
    }
    // Every command runs nodes (as processes or as threads) or benchmarks them.
    lifelong_learner::nets::one_thread_per_node();
    match run(cli) {
        Ok(code) => code,
        Err(e) if e.downcast_ref::<run::Interrupted>().is_some() => {
            eprintln!("{e}");
            ExitCode::from(130)
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<ExitCode> {
    match cli.command {
        Command::Validate {
            paths,
            algo,
            fidelity,
            print,
        } => validate(&paths, algo, fidelity, print),
        Command::Presets => {
            list_presets();
            Ok(ExitCode::SUCCESS)
        }
        Command::Run(args) => run::run(&args).map(|_| ExitCode::SUCCESS),
        Command::Node { name, run_dir } => node(&name, &run_dir),
        Command::Echo(args) => ros_tools::echo(&args).map(|_| ExitCode::SUCCESS),
        Command::Inject(args) => ros_tools::inject(&args).map(|accepted| {
            if accepted {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(2)
            }
        }),
        Command::Walk(args) => walk::run(&args).map(|_| ExitCode::SUCCESS),
        Command::Bench(args) => bench::run(&args).map(|_| ExitCode::SUCCESS),
        Command::Demo { out } => demo(&out),
        Command::Report { dir, until } => report(&dir, until),
        Command::Sweep(args) => sweep::sweep(&args).map(|ok| {
            if ok {
                ExitCode::SUCCESS
            } else {
                ExitCode::FAILURE
            }
        }),
    }
}

/// Plays `config` `factor` times faster (`--compress`): shift schedules and the step budget
/// divided by `factor`, the name suffixed `_x<factor>`. A factor of 1 changes nothing.
pub fn compress_experiment(config: &mut ExperimentConfig, factor: u64) -> Result<()> {
    if factor <= 1 {
        return Ok(());
    }
    compress_shifts(config, factor)?;
    config.total_steps = (config.total_steps / factor).max(1);
    config.name = format!("{}_x{factor}", config.name);
    Ok(())
}

/// Every shift schedule of `config` played `factor` times faster (`walk` and `run --compress`).
pub fn compress_shifts(config: &mut ExperimentConfig, factor: u64) -> Result<()> {
    for s in &mut config.shifts {
        s.schedule = s.schedule.compressed(factor).with_context(|| {
            format!(
                "--compress {factor} leaves shift {:?} without a schedule",
                s.name
            )
        })?;
    }
    Ok(())
}

/// Refuses a config whose run would not fit this machine's memory (a 1e12-step rollout used to
/// abort a node with a failed 4 TB allocation after the others had started).
pub fn check_memory(config: &ExperimentConfig) -> Result<()> {
    let need = config.memory_estimate();
    let total = std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|m| {
            m.lines()
                .find_map(|l| l.strip_prefix("MemTotal:"))
                .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<u64>().ok())
        })
        .map(|kib| kib * 1024);
    match total {
        Some(total) if need > total => bail!(
            "{} with {} needs about {:.1} GiB for its rollouts or replay buffer, more than this machine's {:.1} GiB: expected a smaller algorithm.n_steps or algorithm.buffer_size",
            config.name,
            config.algorithm.label,
            need as f64 / (1u64 << 30) as f64,
            total as f64 / (1u64 << 30) as f64
        ),
        _ => Ok(()),
    }
}

/// A config named on the command line: a file, or the name of an experiment preset.
pub fn load_experiment(name_or_path: &str, overrides: &Overrides) -> Result<ExperimentConfig> {
    let path = Path::new(name_or_path);
    if path.exists() {
        return load_file(path, overrides).map_err(anyhow::Error::from);
    }
    if let Some(text) = presets::experiment(name_or_path) {
        let file = format!("launch_configs/experiments/{name_or_path}.yaml");
        return load_str(text, &file, name_or_path, overrides).map_err(anyhow::Error::from);
    }
    let names: Vec<&str> = presets::EXPERIMENTS.iter().map(|(n, _)| *n).collect();
    bail!(
        "{name_or_path:?} is neither a file nor an experiment preset: expected a path or one of {}",
        names.join(", ")
    )
}

fn validate(
    paths: &[PathBuf],
    algo: Option<String>,
    fidelity: Option<lifelong_config::Fidelity>,
    print: bool,
) -> Result<ExitCode> {
    let overrides = Overrides {
        algorithm_preset: algo,
        fidelity,
    };
    let mut targets: Vec<(String, Result<ExperimentConfig, ConfigError>)> = Vec::new();
    if paths.is_empty() {
        for (name, text) in presets::EXPERIMENTS {
            let file = format!("launch_configs/experiments/{name}.yaml");
            targets.push((file.clone(), load_str(text, &file, name, &overrides)));
        }
    }
    for path in paths {
        if path.is_dir() {
            let mut files: Vec<PathBuf> = std::fs::read_dir(path)
                .with_context(|| format!("cannot list {}", path.display()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|x| x == "yaml" || x == "yml"))
                .collect();
            files.sort();
            if files.is_empty() {
                bail!("{} holds no .yaml files", path.display());
            }
            for file in files {
                targets.push((file.display().to_string(), load_file(&file, &overrides)));
            }
        } else {
            targets.push((path.display().to_string(), load_file(path, &overrides)));
        }
    }
    let mut failed = 0;
    for (file, result) in &targets {
        let unsupported = result.as_ref().ok().and_then(|config| {
            // What `run` would refuse, refused here too.
            lifelong_graph::agents::unsupported(config)
                .or_else(|| check_memory(config).err().map(|e| e.to_string()))
        });
        match (result, unsupported) {
            (Ok(_), Some(reason)) => {
                failed += 1;
                println!("FAIL  {file}: {reason}");
            }
            (Ok(config), None) => {
                println!(
                    "ok    {file}: {} on {}, {} shift(s), {}, {} seed(s) x {} steps",
                    config.name,
                    config.world.kind(),
                    config.shifts.len(),
                    config.algorithm.label,
                    config.seeds.len(),
                    config.total_steps
                );
                if print {
                    println!("{}", serde_json::to_string_pretty(&config.to_json())?);
                }
            }
            (Err(e), _) => {
                failed += 1;
                println!("FAIL  {file}: {e}");
            }
        }
    }
    println!(
        "{} config(s) checked, {} with problems",
        targets.len(),
        failed
    );
    Ok(if failed == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

fn first_comment_or_description(text: &str) -> String {
    for line in text.lines() {
        if let Some(d) = line.strip_prefix("description: ") {
            return d.trim_matches('"').to_string();
        }
        if let Some(c) = line.strip_prefix("# ") {
            return c.to_string();
        }
    }
    String::new()
}

fn list_presets() {
    println!("Experiments (launch_configs/experiments/):");
    for (name, text) in presets::EXPERIMENTS {
        println!("  {name:<40} {}", first_comment_or_description(text));
    }
    println!("\nAlgorithms (launch_configs/algorithms/), for `algorithm: NAME` or `--algo NAME`:");
    for (name, text) in presets::ALGORITHMS {
        println!("  {name:<40} {}", first_comment_or_description(text));
    }
    println!("\nFigures of the paper (launch_configs/figures/), for `lifelong sweep NAME`:");
    for (name, _) in presets::FIGURES {
        match lifelong_config::figure::figure_preset(name) {
            Some(Ok(f)) => println!(
                "  {name:<40} {}: {} run(s); {}",
                f.paper,
                f.runs(),
                f.description
            ),
            Some(Err(e)) => println!("  {name:<40} (does not load: {e})"),
            None => {}
        }
    }
}

fn node(name: &str, run_dir: &Path) -> Result<ExitCode> {
    let nodes = lifelong_graph::parse_process(name).map_err(|e| anyhow::anyhow!("node {e}"))?;
    let name = lifelong_graph::process_name(&nodes);
    use std::sync::Arc;
    let (spec, launch) = lifelong_graph::read_resolved(run_dir).map_err(anyhow::Error::msg)?;
    let lifelong_graph::Wiring::MultiProcess(transport) = launch.wiring else {
        bail!(
            "{} is an in-process run: its nodes are not separate processes",
            run_dir.display()
        );
    };

    let ros = match launch.ros_domain_id {
        Some(d) => Some(lifelong_bus::RosContext::new(d, &spec.config.ros.networks)?),
        None => None,
    };
    let live = Arc::new(lifelong_graph::Live::default());
    {
        let live = live.clone();
        let _ =
            ctrlc::set_handler(move || live.stop.store(true, std::sync::atomic::Ordering::Relaxed));
    }
    if nodes.len() > 1 && !spec.config.compose_env_actor {
        bail!(
            "{}: this run does not compose {name} (transport.compose): start its nodes one by one",
            run_dir.display()
        );
    }
    // Each node of the process gets its own ROS node.
    let context =
        |_| lifelong_graph::NodeContext::for_process(spec.clone(), ros.clone(), live.clone());
    match lifelong_graph::run_process(&nodes, context, &transport) {
        Ok(summary) => {
            tracing::info!("node {name} finished: {summary}");
            let usage = ResourceUsage::of_this_process();
            tracing::info!(
                "node {name}: peak memory {:.1} MiB, CPU {:.2} s",
                usage.peak_rss_mib,
                usage.cpu_seconds
            );
            usage.append(run_dir, &name)?;
            Ok(ExitCode::SUCCESS)
        }
        Err(lifelong_graph::NodeError::Stopped) => {
            tracing::info!("node {name} stopped");
            Ok(ExitCode::from(supervise::EXIT_STOPPED as u8))
        }
        Err(e) => {
            tracing::error!("node {name} failed: {e}");
            Ok(ExitCode::FAILURE)
        }
    }
}

fn demo(out: &Path) -> Result<ExitCode> {
    println!("== 1. Every experiment preset, checked");
    if validate(&[], None, None, false)? != ExitCode::SUCCESS {
        bail!("a preset does not validate");
    }
    println!(
        "\n== 2. The node graph: five processes, ROS 2 on loopback, a random policy under reward inversions"
    );
    let run_dir = demo_run("jbw_reward_inversion_abrupt_1e5", "random", 400_000, out)?;
    let changepoints = CsvTable::read(&run_dir.join(files::CHANGEPOINTS))?;
    let [step, detector, component] = changepoints.columns(["step", "detector", "component"])?;
    println!("changepoints (step, detector, component):");
    for r in 0..changepoints.len().min(8) {
        println!(
            "  {:>8}  {}  {}",
            changepoints.text(r, step),
            changepoints.text(r, detector),
            changepoints.text(r, component)
        );
    }
    let mut dirs = vec![run_dir];
    println!(
        "\n== 3. PPO (Stable-Baselines3's defaults, the paper's CNN) learns JellyBean-Base: 61,440 steps, 30 updates"
    );
    let ppo_dir = demo_run("jbw_stationary", "ppo", 61_440, out)?;
    let train = CsvTable::read(&ppo_dir.join(files::TRAIN))?;
    let [first_step, reward_mean] = train.columns(["first_step", "reward_mean"])?;
    println!("reward per step of the rollouts (random walk: about 0):");
    for r in (0..train.len()).step_by(5) {
        println!(
            "  steps {:>6}..  {:+.3}",
            train.text(r, first_step),
            train.number::<f64>(r, reward_mean)?
        );
    }
    dirs.push(ppo_dir);
    println!(
        "\n== 4. Reactive Exploration: PPO+ICM (the paper's settings), the colours swap at step 20,480"
    );
    std::fs::create_dir_all(out)?;
    let config = out.join("demo_colour_swap.yaml");
    std::fs::write(
        &config,
        "name: demo_colour_swap\ndescription: \"One colour swap at step 20480 that stays.\"\nworld: {kind: jellybean}\nshifts:\n  - kind: colour_swap\n    schedule: {kind: once, at: 20480}\nalgorithm: ppo_icm\n",
    )?;
    let icm_dir = demo_run(&config.display().to_string(), "ppo_icm", 32_768, out)?;
    let curiosity = CsvTable::read(&icm_dir.join(files::CURIOSITY))?;
    let [step, first_step, forward] =
        curiosity.columns(["step", "first_step", "icm/forward_error"])?;
    println!("ICM forward-model error per rollout, before it trains on the rollout:");
    for r in 6..curiosity.len() {
        let at: u64 = curiosity.number(r, step)?;
        println!(
            "  steps {:>6}..{at:<6} {:>9.3}{}",
            curiosity.text(r, first_step),
            curiosity.number::<f64>(r, forward)?,
            if at > 20_480 && at <= 22_528 {
                "   <- the first rollout after the swap"
            } else {
                ""
            }
        );
    }
    dirs.push(icm_dir);
    for (preset, steps) in [
        ("jbw_reward_inversion_gw_swap_rotation", 60_000),
        ("cartpole_inverted_dynamics", 30_000),
    ] {
        println!("\n== 5. Walk: {preset}, schedules compressed 100x, a scripted policy");
        let args = walk::WalkArgs {
            config: preset.to_string(),
            steps: Some(steps),
            seed: None,
            compress: 100,
            policy: walk::PolicyChoice::Scripted,
            out: out.to_path_buf(),
            quiet: false,
        };
        dirs.push(walk::run(&args)?);
    }
    println!("\nResults:");
    for d in dirs {
        println!("  {}", d.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// One multi-process run of the main job, ROS on.
fn demo_run(config: &str, algo: &str, steps: u64, out: &Path) -> Result<PathBuf> {
    run::run(&run::RunArgs {
        config: Some(config.into()),
        resume: None,
        in_process: false,
        algo: Some(algo.into()),
        fidelity: None,
        steps: Some(steps),
        seed: None,
        out: Some(out.to_path_buf()),
        ns: None,
        domain: None,
        force: true,
        no_ros: false,
        patience: 60,
        compress: 1,
    })
}

/// What a node process used, from `getrusage`.
pub struct ResourceUsage {
    /// Peak resident set size.
    pub peak_rss_mib: f64,
    /// User plus system CPU time.
    pub cpu_seconds: f64,
}

impl ResourceUsage {
    /// This process's usage so far.
    pub fn of_this_process() -> Self {
        // SAFETY: getrusage fills the struct it is given and reads nothing else.
        let mut u: libc::rusage = unsafe { std::mem::zeroed() };
        unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) };
        let secs = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
        ResourceUsage {
            // Linux reports ru_maxrss in KiB.
            peak_rss_mib: u.ru_maxrss as f64 / 1024.0,
            cpu_seconds: secs(u.ru_utime) + secs(u.ru_stime),
        }
    }

    /// Appends `node,peak_rss_mib,cpu_seconds` to `<run_dir>/resources.csv` (one short append
    /// per process, so the nodes of a run can write it side by side).
    pub fn append(&self, run_dir: &Path, node: &str) -> Result<()> {
        use std::io::Write;
        let path = run_dir.join(files::RESOURCES);
        let open = |new: bool| {
            std::fs::OpenOptions::new()
                .create_new(new)
                .create(!new)
                .append(true)
                .open(&path)
        };
        // The process that creates the file writes the header with its row, in one write.
        let (mut f, header) = match open(true) {
            Ok(f) => (f, format!("{}\n", files::RESOURCES_HEADER.join(","))),
            Err(_) => (
                open(false).with_context(|| format!("opening {}", path.display()))?,
                String::new(),
            ),
        };
        let line = format!(
            "{header}{node},{:.1},{:.3}\n",
            self.peak_rss_mib, self.cpu_seconds
        );
        f.write_all(line.as_bytes())
            .with_context(|| format!("writing {}", path.display()))
    }
}
