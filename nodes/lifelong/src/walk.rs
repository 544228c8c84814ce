//! `lifelong walk`: a world stepped under an experiment's shifts by a scripted policy, with
//! what it saw written to a run directory. No learning: it shows the worlds and the shifts.

use anyhow::{Context, Result, bail};
use lifelong_config::Overrides;
use lifelong_env::{Env, WorldConfig};
use lifelong_rundir::{CsvWriter, files};
use lifelong_shift::walk::{WalkRecord, Walker, walk};
use lifelong_shift::{EnvCore, ShiftPlan};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Which scripted policy walks.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum PolicyChoice {
    /// JellyBean: seek the nearest green cell; CartPole: a PD controller.
    Scripted,
    /// Uniformly random actions.
    Random,
}

/// Arguments of `lifelong walk`.
#[derive(Debug, clap::Args)]
pub struct WalkArgs {
    /// Experiment config file, or the name of an experiment preset.
    pub config: String,
    /// Steps to walk (default: the config's total_steps divided by --compress).
    #[arg(long)]
    pub steps: Option<u64>,
    /// World seed (default: the config's first seed).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Play every schedule this many times faster (periods and steps divided by it).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
    pub compress: u64,
    /// The policy that walks.
    #[arg(long, value_enum, default_value_t = PolicyChoice::Scripted)]
    pub policy: PolicyChoice,
    /// Directory for the run directory (default: the config's output_dir).
    #[arg(long, default_value = "runs")]
    pub out: PathBuf,
    /// Print only the summary.
    #[arg(long)]
    pub quiet: bool,
}

/// Walks and returns the run directory.
pub fn run(args: &WalkArgs) -> Result<PathBuf> {
    let mut config = crate::experiments::load_experiment(&args.config, &Overrides::default())?;
    crate::experiments::compress_shifts(&mut config, args.compress)?;
    let seed = args.seed.unwrap_or(config.seeds[0]);
    let steps = args
        .steps
        .unwrap_or(config.steps.total_steps / args.compress)
        .max(1);
    let plan = ShiftPlan::new(config.world.kind(), config.shifts.clone())?;
    let env = Env::new(&config.world, seed)?;
    let mut core = EnvCore::new(
        env,
        plan,
        config.steps.soft_horizon,
        steps,
        config.steps.metrics_interval,
    )?;
    let mut policy = Walker::for_world(
        &config.world,
        matches!(args.policy, PolicyChoice::Random),
        core.world().env().n_actions(),
        seed ^ 0x5EED,
    );

    let dir = run_dir(&args.out, &config.name, seed)?;
    let mut resolved = config.to_json();
    resolved["walk"] = serde_json::json!({ "seed": seed, "steps": steps, "compress": args.compress, "policy": format!("{:?}", args.policy).to_lowercase() });
    lifelong_rundir::write_atomic(
        &dir.join(files::CONFIG_RESOLVED),
        serde_json::to_string_pretty(&resolved)?.as_bytes(),
    )?;
    let jellybean = matches!(config.world, WorldConfig::JellyBean(_));
    // The run's metrics.csv, written by the core both share.
    let mut metrics = CsvWriter::create(&dir.join(files::METRICS), core.metrics_header())?;
    let mut shifts_csv = CsvWriter::create(&dir.join(files::SHIFTS), &files::SHIFTS_HEADER)?;
    let started = Instant::now();
    let quiet = args.quiet;
    let WalkRecord { phases, views } = walk(
        &mut core,
        &mut policy,
        steps,
        &mut metrics,
        &mut shifts_csv,
        |step, what| {
            if !quiet {
                println!("step {step:>9}: {what}");
            }
        },
    )?;
    let elapsed = started.elapsed().as_secs_f64();
    if !views.is_empty() {
        std::fs::write(dir.join("views.txt"), &views)?;
        if !args.quiet {
            println!(
                "\n{}",
                views.lines().take(14).collect::<Vec<_>>().join("\n")
            );
        }
    }

    println!(
        "\n{} on {} (seed {seed}), {steps} steps, {} policy:",
        config.name,
        config.world.kind(),
        format!("{:?}", args.policy).to_lowercase()
    );
    if jellybean {
        println!(
            "  {:>9}  {:<44} {:>8} {:>11} {:>8} {:>7}",
            "from", "phase", "steps", "reward/step", "bananas", "onions"
        );
    } else {
        println!(
            "  {:>9}  {:<44} {:>8} {:>11}",
            "from", "phase", "steps", "reward/step"
        );
    }
    for p in phases.iter().filter(|p| p.steps > 0) {
        let per_step = p.reward / p.steps as f64;
        if jellybean {
            println!(
                "  {:>9}  {:<44} {:>8} {:>11.4} {:>8} {:>7}",
                p.from, p.label, p.steps, per_step, p.bananas, p.onions
            );
        } else {
            println!(
                "  {:>9}  {:<44} {:>8} {:>11.4}",
                p.from, p.label, p.steps, per_step
            );
        }
    }
    if let Env::JellyBean(w, _) = core.world().env() {
        println!(
            "  explored {} patches of 32x32 cells, {} KiB of grid ({} bytes per patch)",
            w.patch_count(),
            w.grid_bytes() / 1024,
            w.grid_bytes() / w.patch_count().max(1)
        );
    }
    println!(
        "  {:.0} steps/s (observation, shifts and policy included)",
        steps as f64 / elapsed
    );
    println!("  results: {}", dir.display());
    Ok(dir)
}

fn run_dir(out: &Path, name: &str, seed: u64) -> Result<PathBuf> {
    let stamp = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    for n in 0..1000 {
        let suffix = if n == 0 {
            String::new()
        } else {
            format!("-{n}")
        };
        let dir = out.join(format!("walk-{name}-seed{seed}-{stamp}{suffix}"));
        match std::fs::create_dir_all(out).and_then(|_| std::fs::create_dir(&dir)) {
            Ok(()) => return Ok(dir),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(e).with_context(|| format!("cannot create {}", dir.display())),
        }
    }
    bail!(
        "cannot find a free run directory name under {}",
        out.display()
    )
}
