//! A shift scheduler that dies at the worst instant for an injected shift: the environment has
//! accepted the command, and the scheduler has neither logged it in `commands.csv` nor answered
//! (the fault point `scheduler_accepted_unlogged`, which dies by SIGKILL there). The run then
//! ends naming the scheduler, and its files tell the truth whichever way the shift went: a shift
//! that took effect is in `shifts.csv`, so `--resume` refuses the run; one that had not taken
//! effect is in no file and in no logged step, so the resumed run is the run it was never sent
//! to, byte for byte.
//! Opens DDS: runs in the test namespace (scripts/test.sh); domain 78 is this file's.

mod common;

use common::{assert_nothing_left, lifelong, serial, temp_dir, track, wait_until_under_way};
use std::path::{Path, PathBuf};
use std::process::{Child, Output, Stdio};
use std::time::{Duration, Instant};

const NS: &str = "/inject_faults/seed1";
const DOMAIN: &str = "78";

fn write_config(dir: &Path) -> PathBuf {
    let path = dir.join("inject.yaml");
    std::fs::write(
        &path,
        format!(
            "name: inject\nworld: {{kind: jellybean}}\nshifts:\n  - kind: reward_inversion\n    schedule: {{kind: toggle, period: 12288}}\nalgorithm: random\ncheckpoint_interval: 2048\nros: {{namespace: {NS}}}\n"
        ),
    )
    .unwrap();
    path
}

/// A multi-process run of `steps` with ROS on, its scheduler armed to die after the env's
/// acceptance of an injected shift.
fn start_armed(config: &Path, out: &Path, steps: u64) -> Child {
    let launcher = lifelong()
        .env(
            lifelong_graph::fault::VARIABLE,
            lifelong_graph::fault::SCHEDULER_ACCEPTED_UNLOGGED,
        )
        .env("RUST_LOG", "warn,rustdds=off")
        .arg("run")
        .arg(config)
        .args(["--steps", &steps.to_string(), "--domain", DOMAIN, "--out"])
        .arg(out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    track(&launcher);
    launcher
}

/// `lifelong inject gw_swap --at AT` while the armed run goes on: the env accepts the shift,
/// the scheduler dies before it logs or answers, and the launcher ends the run. Returns the
/// launcher's output; the injector, which can get no answer, is stopped and must not have
/// printed one.
fn inject_into_armed(launcher: Child, at: u64) -> Output {
    let mut injector = lifelong()
        .env("RUST_LOG", "warn,rustdds=off")
        .args(["inject", "gw_swap", "--ns", NS, "--domain", DOMAIN])
        .args([
            "--at",
            &at.to_string(),
            "--id",
            "doomed",
            "--timeout",
            "120",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut launcher = launcher;
    let deadline = Instant::now() + Duration::from_secs(120);
    while launcher.try_wait().unwrap().is_none() {
        assert!(
            Instant::now() < deadline,
            "the run did not end: the injection did not reach it"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let _ = injector.kill();
    let said = injector.wait_with_output().unwrap();
    let said = String::from_utf8_lossy(&said.stdout) + String::from_utf8_lossy(&said.stderr);
    assert!(!said.contains("accepted"), "{said}");
    launcher.wait_with_output().unwrap()
}

/// The launcher ended the run because the scheduler was killed, and the scheduler's log holds
/// its header and nothing else.
fn assert_ended_by_the_scheduler(launcher: Output, run: &Path) {
    let stderr = String::from_utf8_lossy(&launcher.stderr);
    assert_eq!(launcher.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("node shift_scheduler killed by signal 9 (SIGKILL): stopping the run"),
        "{stderr}"
    );
    let commands = std::fs::read_to_string(run.join("commands.csv")).unwrap();
    assert_eq!(commands.lines().count(), 1, "{commands}");
}

fn injected_rows(run: &Path) -> Vec<String> {
    std::fs::read_to_string(run.join("shifts.csv"))
        .unwrap()
        .lines()
        .filter(|l| l.contains(",injected,"))
        .map(str::to_owned)
        .collect()
}

fn resume(run: &Path) -> Output {
    lifelong()
        .args(["run", "--no-ros", "--resume"])
        .arg(run)
        .output()
        .unwrap()
}

const FILES: [&str; 5] = [
    "actions.u8",
    "metrics.csv",
    "shifts.csv",
    "changepoints.csv",
    "detector_signals.csv",
];

fn snapshot(run: &Path) -> Vec<Option<Vec<u8>>> {
    FILES.map(|f| std::fs::read(run.join(f)).ok()).to_vec()
}

#[test]
fn a_shift_that_took_effect_before_the_scheduler_died_unlogged_is_refused_on_resume() {
    let _one = serial();
    let dir = temp_dir("inject-took-effect");
    let config = write_config(&dir);
    let out = dir.join("runs");
    let launcher = start_armed(&config, &out, 100_000_000);
    let (run, prefix) = wait_until_under_way(&out);
    // As soon as possible: the env applies it at its next step, within microseconds of its
    // acceptance, long before the launcher stops it for the dead scheduler.
    assert_ended_by_the_scheduler(inject_into_armed(launcher, 0), &run);
    assert_nothing_left(&run, &prefix);
    let rows = injected_rows(&run);
    assert_eq!(rows.len(), 1, "{rows:?}");
    assert!(rows[0].ends_with(",gw_swap,1,injected,doomed"), "{rows:?}");

    let before = snapshot(&run);
    // Bounded: a resume that wrongly went on would run the endless run on forever.
    let mut resuming = lifelong()
        .args(["run", "--no-ros", "--resume"])
        .arg(&run)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    track(&resuming);
    let deadline = Instant::now() + Duration::from_secs(60);
    while resuming.try_wait().unwrap().is_none() {
        if Instant::now() > deadline {
            let _ = resuming.kill();
            panic!("the resume went on: it did not refuse the run");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let o = resuming.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("had shifts injected while it ran: resuming such a run is not supported"),
        "{stderr}"
    );
    assert!(
        before == snapshot(&run),
        "a refused resume changed the files"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_shift_accepted_for_later_whose_scheduler_died_unlogged_resumes_as_if_never_sent() {
    let _one = serial();
    let dir = temp_dir("inject-never-took-effect");
    let config = write_config(&dir);
    const STEPS: u64 = 150_000;
    const AT: u64 = 140_000;
    let out = dir.join("runs");
    let launcher = start_armed(&config, &out, STEPS);
    let (run, prefix) = wait_until_under_way(&out);
    assert_ended_by_the_scheduler(inject_into_armed(launcher, AT), &run);
    assert_nothing_left(&run, &prefix);
    // Stopped long before step AT: the shift is in no file.
    assert_eq!(injected_rows(&run), Vec::<String>::new());

    let o = resume(&run);
    assert!(
        o.status.success(),
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    // The same run, never sent anything.
    let clean_out = dir.join("clean");
    let o = lifelong()
        .arg("run")
        .arg(&config)
        .args(["--steps", &STEPS.to_string(), "--no-ros", "--out"])
        .arg(&clean_out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let clean = common::only_run_dir(&clean_out);
    for (file, (resumed, never_sent)) in FILES
        .iter()
        .zip(snapshot(&run).into_iter().zip(snapshot(&clean)))
    {
        assert!(resumed.is_some(), "{file} missing");
        assert!(
            resumed == never_sent,
            "{file} of the resumed run differs from the run never sent the shift"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
