//! A run directory whose parts vouch for each other: a resume interrupted at any point is
//! continued by the next to the files of an uninterrupted run, a resume from files that do not
//! belong together is refused before it touches any of them, a run directory removed under a
//! live run is a failed run, and a resume runs as the run was launched. Multi-process over
//! shared memory, ROS off.

mod common;

use common::*;
use std::path::{Path, PathBuf};
use std::process::{Output, Stdio};
use std::time::{Duration, Instant};

/// The files a resumed run must have exactly as the uninterrupted run has them.
const FILES: [&str; 3] = ["metrics.csv", "train.csv", "shifts.csv"];

fn read(run: &Path, file: &str) -> String {
    std::fs::read_to_string(run.join(file)).unwrap_or_else(|e| panic!("{file}: {e}"))
}

fn resume(run: &Path, extra: &[&str]) -> Output {
    lifelong()
        .args(["run", "--resume"])
        .arg(run)
        .args(extra)
        .output()
        .unwrap()
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// Waits for the process of `node` in `run`, then kills it after `delay`; whether it was found
/// and killed before the launcher ended.
fn kill_after(launcher: &mut std::process::Child, run: &Path, node: &str, delay: Duration) -> bool {
    let pattern = format!("node {node} --run-dir {}", run.display());
    let deadline = Instant::now() + Duration::from_secs(60);
    let pid = loop {
        if let Some(pid) = pid_of(&pattern) {
            break pid;
        }
        if launcher.try_wait().unwrap().is_some() || Instant::now() > deadline {
            return false;
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    std::thread::sleep(delay);
    // SAFETY: kill(2) on a node process of the run this test started.
    unsafe { libc::kill(pid, libc::SIGKILL) == 0 }
}

/// How long the CartPole runs of the random kills are, with ROS off.
const CARTPOLE_STEPS: [&str; 3] = ["--steps", "24576", "--no-ros"];

/// How long the CartPole run of the fixed kills is: each of its five resumes is killed within
/// 900 ms and may run about 10,000 steps (debug build, 2 cores) before, so 24,576 steps left the
/// fourth resume so little that it finished before its kill; four times as long leaves every
/// kill a resume still running, on machines up to several times faster.
const CARTPOLE_STEPS_LONG: [&str; 3] = ["--steps", "98304", "--no-ros"];

/// A CartPole PPO config with a checkpoint every 6000 steps (rollout ends at or after: 6144,
/// 12288, 18432, ...) written into `dir`, and the directory of its uninterrupted in-process run
/// with `steps` (the arguments [`CARTPOLE_STEPS`] or [`CARTPOLE_STEPS_LONG`]): the files every
/// interrupted run must end with.
fn cartpole_and_its_uninterrupted_run(dir: &Path, steps: [&str; 3]) -> (PathBuf, PathBuf) {
    let config = dir.join("cartpole.yaml");
    std::fs::write(
        &config,
        "name: cp\nworld: {kind: cartpole}\nalgorithm: ppo\ncheckpoint_interval: 6000\n",
    )
    .unwrap();
    let whole = dir.join("whole");
    run_in_process(&config, &steps, &whole);
    (config, whole.join("cp-ppo-seed1"))
}

#[test]
fn a_resume_killed_early_again_and_again_ends_with_the_files_of_an_uninterrupted_run() {
    // CartPole PPO, a checkpoint every 6000 steps (first rollout end at or after: 6144, 12288,
    // 18432): the env is killed once the checkpoint at 12288 exists, then each resume is
    // killed in its first second, learner, learner again, env, actor, before a last resume
    // runs to the end. train.csv must hold every row once: a resume that rewrote it through a
    // buffer lost the kept rows to a kill before the buffer's first flush.
    let _one = serial();
    let dir = temp_dir("resume-kills");
    let steps = CARTPOLE_STEPS_LONG;
    let (config, whole) = cartpole_and_its_uninterrupted_run(&dir, steps);

    let out = dir.join("killed");
    let mut launcher = lifelong()
        .arg("run")
        .arg(&config)
        .args(steps)
        .arg("--out")
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    track(&launcher);
    let run = out.join("cp-ppo-seed1");
    let deadline = Instant::now() + Duration::from_secs(180);
    while !run.join("checkpoints/learner-12288.ckpt").exists() {
        assert!(Instant::now() < deadline, "no checkpoint at 12288");
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(kill_after(&mut launcher, &run, "env", Duration::ZERO));
    assert!(!launcher.wait().unwrap().success());

    let kills = [
        ("learner", 300),
        ("learner", 900),
        ("env", 500),
        ("actor", 700),
        ("learner", 50),
    ];
    for (node, millis) in kills {
        let mut launcher = lifelong()
            .args(["run", "--resume"])
            .arg(&run)
            .arg("--no-ros")
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        track(&launcher);
        let killed = kill_after(&mut launcher, &run, node, Duration::from_millis(millis));
        let o = launcher.wait_with_output().unwrap();
        assert!(
            killed && !o.status.success(),
            "the resume was to be killed ({node} after {millis} ms): {}",
            String::from_utf8_lossy(&o.stderr)
        );
        // Whatever the kill interrupted, train.csv is whole: a header and complete rows.
        lifelong_rundir::CsvTable::read(&run.join("train.csv")).unwrap();
    }
    let o = resume(&run, &["--no-ros"]);
    assert!(o.status.success(), "{}", text(&o));
    for file in FILES {
        assert_eq!(
            read(&run, file),
            read(&whole, file),
            "{file} of the run resumed after kills differs from the uninterrupted run's"
        );
    }
    // 48 rollouts of 2048; the last one ends the run without an update: 47 rows under the header.
    assert_eq!(read(&whole, "train.csv").lines().count(), 1 + 47);
    let _ = std::fs::remove_dir_all(&dir);
}

/// A finished random-policy run of `seed` with checkpoints every 2048 steps, in-process (the
/// other test resumes multi-process runs), its newest checkpoint (at the end) removed so that
/// it resumes from the one at 6144.
fn resumable_run(dir: &Path, config: &Path, seed: u64) -> PathBuf {
    let out = dir.join(format!("seed{seed}"));
    let o = lifelong()
        .arg("run")
        .arg(config)
        .args([
            "--steps",
            "8192",
            "--no-ros",
            "--in-process",
            "--seed",
            &seed.to_string(),
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let run = only_run_dir(&out);
    std::fs::remove_file(run.join("checkpoints/learner-8192.ckpt")).unwrap();
    run
}

#[test]
fn a_resume_from_files_that_do_not_belong_together_is_refused_naming_the_file_and_field() {
    let _one = serial();
    let dir = temp_dir("resume-mixed");
    let config = write_config(&dir, "checkpoint_interval: 2048");
    let run = resumable_run(&dir, &config, 1);
    let other = resumable_run(&dir, &config, 2);
    let finished: Vec<String> = FILES.iter().map(|f| read(&run, f)).collect();
    let snapshot = || {
        [
            "actions.u8",
            "metrics.csv",
            "train.csv",
            "config.resolved.json",
        ]
        .map(|f| std::fs::read(run.join(f)).unwrap())
    };
    let before = snapshot();
    let ckpt = |run: &Path, step: u64| run.join(format!("checkpoints/learner-{step}.ckpt"));
    let refused = |case: &str, expected: &str| {
        let o = resume(&run, &["--no-ros"]);
        let said = text(&o);
        assert_eq!(o.status.code(), Some(1), "{case}: {said}");
        assert!(
            said.contains(expected),
            "{case}: expected {expected:?} in {said}"
        );
        assert!(
            said.contains("refusing to resume: the run directory's files do not belong together"),
            "{case}: {said}"
        );
    };

    // One action byte changed before the checkpoint's step (a valid action, so the replay
    // would act it without complaint).
    let actions = run.join("actions.u8");
    let mut bytes = std::fs::read(&actions).unwrap();
    bytes[100] = (bytes[100] + 1) % 3;
    std::fs::write(&actions, &bytes).unwrap();
    refused(
        "an action flipped",
        "actions.u8: its first 6144 actions are not those the checkpoint learner-6144.ckpt was written after",
    );
    std::fs::write(&actions, &before[0]).unwrap();

    // Another seed's checkpoint of the same step copied in.
    let own = std::fs::read(ckpt(&run, 6144)).unwrap();
    std::fs::copy(ckpt(&other, 6144), ckpt(&run, 6144)).unwrap();
    refused(
        "seed 2's checkpoint",
        "config.resolved.json: run.seed is 1, but the checkpoint learner-6144.ckpt was written by a run with 2",
    );
    // The run's own checkpoint of an earlier step under this name (a swap).
    let fresh = dir.join("fresh");
    std::fs::create_dir_all(&fresh).unwrap();
    let early = {
        let o = lifelong()
            .arg("run")
            .arg(&config)
            .args(["--steps", "4096", "--no-ros", "--out"])
            .arg(&fresh)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", text(&o));
        std::fs::read(ckpt(&only_run_dir(&fresh), 4096)).unwrap()
    };
    std::fs::write(ckpt(&run, 6144), &early).unwrap();
    refused(
        "a checkpoint renamed",
        "learner-6144.ckpt: holds the learner at step 4096, not at the step 6144 its name says",
    );
    std::fs::write(ckpt(&run, 6144), &own).unwrap();

    // config.resolved.json edited: the seed, and a setting.
    let resolved = run.join("config.resolved.json");
    let original = String::from_utf8(before[3].clone()).unwrap();
    for (from, to, expected) in [
        (
            "\"seed\": 1,",
            "\"seed\": 2,",
            "config.resolved.json: run.seed is 2, but the checkpoint learner-6144.ckpt was written by a run with 1",
        ),
        (
            "\"metrics_interval\": 1000",
            "\"metrics_interval\": 500",
            "config.resolved.json: metrics_interval is 500, but the run learned under 1000",
        ),
    ] {
        assert!(original.contains(from), "{from} not in {original}");
        std::fs::write(&resolved, original.replacen(from, to, 1)).unwrap();
        refused(&format!("{from} edited"), expected);
        std::fs::write(&resolved, &original).unwrap();
    }
    assert!(
        before == snapshot(),
        "a refused resume changed the run's files"
    );

    // A --no-ros run resumes with ROS off without being told, and not on another domain.
    let o = resume(&run, &["--domain", "7"]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(
        text(&o).contains("--domain 7: this run ran with ROS off (--no-ros"),
        "{}",
        text(&o)
    );
    // Everything whole again: the resume goes on, with ROS off as the run was launched, to
    // the files of the finished run.
    let o = resume(&run, &[]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("ROS off"), "{}", text(&o));
    for (file, was) in FILES.iter().zip(&finished) {
        assert_eq!(&read(&run, file), was, "{file} of the resumed run");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_run_whose_directory_is_removed_while_it_runs_fails_and_writes_nothing_there() {
    let _one = serial();
    let dir = temp_dir("removed");
    let config = write_config(&dir, "checkpoint_interval: 2048");
    let out = dir.join("runs");
    let launcher = start_endless_run(&config, &out, true);
    let (run, prefix) = wait_until_under_way(&out);
    std::fs::remove_dir_all(&run).unwrap();
    let o = launcher.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("was removed or replaced while the run went on"),
        "{stderr}"
    );
    assert!(!stderr.contains("finished"), "{stderr}");
    assert!(
        !run.join("run.json").exists(),
        "run.json written into a directory that is not the run's"
    );
    assert_nothing_left(&run, &prefix);
    let _ = std::fs::remove_dir_all(&dir);
}

/// A small random-number generator for the kill points (splitmix64), seeded from
/// `LIFELONG_KILL_SEED` or the clock; the seed is in every failure's message, so a failing
/// sequence of kills can be replayed.
struct KillPoints(u64);

impl KillPoints {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
}

#[test]
fn kills_at_random_points_of_a_run_and_its_resumes_end_with_the_files_of_an_uninterrupted_run() {
    // The property behind the fixed cases above: whatever node is killed and whenever, during
    // the run or during any resume, `--resume` (or, killed before the first checkpoint, a fresh
    // start) ends with the uninterrupted run's files. Four kills a sequence, two sequences.
    let _one = serial();
    let seed = std::env::var("LIFELONG_KILL_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| {
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .unwrap()
                .as_nanos() as u64
        });
    let mut points = KillPoints(seed);
    let dir = temp_dir("random-kills");
    let steps = CARTPOLE_STEPS;
    let (config, whole) = cartpole_and_its_uninterrupted_run(&dir, steps);
    const NODES: [&str; 4] = ["env", "actor", "learner", "shift_scheduler"];
    for sequence in 0..2 {
        let out = dir.join(format!("killed{sequence}"));
        let run = out.join("cp-ppo-seed1");
        let mut history = Vec::new();
        let mut fresh = true;
        for _ in 0..4 {
            let node = NODES[points.below(NODES.len() as u64) as usize];
            let millis = points.below(4000);
            let mut command = lifelong();
            if fresh {
                command.arg("run").arg(&config).args(steps).arg("--force");
                command.arg("--out").arg(&out);
            } else {
                command.args(["run", "--resume"]).arg(&run).arg("--no-ros");
            }
            let mut launcher = command
                .stdout(Stdio::null())
                .stderr(Stdio::piped())
                .spawn()
                .unwrap();
            track(&launcher);
            let killed = kill_after(&mut launcher, &run, node, Duration::from_millis(millis));
            let o = launcher.wait_with_output().unwrap();
            history.push(format!(
                "{node} after {millis} ms: killed {killed}, exit {:?}",
                o.status.code()
            ));
            if o.status.success() {
                // It finished before the kill: nothing left to interrupt.
                break;
            }
            // Whatever the kill interrupted, train.csv is whole where it exists.
            if run.join("train.csv").exists() {
                lifelong_rundir::CsvTable::read(&run.join("train.csv"))
                    .unwrap_or_else(|e| panic!("seed {seed}, {history:?}: train.csv damaged: {e}"));
            }
            fresh = lifelong_rundir::checkpoints::checkpoint_steps(&run).is_empty();
        }
        eprintln!("seed {seed}, sequence {sequence}: {history:?}");
        let finished = std::fs::read_to_string(run.join("run.json"))
            .is_ok_and(|t| t.contains("\"status\": \"finished\""));
        if !finished {
            let o = if fresh {
                let mut command = lifelong();
                command.arg("run").arg(&config).args(steps).arg("--force");
                command.arg("--out").arg(&out).output().unwrap()
            } else {
                resume(&run, &["--no-ros"])
            };
            let said = text(&o);
            assert!(
                o.status.success() || said.contains("is complete (24576 steps): nothing to resume"),
                "seed {seed}, kills {history:?}: the last resume failed: {said}"
            );
        }
        for file in FILES {
            assert_eq!(
                read(&run, file),
                read(&whole, file),
                "seed {seed}, kills {history:?}: {file} differs from the uninterrupted run's \
                 (LIFELONG_KILL_SEED={seed} replays this sequence)"
            );
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}
