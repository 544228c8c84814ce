//! `lifelong demo`: the main job of `scripts/main.sh`.

use crate::experiments::validate;
use crate::{run, walk};
use anyhow::{Result, bail};
use lifelong_rundir::{CsvTable, files};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

pub fn demo(out: &Path) -> Result<ExitCode> {
    println!("== 1. Every experiment preset, checked");
    if validate(&[], None, None, false)? != ExitCode::SUCCESS {
        bail!("a preset does not validate");
    }
    println!(
        "\n== 2. The node graph: five processes, ROS 2 on loopback, a random policy under reward inversions"
    );
    let run_dir = demo_run("jbw_reward_inversion_abrupt_1e5", "random", 400_000, out)?;
    let changepoints = CsvTable::read(&run_dir.join(files::CHANGEPOINTS))?;
    let [step, detector, component] = changepoints.columns(["step", "detector", "component"])?;
    println!("changepoints (step, detector, component):");
    for r in 0..changepoints.len().min(8) {
        println!(
            "  {:>8}  {}  {}",
            changepoints.text(r, step),
            changepoints.text(r, detector),
            changepoints.text(r, component)
        );
    }
    let mut dirs = vec![run_dir];
    println!(
        "\n== 3. PPO (Stable-Baselines3's defaults, the paper's CNN) learns JellyBean-Base: 61,440 steps, 30 updates"
    );
    let ppo_dir = demo_run("jbw_stationary", "ppo", 61_440, out)?;
    let train = CsvTable::read(&ppo_dir.join(files::TRAIN))?;
    let [first_step, reward_mean] = train.columns(["first_step", "reward_mean"])?;
    println!("reward per step of the rollouts (random walk: about 0):");
    for r in (0..train.len()).step_by(5) {
        println!(
            "  steps {:>6}..  {:+.3}",
            train.text(r, first_step),
            train.number::<f64>(r, reward_mean)?
        );
    }
    dirs.push(ppo_dir);
    println!(
        "\n== 4. Reactive Exploration: PPO+ICM (the paper's settings), the colours swap at step 20,480"
    );
    std::fs::create_dir_all(out)?;
    let config = out.join("demo_colour_swap.yaml");
    std::fs::write(
        &config,
        "name: demo_colour_swap\ndescription: \"One colour swap at step 20480 that stays.\"\nworld: {kind: jellybean}\nshifts:\n  - kind: colour_swap\n    schedule: {kind: once, at: 20480}\nalgorithm: ppo_icm\n",
    )?;
    let icm_dir = demo_run(&config.display().to_string(), "ppo_icm", 32_768, out)?;
    let curiosity = CsvTable::read(&icm_dir.join(files::CURIOSITY))?;
    let [step, first_step, forward] =
        curiosity.columns(["step", "first_step", "icm/forward_error"])?;
    println!("ICM forward-model error per rollout, before it trains on the rollout:");
    for r in 6..curiosity.len() {
        let at: u64 = curiosity.number(r, step)?;
        println!(
            "  steps {:>6}..{at:<6} {:>9.3}{}",
            curiosity.text(r, first_step),
            curiosity.number::<f64>(r, forward)?,
            if at > 20_480 && at <= 22_528 {
                "   <- the first rollout after the swap"
            } else {
                ""
            }
        );
    }
    dirs.push(icm_dir);
    for (preset, steps) in [
        ("jbw_reward_inversion_gw_swap_rotation", 60_000),
        ("cartpole_inverted_dynamics", 30_000),
    ] {
        println!("\n== 5. Walk: {preset}, schedules compressed 100x, a scripted policy");
        let args = walk::WalkArgs {
            config: preset.to_string(),
            steps: Some(steps),
            seed: None,
            compress: 100,
            policy: walk::PolicyChoice::Scripted,
            out: out.to_path_buf(),
            quiet: false,
        };
        dirs.push(walk::run(&args)?);
    }
    println!("\nResults:");
    for d in dirs {
        println!("  {}", d.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// One multi-process run of the main job, ROS on.
fn demo_run(config: &str, algo: &str, steps: u64, out: &Path) -> Result<PathBuf> {
    run::run(&run::RunArgs {
        config: Some(config.into()),
        resume: None,
        in_process: false,
        algo: Some(algo.into()),
        fidelity: None,
        steps: Some(steps),
        seed: None,
        out: Some(out.to_path_buf()),
        ns: None,
        domain: None,
        force: true,
        no_ros: false,
        patience: 60,
        compress: 1,
    })
}
