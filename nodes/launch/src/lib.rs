//! Starting and watching a run's processes. A [`Supervisor`] starts the node processes of a
//! multi-process run, keeps each one's output in its log file (through the launcher, so the
//! reason a node gives as it fails is known even when the file cannot take it), and, polled,
//! names the first process that failed, or the stopped one that made it fail, stops the rest
//! (SIGTERM, then SIGKILL after a grace period) and describes how each ended.
//!
//! ```
//! use lifelong_launch::{Process, Supervisor};
//! use std::process::Command;
//!
//! let logs = std::env::temp_dir().join(format!("lifelong-launch-doc-{}", std::process::id()));
//! std::fs::create_dir_all(&logs).unwrap();
//! let mut say = Command::new("sh");
//! say.args(["-c", "echo hello"]);
//! let mut supervisor =
//!     Supervisor::start(vec![Process::new("say", say, logs.join("say.log"))], |_| {}).unwrap();
//! while !supervisor.poll(false).unwrap().ended {
//!     std::thread::sleep(std::time::Duration::from_millis(10));
//! }
//! assert!(supervisor.failures().is_empty());
//! assert_eq!(std::fs::read_to_string(logs.join("say.log")).unwrap(), "hello\n");
//! # std::fs::remove_dir_all(&logs).unwrap();
//! ```

mod exit;
mod node_log;

pub use exit::{EXIT_STOPPED, describe, stop_with_this_process};

use node_log::NodeLog;
use std::path::PathBuf;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Why a run's processes could not be started or watched.
#[derive(Debug, thiserror::Error)]
pub enum LaunchError {
    /// A process's log file could not be created.
    #[error("cannot create {}: {source}", path.display())]
    Log {
        /// The log file.
        path: PathBuf,
        /// What the file system said.
        source: std::io::Error,
    },
    /// The pipe that carries a process's output could not be made.
    #[error("cannot make a pipe for node {process}'s log: {source}")]
    Pipe {
        /// The process's name.
        process: String,
        /// What the system said.
        source: std::io::Error,
    },
    /// A process could not be started.
    #[error("cannot start node {process}: {source}")]
    Start {
        /// The process's name.
        process: String,
        /// What the system said.
        source: std::io::Error,
    },
    /// A process's state could not be read.
    #[error("cannot wait for node {process}: {source}")]
    Wait {
        /// The process's name.
        process: String,
        /// What the system said.
        source: std::io::Error,
    },
}

/// A process to start: its name (a node's, or `env+actor`), its command, and its log file.
pub struct Process {
    name: String,
    command: Command,
    log: PathBuf,
}

impl Process {
    /// A process named `name`, started by `command` (its standard streams are the supervisor's
    /// to set), its output kept in the file at `log`.
    pub fn new(name: impl Into<String>, command: Command, log: impl Into<PathBuf>) -> Self {
        Process {
            name: name.into(),
            command,
            log: log.into(),
        }
    }
}

/// What one [`Supervisor::poll`] found.
#[derive(Debug, Default, PartialEq, Eq)]
pub struct Poll {
    /// The first failure, when this poll found it: which process failed and why, and that the
    /// run is being stopped. Said once.
    pub notice: Option<String>,
    /// Every process has exited, and its log holds all it wrote.
    pub ended: bool,
}

struct Running {
    name: String,
    child: Child,
    exit: Option<ExitStatus>,
    log: NodeLog,
}

/// Default time between SIGTERM and SIGKILL for processes that do not stop.
pub const GRACE: Duration = Duration::from_secs(5);

/// A run's processes, started and watched. See the crate's documentation.
pub struct Supervisor {
    children: Vec<Running>,
    first_failure: Option<String>,
    stopped_culprit: Option<String>,
    stopping_since: Option<Instant>,
    grace: Duration,
}

