//! A sweep as one Slurm job array: one task per unfinished run, each running `lifelong run`
//! (or resuming it, when its directory holds a checkpoint by the time the task starts) into the
//! same directory the local executor would use.
//!
//! What is here is the plan's side, with no process started: the task table a job array reads
//! ([`TaskTable`], one JSON line per task), the `sbatch` arguments ([`Submission::sbatch_args`]),
//! the time limit from the measured pace, and `squeue`'s answer read back ([`parse_squeue`]).
//! The binary writes the files, calls `sbatch`, and runs a task (`lifelong slurm-task`).

use crate::{Job, Launch, Next};
use serde_json::{Value, json};
use std::path::{Path, PathBuf};

/// Why a submission cannot be made or a task cannot be run.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SlurmError {
    /// No time limit was given and some run has no pace to time it by.
    #[error(
        "no finished run of {kinds} to time the tasks by: give --time MINUTES (each task's limit)"
    )]
    Untimed {
        /// The kinds of run without a pace.
        kinds: String,
    },
    /// A task table line is not what [`TaskTable`] writes.
    #[error("{path}: line {line}: {reason}")]
    Table {
        /// The table.
        path: String,
        /// Its line, from 1.
        line: usize,
        /// What is wrong.
        reason: String,
    },
    /// The task index is past the table.
    #[error("task {index} of {path}: the table has {tasks} task(s)")]
    NoTask {
        /// The table.
        path: String,
        /// The index asked for.
        index: usize,
        /// How many it has.
        tasks: usize,
    },
}

/// The highest DDS domain id (domain d uses UDP ports from 7400 + 250 d).
const LAST_DOMAIN: u32 = 232;

/// One task of the array: a run, how to start it and how to resume it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Task {
    /// Its run directory.
    pub dir: PathBuf,
    /// `lifelong` arguments that start it.
    pub start: Vec<String>,
    /// `lifelong` arguments that resume it.
    pub resume: Vec<String>,
}

impl Task {
    /// The arguments to run now, by what the directory holds (`None`: it finished before).
    pub fn args_now(&self) -> Option<&[String]> {
        match crate::next(&self.dir) {
            Next::Skip => None,
            Next::Resume => Some(&self.resume),
            Next::Start => Some(&self.start),
        }
    }
}

/// The tasks of one array, in index order.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct TaskTable(pub Vec<Task>);

impl TaskTable {
    /// A task per job, task `i` on ROS domain `domain_base + i` (wrapping within the valid
    /// domains) and the job's own namespace, so tasks that share a node never meet.
    pub fn new(jobs: &[&Job], launch: &Launch, domain_base: u32) -> Self {
        TaskTable(
            jobs.iter()
                .enumerate()
                .map(|(i, job)| {
                    let launch = Launch {
                        domain: Some((domain_base + i as u32) % (LAST_DOMAIN + 1)),
                        ..launch.clone()
                    };
                    Task {
                        dir: job.dir.clone(),
                        start: job.start_args(&launch),
                        resume: job.resume_args(&launch),
                    }
                })
                .collect(),
        )
    }

    /// One JSON object per line: `{"dir": ..., "start": [...], "resume": [...]}`.
    pub fn to_text(&self) -> String {
        self.0
            .iter()
            .map(|t| {
                json!({ "dir": t.dir.display().to_string(), "start": t.start, "resume": t.resume })
                    .to_string()
                    + "\n"
            })
            .collect()
    }

    /// Reads what [`to_text`](Self::to_text) wrote; `path` names it in errors.
    pub fn parse(text: &str, path: &str) -> Result<Self, SlurmError> {
        let bad = |line: usize, reason: String| SlurmError::Table {
            path: path.into(),
            line,
            reason,
        };
        let strings = |v: &Value, key: &str, line: usize| -> Result<Vec<String>, SlurmError> {
            v[key]
                .as_array()
                .and_then(|a| a.iter().map(|s| s.as_str().map(String::from)).collect())
                .ok_or_else(|| bad(line, format!("{key}: expected a list of strings")))
        };
        let mut tasks = Vec::new();
        for (i, line) in text.lines().enumerate() {
            let n = i + 1;
            let v: Value =
                serde_json::from_str(line).map_err(|e| bad(n, format!("not JSON: {e}")))?;
            let dir = v["dir"]
                .as_str()
                .ok_or_else(|| bad(n, "dir: expected a path".into()))?;
            tasks.push(Task {
                dir: dir.into(),
                start: strings(&v, "start", n)?,
                resume: strings(&v, "resume", n)?,
            });
        }
        Ok(TaskTable(tasks))
    }

    /// Task `index`; `path` names the table in the error.
    pub fn task(&self, index: usize, path: &str) -> Result<&Task, SlurmError> {
        self.0.get(index).ok_or(SlurmError::NoTask {
            path: path.into(),
            index,
            tasks: self.0.len(),
        })
    }
}

