//! The statistics tables of a set of runs: per experiment, what made each group's runs
//! (fidelity, build, kernel), each algorithm's reward after the first shift across seeds, the
//! seed-level comparisons that lead ([`crate::seed_level`]: exact tests on per-seed means, the
//! effect with intervals, collapses before the first shift set apart, 2x2 interactions), the
//! paper's pooled Wilcoxon rank-sum tests beside them (per-1000-step rewards after the first
//! shift, every 10th, seeds pooled) with how autocorrelated those samples are, and how each
//! signal detected the shifts.

use crate::runs::{Design, RunData, Standing, UNRECORDED};
use crate::seed_level::{
    Cell, Collapse, Interaction, SeedComparison, collapsed_before_first_shift, compare_seeds,
    draw_seed, interaction,
};
use crate::stats::{
    Exactness, RankSum, effective_sample_size, lag1_autocorrelation, median, quantile, rank_sum,
};
use std::collections::BTreeMap;
use std::fmt::Write;

/// Every 10th per-1000-step reward enters the tests (docs/paper_setup.md section 5).
pub const SUBSAMPLE: usize = 10;

/// One algorithm's runs of one experiment.
#[derive(Debug, Clone, PartialEq)]
pub struct Group {
    /// Algorithm label.
    pub label: String,
    /// Seeds, in order.
    pub seeds: Vec<u64>,
    /// Mean reward per step after the first shift, per seed.
    pub means: Vec<f64>,
    /// The test samples of all seeds.
    pub samples: Vec<f64>,
    /// The agent and the reference quirks of its runs (those of its first seed).
    pub design: Design,
    /// Runs that collapsed before the first shift.
    pub collapsed: Vec<Collapse>,
    /// The lag-1 autocorrelation of each seed's test samples, median over seeds.
    pub autocorrelation: f64,
    /// What the pooled samples are worth as independent samples: the sum over seeds of
    /// [`effective_sample_size`].
    pub effective_samples: f64,
    /// Each distinct build and kernel among its runs' launches, with how many runs have it.
    pub provenance: Vec<(String, usize)>,
    /// The CPU models its runs ran on.
    pub cpus: Vec<String>,
}

impl Group {
    /// The per-seed means without the seeds that collapsed before the first shift.
    pub fn means_without_collapsed(&self) -> Vec<f64> {
        self.seeds
            .iter()
            .zip(&self.means)
            .filter(|(s, _)| !self.collapsed.iter().any(|c| c.seed == **s))
            .map(|(_, m)| *m)
            .collect()
    }
}

/// A pair of groups compared seed by seed: (a, b, the comparison).
pub type SeedTest = (String, String, SeedComparison);

/// One experiment's algorithms and their pairwise tests.
#[derive(Debug, Clone, PartialEq)]
pub struct Comparison {
    /// Experiment name.
    pub experiment: String,
    /// Algorithms, by label.
    pub groups: Vec<Group>,
    /// (a, b, test of a against b) for every pair: the paper's pooled test.
    pub tests: Vec<(String, String, RankSum)>,
    /// Every pair compared seed by seed.
    pub seed_tests: Vec<SeedTest>,
    /// The pairs with a collapsed run, compared again without the collapsed runs.
    pub without_collapsed: Vec<SeedTest>,
    /// Every 2x2 design of two agents and two fidelities the groups complete.
    pub interactions: Vec<Interaction>,
    /// What a reader must know before trusting the comparison (mixed builds, unrecorded
    /// provenance).
    pub warnings: Vec<String>,
    /// Whether any run of the experiment has a shift: without one, the means and the tests
    /// are over whole runs.
    pub shifted: bool,
}

/// Groups finished runs by experiment and algorithm and tests every pair.
pub fn compare(runs: &[RunData]) -> Vec<Comparison> {
    let mut by: BTreeMap<String, BTreeMap<String, Vec<&RunData>>> = BTreeMap::new();
    for r in runs.iter().filter(|r| r.status.is_finished()) {
        by.entry(r.experiment.clone())
            .or_default()
            .entry(r.label.clone())
            .or_default()
            .push(r);
    }
    by.into_iter()
        .map(|(experiment, labels)| {
            let shifted = labels.values().flatten().any(|r| !r.shifts.is_empty());
            let groups: Vec<Group> = labels
                .into_iter()
                .map(|(label, mut rs)| {
                    rs.sort_by_key(|r| r.seed);
                    group(label, &rs)
                })
                .collect();
            let mut tests = Vec::new();
            let (mut seed_tests, mut without_collapsed) = (Vec::new(), Vec::new());
            for (i, a) in groups.iter().enumerate() {
                for b in &groups[i + 1..] {
                    let names = (a.label.clone(), b.label.clone());
                    if let Some(t) = rank_sum(&a.samples, &b.samples) {
                        tests.push((names.0.clone(), names.1.clone(), t));
                    }
                    let seed = draw_seed(&[&a.label, &b.label]);
                    let c = compare_seeds(&a.means, &b.means, seed);
                    seed_tests.push((names.0.clone(), names.1.clone(), c));
                    if !(a.collapsed.is_empty() && b.collapsed.is_empty()) {
                        let (ma, mb) = (a.means_without_collapsed(), b.means_without_collapsed());
                        let c = compare_seeds(&ma, &mb, seed);
                        without_collapsed.push((names.0, names.1, c));
                    }
                }
            }
            let warnings = warnings(&groups);
            Comparison {
                experiment,
                interactions: interactions(&groups),
                groups,
                tests,
                seed_tests,
                without_collapsed,
                warnings,
                shifted,
            }
        })
        .collect()
}

