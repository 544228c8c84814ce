//! The statistics table of a set of runs: per experiment, each algorithm's reward after the first
//! shift across seeds, pairwise Wilcoxon rank-sum tests as in the paper (per-1000-step rewards
//! after the first shift, every 10th, seeds pooled), and how each signal detected the shifts.

use crate::runs::RunData;
use crate::stats::{RankSum, median, quantile, rank_sum};
use std::collections::BTreeMap;
use std::fmt::Write;

/// Every 10th per-1000-step reward enters the tests (SPEC section 5).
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
}

/// One experiment's algorithms and their pairwise tests.
#[derive(Debug, Clone, PartialEq)]
pub struct Comparison {
    /// Experiment name.
    pub experiment: String,
    /// Algorithms, by label.
    pub groups: Vec<Group>,
    /// (a, b, test of a against b) for every pair.
    pub tests: Vec<(String, String, RankSum)>,
    /// Whether any run of the experiment has a shift: without one, the means and the tests
    /// are over whole runs.
    pub shifted: bool,
}

/// Groups finished runs by experiment and algorithm and tests every pair.
pub fn compare(runs: &[RunData]) -> Vec<Comparison> {
    let mut by: BTreeMap<String, BTreeMap<String, Vec<&RunData>>> = BTreeMap::new();
    for r in runs.iter().filter(|r| r.status == "finished") {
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
                    Group {
                        label,
                        seeds: rs.iter().map(|r| r.seed).collect(),
                        means: rs.iter().map(|r| r.mean_after_first_shift()).collect(),
                        samples: rs
                            .iter()
                            .flat_map(|r| r.samples_after_first_shift(SUBSAMPLE))
                            .collect(),
                    }
                })
                .collect();
            let mut tests = Vec::new();
            for i in 0..groups.len() {
                for j in i + 1..groups.len() {
                    if let Some(t) = rank_sum(&groups[i].samples, &groups[j].samples) {
                        tests.push((groups[i].label.clone(), groups[j].label.clone(), t));
                    }
                }
            }
            Comparison {
                experiment,
                groups,
                tests,
                shifted,
            }
        })
        .collect()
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

/// File name of a run's changepoint figure.
pub fn changepoint_image_name(experiment: &str, label: &str, seed: u64, extension: &str) -> String {
    let stem = image_name(&format!("{experiment}_{label}_seed{seed}"), extension);
    stem.replace("_rewards.", "_changepoints.")
}

/// The finished run whose figures stand for algorithm `g` in `experiment`: its first seed.
fn first_seed<'r>(runs: &'r [RunData], experiment: &str, g: &Group) -> Option<&'r RunData> {
    runs.iter().find(|r| {
        r.status == "finished"
            && r.experiment == experiment
            && r.label == g.label
            && Some(&r.seed) == g.seeds.first()
    })
}

/// The reward-model figure's file name for one run.
pub fn predictions_image_name(experiment: &str, label: &str, seed: u64, extension: &str) -> String {
    let stem = image_name(&format!("{experiment}_{label}_seed{seed}"), extension);
    stem.replace("_rewards.", "_reward_model.")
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
    let comparisons = compare(runs);
    for c in &comparisons {
        let of: Vec<&RunData> = runs
            .iter()
            .filter(|r| r.status == "finished" && r.experiment == c.experiment)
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
                let name = changepoint_image_name(&c.experiment, &g.label, run.seed, "png");
                let (png, svg) = crate::plots::changepoints(run, &dir.join(name))?;
                files.extend([png, svg]);
            }
            if !run.predictions.is_empty() {
                let name = predictions_image_name(&c.experiment, &g.label, run.seed, "png");
                let (png, svg) = crate::plots::predictions(run, &dir.join(name))?;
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

/// `report.md`: the tables of [`compare`] and the detection summary.
pub fn markdown(runs: &[RunData]) -> String {
    render(runs, &compare(runs), "")
}

/// `report.md` from the runs and their [`compare`] result, `preamble` below the title.
fn render(runs: &[RunData], comparisons: &[Comparison], preamble: &str) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "# lifelong report\n");
    out.push_str(preamble);
    let finished = runs.iter().filter(|r| r.status == "finished").count();
    let _ = writeln!(
        out,
        "{} run directories, {finished} finished (only finished runs enter the tables).\n",
        runs.len()
    );
    for r in runs.iter().filter(|r| r.status != "finished") {
        let what = if r.is_damaged() {
            "left out"
        } else {
            "not finished"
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
        if !c.tests.is_empty() {
            let _ = writeln!(
                out,
                "\nWilcoxon rank-sum tests (two-sided) on every {SUBSAMPLE}th per-row reward {over}, seeds pooled:\n"
            );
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
                    "\n{} seed {}: ![changepoints]({})",
                    g.label,
                    run.seed,
                    changepoint_image_name(&c.experiment, &g.label, run.seed, "png")
                );
            }
            if !run.predictions.is_empty() {
                let _ = writeln!(
                    out,
                    "\n{} seed {}: what the reward model predicts a green and a red item pay, per rollout: ![reward model]({})",
                    g.label,
                    run.seed,
                    predictions_image_name(&c.experiment, &g.label, run.seed, "png")
                );
            }
        }
        // Recovery per shift, over each algorithm's seeds.
        let mut rows = Vec::new();
        for g in &c.groups {
            let per_seed: Vec<Vec<crate::recovery::ShiftRecovery>> = runs
                .iter()
                .filter(|r| {
                    r.status == "finished" && r.experiment == c.experiment && r.label == g.label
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
                    "| {} | {} | {} | {}/{} | {:.0} | {:.0} | {:+.4} | {:.0} |",
                    g.label,
                    k + 1,
                    per_seed[0][k].step,
                    recovered.len(),
                    per_seed.len(),
                    median(&recovered),
                    median(&of(&|m| Some(m.reward_lost))),
                    median(&of(&|m| Some(m.forward_transfer))),
                    median(&of(&|m| m.detection_delay.map(|x| x as f64))),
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
            .filter(|r| r.status == "finished" && r.experiment == c.experiment)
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
                    "| {label} | {detector} | {component} | {}/{} | {:.0} | {:.1} |",
                    t.found,
                    t.total,
                    median(&t.delays),
                    t.false_alarms.iter().sum::<f64>() / t.false_alarms.len().max(1) as f64
                );
            }
        }
    }
    out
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
            r.status == "finished"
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
