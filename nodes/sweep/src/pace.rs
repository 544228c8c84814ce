//! How long a sweep's unfinished runs should take, from how fast the finished ones went.
//!
//! A run's pace is its environment steps per second of wall time, read from a finished run's
//! `run.json` (`seconds` of its last launch, which began at the last provenance segment's
//! `from_step`) and grouped by what sets it: the world and the algorithm's label (a run's
//! [`Job::kind`]); experiments of one world and scales of one experiment share a pace, as the
//! cost is per step. Runs are timed one at a time, as a campaign runs them.

use crate::Job;
use lifelong_rundir::{RunStatus, files};
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// Steps per second by kind of run, from finished runs.
#[derive(Debug, Default, Clone, PartialEq)]
pub struct Pace {
    by_kind: BTreeMap<String, Timed>,
}

/// Steps and seconds summed over the finished runs of one kind.
#[derive(Debug, Default, Clone, Copy, PartialEq)]
struct Timed {
    steps: u64,
    seconds: f64,
    runs: usize,
}

/// What a sweep's unfinished runs should take.
#[derive(Debug, Default, Clone, PartialEq)]
pub struct Estimate {
    /// Seconds of wall time, one run at a time, for the runs whose kind has a pace.
    pub seconds: f64,
    /// Those runs.
    pub timed: usize,
    /// Runs whose kind no finished run has timed.
    pub untimed: usize,
    /// Their kinds.
    pub untimed_kinds: BTreeSet<String>,
    /// How many finished runs the paces come from.
    pub from_runs: usize,
}

impl Pace {
    /// The pace of every finished run among `jobs` and beside them (every run directory in a
    /// folder that holds one of them: a sweep's folder, or a store's folder of one build,
    /// scale, fidelity and budget).
    pub fn measured(jobs: &[Job]) -> Pace {
        let mut pace = Pace::default();
        let folders: BTreeSet<&Path> = jobs.iter().filter_map(|j| j.dir.parent()).collect();
        let mut seen = BTreeSet::new();
        for folder in folders {
            let Ok(entries) = std::fs::read_dir(folder) else {
                continue;
            };
            for entry in entries.flatten() {
                let dir = entry.path();
                if seen.insert(dir.clone())
                    && let Some((kind, steps, seconds)) = timed_run(&dir)
                {
                    pace.add(kind, steps, seconds);
                }
            }
        }
        pace
    }

    /// Adds a finished run of `kind` that made `steps` steps in `seconds`.
    pub fn add(&mut self, kind: String, steps: u64, seconds: f64) {
        let t = self.by_kind.entry(kind).or_default();
        t.steps += steps;
        t.seconds += seconds;
        t.runs += 1;
    }

    /// Steps per second of runs of `kind`, when one has finished.
    pub fn steps_per_second(&self, kind: &str) -> Option<f64> {
        self.by_kind
            .get(kind)
            .filter(|t| t.seconds > 0.0)
            .map(|t| t.steps as f64 / t.seconds)
    }

    /// What `jobs` (the unfinished ones) should take at this pace.
    pub fn estimate<'a>(&self, jobs: impl IntoIterator<Item = &'a Job>) -> Estimate {
        let mut estimate = Estimate {
            from_runs: self.by_kind.values().map(|t| t.runs).sum(),
            ..Estimate::default()
        };
        for job in jobs {
            match self.steps_per_second(&job.kind) {
                Some(rate) => {
                    estimate.seconds += job.steps as f64 / rate;
                    estimate.timed += 1;
                }
                None => {
                    estimate.untimed += 1;
                    estimate.untimed_kinds.insert(job.kind.clone());
                }
            }
        }
        estimate
    }
}

/// A finished run's kind, and the steps and seconds of its last launch; `None` for anything
/// else (unfinished, not a run directory, files that do not say).
fn timed_run(dir: &Path) -> Option<(String, u64, f64)> {
    let json = lifelong_rundir::read_run_json(dir).ok()??;
    if RunStatus::in_run_json(dir, &json).ok()? != RunStatus::Finished {
        return None;
    }
    let seconds = json["seconds"].as_f64().filter(|s| *s > 0.0)?;
    let from_step = json["provenance"]
        .as_array()
        .and_then(|segments| segments.last())
        .and_then(|s| s["from_step"].as_u64())
        .unwrap_or(0);
    let text = std::fs::read_to_string(dir.join(files::CONFIG_RESOLVED)).ok()?;
    let config: serde_json::Value = serde_json::from_str(&text).ok()?;
    let steps = config["total_steps"].as_u64()?.checked_sub(from_step)?;
    let kind = kind_of(
        config["world"]["kind"].as_str()?,
        config["algorithm"]["label"].as_str()?,
    );
    Some((kind, steps, seconds))
}

