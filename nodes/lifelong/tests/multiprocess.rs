//! The five nodes as processes over shared memory: the same files as in-process mode, byte for
//! byte, and a clear end when a node dies. ROS is off here (the interop scripts run it with ROS).

mod common;

use common::*;
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::{Duration, Instant};

/// Runs `config` twice, with `args` and with `--in-process` (plus `common` for both), and
/// returns the two run directories.
fn run_both(dir: &Path, config: &Path, args: &[&str], common: &[&str]) -> [PathBuf; 2] {
    let mut runs = Vec::new();
    for (mode, extra) in [("first", args), ("in", &["--in-process"][..])] {
        let out = dir.join(mode);
        let o = lifelong()
            .arg("run")
            .arg(config)
            .args(common)
            .args(extra)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "{mode}: {}{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        );
        runs.push(only_run_dir(&out));
    }
    runs.try_into().unwrap()
}

fn assert_same_files(runs: &[PathBuf; 2], files: &[&str]) {
    for file in files {
        let a = std::fs::read_to_string(runs[0].join(file)).unwrap();
        assert!(!a.is_empty(), "{file} is empty");
        assert_eq!(
            a,
            std::fs::read_to_string(runs[1].join(file)).unwrap(),
            "{file} differs from the in-process run's"
        );
    }
}

