//! What the multi-process and fault tests share: the binary, scratch directories, a small
//! config, and ways to find a run's processes and shared memory.
// Each test binary uses only some of these.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// One run at a time: each run's lock-step pair of processes spins, and two runs on two cores
/// would slow each other tenfold.
static ONE_RUN_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// The launchers this test started (see [`Serial`]).
static LAUNCHERS: std::sync::Mutex<Vec<u32>> = std::sync::Mutex::new(Vec::new());

/// Held for the whole of a test that starts runs. When it drops (at the end of the test, also
/// when an assertion failed) it kills the launchers the test started that are still alive, so a
/// failed test does not leave an endless run behind to slow every test after it.
pub struct Serial {
    _one: std::sync::MutexGuard<'static, ()>,
}

impl Drop for Serial {
    fn drop(&mut self) {
        let pids = std::mem::take(&mut *LAUNCHERS.lock().unwrap_or_else(|e| e.into_inner()));
        for pid in pids {
            // Only a launcher of ours: a pid that was reaped may since belong to another process.
            let cmdline = std::fs::read(format!("/proc/{pid}/cmdline")).unwrap_or_default();
            if String::from_utf8_lossy(&cmdline).contains(env!("CARGO_BIN_EXE_lifelong")) {
                // SAFETY: kill(2) on a launcher this test spawned; its nodes follow it
                // (PR_SET_PDEATHSIG).
                unsafe { libc::kill(pid as i32, libc::SIGKILL) };
            }
        }
    }
}

pub fn serial() -> Serial {
    Serial {
        _one: ONE_RUN_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner()),
    }
}

pub fn lifelong() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_lifelong"));
    c.env("RUST_LOG", "warn");
    c
}

pub fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("lifelong-mp-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

pub const CONFIG: &str = "
name: mp
world: {kind: jellybean}
shifts:
  - kind: reward_inversion
    schedule: {kind: toggle, period: 12288}
  - kind: rotation
    degrees: 90
    schedule: {kind: toggle, period: 8192}
algorithm: random
";

/// `CONFIG` with `extra` appended, written into `dir`.
pub fn write_config(dir: &Path, extra: &str) -> PathBuf {
    let path = dir.join("mp.yaml");
    std::fs::write(&path, format!("{CONFIG}{extra}\n")).unwrap();
    path
}

/// Runs `config` in-process with `args` into `out`, and checks that it finished.
pub fn run_in_process(config: &Path, args: &[&str], out: &Path) {
    let o = lifelong()
        .arg("run")
        .arg(config)
        .args(args)
        .args(["--in-process", "--out"])
        .arg(out)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
}

pub fn only_run_dir(out: &Path) -> PathBuf {
    let dirs: Vec<PathBuf> = std::fs::read_dir(out)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(dirs.len(), 1, "{dirs:?}");
    dirs[0].clone()
}

pub fn pid_of(pattern: &str) -> Option<i32> {
    for entry in std::fs::read_dir("/proc").ok()? {
        let entry = entry.ok()?;
        let Ok(pid) = entry.file_name().to_string_lossy().parse::<i32>() else {
            continue;
        };
        if let Ok(cmdline) = std::fs::read(entry.path().join("cmdline")) {
            let cmdline = String::from_utf8_lossy(&cmdline).replace('\0', " ");
            if cmdline.contains(pattern) {
                return Some(pid);
            }
        }
    }
    None
}

/// Has [`Serial`] kill `launcher` at the end of the test should it still be alive.
pub fn track(launcher: &std::process::Child) {
    LAUNCHERS
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .push(launcher.id());
}

/// Starts a multi-process run of `config` into `out` that goes on until it is stopped; its
/// output is piped when `read_output`, else dropped.
pub fn start_endless_run(config: &Path, out: &Path, read_output: bool) -> std::process::Child {
    start_run_with(config, out, read_output, &[])
}

/// [`start_endless_run`] with more arguments for `lifelong run`.
pub fn start_run_with(
    config: &Path,
    out: &Path,
    read_output: bool,
    extra: &[&str],
) -> std::process::Child {
    let output = || {
        if read_output {
            Stdio::piped()
        } else {
            Stdio::null()
        }
    };
    let launcher = lifelong()
        .arg("run")
        .arg(config)
        .args(["--steps", "100000000", "--no-ros", "--out"])
        .arg(out)
        .args(extra)
        .stdout(output())
        .stderr(output())
        .spawn()
        .unwrap();
    track(&launcher);
    launcher
}

/// Waits until the one run under `out` is under way (its first shift, at step 8192, is in
/// shifts.csv, which reaches the disk row by row; train.csv is flushed only at checkpoints) and
/// returns its directory and its iceoryx2 prefix.
pub fn wait_until_under_way(out: &Path) -> (PathBuf, String) {
    // Generous: on a loaded 2-core machine (the other tests, a sweep beside them) the first
    // 8192 steps once took more than 90 s.
    let deadline = Instant::now() + Duration::from_secs(240);
    let run = loop {
        assert!(Instant::now() < deadline, "the run did not start");
        std::thread::sleep(Duration::from_millis(200));
        if let Ok(mut entries) = std::fs::read_dir(out)
            && let Some(Ok(e)) = entries.next()
            && std::fs::read_to_string(e.path().join("shifts.csv"))
                .map(|t| t.lines().count() > 1)
                .unwrap_or(false)
        {
            break e.path();
        }
    };
    let resolved: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("config.resolved.json")).unwrap())
            .unwrap();
    let prefix = resolved["run"]["shm_prefix"].as_str().unwrap().to_string();
    (run, prefix)
}

/// The files under `prefix` in /dev/shm and iceoryx2's /tmp directories.
pub fn shm_files(prefix: &str) -> Vec<String> {
    ["/dev/shm", "/tmp/iceoryx2/services", "/tmp/iceoryx2/nodes"]
        .iter()
        .filter_map(|root| std::fs::read_dir(root).ok())
        .flat_map(|entries| entries.map(|e| e.unwrap().file_name().to_string_lossy().into_owned()))
        .filter(|n| n.starts_with(prefix))
        .collect()
}

/// No node process of `run` is alive and no shared-memory file under `prefix` is left.
pub fn assert_nothing_left(run: &Path, prefix: &str) {
    assert!(
        pid_of(&format!("--run-dir {}", run.display())).is_none(),
        "a node process is still alive"
    );
    assert_eq!(
        shm_files(prefix),
        Vec::<String>::new(),
        "shared memory left behind"
    );
}