/// What sets a run's pace, as [`Job::kind`] spells it: `<world> <algorithm label>`.
pub fn kind_of(world: &str, label: &str) -> String {
    format!("{world} {label}")
}

/// `seconds` for people: `45 s`, `12 min`, `3.4 h`, `2.1 days`.
pub fn duration(seconds: f64) -> String {
    match seconds {
        s if s < 90.0 => format!("{s:.0} s"),
        s if s < 90.0 * 60.0 => format!("{:.0} min", s / 60.0),
        s if s < 48.0 * 3600.0 => format!("{:.1} h", s / 3600.0),
        s => format!("{:.1} days", s / 86_400.0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn job(dir: &Path, kind: &str, seed: u64, steps: u64) -> Job {
        Job {
            config: "c".into(),
            algo: "ppo".into(),
            seed,
            steps,
            kind: kind.into(),
            dir: dir.join(format!("c-ppo-seed{seed}")),
        }
    }

    fn finish(dir: &Path, world: &str, label: &str, total: u64, from: u64, seconds: f64) {
        std::fs::create_dir_all(dir).unwrap();
        std::fs::write(
            dir.join(files::CONFIG_RESOLVED),
            format!(
                r#"{{"world": {{"kind": "{world}"}}, "algorithm": {{"label": "{label}"}}, "total_steps": {total}}}"#
            ),
        )
        .unwrap();
        std::fs::write(
            dir.join(files::RUN_JSON),
            format!(
                r#"{{"status": "finished", "seconds": {seconds}, "provenance": [{{"from_step": 0}}, {{"from_step": {from}}}]}}"#
            ),
        )
        .unwrap();
    }

    #[test]
    fn unfinished_runs_are_timed_by_the_finished_runs_of_their_kind() {
        let dir = std::env::temp_dir().join(format!("lifelong-sweep-pace-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        // Seed 1 made 20,000 steps in 10 s; seed 2 was resumed at 10,000 and made the other
        // 10,000 in 2 s: 30,000 steps in 12 s, 2,500 steps/s.
        finish(
            &dir.join("c-ppo-seed1"),
            "jellybean",
            "ppo",
            20_000,
            0,
            10.0,
        );
        finish(
            &dir.join("c-ppo-seed2"),
            "jellybean",
            "ppo",
            20_000,
            10_000,
            2.0,
        );
        // An unfinished run is no pace.
        std::fs::create_dir_all(dir.join("c-ppo-seed9")).unwrap();
        std::fs::write(
            dir.join("c-ppo-seed9").join(files::RUN_JSON),
            r#"{"status": "failed", "seconds": 1}"#,
        )
        .unwrap();
        let jobs = [
            job(&dir, "jellybean ppo", 1, 20_000),
            job(&dir, "jellybean ppo", 3, 50_000),
            job(&dir, "jellybean ppo", 4, 25_000),
            job(&dir, "cartpole dqn", 5, 1_000),
        ];
        let pace = Pace::measured(&jobs);
        assert_eq!(pace.steps_per_second("jellybean ppo"), Some(2_500.0));
        assert_eq!(pace.steps_per_second("cartpole dqn"), None);
        let estimate = pace.estimate(&jobs[1..]);
        assert_eq!(estimate.seconds, 30.0, "75,000 steps at 2,500 steps/s");
        assert_eq!(
            (estimate.timed, estimate.untimed, estimate.from_runs),
            (2, 1, 2)
        );
        assert_eq!(
            estimate.untimed_kinds.into_iter().collect::<Vec<_>>(),
            ["cartpole dqn"]
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn durations_read_as_people_say_them() {
        assert_eq!(duration(45.0), "45 s");
        assert_eq!(duration(720.0), "12 min");
        assert_eq!(duration(3.4 * 3600.0), "3.4 h");
        assert_eq!(duration(2.5 * 86_400.0), "2.5 days");
    }
}
