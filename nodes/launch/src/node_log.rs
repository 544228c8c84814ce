//! A process's output on its way to its log file, through the launcher.

use crate::LaunchError;
use std::path::Path;
use std::sync::{Arc, Mutex};

/// Each line is written to the file as it comes and handed to a watcher, and the last one is
/// kept in memory, so the reason a node gives as it fails is shown even when the file cannot
/// take it (a full disk once left every log empty and printed "exited with status 1: " and
/// nothing after it).
pub(crate) struct NodeLog {
    last: Arc<Mutex<String>>,
    tee: Option<std::thread::JoinHandle<()>>,
}

impl NodeLog {
    /// Starts copying `output` to the file at `path` (created now), each line also to `on_line`.
    pub(crate) fn start(
        output: std::io::PipeReader,
        path: &Path,
        on_line: Arc<dyn Fn(&str) + Send + Sync>,
    ) -> Result<Self, LaunchError> {
        use std::io::{BufRead, Write};
        let mut file = std::fs::File::create(path).map_err(|source| LaunchError::Log {
            path: path.to_path_buf(),
            source,
        })?;
        let last = Arc::new(Mutex::new(String::new()));
        let keep = last.clone();
        let tee = std::thread::spawn(move || {
            let mut reader = std::io::BufReader::new(output);
            let mut line = Vec::new();
            let mut writable = true;
            // Until the process's end closes the pipe; reading on after the file failed, so the
            // process never blocks on a full pipe.
            while matches!(reader.read_until(b'\n', &mut line), Ok(n) if n > 0) {
                if writable && file.write_all(&line).is_err() {
                    writable = false;
                }
                let text = String::from_utf8_lossy(&line);
                on_line(&text);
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

    /// The last line written, once the output has ended (the process exited).
    pub(crate) fn last_line(&mut self) -> String {
        if let Some(tee) = self.tee.take() {
            let _ = tee.join();
        }
        self.last.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }
}
