//! A sweep on a Slurm cluster: `lifelong sweep ... --on slurm` submits the sweep's unfinished
//! runs as one job array, `--status` reads the array's state beside the runs' directories, and
//! `lifelong slurm-task TABLE INDEX` is what each task runs (start or resume its run, decided
//! when it starts, so a requeued task resumes from its checkpoint).

use crate::sweep::SweepArgs;
use anyhow::{Context, Result, bail};
use lifelong_sweep::pace::{self, Pace};
use lifelong_sweep::slurm::{
    ClusterOptions, Queued, SQUEUE_FORMAT, Submission, TaskTable, parse_squeue, submission_dir,
    time_limit,
};
use lifelong_sweep::{Combined, Job, Launch, Next};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// Where a cluster sweep is executed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Executor {
    /// As processes of this machine, `--jobs` at a time.
    Local,
    /// As one Slurm job array, a task per unfinished run.
    Slurm,
}

/// The cluster's side of `lifelong sweep`.
#[derive(Debug, clap::Args)]
pub struct ClusterArgs {
    /// Where the runs are made: here, or submitted to Slurm as one job array.
    #[arg(long, value_enum, default_value_t = Executor::Local)]
    pub on: Executor,
    /// With --on slurm: show each run's state (done, running, pending, failed, not submitted)
    /// from its directory and the cluster's queue, and submit nothing.
    #[arg(long, requires = "on")]
    pub status: bool,
    /// Slurm partition.
    #[arg(long)]
    pub partition: Option<String>,
    /// Slurm account.
    #[arg(long)]
    pub account: Option<String>,
    /// Slurm quality of service.
    #[arg(long)]
    pub qos: Option<String>,
    /// CPUs per task (default: 5, one per node process of a run).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
    pub cpus_per_task: Option<u32>,
    /// Each task's time limit in minutes (default: the longest run at the pace of the finished
    /// runs beside them, times 1.5, plus 12 minutes).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    pub time: Option<u64>,
    /// A further sbatch option, passed as given (repeat for several), e.g.
    /// `--sbatch-arg=--mem=8G`.
    #[arg(long, allow_hyphen_values = true)]
    pub sbatch_arg: Vec<String>,
}

/// CPUs a task asks for by default: one per node process.
const CPUS_PER_RUN: u32 = 5;

/// The folder a sweep's submissions go to: the store, else the first sweep's folder.
fn root(args: &SweepArgs, combined: &Combined) -> PathBuf {
    match (&args.store, combined.plans.first()) {
        (Some(store), _) => store.clone(),
        (None, Some(plan)) => plan.out_dir.clone(),
        (None, None) => PathBuf::from("."),
    }
}

/// The sweep's name, for the job's name and its folder.
fn sweep_name(args: &SweepArgs) -> String {
    let name = args.config.as_deref().unwrap_or("all-figures");
    let plain: String = Path::new(name)
        .file_stem()
        .unwrap_or_default()
        .to_string_lossy()
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect();
    format!("lifelong-{plain}")
}

