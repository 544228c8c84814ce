//! The fault suite: what a run does when its parts are killed, stopped, collided with or find
//! their files damaged. Each case checks the exit status, the node named, that no process or
//! shared-memory file is left, and that the files are whole or refused, never silently wrong.
//! Multi-process over shared memory, ROS off (the interop scripts flood the inject topic).

mod common;

use common::*;
use std::path::Path;
use std::time::{Duration, Instant};

fn run_json(run: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(run.join("run.json")).unwrap()).unwrap()
}

/// Every CSV of the run directory begins with its header line, however the run ended.
fn assert_csvs_have_headers(run: &Path) {
    for entry in std::fs::read_dir(run).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "csv") {
            let text = std::fs::read_to_string(&path).unwrap();
            let header = text.lines().next().unwrap_or("");
            assert!(
                !header.is_empty() && !header.starts_with(|c: char| c.is_ascii_digit()),
                "{} has no header: {text:.80}",
                path.display()
            );
        }
    }
}

/// A delay in [0, 1.5) s that differs from one case (and one test run) to the next, so the kill
/// lands at different points of the rollout cycle.
fn some_delay(case: usize) -> Duration {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .subsec_nanos() as u64;
    Duration::from_millis((nanos / 1000 + case as u64 * 397) % 1500)
}