impl Supervisor {
    /// Starts `processes` in order, each tied to this process (it gets SIGTERM when this one
    /// dies, [`stop_with_this_process`]), stdin closed, stdout and stderr into its log.
    /// `on_line` sees every line any of them writes, as it comes (the launcher admits the
    /// participant a node announces there). When one cannot be started, those started before
    /// it are killed and reaped before the error returns.
    pub fn start(
        processes: Vec<Process>,
        on_line: impl Fn(&str) + Send + Sync + 'static,
    ) -> Result<Self, LaunchError> {
        let on_line: Arc<dyn Fn(&str) + Send + Sync> = Arc::new(on_line);
        let mut supervisor = Supervisor {
            children: Vec::new(),
            first_failure: None,
            stopped_culprit: None,
            stopping_since: None,
            grace: GRACE,
        };
        for process in processes {
            match Self::spawn(process, on_line.clone()) {
                Ok(running) => supervisor.children.push(running),
                Err(e) => {
                    for c in &mut supervisor.children {
                        let _ = c.child.kill();
                        let _ = c.child.wait();
                    }
                    return Err(e);
                }
            }
        }
        Ok(supervisor)
    }

    fn spawn(
        mut process: Process,
        on_line: Arc<dyn Fn(&str) + Send + Sync>,
    ) -> Result<Running, LaunchError> {
        let name = process.name;
        let pipe_error = |source| LaunchError::Pipe {
            process: name.clone(),
            source,
        };
        let (output, writer) = std::io::pipe().map_err(pipe_error)?;
        let log = NodeLog::start(output, &process.log, on_line)?;
        stop_with_this_process(&mut process.command);
        let child = process
            .command
            .stdin(Stdio::null())
            .stdout(writer.try_clone().map_err(pipe_error)?)
            .stderr(writer)
            .spawn()
            .map_err(|source| LaunchError::Start {
                process: name.clone(),
                source,
            })?;
        // The command holds this process's copies of the pipe's writing end: dropped here, so
        // the log's reader ends when the child does.
        drop(process.command);
        Ok(Running {
            name,
            child,
            exit: None,
            log,
        })
    }

    /// The time between SIGTERM and SIGKILL for processes that do not stop ([`GRACE`] unless
    /// set).
    pub fn with_grace(mut self, grace: Duration) -> Self {
        self.grace = grace;
        self
    }

    /// One look at the processes: reaps those that exited; on the first failure (an exit that
    /// is neither success nor [`EXIT_STOPPED`]) names it, or the stopped process (SIGSTOP or a
    /// debugger) that made it fail, and starts stopping the rest, as it does when `stop` is
    /// asked; kills those still running a grace period after that.
    pub fn poll(&mut self, stop: bool) -> Result<Poll, LaunchError> {
        let mut failed_now = None;
        for c in self.children.iter_mut().filter(|c| c.exit.is_none()) {
            let status = c.child.try_wait().map_err(|source| LaunchError::Wait {
                process: c.name.clone(),
                source,
            })?;
            if let Some(status) = status {
                c.exit = Some(status);
                if !status.success()
                    && self.first_failure.is_none()
                    && failed_now.is_none()
                    && status.code() != Some(EXIT_STOPPED)
                {
                    failed_now = Some((c.name.clone(), status));
                }
            }
        }
        let mut poll = Poll::default();
        if let Some((name, status)) = failed_now {
            let last = self
                .children
                .iter_mut()
                .find(|c| c.name == name)
                .map(|c| c.log.last_line())
                .unwrap_or_default();
            let why = describe(status, &last);
            // A node that waited out its patience fails first, but the culprit is the one it
            // waited for: a process stopped by SIGSTOP (or a debugger) is named instead.
            let stopped = self
                .children
                .iter()
                .find(|c| c.exit.is_none() && is_stopped(c.child.id()));
            let culprit = match stopped {
                Some(culprit) => {
                    poll.notice = Some(format!(
                        "node {} is stopped (SIGSTOP or a debugger), so node {name} {why}: stopping the run",
                        culprit.name
                    ));
                    self.stopped_culprit = Some(culprit.name.clone());
                    culprit.name.clone()
                }
                None => {
                    poll.notice = Some(format!("node {name} {why}: stopping the run"));
                    name
                }
            };
            self.first_failure = Some(culprit);
        }
        if self.children.iter().all(|c| c.exit.is_some()) {
            // Ended means every log holds all its process wrote.
            for c in &mut self.children {
                c.log.last_line();
            }
            poll.ended = true;
            return Ok(poll);
        }
        if self.stopping_since.is_none() && (self.first_failure.is_some() || stop) {
            self.terminate();
            self.stopping_since = Some(Instant::now());
        }
        if self
            .stopping_since
            .is_some_and(|t| t.elapsed() > self.grace)
        {
            for c in self.children.iter_mut().filter(|c| c.exit.is_none()) {
                let _ = c.child.kill();
            }
        }
        Ok(poll)
    }

