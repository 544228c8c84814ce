//! Run directories as data: which experiment, algorithm and seed, the reward curve
//! (`metrics.csv`), the true shifts (`shifts.csv`) and the detection scores (`detection.csv`).

use lifelong_rundir::{CsvTable, RunDirError, RunStatus, files};
use std::path::{Path, PathBuf};

/// Why a run directory could not be read.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// A file could not be read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// A file's content is not what lifelong writes.
    #[error("{path}: {reason}")]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong, with the line.
        reason: String,
    },
}

/// One run, read from its directory.
#[derive(Debug, Clone, PartialEq)]
pub struct RunData {
    /// The directory.
    pub dir: PathBuf,
    /// Experiment name.
    pub experiment: String,
    /// Algorithm label.
    pub label: String,
    /// Seed.
    pub seed: u64,
    /// The run's length in steps (`run.total_steps`; cut by [`RunData::until`]).
    pub total_steps: u64,
    /// What its `run.json` says, and whether it enters the tables.
    pub status: Standing,
    /// (end step, mean reward per step) per metrics row.
    pub rewards: Vec<(u64, f64)>,
    /// Steps of the true shift events.
    pub shifts: Vec<u64>,
    /// Every shift event as (step, shift name, intensity), in file order.
    pub shift_events: Vec<(u64, String, f64)>,
    /// Rows of `detection.csv`; empty without the file.
    pub detection: Vec<DetectionSummary>,
    /// Every detector evaluation of `detector_signals.csv`; empty without the file.
    pub signals: Vec<Signal>,
    /// Steps of the detections logged in `changepoints.csv`, in file order; empty without the
    /// file. The same detections as the `detected` rows of `detector_signals.csv`, but from the
    /// small log that every run keeps: result folders leave the signals file out for its size.
    pub changepoints: Vec<u64>,
    /// (step, predicted reward of a green item, of a red item) per rollout, from the reward
    /// model's columns of `curiosity.csv`; empty without them.
    pub predictions: Vec<(u64, f64, f64)>,
    /// Per PPO update of the CNN, from `train.csv`'s plasticity columns: (first step of the
    /// rollout, dormant fraction at tau 0.025 of conv1, conv2 and the features, srank of the
    /// features); empty for runs without them.
    pub plasticity: Vec<(u64, [f64; 3], f64)>,
    /// Which of the reference's quirks could apply to the run and which were on.
    pub design: Design,
    /// What made the run's bytes, from `run.json`: one segment per launch (a resumed run has
    /// more than one); empty for runs made before provenance was recorded.
    pub provenance: Vec<Segment>,
}

/// A run's place in a design of agents and reference quirks (docs/fidelity.md): the label
/// without its fidelity suffix, the quirks that apply to it, and those that were on.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Design {
    /// The label without `_ref`, `_scaled255` or `_refpairs`: the agent.
    pub agent: String,
    /// Quirks that can change this run: the input scaling on JellyBean, the ICM pairs with
    /// curiosity.
    pub applicable: Vec<String>,
    /// Quirks on in `config.resolved.json`, whether or not they apply.
    pub on: Vec<String>,
}

impl Design {
    /// The quirks that were on and apply: what the run's bytes depend on.
    pub fn effective(&self) -> Vec<String> {
        self.on_of(&self.on)
    }

    /// `quirks` as they would act on this agent: those that apply to it.
    pub fn on_of(&self, quirks: &[String]) -> Vec<String> {
        let mut v: Vec<String> = quirks
            .iter()
            .filter(|q| self.applicable.contains(q))
            .cloned()
            .collect();
        v.sort();
        v
    }

    /// The fidelity in words: "corrected" or the quirks on, with "(every quirk: reference)"
    /// when all that apply are on.
    pub fn describe(&self) -> String {
        let on = self.effective();
        match (on.is_empty(), on.len() == self.applicable.len()) {
            (true, _) => "corrected (no quirk of the reference)".into(),
            (false, true) => format!("reference: {}", on.join(" + ")),
            (false, false) => on.join(" + "),
        }
    }
}

