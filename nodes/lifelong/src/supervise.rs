//! Multi-process runs: the launcher starts the five node processes, shows their progress (read
//! from the run's ROS topics), and supervises them: when one dies it says which and why, stops the
//! rest, and removes the run's shared memory.

use crate::run::{Outcome, show};
use anyhow::{Context, Result};
use indicatif::ProgressBar;
use lifelong_bus::trust::{RunParticipants, Skipped};
use lifelong_bus::{ParticipantId, RosContext, qos};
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
    log: NodeLog,
}

/// A node process's output on its way to `logs/<node>.log`, through the launcher: each line is
/// written to the file as it comes, and the last one is kept in memory, so the reason a node
/// gives as it fails is shown even when the file cannot take it (a full disk left every log
/// empty and printed "exited with status 1: " and nothing after it).
struct NodeLog {
    last: std::sync::Arc<std::sync::Mutex<String>>,
    tee: Option<std::thread::JoinHandle<()>>,
}

impl NodeLog {
    /// Starts copying `output` to the file at `path` (created now), admitting to `run` the
    /// participant the node announces.
    fn start(output: std::io::PipeReader, path: &Path, run: RunParticipants) -> Result<Self> {
        use std::io::{BufRead, Write};
        let mut file = std::fs::File::create(path)
            .with_context(|| format!("cannot create {}", path.display()))?;
        let last = std::sync::Arc::new(std::sync::Mutex::new(String::new()));
        let keep = last.clone();
        let tee = std::thread::spawn(move || {
            let mut reader = std::io::BufReader::new(output);
            let mut line = Vec::new();
            let mut writable = true;
            // Until the node's end closes the pipe; reading on after the file failed, so the
            // node never blocks on a full pipe.
            while matches!(reader.read_until(b'\n', &mut line), Ok(n) if n > 0) {
                if writable && file.write_all(&line).is_err() {
                    writable = false;
                }
                let text = String::from_utf8_lossy(&line);
                if let Some(participant) = ParticipantId::from_announcement(&text) {
                    run.admit(participant);
                }
                if !text.trim().is_empty() {
                    *keep.lock().unwrap_or_else(|e| e.into_inner()) = text.trim_end().to_string();
                }
                line.clear();
            }
        });
        Ok(NodeLog {
            last,
            tee: Some(tee),
        })
    }

    /// The node's last line, once its output has ended (the process exited).
    fn last_line(&mut self) -> String {
        if let Some(tee) = self.tee.take() {
            let _ = tee.join();
        }
        self.last.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }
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

fn describe(status: ExitStatus, last: &str) -> String {
    if status.code() == Some(EXIT_STOPPED) {
        return "stopped".into();
    }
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

/// Makes the node (or a sweep's run) started by `command` get SIGTERM when this process dies,
/// however it dies (SIGKILL included): a node left running without its launcher would go on
/// writing the run's files with nobody supervising. A node started by hand has no such tie.
pub(crate) fn stop_with_this_process(command: &mut Command) {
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
    let mut children = Vec::new();
    for name in lifelong_graph::processes(config)
        .iter()
        .map(|nodes| lifelong_graph::process_name(nodes))
    {
        let (output, writer) = std::io::pipe().context("cannot make a pipe for a node's log")?;
        let log = NodeLog::start(output, &logs.join(files::log(&name)), participants.clone())?;
        let mut command = Command::new(&exe);
        stop_with_this_process(&mut command);
        let child = command
            .args(["node", name.as_str(), "--run-dir"])
            .arg(run_dir)
            .stdin(Stdio::null())
            .stdout(writer.try_clone()?)
            .stderr(writer)
            .spawn()
            .with_context(|| format!("cannot start node {name}"))?;
        // The launcher's copies of the pipe's writing end go with the command, so the log's
        // copy ends when the node does.
        drop(command);
        children.push(Running {
            name,
            child,
            exit: None,
            log,
        });
    }
    let mut skipped = Skipped::default();
    let mut first_failure: Option<String> = None;
    let mut stopped_culprit: Option<String> = None;
    let mut stopping_since: Option<Instant> = None;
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
            let last = children
                .iter_mut()
                .find(|c| c.name == name)
                .map(|c| c.log.last_line())
                .unwrap_or_default();
            let why = describe(status, &last);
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
    let mut failures: Vec<(String, String)> = children
        .iter_mut()
        .filter_map(|c| {
            let status = c.exit.expect("all exited");
            (!status.success()).then(|| {
                let why = describe(status, &c.log.last_line());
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