/// One algorithm's runs (sorted by seed) as a [`Group`].
fn group(label: String, runs: &[&RunData]) -> Group {
    let samples_of: Vec<Vec<f64>> = runs
        .iter()
        .map(|r| r.samples_after_first_shift(SUBSAMPLE))
        .collect();
    let rhos: Vec<f64> = samples_of
        .iter()
        .map(|s| lag1_autocorrelation(s))
        .filter(|r| r.is_finite())
        .collect();
    let mut provenance: Vec<(String, usize)> = Vec::new();
    let mut cpus: Vec<String> = Vec::new();
    for r in runs {
        let mut keys: Vec<String> = r.provenance.iter().map(|s| s.key()).collect();
        if keys.is_empty() {
            keys.push(UNRECORDED.into());
        }
        keys.sort();
        keys.dedup();
        for k in keys {
            match provenance.iter_mut().find(|(key, _)| *key == k) {
                Some(entry) => entry.1 += 1,
                None => provenance.push((k, 1)),
            }
        }
        for s in &r.provenance {
            if !s.cpu.is_empty() && !cpus.contains(&s.cpu) {
                cpus.push(s.cpu.clone());
            }
        }
    }
    Group {
        label,
        seeds: runs.iter().map(|r| r.seed).collect(),
        means: runs.iter().map(|r| r.mean_after_first_shift()).collect(),
        effective_samples: samples_of
            .iter()
            .map(|s| effective_sample_size(s.len(), lag1_autocorrelation(s)))
            .sum(),
        samples: samples_of.into_iter().flatten().collect(),
        design: runs.first().map(|r| r.design.clone()).unwrap_or_default(),
        collapsed: runs
            .iter()
            .filter_map(|r| collapsed_before_first_shift(r))
            .collect(),
        autocorrelation: median(&rhos),
        provenance,
        cpus,
    }
}

/// Every 2x2 design the groups complete: two agents (labels without their fidelity suffix)
/// and two fidelities (the sets of quirks seen on), each cell the group of that agent whose
/// quirks are the fidelity's as they act on it (the ICM pairs do nothing without curiosity, so
/// `ppo_ref` is PPO's cell under the reference's fidelity and under the scaling alone).
fn interactions(groups: &[Group]) -> Vec<Interaction> {
    let mut agents: Vec<&str> = groups.iter().map(|g| g.design.agent.as_str()).collect();
    agents.sort_unstable();
    agents.dedup();
    let mut fidelities: Vec<Vec<String>> = groups.iter().map(|g| g.design.on.clone()).collect();
    fidelities.sort();
    fidelities.dedup();
    let cell = |agent: &str, fidelity: &[String]| {
        groups.iter().position(|g| {
            g.design.agent == agent && g.design.effective() == g.design.on_of(fidelity)
        })
    };
    let mut seen: Vec<[usize; 4]> = Vec::new();
    let mut out = Vec::new();
    for (i, a1) in agents.iter().enumerate() {
        for a2 in &agents[i + 1..] {
            for (j, f1) in fidelities.iter().enumerate() {
                for f2 in &fidelities[j + 1..] {
                    let Some(cells) = [cell(a1, f1), cell(a2, f1), cell(a1, f2), cell(a2, f2)]
                        .into_iter()
                        .collect::<Option<Vec<usize>>>()
                    else {
                        continue;
                    };
                    let cells: [usize; 4] = cells.try_into().expect("four cells");
                    let mut distinct = cells.to_vec();
                    distinct.sort_unstable();
                    distinct.dedup();
                    if distinct.len() < 4 || seen.contains(&cells) {
                        continue;
                    }
                    seen.push(cells);
                    out.push(interaction(cells.map(|k| Cell {
                        label: &groups[k].label,
                        means: &groups[k].means,
                    })));
                }
            }
        }
    }
    out
}

/// What the groups' provenance says a reader must know: runs whose build or kernel was not
/// recorded, and a comparison whose runs come from more than one build or kernel.
fn warnings(groups: &[Group]) -> Vec<String> {
    let mut out = Vec::new();
    let mut keys: Vec<&str> = groups
        .iter()
        .flat_map(|g| g.provenance.iter().map(|(k, _)| k.as_str()))
        .filter(|k| *k != UNRECORDED)
        .collect();
    keys.sort_unstable();
    keys.dedup();
    let unrecorded: usize = groups
        .iter()
        .flat_map(|g| &g.provenance)
        .filter(|(k, _)| k == UNRECORDED)
        .map(|(_, n)| n)
        .sum();
    if unrecorded > 0 {
        out.push(format!(
            "{unrecorded} run(s) carry no provenance (made before run.json recorded the build and the kernel, or launched by a launcher that was killed): that every cell comes from one build cannot be checked."
        ));
    }
    if keys.len() > 1 {
        out.push(format!(
            "the runs of this comparison come from {} builds or kernels: {}. Runs of one seed and config agree bit for bit only within one.",
            keys.len(),
            keys.iter().map(|k| format!("`{k}`")).collect::<Vec<_>>().join(", ")
        ));
    }
    out
}

/// File name of an experiment's learning-curve figure.
pub fn image_name(experiment: &str, extension: &str) -> String {
    let safe: String = experiment
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect();
    format!("{safe}_rewards.{extension}")
}

/// The file name of one run's `figure` (`changepoints`, `reward_model`, `plasticity`), PNG.
pub fn run_image_name(experiment: &str, label: &str, seed: u64, figure: &str) -> String {
    let stem = image_name(&format!("{experiment}_{label}_seed{seed}"), "png");
    stem.replace("_rewards.", &format!("_{figure}."))
}

/// The finished run whose figures stand for algorithm `g` in `experiment`: its first seed.
fn first_seed<'r>(runs: &'r [RunData], experiment: &str, g: &Group) -> Option<&'r RunData> {
    runs.iter().find(|r| {
        r.status.is_finished()
            && r.experiment == experiment
            && r.label == g.label
            && Some(&r.seed) == g.seeds.first()
    })
}

/// The runs of group `g` whose plasticity figures the report shows: its first seed and every
/// seed that collapsed before the first shift, those with the diagnostics in train.csv.
fn plasticity_runs<'r>(runs: &'r [RunData], experiment: &str, g: &Group) -> Vec<&'r RunData> {
    runs.iter()
        .filter(|r| {
            r.status.is_finished()
                && r.experiment == experiment
                && r.label == g.label
                && !r.plasticity.is_empty()
                && (Some(&r.seed) == g.seeds.first()
                    || g.collapsed.iter().any(|c| c.seed == r.seed))
        })
        .collect()
}

