//! `lifelong sweep`: every (experiment, algorithm, seed) of an experiment or of a figure preset
//! as its own `lifelong run` process (and so its own process group of five nodes), `--jobs` at a
//! time, each on its own ROS domain and namespace with its own iceoryx2 prefix. Finished runs are
//! skipped, interrupted ones resume from their last checkpoint; a failed run is reported and the
//! others go on.

use anyhow::{Context, Result, bail};
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use lifelong_config::Overrides;
use lifelong_config::figure::{Figure, figure_preset};
use lifelong_rundir::{CsvTable, CsvWriter, RunStatus, files};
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
    pub config: String,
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

/// One (experiment, algorithm, seed) of the sweep.
#[derive(Debug, Clone)]
struct Job {
    /// The experiment as given to `lifelong run`: a file or a preset name.
    config: String,
    algo: String,
    seed: u64,
    steps: u64,
    dir: PathBuf,
}

impl Job {
    fn label(&self) -> String {
        let experiment = self.dir.file_name().unwrap_or_default().to_string_lossy();
        let experiment = experiment
            .strip_suffix(&format!("-{}-seed{}", self.algo, self.seed))
            .unwrap_or(&experiment)
            .to_string();
        format!("{experiment} {} seed {}", self.algo, self.seed)
    }
}

/// What a sweep runs.
#[derive(Debug)]
struct Plan {
    jobs: Vec<Job>,
    out_dir: PathBuf,
    /// `N experiment(s) x M algorithm(s) x K seed(s)`.
    shape: String,
    /// The figure preset swept, if one was.
    figure: Option<Figure>,
}

/// The jobs of `args`: for an experiment its algorithms and seeds, for a figure preset its
/// experiments, algorithms and seeds (the command line's `--algos`, `--seeds` and `--steps` win).
fn plan(args: &SweepArgs) -> Result<Plan> {
    let figure: Option<Figure> = match figure_preset(&args.config) {
        Some(f) => Some(f.with_context(|| format!("figure preset {}", args.config))?),
        None => None,
    };
    let experiments = match &figure {
        Some(f) => f.experiments.clone(),
        None => vec![args.config.clone()],
    };
    let algos = match (&figure, args.algos.is_empty()) {
        (_, false) => args.algos.clone(),
        (Some(f), true) => f.algorithms.clone(),
        (None, true) => bail!(
            "--algos is missing: expected algorithm presets for experiment {}, e.g. --algos ppo,ppo_icm",
            args.config
        ),
    };
    let seeds = match (&args.seeds, &figure) {
        (Some(s), _) => parse_seeds(s)?,
        (None, Some(f)) => f.seeds.clone(),
        (None, None) => (1..=5).collect(),
    };
    let figure_steps = figure.as_ref().and_then(|f| f.total_steps);
    let factor = args.scale.factor();
    let mut jobs = Vec::new();
    let mut out_dir = args.out.clone();
    for experiment in &experiments {
        for algo in &algos {
            let mut config = crate::experiments::load_experiment(
                experiment,
                &Overrides {
                    algorithm_preset: Some(algo.clone()),
                    fidelity: args.fidelity,
                },
            )
            .with_context(|| format!("{experiment} with --algos {algo}"))?;
            crate::experiments::compress_experiment(&mut config, factor)?;
            if let Some(reason) = lifelong_learner::build::unsupported(&config) {
                bail!("{experiment} with --algos {algo}: {reason}");
            }
            crate::experiments::check_memory(&config)?;
            let out = out_dir.get_or_insert_with(|| match &figure {
                Some(f) if factor > 1 => config.output_dir.join(format!("{}_x{factor}", f.name)),
                Some(f) => config.output_dir.join(&f.name),
                None => config.output_dir.clone(),
            });
            // A figure's own budget is the paper's; it shrinks with the scale like the
            // experiment's.
            let steps = match (args.steps, figure_steps) {
                (Some(s), _) => s,
                (None, Some(s)) => (s / factor).max(1),
                (None, None) => config.total_steps,
            };
            for &seed in &seeds {
                jobs.push(Job {
                    config: experiment.clone(),
                    algo: algo.clone(),
                    seed,
                    steps,
                    dir: out.join(crate::run::run_dir_name(&config, seed)),
                });
            }
        }
    }
    Ok(Plan {
        jobs,
        out_dir: out_dir.unwrap_or_default(),
        shape: format!(
            "{} experiment(s) x {} algorithm(s) x {} seed(s)",
            experiments.len(),
            algos.len(),
            seeds.len()
        ),
        figure,
    })
}

/// How a job ended.
#[derive(Debug, Clone)]
enum Outcome {
    Skipped,
    Finished { seconds: f64, resumed: bool },
    Failed(String),
}

