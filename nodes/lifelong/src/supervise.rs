//! Multi-process runs: the launcher starts the five node processes, shows their progress (read
//! from the run's ROS topics), and supervises them: when one dies it says which and why, stops the
//! rest, and removes the run's shared memory.

use crate::run::{Outcome, show};
use anyhow::{Context, Result};
use indicatif::ProgressBar;
use lifelong_bus::{RosContext, qos};
use lifelong_graph::{Live, topics};
use lifelong_msgs as msgs;
use lifelong_rundir::files;
use std::os::unix::process::ExitStatusExt;
use std::path::Path;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

/// Exit status of a node process that was told to stop (SIGINT/SIGTERM) and did.
pub const EXIT_STOPPED: i32 = 130;

struct Running {
    /// The process: a node's name, or `env+actor`.
    name: String,
    child: Child,
    exit: Option<ExitStatus>,
}

/// Whether process `pid` is stopped (state `T`, by a signal, or `t`, by a debugger).
fn is_stopped(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .ok()
        .and_then(|stat| {
            // The state follows the command name, which is in parentheses and may hold spaces.
            let after = &stat[stat.rfind(')')? + 1..];
            after
                .split_whitespace()
                .next()
                .map(|s| s == "T" || s == "t")
        })
        .unwrap_or(false)
}

fn describe(status: ExitStatus, log: &Path) -> String {
    if status.code() == Some(EXIT_STOPPED) {
        return "stopped".into();
    }
    let last = std::fs::read_to_string(log)
        .ok()
        .and_then(|t| {
            t.lines()
                .rev()
                .find(|l| !l.trim().is_empty())
                .map(str::to_string)
        })
        .unwrap_or_default();
    match (status.code(), status.signal()) {
        (Some(code), _) => format!("exited with status {code}: {last}"),
        (None, Some(sig)) => {
            let name = match sig {
                libc::SIGKILL => " (SIGKILL)",
                libc::SIGTERM => " (SIGTERM)",
                libc::SIGSEGV => " (SIGSEGV)",
                libc::SIGABRT => " (SIGABRT)",
                _ => "",
            };
            format!("killed by signal {sig}{name}")
        }
        _ => format!("ended with {status}"),
    }
}

/// Makes the node started by `command` get SIGTERM when the launcher dies, however it dies
/// (SIGKILL included): a node left running without its launcher would go on writing the run's
/// files with nobody supervising. A node started by hand has no such tie.
fn stop_with_this_process(command: &mut Command) {
    use std::os::unix::process::CommandExt;
    let launcher = std::process::id();
    // SAFETY: between fork and exec only async-signal-safe calls (prctl, getppid) run, and the
    // closure allocates nothing.
    unsafe {
        command.pre_exec(move || {
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            // The launcher died before the prctl: nobody would send the signal.
            if libc::getppid() as u32 != launcher {
                return Err(std::io::Error::from_raw_os_error(libc::ESRCH));
            }
            Ok(())
        });
    }
}

fn terminate(children: &[Running]) {
    for c in children.iter().filter(|c| c.exit.is_none()) {
        // SAFETY: kill(2) on a pid we spawned and have not reaped; the worst case is ESRCH.
        unsafe {
            libc::kill(c.child.id() as libc::pid_t, libc::SIGTERM);
        }
    }
}

