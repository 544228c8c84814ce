//! `lifelong sweep`: every (experiment, algorithm, seed) of an experiment or of a figure preset
//! as its own `lifelong run` process (and so its own process group of five nodes), `--jobs` at a
//! time, each on its own ROS domain and namespace with its own iceoryx2 prefix. Finished runs are
//! skipped, interrupted ones resume from their last checkpoint; a failed run is reported and the
//! others go on. With `--store` every run lives in one store of runs named by what makes its
//! bytes, so figures that share runs (`--all-figures`) make each once and link to it.

use anyhow::{Context, Result, bail};
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use lifelong_config::Overrides;
use lifelong_rundir::{CsvTable, files};
use lifelong_sweep::pace::{self, Pace};
use lifelong_sweep::{Combined, Job, Launch, Next, Outcome, Request, Seeds, Store};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// `lifelong sweep` arguments.
#[derive(Debug, clap::Args)]
pub struct SweepArgs {
    /// Experiment config file, the name of an experiment preset, or the name of a figure preset
    /// (`fig_...`, see `lifelong presets`): a figure runs each of its experiments with its
    /// algorithms and seeds.
    #[arg(
        required_unless_present = "all_figures",
        conflicts_with = "all_figures"
    )]
    pub config: Option<String>,
    /// Every figure preset of the paper, their shared runs made once (needs --store).
    #[arg(long, requires = "store")]
    pub all_figures: bool,
    /// One store of runs: each run in a directory named by the build, scale, fidelity, steps,
    /// experiment, algorithm and seed, made once whichever sweep asks for it; each sweep's
    /// folder (`STORE/<figure>_x10`, ...) links to its runs and is what `lifelong report` reads.
    #[arg(long)]
    pub store: Option<PathBuf>,
    /// Seeds: an inclusive range `1..5` or a list `1,2,7` (default: the figure's, else 1..5).
    #[arg(long)]
    pub seeds: Option<String>,
    /// Algorithm presets, comma-separated (e.g. `ppo,ppo_icm,dqn`); required for an experiment,
    /// replaces a figure's.
    #[arg(long, value_delimiter = ',')]
    pub algos: Vec<String>,
    /// Every run with this fidelity (as `lifelong run --fidelity`): `reference`, `corrected`, or
    /// quirk names separated by commas.
    #[arg(long, value_parser = lifelong_config::Fidelity::parse_flag)]
    pub fidelity: Option<lifelong_config::Fidelity>,
    /// Runs at a time.
    #[arg(long, default_value_t = 1)]
    pub jobs: usize,
    /// Environment steps per run (default: the figure's, else each config's total_steps).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    pub steps: Option<u64>,
    /// Directory for the run directories (default: the config's output_dir, and for a figure
    /// `<output_dir>/<figure>` with `_x10` at the quick scale).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Runs without ROS 2 (files only).
    #[arg(long)]
    pub no_ros: bool,
    /// Each run's nodes as threads of its process.
    #[arg(long)]
    pub in_process: bool,
    /// ROS domain of the first job slot; slot k uses this plus k.
    #[arg(long, default_value_t = 40)]
    pub domain_base: u16,
    /// `paper`: the experiment as configured; `quick`: ten times faster (every shift period and
    /// step and the budget divided by 10, as `lifelong run --compress 10`), to see an effect in
    /// minutes.
    #[arg(long, value_enum, default_value_t = Scale::Paper)]
    pub scale: Scale,
    /// Prints the runs and their steps, and starts nothing.
    #[arg(long)]
    pub dry_run: bool,
    /// Where the runs are made (here, or on a Slurm cluster) and what the cluster is asked for.
    #[command(flatten)]
    pub cluster: crate::slurm::ClusterArgs,
}

/// How long a sweep's experiment runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Scale {
    /// As configured.
    Paper,
    /// Ten times faster.
    Quick,
}

impl Scale {
    /// The compression factor.
    pub fn factor(self) -> u64 {
        match self {
            Scale::Paper => 1,
            Scale::Quick => 10,
        }
    }
}

/// Set by Ctrl-C or SIGTERM: running runs are asked to stop (SIGINT to their launchers, which
/// stop their nodes and mark the run interrupted) and no new run starts.
static STOP: AtomicBool = AtomicBool::new(false);

/// The build making this sweep's runs, as a store names it.
fn build() -> String {
    let commit = crate::provenance::COMMIT;
    let short = &commit[..commit.len().min(12)];
    match crate::provenance::DIRTY {
        "false" => short.to_string(),
        _ => format!("{short}-dirty"),
    }
}

