//! `lifelong run`: one experiment with one seed, the node graph in this process, ROS 2 on.

use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressStyle};
use lifelong_bus::RosContext;
use lifelong_config::Overrides;
use lifelong_graph::{Live, RunSpec, run_in_process};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

/// Arguments of `lifelong run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// Experiment config file, or the name of an experiment preset.
    pub config: String,
    /// Run the five nodes as threads of this process (the only mode so far: see the README).
    #[arg(long, default_value_t = true)]
    pub in_process: bool,
    /// Use this algorithm preset instead of the config's.
    #[arg(long)]
    pub algo: Option<String>,
    /// Environment steps (default: the config's total_steps).
    #[arg(long)]
    pub steps: Option<u64>,
    /// Seed (default: the config's first seed).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Directory for run directories (default: the config's output_dir).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// ROS namespace of the run's nodes (default: /<experiment>/seed<seed>).
    #[arg(long)]
    pub ns: Option<String>,
    /// ROS domain id (default: the config's, else ROS_DOMAIN_ID, else 0).
    #[arg(long)]
    pub domain: Option<u32>,
    /// Replace an existing run directory.
    #[arg(long)]
    pub force: bool,
    /// Run without ROS 2: no DDS participant, no topics (files only).
    #[arg(long)]
    pub no_ros: bool,
    /// Seconds a node waits for a peer before declaring it stuck.
    #[arg(long, default_value_t = 60)]
    pub patience: u64,
}

/// Runs and returns the run directory.
pub fn run(args: &RunArgs) -> Result<PathBuf> {
    let overrides = Overrides {
        algorithm_preset: args.algo.clone(),
    };
    let config = crate::load_experiment(&args.config, &overrides)?;
    let seed = args.seed.unwrap_or(config.seeds[0]);
    let total_steps = args.steps.unwrap_or(config.total_steps);
    let namespace = match &args.ns {
        Some(ns) => {
            lifelong_msgs::check_namespace(ns).map_err(|e| anyhow::anyhow!("--ns: {e}"))?;
            ns.clone()
        }
        None => config
            .ros
            .namespace
            .clone()
            .unwrap_or_else(|| RunSpec::default_namespace(&config.name, seed)),
    };
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| config.output_dir.clone());
    let run_dir = out.join(format!(
        "{}-{}-seed{seed}",
        config.name, config.algorithm.label
    ));
    if run_dir.exists() {
        if !args.force {
            bail!(
                "{} exists: pass --force to replace it, or --out for another place",
                run_dir.display()
            );
        }
        std::fs::remove_dir_all(&run_dir)
            .with_context(|| format!("cannot remove {}", run_dir.display()))?;
    }
    std::fs::create_dir_all(&run_dir)
        .with_context(|| format!("cannot create {}", run_dir.display()))?;

    let ros = if args.no_ros {
        None
    } else {
        let domain = lifelong_bus::domain_id(args.domain.or(config.ros.domain_id))?;
        Some(RosContext::new(domain, &config.ros.networks)?)
    };
    let mut resolved = config.to_json();
    resolved["run"] = serde_json::json!({
        "seed": seed,
        "total_steps": total_steps,
        "namespace": namespace,
        "ros_domain_id": ros.as_ref().map(|r| r.domain_id()),
        "mode": "in_process",
    });
    std::fs::write(
        run_dir.join("config.resolved.json"),
        serde_json::to_string_pretty(&resolved)?,
    )?;

    let spec = RunSpec {
        config: config.clone(),
        seed,
        total_steps,
        namespace: namespace.clone(),
        run_dir: run_dir.clone(),
        patience: Duration::from_secs(args.patience),
    };
    let live = Arc::new(Live::default());
    {
        let live = live.clone();
        // First Ctrl-C (or SIGTERM) stops the nodes cleanly; their files are flushed.
        let _ = ctrlc::set_handler(move || live.stop.store(true, Ordering::Relaxed));
    }
    match &ros {
        Some(r) => println!(
            "run {} (seed {seed}, {total_steps} steps) as ROS 2 nodes in {namespace} on domain {} (interfaces {})",
            config.name,
            r.domain_id(),
            config
                .ros
                .networks
                .iter()
                .map(|n| n.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
        None => println!(
            "run {} (seed {seed}, {total_steps} steps), ROS off",
            config.name
        ),
    }

    let started = Instant::now();
    let bar = ProgressBar::new(total_steps);
    bar.set_style(
        ProgressStyle::with_template("{bar:32} {pos}/{len} steps  {per_sec}  {msg}")
            .expect("a valid template")
            .progress_chars("=> "),
    );
    let graph = {
        let live = live.clone();
        std::thread::spawn(move || run_in_process(spec, ros, live, None))
    };
    while !graph.is_finished() {
        bar.set_position(live.step.load(Ordering::Relaxed));
        let reward = live.reward_milli.load(Ordering::Relaxed) as f64 / 1000.0;
        let cp = live.last_changepoint.lock().expect("not poisoned").clone();
        let cp = cp
            .map(|(s, c)| format!("  last changepoint: {c} at {s}"))
            .unwrap_or_default();
        bar.set_message(format!("reward/step {reward:+.3}{cp}"));
        std::thread::sleep(Duration::from_millis(100));
    }
    bar.finish_and_clear();
    let report = graph
        .join()
        .map_err(|_| anyhow::anyhow!("the node graph panicked"))?;
    let elapsed = started.elapsed().as_secs_f64();
    let failures = report.failures();
    let status = if failures.is_empty() {
        "finished"
    } else if live.stopped() && failures.iter().all(|(_, e)| e == "stopped") {
        "interrupted"
    } else {
        "failed"
    };
    let run_json = serde_json::json!({
        "status": status,
        "seconds": elapsed,
        "failures": failures.iter().map(|(n, e)| serde_json::json!({"node": n, "error": e})).collect::<Vec<_>>(),
    });
    std::fs::write(
        run_dir.join("run.json"),
        serde_json::to_string_pretty(&run_json)?,
    )?;
    if status != "finished" {
        for (node, error) in &failures {
            eprintln!("node {node}: {error}");
        }
        bail!("run {status}; its files are in {}", run_dir.display());
    }
    let env = report.env.as_ref().expect("finished");
    println!(
        "{} steps in {elapsed:.1} s ({:.0} steps/s), mean reward {:.4}, {} shift event(s), {} changepoint(s)",
        env.steps,
        env.steps as f64 / elapsed,
        env.reward_sum / env.steps.max(1) as f64,
        env.events,
        report.curiosity.as_ref().copied().unwrap_or(0)
    );
    println!("results: {}", run_dir.display());
    Ok(run_dir)
}