/// Submits the unfinished runs of `combined` as one job array. Returns whether it submitted
/// (or had nothing to submit).
pub fn submit(args: &SweepArgs, combined: &Combined) -> Result<bool> {
    let fresh: Vec<&Job> = combined
        .jobs
        .iter()
        .filter(|j| lifelong_sweep::next(&j.dir) != Next::Skip)
        .collect();
    if fresh.is_empty() {
        println!("every run has finished: nothing to submit");
        return Ok(true);
    }
    let cluster = &args.cluster;
    let time_minutes = match cluster.time {
        Some(t) => t,
        None => time_limit(&fresh, &Pace::measured(&combined.jobs))?,
    };
    let name = sweep_name(args);
    let stamp = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let dir = submission_dir(&root(args, combined), &format!("{name}-{stamp}"));
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let dir = dir
        .canonicalize()
        .with_context(|| format!("cannot resolve {}", dir.display()))?;
    let launch = Launch {
        fidelity: args.fidelity,
        in_process: args.in_process,
        no_ros: args.no_ros,
        factor: args.scale.factor(),
        domain: None,
    };
    // Absolute paths: a task runs wherever the cluster puts it, and --status finds its runs by
    // them.
    let fresh: Vec<Job> = fresh
        .iter()
        .map(|j| {
            // A config file by its absolute path too (a preset's name stays a name).
            let config = match Path::new(&j.config).is_file() {
                true => std::path::absolute(&j.config)
                    .map(|p| p.display().to_string())
                    .unwrap_or_else(|_| j.config.clone()),
                false => j.config.clone(),
            };
            Ok(Job {
                dir: std::path::absolute(&j.dir)
                    .with_context(|| format!("cannot resolve {}", j.dir.display()))?,
                config,
                ..(*j).clone()
            })
        })
        .collect::<Result<_>>()?;
    let fresh_refs: Vec<&Job> = fresh.iter().collect();
    let table = TaskTable::new(&fresh_refs, &launch, u32::from(args.domain_base));
    let tasks_path = dir.join("tasks.jsonl");
    lifelong_rundir::write_atomic(&tasks_path, table.to_text().as_bytes())?;
    let exe = std::env::current_exe().context("cannot find this program for the tasks")?;
    let script = dir.join("array.sh");
    lifelong_rundir::write_atomic(
        &script,
        format!(
            "#!/bin/sh\n\
             # Written by lifelong sweep --on slurm: task N of the array runs line N + 1 of\n\
             # tasks.jsonl (started, or resumed from its checkpoint after a requeue).\n\
             exec {} slurm-task {} \"$SLURM_ARRAY_TASK_ID\"\n",
            shell_quote(&exe.display().to_string()),
            shell_quote(&tasks_path.display().to_string())
        )
        .as_bytes(),
    )?;
    let submission = Submission {
        name,
        tasks: fresh.len(),
        cpus_per_task: cluster.cpus_per_task.unwrap_or(CPUS_PER_RUN),
        time_minutes,
        log_dir: dir.clone(),
        options: ClusterOptions {
            partition: cluster.partition.clone(),
            account: cluster.account.clone(),
            qos: cluster.qos.clone(),
            extra: cluster.sbatch_arg.clone(),
        },
    };
    let output = Command::new("sbatch")
        .args(submission.sbatch_args())
        .arg(&script)
        .output()
        .context("cannot run sbatch (is Slurm's client installed and SLURM_CONF set?)")?;
    if !output.status.success() {
        bail!(
            "sbatch refused the array: {}",
            String::from_utf8_lossy(&output.stderr).trim()
        );
    }
    // `--parsable` prints `<job id>` or `<job id>;<cluster>`.
    let answer = String::from_utf8_lossy(&output.stdout);
    let job_id = answer.trim().split(';').next().unwrap_or("").to_string();
    if job_id.is_empty() || !job_id.chars().all(|c| c.is_ascii_digit()) {
        bail!("sbatch answered {answer:?}: expected a job id");
    }
    lifelong_rundir::write_atomic(&dir.join("job_id"), format!("{job_id}\n").as_bytes())?;
    println!(
        "submitted job array {job_id}: {} task(s), {} CPU(s) and {} min each, of {} run(s) ({} finished before)",
        submission.tasks,
        submission.cpus_per_task,
        submission.time_minutes,
        combined.jobs.len(),
        combined.jobs.len() - fresh.len()
    );
    println!("  tasks, script and task logs: {}", dir.display());
    println!(
        "  watch it: the same command with --status; resubmit it to resume what did not finish"
    );
    Ok(true)
}

/// Quotes `s` for sh.
fn shell_quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', r"'\''"))
}

/// One submission as its folder records it.
struct Submitted {
    dir: PathBuf,
    job_id: String,
    table: TaskTable,
}

/// Every submission under the sweep's root, oldest first.
fn submissions(root: &Path) -> Vec<Submitted> {
    let mut out = Vec::new();
    let Ok(entries) = std::fs::read_dir(root.join("slurm")) else {
        return out;
    };
    let dirs: Vec<PathBuf> = entries.flatten().map(|e| e.path()).collect();
    for dir in dirs {
        let tasks = dir.join("tasks.jsonl");
        let (Ok(job_id), Ok(text)) = (
            std::fs::read_to_string(dir.join("job_id")),
            std::fs::read_to_string(&tasks),
        ) else {
            continue;
        };
        match TaskTable::parse(&text, &tasks.display().to_string()) {
            Ok(table) => out.push(Submitted {
                dir,
                job_id: job_id.trim().to_string(),
                table,
            }),
            Err(e) => eprintln!("warning: {e}: that submission is left out"),
        }
    }
    // In the order Slurm numbered them, so a run's latest task is the one that counts.
    out.sort_by_key(|s| s.job_id.parse::<u64>().unwrap_or(u64::MAX));
    out
}

/// The queue's state of array `job_id` (empty when Slurm no longer knows it).
fn queued(job_id: &str) -> Vec<Queued> {
    let output = Command::new("squeue")
        .args([
            "--array",
            "--noheader",
            &format!("--format={SQUEUE_FORMAT}"),
            &format!("--jobs={job_id}"),
        ])
        .output();
    match output {
        Ok(o) if o.status.success() => parse_squeue(&String::from_utf8_lossy(&o.stdout), job_id),
        _ => Vec::new(),
    }
}

/// The last non-empty line of a file.
fn last_line(path: &Path) -> Option<String> {
    let text = std::fs::read_to_string(path).ok()?;
    text.lines()
        .rev()
        .find(|l| !l.trim().is_empty())
        .map(|l| l.trim().to_string())
}

