//! Experiments as the command line loads them: presets or files, `--compress`, the memory check,
//! and `lifelong validate` / `lifelong presets`.

use anyhow::{Context, Result, bail};
use lifelong_config::{ConfigError, ExperimentConfig, Overrides, load_file, load_str, presets};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Plays `config` `factor` times faster (`--compress`): shift schedules and the step budget
/// divided by `factor`, the name suffixed `_x<factor>`. A factor of 1 changes nothing.
pub fn compress_experiment(config: &mut ExperimentConfig, factor: u64) -> Result<()> {
    if factor <= 1 {
        return Ok(());
    }
    compress_shifts(config, factor)?;
    config.steps.total_steps = (config.steps.total_steps / factor).max(1);
    config.name = format!("{}_x{factor}", config.name);
    Ok(())
}

/// Every shift schedule of `config` played `factor` times faster (`walk` and `run --compress`).
pub fn compress_shifts(config: &mut ExperimentConfig, factor: u64) -> Result<()> {
    for s in &mut config.shifts {
        s.schedule = s.schedule.compressed(factor).with_context(|| {
            format!(
                "--compress {factor} leaves shift {:?} without a schedule",
                s.name
            )
        })?;
    }
    Ok(())
}

/// Refuses a config whose run would not fit this machine's memory (a 1e12-step rollout used to
/// abort a node with a failed 4 TB allocation after the others had started).
pub fn check_memory(config: &ExperimentConfig) -> Result<()> {
    let need = config.memory_estimate();
    let total = std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|m| {
            m.lines()
                .find_map(|l| l.strip_prefix("MemTotal:"))
                .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<u64>().ok())
        })
        .map(|kib| kib * 1024);
    match total {
        Some(total) if need > total => bail!(
            "{} with {} needs about {:.1} GiB for its rollouts or replay buffer, more than this machine's {:.1} GiB: expected a smaller algorithm.n_steps or algorithm.buffer_size",
            config.name,
            config.algorithm.label,
            need as f64 / (1u64 << 30) as f64,
            total as f64 / (1u64 << 30) as f64
        ),
        _ => Ok(()),
    }
}

/// A config named on the command line: a file, or the name of an experiment preset.
pub fn load_experiment(name_or_path: &str, overrides: &Overrides) -> Result<ExperimentConfig> {
    let path = Path::new(name_or_path);
    if path.exists() {
        return load_file(path, overrides).map_err(anyhow::Error::from);
    }
    if let Some(text) = presets::experiment(name_or_path) {
        let file = format!("launch_configs/experiments/{name_or_path}.yaml");
        return load_str(text, &file, name_or_path, overrides).map_err(anyhow::Error::from);
    }
    let names: Vec<&str> = presets::EXPERIMENTS.iter().map(|(n, _)| *n).collect();
    bail!(
        "{name_or_path:?} is neither a file nor an experiment preset: expected a path or one of {}",
        names.join(", ")
    )
}

pub fn validate(
    paths: &[PathBuf],
    algo: Option<String>,
    fidelity: Option<lifelong_config::Fidelity>,
    print: bool,
) -> Result<ExitCode> {
    let overrides = Overrides {
        algorithm_preset: algo,
        fidelity,
    };
    let mut targets: Vec<(String, Result<ExperimentConfig, ConfigError>)> = Vec::new();
    if paths.is_empty() {
        for (name, text) in presets::EXPERIMENTS {
            let file = format!("launch_configs/experiments/{name}.yaml");
            targets.push((file.clone(), load_str(text, &file, name, &overrides)));
        }
    }
    for path in paths {
        if path.is_dir() {
            let mut files: Vec<PathBuf> = std::fs::read_dir(path)
                .with_context(|| format!("cannot list {}", path.display()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|x| x == "yaml" || x == "yml"))
                .collect();
            files.sort();
            if files.is_empty() {
                bail!("{} holds no .yaml files", path.display());
            }
            for file in files {
                targets.push((file.display().to_string(), load_file(&file, &overrides)));
            }
        } else if !path.exists()
            && let Some(name) = path.to_str()
            && let Some(text) = presets::experiment(name)
        {
            // A preset's name, as `run` and `sweep` take it.
            let file = format!("launch_configs/experiments/{name}.yaml");
            targets.push((file.clone(), load_str(text, &file, name, &overrides)));
        } else if !path.exists() {
            let names: Vec<&str> = presets::EXPERIMENTS.iter().map(|(n, _)| *n).collect();
            let source = std::io::Error::new(
                std::io::ErrorKind::NotFound,
                format!(
                    "no such file, nor an experiment preset: expected a path or one of {}",
                    names.join(", ")
                ),
            );
            let missing = ConfigError::Io {
                path: path.clone(),
                source,
            };
            targets.push((path.display().to_string(), Err(missing)));
        } else {
            targets.push((path.display().to_string(), load_file(path, &overrides)));
        }
    }
    let mut failed = 0;
    for (file, result) in &targets {
        let unsupported = result.as_ref().ok().and_then(|config| {
            // What `run` would refuse, refused here too.
            check_memory(config).err().map(|e| e.to_string())
        });
        match (result, unsupported) {
            (Ok(_), Some(reason)) => {
                failed += 1;
                println!("FAIL  {file}: {reason}");
            }
            (Ok(config), None) => {
                println!(
                    "ok    {file}: {} on {}, {} shift(s), {}, {} seed(s) x {} steps",
                    config.name,
                    config.world.kind(),
                    config.shifts.len(),
                    config.algorithm.label,
                    config.seeds.len(),
                    config.steps.total_steps
                );
                if print {
                    println!("{}", serde_json::to_string_pretty(&config.to_json())?);
                }
            }
            (Err(e), _) => {
                failed += 1;
                println!("FAIL  {file}: {e}");
            }
        }
    }
    println!(
        "{} config(s) checked, {} with problems",
        targets.len(),
        failed
    );
    Ok(if failed == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

fn first_comment_or_description(text: &str) -> String {
    for line in text.lines() {
        if let Some(d) = line.strip_prefix("description: ") {
            return d.trim_matches('"').to_string();
        }
        if let Some(c) = line.strip_prefix("# ") {
            return c.to_string();
        }
    }
    String::new()
}

pub fn list_presets() {
    println!("Experiments (launch_configs/experiments/):");
    for (name, text) in presets::EXPERIMENTS {
        println!("  {name:<40} {}", first_comment_or_description(text));
    }
    println!("\nAlgorithms (launch_configs/algorithms/), for `algorithm: NAME` or `--algo NAME`:");
    for (name, text) in presets::ALGORITHMS {
        println!("  {name:<40} {}", first_comment_or_description(text));
    }
    println!("\nFigures of the paper (launch_configs/figures/), for `lifelong sweep NAME`:");
    for (name, _) in presets::FIGURES {
        match lifelong_config::figure::figure_preset(name) {
            Some(Ok(f)) => println!(
                "  {name:<40} {}: {} run(s); {}",
                f.paper,
                f.runs(),
                f.description
            ),
            Some(Err(e)) => println!("  {name:<40} (does not load: {e})"),
            None => {}
        }
    }
}