/// Writes `report.md`, `report.html` and each experiment's learning curves (PNG and SVG) into `dir`,
/// with `note` under the sweep heading (what was done to the runs, say). Returns the report's
/// text and the files written.
pub fn write(
    dir: &std::path::Path,
    runs: &[RunData],
    note: &str,
) -> Result<(String, Vec<std::path::PathBuf>), String> {
    let mut files = Vec::new();
    let runs = &crate::runs::pool(runs.to_vec());
    let comparisons = compare(runs);
    for c in &comparisons {
        let of: Vec<&RunData> = runs
            .iter()
            .filter(|r| r.status.is_finished() && r.experiment == c.experiment)
            .collect();
        let stem = dir.join(image_name(&c.experiment, "png"));
        let (png, svg) = crate::plots::learning_curves(&of, &c.experiment, &stem)?;
        files.push(png);
        files.push(svg);
        // The changepoint and reward-model figures of each algorithm's first seed.
        for g in &c.groups {
            let Some(run) = first_seed(runs, &c.experiment, g) else {
                continue;
            };
            if !run.signals.is_empty() {
                let name = run_image_name(&c.experiment, &g.label, run.seed, "changepoints");
                let (png, svg) = crate::plots::changepoints(run, &dir.join(name))?;
                files.extend([png, svg]);
            }
            if !run.predictions.is_empty() {
                let name = run_image_name(&c.experiment, &g.label, run.seed, "reward_model");
                let (png, svg) = crate::plots::predictions(run, &dir.join(name))?;
                files.extend([png, svg]);
            }
        }
        for g in &c.groups {
            for run in plasticity_runs(runs, &c.experiment, g) {
                let name = run_image_name(&c.experiment, &g.label, run.seed, "plasticity");
                let (png, svg) = crate::plots::plasticity(run, &dir.join(name))?;
                files.extend([png, svg]);
            }
        }
    }
    let text = render(runs, &comparisons, &format!("{}{note}", sweep_heading(dir)));
    let path = dir.join("report.md");
    std::fs::write(&path, &text).map_err(|e| format!("{}: {e}", path.display()))?;
    files.push(path);
    let path = dir.join("report.html");
    std::fs::write(&path, crate::html::from_markdown(&text))
        .map_err(|e| format!("{}: {e}", path.display()))?;
    files.push(path);
    Ok((text, files))
}

/// What `lifelong sweep` left in `dir/sweep.json` (the figure preset, the scale, the wall time),
/// as lines for the top of `report.md`; nothing when the runs did not come from a sweep.
pub fn sweep_heading(dir: &std::path::Path) -> String {
    let Some(v) = std::fs::read_to_string(dir.join(lifelong_rundir::files::SWEEP_JSON))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
    else {
        return String::new();
    };
    let mut out = String::new();
    let scale = v["scale"].as_str().unwrap_or("paper");
    if let Some(f) = v["figure"].as_object() {
        let _ = writeln!(
            out,
            "**{}** (`lifelong sweep {}{}`): {}\n",
            f.get("paper").and_then(|p| p.as_str()).unwrap_or(""),
            f.get("name").and_then(|p| p.as_str()).unwrap_or(""),
            if scale == "paper" {
                ""
            } else {
                " --scale quick"
            },
            f.get("description").and_then(|p| p.as_str()).unwrap_or("")
        );
    }
    if let (Some(runs), Some(wall)) = (v["runs"].as_u64(), v["wall_seconds"].as_f64()) {
        let _ = writeln!(
            out,
            "Sweep of {runs} run(s) at the {scale} scale, {} at a time on {} CPU(s): {:.1} min of wall time in all.\n",
            v["jobs"].as_u64().unwrap_or(1),
            v["host_cpus"].as_u64().unwrap_or(1),
            wall / 60.0
        );
    }
    out
}

/// One signal's detections summed over the seeds of an algorithm.
#[derive(Debug, Default)]
struct Tally {
    found: u64,
    total: u64,
    /// Median delay of each seed that detected something.
    delays: Vec<f64>,
    /// False alarms per million steps of each seed.
    false_alarms: Vec<f64>,
}

/// `report.md`: the tables of [`compare`] and the detection summary, of the runs that pool
/// ([`crate::runs::pool`]; the others listed with why).
pub fn markdown(runs: &[RunData]) -> String {
    let runs = crate::runs::pool(runs.to_vec());
    render(&runs, &compare(&runs), "")
}

