//! How a process ended, in words, and the tie that ends a child with its launcher.

use std::os::unix::process::ExitStatusExt;
use std::process::{Command, ExitStatus};

/// Exit status of a node process that was told to stop (SIGINT/SIGTERM) and did.
pub const EXIT_STOPPED: i32 = 130;

/// How a process ended: `stopped` for [`EXIT_STOPPED`], its status and `last` (the last line
/// it wrote, its reason) for another exit, the signal by number and name when one killed it.
pub fn describe(status: ExitStatus, last: &str) -> String {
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

/// Makes the process started by `command` (a node, or a sweep's run) get SIGTERM when this
/// process dies, however it dies (SIGKILL included): a node left running without its launcher
/// would go on writing the run's files with nobody supervising. A node started by hand has no
/// such tie.
pub fn stop_with_this_process(command: &mut Command) {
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

#[cfg(test)]
mod tests {
    use super::*;

    fn status_of(script: &str) -> ExitStatus {
        Command::new("sh").args(["-c", script]).status().unwrap()
    }

    #[test]
    fn exits_and_signals_are_described() {
        assert_eq!(describe(status_of("exit 130"), "ignored"), "stopped");
        assert_eq!(
            describe(status_of("exit 2"), "bad config"),
            "exited with status 2: bad config"
        );
        assert_eq!(
            describe(status_of("kill -SEGV $$"), ""),
            "killed by signal 11 (SIGSEGV)"
        );
        assert_eq!(
            describe(status_of("kill -USR1 $$"), ""),
            "killed by signal 10"
        );
    }
}
