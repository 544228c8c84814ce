//! `lifelong run`: one experiment with one seed, the node graph in this process, ROS 2 on.

use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressStyle};
use lifelong_bus::RosContext;
use lifelong_config::Overrides;
use lifelong_config::{LinkMedia, LinkMedium, TransportMode};
use lifelong_graph::{
    Launch, LinkTransport, Live, RunSpec, Wiring, run_in_process, write_resolved,
};
use lifelong_rundir::checkpoints::{self, logged_steps};
use lifelong_rundir::{RunLock, RunStatus, files};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

/// Arguments of `lifelong run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// Experiment config file, or the name of an experiment preset.
    #[arg(required_unless_present = "resume")]
    pub config: Option<String>,
    /// Continue the run in this directory from its last checkpoint (its config, seed and steps
    /// come from its config.resolved.json).
    #[arg(long, value_name = "RUN_DIR", conflicts_with_all = ["config", "algo", "fidelity", "steps", "seed", "out", "ns", "force", "compress"])]
    pub resume: Option<PathBuf>,
    /// Run the five nodes as threads of this process (default: as processes, per the config's
    /// transport.mode).
    #[arg(long)]
    pub in_process: bool,
    /// Use this algorithm preset instead of the config's.
    #[arg(long)]
    pub algo: Option<String>,
    /// Reproduce the reference code's quirks instead of the config's `fidelity`: `reference`
    /// (all of them), `corrected` (none), or quirk names separated by commas
    /// (`vision_scaled_by_255`, `icm_reference_pairs`; docs/fidelity.md).
    #[arg(long, value_parser = lifelong_config::Fidelity::parse_flag)]
    pub fidelity: Option<lifelong_config::Fidelity>,
    /// Environment steps (default: the config's total_steps).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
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
    /// Play the experiment N times faster: every shift period and step and the step budget
    /// divided by N; the experiment is renamed `<name>_x<N>` so its runs stay apart.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
    pub compress: u64,
}

/// Runs and returns the run directory.
pub fn run(args: &RunArgs) -> Result<PathBuf> {
    if let Some(dir) = &args.resume {
        return resume(args, dir);
    }
    let overrides = Overrides {
        algorithm_preset: args.algo.clone(),
        fidelity: args.fidelity,
    };
    let name = args
        .config
        .as_deref()
        .expect("clap requires CONFIG without --resume");
    let mut config = crate::experiments::load_experiment(name, &overrides)?;
    crate::experiments::compress_experiment(&mut config, args.compress)?;
    crate::experiments::check_memory(&config)?;
    let seed = args.seed.unwrap_or(config.seeds[0]);
    let total_steps = args.steps.unwrap_or(config.steps.total_steps);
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
    let run_dir = out.join(config.run_dir_name(seed));
    let domain = if args.no_ros {
        None
    } else {
        Some(lifelong_bus::domain_id_from(
            args.domain,
            config.ros.domain_id,
        )?)
    };
    if run_dir.exists() && !args.force {
        bail!(
            "{} exists: pass --force to replace it, or --out for another place",
            run_dir.display()
        );
    }
    let claim = match domain {
        Some(d) => Some(claim_namespace(d, &config.ros.networks, &namespace)?),
        None => None,
    };
    if run_dir.exists() {
        // Not even --force deletes the files of a run that is still going.
        if let Some(holder) = RunLock::holder(&run_dir)? {
            return Err(lifelong_rundir::RunDirError::Locked {
                dir: run_dir,
                holder,
            }
            .into());
        }
        std::fs::remove_dir_all(&run_dir)
            .with_context(|| format!("cannot remove {}", run_dir.display()))?;
    }
    std::fs::create_dir_all(&run_dir)
        .with_context(|| format!("cannot create {}", run_dir.display()))?;
    let lock = lock_run_dir(&run_dir)?;

    let in_process = args.in_process || config.transport == TransportMode::InProcess;
    let links = (!in_process).then_some(config.links);
    if links.is_some_and(|l| l.uses(LinkMedium::Dds)) && args.no_ros {
        bail!(
            "transport links {} travel over ROS 2 topics (dds): the run cannot go with --no-ros",
            config.links.describe()
        );
    }
    let spec = RunSpec {
        config: config.clone(),
        seed,
        total_steps,
        namespace: namespace.clone(),
        run_dir: run_dir.clone(),
        patience: Duration::from_secs(args.patience),
        resume_step: None,
    };
    execute(spec, links, domain, lock, claim)
}