/// One launch of a run, from `run.json`'s `provenance` list: the build and the machine.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Segment {
    /// The step this launch started at (0, or the step a resume continued from).
    pub from_step: u64,
    /// The binary's git commit, with `+dirty` when its tree had changes (`unknown` when the
    /// build saw no repository); `None` when this segment was not recorded (the launcher was
    /// killed before it could write run.json).
    pub build: Option<String>,
    /// The build profile (`release`, `debug`, ...).
    pub profile: String,
    /// The CPU model.
    pub cpu: String,
    /// The matrix-product kernel and its blocking, and the fingerprint of a fixed product: equal
    /// fingerprints give equal bits.
    pub kernel: String,
}

/// How a launch, or a run, without provenance is shown.
pub const UNRECORDED: &str = "not recorded";

impl Segment {
    /// What the bytes of this segment depend on beyond the config: build and kernel.
    pub fn key(&self) -> String {
        match &self.build {
            Some(b) => format!("{b} ({}), kernel {}", self.profile, self.kernel),
            None => UNRECORDED.into(),
        }
    }
}

/// The `provenance` list of a `run.json` value (absent in runs made before it was recorded).
fn provenance(run_json: &serde_json::Value) -> Vec<Segment> {
    let text = |v: &serde_json::Value, k: &str| v[k].as_str().unwrap_or("").to_string();
    run_json["provenance"]
        .as_array()
        .into_iter()
        .flatten()
        .map(|v| Segment {
            from_step: v["from_step"].as_u64().unwrap_or(0),
            build: v["commit"].as_str().map(|c| match v["dirty"].as_bool() {
                Some(true) => format!("{c}+dirty"),
                _ => c.to_string(),
            }),
            profile: text(v, "profile"),
            cpu: text(v, "cpu"),
            kernel: text(v, "kernel"),
        })
        .collect()
}

/// The fidelity suffixes a label may carry (docs/fidelity.md).
const FIDELITY_SUFFIXES: [&str; 3] = ["_ref", "_scaled255", "_refpairs"];

/// A run's [`Design`] from its resolved config.
fn design(config: &serde_json::Value, label: &str) -> Design {
    let mut applicable = Vec::new();
    if config["world"]["kind"].as_str() == Some("jellybean") {
        applicable.push("vision_scaled_by_255".to_string());
    }
    if config["algorithm"]["curiosity"].is_object() {
        applicable.push("icm_reference_pairs".to_string());
    }
    let mut on: Vec<String> = config["fidelity"]
        .as_object()
        .into_iter()
        .flatten()
        .filter(|(_, v)| v.as_bool() == Some(true))
        .map(|(k, _)| k.clone())
        .collect();
    // A dose of the scaling is a fidelity of its own: `vision_divisor=16`.
    if let Some(d) = config["fidelity"]["vision_divisor"]
        .as_u64()
        .filter(|&d| d != 1)
    {
        let name = format!("vision_divisor={d}");
        if applicable.contains(&"vision_scaled_by_255".to_string()) {
            applicable.push(name.clone());
        }
        on.push(name);
    }
    applicable.sort();
    on.sort();
    let mut design = Design {
        agent: label.to_string(),
        applicable,
        on,
    };
    if !design.effective().is_empty() {
        let mut agent = label;
        if let Some(base) = FIDELITY_SUFFIXES.iter().find_map(|s| agent.strip_suffix(s)) {
            agent = base;
        }
        if let Some((base, digits)) = agent.rsplit_once("_div")
            && !digits.is_empty()
            && digits.bytes().all(|b| b.is_ascii_digit())
        {
            agent = base;
        }
        design.agent = agent.to_string();
    }
    design
}

/// One detector evaluation (a row of `detector_signals.csv`).
#[derive(Debug, Clone, PartialEq)]
pub struct Signal {
    /// Step the window ended at.
    pub step: u64,
    /// Detector name.
    pub detector: String,
    /// Signal name.
    pub component: String,
    /// The signal's value.
    pub value: f64,
    /// Whether a change was declared.
    pub detected: bool,
}

/// One row of a run's `detection.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct DetectionSummary {
    /// Detector name.
    pub detector: String,
    /// Signal name.
    pub component: String,
    /// Shifts detected.
    pub detected: u64,
    /// True shifts.
    pub shifts: u64,
    /// Median delay in steps (NaN without detections).
    pub median_delay: f64,
    /// False alarms per million steps.
    pub false_alarms_per_million: f64,
}

fn read(path: &Path) -> Result<String, ReportError> {
    std::fs::read_to_string(path).map_err(|source| ReportError::Io {
        path: path.to_path_buf(),
        source,
    })
}

