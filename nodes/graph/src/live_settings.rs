//! Live settings (`lifelong_config::live`) in a node: served as ROS 2 parameters, applied at the
//! node's next rollout boundary, logged to `params.csv` with that step, and applied again at the
//! same steps when the run is resumed.
//!
//! [`LiveCore`] decides what changes when (no ROS, no file); [`LiveKnobs`] is the node's shell
//! around it: ROS requests in, rows out.

use crate::links::NodeName;
use crate::node_context::{NodeContext, NodeError, SharedRosNode};
use lifelong_bus::{DeclaredParameter, LiveParameters};
use lifelong_config::ExperimentConfig;
use lifelong_config::live::{LiveSettings, Owner};
use lifelong_rundir::{CsvTable, CsvWriter, RunDirError, files};
use std::path::Path;
use std::sync::Mutex;

/// The owner of `node`'s live settings, if it has any.
fn owner(node: NodeName) -> Option<Owner> {
    match node {
        NodeName::Learner => Some(Owner::Learner),
        NodeName::Curiosity => Some(Owner::Curiosity),
        _ => None,
    }
}

/// The ROS parameters `node` serves in a run of `config`: its live settings at the config's
/// values, each request checked against the values asked for so far (so alpha + beta stays at
/// most 1 across two requests). `None` for a node that has none.
pub fn declaration(config: &ExperimentConfig, node: NodeName) -> Option<LiveParameters> {
    let settings = LiveSettings::of(config, owner(node)?);
    if settings.is_empty() {
        return None;
    }
    let declared = settings
        .iter()
        .map(|s| DeclaredParameter {
            name: s.name.to_string(),
            value: s.value,
            description: s.description.to_string(),
            constraints: s.constraints(),
        })
        .collect();
    let asked = Mutex::new(settings);
    Some(LiveParameters {
        declared,
        check: Box::new(move |name, value| {
            let mut asked = asked.lock().unwrap_or_else(|e| e.into_inner());
            asked.set(name, value).map(|_| ())
        }),
    })
}

/// One change: from the rollout that starts at `step`, `node` uses `new` for `name`.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamChange {
    /// The first step of the rollout it takes effect with.
    pub step: u64,
    /// The node (`learner`, `curiosity`).
    pub node: String,
    /// The setting.
    pub name: String,
    /// Its value before.
    pub old: f64,
    /// Its value from `step` on.
    pub new: f64,
}

/// What changes at one boundary.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Boundary {
    /// Changes of the logged run that a resumed run applies again here (already in the log).
    pub replayed: Vec<ParamChange>,
    /// Changes asked for since the last boundary (to log).
    pub requested: Vec<ParamChange>,
    /// Requests refused now, with the reason (a value that no longer fits the settings).
    pub refused: Vec<String>,
}

impl Boundary {
    /// Every change, replayed first, in the order to apply them.
    pub fn changes(&self) -> impl Iterator<Item = &ParamChange> {
        self.replayed.iter().chain(&self.requested)
    }
}

/// A node's live settings as applied: their values now, and what a resumed run still has to
/// replay.
#[derive(Debug, Clone)]
pub struct LiveCore {
    node: String,
    applied: LiveSettings,
    /// The logged changes not yet replayed, by step.
    replay: Vec<ParamChange>,
}

impl LiveCore {
    /// The settings of `node` at the config's values; `logged` are the changes of the run being
    /// resumed (any node's: only `node`'s are kept).
    pub fn new(config: &ExperimentConfig, node: NodeName, logged: Vec<ParamChange>) -> Self {
        let applied = owner(node)
            .map(|o| LiveSettings::of(config, o))
            .unwrap_or_default();
        let mut replay: Vec<ParamChange> = logged
            .into_iter()
            .filter(|c| c.node == node.as_str())
            .collect();
        replay.sort_by_key(|c| c.step);
        LiveCore {
            node: node.as_str().to_string(),
            applied,
            replay,
        }
    }

    /// Whether the node has any live setting.
    pub fn is_empty(&self) -> bool {
        self.applied.is_empty()
    }