/// Takes the lock a launcher holds on its run directory while it runs (a second launcher on it,
/// `--resume` or `--force`, is refused with who holds it).
fn lock_run_dir(dir: &std::path::Path) -> Result<RunLock> {
    let holder = format!(
        "lifelong run, pid {}, since {}",
        std::process::id(),
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_secs())
            .unwrap_or(0)
    );
    Ok(RunLock::acquire(dir, &holder)?)
}

/// How long a launcher listens for another live run in its namespace before it starts: the
/// time DDS discovery takes on loopback, with room to spare.
const NAMESPACE_PROBE: Duration = Duration::from_millis(1500);

/// The topic (relative to the run's namespace) on which each launcher claims its namespace
/// before it starts: `lifelong_msgs/Progress` with the launcher's wall-clock start in `stamp`
/// and a random number in `step`, kept (transient-local) for as long as the launcher runs.
const CLAIM_TOPIC: &str = "launcher/claim";

/// A launcher's claim on its namespace, held for the whole run: later launchers see it even
/// before the run's own topics are up.
pub struct NamespaceClaim {
    _publisher: lifelong_bus::RosPublisher<lifelong_msgs::Progress>,
    _ros: RosContext,
}

/// Claims `namespace` on `domain`, or refuses to start a run there because another live run
/// already is: both would take every injected command, and their topics would mix.
///
/// Two signs of another run: its shift scheduler's plan on `shift/schedule` together with its
/// env's progress (both transient-local, so a reader that joins gets them within discovery
/// time; a run that ended has no writer left; a plan alone is not taken for a run), and another
/// launcher's claim on [`CLAIM_TOPIC`]. Two launchers that start at the same instant
/// both see both claims, and the one whose claim is earlier (start time, then the random
/// number) goes on while the other refuses: never both. Best effort against a peer slower to
/// discover than [`NAMESPACE_PROBE`].
fn claim_namespace(
    domain: u16,
    networks: &[std::net::Ipv4Addr],
    namespace: &str,
) -> Result<NamespaceClaim> {
    let ros = RosContext::new(domain, networks)?;
    let mut node = ros.node(namespace, "launcher")?;
    let schedules = node.subscription::<lifelong_msgs::ShiftSchedule>(
        lifelong_graph::topics::SHIFT_SCHEDULE,
        lifelong_bus::qos::state(),
    )?;
    let claims =
        node.subscription::<lifelong_msgs::Progress>(CLAIM_TOPIC, lifelong_bus::qos::state())?;
    // A live run's env keeps its last progress messages for late readers; a schedule alone,
    // with no progress beside it, is no run (one stranger's fake schedule once kept every new
    // run off the namespace).
    let progress = node.subscription::<lifelong_msgs::Progress>(
        lifelong_graph::topics::PROGRESS,
        lifelong_bus::qos::record(true),
    )?;
    let publisher =
        node.publisher::<lifelong_msgs::Progress>(CLAIM_TOPIC, lifelong_bus::qos::state())?;
    let started = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap_or_default();
    let nonce =
        lifelong_numerics::rng::mix64(started.as_nanos() as u64 ^ u64::from(std::process::id()));
    let mine = lifelong_msgs::Progress {
        stamp: lifelong_msgs::Time {
            sec: started.as_secs() as i32,
            nanosec: started.subsec_nanos(),
        },
        run: namespace.to_string(),
        node: "launcher".into(),
        step: nonce,
        metrics: vec![lifelong_msgs::Metric {
            name: "pid".into(),
            value: f64::from(std::process::id()),
        }],
    };
    let key = |c: &lifelong_msgs::Progress| (c.stamp.sec, c.stamp.nanosec, c.step);
    publisher.publish(mine.clone())?;
    let deadline = Instant::now() + NAMESPACE_PROBE;
    let mut plan: Option<(lifelong_msgs::ShiftSchedule, lifelong_bus::ParticipantId)> = None;
    let mut progress_heard = false;
    while Instant::now() < deadline {
        if let Some((p, writer)) = schedules.try_take_from() {
            plan = Some((p, writer.participant()));
        }
        progress_heard |= progress.try_take().is_some();
        if let (Some((plan, _)), true) = (&plan, progress_heard) {
            bail!(
                "another run is live in namespace {namespace} on ROS domain {domain} (its shift scheduler publishes {namespace}/{} for a {} world with {} shift(s)): \
                 two runs there would both take every injected shift; give this one another namespace (--ns) or domain (--domain)",
                lifelong_graph::topics::SHIFT_SCHEDULE,
                plan.world,
                plan.shifts.len()
            );
        }
        while let Some(other) = claims.try_take() {
            if key(&other) < key(&mine) {
                let pid = other
                    .metrics
                    .iter()
                    .find(|m| m.name == "pid")
                    .map_or("?".to_string(), |m| m.value.to_string());
                bail!(
                    "another launcher (pid {pid}) claimed namespace {namespace} on ROS domain {domain} first (its claim is older than this one's): \
                     two runs there would both take every injected shift; give this one another namespace (--ns) or domain (--domain)"
                );
            }
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    if let Some((plan, participant)) = plan {
        eprintln!(
            "warning: participant {participant} publishes a shift schedule on {namespace}/{} ({} world, {} shift(s)) on ROS domain {domain}, but no run there shows progress: \
             not a live run (a program posing as one?); this run goes on, and its commands answer only to its own scheduler",
            lifelong_graph::topics::SHIFT_SCHEDULE,
            plan.world,
            plan.shifts.len()
        );
    }
    // The probe's node leaves the ROS graph (the run's launcher node comes next); its writer
    // and the participant stay, holding the claim.
    drop((schedules, claims, progress, node));
    Ok(NamespaceClaim {
        _publisher: publisher,
        _ros: ros,
    })
}

/// The steps a run directory's action log holds (a byte per step).
/// `lifelong run --resume RUN_DIR`: the newest checkpoint whose steps the action log covers.
fn resume(args: &RunArgs, dir: &std::path::Path) -> Result<PathBuf> {
    let (mut spec, launch) = lifelong_graph::read_resolved(dir).map_err(anyhow::Error::msg)?;
    // Before anything is read for the resume, so no other launcher changes the files meanwhile.
    let lock = lock_run_dir(dir)?;
    // Decided before any node starts (and so before the env rewrites the action log): a
    // damaged newest checkpoint is set aside and the one before it taken.
    let point = checkpoints::resume_point(dir, spec.total_steps, |bytes| {
        lifelong_learner::checkpoint::verify(bytes).map_err(|e| e.to_string())
    })?;
    for note in &point.notes {
        eprintln!("warning: {note}");
    }
    let step = point.step;
    verify_seal(dir, &spec, step, point.seal)?;
    // The live changes the resumed nodes replay, read whole before any node starts: a damaged
    // params.csv refuses the resume with its line.
    lifelong_graph::live_settings::read_log(dir)?;
    spec.resume_step = Some(step);
    spec.patience = Duration::from_secs(args.patience);
    let links = match launch.wiring {
        Wiring::MultiProcess(t) if !args.in_process => Some(t.media),
        _ => None,
    };
    // The run goes on as it was launched: ROS on its domain, or off if it ran with --no-ros.
    let launched = lifelong_rundir::relaunch::Launched {
        ros_domain: launch.ros_domain_id,
        dds_links: links.is_some_and(|l| l.uses(LinkMedium::Dds)),
    };
    let asked = lifelong_rundir::relaunch::Asked {
        no_ros: args.no_ros,
        domain: args.domain,
    };
    let domain = lifelong_rundir::relaunch::resume_domain(launched, asked).map_err(|e| {
        anyhow::anyhow!(
            "{e} (as {} records)",
            dir.join(files::CONFIG_RESOLVED).display()
        )
    })?;
    let claim = match domain {
        Some(d) => Some(claim_namespace(
            d,
            &spec.config.ros.networks,
            &spec.namespace,
        )?),
        None => None,
    };
    println!(
        "resuming {} at step {step} of {} (replaying the logged actions up to it)",
        dir.display(),
        spec.total_steps
    );
    execute(spec, links, domain, lock, claim)
}

/// Checks the run directory against `seal`, the seal of the checkpoint at `step` that a resume
/// starts from (see [`lifelong_rundir::seal`]): refused, naming the file and the field, before
/// anything is touched. A checkpoint of a build that did not seal them resumes with a warning.
fn verify_seal(
    dir: &Path,
    spec: &RunSpec,
    step: u64,
    seal: Option<lifelong_rundir::seal::Seal>,
) -> Result<()> {
    let path = checkpoints::checkpoint_path(dir, step);
    let Some(seal) = seal else {
        eprintln!(
            "warning: {} was written by a build that did not seal its checkpoints: that the action log, train.csv and config.resolved.json belong to it is not checked",
            path.display()
        );
        return Ok(());
    };
    let config = spec.config.to_json();
    let now = lifelong_rundir::seal::RunIdentity {
        config: &config,
        seed: spec.seed,
        total_steps: spec.total_steps,
    };
    seal.verify(dir, &path, step, now)
        .context("refusing to resume: the run directory's files do not belong together")?;
    Ok(())
}

/// Launches a prepared run, waits for it and writes `run.json`.
/// `links` is `None` for an in-process run (every link in memory). `lock` is held to the end.
fn execute(
    spec: RunSpec,
    links: Option<LinkMedia>,
    domain: Option<u16>,
    lock: RunLock,
    _claim: Option<NamespaceClaim>,
) -> Result<PathBuf> {
    let config = spec.config.clone();
    let (total_steps, run_dir) = (spec.total_steps, spec.run_dir.clone());
    let namespace = spec.namespace.clone();
    // Before the nodes write anything: a resume reads the earlier launches' segments from the
    // run.json that the end of this launch replaces.
    let provenance = crate::provenance::segments(&run_dir, spec.resume_step);
    let launch = Launch {
        wiring: match links {
            None => Wiring::InProcess,
            Some(media) => Wiring::MultiProcess(LinkTransport {
                shm_prefix: media.uses(LinkMedium::Shm).then(fresh_shm_prefix),
                media,
            }),
        },
        ros_domain_id: domain,
    };
    write_resolved(&spec, &launch)?;
    if matches!(&launch.wiring, Wiring::MultiProcess(t) if t.shm_prefix.is_some()) {
        remove_abandoned_shared_memory();
    }
    let live = Arc::new(Live::default());
    {
        let live = live.clone();
        // First Ctrl-C (or SIGTERM) stops the nodes cleanly; their files are flushed.
        let _ = ctrlc::set_handler(move || live.stop.store(true, Ordering::Relaxed));
    }
    let ros = match domain {
        Some(d) => Some(RosContext::new(d, &config.ros.networks)?),
        None => None,
    };
    announce(&spec, &launch, ros.as_ref());
    // The participants whose messages the bar and the recording take: this process's, and each
    // node process's as it announces itself on its pipe.
    let participants = lifelong_bus::trust::RunParticipants::default();
    if let Some(r) = &ros {
        participants.admit(r.participant_id());
    }
    // Before the nodes start, so it hears their first messages (the signal writers also keep
    // their last ones for a reader that matches late).
    let recorder = match domain {
        Some(d) if config.ros.record => start_recorder(&spec, d, &participants),
        _ => None,
    };

    let started = Instant::now();
    let bar = ProgressBar::new(total_steps);
    bar.set_style(
        ProgressStyle::with_template("{bar:32} {pos}/{len} steps  {per_sec}  {msg}")
            .expect("a valid template")
            .progress_chars("=> "),
    );
    let outcome = match &launch.wiring {
        Wiring::InProcess => run_threads(spec, ros, &live, &bar)?,
        Wiring::MultiProcess(t) => crate::supervise::run_processes(
            &run_dir,
            &config,
            t.shm_prefix.as_deref(),
            ros.as_ref().map(|context| crate::supervise::RunOnRos {
                context,
                namespace: &spec.namespace,
                participants: &participants,
            }),
            &live,
            &bar,
        )?,
    };
    bar.finish_and_clear();
    let elapsed = started.elapsed().as_secs_f64();
    // A recording that fails loses the recording, never the run.
    let recorded = recorder.map(|r| r.finish());
    // A directory removed (or replaced) while the run went on holds none of its files: the run
    // failed, whatever its nodes said, and nothing is written at that path.
    if let Err(e) = lock.still_in_place() {
        eprintln!("error: {e}");
        for (node, error) in &outcome.failures {
            eprintln!("node {node}: {error}");
        }
        bail!("run failed: {e}");
    }
    // A run that did not finish ends in record_outcome's error: what its recording holds is
    // said first. One that failed mid-way may have logged what it never sent: only the gaps
    // and strangers are counted then.
    let recorded = match recorded {
        Some(r) if !outcome.failures.is_empty() => {
            let stopped = live.stopped() && outcome.failures.iter().all(|(_, e)| e == "stopped");
            report_recording(r, &run_dir, &namespace, domain, stopped);
            None
        }
        other => other,
    };
    record_outcome(&run_dir, &launch, &outcome, &live, elapsed, provenance)?;
    let detection =
        lifelong_graph::detection::write(&run_dir, total_steps, config.changepoint.max_delay)
            .map_err(|e| anyhow::anyhow!("detection.csv: {e}"))?;
    println!(
        "{total_steps} steps in {elapsed:.1} s ({:.0} steps/s){}",
        total_steps as f64 / elapsed,
        outcome
            .summary
            .map(|s| format!(": {s}"))
            .unwrap_or_default()
    );
    if let Some(best) = lifelong_graph::detection::best(&detection) {
        println!(
            "changepoints: {} ({}) found {} of {} shifts, median delay {} steps, {} false alarm(s) (detection.csv)",
            best.component,
            best.detector,
            best.score.detected,
            best.score.shifts,
            best.score.median_delay(),
            best.score.false_alarms
        );
    }
    if let Some(recorded) = recorded {
        report_recording(recorded, &run_dir, &namespace, domain, true);
    }
    println!("results: {}", run_dir.display());
    Ok(run_dir)
}

/// Starts recording the run's ROS traffic on domain `domain` into the run directory; a
/// recorder that cannot start loses the recording, never the run.
fn start_recorder(
    spec: &RunSpec,
    domain: u16,
    participants: &lifelong_bus::trust::RunParticipants,
) -> Option<lifelong_bus::record::Recorder> {
    let path = spec
        .run_dir
        .join(lifelong_bus::record::file_name(spec.resume_step));
    let networks = &spec.config.ros.networks;
    let run = participants.clone();
    match lifelong_bus::record::Recorder::start(&path, &spec.namespace, domain, networks, run) {
        Ok(r) => Some(r),
        Err(e) => {
            eprintln!("warning: {e}; the run goes on unrecorded");
            None
        }
    }
}

/// Says where the recording is and what it lacks: messages of the run its recorder never got
/// (gaps in the writers' numbers; and, when `compare_with_files`, fewer messages than the run's
/// files log one per message), and strangers' messages it left out.
fn report_recording(
    recorded: Result<lifelong_bus::record::Recorded, lifelong_bus::record::RecordError>,
    run_dir: &Path,
    namespace: &str,
    domain: Option<u16>,
    compare_with_files: bool,
) {
    let r = match recorded {
        Ok(r) => r,
        Err(e) => return eprintln!("warning: {e}"),
    };
    println!(
        "recording: {} ({} messages; ros2 bag info, Foxglove, or the mcap Python package read it)",
        r.path.display(),
        r.total()
    );
    let mut lacks: Vec<String> = r
        .missed
        .iter()
        .map(|(topic, n)| format!("{n} on {topic} (gaps in its writers' numbers)"))
        .collect();
    if compare_with_files {
        lacks.extend(r.lacking(run_dir, namespace).iter().map(|l| {
            format!(
                "{} on {} ({} recorded, {} rows in {})",
                l.logged - l.recorded,
                l.topic,
                l.recorded,
                l.logged,
                l.file
            )
        }));
    }
    if !lacks.is_empty() {
        eprintln!(
            "warning: the recording lacks some of the run's messages: {}. Its reader fell behind (this launcher was stopped or starved) and the writers let them go; the run's CSV files hold them",
            lacks.join(", ")
        );
    }
    if r.strangers.messages > 0 {
        eprintln!(
            "warning: the recording left out {} on the run's topics (namespace {namespace}, domain {}): another program writes there",
            r.strangers,
            domain.map_or("-".to_string(), |d| d.to_string())
        );
    }
}

/// An iceoryx2 prefix no other run of this host uses: the launcher's pid and a mix of the time.
fn fresh_shm_prefix() -> String {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0);
    let pid = std::process::id();
    lifelong_bus::shm::run_prefix(
        pid,
        lifelong_numerics::rng::mix64(nanos ^ pid as u64) as u32,
    )
}

/// The run's first line: what runs, how, and where on ROS.
fn announce(spec: &RunSpec, launch: &Launch, ros: Option<&RosContext>) {
    let config = &spec.config;
    let (seed, total_steps, namespace) = (spec.seed, spec.total_steps, &spec.namespace);
    match ros {
        Some(r) => println!(
            "run {} (seed {seed}, {total_steps} steps, {} over {}) as ROS 2 nodes in {namespace} on domain {} (interfaces {})",
            config.name,
            launch.wiring.mode(),
            launch.wiring.links(),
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
            "run {} (seed {seed}, {total_steps} steps, {}), ROS off",
            config.name,
            launch.wiring.mode()
        ),
    }
}

/// The five nodes as threads of this process, to the end.
fn run_threads(
    spec: RunSpec,
    ros: Option<RosContext>,
    live: &Arc<Live>,
    bar: &ProgressBar,
) -> Result<Outcome> {
    let graph = {
        let live = live.clone();
        std::thread::spawn(move || run_in_process(spec, ros, live, None))
    };
    while !graph.is_finished() {
        show(bar, live);
        std::thread::sleep(Duration::from_millis(100));
    }
    let report = graph
        .join()
        .map_err(|_| anyhow::anyhow!("the node graph panicked"))?;
    let summary = report.env.as_ref().ok().map(|env| {
        format!(
            "{} steps, mean reward {:.4}, {} shift event(s), {} changepoint(s)",
            env.steps,
            env.reward_sum / env.steps.max(1) as f64,
            env.events,
            report.curiosity.as_ref().copied().unwrap_or(0)
        )
    });
    Ok(Outcome {
        failures: report
            .failures()
            .into_iter()
            .map(|(n, e)| (n.to_string(), e))
            .collect(),
        summary,
    })
}

/// Writes `run.json` (finished, interrupted or failed, each failure, and the provenance of each
/// launch), and turns an ending other than finished into the command's error.
fn record_outcome(
    run_dir: &Path,
    launch: &Launch,
    outcome: &Outcome,
    live: &Live,
    elapsed: f64,
    provenance: Vec<serde_json::Value>,
) -> Result<()> {
    let failures = &outcome.failures;
    let status = if failures.is_empty() {
        RunStatus::Finished
    } else if live.stopped() && failures.iter().all(|(_, e)| e == "stopped") {
        RunStatus::Interrupted
    } else {
        RunStatus::Failed
    };
    let run_json = serde_json::json!({
        "status": status.as_str(),
        "mode": launch.wiring.mode(),
        "seconds": elapsed,
        "failures": failures.iter().map(|(n, e)| serde_json::json!({"node": n, "error": plain_text(e)})).collect::<Vec<_>>(),
        "provenance": provenance,
    });
    lifelong_rundir::write_atomic(
        &run_dir.join(files::RUN_JSON),
        serde_json::to_string_pretty(&run_json)?.as_bytes(),
    )
    .with_context(|| {
        let first = failures
            .first()
            .map(|(n, e)| format!(" (node {n}: {})", plain_text(e)))
            .unwrap_or_default();
        format!(
            "the run {status}{first}, and its status could not be saved; `lifelong run --resume {}` continues it once there is room",
            run_dir.display()
        )
    })?;
    if status == RunStatus::Interrupted {
        // The progress counter is fed by ROS; without it the action log (flushed as the env
        // stopped) says how far the run got.
        return Err(Interrupted {
            run_dir: run_dir.to_path_buf(),
            step: live.step.load(Ordering::Relaxed).max(logged_steps(run_dir)),
        }
        .into());
    }
    if status != RunStatus::Finished {
        for (node, error) in failures {
            eprintln!("node {node}: {error}");
        }
        bail!("run {status}; its files are in {}", run_dir.display());
    }
    Ok(())
}

/// How the nodes of a run ended.
pub struct Outcome {
    /// Each failed node and why.
    pub failures: Vec<(String, String)>,
    /// A line about the run, when known.
    pub summary: Option<String>,
}

/// A run stopped by Ctrl-C or SIGTERM: its files are consistent up to its last checkpoint and
/// `--resume` continues it. The command exits with 130, as a shell's interrupted command does.
#[derive(Debug)]
pub struct Interrupted {
    /// The run's directory.
    pub run_dir: PathBuf,
    /// The environment steps it had taken.
    pub step: u64,
}

impl std::fmt::Display for Interrupted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "run interrupted at step {}; continue it with `lifelong run --resume {}`",
            self.step,
            self.run_dir.display()
        )
    }
}