/// `report.md` from the runs and their [`compare`] result, `preamble` below the title.
fn render(runs: &[RunData], comparisons: &[Comparison], preamble: &str) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "# lifelong report\n");
    out.push_str(preamble);
    let finished = runs.iter().filter(|r| r.status.is_finished()).count();
    let _ = writeln!(
        out,
        "{} run directories, {finished} finished (only finished runs enter the tables).\n",
        runs.len()
    );
    for r in runs.iter().filter(|r| !r.status.is_finished()) {
        let what = match r.status {
            Standing::LeftOut(_) => {
                let _ = writeln!(out, "- {}: `{}`", r.status, r.dir.display());
                continue;
            }
            Standing::Damaged(_) => "left out",
            Standing::Ended(_) | Standing::Incomplete { .. } => "not finished",
        };
        let _ = writeln!(out, "- {what} ({}): `{}`", r.status, r.dir.display());
    }
    for c in comparisons {
        let _ = writeln!(out, "\n## {}\n", c.experiment);
        let _ = writeln!(
            out,
            "![learning curves]({}) ([SVG]({}))\n\nMedian across seeds (lines) and interquartile range (bands) of the reward per step, each seed smoothed by an exponential moving average (weight {}); grey: shift periods.\n",
            image_name(&c.experiment, "png"),
            image_name(&c.experiment, "svg"),
            crate::plots::EMA_ALPHA
        );
        // A stationary experiment has no first shift: its numbers are of whole runs.
        let over = if c.shifted {
            "after the first shift"
        } else {
            "over the whole run (the experiment has no shifts)"
        };
        provenance(&mut out, c);
        let _ = writeln!(
            out,
            "Mean reward per step {over}, across seeds: median [interquartile range].\n"
        );
        let _ = writeln!(out, "| algorithm | seeds | median | IQR | samples |");
        let _ = writeln!(out, "|---|---|---|---|---|");
        for g in &c.groups {
            let _ = writeln!(
                out,
                "| {} | {} | {:.4} | [{:.4}, {:.4}] | {} |",
                g.label,
                g.seeds.len(),
                median(&g.means),
                quantile(&g.means, 0.25),
                quantile(&g.means, 0.75),
                g.samples.len()
            );
        }
        per_seed(&mut out, runs, c, over);
        seed_level(&mut out, c, over);
        if !c.tests.is_empty() {
            let _ = writeln!(
                out,
                "\n### The paper's method: pooled rank-sum tests\n\nWilcoxon rank-sum tests (two-sided) on every {SUBSAMPLE}th per-row reward {over}, seeds pooled, as the paper tests. These samples are not independent: within a run, neighbouring samples are correlated (lag-1 autocorrelation below), so they are worth far fewer independent samples than their number (AR(1) effective size n(1 - r)/(1 + r), summed over seeds) and these p-values overstate the evidence. They stand here for comparison with the paper's; the seed-level tests above lead.\n"
            );
            let _ = writeln!(
                out,
                "| algorithm | pooled samples | lag-1 autocorrelation (median over seeds) | effective samples |"
            );
            let _ = writeln!(out, "|---|---|---|---|");
            for g in &c.groups {
                let _ = writeln!(
                    out,
                    "| {} | {} | {} | {:.0} |",
                    g.label,
                    g.samples.len(),
                    number(g.autocorrelation, 2),
                    g.effective_samples
                );
            }
            let _ = writeln!(out);
            let _ = writeln!(out, "| a | b | z | p | at level 0.05 |");
            let _ = writeln!(out, "|---|---|---|---|---|");
            for (a, b, t) in &c.tests {
                let verdict = if t.p_value >= 0.05 {
                    "no significant difference".to_string()
                } else if t.statistic > 0.0 {
                    format!("{a} > {b}")
                } else {
                    format!("{b} > {a}")
                };
                let _ = writeln!(
                    out,
                    "| {a} | {b} | {:.3} | {:.3e} | {verdict} |",
                    t.statistic, t.p_value
                );
            }
        }
        for g in &c.groups {
            let Some(run) = first_seed(runs, &c.experiment, g) else {
                continue;
            };
            if !run.signals.is_empty() {
                let _ = writeln!(
                    out,
                    "\n{} seed {}: the detectors' signals and the true shifts\n\n![changepoints]({})",
                    g.label,
                    run.seed,
                    run_image_name(&c.experiment, &g.label, run.seed, "changepoints")
                );
            }
            if !run.predictions.is_empty() {
                let _ = writeln!(
                    out,
                    "\n{} seed {}: what the reward model predicts a green and a red item pay, per rollout\n\n![reward model]({})",
                    g.label,
                    run.seed,
                    run_image_name(&c.experiment, &g.label, run.seed, "reward_model")
                );
            }
        }
        for g in &c.groups {
            for run in plasticity_runs(runs, &c.experiment, g) {
                let why = match g.collapsed.iter().any(|k| k.seed == run.seed) {
                    true => ", which collapsed before the first shift",
                    false => "",
                };
                let _ = writeln!(
                    out,
                    "\n{} seed {}{why}: dormant units and feature rank per update\n\n![plasticity]({})",
                    g.label,
                    run.seed,
                    run_image_name(&c.experiment, &g.label, run.seed, "plasticity")
                );
            }
        }
        // Recovery per shift, over each algorithm's seeds.
        let mut rows = Vec::new();
        for g in &c.groups {
            let per_seed: Vec<Vec<crate::recovery::ShiftRecovery>> = runs
                .iter()
                .filter(|r| {
                    r.status.is_finished() && r.experiment == c.experiment && r.label == g.label
                })
                .map(crate::recovery::recoveries)
                .collect();
            let shifts = per_seed.iter().map(Vec::len).min().unwrap_or(0);
            for k in 0..shifts {
                let of = |f: &dyn Fn(&crate::recovery::ShiftRecovery) -> Option<f64>| {
                    per_seed
                        .iter()
                        .filter_map(|s| f(&s[k]))
                        .collect::<Vec<f64>>()
                };
                let recovered = of(&|m| m.recovery_steps.map(|x| x as f64));
                rows.push(format!(
                    "| {} | {} | {} | {}/{} | {} | {:.0} | {:+.4} | {} |",
                    g.label,
                    k + 1,
                    per_seed[0][k].step,
                    recovered.len(),
                    per_seed.len(),
                    number_or(median(&recovered), 0, NEVER_RECOVERED),
                    median(&of(&|m| Some(m.reward_lost))),
                    median(&of(&|m| Some(m.forward_transfer))),
                    number_or(
                        median(&of(&|m| m.detection_delay.map(|x| x as f64))),
                        0,
                        NONE_FOUND
                    ),
                ));
            }
        }
        if !rows.is_empty() {
            let _ = writeln!(
                out,
                "\nRecovery per shift (medians across seeds; recovered: the smoothed reward regains {}% of its level over the {} rows before the shift; reward lost until then; forward transfer: reward per step over the first {} rows after the shift minus over the run's first rows; detection: first detection of any signal):\n",
                (crate::recovery::RECOVERED * 100.0).round(),
                crate::recovery::LEVEL_ROWS,
                crate::recovery::TRANSFER_ROWS
            );
            let _ = writeln!(
                out,
                "| algorithm | shift | step | recovered | recovery (steps) | reward lost | forward transfer | detection delay (steps) |"
            );
            let _ = writeln!(out, "|---|---|---|---|---|---|---|---|");
            for r in rows {
                let _ = writeln!(out, "{r}");
            }
        }
        // Detection: per algorithm and signal, over its seeds.
        let mut det: BTreeMap<(String, String, String), Tally> = BTreeMap::new();
        for r in runs
            .iter()
            .filter(|r| r.status.is_finished() && r.experiment == c.experiment)
        {
            for d in &r.detection {
                let e = det
                    .entry((r.label.clone(), d.detector.clone(), d.component.clone()))
                    .or_default();
                e.found += d.detected;
                e.total += d.shifts;
                if d.median_delay.is_finite() {
                    e.delays.push(d.median_delay);
                }
                e.false_alarms.push(d.false_alarms_per_million);
            }
        }
        if !det.is_empty() {
            let _ = writeln!(
                out,
                "\nChangepoint detection against the true shifts (detection.csv of each run):\n"
            );
            let _ = writeln!(
                out,
                "| algorithm | detector | signal | shifts found | median delay (steps) | false alarms per 1e6 steps |"
            );
            let _ = writeln!(out, "|---|---|---|---|---|---|");
            for ((label, detector, component), t) in det {
                let _ = writeln!(
                    out,
                    "| {label} | {detector} | {component} | {}/{} | {} | {:.1} |",
                    t.found,
                    t.total,
                    number_or(median(&t.delays), 0, NONE_FOUND),
                    t.false_alarms.iter().sum::<f64>() / t.false_alarms.len().max(1) as f64
                );
            }
        }
    }
    out
}