    /// What changes before the rollout that starts at `step`: the logged changes up to it, then
    /// `requests` (name, value) in the order they came.
    pub fn at(&mut self, step: u64, requests: Vec<(String, f64)>) -> Boundary {
        let mut b = Boundary::default();
        let due = self.replay.partition_point(|c| c.step <= step);
        for c in self.replay.drain(..due) {
            // A logged value is applied as logged: it passed the check when it was asked for.
            if self.applied.set(&c.name, c.new).is_err() {
                b.refused.push(format!(
                    "{}: the logged value {} at step {} no longer fits this run's settings",
                    c.name, c.new, c.step
                ));
                continue;
            }
            b.replayed.push(c);
        }
        for (name, value) in requests {
            match self.applied.set(&name, value) {
                Ok(old) => b.requested.push(ParamChange {
                    step,
                    node: self.node.clone(),
                    name,
                    old,
                    new: value,
                }),
                Err(reason) => b.refused.push(reason),
            }
        }
        b
    }
}

/// The logged changes of a run directory's `params.csv` (none when it has none).
pub fn read_log(run_dir: &Path) -> Result<Vec<ParamChange>, RunDirError> {
    let path = run_dir.join(files::PARAMS);
    if std::fs::metadata(&path)
        .map(|m| m.len() == 0)
        .unwrap_or(true)
    {
        return Ok(Vec::new());
    }
    let t = CsvTable::read(&path)?;
    let [step, node, name, old, new] = t.columns(files::PARAMS_HEADER)?;
    (0..t.len())
        .map(|row| {
            Ok(ParamChange {
                step: t.number(row, step)?,
                node: t.text(row, node).to_string(),
                name: t.text(row, name).to_string(),
                old: t.number(row, old)?,
                new: t.number(row, new)?,
            })
        })
        .collect()
}

/// A node's live settings behind its ROS parameters and `params.csv`.
pub struct LiveKnobs {
    core: LiveCore,
    ros: Option<SharedRosNode>,
    log: Option<CsvWriter>,
    run_dir: std::path::PathBuf,
    last: Option<ParamChange>,
}

impl LiveKnobs {
    /// The knobs of `node`; on resume with the logged changes to replay.
    pub fn new(
        ctx: &NodeContext,
        node: NodeName,
        ros: Option<SharedRosNode>,
    ) -> Result<Self, NodeError> {
        let logged = match ctx.spec.resume_step {
            Some(_) => read_log(&ctx.spec.run_dir)?,
            None => Vec::new(),
        };
        Ok(LiveKnobs {
            core: LiveCore::new(&ctx.spec.config, node, logged),
            ros,
            log: None,
            run_dir: ctx.spec.run_dir.clone(),
            last: None,
        })
    }

    /// The changes to apply before the rollout that starts at `step`, each logged: a request as
    /// a row of `params.csv` and a line on `/rosout`, a replayed change by showing its value
    /// on the node's parameter.
    pub fn at(&mut self, step: u64) -> Result<Vec<(String, f64)>, NodeError> {
        if self.core.is_empty() {
            return Ok(Vec::new());
        }
        let requests = match &self.ros {
            Some(n) => n
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .take_parameter_requests(),
            None => Vec::new(),
        };
        let b = self.core.at(step, requests);
        for reason in &b.refused {
            tracing::warn!("live setting not changed: {reason}");
        }
        for c in &b.replayed {
            tracing::info!(step, "{}: {} -> {} (replayed)", c.name, c.old, c.new);
            if let Some(n) = &self.ros {
                let n = n.lock().unwrap_or_else(|e| e.into_inner());
                if let Err(e) = n.show_parameter(&c.name, c.new) {
                    tracing::warn!("{e}");
                }
            }
        }
        if !b.requested.is_empty() && self.log.is_none() {
            let path = self.run_dir.join(files::PARAMS);
            self.log = Some(CsvWriter::appended(&path, &files::PARAMS_HEADER)?);
        }
        for c in &b.requested {
            tracing::info!(step, "{}: {} -> {}", c.name, c.old, c.new);
            if let Some(log) = self.log.as_mut() {
                log.row(&[&c.step, &c.node, &c.name, &c.old, &c.new])?;
            }
        }
        if let Some(c) = b.changes().last() {
            self.last = Some(c.clone());
        }
        Ok(b.changes().map(|c| (c.name.clone(), c.new)).collect())
    }