fn format_error(path: &Path, reason: String) -> ReportError {
    ReportError::Format {
        path: path.to_path_buf(),
        reason,
    }
}

impl From<RunDirError> for ReportError {
    fn from(e: RunDirError) -> Self {
        match e {
            RunDirError::Io { path, reason } => ReportError::Io {
                path,
                source: reason,
            },
            RunDirError::Format { path, reason } => ReportError::Format { path, reason },
            other @ (RunDirError::Locked { .. } | RunDirError::Vanished { .. }) => {
                ReportError::Format {
                    path: PathBuf::new(),
                    reason: other.to_string(),
                }
            }
        }
    }
}

/// A run file that may be absent (a run without curiosity has no curiosity.csv).
fn optional(path: &Path) -> Result<Option<CsvTable>, ReportError> {
    match path.exists() {
        true => Ok(Some(CsvTable::read(path)?)),
        false => Ok(None),
    }
}

/// Reads one run directory.
pub fn load_run(dir: &Path) -> Result<RunData, ReportError> {
    let config_path = dir.join(files::CONFIG_RESOLVED);
    let config: serde_json::Value = serde_json::from_str(&read(&config_path)?)
        .map_err(|e| format_error(&config_path, e.to_string()))?;
    let text = |v: &serde_json::Value, what: &str| {
        v.as_str()
            .map(str::to_string)
            .ok_or_else(|| format_error(&config_path, format!("no {what}")))
    };
    let experiment = text(&config["name"], "name")?;
    let label = text(&config["algorithm"]["label"], "algorithm.label")?;
    let seed = config["run"]["seed"]
        .as_u64()
        .ok_or_else(|| format_error(&config_path, "no run.seed".into()))?;
    let total_steps = config["run"]["total_steps"]
        .as_u64()
        .ok_or_else(|| format_error(&config_path, "no run.total_steps".into()))?;
    let run_json = lifelong_rundir::read_run_json(dir)?.unwrap_or_default();
    let ended = match run_json.is_null() {
        true => None,
        false => Some(RunStatus::in_run_json(dir, &run_json)?),
    };
    let (status, files) = match load_data(dir) {
        Ok(files) => (Standing::Ended(ended), files),
        // A run still going (or killed) may have a file that has no header yet: it is listed,
        // not an error, as only finished runs enter the tables.
        Err(e) if ended != Some(RunStatus::Finished) => (
            Standing::Incomplete {
                ended,
                why: e.to_string(),
            },
            RunFiles::default(),
        ),
        Err(e) => return Err(e),
    };
    let design = design(&config, &label);
    Ok(RunData {
        dir: dir.to_path_buf(),
        experiment,
        label,
        seed,
        total_steps,
        status,
        rewards: files.rewards,
        shifts: files.shifts,
        shift_events: files.shift_events,
        detection: files.detection,
        signals: files.signals,
        changepoints: files.changepoints,
        predictions: files.predictions,
        plasticity: files.plasticity,
        design,
        provenance: provenance(&run_json),
    })
}

/// The data files of a run directory.
#[derive(Default)]
struct RunFiles {
    rewards: Vec<(u64, f64)>,
    shifts: Vec<u64>,
    shift_events: Vec<(u64, String, f64)>,
    detection: Vec<DetectionSummary>,
    signals: Vec<Signal>,
    changepoints: Vec<u64>,
    predictions: Vec<(u64, f64, f64)>,
    plasticity: Vec<(u64, [f64; 3], f64)>,
}

