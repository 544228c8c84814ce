//! The plan of a sweep: every (experiment, algorithm, seed) of an experiment or of a figure
//! preset, the directory each run goes to, the `lifelong run` arguments that start or resume it,
//! and what a sweep does with it given that directory (skip it, resume it, start it). Whatever
//! executes the plan (local processes, `--jobs` at a time; a cluster's job array) takes it from
//! here, so every executor runs the same runs into the same directories.
//!
//! Loading an experiment with an algorithm preset, and the checks that need more than the
//! config (what the learner supports, this machine's memory), are the caller's: [`plan`] takes
//! them as a function, so this crate runs nothing and depends on no algorithm.
//!
//! ```
//! use lifelong_sweep::{Seeds, Launch, Job};
//! assert_eq!(Seeds::parse("2..4").unwrap().0, [2, 3, 4]);
//! let job = Job {
//!     config: "jbw_rotation".into(),
//!     algo: "ppo".into(),
//!     seed: 3,
//!     steps: 2_000_000,
//!     kind: "jellybean ppo".into(),
//!     dir: "runs/jbw_rotation-ppo-seed3".into(),
//! };
//! assert_eq!(job.label(), "jbw_rotation ppo seed 3");
//! assert_eq!(job.namespace(), "/sweep/jbw_rotation_ppo_seed3");
//! let args = job.start_args(&Launch { domain: Some(41), ..Launch::default() });
//! assert!(args.windows(2).any(|w| w == ["--domain", "41"]));
//! ```
#![warn(missing_docs)]

pub mod pace;
pub mod slurm;

use lifelong_config::figure::{Figure, figure_preset};
use lifelong_config::{ExperimentConfig, Fidelity};
use lifelong_rundir::RunStatus;
use std::path::{Path, PathBuf};

/// A plan that cannot be made.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SweepError {
    /// `--seeds` is neither a range nor a list.
    #[error("--seeds {0:?}: expected an inclusive range such as 1..5 or a list such as 1,2,7")]
    Seeds(String),
    /// An experiment was given without algorithms.
    #[error(
        "--algos is missing: expected algorithm presets for experiment {0}, e.g. --algos ppo,ppo_icm"
    )]
    NoAlgorithms(String),
    /// The figure preset does not load.
    #[error("figure preset {name}: {reason}")]
    Figure {
        /// The preset.
        name: String,
        /// Why.
        reason: String,
    },
    /// An experiment with an algorithm cannot run.
    #[error("{experiment} with --algos {algo}: {reason}")]
    Run {
        /// The experiment as given.
        experiment: String,
        /// The algorithm preset.
        algo: String,
        /// Why.
        reason: String,
    },
}

/// Seeds from an inclusive range `1..5` or a list `1,2,7`, in the order given.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Seeds(pub Vec<u64>);

impl Seeds {
    /// Parses the `--seeds` text.
    pub fn parse(text: &str) -> Result<Seeds, SweepError> {
        let bad = || SweepError::Seeds(text.to_string());
        let number = |s: &str| s.trim().parse::<u64>().map_err(|_| bad());
        let seeds: Vec<u64> = match text.split_once("..") {
            Some((a, b)) => {
                let (a, b) = (number(a)?, number(b)?);
                if a > b {
                    return Err(bad());
                }
                (a..=b).collect()
            }
            None => text.split(',').map(number).collect::<Result<_, _>>()?,
        };
        if seeds.is_empty() {
            return Err(bad());
        }
        Ok(Seeds(seeds))
    }
}

/// What a sweep is asked to run.
#[derive(Debug, Clone, Default)]
pub struct Request {
    /// An experiment (a file or a preset name) or a figure preset's name.
    pub config: String,
    /// Algorithm presets; for a figure, empty means the figure's.
    pub algos: Vec<String>,
    /// Seeds; `None` means the figure's, else 1 to 5.
    pub seeds: Option<Seeds>,
    /// Every run with this fidelity.
    pub fidelity: Option<Fidelity>,
    /// Steps per run; `None` means the figure's budget (divided by `factor`), else each
    /// config's own.
    pub steps: Option<u64>,
    /// Where the run directories go; `None` means the first config's `output_dir`, and for a
    /// figure `<output_dir>/<figure>` (`_x<factor>` behind it when compressed).
    pub out: Option<PathBuf>,
    /// Every schedule and budget divided by this (`--compress`; 1 runs as configured).
    pub factor: u64,
    /// One store of runs for every sweep: the runs go where [`Store::run_dir`] says, and the
    /// sweep's folder ([`Store::view`]) links to them.
    pub store: Option<Store>,
}

