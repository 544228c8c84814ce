//! `lifelong`: the command line of the lifelong RL system.

mod bench;
mod demo;
mod experiments;
mod kernels;
mod node;
mod provenance;
mod ros_tools;
mod run;
mod slurm;
mod supervise;
mod sweep;
mod walk;

use anyhow::Result;
use clap::{Parser, Subcommand};
use std::path::PathBuf;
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
    /// List, get or set a running node's live parameters over ROS 2, as `ros2 param` does.
    Param(ros_tools::ParamArgs),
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
    /// Run task INDEX of a Slurm array written by `lifelong sweep --on slurm` (its array.sh
    /// calls this): start the task's run, or resume it from its checkpoint after a requeue.
    #[command(hide = true)]
    SlurmTask {
        /// The array's tasks.jsonl.
        table: PathBuf,
        /// The task's index (SLURM_ARRAY_TASK_ID).
        index: usize,
    },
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
        // The numbers are of the steps after each experiment's first shift: a cut at or before
        // it would leave nothing after it (and a cut run without its shift would pass for a
        // stationary one), so it is refused.
        for r in runs.iter().filter(|r| r.status.is_finished()) {
            if let Some(&first) = r.shifts.first()
                && steps <= first
            {
                anyhow::bail!(
                    "--until {steps}: experiment {} has its first shift at step {first}, and the numbers are of the steps after it; give a step past {first}",
                    r.experiment
                );
            }
            if r.rewards.first().is_none_or(|(end, _)| steps < *end) {
                anyhow::bail!(
                    "--until {steps}: no metrics row of {} ends by then; give a step of at least its first row",
                    r.dir.display()
                );
            }
        }
        runs = runs.into_iter().map(|r| r.until(steps)).collect();
        if let Some(r) = runs.iter().find(|r| {
            r.status.is_finished()
                && !r.shifts.is_empty()
                && r.samples_after_first_shift(1).is_empty()
        }) {
            anyhow::bail!(
                "--until {steps}: {} has no metrics row after its first shift (step {}) by then; give a later step",
                r.dir.display(),
                r.shifts[0]
            );
        }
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
                // Colour for a terminal only: a node's stderr is its log file, whose last line
                // the launcher quotes and run.json keeps.
                .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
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
    lifelong_nn::cpu::one_thread_per_node();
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
        } => experiments::validate(&paths, algo, fidelity, print),
        Command::Presets => {
            experiments::list_presets();
            Ok(ExitCode::SUCCESS)
        }
        Command::Run(args) => run::run(&args).map(|_| ExitCode::SUCCESS),
        Command::Node { name, run_dir } => node::node(&name, &run_dir),
        Command::Echo(args) => ros_tools::echo(&args).map(|_| ExitCode::SUCCESS),
        Command::Inject(args) => ros_tools::inject(&args).map(|accepted| {
            if accepted {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(2)
            }
        }),
        Command::Param(args) => ros_tools::param(&args).map(|taken| {
            if taken {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(2)
            }
        }),
        Command::Walk(args) => walk::run(&args).map(|_| ExitCode::SUCCESS),
        Command::Bench(args) => bench::run(&args).map(|_| ExitCode::SUCCESS),
        Command::Demo { out } => demo::demo(&out),
        Command::Report { dir, until } => report(&dir, until),
        Command::SlurmTask { table, index } => slurm::task(&table, index),
        Command::Sweep(args) => sweep::sweep(&args).map(|ok| {
            if ok {
                ExitCode::SUCCESS
            } else {
                ExitCode::FAILURE
            }
        }),
    }
}