/// What a table says where no seed recovered within the interval after a shift.
const NEVER_RECOVERED: &str = "never within the interval";
/// What a table says where no detection came after a shift.
const NONE_FOUND: &str = "none found";

/// A number with `digits` decimals, or "n/a" where it is not defined (too few seeds).
fn number(v: f64, digits: usize) -> String {
    number_or(v, digits, "n/a")
}

/// A number with `digits` decimals, or what its absence means where it is not defined (the
/// median of no values).
fn number_or(v: f64, digits: usize, absent: &str) -> String {
    if v.is_finite() {
        format!("{v:.digits$}")
    } else {
        absent.into()
    }
}

/// A p-value: three significant digits, in e-notation below 0.001.
fn p_value(p: f64) -> String {
    match p {
        p if !p.is_finite() => "n/a".into(),
        p if p < 1e-3 => format!("{p:.2e}"),
        p => format!("{p:.3}"),
    }
}

/// "[low, high]" of an interval, or "n/a".
fn interval(i: Option<crate::stats::Interval>) -> String {
    match i {
        Some(i) => format!("[{:+.4}, {:+.4}]", i.low, i.high),
        None => "n/a".into(),
    }
}

/// The provenance table: what each group's runs are (fidelity) and what made them (build,
/// kernel, CPU), and the warnings of [`warnings`].
fn provenance(out: &mut String, c: &Comparison) {
    let _ = writeln!(
        out,
        "What each group is and what made its runs (build: the binary's commit and profile; kernel: the matrix-product kernel, its blocking and the fingerprint of a fixed product, equal where the arithmetic is bit for bit the same):\n"
    );
    let _ = writeln!(
        out,
        "| algorithm | fidelity | runs by build and kernel | CPU |"
    );
    let _ = writeln!(out, "|---|---|---|---|");
    for g in &c.groups {
        let builds: Vec<String> = g
            .provenance
            .iter()
            .map(|(k, n)| format!("{n}: {k}"))
            .collect();
        let _ = writeln!(
            out,
            "| {} | {} | {} | {} |",
            g.label,
            g.design.describe(),
            builds.join("; "),
            if g.cpus.is_empty() {
                UNRECORDED.into()
            } else {
                g.cpus.join("; ")
            }
        );
    }
    let _ = writeln!(out);
    for w in &c.warnings {
        let _ = writeln!(out, "**Warning:** {w}\n");
    }
}

/// The seed-level tables: every pair, the pairs again without collapsed runs, the 2x2
/// interactions.
fn seed_level(out: &mut String, c: &Comparison, over: &str) {
    if c.seed_tests.is_empty() {
        return;
    }
    let _ = writeln!(
        out,
        "\n### Seed-level comparisons\n\nOne sample per seed: its mean reward per step {over}. Difference of the groups' means (a - b) with 95% intervals from a percentile bootstrap over seeds ({} resamples; rough with 5 seeds, where it covers less than 95%) and from Welch's t; two-sided p-values of the exact Mann-Whitney U test and of the permutation test of the difference of means (over every split of the seeds; \"MC\": over {} random splits).\n",
        crate::stats::BOOTSTRAP_RESAMPLES,
        crate::stats::PERMUTATIONS
    );
    seed_table(out, &c.seed_tests);
    let collapsed: Vec<(&str, &Collapse)> = c
        .groups
        .iter()
        .flat_map(|g| g.collapsed.iter().map(|k| (g.label.as_str(), k)))
        .collect();
    if !collapsed.is_empty() {
        let _ = writeln!(
            out,
            "\nRuns that collapsed before the first shift (their mean reward per step over the last tenth of the period before the first shift is below {} of their best tenth of it, and lower by more than {}):\n",
            crate::seed_level::COLLAPSE_SHARE,
            crate::seed_level::COLLAPSE_DROP
        );
        for (label, k) in collapsed {
            let _ = writeln!(
                out,
                "- {label} seed {}: {:.4} over the last {} steps before the shift, best tenth {:.4}",
                k.seed, k.last, k.tenth_steps, k.best
            );
        }
        let _ = writeln!(out, "\nThe same comparisons without the collapsed runs:\n");
        seed_table(out, &c.without_collapsed);
    }
    if !c.interactions.is_empty() {
        let _ = writeln!(
            out,
            "\n2x2 interactions: (d - c) - (b - a), how much more the second agent gains over the first under the second fidelity than under the first, with 95% intervals (bootstrap over seeds; Welch's t with Welch-Satterthwaite degrees of freedom) and Welch's two-sided p:\n"
        );
        let _ = writeln!(
            out,
            "| a | b | c | d | (d - c) - (b - a) | 95% bootstrap | 95% Welch | Welch p |"
        );
        let _ = writeln!(out, "|---|---|---|---|---|---|---|---|");
        for i in &c.interactions {
            let [a, b, cc, d] = &i.labels;
            let estimate = i.bootstrap.map_or(f64::NAN, |b| b.estimate);
            let _ = writeln!(
                out,
                "| {a} | {b} | {cc} | {d} | {:+.4} | {} | {} | {} |",
                estimate,
                interval(i.bootstrap),
                interval(i.welch.map(|w| w.interval)),
                p_value(i.welch.map_or(f64::NAN, |w| w.p_value))
            );
        }
    }
}