/// The sweeps' plans (`lifelong_sweep::Combined`: one per config, each run once), each
/// experiment loaded with its algorithm preset, compressed by the scale, and checked against
/// this machine's memory.
fn plan(args: &SweepArgs, configs: &[String]) -> Result<Combined> {
    let request = Request {
        config: String::new(),
        algos: args.algos.clone(),
        seeds: args.seeds.as_deref().map(Seeds::parse).transpose()?,
        fidelity: args.fidelity,
        steps: args.steps,
        out: args.out.clone(),
        factor: args.scale.factor(),
        store: args.store.as_ref().map(|root| Store {
            root: root.clone(),
            build: build(),
        }),
    };
    let prepare = |experiment: &str, algo: &str| -> Result<_, String> {
        let overrides = Overrides {
            algorithm_preset: Some(algo.to_string()),
            fidelity: args.fidelity,
        };
        let mut config = crate::experiments::load_experiment(experiment, &overrides)
            .map_err(|e| format!("{e:#}"))?;
        crate::experiments::compress_experiment(&mut config, request.factor)
            .map_err(|e| format!("{e:#}"))?;
        crate::experiments::check_memory(&config).map_err(|e| format!("{e:#}"))?;
        Ok(config)
    };
    Ok(Combined::plan(configs, &request, prepare)?)
}

/// The last `n` lines of a file, for a failure message.
fn tail(path: &Path, n: usize) -> String {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let lines: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
    lines[lines.len().saturating_sub(n)..].join(" | ")
}

/// The step of the last row of a run's metrics.csv.
fn progress(dir: &Path) -> u64 {
    let last = |table: CsvTable| -> Option<u64> {
        let [step] = table.columns(["step"]).ok()?;
        table.number(table.len().checked_sub(1)?, step).ok()
    };
    CsvTable::read(&dir.join(files::METRICS))
        .ok()
        .and_then(last)
        .unwrap_or(0)
}

/// Runs `job` in job slot `slot`: resumed first when `next` says so (and started afresh if that
/// fails), else started.
fn run_job(args: &SweepArgs, job: &Job, next: Next, slot: usize, bar: &ProgressBar) -> Outcome {
    let exe = match std::env::current_exe() {
        Ok(e) => e,
        Err(e) => return Outcome::Failed(format!("cannot find this program: {e}")),
    };
    // Beside the run: in the sweep's folder, or in the store's folder of its kind.
    let logs = job
        .dir
        .parent()
        .unwrap_or(Path::new("."))
        .join(files::SWEEP_LOGS);
    if let Err(e) = std::fs::create_dir_all(&logs) {
        return Outcome::Failed(format!("cannot create {}: {e}", logs.display()));
    }
    let log_path = logs.join(files::log(
        &job.dir.file_name().unwrap_or_default().to_string_lossy(),
    ));
    let attempt = |resume: bool| -> Result<bool> {
        let log = std::fs::File::create(&log_path)
            .with_context(|| format!("cannot create {}", log_path.display()))?;
        let mut c = Command::new(&exe);
        // A sweep killed (even with kill -9) stops its runs: they end interrupted, and the next
        // sweep resumes them instead of finding them running orphaned.
        lifelong_launch::stop_with_this_process(&mut c);
        // Each run its own namespace; each job slot its own DDS domain.
        let launch = Launch {
            fidelity: args.fidelity,
            in_process: args.in_process,
            no_ros: args.no_ros,
            factor: args.scale.factor(),
            domain: Some(u32::from(args.domain_base) + slot as u32),
        };
        c.args(match resume {
            true => job.resume_args(&launch),
            false => job.start_args(&launch),
        });
        {
            use std::os::unix::process::CommandExt;
            // Its own process group: a terminal's Ctrl-C reaches the sweep, which stops the
            // runs it started (their launchers stop their nodes).
            c.process_group(0);
        }
        let mut child = c
            .stdin(Stdio::null())
            .stdout(log.try_clone()?)
            .stderr(log)
            .spawn()
            .context("cannot start lifelong run")?;
        let mut asked = false;
        loop {
            if let Some(s) = child.try_wait()? {
                return Ok(s.success());
            }
            if STOP.load(Ordering::Relaxed) && !asked {
                // SAFETY: kill(2) on our own child, which has not been reaped yet.
                unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
                asked = true;
            }
            bar.set_position(progress(&job.dir).min(job.steps));
            std::thread::sleep(Duration::from_millis(200));
        }
    };
    let started = Instant::now();
    bar.set_message(job.label());
    let mut resumed = false;
    if next == Next::Resume {
        resumed = true;
        match attempt(true) {
            Ok(true) => {
                return Outcome::Finished {
                    seconds: started.elapsed().as_secs_f64(),
                    resumed,
                };
            }
            Ok(false) | Err(_) => resumed = false,
        }
    }
    match attempt(false) {
        Ok(true) => Outcome::Finished {
            seconds: started.elapsed().as_secs_f64(),
            resumed,
        },
        Ok(false) => Outcome::Failed(format!("{} ({})", tail(&log_path, 2), log_path.display())),
        Err(e) => Outcome::Failed(format!("{e:#}")),
    }
}

