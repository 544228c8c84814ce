//! Live parameters end to end: `lifelong param set` turns a running PPO+ICM run's entropy
//! coefficient and detector threshold over ROS 2, each change is logged once with the step it
//! took effect at, and a run resumed from a checkpoint before or after the changes ends with the
//! uninterrupted run's files because it applies the logged changes again at the same steps.
//! Opens DDS: runs in the test namespace (scripts/test.sh); domain 77 is this file's.

mod common;

use common::{lifelong, serial, temp_dir};
use lifelong_rundir::checkpoints::{checkpoint_path, checkpoint_steps};
use std::path::Path;

const NS: &str = "/live_params/seed1";
const STEPS: u64 = 20480;

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let target = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &target);
        } else {
            std::fs::copy(e.path(), target).unwrap();
        }
    }
}

/// A copy of `run` as a run killed before its checkpoint at `before` was written leaves it:
/// the checkpoints from `before` on are gone (the resume cuts the logs back itself). Returns
/// the copy and the step it resumes from.
fn killed_before(run: &Path, before: u64, to: &Path) -> (std::path::PathBuf, u64) {
    copy_dir(run, to);
    for step in checkpoint_steps(to) {
        if step >= before {
            std::fs::remove_file(checkpoint_path(to, step)).unwrap();
        }
    }
    let from = *checkpoint_steps(to).last().expect("a checkpoint before");
    (to.to_path_buf(), from)
}

fn resume(run: &Path) {
    let o = lifelong()
        .args(["run", "--no-ros", "--resume"])
        .arg(run)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
}

const COMPARED: [&str; 8] = [
    "actions.u8",
    "metrics.csv",
    "train.csv",
    "detector_signals.csv",
    "changepoints.csv",
    "curiosity.csv",
    "shifts.csv",
    "params.csv",
];

fn differing(a: &Path, b: &Path) -> Vec<&'static str> {
    COMPARED
        .into_iter()
        .filter(|f| std::fs::read(a.join(f)).ok() != std::fs::read(b.join(f)).ok())
        .collect()
}

/// The binary with RustDDS's discovery warnings off, as it has them by default.
fn quiet() -> std::process::Command {
    let mut c = lifelong();
    c.env("RUST_LOG", "warn,rustdds=off");
    c
}

fn param(node: &str, name: &str, value: &str) -> std::process::Output {
    quiet()
        .args(["param", "set", &format!("{NS}/{node}"), name, value])
        .args(["--domain", "77", "--timeout", "60"])
        .output()
        .unwrap()
}