/// One row per pair: seeds, difference and intervals, tests, verdict at 0.05 by Mann-Whitney.
fn seed_table(out: &mut String, tests: &[SeedTest]) {
    let _ = writeln!(
        out,
        "| a | b | seeds | mean a - b | 95% bootstrap | 95% Welch | Mann-Whitney U | p (exact) | permutation p | at level 0.05 |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|---|---|---|---|---|");
    for (a, b, t) in tests {
        let estimate = t.bootstrap.map_or(f64::NAN, |i| i.estimate);
        let (u, p) = t.mann_whitney.unwrap_or((f64::NAN, f64::NAN));
        let permutation = match t.permutation {
            Some((p, Exactness::Exact)) => p_value(p),
            Some((p, Exactness::MonteCarlo)) => format!("{} (MC)", p_value(p)),
            None => "n/a".into(),
        };
        let verdict = match (p < 0.05, estimate > 0.0) {
            _ if !p.is_finite() => "n/a".to_string(),
            (false, _) => "no significant difference".to_string(),
            (true, true) => format!("{a} > {b}"),
            (true, false) => format!("{b} > {a}"),
        };
        let _ = writeln!(
            out,
            "| {a} | {b} | {} vs {} | {:+.4} | {} | {} | {} | {} | {permutation} | {verdict} |",
            t.n_a,
            t.n_b,
            estimate,
            interval(t.bootstrap),
            interval(t.welch.map(|w| w.interval)),
            number(u, 1),
            p_value(p),
        );
    }
}

/// At most this many shift periods get a column each in the per-seed table (the paper's
/// observation shifts have 4; a reward inversion every 1e5 steps has 20, too many to read).
const MAX_PERIODS: usize = 6;

/// A step as the paper writes it: `5e5`, `1.5e6`, or the number itself when it is not that
/// round.
fn step_label(step: u64) -> String {
    if step == 0 {
        return "0".into();
    }
    let exponent = step.ilog10();
    let unit = 10u64.pow(exponent);
    match (
        step.is_multiple_of(unit),
        exponent > 0 && step.is_multiple_of(unit / 10),
    ) {
        (true, _) => format!("{}e{exponent}", step / unit),
        (false, true) => format!("{}e{exponent}", step as f64 / unit as f64),
        _ => step.to_string(),
    }
}