/// What a user asks of the cluster.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ClusterOptions {
    /// `--partition`.
    pub partition: Option<String>,
    /// `--account`.
    pub account: Option<String>,
    /// `--qos`.
    pub qos: Option<String>,
    /// Further `sbatch` options, as given.
    pub extra: Vec<String>,
}

/// One submission: the array's size, its name, where its files go, what it asks for.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Submission {
    /// The job's name.
    pub name: String,
    /// Tasks in the array.
    pub tasks: usize,
    /// CPUs per task.
    pub cpus_per_task: u32,
    /// Each task's time limit, minutes.
    pub time_minutes: u64,
    /// Where each task's output goes (`%A_%a.log` in it).
    pub log_dir: PathBuf,
    /// What the user asked of the cluster.
    pub options: ClusterOptions,
}

/// Seconds before the time limit at which a task's run is told to stop (SIGTERM), so its
/// nodes flush their files and a resubmission resumes from the last checkpoint.
pub const WARN_SECONDS: u64 = 120;

impl Submission {
    /// `sbatch`'s arguments for the array, before the script: each task one run, requeued
    /// after a preemption or a node failure (`--requeue`), told to stop with SIGTERM
    /// [`WARN_SECONDS`] before its time limit (to the batch shell, which is the task runner).
    pub fn sbatch_args(&self) -> Vec<String> {
        let mut a = vec![
            "--parsable".to_string(),
            format!("--job-name={}", self.name),
            format!("--array=0-{}", self.tasks.saturating_sub(1)),
            "--ntasks=1".into(),
            format!("--cpus-per-task={}", self.cpus_per_task),
            format!("--time={}", self.time_minutes),
            "--requeue".into(),
            format!("--signal=B:TERM@{WARN_SECONDS}"),
            format!("--output={}", self.log_dir.join("%A_%a.log").display()),
        ];
        let o = &self.options;
        for (flag, value) in [
            ("partition", &o.partition),
            ("account", &o.account),
            ("qos", &o.qos),
        ] {
            if let Some(v) = value {
                a.push(format!("--{flag}={v}"));
            }
        }
        a.extend(o.extra.iter().cloned());
        a
    }
}

/// Each task's time limit in minutes: the longest run at its measured pace, times 1.5, plus 10
/// minutes for start-up and the last checkpoint, and [`WARN_SECONDS`]; [`SlurmError::Untimed`]
/// naming the kinds of run that have no pace.
pub fn time_limit(jobs: &[&Job], pace: &crate::pace::Pace) -> Result<u64, SlurmError> {
    let mut longest: f64 = 0.0;
    let mut untimed = std::collections::BTreeSet::new();
    for job in jobs {
        match pace.steps_per_second(&job.kind) {
            Some(rate) => longest = longest.max(job.steps as f64 / rate),
            None => {
                untimed.insert(job.kind.as_str());
            }
        }
    }
    if !untimed.is_empty() {
        return Err(SlurmError::Untimed {
            kinds: untimed.into_iter().collect::<Vec<_>>().join(", "),
        });
    }
    Ok(((longest * 1.5 + WARN_SECONDS as f64) / 60.0).ceil() as u64 + 10)
}

/// A task's state as `squeue` tells it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Queued {
    /// The array index.
    pub index: usize,
    /// `PENDING`, `RUNNING`, `COMPLETING`, ...
    pub state: String,
    /// Why it waits, or the node it runs on.
    pub reason: String,
}

/// The format `parse_squeue` reads: `squeue --array --noheader --format=<this> --jobs=ID`.
pub const SQUEUE_FORMAT: &str = "%i|%T|%R";

/// Reads `squeue`'s answer for array job `job_id` (lines of `<job>_<index>|<state>|<reason>`;
/// a pending range such as `12_[3-5]` stands for each index in it).
pub fn parse_squeue(text: &str, job_id: &str) -> Vec<Queued> {
    let mut out = Vec::new();
    for line in text.lines() {
        let mut parts = line.trim().splitn(3, '|');
        let (Some(id), Some(state), reason) = (parts.next(), parts.next(), parts.next()) else {
            continue;
        };
        let Some(indices) = id.strip_prefix(job_id).and_then(|r| r.strip_prefix('_')) else {
            continue;
        };
        let reason = reason.unwrap_or("").to_string();
        let mut push = |index: usize| {
            out.push(Queued {
                index,
                state: state.to_string(),
                reason: reason.clone(),
            })
        };
        match indices.strip_prefix('[').and_then(|r| r.strip_suffix(']')) {
            // `[0-3,7,9-10%2]`: ranges and single indices, an optional throttle after `%`.
            Some(list) => {
                let list = list.split('%').next().unwrap_or("");
                for part in list.split(',') {
                    match part.split_once('-') {
                        Some((a, b)) => {
                            if let (Ok(a), Ok(b)) = (a.parse::<usize>(), b.parse::<usize>()) {
                                (a..=b).for_each(&mut push);
                            }
                        }
                        None => {
                            if let Ok(i) = part.parse() {
                                push(i);
                            }
                        }
                    }
                }
            }
            None => {
                if let Ok(i) = indices.parse() {
                    push(i);
                }
            }
        }
    }
    out
}