#[test]
fn live_changes_are_logged_once_and_a_resumed_run_applies_them_at_the_same_steps() {
    let _one = serial();
    let dir = temp_dir("live-params");
    let config = dir.join("live.yaml");
    std::fs::write(
        &config,
        format!(
            "name: live\nworld: {{kind: jellybean}}\nshifts:\n  - kind: reward_inversion\n    schedule: {{kind: toggle, period: 6000}}\nalgorithm: {{preset: ppo_icm, label: ppo, curiosity: {{epochs: 1}}}}\ncheckpoint_interval: 4096\nros: {{namespace: {NS}}}\n"
        ),
    )
    .unwrap();
    let out = dir.join("runs");
    let log_path = dir.join("run.log");
    let mut launcher = quiet()
        .arg("run")
        .arg(&config)
        .args(["--steps", &STEPS.to_string(), "--domain", "77", "--out"])
        .arg(&out)
        .stdout(std::process::Stdio::null())
        .stderr(std::fs::File::create(&log_path).unwrap())
        .spawn()
        .unwrap();
    let run_log = || std::fs::read_to_string(&log_path).unwrap_or_default();

    let taken = param("learner", "algorithm.ent_coef", "0.05");
    let taken_stdout = String::from_utf8_lossy(&taken.stdout);
    assert!(
        taken.status.success() && taken_stdout.contains("Set parameter successful"),
        "{taken_stdout}{}\nthe run's log:\n{}",
        String::from_utf8_lossy(&taken.stderr),
        run_log()
    );
    let described = quiet()
        .args([
            "param",
            "describe",
            &format!("{NS}/learner"),
            "algorithm.ent_coef",
        ])
        .args(["--domain", "77", "--timeout", "60"])
        .output()
        .unwrap();
    let described_stdout = String::from_utf8_lossy(&described.stdout);
    assert!(described.status.success(), "{described_stdout}");
    assert!(
        described_stdout.starts_with("Parameter name: algorithm.ent_coef\n  Type: double\n  Description: PPO's entropy coefficient")
            && described_stdout.ends_with("  Constraints:\n    Additional constraints: a number in [0, 10]\n"),
        "{described_stdout}"
    );
    let refused = param("learner", "algorithm.ent_coef", "-1");
    let refused_stdout = String::from_utf8_lossy(&refused.stdout);
    assert_eq!(refused.status.code(), Some(2), "{refused_stdout}");
    assert!(
        refused_stdout.contains(
            "Setting parameter failed: algorithm.ent_coef: found -1: expected a number in [0, 10]"
        ),
        "{refused_stdout}"
    );
    // Finite but absurd: accepted once, it made every loss NaN from the next update on.
    let absurd = param("learner", "algorithm.ent_coef", "1e308");
    let absurd_stdout = String::from_utf8_lossy(&absurd.stdout);
    assert_eq!(absurd.status.code(), Some(2), "{absurd_stdout}");
    assert!(
        absurd_stdout.contains("found 1e308: expected a number in [0, 10]"),
        "{absurd_stdout}"
    );
    assert!(
        param("curiosity", "changepoint.threshold", "3")
            .status
            .success()
    );
    // The first two changes land at a rollout boundary once the services answered, wherever
    // the run is by then (later on a loaded machine). The third is sent once the first
    // checkpoint after both is written, so a resume from that checkpoint holds the first two and
    // has to apply the third again at its logged step.
    let run = out.join("live-ppo-seed1");
    let params_csv = run.join("params.csv");
    let logged = || -> Vec<u64> {
        std::fs::read_to_string(&params_csv)
            .unwrap_or_default()
            .lines()
            .skip(1)
            .filter_map(|l| l.split(',').next()?.parse().ok())
            .collect()
    };
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(240);
    let wait_for = |what: &str, done: &dyn Fn() -> bool| {
        while !done() {
            assert!(
                std::time::Instant::now() < deadline,
                "{what} within 240 s: {}",
                run_log()
            );
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
    };
    wait_for("two changes logged", &|| logged().len() >= 2);
    let first_changes = logged()[..2].iter().copied().max().unwrap();
    let checkpoint_after = (first_changes / 4096 + 1) * 4096;
    assert!(
        checkpoint_after + 2048 < STEPS,
        "the first changes took effect at step {first_changes}, too late in a run of {STEPS} steps for a third: {}",
        run_log()
    );
    wait_for(&format!("a checkpoint at {checkpoint_after}"), &|| {
        checkpoint_steps(&run).contains(&checkpoint_after)
    });
    assert!(
        param("learner", "algorithm.ent_coef", "0.02")
            .status
            .success()
    );
    // The run as it is once that change is logged: a run killed then resumes from a checkpoint
    // at or before the change, which it has to apply again, at its logged step.
    wait_for("a third change logged", &|| logged().len() >= 3);
    let snapshot = dir.join("under-way");
    copy_dir(&run, &snapshot);
    let done = launcher.wait().unwrap();
    assert!(done.success(), "the run failed: {}", run_log());

    // One row per change taken, none for the refused value or the config's own values; the two
    // first changes may come in either order.
    let log = std::fs::read_to_string(run.join("params.csv")).unwrap();
    let rows: Vec<Vec<&str>> = log
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    let mut changed: Vec<(&str, &str, &str, &str)> =
        rows.iter().map(|r| (r[1], r[2], r[3], r[4])).collect();
    assert_eq!(changed.len(), 3, "{log}");
    changed[..2].sort();
    assert_eq!(
        changed,
        [
            ("curiosity", "changepoint.threshold", "10", "3"),
            ("learner", "algorithm.ent_coef", "0", "0.05"),
            ("learner", "algorithm.ent_coef", "0.05", "0.02"),
        ],
        "{log}"
    );
    let steps: Vec<u64> = rows.iter().map(|r| r[0].parse().unwrap()).collect();
    // Each taken at a rollout boundary of PPO's 2048 steps; the last one once the checkpoint at
    // 8192 was written, and before the run's last rollout.
    assert!(steps.iter().all(|s| s % 2048 == 0), "{log}");
    let last_change = steps[2];
    assert!((checkpoint_after..STEPS).contains(&last_change), "{log}");

    // Killed before the last change took effect (resumed from the last checkpoint at or before
    // it, which holds the first two), and killed before the end (resumed from the last
    // checkpoint): the resumed run's files equal the uninterrupted run's.
    let (early, from) = killed_before(&snapshot, last_change + 1, &dir.join("killed-early"));
    assert!(
        from <= last_change && from > first_changes,
        "from {from}: {log}"
    );
    let (late, _) = killed_before(&run, STEPS, &dir.join("killed-late"));
    for copy in [&early, &late] {
        resume(copy);
        assert_eq!(
            differing(&run, copy),
            Vec::<&str>::new(),
            "{} resumed, {log}",
            copy.display()
        );
    }
    // Without the log the same resume learns and detects otherwise: the replay of the changes
    // is what made the files equal.
    let (forgetful, _) = killed_before(&snapshot, last_change + 1, &dir.join("without-log"));
    std::fs::remove_file(forgetful.join("params.csv")).unwrap();
    resume(&forgetful);
    let differ = differing(&run, &forgetful);
    assert!(
        differ.contains(&"train.csv") && differ.contains(&"detector_signals.csv"),
        "{differ:?}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
