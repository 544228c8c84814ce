//! The command line as a user meets it: exit codes, messages, and the files a walk writes.

use std::path::{Path, PathBuf};
use std::process::Command;

fn lifelong() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_lifelong"));
    c.env("RUST_LOG", "warn");
    c
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("lifelong-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn validate_passes_every_preset_and_fails_a_broken_file_with_all_its_problems() {
    let out = lifelong().arg("validate").output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}");
    assert!(
        stdout.contains("19 config(s) checked, 0 with problems"),
        "{stdout}"
    );

    let dir = temp_dir("validate");
    let bad = dir.join("bad.yaml");
    std::fs::write(&bad, "world: {kind: jellybean}\nshifts:\n  - kind: rotation\n    degrees: 45\n    schedule: {kind: toggle, period: 10}\nalgorithm: {kind: ppo, n_step: 5}\n").unwrap();
    let out = lifelong().arg("validate").arg(&bad).output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(1), "{stdout}");
    assert!(stdout.contains("2 problems in the config"), "{stdout}");
    assert!(
        stdout.contains("bad.yaml:4:14: shifts[0].degrees: rotation of 45 degrees"),
        "{stdout}"
    );
    assert!(
        stdout.contains(
            "bad.yaml:6:24: algorithm.n_step: unknown key \"n_step\" (did you mean \"n_steps\"?)"
        ),
        "{stdout}"
    );

    let out = lifelong()
        .args(["validate", "/nonexistent.yaml"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stdout).contains("cannot read /nonexistent.yaml"));

    // A preset's name, as `run` takes it; a name that is neither says what would do.
    let out = lifelong()
        .args(["validate", "jbw_stationary", "jbw_stationery"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(1), "{stdout}");
    assert!(
        stdout.contains(
            "ok    launch_configs/experiments/jbw_stationary.yaml: jbw_stationary on jellybean"
        ),
        "{stdout}"
    );
    assert!(
        stdout.contains("FAIL  jbw_stationery: cannot read jbw_stationery: no such file, nor an experiment preset: expected a path or one of ")
            && stdout.contains("jbw_stationary"),
        "{stdout}"
    );
}