/// Shows each run's state. Returns whether every run is done.
pub fn status(args: &SweepArgs, combined: &Combined) -> Result<bool> {
    let submitted = submissions(&root(args, combined));
    // Each run's latest task: (submission, index).
    let mut task_of: HashMap<PathBuf, (usize, usize)> = HashMap::new();
    for (s, sub) in submitted.iter().enumerate() {
        for (i, task) in sub.table.0.iter().enumerate() {
            task_of.insert(task.dir.clone(), (s, i));
        }
    }
    let queues: Vec<Vec<Queued>> = submitted.iter().map(|s| queued(&s.job_id)).collect();
    let mut counts: std::collections::BTreeMap<&str, usize> = std::collections::BTreeMap::new();
    for job in &combined.jobs {
        let status = lifelong_rundir::RunStatus::of_run(&job.dir).ok().flatten();
        let task = std::path::absolute(&job.dir)
            .ok()
            .and_then(|d| task_of.get(&d).copied());
        let in_queue = task.and_then(|(s, i)| queues[s].iter().find(|q| q.index == i));
        let (state, detail) = match (status, in_queue, task) {
            (Some(lifelong_rundir::RunStatus::Finished), _, _) => ("done", String::new()),
            (_, Some(q), _) if q.state == "PENDING" => ("pending", q.reason.clone()),
            (_, Some(q), _) => ("running", format!("{} on {}", q.state, q.reason)),
            (_, None, Some((s, i))) => {
                let sub = &submitted[s];
                let log = sub.dir.join(format!("{}_{i}.log", sub.job_id));
                let why = failure(&job.dir)
                    .or_else(|| last_line(&log))
                    .unwrap_or_else(|| "no run directory and no task log".into());
                (
                    "failed",
                    format!("{why} (task {}_{i}, {})", sub.job_id, log.display()),
                )
            }
            (_, None, None) => ("not submitted", String::new()),
        };
        *counts.entry(state).or_default() += 1;
        match detail.is_empty() {
            true => println!("  {}: {state}", job.label()),
            false => println!("  {}: {state}: {detail}", job.label()),
        }
    }
    let summary: Vec<String> = ["done", "running", "pending", "failed", "not submitted"]
        .iter()
        .map(|s| format!("{} {s}", counts.get(s).copied().unwrap_or(0)))
        .collect();
    println!("{} run(s): {}", combined.jobs.len(), summary.join(", "));
    let ours = |s: &&Submitted| {
        s.table.0.iter().any(|t| {
            combined
                .jobs
                .iter()
                .any(|j| std::path::absolute(&j.dir).ok().as_ref() == Some(&t.dir))
        })
    };
    if let Some(s) = submitted.iter().rev().find(ours) {
        println!(
            "latest submission: job array {} ({})",
            s.job_id,
            s.dir.display()
        );
    }
    let left = Pace::measured(&combined.jobs).estimate(
        combined
            .jobs
            .iter()
            .filter(|j| lifelong_sweep::next(&j.dir) != Next::Skip),
    );
    if left.timed > 0 && left.seconds >= 1.0 {
        println!(
            "left: about {} of one-at-a-time run time",
            pace::duration(left.seconds)
        );
    }
    Ok(counts.get("done").copied().unwrap_or(0) == combined.jobs.len())
}

/// What a run's run.json says went wrong, when it failed or was interrupted.
fn failure(dir: &Path) -> Option<String> {
    let json = lifelong_rundir::read_run_json(dir).ok()??;
    let status = json["status"].as_str()?.to_string();
    if status == "finished" {
        return None;
    }
    let first = json["failures"]
        .as_array()
        .and_then(|f| f.first())
        .map(|f| f.to_string());
    Some(match first {
        Some(f) => format!("{status}: {f}"),
        None => status,
    })
}

/// `lifelong slurm-task TABLE INDEX`: runs task INDEX of the table (what `array.sh` calls).
/// SIGTERM (Slurm's warning before the time limit, a preemption, `scancel --batch
/// --signal=TERM`) is passed to the run, whose nodes stop cleanly; the run resumes from its
/// last checkpoint when the task runs again.
pub fn task(table: &Path, index: usize) -> Result<ExitCode> {
    let name = table.display().to_string();
    let text = std::fs::read_to_string(table).with_context(|| format!("cannot read {name}"))?;
    let table = TaskTable::parse(&text, &name)?;
    let task = table.task(index, &name)?;
    let Some(args) = task.args_now() else {
        println!("{}: finished before, nothing to do", task.dir.display());
        return Ok(ExitCode::SUCCESS);
    };
    println!("task {index}: lifelong {}", args.join(" "));
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = stop.clone();
        ctrlc::set_handler(move || stop.store(true, Ordering::Relaxed))
            .context("cannot take SIGTERM")?;
    }
    let exe = std::env::current_exe().context("cannot find this program")?;
    let mut command = Command::new(exe);
    lifelong_launch::stop_with_this_process(&mut command);
    let mut child = command
        .args(args)
        .spawn()
        .context("cannot start lifelong run")?;
    let mut told = false;
    let status = loop {
        if let Some(status) = child.try_wait()? {
            break status;
        }
        if stop.load(Ordering::Relaxed) && !told {
            // SAFETY: kill(2) on our own child, not yet reaped.
            unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGTERM) };
            told = true;
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    Ok(match status.code() {
        Some(0) => ExitCode::SUCCESS,
        Some(c) => ExitCode::from(u8::try_from(c).unwrap_or(1)),
        None => ExitCode::FAILURE,
    })
}