fn load_data(dir: &Path) -> Result<RunFiles, ReportError> {
    let (metrics, [step, reward]) =
        CsvTable::read_columns(&dir.join(files::METRICS), ["step", "reward_mean"])?;
    let rewards = (0..metrics.len())
        .map(|r| Ok((metrics.number(r, step)?, metrics.number(r, reward)?)))
        .collect::<Result<_, ReportError>>()?;
    let (events, [step, name, intensity]) =
        CsvTable::read_columns(&dir.join(files::SHIFTS), ["step", "name", "intensity"])?;
    let shift_events: Vec<(u64, String, f64)> = (0..events.len())
        .map(|r| {
            Ok((
                events.number(r, step)?,
                events.text(r, name).to_string(),
                events.number(r, intensity)?,
            ))
        })
        .collect::<Result<_, ReportError>>()?;
    let mut shifts: Vec<u64> = shift_events.iter().map(|e| e.0).collect();
    shifts.dedup();
    let signals = match optional(&dir.join(files::DETECTOR_SIGNALS))? {
        Some(t) => {
            let [step, detector, component, value, detected] =
                t.columns(["step", "detector", "component", "value", "detected"])?;
            (0..t.len())
                .map(|r| {
                    Ok(Signal {
                        step: t.number(r, step)?,
                        detector: t.text(r, detector).to_string(),
                        component: t.text(r, component).to_string(),
                        value: t.number(r, value)?,
                        detected: t.text(r, detected) == "1",
                    })
                })
                .collect::<Result<_, ReportError>>()?
        }
        None => Vec::new(),
    };
    let changepoints = match optional(&dir.join(files::CHANGEPOINTS))? {
        Some(t) => {
            let [step] = t.columns(["step"])?;
            (0..t.len())
                .map(|r| Ok(t.number(r, step)?))
                .collect::<Result<_, ReportError>>()?
        }
        None => Vec::new(),
    };
    let detection = match optional(&dir.join(files::DETECTION))? {
        Some(t) => {
            let [detector, component, detected, shifts, median, false_alarms] = t.columns([
                "detector",
                "component",
                "detected",
                "shifts",
                "median_delay",
                "false_alarms_per_million",
            ])?;
            (0..t.len())
                .map(|r| {
                    Ok(DetectionSummary {
                        detector: t.text(r, detector).to_string(),
                        component: t.text(r, component).to_string(),
                        detected: t.number(r, detected)?,
                        shifts: t.number(r, shifts)?,
                        // NaN where nothing was detected, as detection.csv writes it.
                        median_delay: t.number_or_nan(r, median)?,
                        false_alarms_per_million: t.number(r, false_alarms)?,
                    })
                })
                .collect::<Result<_, ReportError>>()?
        }
        None => Vec::new(),
    };
    let predicted = ["reward_model/predicted_green", "reward_model/predicted_red"];
    let predictions = match optional(&dir.join(files::CURIOSITY))? {
        Some(t) if t.has(predicted[0]) => {
            let [step, green, red] = t.columns(["step", predicted[0], predicted[1]])?;
            (0..t.len())
                .map(|r| Ok((t.number(r, step)?, t.number(r, green)?, t.number(r, red)?)))
                .collect::<Result<_, ReportError>>()?
        }
        _ => Vec::new(),
    };
    let dormant = [
        "conv1_dormant_0.025",
        "conv2_dormant_0.025",
        "features_dormant_0.025",
    ];
    let plasticity = match optional(&dir.join(files::TRAIN))? {
        Some(t) if t.has("features_srank") => {
            let [step, c1, c2, f, srank] = t.columns([
                "first_step",
                dormant[0],
                dormant[1],
                dormant[2],
                "features_srank",
            ])?;
            (0..t.len())
                .map(|r| {
                    let d = [t.number(r, c1)?, t.number(r, c2)?, t.number(r, f)?];
                    Ok((t.number(r, step)?, d, t.number(r, srank)?))
                })
                .collect::<Result<_, ReportError>>()?
        }
        _ => Vec::new(),
    };
    Ok(RunFiles {
        rewards,
        shifts,
        shift_events,
        detection,
        signals,
        changepoints,
        predictions,
        plasticity,
    })
}

/// Every run directory at or below `root` (two levels deep), in path order.
pub fn find_runs(root: &Path) -> Result<Vec<RunData>, ReportError> {
    let mut dirs = Vec::new();
    // A directory with a run's data but no config.resolved.json is a run that cannot be
    // placed: listed as damaged, never silently passed over.
    let mut visit = |d: &Path| {
        if d.join(files::METRICS).is_file() || d.join(files::RUN_JSON).is_file() {
            dirs.push(d.to_path_buf());
        }
    };
    visit(root);
    let list = |d: &Path| -> Vec<PathBuf> {
        let mut v: Vec<PathBuf> = std::fs::read_dir(d)
            .into_iter()
            .flatten()
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.is_dir())
            .collect();
        v.sort();
        v
    };
    for a in list(root) {
        visit(&a);
        for b in list(&a) {
            visit(&b);
        }
    }
    // One damaged run does not cost the report of the others: it is listed, with why, and
    // left out of every table.
    Ok(dirs
        .iter()
        .map(|d| load_run(d).unwrap_or_else(|e| RunData::damaged(d, &e)))
        .collect())
}