/// Runs the sweep. Returns whether every run finished.
pub fn sweep(args: &SweepArgs) -> Result<bool> {
    if args.jobs == 0 {
        bail!("--jobs 0: expected at least 1");
    }
    let sweep_started = Instant::now();
    let configs: Vec<String> = match &args.config {
        Some(c) => vec![c.clone()],
        None => lifelong_config::presets::FIGURES
            .iter()
            .map(|(name, _)| name.to_string())
            .collect(),
    };
    let combined = plan(args, &configs)?;
    let jobs = &combined.jobs;
    let name = args.config.as_deref().unwrap_or("--all-figures");
    let into = match (&args.store, combined.plans.first()) {
        (Some(store), _) => store.display().to_string(),
        (None, Some(p)) => p.out_dir.display().to_string(),
        (None, None) => ".".into(),
    };
    let shape = match combined.plans.as_slice() {
        [one] => one.shape.clone(),
        many => format!("{} sweeps, shared runs once", many.len()),
    };
    println!(
        "sweep {name}: {} run(s) ({shape}), {} at a time, into {into}",
        jobs.len(),
        args.jobs,
    );
    if args.dry_run {
        dry_run(&combined);
        return Ok(true);
    }
    match (args.cluster.on, args.cluster.status) {
        (crate::slurm::Executor::Slurm, false) => return crate::slurm::submit(args, &combined),
        (crate::slurm::Executor::Slurm, true) => return crate::slurm::status(args, &combined),
        (crate::slurm::Executor::Local, true) => {
            bail!("--status reads a cluster's queue: expected --on slurm with it")
        }
        (crate::slurm::Executor::Local, false) => {}
    }
    let results = execute(args, jobs);
    let outcome_of: std::collections::HashMap<&Path, &Option<Outcome>> =
        jobs.iter().map(|j| j.dir.as_path()).zip(&results).collect();
    let mut failed_any = 0;
    for (config, plan) in configs.iter().zip(&combined.plans) {
        if args.store.is_some() {
            Store::link(&plan.out_dir, &plan.jobs).with_context(|| {
                format!(
                    "cannot link the runs of {config} into {}",
                    plan.out_dir.display()
                )
            })?;
        }
        let outcomes: Vec<Option<Outcome>> = plan
            .jobs
            .iter()
            .map(|j| outcome_of.get(j.dir.as_path()).and_then(|o| (*o).clone()))
            .collect();
        std::fs::create_dir_all(&plan.out_dir)
            .with_context(|| format!("cannot create {}", plan.out_dir.display()))?;
        let failed = lifelong_sweep::write_status(&plan.out_dir, &plan.jobs, &outcomes)?;
        failed_any += failed;
        write_summary(args, config, plan, failed, sweep_started)?;
        println!(
            "{config}: {} run(s), {failed} failed; status per run: {}",
            plan.jobs.len(),
            plan.out_dir.join(files::SWEEP_CSV).display()
        );
        if failed == 0 {
            println!("next: lifelong report {}", plan.out_dir.display());
        }
    }
    Ok(failed_any == 0)
}

/// What `--dry-run` prints: every run of a single sweep, or per sweep of several its runs and
/// how many an earlier one shares; and how many runs and steps are still to make.
fn dry_run(combined: &Combined) {
    let jobs = &combined.jobs;
    if let [one] = combined.plans.as_slice() {
        for job in &one.jobs {
            println!(
                "  {}: {} steps -> {}",
                job.label(),
                job.steps,
                job.dir.display()
            );
        }
    } else {
        for (plan, (runs, shared)) in combined.plans.iter().zip(combined.shared()) {
            let name = plan.figure.as_ref().map_or("sweep", |f| f.name.as_str());
            println!(
                "  {name}: {runs} run(s), {shared} of them shared with a sweep above -> {}",
                plan.out_dir.display()
            );
        }
    }
    let fresh: Vec<&Job> = jobs
        .iter()
        .filter(|j| lifelong_sweep::next(&j.dir) != Next::Skip)
        .collect();
    let total: u64 = jobs.iter().map(|j| j.steps).sum();
    let new_steps: u64 = fresh.iter().map(|j| j.steps).sum();
    println!(
        "{} distinct run(s), {total} environment steps in all; {} run(s) ({new_steps} steps) not finished yet; nothing started (--dry-run)",
        jobs.len(),
        fresh.len()
    );
    if fresh.is_empty() {
        return;
    }
    let estimate = Pace::measured(jobs).estimate(fresh.iter().copied());
    if estimate.timed > 0 {
        println!(
            "time: about {} for {} of them, one at a time, at the pace of {} finished run(s) beside them",
            pace::duration(estimate.seconds),
            estimate.timed,
            estimate.from_runs
        );
    }
    if estimate.untimed > 0 {
        let kinds: Vec<&str> = estimate.untimed_kinds.iter().map(String::as_str).collect();
        let named = match kinds.len() {
            n if n > 5 => format!("{} and {} more kinds", kinds[..4].join(", "), n - 4),
            _ => kinds.join(", "),
        };
        println!(
            "time: {} run(s) untimed, no finished run of {named} beside them",
            estimate.untimed
        );
    }
}