/// Where a submission's files go: `<root>/slurm/<name>`.
pub fn submission_dir(root: &Path, name: &str) -> PathBuf {
    root.join("slurm").join(name)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pace::Pace;

    fn job(seed: u64, kind: &str, steps: u64) -> Job {
        Job {
            config: "cartpole_stationary".into(),
            algo: "ppo".into(),
            seed,
            steps,
            kind: kind.into(),
            dir: format!("/store/c-ppo-seed{seed}").into(),
        }
    }

    #[test]
    fn the_task_table_round_trips_and_gives_each_task_its_domain() {
        let jobs = [job(1, "cartpole ppo", 1000), job(2, "cartpole ppo", 1000)];
        let refs: Vec<&Job> = jobs.iter().collect();
        let launch = Launch {
            no_ros: false,
            factor: 1,
            ..Launch::default()
        };
        let table = TaskTable::new(&refs, &launch, 232);
        let domains: Vec<&str> = table
            .0
            .iter()
            .map(|t| {
                let at = t.start.iter().position(|a| a == "--domain").unwrap();
                t.start[at + 1].as_str()
            })
            .collect();
        assert_eq!(domains, ["232", "0"], "wraps within the valid domains");
        assert_eq!(table.0[1].resume, ["run", "--resume", "/store/c-ppo-seed2"]);
        let text = table.to_text();
        assert_eq!(text.lines().count(), 2);
        assert_eq!(TaskTable::parse(&text, "t").unwrap(), table);
        assert_eq!(
            table.task(2, "t").unwrap_err().to_string(),
            "task 2 of t: the table has 2 task(s)"
        );
        assert_eq!(
            TaskTable::parse("{\"dir\": 3}\n", "t")
                .unwrap_err()
                .to_string(),
            "t: line 1: dir: expected a path"
        );
    }

    #[test]
    fn sbatch_asks_for_an_array_requeued_and_warned_before_its_limit() {
        let s = Submission {
            name: "lifelong-fig".into(),
            tasks: 4,
            cpus_per_task: 5,
            time_minutes: 42,
            log_dir: "/store/slurm/x".into(),
            options: ClusterOptions {
                partition: Some("gpu".into()),
                qos: Some("short".into()),
                extra: vec!["--mem=8G".into()],
                ..ClusterOptions::default()
            },
        };
        assert_eq!(
            s.sbatch_args().join(" "),
            "--parsable --job-name=lifelong-fig --array=0-3 --ntasks=1 --cpus-per-task=5 \
             --time=42 --requeue --signal=B:TERM@120 --output=/store/slurm/x/%A_%a.log \
             --partition=gpu --qos=short --mem=8G"
        );
    }

    #[test]
    fn the_time_limit_is_the_longest_run_at_its_pace_with_a_margin() {
        let mut pace = Pace::default();
        pace.add("cartpole ppo".into(), 10_000, 10.0); // 1,000 steps/s
        let jobs = [
            job(1, "cartpole ppo", 600_000),
            job(2, "cartpole ppo", 60_000),
        ];
        let refs: Vec<&Job> = jobs.iter().collect();
        // 600 s x 1.5 + 120 s = 1,020 s: 17 minutes, and 10 more.
        assert_eq!(time_limit(&refs, &pace), Ok(27));
        let other = job(3, "jellybean dqn", 1);
        assert_eq!(
            time_limit(&[&jobs[0], &other], &pace)
                .unwrap_err()
                .to_string(),
            "no finished run of jellybean dqn to time the tasks by: give --time MINUTES (each task's limit)"
        );
    }

    #[test]
    fn squeue_lines_become_each_tasks_state() {
        let text = "17_[2-4,6%2]|PENDING|(Resources)\n17_0|RUNNING|node1\n18_0|RUNNING|node2\n";
        let q = parse_squeue(text, "17");
        let got: Vec<(usize, &str, &str)> = q
            .iter()
            .map(|q| (q.index, q.state.as_str(), q.reason.as_str()))
            .collect();
        assert_eq!(
            got,
            [
                (2, "PENDING", "(Resources)"),
                (3, "PENDING", "(Resources)"),
                (4, "PENDING", "(Resources)"),
                (6, "PENDING", "(Resources)"),
                (0, "RUNNING", "node1"),
            ]
        );
    }
}