/// Where a run directory stands for the report: how its run ended, and whether it enters the
/// tables (only a finished run that pools with its group does).
#[derive(Debug, Clone, PartialEq)]
pub enum Standing {
    /// As its `run.json` says; `None` without one (still going, or its launcher was killed).
    Ended(Option<RunStatus>),
    /// Not finished, and one of its files is not whole yet (a run still writing it, or killed).
    Incomplete {
        /// As its `run.json` says.
        ended: Option<RunStatus>,
        /// Which file, and what is wrong with it.
        why: String,
    },
    /// Finished, but left out of its group by [`pool`], with why.
    LeftOut(String),
    /// The directory could not be read, with why: in no table.
    Damaged(String),
}

impl Standing {
    /// Whether the run finished and pools with its group: it enters the tables.
    pub fn is_finished(&self) -> bool {
        *self == Standing::Ended(Some(RunStatus::Finished))
    }
}

impl std::fmt::Display for Standing {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let ended = |s: &Option<RunStatus>| s.map_or("unknown", RunStatus::as_str);
        match self {
            Standing::Ended(s) => f.write_str(ended(s)),
            Standing::Incomplete { ended: s, why } => {
                write!(f, "{}, files incomplete: {why}", ended(s))
            }
            Standing::LeftOut(why) => write!(f, "left out: {why}"),
            Standing::Damaged(why) => write!(f, "damaged, left out: {why}"),
        }
    }
}

/// Leaves out of the tables the finished runs that do not belong with the others of their
/// experiment and algorithm, each with why (its status says it, and the report lists it):
/// a second run of a seed already there (a copied directory, a rerun: one seed is one sample,
/// the first in path order is kept), and runs of another length than the group's most common
/// one (cut them to a common prefix with `--until`). Runs of different builds stay pooled and
/// the comparison warns of them.
pub fn pool(mut runs: Vec<RunData>) -> Vec<RunData> {
    use std::collections::BTreeMap;
    let mut groups: BTreeMap<(String, String), Vec<usize>> = BTreeMap::new();
    for (i, r) in runs.iter().enumerate() {
        if r.status.is_finished() {
            groups
                .entry((r.experiment.clone(), r.label.clone()))
                .or_default()
                .push(i);
        }
    }
    for members in groups.values() {
        let mut lengths: BTreeMap<u64, usize> = BTreeMap::new();
        for &i in members {
            *lengths.entry(runs[i].total_steps).or_default() += 1;
        }
        // The most common length; of two as common, the longer.
        let common = lengths
            .iter()
            .max_by_key(|(len, n)| (**n, **len))
            .map(|(len, _)| *len)
            .unwrap_or(0);
        let mut kept: BTreeMap<u64, usize> = BTreeMap::new();
        for &i in members {
            let r = &runs[i];
            let reason = if r.total_steps != common {
                Some(format!(
                    "{} steps, where the other runs of {} have {common} (compare a common prefix with --until)",
                    r.total_steps, r.label
                ))
            } else if let Some(&first) = kept.get(&r.seed) {
                Some(format!(
                    "seed {} of {} again, after {} (one seed is one sample: the first is kept)",
                    r.seed,
                    r.label,
                    runs[first].dir.display()
                ))
            } else {
                kept.insert(r.seed, i);
                None
            };
            if let Some(reason) = reason {
                runs[i].status = Standing::LeftOut(reason);
            }
        }
    }
    runs
}

impl RunData {
    /// Whether the directory could not be read ([`Standing::Damaged`]).
    pub fn is_damaged(&self) -> bool {
        matches!(self.status, Standing::Damaged(_))
    }

    /// A run directory that could not be read: listed with the reason, in no table.
    fn damaged(dir: &Path, e: &ReportError) -> RunData {
        RunData {
            dir: dir.to_path_buf(),
            experiment: String::new(),
            label: String::new(),
            seed: 0,
            total_steps: 0,
            status: Standing::Damaged(e.to_string()),
            rewards: Vec::new(),
            shifts: Vec::new(),
            shift_events: Vec::new(),
            detection: Vec::new(),
            signals: Vec::new(),
            changepoints: Vec::new(),
            predictions: Vec::new(),
            plasticity: Vec::new(),
            design: Design::default(),
            provenance: Vec::new(),
        }
    }