/// Runs `jobs` (`--jobs` at a time) and returns each one's outcome (`None`: not run, the sweep
/// was stopped).
fn execute(args: &SweepArgs, jobs: &[Job]) -> Vec<Option<Outcome>> {
    let multi = MultiProgress::new();
    let overall = multi.add(ProgressBar::new(jobs.len() as u64));
    overall.set_style(
        ProgressStyle::with_template("{bar:32} {pos}/{len} runs  {elapsed}  {msg}")
            .expect("a valid template")
            .progress_chars("=> "),
    );
    let _ = ctrlc::set_handler(|| STOP.store(true, Ordering::Relaxed));
    // Popped from the back: reversed, the runs start in order.
    let queue = Arc::new(Mutex::new(
        jobs.iter().cloned().enumerate().rev().collect::<Vec<_>>(),
    ));
    let results: Arc<Mutex<Vec<Option<Outcome>>>> = Arc::new(Mutex::new(vec![None; jobs.len()]));
    std::thread::scope(|scope| {
        for slot in 0..args.jobs.min(jobs.len()) {
            let (queue, results, multi, overall) =
                (queue.clone(), results.clone(), &multi, &overall);
            scope.spawn(move || {
                let bar = multi.add(ProgressBar::new(0));
                bar.set_style(
                    ProgressStyle::with_template("  slot {prefix}: {bar:24} {pos}/{len} {msg}")
                        .expect("a valid template")
                        .progress_chars("=> "),
                );
                bar.set_prefix(slot.to_string());
                loop {
                    if STOP.load(Ordering::Relaxed) {
                        break;
                    }
                    let Some((i, job)) = queue.lock().expect("not poisoned").pop() else {
                        break;
                    };
                    let outcome = match lifelong_sweep::next(&job.dir) {
                        Next::Skip => Outcome::Skipped,
                        next => {
                            bar.set_length(job.steps);
                            bar.set_position(0);
                            run_job(args, &job, next, slot, &bar)
                        }
                    };
                    let line = outcome.line(&job);
                    if overall.is_hidden() {
                        println!("{line}");
                    } else {
                        overall.println(line);
                    }
                    overall.inc(1);
                    results.lock().expect("not poisoned")[i] = Some(outcome);
                }
                bar.finish_and_clear();
            });
        }
    });
    overall.finish_and_clear();
    results.lock().expect("not poisoned").clone()
}

/// What `lifelong report` puts at the top of a sweep's report: which figure it is and what it
/// cost, summed over every invocation (a re-run adds the time it spent finishing the missing
/// runs; a sweep of several figures adds its whole time to each).
fn write_summary(
    args: &SweepArgs,
    config: &str,
    plan: &lifelong_sweep::Plan,
    failed: usize,
    started: Instant,
) -> Result<()> {
    let json_path = plan.out_dir.join(files::SWEEP_JSON);
    let before: f64 = std::fs::read_to_string(&json_path)
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .and_then(|v| v["wall_seconds"].as_f64())
        .unwrap_or(0.0);
    let summary = serde_json::json!({
        "config": config,
        "figure": plan.figure.as_ref().map(|f| serde_json::json!({
            "name": f.name, "paper": f.paper, "description": f.description,
        })),
        "scale": format!("{:?}", args.scale).to_lowercase(),
        "runs": plan.jobs.len(),
        "failed": failed,
        "jobs": args.jobs,
        "store": args.store.as_ref().map(|s| s.display().to_string()),
        "wall_seconds": before + started.elapsed().as_secs_f64(),
        "host_cpus": std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1),
    });
    lifelong_rundir::write_atomic(&json_path, format!("{summary:#}\n").as_bytes())?;
    Ok(())
}
