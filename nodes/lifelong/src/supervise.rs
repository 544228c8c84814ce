//! Multi-process runs: the launcher starts the node processes under a
//! [`lifelong_launch::Supervisor`], shows their progress (read from the run's ROS topics), and
//! when one dies says which and why, stops the rest, and removes the run's shared memory.

use crate::run::{Outcome, show};
use anyhow::{Context, Result};
use indicatif::ProgressBar;
use lifelong_bus::trust::{RunParticipants, Skipped};
use lifelong_bus::{ParticipantId, RosContext, qos};
use lifelong_graph::{Live, topics};
use lifelong_launch::{Process, Supervisor};
use lifelong_msgs as msgs;
use lifelong_rundir::files;
use std::path::Path;
use std::process::Command;
use std::sync::atomic::Ordering;
use std::time::Duration;

/// A multi-process run's side on ROS: the launcher's participant, the run's namespace, and the
/// participants whose messages are the run's (each node process's, admitted as it announces
/// itself on its output).
pub struct RunOnRos<'a> {
    /// The launcher's participant.
    pub context: &'a RosContext,
    /// The run's namespace.
    pub namespace: &'a str,
    /// The run's participants.
    pub participants: &'a RunParticipants,
}

/// Starts the node processes of the run in `run_dir` (of `config`) and supervises them to the
/// end.
pub fn run_processes(
    run_dir: &Path,
    config: &lifelong_config::ExperimentConfig,
    prefix: Option<&str>,
    ros: Option<RunOnRos<'_>>,
    live: &Live,
    bar: &ProgressBar,
) -> Result<Outcome> {
    let exe = std::env::current_exe().context("cannot find this program to start the nodes")?;
    let logs = run_dir.join(files::LOGS);
    std::fs::create_dir_all(&logs).with_context(|| format!("cannot create {}", logs.display()))?;
    let unwatched = RunParticipants::default();
    let (participants, namespace) = match &ros {
        Some(r) => (r.participants, r.namespace),
        None => (&unwatched, ""),
    };
    let mut watch = match &ros {
        Some(r) => {
            let mut node = r.context.node(r.namespace, "launcher")?;
            // Spun like the five, so it answers `ros2 param list` (use_sim_time) instead of
            // keeping the command waiting 5 s for services it does not have.
            node.spin_in_background()?;
            let progress = node.subscription::<msgs::Progress>(topics::PROGRESS, qos::signal())?;
            let changepoints =
                node.subscription::<msgs::Changepoint>(topics::CHANGEPOINT, qos::signal())?;
            Some((node, progress, changepoints))
        }
        None => None,
    };
    let processes = lifelong_graph::processes(config)
        .iter()
        .map(|nodes| {
            let name = lifelong_graph::process_name(nodes);
            let mut command = Command::new(&exe);
            command
                .args(["node", name.as_str(), "--run-dir"])
                .arg(run_dir);
            let log = logs.join(files::log(&name));
            Process::new(name, command, log)
        })
        .collect();
    // Each node process announces its participant on its output: admitted as it comes.
    let run = participants.clone();
    let admit = move |line: &str| {
        if let Some(participant) = ParticipantId::from_announcement(line) {
            run.admit(participant);
        }
    };
    let mut supervisor = Supervisor::start(processes, admit)?;
    let mut skipped = Skipped::default();
    loop {
        if let Some((_, progress, changepoints)) = &mut watch {
            // Only the run's own writers move the bar: a stranger's Progress once showed
            // "18446744073709551615/300000 steps".
            while let Some((p, writer)) = progress.try_take_from() {
                if !participants.contains(&writer.participant()) {
                    skipped.add(writer.participant());
                    continue;
                }
                if p.node == "env" {
                    live.step.store(p.step, Ordering::Relaxed);
                    if let Some(m) = p.metrics.iter().find(|m| m.name == "rollout/reward_mean") {
                        live.reward_milli
                            .store((m.value * 1000.0).round() as i64, Ordering::Relaxed);
                    }
                }
            }
            while let Some((c, writer)) = changepoints.try_take_from() {
                if !participants.contains(&writer.participant()) {
                    skipped.add(writer.participant());
                    continue;
                }
                if c.detected {
                    *live.last_changepoint.lock().expect("not poisoned") =
                        Some((c.step, c.component));
                }
            }
        }
        show(bar, live);
        let poll = supervisor.poll(live.stopped())?;
        if let Some(notice) = poll.notice {
            bar.suspend(|| eprintln!("{notice}"));
        }
        if poll.ended {
            break;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    drop(watch);
    let strangers = skipped.strangers(participants);
    if strangers.messages > 0 {
        bar.suspend(|| {
            eprintln!(
                "warning: the progress shown left out {strangers} (progress or changepoints on {namespace}: another program writes there)"
            )
        });
    }
    if let Some(prefix) = prefix {
        match lifelong_bus::shm::remove_run(prefix) {
            Ok(n) => tracing::debug!("removed {n} shared-memory file(s) under {prefix}"),
            Err(e) => bar.suspend(|| eprintln!("warning: {e}")),
        }
    }
    // The process that caused the end first (run.json lists it first).
    let failures = supervisor.failures();
    Ok(Outcome {
        failures,
        summary: None,
    })
}