/// Runs `config` multi-process into `out` (its run directory `run`), kills `node` with SIGKILL
/// once the learner's checkpoint at `step` exists, and checks that the run failed.
fn kill_after_checkpoint(
    config: &Path,
    args: &[&str],
    out: &Path,
    run: &Path,
    step: u64,
    node: &str,
) {
    let launcher = lifelong()
        .arg("run")
        .arg(config)
        .args(args)
        .arg("--out")
        .arg(out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    track(&launcher);
    let deadline = Instant::now() + Duration::from_secs(180);
    while !run
        .join(format!("checkpoints/learner-{step}.ckpt"))
        .exists()
    {
        assert!(Instant::now() < deadline, "no checkpoint at {step}");
        std::thread::sleep(Duration::from_millis(20));
    }
    let pid = pid_of(&format!("node {node} --run-dir {}", run.display()))
        .unwrap_or_else(|| panic!("the {node} process"));
    // SAFETY: kill(2) on a node process of the run this test started.
    assert_eq!(unsafe { libc::kill(pid, libc::SIGKILL) }, 0);
    let o = launcher.wait_with_output().unwrap();
    assert!(!o.status.success(), "the killed run must fail");
}

#[test]
fn multi_process_files_equal_in_process_files() {
    let _one = serial();
    let dir = temp_dir("same");
    let config = write_config(&dir, "");
    let runs = run_both(&dir, &config, &[], &["--steps", "30000", "--no-ros"]);
    let resolved: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(runs[0].join("config.resolved.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(resolved["run"]["mode"], "multi_process");
    for node in ["env", "actor", "learner", "curiosity", "shift_scheduler"] {
        assert!(
            runs[0].join("logs").join(format!("{node}.log")).exists(),
            "no log of {node}"
        );
    }
    let files = [
        "metrics.csv",
        "shifts.csv",
        "train.csv",
        "detector_signals.csv",
        "changepoints.csv",
        "commands.csv",
    ];
    assert_same_files(&runs, &files);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn ctrl_c_stops_a_run_cleanly_says_how_to_resume_and_exits_130() {
    let _one = serial();
    let dir = temp_dir("interrupt");
    let config = write_config(&dir, "");
    let out = dir.join("runs");
    let launcher = start_endless_run(&config, &out, true);
    let (run, prefix) = wait_until_under_way(&out);
    // SAFETY: kill(2) on the launcher we spawned and have not reaped: what Ctrl-C sends.
    assert_eq!(unsafe { libc::kill(launcher.id() as i32, libc::SIGINT) }, 0);
    let o = launcher.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(130), "{stderr}");
    assert!(
        stderr.contains(&format!(
            "continue it with `lifelong run --resume {}`",
            run.display()
        )),
        "{stderr}"
    );
    // Past the first shift at 8192, also with ROS off (it once said "at step 0" then).
    let step: u64 = stderr
        .split("run interrupted at step ")
        .nth(1)
        .and_then(|rest| rest.split(';').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no step in: {stderr}"));
    assert!(step >= 8192, "{stderr}");
    let status: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("run.json")).unwrap()).unwrap();
    assert_eq!(status["status"], "interrupted");
    assert_eq!(shm_files(&prefix), Vec::<String>::new());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_killed_launchers_nodes_stop_and_the_next_run_removes_its_shared_memory() {
    let _one = serial();
    let dir = temp_dir("launcher");
    let config = write_config(&dir, "");
    let out = dir.join("runs");
    let mut launcher = start_endless_run(&config, &out, false);
    let (run, prefix) = wait_until_under_way(&out);
    assert!(
        prefix.starts_with(&format!("lifelong_p{}_", launcher.id())),
        "the prefix {prefix} names the launcher {}",
        launcher.id()
    );
    // SAFETY: kill(2) on the launcher we spawned and have not reaped.
    assert_eq!(
        unsafe { libc::kill(launcher.id() as i32, libc::SIGKILL) },
        0
    );
    launcher.wait().unwrap();
    // Its nodes get SIGTERM from the kernel and stop.
    let deadline = Instant::now() + Duration::from_secs(20);
    while pid_of(&format!("--run-dir {}", run.display())).is_some() {
        assert!(
            Instant::now() < deadline,
            "the nodes of a killed launcher are still running"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    let left = shm_files(&prefix);
    assert!(
        !left.is_empty(),
        "with no launcher to clean up, files outlive the nodes"
    );
    // The next multi-process run removes them, and says so.
    let o = lifelong()
        .arg("run")
        .arg(&config)
        .args(["--steps", "2048", "--no-ros", "--out"])
        .arg(dir.join("next"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{o:?}");
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains(&format!("of run {prefix}, whose launcher is gone")),
        "{stderr}"
    );
    assert_eq!(shm_files(&prefix), Vec::<String>::new(), "was {left:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn dds_links_give_the_same_files_as_in_process() {
    // transport.mode dds: every link over ROS topics, as for nodes on several hosts. Slow (each
    // step is a DDS round trip), so a short run; ROS is on, so this runs in the test namespace.
    let _one = serial();
    let dir = temp_dir("dds");
    let config = write_config(&dir, "transport: {mode: dds}");
    let runs = run_both(&dir, &config, &[], &["--steps", "3000", "--domain", "71"]);
    let resolved: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(runs[0].join("config.resolved.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(resolved["run"]["links"], "dds");
    // One ROS node per process serves the loop and its links: ros2-client knows every writer's
    // readers (two nodes split its match events: "Publisher ... not known to node"), and the env
    // publishes /clock (a second node had declared it with another type).
    for node in ["env", "actor", "learner", "curiosity", "shift_scheduler"] {
        let log =
            std::fs::read_to_string(runs[0].join("logs").join(format!("{node}.log"))).unwrap();
        assert!(
            !log.contains("not known to node") && !log.contains("no /clock"),
            "{node}.log:\n{log}"
        );
    }
    assert_same_files(
        &runs,
        &[
            "metrics.csv",
            "shifts.csv",
            "train.csv",
            "detector_signals.csv",
        ],
    );
    // PPO's weights (52,804 floats, 211 KB per version) cross DDS too.
    let ppo = run_both(
        &dir.join("ppo"),
        &config,
        &[],
        &["--steps", "4096", "--domain", "72", "--algo", "ppo"],
    );
    assert_same_files(&ppo, &["metrics.csv", "train.csv"]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn links_split_between_shm_and_dds_give_the_same_files_as_in_process() {
    // Env and actor in lock-step over shared memory; rollouts and PPO's weights over DDS, as
    // with the learner on another host.
    let _one = serial();
    let dir = temp_dir("split");
    let config = write_config(
        &dir,
        "transport: {mode: shm, links: {rollouts: dds, policy: dds}}",
    );
    let runs = run_both(
        &dir,
        &config,
        &[],
        &["--steps", "4096", "--domain", "73", "--algo", "ppo"],
    );
    let resolved: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(runs[0].join("config.resolved.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(
        resolved["run"]["links"],
        "steps=shm,actions=shm,rollouts=dds,intrinsic=shm,policy=dds,control=shm"
    );
    assert!(resolved["run"]["shm_prefix"].is_string());
    assert_same_files(&runs, &["metrics.csv", "train.csv", "detector_signals.csv"]);
    // Without ROS the DDS links cannot travel: refused before anything starts.
    let o = lifelong()
        .arg("run")
        .arg(&config)
        .args(["--no-ros", "--out"])
        .arg(dir.join("no_ros"))
        .output()
        .unwrap();
    assert!(!o.status.success());
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains("rollouts=dds") && stderr.contains("--no-ros"),
        "{stderr}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn env_and_actor_composed_in_one_process_give_the_same_files_as_in_process() {
    // transport.compose: env and actor as threads of one process, observations and actions in
    // memory; rollouts and PPO's weights still cross shared memory to the other processes.
    let _one = serial();
    let dir = temp_dir("compose");
    let config = write_config(&dir, "transport: {compose: [env, actor]}");
    let runs = run_both(
        &dir,
        &config,
        &[],
        &["--steps", "6144", "--no-ros", "--algo", "ppo"],
    );
    let logs: Vec<String> = std::fs::read_dir(runs[0].join("logs"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    let mut logs = logs;
    logs.sort();
    assert_eq!(
        logs,
        [
            "curiosity.log",
            "env+actor.log",
            "learner.log",
            "shift_scheduler.log"
        ],
        "four processes"
    );
    assert_same_files(&runs, &["metrics.csv", "train.csv", "detector_signals.csv"]);
    // A node of it cannot be started on its own, nor two nodes the run does not compose.
    let o = lifelong()
        .args(["node", "learner+curiosity", "--run-dir"])
        .arg(&runs[0])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains("a process runs one node, or env+actor"),
        "{stderr}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn ppo_and_dqn_multi_process_equal_in_process() {
    // The learner's weights cross shared memory to the actor after every update; the actor must
    // act on exactly the version the in-process run acts on, so the files match byte for byte.
    let _one = serial();
    let dir = temp_dir("learners");
    let config = write_config(&dir, "");
    let ppo = run_both(
        &dir.join("ppo"),
        &config,
        &[],
        &["--steps", "6144", "--no-ros", "--algo", "ppo"],
    );
    assert_same_files(&ppo, &["metrics.csv", "train.csv", "detector_signals.csv"]);
    let train = std::fs::read_to_string(ppo[0].join("train.csv")).unwrap();
    assert_eq!(
        train.lines().count(),
        1 + 2,
        "two updates (the last rollout is not learned from)"
    );

    // Reactive Exploration: the curiosity node scores each rollout and sends the intrinsic
    // rewards to the learner, which waits for them; the ICM and the reward model train on
    // every rollout. One pass per rollout keeps the test short.
    let icm = dir.join("icm.yaml");
    std::fs::write(
        &icm,
        "name: icm
world: {kind: jellybean}
algorithm: {preset: ppo_icm, curiosity: {epochs: 1, alpha: 0.5, beta: 0.2}}
",
    )
    .unwrap();
    let icm = run_both(
        &dir.join("icm"),
        &icm,
        &[],
        &["--steps", "6144", "--no-ros"],
    );
    assert_same_files(
        &icm,
        &[
            "metrics.csv",
            "train.csv",
            "curiosity.csv",
            "detector_signals.csv",
        ],
    );
    let train = std::fs::read_to_string(icm[0].join("train.csv")).unwrap();
    assert!(
        train
            .lines()
            .next()
            .unwrap()
            .contains(",state_reward_mean,model_reward_mean,mixed_reward_mean,conv1_dormant_0,"),
        "{train}"
    );
    assert_eq!(train.lines().count(), 1 + 2, "{train}");
    let curiosity = std::fs::read_to_string(icm[0].join("curiosity.csv")).unwrap();
    assert!(
        curiosity.starts_with(
            "step,first_step,steps,icm/forward_error,icm/inverse_error,reward_model/error,"
        ),
        "{curiosity}"
    );
    // Scored and trained on the two rollouts learned from; the last is only scored.
    assert_eq!(curiosity.lines().count(), 1 + 2, "{curiosity}");

    // DQN hands over 4 steps at a time and gets new weights after each gradient step.
    let cartpole = dir.join("dqn.yaml");
    std::fs::write(
        &cartpole,
        "name: dqn\nworld: {kind: cartpole}\nalgorithm: {preset: dqn, learning_starts: 500, target_update_interval: 500}\n",
    )
    .unwrap();
    let dqn = run_both(
        &dir.join("dqn"),
        &cartpole,
        &[],
        &["--steps", "3000", "--no-ros"],
    );
    assert_same_files(&dqn, &["metrics.csv", "train.csv"]);
    let rows: Vec<String> = std::fs::read_to_string(dqn[0].join("train.csv"))
        .unwrap()
        .lines()
        .map(String::from)
        .collect();
    // step 3000: (3000 - 500) / 4 = 625 gradient steps.
    assert!(rows[3].starts_with("3000,625,"), "{rows:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_run_killed_mid_way_resumes_to_the_same_files_as_an_uninterrupted_run() {
    // PPO+ICM (with the reward model) under a reward inversion, a checkpoint every 4096 steps,
    // with the reference code's quirks on (the policy's inputs divided by 255, the ICM on the
    // reference's pairs): the uninterrupted run is in-process, the killed one multi-process.
    // The learner is killed (SIGKILL) once its checkpoint at 8192 exists; both checkpoints are
    // then damaged (refused, nothing lost) and the older one restored; `--resume` replays the
    // logged actions up to the newest intact checkpoint the action log covers and goes on (the
    // curiosity models and the detectors are rebuilt by the replay). Every file must equal the
    // uninterrupted run's: no row twice, none missing, the same learning.
    let _one = serial();
    let dir = temp_dir("resume");
    let config = dir.join("resume.yaml");
    std::fs::write(
        &config,
        "name: resume\nworld: {kind: jellybean}\nshifts:\n  - kind: reward_inversion\n    schedule: {kind: toggle, period: 6000}\nalgorithm: {preset: ppo_icm, label: ppo, curiosity: {epochs: 1, alpha: 0.3, beta: 0.2}}\ncheckpoint_interval: 4096\nfidelity: reference\n",
    )
    .unwrap();
    let common = ["--steps", "16384", "--no-ros"];
    let whole = dir.join("whole");
    run_in_process(&config, &common, &whole);

    let out = dir.join("killed");
    let run = out.join("resume-ppo-seed1");
    kill_after_checkpoint(&config, &common, &out, &run, 8192, "learner");

    // Both checkpoints damaged: the resume refuses before anything of the run is touched, and
    // sets the damaged files aside.
    let ckpt = |step: u64| run.join(format!("checkpoints/learner-{step}.ckpt"));
    let intact = std::fs::read(ckpt(4096)).unwrap();
    let actions = std::fs::read(run.join("actions.u8")).unwrap();
    let metrics = std::fs::read(run.join("metrics.csv")).unwrap();
    for step in [4096, 8192] {
        let bytes = std::fs::read(ckpt(step)).unwrap();
        std::fs::write(ckpt(step), &bytes[..bytes.len() / 2]).unwrap();
    }
    let resume = || {
        lifelong()
            .arg("run")
            .arg("--resume")
            .arg(&run)
            .arg("--no-ros")
            .output()
            .unwrap()
    };
    let o = resume();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{stderr}");
    assert!(
        stderr.contains("learner-8192.ckpt: checkpoint is truncated or damaged")
            && stderr.contains("has no intact checkpoint to resume from"),
        "{stderr}"
    );
    assert_eq!(std::fs::read(run.join("actions.u8")).unwrap(), actions);
    assert_eq!(std::fs::read(run.join("metrics.csv")).unwrap(), metrics);
    assert!(run.join("checkpoints/learner-8192.ckpt.damaged").exists());
    // With the older one whole again, the resume starts from it.
    std::fs::write(ckpt(4096), &intact).unwrap();
    let o = resume();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(stdout.contains("at step 4096 of 16384"), "{stdout}");
    let resolved: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("config.resolved.json")).unwrap())
            .unwrap();
    assert_eq!(
        resolved["fidelity"],
        serde_json::json!({"vision_scaled_by_255": true, "icm_reference_pairs": true})
    );
    assert_same_files(
        &[run.clone(), whole.join("resume-ppo-seed1")],
        &[
            "metrics.csv",
            "shifts.csv",
            "train.csv",
            "detector_signals.csv",
            "changepoints.csv",
            "curiosity.csv",
        ],
    );
    // A finished run has nothing left to resume.
    let o = lifelong()
        .arg("run")
        .arg("--resume")
        .arg(&run)
        .arg("--no-ros")
        .output()
        .unwrap();
    assert!(!o.status.success());
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains("is complete (16384 steps): nothing to resume"),
        "{stderr}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn ppo_lstm_multi_process_killed_and_resumed_equals_an_uninterrupted_in_process_run() {
    // PPO-LSTM on CartPole: the actor carries the LSTM's state from step to step and both sides
    // reset it where the sequences start, so the multi-process run acts as the in-process one
    // does; killed after its checkpoint at 4096 and resumed, it replays its logged actions, and
    // the first policy after the checkpoint starts from a zero state as the original did.
    let _one = serial();
    let dir = temp_dir("lstm");
    let config = dir.join("lstm.yaml");
    std::fs::write(
        &config,
        "name: lstm\nworld: {kind: cartpole}\nalgorithm: {preset: ppo_lstm, lstm: {hidden_size: 32}}\ncheckpoint_interval: 4000\n",
    )
    .unwrap();
    let common = ["--steps", "10240", "--no-ros"];
    let whole = dir.join("whole");
    run_in_process(&config, &common, &whole);
    let whole = only_run_dir(&whole);

    let out = dir.join("killed");
    let run = out.join("lstm-ppo_lstm-seed1");
    kill_after_checkpoint(&config, &common, &out, &run, 4096, "env");
    let o = lifelong()
        .args(["run", "--resume"])
        .arg(&run)
        .arg("--no-ros")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_same_files(&[run, whole.clone()], &["metrics.csv", "train.csv"]);
    // Five rollouts of 2048, the last not learned from.
    let train = std::fs::read_to_string(whole.join("train.csv")).unwrap();
    assert_eq!(train.lines().count(), 1 + 4);
    let _ = std::fs::remove_dir_all(&dir);
}