#[test]
fn killing_any_node_at_any_point_ends_the_run_naming_it_and_leaves_nothing_behind() {
    let _one = serial();
    let dir = temp_dir("kill-each");
    let config = write_config(&dir, "");
    for (case, node) in ["env", "shift_scheduler", "actor", "learner", "curiosity"]
        .into_iter()
        .enumerate()
    {
        let out = dir.join(node);
        let launcher = start_endless_run(&config, &out, true);
        let (run, prefix) = wait_until_under_way(&out);
        std::thread::sleep(some_delay(case));
        let pid = pid_of(&format!("node {node} --run-dir {}", run.display()))
            .unwrap_or_else(|| panic!("the {node} process"));
        // SAFETY: kill(2) on a node process of the run we started.
        assert_eq!(unsafe { libc::kill(pid, libc::SIGKILL) }, 0);
        let o = launcher.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{node}: {stderr}");
        assert!(
            stderr.contains(&format!(
                "node {node} killed by signal 9 (SIGKILL): stopping the run"
            )),
            "{node}: {stderr}"
        );
        assert!(stderr.contains("run failed; its files are in"), "{stderr}");
        let status = run_json(&run);
        assert_eq!(status["status"], "failed", "{node}");
        assert_eq!(status["failures"][0]["node"], node, "{status}");
        assert_nothing_left(&run, &prefix);
        assert_csvs_have_headers(&run);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_node_stopped_past_the_patience_is_named_not_the_node_that_waited_for_it() {
    let _one = serial();
    let dir = temp_dir("sigstop");
    let config = write_config(&dir, "");
    let out = dir.join("runs");
    let launcher = start_run_with(&config, &out, true, &["--patience", "3"]);
    let (run, prefix) = wait_until_under_way(&out);
    let actor = pid_of(&format!("node actor --run-dir {}", run.display())).expect("the actor");
    // SAFETY: kill(2) on the actor process of the run we started.
    assert_eq!(unsafe { libc::kill(actor, libc::SIGSTOP) }, 0);
    let started = Instant::now();
    let o = launcher.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    assert!(
        started.elapsed() < Duration::from_secs(30),
        "took {:?}",
        started.elapsed()
    );
    assert!(
        stderr.contains("node actor is stopped (SIGSTOP or a debugger), so node"),
        "{stderr}"
    );
    let status = run_json(&run);
    assert_eq!(status["failures"][0]["node"], "actor", "{status}");
    assert!(
        status["failures"][0]["error"]
            .as_str()
            .unwrap()
            .starts_with("was stopped (SIGSTOP) past the patience"),
        "{status}"
    );
    assert_nothing_left(&run, &prefix);
    assert_csvs_have_headers(&run);
    let _ = std::fs::remove_dir_all(&dir);
}

/// The pids of a run's launcher and its node processes.
fn run_processes(launcher: u32, run: &Path) -> Vec<i32> {
    let mut pids = vec![launcher as i32];
    for node in ["env", "actor", "learner", "curiosity", "shift_scheduler"] {
        pids.extend(pid_of(&format!("node {node} --run-dir {}", run.display())));
    }
    pids
}

fn train_rows(run: &Path) -> usize {
    std::fs::read_to_string(run.join("train.csv"))
        .map(|t| t.lines().count())
        .unwrap_or(0)
}

#[test]
fn a_run_stopped_and_continued_as_a_whole_goes_on_where_it_was() {
    // A laptop put to sleep, `kill -STOP` of a job, a debugger on every process: stopped for
    // longer than the patience (10 s; 3 s would fail a loaded CI machine's rollouts on their
    // own) and continued, the graph goes on. Linux wakes the waits
    // of a stopped process with EINTR on SIGCONT (signal(7)); iceoryx2 reports that as an
    // interrupt, which is not a failure.
    let _one = serial();
    let dir = temp_dir("stop-continue");
    // Checkpoints (and so train.csv flushes) every 4 rollouts: progress shows in the file soon.
    let config = write_config(&dir, "checkpoint_interval: 8192");
    let out = dir.join("runs");
    let launcher = start_run_with(&config, &out, true, &["--patience", "10"]);
    let (run, prefix) = wait_until_under_way(&out);
    let pids = run_processes(launcher.id(), &run);
    assert_eq!(pids.len(), 6, "launcher and five nodes: {pids:?}");
    for &pid in &pids {
        // SAFETY: kill(2) on the processes of the run we started.
        assert_eq!(unsafe { libc::kill(pid, libc::SIGSTOP) }, 0);
    }
    std::thread::sleep(Duration::from_secs(12));
    let rows_while_stopped = train_rows(&run);
    for &pid in &pids {
        // SAFETY: as above.
        assert_eq!(unsafe { libc::kill(pid, libc::SIGCONT) }, 0);
    }
    let deadline = Instant::now() + Duration::from_secs(30);
    while train_rows(&run) <= rows_while_stopped + 2 {
        assert!(
            Instant::now() < deadline,
            "no progress after SIGCONT: {} train rows",
            train_rows(&run)
        );
        std::thread::sleep(Duration::from_millis(200));
    }
    // SAFETY: as above.
    assert_eq!(
        unsafe { libc::kill(launcher.id() as i32, libc::SIGTERM) },
        0
    );
    let o = launcher.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(130), "{stderr}");
    assert_eq!(run_json(&run)["status"], "interrupted", "{stderr}");
    assert_nothing_left(&run, &prefix);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_second_launcher_on_a_live_run_directory_is_refused_even_with_force() {
    let _one = serial();
    let dir = temp_dir("collide");
    let config = write_config(&dir, "");
    let out = dir.join("runs");
    let first = start_endless_run(&config, &out, true);
    let (run, prefix) = wait_until_under_way(&out);
    let refused = |args: &[&str]| {
        let o = lifelong()
            .arg("run")
            .args(args)
            .args(["--no-ros", "--steps", "2048"])
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&o.stderr).into_owned();
        assert_eq!(o.status.code(), Some(1), "{args:?}: {stderr}");
        assert!(
            stderr.contains(&format!(
                "{} is in use by a run that is still going (lifelong run, pid {}",
                run.display(),
                first.id()
            )),
            "{args:?}: {stderr}"
        );
    };
    let (config_arg, out_arg) = (config.to_str().unwrap(), out.to_str().unwrap());
    refused(&[config_arg, "--out", out_arg, "--force"]);
    let o = lifelong()
        .args(["run", "--resume", run.to_str().unwrap(), "--no-ros"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("is in use by a run that is still going"),
        "{stderr}"
    );
    // The first run goes on, its files untouched, and ends as it should when told to. (Its
    // shifts reach shifts.csv row by row, every 8192 or 12288 steps.)
    let rows = |run: &Path| {
        std::fs::read_to_string(run.join("shifts.csv"))
            .map(|t| t.lines().count())
            .unwrap_or(0)
    };
    let before = rows(&run);
    let deadline = Instant::now() + Duration::from_secs(30);
    while rows(&run) <= before {
        assert!(Instant::now() < deadline, "the first run stopped");
        std::thread::sleep(Duration::from_millis(100));
    }
    // SAFETY: kill(2) on the launcher we spawned: what Ctrl-C sends.
    assert_eq!(unsafe { libc::kill(first.id() as i32, libc::SIGINT) }, 0);
    let o = first.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(130), "{o:?}");
    assert_eq!(run_json(&run)["status"], "interrupted");
    assert_nothing_left(&run, &prefix);
    // Once it has ended, --force may replace it.
    let o = lifelong()
        .arg("run")
        .arg(&config)
        .args(["--out", out_arg, "--force", "--no-ros", "--steps", "2048"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_resume_from_damaged_files_refuses_before_it_touches_anything() {
    let _one = serial();
    let dir = temp_dir("damaged");
    let config = write_config(&dir, "checkpoint_interval: 2048");
    let out = dir.join("runs");
    let launcher = start_endless_run(&config, &out, true);
    let (run, _) = wait_until_under_way(&out);
    let deadline = Instant::now() + Duration::from_secs(60);
    while checkpoints_written(&run) < 2 {
        assert!(Instant::now() < deadline, "no checkpoints");
        std::thread::sleep(Duration::from_millis(50));
    }
    let learner = pid_of(&format!("node learner --run-dir {}", run.display())).unwrap();
    // SAFETY: kill(2) on the learner of the run we started.
    assert_eq!(unsafe { libc::kill(learner, libc::SIGKILL) }, 0);
    assert!(!launcher.wait_with_output().unwrap().status.success());
    let snapshot = || {
        ["actions.u8", "metrics.csv", "train.csv", "shifts.csv"]
            .map(|f| std::fs::read(run.join(f)).unwrap())
    };
    let before = snapshot();
    let resume = || {
        let o = lifelong()
            .args(["run", "--resume", run.to_str().unwrap(), "--no-ros"])
            .output()
            .unwrap();
        (
            o.status.code(),
            String::from_utf8_lossy(&o.stderr).into_owned(),
        )
    };

    // A commands.csv that cannot be read (a row cut in two): the resume cannot tell whether a
    // shift was injected, so it refuses, naming the file and line.
    let commands = run.join("commands.csv");
    let kept = std::fs::read(&commands).unwrap();
    std::fs::write(&commands, [&kept[..], b"rot,rotation,0\n"].concat()).unwrap();
    let (code, stderr) = resume();
    assert_eq!(code, Some(1), "{stderr}");
    assert!(
        stderr.contains("commands.csv: line 2: 3 fields, expected 7"),
        "{stderr}"
    );
    std::fs::write(&commands, &kept).unwrap();
    assert!(
        before == snapshot(),
        "a refused resume changed the run's files"
    );

    // What the resumed nodes keep, damaged: train.csv with a row cut short, params.csv with a
    // value that is no number. Refused before any node starts, so the files the env replays
    // are not rewritten either.
    for (file, damage, said) in [
        ("train.csv", &b"1,2\n"[..], "train.csv: line "),
        (
            "params.csv",
            &b"step,node,parameter,old_value,new_value\n4096,learner,algorithm.ent_coef,0,lots\n"[..],
            "params.csv: line 2",
        ),
    ] {
        let path = run.join(file);
        let kept = std::fs::read(&path).ok();
        let damaged = match (&kept, file) {
            (Some(k), "train.csv") => [&k[..], damage].concat(),
            _ => damage.to_vec(),
        };
        std::fs::write(&path, damaged).unwrap();
        let (code, stderr) = resume();
        assert_eq!(code, Some(1), "{file}: {stderr}");
        assert!(stderr.contains(said), "{file}: {stderr}");
        match kept {
            Some(k) => std::fs::write(&path, k).unwrap(),
            None => std::fs::remove_file(&path).unwrap(),
        }
        assert!(
            before == snapshot(),
            "a refused resume changed the run's files ({file})"
        );
    }

    // A config.resolved.json cut short: refused, naming the file.
    let resolved = run.join("config.resolved.json");
    let kept = std::fs::read(&resolved).unwrap();
    std::fs::write(&resolved, &kept[..kept.len() / 2]).unwrap();
    let (code, stderr) = resume();
    assert_eq!(code, Some(1), "{stderr}");
    assert!(
        stderr.contains("config.resolved.json: not JSON"),
        "{stderr}"
    );
    std::fs::write(&resolved, &kept).unwrap();
    assert!(
        before == snapshot(),
        "a refused resume changed the run's files"
    );

    let _ = std::fs::remove_dir_all(&dir);
}

/// How many checkpoints the learner of `run` has written.
fn checkpoints_written(run: &Path) -> usize {
    std::fs::read_dir(run.join("checkpoints"))
        .map(|d| {
            d.filter(|e| {
                e.as_ref()
                    .is_ok_and(|e| e.file_name().to_string_lossy().ends_with(".ckpt"))
            })
            .count()
        })
        .unwrap_or(0)
}