    /// A finished run of experiment `e` with one metrics row per 1000 steps, for tests.
    #[cfg(test)]
    pub(crate) fn for_test(label: &str, seed: u64, rewards: &[f64], shifts: &[u64]) -> RunData {
        RunData {
            dir: format!("/r/{label}-{seed}").into(),
            experiment: "e".into(),
            label: label.into(),
            seed,
            total_steps: rewards.len() as u64 * 1000,
            status: Standing::Ended(Some(RunStatus::Finished)),
            rewards: rewards
                .iter()
                .enumerate()
                .map(|(i, &r)| ((i as u64 + 1) * 1000, r))
                .collect(),
            shifts: shifts.to_vec(),
            shift_events: shifts.iter().map(|&s| (s, "s".into(), 1.0)).collect(),
            detection: Vec::new(),
            signals: Vec::new(),
            changepoints: Vec::new(),
            predictions: Vec::new(),
            plasticity: Vec::new(),
            design: Design {
                agent: label.into(),
                ..Design::default()
            },
            provenance: Vec::new(),
        }
    }

    /// The per-row mean rewards after the first shift (all rows without shifts), every
    /// `every`-th one: the samples of the paper's Wilcoxon tests (docs/paper_setup.md section 5,
    /// every 10th).
    pub fn samples_after_first_shift(&self, every: usize) -> Vec<f64> {
        let first = self.shifts.first().copied().unwrap_or(0);
        self.rewards
            .iter()
            .filter(|(step, _)| *step > first)
            .step_by(every.max(1))
            .map(|(_, r)| *r)
            .collect()
    }

    /// The intervals `[start, end)` in which some shift is on (intensity above 0), up to the
    /// last metrics row.
    pub fn shift_intervals(&self) -> Vec<(u64, u64)> {
        let end = self.rewards.last().map_or(0, |r| r.0);
        let mut on: std::collections::BTreeMap<&str, u64> = Default::default();
        let mut out = Vec::new();
        for (step, name, intensity) in &self.shift_events {
            match (on.get(name.as_str()).copied(), *intensity > 0.0) {
                (None, true) => {
                    on.insert(name, *step);
                }
                (Some(start), false) => {
                    out.push((start, *step));
                    on.remove(name.as_str());
                }
                _ => {}
            }
        }
        out.extend(on.values().map(|&start| (start, end)));
        out.sort_unstable();
        out
    }

    /// The run's first `steps` steps only: metrics rows, shift events, detector evaluations,
    /// detections and reward-model predictions up to that step, to compare runs of different
    /// lengths over a common prefix. The detection summary (`detection.csv`, over the whole
    /// run) is dropped.
    pub fn until(mut self, steps: u64) -> RunData {
        self.total_steps = self.total_steps.min(steps);
        self.rewards.retain(|(step, _)| *step <= steps);
        self.shifts.retain(|&step| step < steps);
        self.shift_events.retain(|(step, _, _)| *step < steps);
        self.signals.retain(|s| s.step <= steps);
        self.changepoints.retain(|&step| step <= steps);
        self.predictions.retain(|(step, _, _)| *step <= steps);
        self.detection.clear();
        self
    }