/// One store of runs shared by every figure: a run's directory is named by what makes its
/// bytes (the build, the scale, the fidelity asked for, the steps, then the experiment,
/// algorithm and seed of its usual name), so a run two figures share is made once. Each sweep
/// gets a folder of links to its runs, which `lifelong report` reads as it reads any folder.
/// The machine's matrix kernel, which also makes bytes, is recorded in each run.json rather
/// than in the name (runs of one store are made on one machine).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Store {
    /// The store's folder.
    pub root: PathBuf,
    /// The build making the runs: its commit, `-dirty` behind it for uncommitted changes.
    pub build: String,
}

impl Store {
    /// Where the run named `name` (an experiment config's [`ExperimentConfig::run_dir_name`])
    /// lives, made by this build at `factor` with `fidelity` (`None`: each config's own) over
    /// `steps` steps: `<root>/runs/<build>/x<factor>/<fidelity>/<steps>_steps/<name>`.
    pub fn run_dir(
        &self,
        factor: u64,
        fidelity: Option<&Fidelity>,
        steps: u64,
        name: &str,
    ) -> PathBuf {
        let fidelity = match fidelity {
            None => "as_configured".to_string(),
            Some(f) => f
                .flag_value()
                .chars()
                .map(|c| {
                    if c.is_ascii_alphanumeric() || c == '_' {
                        c
                    } else {
                        '+'
                    }
                })
                .collect(),
        };
        self.root
            .join("runs")
            .join(&self.build)
            .join(format!("x{}", factor.max(1)))
            .join(fidelity)
            .join(format!("{steps}_steps"))
            .join(name)
    }

    /// The folder of a sweep of `name` (a figure or an experiment) at `factor`:
    /// `<root>/<name>` (`_x<factor>` behind it when compressed), as the folder a sweep
    /// without a store gets under its output directory.
    pub fn view(&self, name: &str, factor: u64) -> PathBuf {
        match factor {
            0 | 1 => self.root.join(name),
            f => self.root.join(format!("{name}_x{f}")),
        }
    }

    /// Links each job's run into `view` under its usual name (an existing link to the same run
    /// is kept; a link to another one is replaced).
    pub fn link(view: &Path, jobs: &[Job]) -> std::io::Result<()> {
        std::fs::create_dir_all(view)?;
        for job in jobs {
            let Some(name) = job.dir.file_name() else {
                continue;
            };
            let link = view.join(name);
            let target = std::path::absolute(&job.dir)?;
            match std::fs::read_link(&link) {
                Ok(existing) if existing == target => continue,
                Ok(_) => std::fs::remove_file(&link)?,
                Err(_) if link.exists() => {
                    return Err(std::io::Error::new(
                        std::io::ErrorKind::AlreadyExists,
                        format!("{} exists and is not a link into the store", link.display()),
                    ));
                }
                Err(_) => {}
            }
            std::os::unix::fs::symlink(&target, &link)?;
        }
        Ok(())
    }
}

/// One run of a sweep.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Job {
    /// The experiment as given to `lifelong run`: a file or a preset name.
    pub config: String,
    /// The algorithm preset.
    pub algo: String,
    /// The seed.
    pub seed: u64,
    /// Environment steps.
    pub steps: u64,
    /// What sets its pace: its world and algorithm label ([`pace::kind_of`]).
    pub kind: String,
    /// Its run directory.
    pub dir: PathBuf,
}