    /// The last change applied (logged or replayed), in words: what a diverged run names.
    pub fn last_change(&self) -> String {
        match &self.last {
            Some(c) => format!(
                "the last live change was {} {} -> {} at step {}",
                c.name, c.old, c.new, c.step
            ),
            None => "no live setting was changed".into(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use lifelong_config::live::{ALPHA, ENT_COEF, THRESHOLD};
    use lifelong_config::{Overrides, load_str};

    fn icm() -> ExperimentConfig {
        load_str(
            "world: {kind: jellybean}\nalgorithm: {preset: ppo_icm}\n",
            "x.yaml",
            "x",
            &Overrides::default(),
        )
        .unwrap()
    }

    fn change(step: u64, node: &str, name: &str, old: f64, new: f64) -> ParamChange {
        ParamChange {
            step,
            node: node.into(),
            name: name.into(),
            old,
            new,
        }
    }

    #[test]
    fn a_request_is_logged_with_the_step_it_takes_effect_and_its_old_value() {
        let mut core = LiveCore::new(&icm(), NodeName::Learner, Vec::new());
        let b = core.at(2048, vec![(ENT_COEF.into(), 0.01), (ENT_COEF.into(), 0.02)]);
        assert_eq!(
            b.requested,
            [
                change(2048, "learner", ENT_COEF, 0.0, 0.01),
                change(2048, "learner", ENT_COEF, 0.01, 0.02)
            ]
        );
        // Checked again against what is applied: alpha 0.85 leaves no room above 1.
        let b = core.at(4096, vec![(ALPHA.into(), 1.5), (THRESHOLD.into(), 3.0)]);
        assert!(b.requested.is_empty());
        assert_eq!(b.refused.len(), 2, "{:?}", b.refused);
    }

    #[test]
    fn a_resumed_run_replays_its_logged_changes_at_their_steps() {
        let logged = vec![
            change(4096, "learner", ENT_COEF, 0.0, 0.05),
            change(2048, "curiosity", THRESHOLD, 10.0, 20.0),
            change(2048, "learner", ALPHA, 0.85, 0.5),
        ];
        let mut core = LiveCore::new(&icm(), NodeName::Learner, logged);
        assert_eq!(core.at(0, Vec::new()), Boundary::default());
        let b = core.at(2048, vec![(ENT_COEF.into(), 0.01)]);
        assert_eq!(b.replayed, [change(2048, "learner", ALPHA, 0.85, 0.5)]);
        assert_eq!(b.requested, [change(2048, "learner", ENT_COEF, 0.0, 0.01)]);
        let order: Vec<_> = b.changes().map(|c| c.name.as_str()).collect();
        assert_eq!(order, [ALPHA, ENT_COEF]);
        let b = core.at(4096, Vec::new());
        assert_eq!(b.replayed, [change(4096, "learner", ENT_COEF, 0.0, 0.05)]);
        assert_eq!(core.at(6144, Vec::new()), Boundary::default());
    }

    #[test]
    fn the_ros_check_follows_the_values_asked_for() {
        let params = declaration(&icm(), NodeName::Learner).unwrap();
        let declared: Vec<(&str, f64)> = params
            .declared
            .iter()
            .map(|d| (d.name.as_str(), d.value))
            .collect();
        assert_eq!(declared, [(ENT_COEF, 0.0), (ALPHA, 0.85)]);
        assert_eq!(
            params.declared[1].constraints,
            "a number in [0, 1], with algorithm.curiosity.alpha + algorithm.curiosity.beta at most 1"
        );
        assert!(
            params.declared[0]
                .description
                .contains("entropy coefficient")
        );
        assert!((params.check)(ALPHA, 0.5).is_ok());
        assert!((params.check)(ENT_COEF, -0.1).is_err());
        assert!(declaration(&icm(), NodeName::Env).is_none());
        let curiosity = declaration(&icm(), NodeName::Curiosity).unwrap();
        assert_eq!(
            (
                curiosity.declared[0].name.as_str(),
                curiosity.declared[0].value
            ),
            (THRESHOLD, 10.0)
        );
        assert_eq!(curiosity.declared[0].constraints, "a number > 0");
    }

    #[test]
    fn the_log_reads_back_as_written() {
        let dir = std::env::temp_dir().join(format!("live-log-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        assert!(read_log(&dir).unwrap().is_empty());
        let mut w = CsvWriter::appended(&dir.join(files::PARAMS), &files::PARAMS_HEADER).unwrap();
        w.row(&[&2048, &"learner", &ENT_COEF, &0.0, &0.01]).unwrap();
        assert_eq!(
            read_log(&dir).unwrap(),
            [change(2048, "learner", ENT_COEF, 0.0, 0.01)]
        );
    }
}