    /// Mean reward per step after the first shift.
    pub fn mean_after_first_shift(&self) -> f64 {
        let v = self.samples_after_first_shift(1);
        v.iter().sum::<f64>() / v.len().max(1) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_runs_design_names_its_agent_and_the_quirks_that_act_on_it() {
        let config = |label: &str, curiosity: bool, fidelity: &str| {
            let curiosity = if curiosity {
                r#"{"method": "icm"}"#
            } else {
                "null"
            };
            serde_json::from_str::<serde_json::Value>(&format!(
                r#"{{"world": {{"kind": "jellybean"}}, "algorithm": {{"label": "{label}", "curiosity": {curiosity}}}, "fidelity": {fidelity}}}"#
            ))
            .unwrap()
        };
        let both = r#"{"vision_scaled_by_255": true, "icm_reference_pairs": true}"#;
        let d = design(&config("ppo_icm_ref", true, both), "ppo_icm_ref");
        assert_eq!(d.agent, "ppo_icm");
        assert_eq!(
            d.describe(),
            "reference: icm_reference_pairs + vision_scaled_by_255"
        );
        // Without curiosity the pairs do nothing: PPO's reference run is the scaling alone.
        let d = design(&config("ppo_ref", false, both), "ppo_ref");
        assert_eq!(
            (d.agent.as_str(), d.effective()),
            ("ppo", vec!["vision_scaled_by_255".to_string()])
        );
        let dose = r#"{"vision_scaled_by_255": false, "icm_reference_pairs": false, "vision_divisor": 16}"#;
        let d = design(&config("ppo_div16", false, dose), "ppo_div16");
        assert_eq!(
            (d.agent.as_str(), d.describe().as_str()),
            ("ppo", "vision_divisor=16")
        );
        let corrected = r#"{"vision_scaled_by_255": false, "icm_reference_pairs": false}"#;
        let d = design(&config("ppo_div", false, corrected), "ppo_div");
        assert_eq!(d.agent, "ppo_div", "a label of the user's own is kept");
        assert!(d.effective().is_empty());
    }

    #[test]
    fn a_copied_run_and_a_run_of_another_length_are_left_out_with_why() {
        let mut copy = RunData::for_test("ppo", 1, &[1.0, 2.0, 3.0], &[1000]);
        copy.dir = "/r/copy-of-ppo-1".into();
        let short = RunData::for_test("ppo", 3, &[1.0, 2.0], &[1000]);
        let runs = pool(vec![
            RunData::for_test("ppo", 1, &[1.0, 2.0, 3.0], &[1000]),
            RunData::for_test("ppo", 2, &[1.0, 2.0, 3.0], &[1000]),
            copy,
            short,
            // Another algorithm's seed 1 is its own sample.
            RunData::for_test("dqn", 1, &[1.0, 2.0], &[1000]),
        ]);
        let status: Vec<String> = runs.iter().map(|r| r.status.to_string()).collect();
        assert_eq!(status[..2], ["finished", "finished"]);
        assert_eq!(
            status[2],
            "left out: seed 1 of ppo again, after /r/ppo-1 (one seed is one sample: the first is kept)"
        );
        assert_eq!(
            status[3],
            "left out: 2000 steps, where the other runs of ppo have 3000 (compare a common prefix with --until)"
        );
        assert_eq!(status[4], "finished");
        // Cut to a common prefix, every run pools.
        let cut: Vec<RunData> = runs
            .iter()
            .map(|r| {
                RunData {
                    status: Standing::Ended(Some(RunStatus::Finished)),
                    ..r.clone()
                }
                .until(2000)
            })
            .filter(|r| r.dir != Path::new("/r/copy-of-ppo-1"))
            .collect();
        assert!(pool(cut).iter().all(|r| r.status.is_finished()));
        // The report lists them and leaves them out of the tables.
        let md = crate::report::markdown(&runs);
        assert!(md.contains("- left out: seed 1 of ppo again"), "{md}");
        assert!(md.contains("| ppo | 2 |"), "{md}");
    }

    #[test]
    fn a_run_cut_at_a_step_keeps_what_came_before_it() {
        let run = RunData::for_test("ppo", 1, &[1.0, 2.0, 3.0, 4.0, 5.0], &[2000, 4500]);
        let cut = run.clone().until(3000);
        assert_eq!(cut.rewards, vec![(1000, 1.0), (2000, 2.0), (3000, 3.0)]);
        assert_eq!(cut.shifts, vec![2000]);
        assert_eq!(cut.shift_events.len(), 1);
        assert_eq!(cut.samples_after_first_shift(1), vec![3.0]);
        assert_eq!(run.samples_after_first_shift(1), vec![3.0, 4.0, 5.0]);
    }

    fn run_dir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("lifelong-runs-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(
            dir.join("config.resolved.json"),
            r#"{"name": "e", "algorithm": {"label": "ppo"}, "run": {"seed": 3, "total_steps": 2000}}"#,
        )
        .unwrap();
        std::fs::write(
            dir.join("metrics.csv"),
            "step,reward_mean\n1000,0.5\n2000,0.25\n",
        )
        .unwrap();
        dir
    }