impl std::error::Error for Interrupted {}

/// `text` without terminal escape sequences (colours from a node's log lines), for files.
fn plain_text(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut chars = text.chars();
    while let Some(c) = chars.next() {
        if c == '\u{1b}' {
            // CSI: ESC [ parameters ... final byte in @..~
            if chars.next() == Some('[') {
                for c in chars.by_ref() {
                    if ('@'..='~').contains(&c) {
                        break;
                    }
                }
            }
        } else {
            out.push(c);
        }
    }
    out
}

/// Updates the progress bar from the live counters.
pub fn show(bar: &ProgressBar, live: &Live) {
    bar.set_position(live.step.load(Ordering::Relaxed));
    let reward = live.reward_milli.load(Ordering::Relaxed) as f64 / 1000.0;
    let cp = live.last_changepoint.lock().expect("not poisoned").clone();
    let cp = cp
        .map(|(s, c)| format!("  last changepoint: {c} at {s}"))
        .unwrap_or_default();
    bar.set_message(format!("reward/step {reward:+.3}{cp}"));
}

/// Removes what runs whose launcher was killed (SIGKILL, a closed session) left in shared
/// memory, saying so: their nodes stop with the launcher, but the files that outlive the nodes
/// would stay in /dev/shm until reboot.
fn remove_abandoned_shared_memory() {
    for (prefix, outcome) in lifelong_bus::shm::remove_abandoned_runs() {
        match outcome {
            Ok(n) => eprintln!(
                "removed {n} shared-memory file(s) of run {prefix}, whose launcher is gone"
            ),
            Err(e) => tracing::debug!("left the shared memory of {prefix}: {e}"),
        }
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn run_json_errors_carry_no_terminal_colours() {
        assert_eq!(
            super::plain_text("\u{1b}[31mERROR\u{1b}[0m link \u{1b}[1;2mx\u{1b}[0m: gone"),
            "ERROR link x: gone"
        );
        assert_eq!(super::plain_text("plain"), "plain");
    }
}