/// Seeds from `1..5` (inclusive) or `1,2,7`.
pub fn parse_seeds(s: &str) -> Result<Vec<u64>> {
    let bad = || {
        anyhow::anyhow!(
            "--seeds {s:?}: expected an inclusive range such as 1..5 or a list such as 1,2,7"
        )
    };
    let seeds: Vec<u64> = if let Some((a, b)) = s.split_once("..") {
        let (a, b): (u64, u64) = (
            a.trim().parse().map_err(|_| bad())?,
            b.trim().parse().map_err(|_| bad())?,
        );
        if a > b {
            return Err(bad());
        }
        (a..=b).collect()
    } else {
        s.split(',')
            .map(|x| x.trim().parse().map_err(|_| bad()))
            .collect::<Result<_>>()?
    };
    if seeds.is_empty() {
        return Err(bad());
    }
    Ok(seeds)
}

/// Whether the run in `dir` finished. A run.json that cannot be read counts as not finished
/// (the run is resumed or made again, which writes it anew), with a warning.
fn finished(dir: &Path) -> bool {
    match RunStatus::of_run(dir) {
        Ok(status) => status == Some(RunStatus::Finished),
        Err(e) => {
            tracing::warn!("{e}: taken as not finished");
            false
        }
    }
}

fn has_checkpoint(dir: &Path) -> bool {
    !lifelong_rundir::checkpoints::checkpoint_steps(dir).is_empty()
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

fn run_job(args: &SweepArgs, job: &Job, slot: usize, logs: &Path, bar: &ProgressBar) -> Outcome {
    let exe = match std::env::current_exe() {
        Ok(e) => e,
        Err(e) => return Outcome::Failed(format!("cannot find this program: {e}")),
    };
    let log_path = logs.join(files::log(
        &job.dir.file_name().unwrap_or_default().to_string_lossy(),
    ));
    let attempt = |resume: bool| -> Result<bool> {
        let log = std::fs::File::create(&log_path)
            .with_context(|| format!("cannot create {}", log_path.display()))?;
        let mut c = Command::new(&exe);
        // A sweep killed (even with kill -9) stops its runs: they end interrupted, and the next
        // sweep resumes them instead of finding them running orphaned.
        crate::supervise::stop_with_this_process(&mut c);
        c.arg("run");
        if resume {
            c.arg("--resume").arg(&job.dir);
        } else {
            c.arg(&job.config)
                .args([
                    "--algo",
                    &job.algo,
                    "--seed",
                    &job.seed.to_string(),
                    "--force",
                ])
                .arg("--out")
                .arg(job.dir.parent().unwrap_or(Path::new(".")));
            c.args(["--steps", &job.steps.to_string()]);
            if let Some(f) = args.fidelity {
                c.args(["--fidelity", &f.flag_value()]);
            }
            if args.in_process {
                c.arg("--in-process");
            }
            c.args(["--compress", &args.scale.factor().to_string()]);
            // Each run its own namespace; each job slot its own DDS domain.
            let name = job.dir.file_name().unwrap_or_default().to_string_lossy();
            let ns: String = name
                .chars()
                .map(|ch| if ch.is_ascii_alphanumeric() { ch } else { '_' })
                .collect();
            c.args(["--ns", &format!("/sweep/{ns}")]);
            c.args(["--domain", &(args.domain_base as usize + slot).to_string()]);
        }
        if args.no_ros {
            c.arg("--no-ros");
        }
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
    if has_checkpoint(&job.dir) && !finished(&job.dir) {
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
    let Plan {
        jobs,
        out_dir,
        shape,
        figure,
    } = plan(args)?;
    println!(
        "sweep {}: {} run(s) ({shape}), {} at a time, into {}",
        args.config,
        jobs.len(),
        args.jobs,
        out_dir.display()
    );
    if args.dry_run {
        let mut total = 0;
        for job in &jobs {
            println!(
                "  {}: {} steps -> {}",
                job.label(),
                job.steps,
                job.dir.display()
            );
            total += job.steps;
        }
        println!("{total} environment steps in all; nothing started (--dry-run)");
        return Ok(true);
    }
    let logs = out_dir.join(files::SWEEP_LOGS);
    std::fs::create_dir_all(&logs).with_context(|| format!("cannot create {}", logs.display()))?;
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
            let (queue, results, multi, overall, logs) =
                (queue.clone(), results.clone(), &multi, &overall, &logs);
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
                    let outcome = if finished(&job.dir) {
                        Outcome::Skipped
                    } else {
                        bar.set_length(job.steps);
                        bar.set_position(0);
                        run_job(args, &job, slot, logs, &bar)
                    };
                    let line = match &outcome {
                        Outcome::Skipped => format!("{}: finished before, skipped", job.label()),
                        Outcome::Finished { seconds, resumed } => format!(
                            "{}: finished in {seconds:.0} s{}",
                            job.label(),
                            if *resumed { " (resumed)" } else { "" }
                        ),
                        Outcome::Failed(e) => format!("{}: FAILED: {e}", job.label()),
                    };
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
    let results = results.lock().expect("not poisoned").clone();
    let path = out_dir.join(files::SWEEP_CSV);
    let mut csv = CsvWriter::create(
        &path,
        &[
            "experiment",
            "algorithm",
            "seed",
            "status",
            "seconds",
            "run_dir",
        ],
    )?;
    let mut failed = 0;
    for (job, r) in jobs.iter().zip(&results) {
        let (state, seconds) = match r {
            Some(Outcome::Skipped) => ("skipped".to_string(), String::new()),
            Some(Outcome::Finished { seconds, resumed }) => (
                if *resumed { "resumed" } else { "finished" }.to_string(),
                format!("{seconds:.1}"),
            ),
            Some(Outcome::Failed(_)) => {
                failed += 1;
                ("failed".to_string(), String::new())
            }
            None => {
                failed += 1;
                ("not run (stopped)".to_string(), String::new())
            }
        };
        csv.row(&[
            &job.config,
            &job.algo,
            &job.seed,
            &state,
            &seconds,
            &job.dir.display(),
        ])?;
    }
    csv.flush()?;
    // What `lifelong report` puts at the top: which figure this is and what it cost, summed
    // over every invocation (a re-run adds the time it spent finishing the missing runs).
    let json_path = out_dir.join(files::SWEEP_JSON);
    let before: f64 = std::fs::read_to_string(&json_path)
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .and_then(|v| v["wall_seconds"].as_f64())
        .unwrap_or(0.0);
    let summary = serde_json::json!({
        "config": args.config,
        "figure": figure.as_ref().map(|f| serde_json::json!({
            "name": f.name, "paper": f.paper, "description": f.description,
        })),
        "scale": format!("{:?}", args.scale).to_lowercase(),
        "runs": jobs.len(),
        "failed": failed,
        "jobs": args.jobs,
        "wall_seconds": before + sweep_started.elapsed().as_secs_f64(),
        "host_cpus": std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1),
    });
    lifelong_rundir::write_atomic(&json_path, format!("{summary:#}\n").as_bytes())?;
    println!(
        "{} run(s), {failed} failed; status per run: {}",
        jobs.len(),
        path.display()
    );
    if failed == 0 {
        println!("next: lifelong report {}", out_dir.display());
    }
    Ok(failed == 0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(clap::Parser)]
    struct Cli {
        #[command(flatten)]
        sweep: SweepArgs,
    }

    fn args(line: &[&str]) -> SweepArgs {
        Cli::try_parse_from(std::iter::once("sweep").chain(line.iter().copied()))
            .unwrap()
            .sweep
    }

    #[test]
    fn every_figure_preset_plans_every_run_at_both_scales() {
        for (name, _) in lifelong_config::presets::FIGURES {
            let figure = figure_preset(name).unwrap().unwrap();
            for scale in ["paper", "quick"] {
                let p = plan(&args(&[name, "--scale", scale]))
                    .unwrap_or_else(|e| panic!("{name} {scale}: {e:#}"));
                assert_eq!(p.jobs.len(), figure.runs(), "{name}");
                let suffix = if scale == "quick" { "_x10" } else { "" };
                assert_eq!(p.out_dir, Path::new("runs").join(format!("{name}{suffix}")));
                for job in &p.jobs {
                    assert!(job.dir.starts_with(&p.out_dir));
                    assert!(job.steps > 0);
                }
            }
        }
    }

    #[test]
    fn a_figure_plan_follows_its_preset_and_the_command_line_wins() {
        // fig_reward_cap runs 5e6 steps (4e6 after the swap at 1e6), a tenth at the quick scale.
        let p = plan(&args(&["fig_reward_cap"])).unwrap();
        assert_eq!(p.jobs.len(), 2 * 5);
        assert!(p.jobs.iter().all(|j| j.steps == 5_000_000));
        let p = plan(&args(&["fig_reward_cap", "--scale", "quick"])).unwrap();
        assert!(p.jobs.iter().all(|j| j.steps == 500_000));
        let p = plan(&args(&[
            "fig_stacking_observation",
            "--seeds",
            "2",
            "--algos",
            "random",
        ]))
        .unwrap();
        let labels: Vec<String> = p.jobs.iter().map(Job::label).collect();
        assert_eq!(
            labels,
            [
                "jbw_stationary random seed 2",
                "jbw_gw_swap random seed 2",
                "jbw_gw_swap_rotation random seed 2"
            ]
        );
        assert_eq!(
            plan(&args(&["fig_stacking_observation"]))
                .unwrap()
                .jobs
                .len(),
            3 * 8
        );
        let e = plan(&args(&["jbw_rotation"])).unwrap_err().to_string();
        assert!(e.contains("--algos is missing"), "{e}");
    }

    #[test]
    fn seeds_as_ranges_and_lists() {
        assert_eq!(parse_seeds("1..5").unwrap(), vec![1, 2, 3, 4, 5]);
        assert_eq!(parse_seeds("3,1,7").unwrap(), vec![3, 1, 7]);
        for bad in ["5..1", "a..3", "", "1,,2"] {
            assert!(
                parse_seeds(bad)
                    .unwrap_err()
                    .to_string()
                    .contains("--seeds"),
                "{bad}"
            );
        }
    }
}