    fn terminate(&self) {
        for c in self.children.iter().filter(|c| c.exit.is_none()) {
            // SAFETY: kill(2) on a pid we spawned and have not reaped; the worst case is ESRCH.
            unsafe {
                libc::kill(c.child.id() as libc::pid_t, libc::SIGTERM);
            }
        }
    }

    /// The processes that did not succeed, each with how it ended, the one that caused the end
    /// first; once [`poll`](Self::poll) said `ended` (a process still running is left out).
    pub fn failures(&mut self) -> Vec<(String, String)> {
        let stopped_culprit = self.stopped_culprit.clone();
        let mut failures: Vec<(String, String)> = self
            .children
            .iter_mut()
            .filter_map(|c| {
                let status = c.exit?;
                (!status.success()).then(|| {
                    let why = describe(status, &c.log.last_line());
                    let why = match &stopped_culprit {
                        Some(n) if *n == c.name => {
                            format!("was stopped (SIGSTOP) past the patience, then {why}")
                        }
                        _ => why,
                    };
                    (c.name.clone(), why)
                })
            })
            .collect();
        failures.sort_by_key(|(name, _)| Some(name) != self.first_failure.as_ref());
        failures
    }
}

impl Drop for Supervisor {
    /// Dropped before its processes ended (an error while watching them): none is left running.
    fn drop(&mut self) {
        for c in self.children.iter_mut().filter(|c| c.exit.is_none()) {
            let _ = c.child.kill();
            let _ = c.child.wait();
        }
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

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Mutex;

    struct Logs(PathBuf);

    impl Logs {
        fn new(test: &str) -> Self {
            let dir =
                std::env::temp_dir().join(format!("lifelong-launch-{test}-{}", std::process::id()));
            std::fs::create_dir_all(&dir).unwrap();
            Logs(dir)
        }
        fn process(&self, name: &str, script: &str) -> Process {
            let mut command = Command::new("sh");
            command.args(["-c", script]);
            Process::new(name, command, self.0.join(format!("{name}.log")))
        }
        fn read(&self, name: &str) -> String {
            std::fs::read_to_string(self.0.join(format!("{name}.log"))).unwrap()
        }
    }

    impl Drop for Logs {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }

    /// Polls to the end (at most 20 s), returning the notices said and the time it took.
    fn watch(supervisor: &mut Supervisor, stop: impl Fn(usize) -> bool) -> (Vec<String>, Duration) {
        let started = Instant::now();
        let mut notices = Vec::new();
        for i in 0.. {
            let poll = supervisor.poll(stop(i)).unwrap();
            notices.extend(poll.notice);
            if poll.ended {
                break;
            }
            assert!(started.elapsed() < Duration::from_secs(20), "never ended");
            std::thread::sleep(Duration::from_millis(10));
        }
        (notices, started.elapsed())
    }

    #[test]
    fn processes_that_succeed_end_with_no_failure_and_their_output_logged() {
        let logs = Logs::new("succeed");
        let lines = Arc::new(Mutex::new(Vec::new()));
        let seen = lines.clone();
        let mut supervisor = Supervisor::start(
            vec![
                logs.process("a", "echo one; echo two >&2"),
                logs.process("b", "echo three"),
            ],
            move |line| seen.lock().unwrap().push(line.to_string()),
        )
        .unwrap();
        let (notices, _) = watch(&mut supervisor, |_| false);
        assert!(notices.is_empty());
        assert!(supervisor.failures().is_empty());
        assert_eq!(logs.read("a"), "one\ntwo\n");
        assert_eq!(logs.read("b"), "three\n");
        drop(supervisor);
        let mut lines = lines.lock().unwrap().clone();
        lines.sort();
        assert_eq!(lines, ["one\n", "three\n", "two\n"]);
    }

    #[test]
    fn the_first_failure_is_named_with_its_last_line_and_the_rest_are_stopped() {
        let logs = Logs::new("fail");
        let mut supervisor = Supervisor::start(
            vec![
                logs.process("waiter", "exec sleep 30"),
                logs.process(
                    "failer",
                    "echo starting; echo 'no world named x' >&2; exit 3",
                ),
            ],
            |_| {},
        )
        .unwrap();
        let (notices, took) = watch(&mut supervisor, |_| false);
        assert_eq!(
            notices,
            ["node failer exited with status 3: no world named x: stopping the run"]
        );
        // SIGTERM ended the sleeper long before its 30 s and before the grace's SIGKILL.
        assert!(took < GRACE, "took {took:?}");
        assert_eq!(
            supervisor.failures(),
            [
                (
                    "failer".into(),
                    "exited with status 3: no world named x".into()
                ),
                ("waiter".into(), "killed by signal 15 (SIGTERM)".into()),
            ]
        );
    }

    #[test]
    fn a_stopped_process_is_named_as_the_culprit_and_killed_after_the_grace() {
        let logs = Logs::new("stopped");
        let mut supervisor = Supervisor::start(
            vec![
                logs.process("paused", "exec sleep 30"),
                // Fails after the test has stopped the other, as a node that waited out its
                // patience would.
                logs.process(
                    "impatient",
                    "sleep 0.5; echo 'waited 0.5 s for paused' >&2; exit 1",
                ),
            ],
            |_| {},
        )
        .unwrap()
        .with_grace(Duration::from_millis(300));
        let paused = supervisor.children[0].child.id();
        // SAFETY: kill(2) on a child this test started and has not reaped.
        unsafe {
            libc::kill(paused as libc::pid_t, libc::SIGSTOP);
        }
        let (notices, took) = watch(&mut supervisor, |_| false);
        assert_eq!(
            notices,
            [
                "node paused is stopped (SIGSTOP or a debugger), so node impatient exited with status 1: waited 0.5 s for paused: stopping the run"
            ]
        );
        assert!(took >= Duration::from_millis(800), "took {took:?}");
        assert_eq!(
            supervisor.failures(),
            [
                (
                    "paused".into(),
                    "was stopped (SIGSTOP) past the patience, then killed by signal 9 (SIGKILL)"
                        .into()
                ),
                (
                    "impatient".into(),
                    "exited with status 1: waited 0.5 s for paused".into()
                ),
            ]
        );
    }

    #[test]
    fn a_stop_asked_for_ends_processes_that_stop_as_stopped() {
        let logs = Logs::new("stop");
        // As a node does: SIGTERM flushes and exits with EXIT_STOPPED.
        let node = "trap 'echo flushed; exit 130' TERM; echo ready; while :; do sleep 0.05; done";
        let mut supervisor = Supervisor::start(
            vec![logs.process("a", node), logs.process("b", node)],
            |_| {},
        )
        .unwrap();
        // Asked to stop once both have set their traps.
        let ready = |name| logs.read(name).starts_with("ready");
        let (notices, _) = watch(&mut supervisor, |_| ready("a") && ready("b"));
        assert!(notices.is_empty());
        assert_eq!(
            supervisor.failures(),
            [
                ("a".into(), "stopped".into()),
                ("b".into(), "stopped".into())
            ]
        );
        assert_eq!(logs.read("a"), "ready\nflushed\n");
    }

    #[test]
    fn a_process_that_cannot_start_is_named_and_those_started_are_not_left_running() {
        let logs = Logs::new("cannot-start");
        let missing = Process::new(
            "ghost",
            Command::new("/nonexistent/lifelong-node"),
            logs.0.join("ghost.log"),
        );
        let marker = logs.0.join("still-running");
        let script = format!("sleep 1; touch {}", marker.display());
        let err = Supervisor::start(vec![logs.process("first", &script), missing], |_| {})
            .err()
            .expect("refused");
        assert!(
            matches!(&err, LaunchError::Start { process, .. } if process == "ghost"),
            "{err}"
        );
        assert!(
            err.to_string().starts_with("cannot start node ghost: "),
            "{err}"
        );
        std::thread::sleep(Duration::from_millis(1500));
        assert!(!marker.exists(), "the first process went on");
    }

    #[test]
    fn a_log_that_cannot_be_created_is_named() {
        let logs = Logs::new("no-log");
        let mut command = Command::new("true");
        command.arg("x");
        let path = logs.0.join("missing-dir").join("a.log");
        let err = Supervisor::start(vec![Process::new("a", command, &path)], |_| {})
            .err()
            .expect("refused");
        assert!(
            matches!(&err, LaunchError::Log { path: p, .. } if *p == path),
            "{err}"
        );
    }
}