/// Each seed's mean reward per step `over` the compared span and, when the runs share their
/// shift steps and there are few, in each period between shifts: the numbers behind the
/// medians, seed by seed.
fn per_seed(out: &mut String, runs: &[RunData], c: &Comparison, over: &str) {
    let of = |g: &Group, seed: u64| {
        runs.iter().find(|r| {
            r.status.is_finished()
                && r.experiment == c.experiment
                && r.label == g.label
                && r.seed == seed
        })
    };
    let members: Vec<(&Group, u64, f64, &RunData)> = c
        .groups
        .iter()
        .flat_map(|g| {
            g.seeds
                .iter()
                .zip(&g.means)
                .filter_map(move |(&s, &m)| Some((g, s, m, of(g, s)?)))
        })
        .collect();
    let Some((_, _, _, first)) = members.first() else {
        return;
    };
    let mut bounds: Vec<u64> = first.shifts.clone();
    bounds.dedup();
    let periods = if !bounds.is_empty()
        && bounds.len() < MAX_PERIODS
        && members.iter().all(|m| m.3.shifts == first.shifts)
    {
        let end = first.rewards.last().map_or(0, |r| r.0);
        let mut edges = vec![0];
        edges.extend(bounds.iter().copied().filter(|&b| b > 0 && b < end));
        edges.push(end);
        edges.windows(2).map(|w| (w[0], w[1])).collect()
    } else {
        Vec::new()
    };
    let _ = write!(out, "\nPer seed: mean reward per step {over}");
    if !periods.is_empty() {
        let _ = write!(out, ", and in each period between shifts");
    }
    let _ = writeln!(out, ".\n");
    let _ = write!(out, "| algorithm | seed | {over} |");
    for (a, b) in &periods {
        let _ = write!(out, " {}-{} |", step_label(*a), step_label(*b));
    }
    let _ = writeln!(out, "\n|---|---|---|{}", "---|".repeat(periods.len()));
    for (g, seed, mean, run) in members {
        let _ = write!(out, "| {} | {seed} | {mean:.4} |", g.label);
        for &(a, b) in &periods {
            let v: Vec<f64> = run
                .rewards
                .iter()
                .filter(|(s, _)| *s > a && *s <= b)
                .map(|(_, r)| *r)
                .collect();
            let _ = write!(
                out,
                " {:.4} |",
                v.iter().sum::<f64>() / v.len().max(1) as f64
            );
        }
        let _ = writeln!(out);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_seed_gets_its_mean_and_the_means_between_its_shifts() {
        // Rows at 1000..=5000, shifts at 2000 and 4000: periods (0, 2000], (2000, 4000],
        // (4000, 5000].
        let runs = vec![
            RunData::for_test("a", 1, &[1.0, 2.0, 3.0, 4.0, 5.0], &[2000, 4000]),
            RunData::for_test("a", 2, &[0.0, 0.0, 1.0, 1.0, 1.0], &[2000, 4000]),
        ];
        let md = markdown(&runs);
        assert!(
            md.contains("| algorithm | seed | after the first shift | 0-2e3 | 2e3-4e3 | 4e3-5e3 |"),
            "{md}"
        );
        assert!(
            md.contains("| a | 1 | 4.0000 | 1.5000 | 3.5000 | 5.0000 |"),
            "{md}"
        );
        assert!(
            md.contains("| a | 2 | 1.0000 | 0.0000 | 1.0000 | 1.0000 |"),
            "{md}"
        );
        // Runs that do not share their shifts get the mean alone.
        let mixed = vec![
            runs[0].clone(),
            RunData::for_test("a", 3, &[1.0; 5], &[3000]),
        ];
        assert!(markdown(&mixed).contains("| a | 3 | 1.0000 |\n"));
        assert_eq!(
            [0, 500_000, 1_000_000, 1_500_000, 12_288, 2048].map(step_label),
            ["0", "5e5", "1e6", "1.5e6", "12288", "2048"]
        );
    }

    #[test]
    fn in_the_html_each_figure_comes_after_its_caption_not_beside_it() {
        let mut r = run("ppo_icm", 1, &[0.5; 30]);
        r.predictions = vec![(2048, 1.0, -1.0), (4096, 0.9, -0.8)];
        let html = crate::html::from_markdown(&markdown(&[r]));
        let caption = "<p>ppo_icm seed 1: what the reward model predicts a green and a red item pay, per rollout</p>";
        let figure = "<p><img src=\"e_ppo_icm_seed1_reward_model.png\"";
        let (c, f) = (html.find(caption), html.find(figure));
        assert!(c.is_some() && f.is_some() && c < f, "{html}");
    }

    #[test]
    fn a_shift_never_recovered_from_nor_detected_says_so_instead_of_nan() {
        let mut rewards = vec![1.0; 20];
        rewards.extend([0.0; 20]);
        let runs = vec![RunData::for_test("a", 1, &rewards, &[20_000])];
        let md = markdown(&runs);
        assert!(
            md.contains("| a | 1 | 20000 | 0/1 | never within the interval |"),
            "{md}"
        );
        assert!(md.contains(" | none found |\n"), "{md}");
        assert!(!md.contains("NaN"), "{md}");
    }

    fn run(label: &str, seed: u64, rewards: &[f64]) -> RunData {
        RunData::for_test(label, seed, rewards, &[2000])
    }

    #[test]
    fn a_stationary_experiment_is_summed_up_over_whole_runs() {
        let a: Vec<f64> = (0..25).map(|i| i as f64).collect();
        let runs = vec![
            RunData::for_test("a", 1, &a, &[]),
            RunData::for_test("b", 1, &a, &[]),
        ];
        let c = &compare(&runs)[0];
        assert!(!c.shifted);
        assert_eq!(c.groups[0].means, vec![12.0], "the mean of 0..=24");
        let md = markdown(&runs);
        assert!(
            md.contains("Mean reward per step over the whole run (the experiment has no shifts)"),
            "{md}"
        );
        assert!(!md.contains("after the first shift"), "{md}");
        assert!(compare(&[run("a", 1, &a)])[0].shifted);
    }

    #[test]
    fn samples_after_the_first_shift_every_tenth_and_pooled() {
        // Rows at 1000..=25000; after the shift at 2000: rows 3000.. (23 rows), every 10th:
        // the rows at 3000, 13000, 23000.
        let a: Vec<f64> = (0..25).map(|i| i as f64).collect();
        let b: Vec<f64> = (0..25).map(|i| -(i as f64)).collect();
        let runs = vec![run("a", 1, &a), run("a", 2, &a), run("b", 1, &b)];
        assert_eq!(runs[0].samples_after_first_shift(10), vec![2.0, 12.0, 22.0]);
        let c = &compare(&runs)[0];
        assert_eq!(c.groups[0].samples, vec![2.0, 12.0, 22.0, 2.0, 12.0, 22.0]);
        assert_eq!(c.groups[0].seeds, vec![1, 2]);
        // Mean of 2..=24.
        assert_eq!(c.groups[0].means, vec![13.0, 13.0]);
        let (x, y, t) = &c.tests[0];
        assert_eq!((x.as_str(), y.as_str()), ("a", "b"));
        let want = rank_sum(&c.groups[0].samples, &c.groups[1].samples).unwrap();
        assert_eq!(*t, want);
        assert!(t.statistic > 0.0);
        let md = markdown(&runs);
        assert!(md.contains("| a | 2 | 13.0000 |"), "{md}");
        assert!(
            md.contains("a > b") || md.contains("no significant difference"),
            "{md}"
        );
    }

    /// A run of a 2x2 design on JellyBean with curiosity or not and the given quirks on.
    fn designed(label: &str, agent: &str, on: &[&str], seed: u64, level: f64) -> RunData {
        let mut rewards = vec![0.1; 10];
        rewards.extend([level + 0.001 * seed as f64; 20]);
        let mut r = RunData::for_test(label, seed, &rewards, &[10_000]);
        r.design = Design {
            agent: agent.into(),
            applicable: if agent.contains("icm") {
                vec!["icm_reference_pairs".into(), "vision_scaled_by_255".into()]
            } else {
                vec!["vision_scaled_by_255".into()]
            },
            on: on.iter().map(|q| q.to_string()).collect(),
        };
        r
    }

    #[test]
    fn a_two_by_two_design_gets_its_interactions_and_the_seed_level_tables_lead() {
        let both = ["icm_reference_pairs", "vision_scaled_by_255"];
        let mut runs = Vec::new();
        for seed in 1..=5 {
            runs.push(designed("ppo", "ppo", &[], seed, 0.14));
            runs.push(designed("ppo_icm", "ppo_icm", &[], seed, 0.13));
            runs.push(designed("ppo_ref", "ppo", &both, seed, 0.04));
            runs.push(designed("ppo_icm_ref", "ppo_icm", &both, seed, 0.09));
            runs.push(designed(
                "ppo_icm_scaled255",
                "ppo_icm",
                &["vision_scaled_by_255"],
                seed,
                0.10,
            ));
        }
        let c = &compare(&runs)[0];
        // ppo_ref is PPO's cell under the reference's fidelity and under the scaling alone.
        let labels: Vec<[String; 4]> = c.interactions.iter().map(|i| i.labels.clone()).collect();
        assert_eq!(
            labels,
            vec![
                ["ppo", "ppo_icm", "ppo_ref", "ppo_icm_ref"].map(String::from),
                ["ppo", "ppo_icm", "ppo_ref", "ppo_icm_scaled255"].map(String::from),
            ]
        );
        // (0.09 - 0.04) - (0.13 - 0.14) = 0.06: the seed offsets cancel.
        let i = &c.interactions[0];
        assert!((i.bootstrap.unwrap().estimate - 0.06).abs() < 1e-9, "{i:?}");
        // Every pair seed by seed: 5 against 5, completely separated where the levels differ.
        assert_eq!(c.seed_tests.len(), 10);
        let (a, b, t) = &c.seed_tests[0];
        assert_eq!((a.as_str(), b.as_str()), ("ppo", "ppo_icm"));
        assert!((t.mann_whitney.unwrap().1 - 2.0 / 252.0).abs() < 1e-12);
        let md = markdown(&runs);
        let lead = md
            .find("### Seed-level comparisons")
            .expect("seed-level section");
        let pooled = md.find("### The paper's method").expect("pooled section");
        assert!(lead < pooled, "{md}");
        assert!(md.contains("| ppo | ppo_icm | 5 vs 5 | +0.0100 |"), "{md}");
        assert!(
            md.contains("| ppo | ppo_icm | ppo_ref | ppo_icm_ref | +0.0600 |"),
            "{md}"
        );
        assert!(
            md.contains("| ppo_ref | reference: vision_scaled_by_255 |"),
            "{md}"
        );
        assert!(
            md.contains("| ppo_icm_scaled255 | vision_scaled_by_255 |"),
            "{md}"
        );
        assert!(
            md.contains("| ppo | corrected (no quirk of the reference) |"),
            "{md}"
        );
        // No run says what made it: the report says so.
        assert!(
            md.contains("**Warning:** 25 run(s) carry no provenance"),
            "{md}"
        );
    }

    #[test]
    fn a_comparison_that_mixes_builds_says_so_and_collapsed_runs_are_set_apart() {
        let segment = |build: &str| crate::runs::Segment {
            from_step: 0,
            build: Some(build.into()),
            profile: "release".into(),
            cpu: "cpu".into(),
            kernel: "gemm avx512f, fingerprint 01".into(),
        };
        let mut runs = Vec::new();
        for seed in 1..=5 {
            let mut a = run("a", seed, &[0.1 + 0.01 * seed as f64; 30]);
            a.provenance = vec![segment("abc")];
            let mut b = run("b", seed, &[0.05 * seed as f64; 30]);
            b.provenance = vec![segment(if seed == 5 { "def+dirty" } else { "abc" })];
            runs.push(a);
            runs.push(b);
        }
        // Seed 3 of b learned and then fell to nothing before the shift at 2000... with 2
        // rows before the shift no tenth exists: give it a longer pre-shift period.
        let mut collapsed = vec![0.2; 90];
        collapsed.extend([0.0; 10]);
        collapsed.extend([0.0; 30]);
        let mut c3 = RunData::for_test("b", 3, &collapsed, &[100_000]);
        c3.provenance = vec![segment("abc")];
        // Its length as the others' say (their rows stand for longer windows), so that it pools
        // with them (runs::pool leaves out runs of other lengths; tested there).
        c3.total_steps = 30_000;
        runs.retain(|r| !(r.label == "b" && r.seed == 3));
        runs.push(c3);
        let c = &compare(&runs)[0];
        assert_eq!(c.warnings.len(), 1, "{:?}", c.warnings);
        assert!(
            c.warnings[0].contains("2 builds or kernels"),
            "{:?}",
            c.warnings
        );
        assert_eq!(c.groups[1].collapsed.len(), 1);
        assert_eq!(c.groups[1].collapsed[0].seed, 3);
        let (_, _, without) = &c.without_collapsed[0];
        assert_eq!((without.n_a, without.n_b), (5, 4));
        let md = markdown(&runs);
        assert!(
            md.contains("- b seed 3: 0.0000 over the last 10000 steps"),
            "{md}"
        );
        assert!(
            md.contains("The same comparisons without the collapsed runs"),
            "{md}"
        );
        assert!(
            md.contains("4: abc (release), kernel gemm avx512f, fingerprint 01; 1: def+dirty"),
            "{md}"
        );
    }

    #[test]
    fn plasticity_figures_for_the_first_seed_and_every_collapsed_one() {
        let mut runs = Vec::new();
        for seed in 1..=3 {
            let mut rewards = vec![0.2; 90];
            // Seed 3 falls to nothing before the shift at 100,000.
            rewards.extend([if seed == 3 { 0.0 } else { 0.2 }; 10]);
            rewards.extend([0.1; 20]);
            let mut r = RunData::for_test("ppo", seed, &rewards, &[100_000]);
            r.plasticity = vec![(0, [0.0, 0.1, 0.2], 50.0), (2048, [0.0, 0.2, 0.3], 40.0)];
            runs.push(r);
        }
        let md = markdown(&runs);
        assert!(
            md.contains("ppo seed 1: dormant units and feature rank per update\n\n![plasticity](e_ppo_seed1_plasticity.png)"),
            "{md}"
        );
        assert!(
            md.contains("ppo seed 3, which collapsed before the first shift: dormant units"),
            "{md}"
        );
        assert!(!md.contains("ppo seed 2: dormant"), "{md}");
        // The figures are drawn.
        let dir = std::env::temp_dir().join(format!("lifelong-plasticity-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (_, files) = write(&dir, &runs, "").unwrap();
        assert!(
            files
                .iter()
                .any(|f| f.ends_with("e_ppo_seed3_plasticity.png")),
            "{files:?}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_sweep_of_a_figure_heads_the_report() {
        let dir = std::env::temp_dir().join(format!("lifelong-heading-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        assert_eq!(sweep_heading(&dir), "");
        std::fs::write(
            dir.join("sweep.json"),
            r#"{"figure": {"name": "fig_x", "paper": "Figure 5 (fig:x)", "description": "what it shows"},
                "scale": "quick", "runs": 20, "jobs": 2, "host_cpus": 2, "wall_seconds": 1800.0}"#,
        )
        .unwrap();
        assert_eq!(
            sweep_heading(&dir),
            "**Figure 5 (fig:x)** (`lifelong sweep fig_x --scale quick`): what it shows\n\n\
             Sweep of 20 run(s) at the quick scale, 2 at a time on 2 CPU(s): 30.0 min of wall time in all.\n\n"
        );
        // A file that is not JSON is no heading, not an error.
        std::fs::write(dir.join("sweep.json"), "{trunc").unwrap();
        assert_eq!(sweep_heading(&dir), "");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
