//! `lifelong walk`: a world stepped under an experiment's shifts by a scripted policy, with
//! what it saw written to a run directory. No learning: it shows the worlds and the shifts.

use anyhow::{Context, Result, bail};
use lifelong_config::Overrides;
use lifelong_env::scripted::{GreenSeeker, PoleBalancer, RandomPolicy};
use lifelong_env::{Env, WorldConfig};
use lifelong_rundir::{CsvWriter, files};
use lifelong_shift::{EnvCore, ShiftEvent, ShiftPlan};
use std::fmt::Write as _;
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

enum Policy {
    Seeker(GreenSeeker),
    Balancer(PoleBalancer),
    Random(RandomPolicy),
}

impl Policy {
    fn act(&mut self, obs: &[f32]) -> usize {
        match self {
            Policy::Seeker(p) => p.act(obs),
            Policy::Balancer(p) => p.act(obs),
            Policy::Random(p) => p.act(),
        }
    }
}

/// Rewards and items between two shift events.
#[derive(Default)]
struct Phase {
    from: u64,
    label: String,
    steps: u64,
    reward: f64,
    bananas: u64,
    onions: u64,
}

/// Walks and returns the run directory.
pub fn run(args: &WalkArgs) -> Result<PathBuf> {
    let mut config = crate::experiments::load_experiment(&args.config, &Overrides::default())?;
    crate::experiments::compress_shifts(&mut config, args.compress)?;
    let seed = args.seed.unwrap_or(config.seeds[0]);
    let steps = args
        .steps
        .unwrap_or(config.total_steps / args.compress)
        .max(1);
    let plan = ShiftPlan::new(config.world.kind(), config.shifts.clone())?;
    let env = Env::new(&config.world, seed)?;
    let mut core = EnvCore::new(
        env,
        plan,
        config.soft_horizon,
        steps,
        config.metrics_interval,
    )?;
    let mut policy = match (args.policy, &config.world) {
        (PolicyChoice::Random, _) => Policy::Random(RandomPolicy::new(
            core.world().env().n_actions(),
            seed ^ 0x5EED,
        )),
        (PolicyChoice::Scripted, WorldConfig::JellyBean(c)) => {
            Policy::Seeker(GreenSeeker::new(c.view_side(), seed ^ 0x5EED))
        }
        (PolicyChoice::Scripted, WorldConfig::CartPole(_)) => Policy::Balancer(PoleBalancer),
    };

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
    let mut views = String::new();

    let mut obs = vec![0.0f32; core.world().env().obs_len()];
    core.observe(&mut obs);
    let side = match &config.world {
        WorldConfig::JellyBean(c) => c.view_side(),
        WorldConfig::CartPole(_) => 0,
    };
    let mut phases = vec![Phase {
        label: "start".into(),
        ..Default::default()
    }];
    log_events(
        &core.take_events(),
        &mut shifts_csv,
        &mut phases,
        args.quiet,
    )?;
    let started = Instant::now();
    for _ in 0..steps {
        let action = policy.act(&obs);
        // Keep the view before a step only when that step brings a shift (the world renders the
        // next step's state): copying every view would cost more than the step.
        let world = core.world();
        let before =
            (jellybean && world.plan().changes_at(world.step_count() + 1)).then(|| obs.clone());
        let stepped = core.step(action, &mut obs)?;
        let t = stepped.transition;
        let phase = phases.last_mut().expect("one phase at least");
        phase.steps += 1;
        phase.reward += t.outcome.reward;
        phase.bananas += t.outcome.bananas as u64;
        phase.onions += t.outcome.onions as u64;
        if let Some(row) = stepped.metrics {
            row.write(&mut metrics)?;
        }
        if core.has_events() {
            let events = core.take_events();
            if let Some(before) = before
                && events
                    .iter()
                    .any(|e| e.kind.world() == lifelong_env::WorldKind::JellyBean)
                && views.len() < 8_000
            {
                let _ = writeln!(
                    views,
                    "step {}: the view before and after {}\n",
                    t.step + 1,
                    describe(&events)
                );
                views.push_str(&side_by_side(
                    &render_ascii(&before, side),
                    &render_ascii(&obs, side),
                ));
                views.push('\n');
            }
            log_events(&events, &mut shifts_csv, &mut phases, args.quiet)?;
            phases.last_mut().expect("pushed").from = t.step + 1;
        }
    }
    let elapsed = started.elapsed().as_secs_f64();
    metrics.flush()?;
    shifts_csv.flush()?;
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

fn describe(events: &[ShiftEvent]) -> String {
    events
        .iter()
        .map(|e| {
            format!(
                "{} {}",
                e.name,
                if e.intensity == 0.0 {
                    "off".to_string()
                } else if e.intensity == 1.0 {
                    "on".to_string()
                } else {
                    format!("at {:.2}", e.intensity)
                }
            )
        })
        .collect::<Vec<_>>()
        .join(", ")
}

fn log_events(
    events: &[ShiftEvent],
    out: &mut CsvWriter,
    phases: &mut Vec<Phase>,
    quiet: bool,
) -> Result<()> {
    if events.is_empty() {
        return Ok(());
    }
    for e in events {
        out.text_row(&e.csv_fields())?;
    }
    let label = describe(events);
    if !quiet {
        println!("step {:>9}: {label}", events[0].step);
    }
    phases.push(Phase {
        from: events[0].step,
        label,
        ..Default::default()
    });
    Ok(())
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

/// The view as text, front at the top: `A` agent, `g` green, `r` red, `.` empty, and the shifted
/// colours `w` white, `c` cyan, `y` yellow, `m` magenta.
fn render_ascii(obs: &[f32], side: usize) -> Vec<String> {
    (0..side)
        .rev()
        .map(|j| {
            (0..side)
                .map(|i| {
                    let k = (i * side + j) * 3;
                    match [obs[k], obs[k + 1], obs[k + 2]].map(|v| v > 0.5) {
                        [false, false, false] => '.',
                        [false, true, false] => 'g',
                        [true, false, false] => 'r',
                        [false, false, true] => 'A',
                        [true, true, true] => 'w',
                        [false, true, true] => 'c',
                        [true, true, false] => 'y',
                        [true, false, true] => 'm',
                    }
                })
                .flat_map(|c| [c, ' '])
                .collect()
        })
        .collect()
}

fn side_by_side(a: &[String], b: &[String]) -> String {
    let mut s = String::new();
    for (l, r) in a.iter().zip(b) {
        let _ = writeln!(s, "  {l}   ->   {r}");
    }
    s
}