/// How the runs of a sweep are launched, beyond what each job says.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Launch {
    /// `--fidelity` of every run.
    pub fidelity: Option<Fidelity>,
    /// The runs' nodes as threads of one process.
    pub in_process: bool,
    /// ROS off.
    pub no_ros: bool,
    /// The schedules' and budget's compression (`--compress`; 1 for none).
    pub factor: u64,
    /// The ROS domain of the run (each job slot, or each task, its own); `None`: the config's.
    pub domain: Option<u32>,
}

impl Job {
    /// `<experiment> <algorithm> seed <seed>`, for people.
    pub fn label(&self) -> String {
        let name = self.dir.file_name().unwrap_or_default().to_string_lossy();
        let experiment = name
            .strip_suffix(&format!("-{}-seed{}", self.algo, self.seed))
            .unwrap_or(&name)
            .to_string();
        format!("{experiment} {} seed {}", self.algo, self.seed)
    }

    /// The run's ROS namespace: `/sweep/<run directory name>` with every character a ROS name
    /// cannot hold as `_`, so that no two runs of a sweep share one.
    pub fn namespace(&self) -> String {
        let name = self.dir.file_name().unwrap_or_default().to_string_lossy();
        let ns: String = name
            .chars()
            .map(|ch| if ch.is_ascii_alphanumeric() { ch } else { '_' })
            .collect();
        format!("/sweep/{ns}")
    }

    /// The arguments of `lifelong` that start the run afresh (`--force`: a directory left
    /// without a checkpoint is started again).
    pub fn start_args(&self, launch: &Launch) -> Vec<String> {
        let out = self.dir.parent().unwrap_or(Path::new("."));
        let mut a: Vec<String> = ["run", &self.config, "--algo", &self.algo]
            .map(String::from)
            .to_vec();
        a.extend(["--seed".into(), self.seed.to_string(), "--force".into()]);
        a.extend(["--out".into(), out.display().to_string()]);
        a.extend(["--steps".into(), self.steps.to_string()]);
        if let Some(f) = launch.fidelity {
            a.extend(["--fidelity".into(), f.flag_value()]);
        }
        if launch.in_process {
            a.push("--in-process".into());
        }
        a.extend(["--compress".into(), launch.factor.max(1).to_string()]);
        a.extend(["--ns".into(), self.namespace()]);
        if let Some(d) = launch.domain {
            a.extend(["--domain".into(), d.to_string()]);
        }
        if launch.no_ros {
            a.push("--no-ros".into());
        }
        a
    }

    /// The arguments of `lifelong` that resume the run from its directory (which records how
    /// it was launched).
    pub fn resume_args(&self, launch: &Launch) -> Vec<String> {
        let mut a = vec![
            "run".into(),
            "--resume".into(),
            self.dir.display().to_string(),
        ];
        if launch.no_ros {
            a.push("--no-ros".into());
        }
        a
    }
}

/// What a sweep does with a job, by what its directory holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Next {
    /// It finished before: nothing to do.
    Skip,
    /// It has a checkpoint and did not finish: resume it (and start it afresh if that fails).
    Resume,
    /// Start it.
    Start,
}

/// What to do with the run in `dir`. A `run.json` that cannot be read counts as not finished
/// (the run is resumed or made again, which writes it anew), with a warning.
pub fn next(dir: &Path) -> Next {
    let finished = match RunStatus::of_run(dir) {
        Ok(status) => status == Some(RunStatus::Finished),
        Err(e) => {
            tracing::warn!("{e}: taken as not finished");
            false
        }
    };
    match (
        finished,
        lifelong_rundir::checkpoints::checkpoint_steps(dir).is_empty(),
    ) {
        (true, _) => Next::Skip,
        (false, false) => Next::Resume,
        (false, true) => Next::Start,
    }
}

/// What a sweep runs.
#[derive(Debug)]
pub struct Plan {
    /// Its runs, in order.
    pub jobs: Vec<Job>,
    /// Where their directories are.
    pub out_dir: PathBuf,
    /// `N experiment(s) x M algorithm(s) x K seed(s)`.
    pub shape: String,
    /// The figure preset swept, if one was.
    pub figure: Option<Figure>,
}

