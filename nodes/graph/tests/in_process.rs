//! The whole graph in one process, without ROS (the ROS side is tested in tests/ros.rs).

use lifelong_config::{Overrides, load_str};
use lifelong_graph::link::mem_link;
use lifelong_graph::{Live, RunSpec, run_in_process};
use lifelong_msgs::{ShiftCommand, ShiftSpec};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

fn run_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("lifelong-graph-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn spec(yaml: &str, steps: u64, dir: &Path) -> RunSpec {
    let config = load_str(yaml, "test.yaml", "test", &Overrides::default()).unwrap();
    RunSpec {
        namespace: RunSpec::default_namespace(&config.name, 1),
        seed: 1,
        total_steps: steps,
        run_dir: dir.to_path_buf(),
        patience: Duration::from_secs(30),
        resume_step: None,
        config,
    }
}

fn rows(dir: &Path, file: &str) -> Vec<Vec<String>> {
    std::fs::read_to_string(dir.join(file))
        .unwrap_or_else(|e| panic!("{file}: {e}"))
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(String::from).collect())
        .collect()
}

const INVERSION: &str = "
name: inversion
world: {kind: jellybean}
shifts:
  - kind: reward_inversion
    schedule: {kind: toggle, period: 20480}
algorithm: random
";

#[test]
fn reward_inversions_are_detected_right_after_they_happen() {
    let dir = run_dir("inversion");
    let report = run_in_process(
        spec(INVERSION, 81_920, &dir),
        None,
        Arc::new(Live::default()),
        None,
    );
    assert!(report.failures().is_empty(), "{:?}", report.failures());
    assert_eq!(report.env.as_ref().unwrap().steps, 81_920);
    assert_eq!(
        *report.learner.as_ref().unwrap(),
        39,
        "40 rollouts of 2048: versions 0 to 39"
    );

    let shifts = rows(&dir, "shifts.csv");
    let steps: Vec<&str> = shifts.iter().map(|r| r[0].as_str()).collect();
    assert_eq!(steps, ["20480", "40960", "61440"]);
    assert_eq!(
        rows(&dir, "metrics.csv").len(),
        82,
        "one row per 1000 steps, and the last partial window"
    );
    assert_eq!(rows(&dir, "train.csv").len(), 40);

    // Each inversion flips the reward of stepping onto green: found by the first rollout after it.
    let cps = rows(&dir, "changepoints.csv");
    let green: Vec<u64> = cps
        .iter()
        .filter(|r| r[2] == "reward_per_item/green")
        .map(|r| r[0].parse().unwrap())
        .collect();
    assert_eq!(green, [20480 + 2048, 40960 + 2048, 61440 + 2048]);
    // None long before the first shift, in any component.
    for r in &cps {
        let step: u64 = r[0].parse().unwrap();
        assert!(
            step > 20480 || !r[2].starts_with("reward"),
            "false alarm {r:?}"
        );
    }
    let signals = rows(&dir, "detector_signals.csv");
    assert!(
        signals.len() >= 40 * 9,
        "every component evaluated every rollout: {}",
        signals.len()
    );
}

#[test]
fn same_seed_gives_identical_files() {
    let yaml = "world: {kind: jellybean}\nshifts:\n  - kind: colour_swap\n    schedule: {kind: toggle, period: 16384}\nalgorithm: random\n";
    let (a, b) = (run_dir("det_a"), run_dir("det_b"));
    for dir in [&a, &b] {
        let report = run_in_process(
            spec(yaml, 40_000, dir),
            None,
            Arc::new(Live::default()),
            None,
        );
        assert!(report.failures().is_empty(), "{:?}", report.failures());
    }
    for file in [
        "metrics.csv",
        "shifts.csv",
        "train.csv",
        "detector_signals.csv",
        "changepoints.csv",
    ] {
        let x = std::fs::read(a.join(file)).unwrap();
        assert_eq!(
            x,
            std::fs::read(b.join(file)).unwrap(),
            "{file} differs between two runs"
        );
    }
    // Colour-Swap (on from step 16384) is visible to the colour histogram in the next rollout.
    let cps = rows(&a, "changepoints.csv");
    assert!(
        cps.iter()
            .any(|r| r[2] == "colour_histogram/black" && r[0] == "18432"),
        "{cps:?}"
    );
}