#[test]
fn bad_arguments_are_refused_with_reasons() {
    let out = lifelong()
        .args(["walk", "no_such_preset"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("\"no_such_preset\" is neither a file nor an experiment preset"),
        "{stderr}"
    );
    let out = lifelong()
        .args(["walk", "jbw_colour_swap", "--compress", "0"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let out = lifelong()
        .args(["walk", "jbw_colour_swap", "--compress", "1000000"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("--compress 1000000 leaves shift \"colour_swap\" without a schedule"),
        "{stderr}"
    );
    let dir = temp_dir("refused");
    // --resume of a directory that is not a run.
    let out = lifelong()
        .args(["run", "--resume"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("config.resolved.json"), "{stderr}");
    // --resume takes its config from the run: a CONFIG beside it is refused.
    let out = lifelong()
        .args(["run", "jbw_colour_swap", "--resume"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(!out.status.success());
    // A value that is no finite number is refused by `param set` itself (exit 1, before any
    // DDS), not taken for an option (clap's exit 2, the code of a node's refusal).
    let out = lifelong()
        .args([
            "param",
            "set",
            "/e/seed1/learner",
            "algorithm.ent_coef",
            "-inf",
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("value: found \"-inf\": expected a finite number, true or false"),
        "{stderr}"
    );
    // A bad --domain is named as the flag's, not the config's.
    let out = lifelong()
        .args(["run", "jbw_colour_swap", "--domain", "300", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(stderr.contains("\"300\" (from --domain)"), "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}

fn read(dir: &Path, name: &str) -> String {
    std::fs::read_to_string(dir.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"))
}

#[test]
fn walk_writes_shifts_metrics_and_views() {
    let out_dir = temp_dir("walk");
    let out = lifelong()
        .args([
            "walk",
            "jbw_gw_swap_rotation",
            "--compress",
            "1000",
            "--steps",
            "2500",
            "--quiet",
            "--out",
        ])
        .arg(&out_dir)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let run = std::fs::read_dir(&out_dir)
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    assert!(
        stdout.contains(&run.display().to_string()),
        "the walk prints where its results are"
    );

    // Periods of 5e5 / 1000 = 500: events every 500 steps for both shifts, up to the last step
    // taken (2499): step 2500's state is computed, but no step acts in it.
    let shifts = read(&run, "shifts.csv");
    let steps: Vec<&str> = shifts
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap())
        .collect();
    assert_eq!(
        steps,
        ["500", "500", "1000", "1000", "1500", "1500", "2000", "2000"]
    );
    assert!(
        shifts
            .lines()
            .nth(1)
            .unwrap()
            .starts_with("500,gw_swap,gw_swap,1,schedule,")
    );

    // The run's metrics (one writer for both): a row per 1000 steps and one for the last 500.
    let metrics = read(&run, "metrics.csv");
    let rows: Vec<&str> = metrics
        .lines()
        .map(|l| l.split(',').next().unwrap())
        .collect();
    assert_eq!(rows, ["step", "1000", "2000", "2500"]);
    assert!(metrics.starts_with("step,reward_sum,reward_mean,bananas,onions,reward_weight\n"));
    assert!(read(&run, "views.txt").contains("gw_swap on, rotation on"));
    let resolved: serde_json::Value =
        serde_json::from_str(&read(&run, "config.resolved.json")).unwrap();
    assert_eq!(resolved["shifts"][0]["schedule"]["period"], 500);
    assert_eq!(resolved["walk"]["compress"], 1000);
    let _ = std::fs::remove_dir_all(&out_dir);
}

/// Width and height of a PNG from its IHDR chunk, after checking the signature.
fn png_size(bytes: &[u8]) -> (u32, u32) {
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "not a PNG");
    assert_eq!(&bytes[12..16], b"IHDR");
    let be = |b: &[u8]| u32::from_be_bytes([b[0], b[1], b[2], b[3]]);
    (be(&bytes[16..20]), be(&bytes[20..24]))
}

#[test]
fn report_from_two_real_runs_has_tables_and_figures() {
    let dir = temp_dir("report");
    let config = dir.join("r.yaml");
    std::fs::write(
        &config,
        "name: tiny\nworld: {kind: jellybean}\nshifts:\n  - kind: reward_inversion\n    schedule: {kind: once, at: 10000}\nalgorithm: random\n",
    )
    .unwrap();
    for seed in ["1", "2"] {
        let o = lifelong()
            .arg("run")
            .arg(&config)
            .args([
                "--steps",
                "30000",
                "--in-process",
                "--no-ros",
                "--seed",
                seed,
                "--out",
            ])
            .arg(&dir)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let run = dir.join(format!("tiny-random-seed{seed}"));
        let detection = read(&run, "detection.csv");
        assert!(
            detection.starts_with("detector,component,shifts,detected,missed,mean_delay"),
            "{detection}"
        );
    }
    let o = lifelong().arg("report").arg(&dir).output().unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let report = read(&dir, "report.md");
    assert!(report.contains("## tiny"), "{report}");
    assert!(report.contains("| random | 2 |"), "{report}");
    assert!(
        report.contains("![learning curves](tiny_rewards.png)"),
        "{report}"
    );
    // Rows after the shift at 10000: 20 per seed, every 10th: 2 per seed.
    assert!(report.contains("| 4 |"), "{report}");
    let png = std::fs::read(dir.join("tiny_rewards.png")).unwrap();
    assert_eq!(png_size(&png), (1000, 520));
    assert!(report.contains("| random | 1 | 10000 |"), "{report}");
    let html = read(&dir, "report.html");
    assert!(
        html.contains("<img src=\"tiny_rewards.png\"") && html.contains("<table>"),
        "{html}"
    );
    // The changepoint figure of the first seed: four signals (no curiosity models), 200 px each.
    assert!(
        report.contains("![changepoints](tiny_random_seed1_changepoints.png)"),
        "{report}"
    );
    let png = std::fs::read(dir.join("tiny_random_seed1_changepoints.png")).unwrap();
    assert_eq!(png_size(&png), (1000, 60 + 4 * 200));
    let svg = read(&dir, "tiny_rewards.svg");
    assert!(
        svg.starts_with("<svg") && svg.contains("random (2 seeds)"),
        "{}",
        &svg[..200.min(svg.len())]
    );
    // Nothing to report is an error that says what was looked for.
    let empty = temp_dir("report-empty");
    let o = lifelong().arg("report").arg(&empty).output().unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("no run directory"));
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&empty);
}

#[test]
fn the_reward_model_predictions_per_item_colour_reach_the_report() {
    // The paper's Figure 11 from a short PPO+ICM+RM run (one pass per rollout, to be quick).
    let dir = temp_dir("predictions");
    let config = dir.join("p.yaml");
    std::fs::write(
        &config,
        "name: rm\nworld: {kind: jellybean}\nshifts:\n  - kind: reward_inversion\n    schedule: {kind: once, at: 4096}\nalgorithm: {preset: ppo_icm_rm, curiosity: {epochs: 1}}\n",
    )
    .unwrap();
    let o = lifelong()
        .arg("run")
        .arg(&config)
        .args(["--steps", "8192", "--in-process", "--no-ros", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = read(&dir.join("rm-ppo_icm_rm-seed1"), "curiosity.csv");
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let green = header
        .iter()
        .position(|h| *h == "reward_model/predicted_green")
        .unwrap_or_else(|| panic!("{header:?}"));
    assert_eq!(header[green + 1], "reward_model/predicted_red");
    // One row per rollout but the last; a 2048-step random-ish walk steps onto green items.
    let rows: Vec<Vec<&str>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    assert_eq!(rows.len(), 3, "{csv}");
    assert!(
        rows.iter()
            .all(|r| r[green].parse::<f64>().unwrap().is_finite()),
        "{csv}"
    );
    let o = lifelong().arg("report").arg(&dir).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report = read(&dir, "report.md");
    assert!(
        report.contains("![reward model](rm_ppo_icm_rm_seed1_reward_model.png)"),
        "{report}"
    );
    let png = std::fs::read(dir.join("rm_ppo_icm_rm_seed1_reward_model.png")).unwrap();
    assert_eq!(png_size(&png), (1000, 300));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_figure_preset_sweeps_each_of_its_experiments_and_heads_its_report() {
    let dir = temp_dir("figure");
    let o = lifelong()
        .args([
            "sweep",
            "fig_stacking_observation",
            "--algos",
            "random",
            "--seeds",
            "1",
        ])
        .args(["--steps", "3000", "--in-process", "--no-ros", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(
        o.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(
        stdout.contains("3 run(s) (3 experiment(s) x 1 algorithm(s) x 1 seed(s))"),
        "{stdout}"
    );
    for experiment in ["jbw_stationary", "jbw_gw_swap", "jbw_gw_swap_rotation"] {
        let run = dir.join(format!("{experiment}-random-seed1"));
        assert!(
            read(&run, "metrics.csv").contains("\n3000,"),
            "{experiment}"
        );
    }
    let summary: serde_json::Value = serde_json::from_str(&read(&dir, "sweep.json")).unwrap();
    assert_eq!(summary["figure"]["name"], "fig_stacking_observation");
    let o = lifelong().arg("report").arg(&dir).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report = read(&dir, "report.md");
    assert!(
        report.contains("**Figure 17 (fig:stacking_non-stationarity)** (`lifelong sweep fig_stacking_observation`)"),
        "{report}"
    );
    for experiment in ["jbw_stationary", "jbw_gw_swap", "jbw_gw_swap_rotation"] {
        assert!(report.contains(&format!("## {experiment}\n")), "{report}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn sweeps_into_one_store_make_a_shared_run_once_and_each_links_its_runs() {
    let dir = temp_dir("store");
    let config = dir.join("s.yaml");
    std::fs::write(
        &config,
        "name: st\nworld: {kind: cartpole}\nalgorithm: random\n",
    )
    .unwrap();
    let store = dir.join("store");
    let sweep = |seeds: &str, extra: &[&str]| {
        let o = lifelong()
            .arg("sweep")
            .arg(&config)
            .args(["--seeds", seeds, "--algos", "random", "--steps", "3000"])
            .args(["--in-process", "--no-ros", "--store"])
            .arg(&store)
            .args(extra)
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&o.stdout).to_string();
        assert!(
            o.status.success(),
            "{stdout}{}",
            String::from_utf8_lossy(&o.stderr)
        );
        stdout
    };
    let first = sweep("1..2", &[]);
    assert!(first.contains("2 run(s), 0 failed"), "{first}");
    // Seeds 2 and 3: seed 2 is in the store already, so only seed 3 is made.
    let dry = sweep("2..3", &["--dry-run"]);
    assert!(
        dry.contains("2 distinct run(s), 6000 environment steps in all; 1 run(s) (3000 steps) not finished yet"),
        "{dry}"
    );
    // Seed 3's time comes from how fast seeds 1 and 2 went, beside it in the store.
    assert!(
        dry.contains("for 1 of them, one at a time, at the pace of 2 finished run(s) beside them"),
        "{dry}"
    );
    let second = sweep("2..3", &[]);
    assert!(
        second.contains("random seed 2: finished before, skipped"),
        "{second}"
    );
    assert!(second.contains("random seed 3: finished in"), "{second}");
    // The runs live once, under the build, scale, fidelity and steps that made them; the
    // sweep's folder links to all three, and report reads it.
    let made: Vec<_> = walk_runs(&store.join("runs"));
    assert_eq!(made.len(), 3, "{made:?}");
    assert!(
        made.iter().all(|p| p
            .to_string_lossy()
            .contains("/x1/as_configured/3000_steps/st-random-seed")),
        "{made:?}"
    );
    let view = store.join("st");
    for seed in 1..=3 {
        let link = view.join(format!("st-random-seed{seed}"));
        assert!(std::fs::read_link(&link).is_ok(), "{}", link.display());
        assert!(link.join("metrics.csv").is_file());
    }
    let o = lifelong().arg("report").arg(&view).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report = read(&view, "report.md");
    assert!(report.contains("random"), "{report}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The run directories (those with a run.json) at any depth below `root`.
fn walk_runs(root: &std::path::Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(d) = stack.pop() {
        if d.join("run.json").is_file() {
            out.push(d);
            continue;
        }
        for e in std::fs::read_dir(&d).into_iter().flatten().flatten() {
            if e.file_type().is_ok_and(|t| t.is_dir()) && e.file_name() != "sweep-logs" {
                stack.push(e.path());
            }
        }
    }
    out
}

#[test]
fn a_sweep_rerun_after_an_interruption_finishes_only_the_missing_runs() {
    let dir = temp_dir("sweep");
    let config = dir.join("s.yaml");
    std::fs::write(
        &config,
        "name: sw\nworld: {kind: jellybean}\nshifts:\n  - kind: reward_inversion\n    schedule: {kind: once, at: 2000}\nalgorithm: random\n",
    )
    .unwrap();
    let sweep = || {
        let o = lifelong()
            .arg("sweep")
            .arg(&config)
            .args(["--seeds", "1..2", "--algos", "random", "--steps", "4000"])
            .args(["--jobs", "2", "--in-process", "--no-ros", "--out"])
            .arg(&dir)
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&o.stdout).to_string();
        assert!(
            o.status.success(),
            "{stdout}{}",
            String::from_utf8_lossy(&o.stderr)
        );
        stdout
    };
    let first = sweep();
    assert!(first.contains("2 run(s), 0 failed"), "{first}");
    let summary: serde_json::Value = serde_json::from_str(&read(&dir, "sweep.json")).unwrap();
    assert_eq!(summary["runs"], 2);
    assert!(summary["figure"].is_null());
    let csv = read(&dir, "sweep.csv");
    assert!(csv.contains("random,1,finished,"), "{csv}");
    assert!(csv.contains("random,2,finished,"), "{csv}");
    // Seed 2 "interrupted": its run.json is gone. Seed 1 must not run again.
    let kept = dir.join("sw-random-seed1/metrics.csv");
    let before = std::fs::metadata(&kept).unwrap().modified().unwrap();
    std::fs::remove_file(dir.join("sw-random-seed2/run.json")).unwrap();
    let second = sweep();
    assert!(
        second.contains("random seed 1: finished before, skipped"),
        "{second}"
    );
    assert!(second.contains("random seed 2: finished in"), "{second}");
    assert_eq!(
        std::fs::metadata(&kept).unwrap().modified().unwrap(),
        before
    );
    let csv = read(&dir, "sweep.csv");
    assert!(csv.contains("random,1,skipped,"), "{csv}");
    assert!(dir.join("sw-random-seed2/run.json").exists());
    // The quick scale: schedules and budget ten times shorter, the experiment renamed.
    let o = lifelong()
        .arg("sweep")
        .arg(&config)
        .args(["--seeds", "1", "--algos", "random", "--scale", "quick"])
        .args(["--in-process", "--no-ros", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let quick = dir.join("sw_x10-random-seed1");
    // The shift at 2000 comes at 200; the default budget of 2e6 steps becomes 2e5.
    assert!(read(&quick, "shifts.csv").contains("\n200,reward_inversion,"));
    assert!(read(&quick, "metrics.csv").contains("\n200000,"));
    // Bad seeds are refused before anything runs.
    let o = lifelong()
        .arg("sweep")
        .arg(&config)
        .args(["--seeds", "5..1", "--algos", "random"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--seeds \"5..1\""));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn validate_refuses_what_run_would_refuse() {
    let dir = temp_dir("validate-run");
    let huge = dir.join("huge.yaml");
    std::fs::write(
        &huge,
        "world: {kind: jellybean}\nalgorithm: {preset: ppo, n_steps: 1e12}\n",
    )
    .unwrap();
    for args in [&["validate"][..], &["run", "--no-ros", "--out"][..]] {
        let mut c = lifelong();
        c.args(args);
        if args[0] == "run" {
            c.arg(dir.join("runs"));
        }
        let out = c.arg(&huge).output().unwrap();
        let text = format!(
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(!out.status.success(), "{args:?}: {text}");
        assert!(
            text.contains("needs about") && text.contains("algorithm.n_steps"),
            "{args:?}: {text}"
        );
    }
    assert!(!dir.join("runs").exists(), "nothing written");
    // --steps 0 is refused, not "finished" with an empty metrics.csv.
    let out = lifelong()
        .args(["run", "jbw_stationary", "--steps", "0", "--no-ros"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("--steps"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // Finite but absurd numbers, which made NaN losses or rewards with exit 0: each refused,
    // naming the field and its range.
    for (yaml, said) in [
        (
            "world: {kind: cartpole}\nalgorithm: {preset: ppo, ent_coef: 1e308}\n",
            "algorithm.ent_coef: found 1e308: expected a number in [0, 10]",
        ),
        (
            "world: {kind: cartpole}\nalgorithm: {preset: ppo, vf_coef: 1e300}\n",
            "algorithm.vf_coef: found 1e300: expected a number in [0, 10]",
        ),
        (
            "world: {kind: cartpole, force_mag: 1e300}\nalgorithm: ppo\n",
            "world.force_mag: found 1e300: expected a number in [-10000, 10000]",
        ),
        (
            "world: {kind: cartpole, cart_mass: 1e-300}\nalgorithm: ppo\n",
            "world.cart_mass: found 1e-300: expected a number in [0.001, 1000]",
        ),
    ] {
        let path = dir.join("absurd.yaml");
        std::fs::write(&path, yaml).unwrap();
        let out = lifelong().arg("validate").arg(&path).output().unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert_eq!(out.status.code(), Some(1), "{yaml}: {stdout}");
        assert!(stdout.contains(said), "{yaml}: {stdout}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