    #[test]
    fn a_run_still_writing_its_files_is_listed_and_a_finished_one_must_be_whole() {
        let dir = run_dir("incomplete");
        // shifts.csv created but its header not written yet, no run.json: a run in progress.
        std::fs::write(dir.join("shifts.csv"), "").unwrap();
        let r = load_run(&dir).unwrap();
        let status = r.status.to_string();
        assert!(
            status.starts_with("unknown, files incomplete: ")
                && status.contains("shifts.csv: empty file, expected a header"),
            "{status}"
        );
        assert!(r.rewards.is_empty() && r.seed == 3);
        // The same files in a run that says it finished are an error naming the file.
        std::fs::write(dir.join("run.json"), r#"{"status": "finished"}"#).unwrap();
        let e = load_run(&dir).unwrap_err().to_string();
        assert!(e.contains("shifts.csv") && e.contains("empty file"), "{e}");
        // In a folder of runs it is left out, with why, and the others still read.
        let root = dir
            .parent()
            .unwrap()
            .join(format!("lifelong-runs-folder-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        std::fs::create_dir_all(&root).unwrap();
        let good = run_dir("good");
        std::fs::write(good.join("shifts.csv"), "step,name,intensity\n").unwrap();
        std::fs::write(good.join("run.json"), r#"{"status": "finished"}"#).unwrap();
        std::fs::rename(&good, root.join("good")).unwrap();
        let bad = root.join("truncated");
        std::fs::create_dir_all(&bad).unwrap();
        for f in ["config.resolved.json", "run.json", "shifts.csv"] {
            std::fs::copy(root.join("good").join(f), bad.join(f)).unwrap();
        }
        std::fs::write(bad.join("metrics.csv"), "step,reward_mean\n1000,0.5\n2000").unwrap();
        // A run's data without its config.resolved.json: listed, not passed over.
        let unplaced = root.join("unplaced");
        std::fs::create_dir_all(&unplaced).unwrap();
        std::fs::copy(
            root.join("good").join("metrics.csv"),
            unplaced.join("metrics.csv"),
        )
        .unwrap();
        let runs = find_runs(&root).unwrap();
        assert_eq!(runs.len(), 3);
        let status: Vec<String> = runs.iter().map(|r| r.status.to_string()).collect();
        assert!(
            status[2].starts_with("damaged, left out: ")
                && status[2].contains("config.resolved.json"),
            "{}",
            status[2]
        );
        assert_eq!(status[0], "finished");
        assert!(
            status[1].starts_with("damaged, left out: ")
                && status[1].contains("metrics.csv: line 3: 1 fields, expected 2"),
            "{}",
            status[1]
        );
        // A field that is not a number names its line and column; NaN is not taken for one.
        std::fs::write(bad.join("metrics.csv"), "step,reward_mean\n1000,nan\n").unwrap();
        let e = load_run(&bad).unwrap_err().to_string();
        assert!(
            e.contains("line 2, column \"reward_mean\": \"nan\" is not a finite number"),
            "{e}"
        );
        let _ = std::fs::remove_dir_all(&root);
        // With a header it reads.
        std::fs::write(dir.join("shifts.csv"), "step,name,intensity\n").unwrap();
        let r = load_run(&dir).unwrap();
        assert_eq!(r.rewards, vec![(1000, 0.5), (2000, 0.25)]);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn detections_come_from_changepoints_csv_without_the_signals_file() {
        // A result folder keeps changepoints.csv and leaves out detector_signals.csv: the
        // detection delay must still be measured (it was NaN in every row of the reports).
        let dir = run_dir("changepoints");
        std::fs::write(dir.join("shifts.csv"), "step,name,intensity\n1000,s,1\n").unwrap();
        std::fs::write(
            dir.join("changepoints.csv"),
            "step,detector,component,value,score,threshold\n\
             640,page_hinkley,x,0.1,11,10\n1472,page_hinkley,y,0.2,12,10\n",
        )
        .unwrap();
        let r = load_run(&dir).unwrap();
        assert!(r.signals.is_empty());
        assert_eq!(r.changepoints, vec![640, 1472]);
        // The first detection after the shift at 1000 is 472 steps later; 640 came before it.
        let m = crate::recovery::recoveries(&r);
        assert_eq!(m[0].detection_delay, Some(472));
        assert_eq!(r.until(1000).changepoints, vec![640]);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