/// The jobs of `request`: for an experiment its algorithms and seeds, for a figure preset its
/// experiments, algorithms and seeds (the request's algorithms, seeds and steps win).
/// `prepare(experiment, algo)` loads an experiment with an algorithm preset, compressed by the
/// request's factor, and checks that it can run; its error refuses the plan.
pub fn plan(
    request: &Request,
    mut prepare: impl FnMut(&str, &str) -> Result<ExperimentConfig, String>,
) -> Result<Plan, SweepError> {
    let figure = match figure_preset(&request.config) {
        Some(f) => Some(f.map_err(|e| SweepError::Figure {
            name: request.config.clone(),
            reason: e.to_string(),
        })?),
        None => None,
    };
    let experiments = match &figure {
        Some(f) => f.experiments.clone(),
        None => vec![request.config.clone()],
    };
    let algos = match (&figure, request.algos.is_empty()) {
        (_, false) => request.algos.clone(),
        (Some(f), true) => f.algorithms.clone(),
        (None, true) => return Err(SweepError::NoAlgorithms(request.config.clone())),
    };
    let seeds = match (&request.seeds, &figure) {
        (Some(s), _) => s.0.clone(),
        (None, Some(f)) => f.seeds.clone(),
        (None, None) => (1..=5).collect(),
    };
    let factor = request.factor.max(1);
    let figure_steps = figure.as_ref().and_then(|f| f.total_steps);
    let mut jobs = Vec::new();
    let mut out_dir = request.out.clone();
    for experiment in &experiments {
        for algo in &algos {
            let config = prepare(experiment, algo).map_err(|reason| SweepError::Run {
                experiment: experiment.clone(),
                algo: algo.clone(),
                reason,
            })?;
            let out = out_dir.get_or_insert_with(|| match (&request.store, &figure) {
                (Some(store), Some(f)) => store.view(&f.name, factor),
                (Some(store), None) => store.view(&config.name, factor),
                (None, Some(f)) if factor > 1 => {
                    config.output_dir.join(format!("{}_x{factor}", f.name))
                }
                (None, Some(f)) => config.output_dir.join(&f.name),
                (None, None) => config.output_dir.clone(),
            });
            // A figure's own budget is the paper's; it shrinks with the scale like the
            // experiment's.
            let steps = match (request.steps, figure_steps) {
                (Some(s), _) => s,
                (None, Some(s)) => (s / factor).max(1),
                (None, None) => config.steps.total_steps,
            };
            for &seed in &seeds {
                let name = config.run_dir_name(seed);
                let dir = match &request.store {
                    Some(store) => store.run_dir(factor, request.fidelity.as_ref(), steps, &name),
                    None => out.join(name),
                };
                jobs.push(Job {
                    config: experiment.clone(),
                    algo: algo.clone(),
                    seed,
                    steps,
                    kind: pace::kind_of(&config.world.kind().to_string(), &config.algorithm.label),
                    dir,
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

/// The plans of several sweeps run together (`--all-figures`): each sweep's plan, and their
/// jobs with each run once (a run two figures share, by its directory in the store, once).
#[derive(Debug)]
pub struct Combined {
    /// Each sweep's own plan (its jobs included, shared ones too).
    pub plans: Vec<Plan>,
    /// Every distinct job, in the order the plans first name them.
    pub jobs: Vec<Job>,
}

impl Combined {
    /// Plans each of `configs` (figure presets or experiments) as `request` says for one.
    pub fn plan(
        configs: &[String],
        request: &Request,
        mut prepare: impl FnMut(&str, &str) -> Result<ExperimentConfig, String>,
    ) -> Result<Combined, SweepError> {
        let mut plans = Vec::new();
        let mut jobs: Vec<Job> = Vec::new();
        let mut seen = std::collections::HashSet::new();
        for config in configs {
            let one = Request {
                config: config.clone(),
                ..request.clone()
            };
            let p = plan(&one, &mut prepare)?;
            for job in &p.jobs {
                if seen.insert(job.dir.clone()) {
                    jobs.push(job.clone());
                }
            }
            plans.push(p);
        }
        Ok(Combined { plans, jobs })
    }

    /// For each plan: its runs, and how many of them an earlier plan already names.
    pub fn shared(&self) -> Vec<(usize, usize)> {
        let mut seen = std::collections::HashSet::new();
        self.plans
            .iter()
            .map(|p| {
                let shared = p
                    .jobs
                    .iter()
                    .filter(|j| !seen.insert(j.dir.clone()))
                    .count();
                (p.jobs.len(), shared)
            })
            .collect()
    }
}

/// How a job of a sweep ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// It had finished before.
    Skipped,
    /// It ran to its end now.
    Finished {
        /// Wall time.
        seconds: f64,
        /// Whether it went on from a checkpoint.
        resumed: bool,
    },
    /// It failed, and why.
    Failed(String),
}

impl Outcome {
    /// The line a sweep prints for `job` when it ends.
    pub fn line(&self, job: &Job) -> String {
        match self {
            Outcome::Skipped => format!("{}: finished before, skipped", job.label()),
            Outcome::Finished { seconds, resumed } => format!(
                "{}: finished in {seconds:.0} s{}",
                job.label(),
                if *resumed { " (resumed)" } else { "" }
            ),
            Outcome::Failed(e) => format!("{}: FAILED: {e}", job.label()),
        }
    }
}

/// Writes `sweep.csv` into `out_dir`: one row per job, its status (`skipped`, `finished`,
/// `resumed`, `failed`, or `not run (stopped)` for a job without an outcome) and its seconds.
/// Returns how many jobs did not finish.
pub fn write_status(
    out_dir: &Path,
    jobs: &[Job],
    outcomes: &[Option<Outcome>],
) -> Result<usize, lifelong_rundir::RunDirError> {
    let path = out_dir.join(lifelong_rundir::files::SWEEP_CSV);
    let mut csv = lifelong_rundir::CsvWriter::create(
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
    for (job, outcome) in jobs
        .iter()
        .zip(outcomes.iter().chain(std::iter::repeat(&None)))
    {
        let (state, seconds) = match outcome {
            Some(Outcome::Skipped) => ("skipped", String::new()),
            Some(Outcome::Finished { seconds, resumed }) => (
                if *resumed { "resumed" } else { "finished" },
                format!("{seconds:.1}"),
            ),
            Some(Outcome::Failed(_)) => ("failed", String::new()),
            None => ("not run (stopped)", String::new()),
        };
        if matches!(outcome, Some(Outcome::Failed(_)) | None) {
            failed += 1;
        }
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
    Ok(failed)
}

#[cfg(test)]
mod tests {
    use super::*;
    use lifelong_config::{Overrides, load_str, presets};

    /// Loads presets as `lifelong` does, without compressing: the budget and the output
    /// folder are what the plan decides.
    fn preset(experiment: &str, algo: &str) -> Result<ExperimentConfig, String> {
        let text = presets::experiment(experiment).ok_or("no such preset")?;
        let overrides = Overrides {
            algorithm_preset: Some(algo.into()),
            fidelity: None,
        };
        load_str(text, experiment, experiment, &overrides).map_err(|e| e.to_string())
    }

    fn request(config: &str) -> Request {
        Request {
            config: config.into(),
            factor: 1,
            ..Request::default()
        }
    }

    #[test]
    fn every_figure_preset_plans_every_run_at_both_scales() {
        for (name, _) in presets::FIGURES {
            let figure = figure_preset(name).unwrap().unwrap();
            for factor in [1, 10] {
                let p = plan(
                    &Request {
                        factor,
                        ..request(name)
                    },
                    preset,
                )
                .unwrap_or_else(|e| panic!("{name} x{factor}: {e}"));
                assert_eq!(p.jobs.len(), figure.runs(), "{name}");
                let suffix = if factor > 1 { "_x10" } else { "" };
                assert_eq!(p.out_dir, Path::new("runs").join(format!("{name}{suffix}")));
                for job in &p.jobs {
                    assert!(job.dir.starts_with(&p.out_dir));
                    assert!(job.steps > 0);
                }
            }
        }
    }

    #[test]
    fn a_figure_plan_follows_its_preset_and_the_request_wins() {
        // fig_reward_cap runs 5e6 steps (4e6 after the swap at 1e6), a tenth at the quick scale.
        let p = plan(&request("fig_reward_cap"), preset).unwrap();
        assert_eq!(p.jobs.len(), 2 * 5);
        assert!(p.jobs.iter().all(|j| j.steps == 5_000_000));
        let quick = Request {
            factor: 10,
            ..request("fig_reward_cap")
        };
        assert!(
            plan(&quick, preset)
                .unwrap()
                .jobs
                .iter()
                .all(|j| j.steps == 500_000)
        );
        let one = Request {
            seeds: Some(Seeds(vec![2])),
            algos: vec!["random".into()],
            ..request("fig_stacking_observation")
        };
        let labels: Vec<String> = plan(&one, preset)
            .unwrap()
            .jobs
            .iter()
            .map(Job::label)
            .collect();
        assert_eq!(
            labels,
            [
                "jbw_stationary random seed 2",
                "jbw_gw_swap random seed 2",
                "jbw_gw_swap_rotation random seed 2"
            ]
        );
        let all = plan(&request("fig_stacking_observation"), preset).unwrap();
        assert_eq!(all.jobs.len(), 3 * 8);
        assert_eq!(
            plan(&request("jbw_rotation"), preset).unwrap_err(),
            SweepError::NoAlgorithms("jbw_rotation".into())
        );
        let refused = Request {
            algos: vec!["ppo".into()],
            ..request("jbw_rotation")
        };
        let e = plan(&refused, |_, _| Err("too big".into())).unwrap_err();
        assert_eq!(e.to_string(), "jbw_rotation with --algos ppo: too big");
    }

    #[test]
    fn figures_sharing_runs_make_each_once_in_the_store_and_link_them_from_their_folders() {
        let store = Store {
            root: std::env::temp_dir().join(format!("lifelong-store-{}", std::process::id())),
            build: "abc123".into(),
        };
        let request = Request {
            factor: 10,
            store: Some(store.clone()),
            ..request("unused")
        };
        // Figure 13 is Figure 3's PPO and DQN runs plus PPO-LSTM's.
        let figures = [
            "fig_reward_inversions".to_string(),
            "fig_lstm_ablation".to_string(),
        ];
        let c = Combined::plan(&figures, &request, preset).unwrap();
        assert_eq!(c.shared(), [(40, 0), (60, 40)]);
        assert_eq!(c.jobs.len(), 60);
        let job = &c.plans[1].jobs[0];
        assert_eq!(
            job.dir,
            store
                .root
                // The test's configs are not compressed: their own 2e6 steps.
                .join("runs/abc123/x10/as_configured/2000000_steps")
                .join("jbw_reward_inversion_abrupt_1e6-ppo-seed1")
        );
        assert_eq!(c.plans[1].out_dir, store.root.join("fig_lstm_ablation_x10"));
        // Another fidelity, scale or build is another run.
        let f = Fidelity::parse_flag("reference").unwrap();
        let other = store.run_dir(10, Some(&f), 200_000, "x-ppo-seed1");
        assert!(
            other
                .to_string_lossy()
                .contains("/x10/reference/200000_steps/")
        );
        assert_ne!(
            store.run_dir(1, None, 200_000, "x-ppo-seed1"),
            store.run_dir(10, None, 200_000, "x-ppo-seed1")
        );
        // The folder links to the store's run; linking again keeps it, a foreign file refuses.
        std::fs::create_dir_all(&job.dir).unwrap();
        std::fs::write(job.dir.join("metrics.csv"), "step\n").unwrap();
        let view = &c.plans[1].out_dir;
        Store::link(view, &c.plans[1].jobs[..1]).unwrap();
        Store::link(view, &c.plans[1].jobs[..1]).unwrap();
        let linked = view.join("jbw_reward_inversion_abrupt_1e6-ppo-seed1");
        assert_eq!(
            std::fs::read_to_string(linked.join("metrics.csv")).unwrap(),
            "step\n"
        );
        let foreign = view.join(c.plans[1].jobs[1].dir.file_name().unwrap());
        std::fs::create_dir_all(&foreign).unwrap();
        let e = Store::link(view, &c.plans[1].jobs[1..2]).unwrap_err();
        assert!(
            e.to_string().contains("is not a link into the store"),
            "{e}"
        );
        let _ = std::fs::remove_dir_all(&store.root);
    }

    #[test]
    fn seeds_as_ranges_and_lists() {
        assert_eq!(Seeds::parse("1..5").unwrap().0, [1, 2, 3, 4, 5]);
        assert_eq!(Seeds::parse("3,1,7").unwrap().0, [3, 1, 7]);
        for bad in ["5..1", "a..3", "", "1,,2"] {
            assert_eq!(
                Seeds::parse(bad),
                Err(SweepError::Seeds(bad.into())),
                "{bad}"
            );
        }
    }

    #[test]
    fn a_job_starts_as_lifelong_run_and_resumes_from_its_directory() {
        let job = Job {
            config: "cfg.yaml".into(),
            algo: "dqn".into(),
            seed: 2,
            steps: 1000,
            kind: "cartpole dqn".into(),
            dir: "out/x-dqn-seed2".into(),
        };
        let launch = Launch {
            fidelity: Some(Fidelity::REFERENCE),
            in_process: true,
            no_ros: true,
            factor: 10,
            domain: None,
        };
        assert_eq!(
            job.start_args(&launch).join(" "),
            "run cfg.yaml --algo dqn --seed 2 --force --out out --steps 1000 --fidelity reference \
             --in-process --compress 10 --ns /sweep/x_dqn_seed2 --no-ros"
        );
        assert_eq!(
            job.resume_args(&launch),
            ["run", "--resume", "out/x-dqn-seed2", "--no-ros"]
        );
    }

    #[test]
    fn a_finished_run_is_skipped_one_with_a_checkpoint_resumed_the_rest_started() {
        let dir = std::env::temp_dir().join(format!("lifelong-sweep-next-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(dir.join(lifelong_rundir::files::CHECKPOINTS)).unwrap();
        assert_eq!(next(&dir), Next::Start);
        std::fs::write(
            lifelong_rundir::checkpoints::checkpoint_path(&dir, 2048),
            b"bytes",
        )
        .unwrap();
        assert_eq!(next(&dir), Next::Resume);
        std::fs::write(
            dir.join(lifelong_rundir::files::RUN_JSON),
            "{\"status\": \"finished\"}\n",
        )
        .unwrap();
        assert_eq!(next(&dir), Next::Skip);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn sweep_csv_holds_a_row_per_job_and_counts_what_did_not_finish() {
        let dir = std::env::temp_dir().join(format!("lifelong-sweep-csv-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let job = |seed| Job {
            config: "c.yaml".into(),
            algo: "ppo".into(),
            seed,
            steps: 10,
            kind: "jellybean ppo".into(),
            dir: dir.join(format!("c-ppo-seed{seed}")),
        };
        let jobs: Vec<Job> = (1..=5).map(job).collect();
        let outcomes = [
            Some(Outcome::Skipped),
            Some(Outcome::Finished {
                seconds: 12.34,
                resumed: false,
            }),
            Some(Outcome::Finished {
                seconds: 3.0,
                resumed: true,
            }),
            Some(Outcome::Failed("env died".into())),
        ];
        assert_eq!(write_status(&dir, &jobs, &outcomes).unwrap(), 2);
        let table =
            lifelong_rundir::CsvTable::read(&dir.join(lifelong_rundir::files::SWEEP_CSV)).unwrap();
        let [status, seconds] = table.columns(["status", "seconds"]).unwrap();
        let rows: Vec<(&str, &str)> = (0..table.len())
            .map(|r| (table.text(r, status), table.text(r, seconds)))
            .collect();
        assert_eq!(
            rows,
            [
                ("skipped", ""),
                ("finished", "12.3"),
                ("resumed", "3.0"),
                ("failed", ""),
                ("not run (stopped)", "")
            ]
        );
        assert_eq!(
            outcomes[2].as_ref().unwrap().line(&jobs[2]),
            "c ppo seed 3: finished in 3 s (resumed)"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
