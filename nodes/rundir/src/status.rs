//! How a run ended, as `run.json`'s `status` field says it: written by the launcher when it ends,
//! read by the sweep (skip or resume), the report (which runs enter the tables) and `lifelong
//! report`'s listing. One type, so that a status no code writes is an error where it is read,
//! never a silent mismatch of strings.

use crate::{RunDirError, files, io};
use std::fmt;
use std::path::Path;
use std::str::FromStr;

/// How a launch of a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum RunStatus {
    /// Every node reached the run's last step.
    Finished,
    /// Stopped by Ctrl-C or SIGTERM: consistent up to its last checkpoint, `--resume` continues.
    Interrupted,
    /// A node failed; `run.json`'s `failures` say which and why.
    Failed,
}

impl RunStatus {
    /// Every status, in the order of [`RunStatus::as_str`]'s documentation.
    pub const ALL: [RunStatus; 3] = [
        RunStatus::Finished,
        RunStatus::Interrupted,
        RunStatus::Failed,
    ];

    /// The word in `run.json`: `finished`, `interrupted` or `failed`.
    pub fn as_str(self) -> &'static str {
        match self {
            RunStatus::Finished => "finished",
            RunStatus::Interrupted => "interrupted",
            RunStatus::Failed => "failed",
        }
    }

    /// The status of the run in `dir`, from its `run.json`: `None` when it has none (a run never
    /// ended by a launcher: still going, or its launcher was killed), an error when the file
    /// cannot be read, is not JSON, or names no status this crate writes.
    pub fn of_run(dir: &Path) -> Result<Option<RunStatus>, RunDirError> {
        Ok(match read_run_json(dir)? {
            Some(json) => Some(RunStatus::in_run_json(dir, &json)?),
            None => None,
        })
    }

    /// The status that `json`, the `run.json` of the run in `dir`, names; an error naming the
    /// file for anything else.
    pub fn in_run_json(dir: &Path, json: &serde_json::Value) -> Result<RunStatus, RunDirError> {
        let format = |reason: String| RunDirError::Format {
            path: dir.join(files::RUN_JSON),
            reason,
        };
        match &json["status"] {
            serde_json::Value::String(s) => s.parse().map_err(format),
            serde_json::Value::Null => Err(format(
                "no \"status\": expected \"finished\", \"interrupted\" or \"failed\"".into(),
            )),
            other => Err(format(format!(
                "\"status\" is {other}: expected \"finished\", \"interrupted\" or \"failed\""
            ))),
        }
    }
}

/// The `run.json` of the run in `dir`: `None` when it has none, an error naming the file when it
/// cannot be read or is not JSON.
pub fn read_run_json(dir: &Path) -> Result<Option<serde_json::Value>, RunDirError> {
    let path = dir.join(files::RUN_JSON);
    let text = match std::fs::read_to_string(&path) {
        Ok(text) => text,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(io(&path)(e)),
    };
    serde_json::from_str(&text)
        .map(Some)
        .map_err(|e| RunDirError::Format {
            path,
            reason: format!("not JSON: {e}"),
        })
}

impl fmt::Display for RunStatus {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for RunStatus {
    type Err = String;

    /// The status a word of `run.json` names; the error says what was found and expected.
    fn from_str(s: &str) -> Result<Self, String> {
        RunStatus::ALL
            .into_iter()
            .find(|status| status.as_str() == s)
            .ok_or_else(|| {
                format!("\"status\" is {s:?}: expected \"finished\", \"interrupted\" or \"failed\"")
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run_dir(run_json: Option<&str>) -> std::path::PathBuf {
        use std::sync::atomic::{AtomicUsize, Ordering};
        static NEXT: AtomicUsize = AtomicUsize::new(0);
        let dir = std::env::temp_dir().join(format!(
            "rundir-status-{}-{}",
            std::process::id(),
            NEXT.fetch_add(1, Ordering::Relaxed)
        ));
        std::fs::create_dir_all(&dir).unwrap();
        if let Some(text) = run_json {
            std::fs::write(dir.join(files::RUN_JSON), text).unwrap();
        }
        dir
    }

    #[test]
    fn each_status_reads_back_as_written() {
        for status in RunStatus::ALL {
            assert_eq!(status.as_str().parse::<RunStatus>(), Ok(status));
            let dir = run_dir(Some(&format!(
                r#"{{"status": "{status}", "seconds": 1.5}}"#
            )));
            assert_eq!(RunStatus::of_run(&dir).unwrap(), Some(status));
            std::fs::remove_dir_all(&dir).unwrap();
        }
    }

    #[test]
    fn a_run_without_run_json_has_no_status_and_a_damaged_one_is_an_error_naming_the_file() {
        let none = run_dir(None);
        assert_eq!(RunStatus::of_run(&none).unwrap(), None);
        std::fs::remove_dir_all(&none).unwrap();
        for (text, says) in [
            (
                r#"{"status": "Finished"}"#,
                r#""status" is "Finished": expected "finished""#,
            ),
            (r#"{"status": 1}"#, r#""status" is 1: expected"#),
            (r#"{"seconds": 1}"#, r#"no "status": expected"#),
            (r#"{"status": "finish"#, "not JSON: "),
        ] {
            let dir = run_dir(Some(text));
            let e = RunStatus::of_run(&dir).unwrap_err().to_string();
            assert!(
                e.starts_with(&dir.join("run.json").display().to_string()),
                "{e}"
            );
            assert!(e.contains(says), "{text}: {e}");
            std::fs::remove_dir_all(&dir).unwrap();
        }
    }
}
