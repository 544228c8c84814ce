//! Strangers on the domain are not believed. On plain DDS any participant may write on a run's
//! topics: a stranger's `CommandResult` once made `lifelong inject` print "accepted" for a
//! command the scheduler had rejected, its `Progress` and `Changepoint` took over the launcher's
//! bar and went into ros.mcap as the run's own, and one fake `shift/schedule` kept every new run
//! off the namespace. Now the run's readers take what the run's own participants wrote (each node
//! process announces its participant on its pipe to the launcher), `inject` believes only the
//! participant that publishes the run's schedule, and a schedule with no run's progress beside it
//! blocks nothing. A launcher that cannot read for a while (SIGSTOP) gets a recording that lacks
//! messages, and says how many, per topic, against the files that log one row per message.
//! Opens DDS: runs in the test namespace (scripts/test.sh); domains 96 and 97 are this file's.

mod common;

use common::{lifelong, serial, temp_dir, track, wait_until_under_way, write_config};
use lifelong_bus::{RosContext, qos};
use lifelong_msgs as msgs;
use std::collections::BTreeMap;
use std::path::Path;
use std::process::{Child, Output, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

const NS: &str = "/strangers/seed1";

/// A participant of its own on `domain`, writing forged messages on the run's topics until
/// `stop`: every answer accepted, progress and changepoints at step u64::MAX.
fn forge(domain: u16, stop: Arc<AtomicBool>) -> std::thread::JoinHandle<u64> {
    std::thread::spawn(move || {
        let ros = RosContext::new(domain, &[std::net::Ipv4Addr::LOCALHOST]).unwrap();
        let mut node = ros.node("/forger", "forger").unwrap();
        let topic = |t: &str| format!("{NS}/{t}");
        let results = node
            .publisher::<msgs::CommandResult>(&topic("shift/result"), qos::control())
            .unwrap();
        let progress = node
            .publisher::<msgs::Progress>(&topic("progress"), qos::signal_writer())
            .unwrap();
        let changepoints = node
            .publisher::<msgs::Changepoint>(&topic("changepoint"), qos::signal_writer())
            .unwrap();
        let mut sent = 0;
        while !stop.load(Ordering::Relaxed) {
            let _ = results.publish(msgs::CommandResult {
                request_id: "victim-1".into(),
                accepted: true,
                effective_step: 424_242,
                reason: String::new(),
            });
            let _ = progress.publish(msgs::Progress {
                run: NS.into(),
                node: "env".into(),
                step: u64::MAX,
                ..Default::default()
            });
            let _ = changepoints.publish(msgs::Changepoint {
                step: u64::MAX,
                detector: "forged".into(),
                component: "forged".into(),
                detected: true,
                ..Default::default()
            });
            sent += 3;
            std::thread::sleep(Duration::from_millis(20));
        }
        sent
    })
}

fn launch(config: &Path, out: &Path, domain: &str, steps: &str) -> Child {
    let launcher = lifelong()
        .env("RUST_LOG", "warn,rustdds=off")
        .arg("run")
        .arg(config)
        .args(["--steps", steps, "--domain", domain, "--ns", NS, "--out"])
        .arg(out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    track(&launcher);
    launcher
}

fn wait_for(launcher: Child, within: Duration) -> Output {
    let pid = launcher.id() as i32;
    let deadline = Instant::now() + within;
    let waiter = std::thread::spawn(move || launcher.wait_with_output().unwrap());
    while !waiter.is_finished() {
        if Instant::now() > deadline {
            // SAFETY: kill(2) on the launcher this test started.
            unsafe { libc::kill(pid, libc::SIGKILL) };
            panic!("the run did not end within {within:?}");
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    waiter.join().unwrap()
}

/// Messages in `run`'s ros.mcap by topic, decoded by `decode` where it says something of them.
fn recorded(run: &Path) -> (BTreeMap<String, usize>, Vec<String>) {
    let bytes = std::fs::read(run.join("ros.mcap")).unwrap();
    let mut per_topic = BTreeMap::new();
    let mut forged = Vec::new();
    for message in mcap::MessageStream::new(&bytes).unwrap() {
        let m = message.unwrap();
        *per_topic.entry(m.channel.topic.clone()).or_default() += 1;
        let schema = m.channel.schema.as_ref().unwrap().name.as_str();
        match schema {
            "lifelong_msgs/msg/Progress" => {
                let p = msgs::from_cdr::<msgs::Progress>(&m.data).unwrap();
                if p.step == u64::MAX {
                    forged.push(format!("{p:?}"));
                }
            }
            "lifelong_msgs/msg/Changepoint" => {
                let c = msgs::from_cdr::<msgs::Changepoint>(&m.data).unwrap();
                if c.step == u64::MAX || c.detector == "forged" {
                    forged.push(format!("{c:?}"));
                }
            }
            "lifelong_msgs/msg/CommandResult" => {
                let r = msgs::from_cdr::<msgs::CommandResult>(&m.data).unwrap();
                if r.accepted {
                    forged.push(format!("{r:?}"));
                }
            }
            _ => {}
        }
    }
    (per_topic, forged)
}

#[test]
fn a_forged_schedule_answers_and_progress_are_not_taken_for_the_run() {
    let _one = serial();
    let dir = temp_dir("strangers");
    let config = write_config(&dir, "");
    let out = dir.join("runs");

    // A schedule on the namespace with no run behind it, before the run starts.
    let faker = RosContext::new(96, &[std::net::Ipv4Addr::LOCALHOST]).unwrap();
    let mut fake_node = faker.node("/forger", "fake_scheduler").unwrap();
    let fake_schedule = fake_node
        .publisher::<msgs::ShiftSchedule>(&format!("{NS}/shift/schedule"), qos::state())
        .unwrap();
    fake_schedule
        .publish(msgs::ShiftSchedule {
            run: NS.into(),
            world: "jellybean".into(),
            shifts: Vec::new(),
        })
        .unwrap();
    let launcher = launch(&config, &out, "96", "100000000");
    let (run, _) = wait_until_under_way(&out);
    // Forging from now on (a forger's progress beside the fake plan would have looked like a
    // live run, and the launcher would rightly have refused the namespace).
    let stop = Arc::new(AtomicBool::new(false));
    let forger = forge(96, stop.clone());
    // The fake plan goes (its participant stays, forging): two schedules would rightly leave
    // `inject` unable to tell the scheduler.
    drop(fake_schedule);
    drop(fake_node);
    std::thread::sleep(Duration::from_secs(1));

    // The scheduler rejects this (a cartpole command for a jellybean run); the forger answers
    // "accepted" to the same id all along.
    let injected = lifelong()
        .env("RUST_LOG", "warn,rustdds=off")
        .args([
            "inject", "gw_swap", "--world", "cartpole", "--id", "victim-1",
        ])
        .args(["--ns", NS, "--domain", "96", "--timeout", "60"])
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&injected.stdout).into_owned()
        + &String::from_utf8_lossy(&injected.stderr);
    assert_eq!(injected.status.code(), Some(2), "{said}");
    assert!(said.contains("victim-1: rejected: "), "{said}");
    assert!(!said.contains("accepted"), "{said}");
    assert!(
        said.contains("answer(s) to victim-1") && said.contains("other than the scheduler's"),
        "{said}"
    );

    // Stopped with Ctrl-C, as a user would; the forger goes on until the run has ended.
    // SAFETY: kill(2) on the launcher this test started.
    unsafe { libc::kill(launcher.id() as i32, libc::SIGINT) };
    let done = wait_for(launcher, Duration::from_secs(120));
    stop.store(true, Ordering::Relaxed);
    let sent = forger.join().unwrap();
    let stderr = String::from_utf8_lossy(&done.stderr);
    let stdout = String::from_utf8_lossy(&done.stdout);
    assert!(
        stderr.contains("publishes a shift schedule on /strangers/seed1/shift/schedule")
            && stderr.contains("no run there shows progress"),
        "{stderr}"
    );
    assert!(stdout.contains("recording: "), "{stdout}{stderr}");
    assert!(
        stderr.contains("the recording left out ")
            && stderr.contains("from 1 participant outside the run"),
        "{stderr}"
    );
    assert!(stderr.contains("the progress shown left out "), "{stderr}");
    let (per_topic, forged) = recorded(&run);
    assert!(sent > 100, "the forger sent only {sent}");
    assert_eq!(forged, Vec::<String>::new(), "{per_topic:?}");
    // The run's own signals are there.
    assert!(
        per_topic
            .get(&format!("{NS}/progress"))
            .copied()
            .unwrap_or(0)
            > 0
            && per_topic
                .get(&format!("{NS}/shift/result"))
                .copied()
                .unwrap_or(0)
                == 1,
        "{per_topic:?}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_launcher_stopped_for_seconds_says_what_its_recording_lacks() {
    let _one = serial();
    let dir = temp_dir("stopped-recorder");
    let config = write_config(&dir, "");
    let out = dir.join("runs");
    let launcher = launch(&config, &out, "97", "100000000");
    let (run, _) = wait_until_under_way(&out);
    let pid = launcher.id() as i32;
    // SAFETY: kill(2) on the launcher this test started.
    unsafe { libc::kill(pid, libc::SIGSTOP) };
    std::thread::sleep(Duration::from_secs(12));
    unsafe { libc::kill(pid, libc::SIGCONT) };
    std::thread::sleep(Duration::from_secs(2));
    unsafe { libc::kill(pid, libc::SIGINT) };
    let done = wait_for(launcher, Duration::from_secs(120));
    let stderr = String::from_utf8_lossy(&done.stderr);
    let (per_topic, _) = recorded(&run);
    let evaluations = std::fs::read_to_string(run.join("detector_signals.csv"))
        .unwrap()
        .lines()
        .count()
        - 1;
    let changepoints = format!("{NS}/changepoint");
    let got = per_topic.get(&changepoints).copied().unwrap_or(0);
    // What the recording holds, against what the run logged: the launcher says how many
    // evaluations the recording lacks, with both counts. Whether the stop costs the recorder
    // any is up to RustDDS and the load (most runs lost some; in two CI runs of a loaded machine
    // all 450 came through after the stop): then the launcher must say nothing is lacking. The
    // comparison itself is unit-tested in lifelong-graph (`Recorded::lacking`).
    assert!(got <= evaluations, "{got} recorded of {evaluations}");
    let expected = format!(
        "{} on {changepoints} ({got} recorded, {evaluations} rows in detector_signals.csv)",
        evaluations - got
    );
    if got < evaluations {
        assert!(
            stderr.contains("warning: the recording lacks some of the run's messages: ")
                && stderr.contains(&expected),
            "expected {expected:?} in {stderr}"
        );
    } else {
        assert!(
            !stderr.contains(&format!(" on {changepoints} (")),
            "nothing lacking, yet: {stderr}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
