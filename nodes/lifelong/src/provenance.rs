//! What made a run's bytes, for `run.json`: one segment per launch (a resumed run has one for
//! each), each with the binary's commit and profile, the machine, the matrix-product kernel and
//! its fingerprint, and the command line. `lifelong report` reads them back and warns when one
//! comparison mixes builds or kernels.

use lifelong_rundir::files;
use serde_json::{Value, json};
use std::path::Path;

/// The commit the binary was built from (`unknown` without git).
pub const COMMIT: &str = env!("LIFELONG_COMMIT");
/// Whether the build's inputs had uncommitted changes: `true`, `false` or `unknown`.
pub const DIRTY: &str = env!("LIFELONG_DIRTY");
/// The cargo profile the binary was built with.
pub const PROFILE: &str = env!("LIFELONG_PROFILE");

/// This launch's segment, starting at `from_step`.
pub fn segment(from_step: u64) -> Value {
    let kernel = lifelong_nn::kernel::kernel();
    let mut segment = json!({
        "from_step": from_step,
        "commit": COMMIT,
        "dirty": match DIRTY { "true" => json!(true), "false" => json!(false), _ => Value::Null },
        "profile": PROFILE,
        "cpu": cpu_model(),
        "kernel": kernel.to_string(),
        "threads": std::thread::available_parallelism().map_or(1, |n| n.get()),
        "host": std::fs::read_to_string("/proc/sys/kernel/hostname")
            .map(|h| h.trim().to_string())
            .unwrap_or_default(),
        "command": std::env::args().collect::<Vec<_>>(),
    });
    if let Some(job) = slurm_job() {
        segment["slurm"] = job;
    }
    segment
}

/// The Slurm job this launch runs in, from the variables Slurm sets in a task's environment
/// (`None` outside Slurm): which array, which task of it, which node, and how often it was
/// requeued.
fn slurm_job() -> Option<Value> {
    let var = |name: &str| std::env::var(name).ok();
    let job_id = var("SLURM_JOB_ID")?;
    Some(json!({
        "job_id": job_id,
        "array_job_id": var("SLURM_ARRAY_JOB_ID"),
        "array_task_id": var("SLURM_ARRAY_TASK_ID"),
        "node": var("SLURMD_NODENAME"),
        "restart_count": var("SLURM_RESTART_COUNT").unwrap_or_else(|| "0".into()),
    }))
}

/// The segments `run.json` lists for a run launched at `resume_step` (`None`: a new run): the
/// earlier launches' segments that began before it, then this one. A resumed run whose earlier
/// launch left no `run.json` (its launcher was killed) gets an `unrecorded` segment from 0.
pub fn segments(run_dir: &Path, resume_step: Option<u64>) -> Vec<Value> {
    let Some(step) = resume_step else {
        return vec![segment(0)];
    };
    let earlier: Vec<Value> = std::fs::read_to_string(run_dir.join(files::RUN_JSON))
        .ok()
        .and_then(|t| serde_json::from_str::<Value>(&t).ok())
        .and_then(|v| v["provenance"].as_array().cloned())
        .unwrap_or_default()
        .into_iter()
        .filter(|s| s["from_step"].as_u64().is_some_and(|from| from < step))
        .collect();
    let mut out = earlier;
    if out.is_empty() && step > 0 {
        out.push(json!({"from_step": 0, "unrecorded": true}));
    }
    out.push(segment(step));
    out
}

/// The CPU's model name from `/proc/cpuinfo` (`unknown` elsewhere).
fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find_map(|l| l.strip_prefix("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, m)| m.trim().to_string())
        })
        .unwrap_or_else(|| "unknown".into())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_resume_keeps_the_earlier_launches_and_marks_an_unrecorded_one() {
        let dir = std::env::temp_dir().join(format!("lifelong-prov-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let first = segments(&dir, None);
        assert_eq!(first.len(), 1);
        assert_eq!(first[0]["from_step"], 0);
        assert_eq!(first[0]["commit"], COMMIT);
        assert!(first[0]["kernel"].as_str().unwrap().contains("fingerprint"));
        // No run.json from the first launch: its steps are unrecorded.
        let resumed = segments(&dir, Some(4096));
        assert_eq!(resumed[0], json!({"from_step": 0, "unrecorded": true}));
        assert_eq!(resumed[1]["from_step"], 4096);
        // With it: kept, and a segment that began at or after the resume step is dropped.
        let run_json = json!({"status": lifelong_rundir::RunStatus::Interrupted.as_str(), "provenance": [
            {"from_step": 0, "commit": "a"}, {"from_step": 8192, "commit": "b"}]});
        std::fs::write(dir.join("run.json"), run_json.to_string()).unwrap();
        let resumed = segments(&dir, Some(8192));
        assert_eq!(resumed.len(), 2);
        assert_eq!(resumed[0]["commit"], "a");
        assert_eq!(resumed[1]["from_step"], 8192);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
