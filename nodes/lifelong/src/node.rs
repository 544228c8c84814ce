//! `lifelong node NAME --run-dir DIR`: one node (or the composed env and actor) of a
//! multi-process run as a process of its own, and what it used (`resources.csv`).

use anyhow::{Context, Result, bail};
use lifelong_rundir::files;
use std::path::Path;
use std::process::ExitCode;

pub fn node(name: &str, run_dir: &Path) -> Result<ExitCode> {
    let nodes = lifelong_graph::parse_process(name).map_err(|e| anyhow::anyhow!("node {e}"))?;
    let name = lifelong_graph::process_name(&nodes);
    use std::sync::Arc;
    let (spec, launch) = lifelong_graph::read_resolved(run_dir).map_err(anyhow::Error::msg)?;
    let lifelong_graph::Wiring::MultiProcess(transport) = launch.wiring else {
        bail!(
            "{} is an in-process run: its nodes are not separate processes",
            run_dir.display()
        );
    };

    let ros = match launch.ros_domain_id {
        Some(d) => Some(lifelong_bus::RosContext::new(d, &spec.config.ros.networks)?),
        None => None,
    };
    if let Some(r) = &ros {
        // Before any of its writers exist: the launcher reads this line from the node's pipe
        // and takes this participant's messages as the run's (strangers' it leaves out).
        println!("{}", r.participant_id().announcement());
    }
    let live = Arc::new(lifelong_graph::Live::default());
    {
        let live = live.clone();
        let _ =
            ctrlc::set_handler(move || live.stop.store(true, std::sync::atomic::Ordering::Relaxed));
    }
    if nodes.len() > 1 && !spec.config.compose_env_actor {
        bail!(
            "{}: this run does not compose {name} (transport.compose): start its nodes one by one",
            run_dir.display()
        );
    }
    // Each node of the process gets its own ROS node.
    let context =
        |_| lifelong_graph::NodeContext::for_process(spec.clone(), ros.clone(), live.clone());
    match lifelong_graph::run_process(&nodes, context, &transport) {
        Ok(summary) => {
            tracing::info!("node {name} finished: {summary}");
            let usage = ResourceUsage::of_this_process();
            tracing::info!(
                "node {name}: peak memory {:.1} MiB, CPU {:.2} s",
                usage.peak_rss_mib,
                usage.cpu_seconds
            );
            usage.append(run_dir, &name)?;
            Ok(ExitCode::SUCCESS)
        }
        Err(lifelong_graph::NodeError::Stopped) => {
            tracing::info!("node {name} stopped");
            Ok(ExitCode::from(lifelong_launch::EXIT_STOPPED as u8))
        }
        Err(e) => {
            tracing::error!("node {name} failed: {e}");
            Ok(ExitCode::FAILURE)
        }
    }
}

/// What a node process used, from `getrusage`.
pub struct ResourceUsage {
    /// Peak resident set size.
    pub peak_rss_mib: f64,
    /// User plus system CPU time.
    pub cpu_seconds: f64,
}

impl ResourceUsage {
    /// This process's usage so far.
    pub fn of_this_process() -> Self {
        // SAFETY: getrusage fills the struct it is given and reads nothing else.
        let mut u: libc::rusage = unsafe { std::mem::zeroed() };
        unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) };
        let secs = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
        ResourceUsage {
            // Linux reports ru_maxrss in KiB.
            peak_rss_mib: u.ru_maxrss as f64 / 1024.0,
            cpu_seconds: secs(u.ru_utime) + secs(u.ru_stime),
        }
    }

    /// Appends `node,peak_rss_mib,cpu_seconds` to `<run_dir>/resources.csv` (one short append
    /// per process, so the nodes of a run can write it side by side).
    pub fn append(&self, run_dir: &Path, node: &str) -> Result<()> {
        use std::io::Write;
        let path = run_dir.join(files::RESOURCES);
        let open = |new: bool| {
            std::fs::OpenOptions::new()
                .create_new(new)
                .create(!new)
                .append(true)
                .open(&path)
        };
        // The process that creates the file writes the header with its row, in one write.
        let (mut f, header) = match open(true) {
            Ok(f) => (f, format!("{}\n", files::RESOURCES_HEADER.join(","))),
            Err(_) => (
                open(false).with_context(|| format!("opening {}", path.display()))?,
                String::new(),
            ),
        };
        let line = format!(
            "{header}{node},{:.1},{:.3}\n",
            self.peak_rss_mib, self.cpu_seconds
        );
        f.write_all(line.as_bytes())
            .with_context(|| format!("writing {}", path.display()))
    }
}