#[test]
fn injected_shift_takes_effect_and_bad_ones_are_refused() {
    let dir = run_dir("inject");
    let yaml = "world: {kind: jellybean}\nalgorithm: random\n";
    let (mut tx, mut rx) = mem_link::<ShiftCommand>("commands", 1);
    use lifelong_graph::link::Sender;
    tx.send(&ShiftCommand {
        request_id: "rot".into(),
        world: "jellybean".into(),
        shift: ShiftSpec::rotation(180),
        at_step: 12_288,
        duration_steps: 20_480,
    })
    .unwrap();
    tx.send(&ShiftCommand {
        request_id: "bad".into(),
        world: String::new(),
        shift: ShiftSpec::rotation(45),
        at_step: 0,
        duration_steps: 0,
    })
    .unwrap();
    tx.send(&ShiftCommand {
        request_id: "cart".into(),
        world: "cartpole".into(),
        shift: ShiftSpec::rotation(90),
        at_step: 0,
        duration_steps: 0,
    })
    .unwrap();
    let report = run_in_process(
        spec(yaml, 45_056, &dir),
        None,
        Arc::new(Live::default()),
        Some(Box::new(rx.remove(0))),
    );
    assert!(report.failures().is_empty(), "{:?}", report.failures());
    let shifts = rows(&dir, "shifts.csv");
    assert_eq!(shifts.len(), 2, "{shifts:?}");
    assert_eq!(
        shifts[0][..5],
        ["12288", "injected/rot", "rotation", "1", "injected"]
    );
    assert_eq!(shifts[1][..4], ["32768", "injected/rot", "rotation", "0"]);
    let commands = rows(&dir, "commands.csv");
    let by_id = |id: &str| {
        commands
            .iter()
            .find(|r| r[0] == id)
            .unwrap_or_else(|| panic!("{id}: {commands:?}"))
            .clone()
    };
    assert_eq!(by_id("rot")[4..6], ["1", "12288"]);
    assert_eq!(by_id("bad")[4], "0");
    assert!(
        by_id("bad")[6].contains("rotation of 45 degrees"),
        "{:?}",
        by_id("bad")
    );
    let reason = by_id("cart")[6].clone(); // CSV-quoted: quotes are doubled
    assert!(
        reason.contains("cartpole") && reason.contains("this run's world is"),
        "{reason}"
    );
    // The first rollout made under the rotation (ending 14336) and the first after it (ending
    // 34816) each raise a changepoint; the motion model sees the start at once, and the end within
    // a few rollouts (the rotated regime's error is noisy, so the fall back to 0 takes a few sd).
    let cps = rows(&dir, "changepoints.csv");
    let at = |step: &str| cps.iter().any(|r| r[0] == step);
    assert!(at("14336") && at("34816"), "{cps:?}");
    let motion: Vec<u64> = cps
        .iter()
        .filter(|r| r[2] == "motion_model_error")
        .map(|r| r[0].parse().unwrap())
        .collect();
    assert_eq!(motion.len(), 2, "{cps:?}");
    assert_eq!(motion[0], 14336);
    assert!((34816..=34816 + 4 * 2048).contains(&motion[1]), "{cps:?}");
    assert!(
        cps.iter().all(|r| r[0].parse::<u64>().unwrap() > 12288),
        "no changepoint before the shift: {cps:?}"
    );
}

#[test]
fn a_burst_of_commands_is_answered_in_full_and_the_run_finishes() {
    // 1,000 commands at once: at most 8 wait for the environment at a time, every one gets its
    // row in commands.csv, and the run takes the first MAX_INJECTED valid ones.
    let dir = run_dir("burst");
    let yaml = "world: {kind: jellybean}\nalgorithm: random\n";
    let (mut tx, mut rx) = mem_link::<ShiftCommand>("commands", 1);
    use lifelong_graph::link::Sender;
    for i in 0..1000 {
        tx.send(&ShiftCommand {
            request_id: format!("burst-{i}"),
            world: String::new(),
            // Every other one is refused by the environment (45 degrees).
            shift: ShiftSpec::rotation(if i % 2 == 0 { 180 } else { 45 }),
            at_step: 0,
            duration_steps: 100,
        })
        .unwrap();
    }
    let report = run_in_process(
        spec(yaml, 40_960, &dir),
        None,
        Arc::new(Live::default()),
        Some(Box::new(rx.remove(0))),
    );
    assert!(report.failures().is_empty(), "{:?}", report.failures());
    let commands = rows(&dir, "commands.csv");
    assert_eq!(commands.len(), 1000);
    let accepted = commands.iter().filter(|r| r[4] == "1").count();
    assert_eq!(accepted, lifelong_shift::MAX_INJECTED);
    let too_many = commands
        .iter()
        // The reason holds a comma: CSV-quoted, it spans the fields from the seventh on.
        .filter(|r| {
            r[6..]
                .join(",")
                .contains("injected shifts, the most it takes")
        })
        .count();
    assert_eq!(too_many, 500 - lifelong_shift::MAX_INJECTED);
    // Each accepted window starts and ends in shifts.csv.
    assert_eq!(rows(&dir, "shifts.csv").len(), 2 * accepted);
}