/// Starts the node processes of the run in `run_dir` (of `config`) and supervises them to the
/// end.
pub fn run_processes(
    run_dir: &Path,
    config: &lifelong_config::ExperimentConfig,
    prefix: Option<&str>,
    ros: Option<&RosContext>,
    namespace: &str,
    live: &Live,
    bar: &ProgressBar,
) -> Result<Outcome> {
    let exe = std::env::current_exe().context("cannot find this program to start the nodes")?;
    let logs = run_dir.join(files::LOGS);
    std::fs::create_dir_all(&logs).with_context(|| format!("cannot create {}", logs.display()))?;
    let mut watch = match ros {
        Some(r) => {
            let mut node = r.node(namespace, "launcher")?;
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
    let mut children = Vec::new();
    for name in lifelong_graph::processes(config)
        .iter()
        .map(|nodes| lifelong_graph::process_name(nodes))
    {
        let log_path = logs.join(files::log(&name));
        let log = std::fs::File::create(&log_path)
            .with_context(|| format!("cannot create {}", log_path.display()))?;
        let mut command = Command::new(&exe);
        stop_with_this_process(&mut command);
        let child = command
            .args(["node", name.as_str(), "--run-dir"])
            .arg(run_dir)
            .stdin(Stdio::null())
            .stdout(log.try_clone()?)
            .stderr(log)
            .spawn()
            .with_context(|| format!("cannot start node {name}"))?;
        children.push(Running {
            name,
            child,
            exit: None,
        });
    }
    let mut first_failure: Option<String> = None;
    let mut stopped_culprit: Option<String> = None;
    let mut stopping_since: Option<Instant> = None;
    loop {
        if let Some((_, progress, changepoints)) = &mut watch {
            while let Some(p) = progress.try_take() {
                if p.node == "env" {
                    live.step.store(p.step, Ordering::Relaxed);
                    if let Some(m) = p.metrics.iter().find(|m| m.name == "rollout/reward_mean") {
                        live.reward_milli
                            .store((m.value * 1000.0).round() as i64, Ordering::Relaxed);
                    }
                }
            }
            while let Some(c) = changepoints.try_take() {
                if c.detected {
                    *live.last_changepoint.lock().expect("not poisoned") =
                        Some((c.step, c.component));
                }
            }
        }
        show(bar, live);
        let mut failed_now = None;
        for c in children.iter_mut().filter(|c| c.exit.is_none()) {
            if let Some(status) = c.child.try_wait()? {
                c.exit = Some(status);
                if !status.success()
                    && first_failure.is_none()
                    && failed_now.is_none()
                    && status.code() != Some(EXIT_STOPPED)
                {
                    failed_now = Some((c.name.clone(), status));
                }
            }
        }
        if let Some((name, status)) = failed_now {
            let why = describe(status, &logs.join(files::log(&name)));
            // A node that waited out its patience fails first, but the culprit is the one it
            // waited for: a node stopped by SIGSTOP (or a debugger) is named instead.
            let stopped = children
                .iter()
                .find(|c| c.exit.is_none() && is_stopped(c.child.id()));
            match stopped {
                Some(culprit) => {
                    bar.suspend(|| {
                        eprintln!(
                            "node {} is stopped (SIGSTOP or a debugger), so node {name} {why}: stopping the run",
                            culprit.name
                        )
                    });
                    first_failure = Some(culprit.name.to_string());
                    stopped_culprit = Some(culprit.name.to_string());
                }
                None => {
                    bar.suspend(|| eprintln!("node {name} {why}: stopping the run"));
                    first_failure = Some(name.to_string());
                }
            }
        }
        if children.iter().all(|c| c.exit.is_some()) {
            break;
        }
        if stopping_since.is_none() && (first_failure.is_some() || live.stopped()) {
            terminate(&children);
            stopping_since = Some(Instant::now());
        }
        if stopping_since.is_some_and(|t| t.elapsed() > Duration::from_secs(5)) {
            for c in children.iter_mut().filter(|c| c.exit.is_none()) {
                let _ = c.child.kill();
            }
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    drop(watch);
    if let Some(prefix) = prefix {
        match lifelong_bus::shm::remove_run(prefix) {
            Ok(n) => tracing::debug!("removed {n} shared-memory file(s) under {prefix}"),
            Err(e) => bar.suspend(|| eprintln!("warning: {e}")),
        }
    }
    let mut failures: Vec<(String, String)> = children
        .iter()
        .filter_map(|c| {
            let status = c.exit.expect("all exited");
            (!status.success()).then(|| {
                let why = describe(status, &logs.join(files::log(&c.name)));
                let why = match &stopped_culprit {
                    Some(n) if *n == c.name => {
                        format!("was stopped (SIGSTOP) past the patience, then {why}")
                    }
                    _ => why,
                };
                (c.name.to_string(), why)
            })
        })
        .collect();
    // The node that caused the end first (run.json lists it first).
    failures.sort_by_key(|(name, _)| Some(name) != first_failure.as_ref());
    Ok(Outcome {
        failures,
        summary: None,
    })
}
