//! The experiment config: world, shifts with schedules, algorithm, seeds, budget, output,
//! transport. Read from YAML with every problem reported at once.

use crate::algorithm::{
    self, ALGORITHM_KINDS, AlgorithmConfig, CuriosityConfig, DqnConfig, Exploration, Minibatches,
    PpoConfig,
};
use crate::fidelity::{self, Fidelity};
use crate::presets;
use crate::settings;
use crate::settings::{AtLeast, Check, Choice, Flag, Given, OneOf, Settings};
use crate::yaml::{Ctx, Map, Node, Problem, Range, parse_document, root};
use lifelong_env::cartpole::CartPoleParams;
use lifelong_env::jellybean::JellyBeanConfig;
use lifelong_env::shift::{CartPoleTargets, ShiftKind};
use lifelong_env::{WorldConfig, WorldKind};
use lifelong_shift::{Schedule, ScheduledShift, ShiftPlan};
use serde::Serialize;
use serde_json::{Value, json};
use std::net::Ipv4Addr;
use std::path::{Path, PathBuf};

/// An algorithm with the label its curves carry (the preset name unless given).
#[derive(Debug, Clone, PartialEq)]
pub struct Algorithm {
    /// Name in plots and tables, e.g. `ppo_icm`.
    pub label: String,
    /// Hyperparameters.
    pub config: AlgorithmConfig,
}

/// How the nodes of a run talk.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TransportMode {
    /// Separate processes; heavy data over iceoryx2 shared memory, control over DDS (default).
    Shm,
    /// Separate processes, everything over DDS (nodes on several hosts).
    Dds,
    /// One process, nodes as threads wired with in-memory channels.
    InProcess,
}

impl TransportMode {
    const TABLE: [(&'static str, TransportMode); 3] = [
        ("shm", TransportMode::Shm),
        ("dds", TransportMode::Dds),
        ("in_process", TransportMode::InProcess),
    ];

    /// The mode's name in configs.
    pub fn name(self) -> &'static str {
        Self::TABLE
            .iter()
            .find(|(_, m)| *m == self)
            .expect("every mode is in the table")
            .0
    }
}

/// What one link between node processes travels over.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LinkMedium {
    /// iceoryx2 shared memory: both ends on one host.
    Shm,
    /// ROS 2 topics `<ns>/link/<name>` over DDS: the ends may be on different hosts.
    Dds,
}

impl LinkMedium {
    const TABLE: [(&'static str, LinkMedium); 2] =
        [("shm", LinkMedium::Shm), ("dds", LinkMedium::Dds)];

    /// The medium's name in configs.
    pub fn name(self) -> &'static str {
        match self {
            LinkMedium::Shm => "shm",
            LinkMedium::Dds => "dds",
        }
    }
}

/// A link of a multi-process run as `transport.links` names it; the two control links, between
/// the shift scheduler and the env, share one setting.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LinkSetting {
    /// Observations to the actor.
    Steps,
    /// Actions back to the env.
    Actions,
    /// Rollouts to the learner and the curiosity node.
    Rollouts,
    /// Intrinsic rewards to the learner.
    Intrinsic,
    /// Policy versions to the actor.
    Policy,
    /// Injections and their answers between the shift scheduler and the env.
    Control,
}

impl LinkSetting {
    /// Every setting, in [`LinkMedia::NAMES`] order.
    pub const ALL: [LinkSetting; 6] = [
        LinkSetting::Steps,
        LinkSetting::Actions,
        LinkSetting::Rollouts,
        LinkSetting::Intrinsic,
        LinkSetting::Policy,
        LinkSetting::Control,
    ];

    /// Its key under `transport.links`.
    pub fn name(self) -> &'static str {
        LinkMedia::NAMES[self as usize]
    }
}

/// The medium of each link of a multi-process run (`transport.links`): env and actor on a robot
/// over shared memory, say, with the learner on another host over DDS.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LinkMedia([LinkMedium; 6]);

impl LinkMedia {
    /// The links, as `transport.links` names them: observations to the actor, actions back,
    /// rollouts to learner and curiosity, intrinsic rewards to the learner, policy versions to
    /// the actor, and control between the shift scheduler and the env (both directions).
    pub const NAMES: [&'static str; 6] = [
        "steps",
        "actions",
        "rollouts",
        "intrinsic",
        "policy",
        "control",
    ];

    /// Every link over `medium`.
    pub fn all(medium: LinkMedium) -> Self {
        LinkMedia([medium; 6])
    }

    /// The media a run in `mode` uses without `transport.links`: all dds for `dds`, else all
    /// shm (in_process runs use neither).
    pub fn for_mode(mode: TransportMode) -> Self {
        match mode {
            TransportMode::Dds => LinkMedia::all(LinkMedium::Dds),
            _ => LinkMedia::all(LinkMedium::Shm),
        }
    }

    /// The medium of `link`.
    pub fn medium(&self, link: LinkSetting) -> LinkMedium {
        self.0[link as usize]
    }

    /// The medium of link `name` (one of [`LinkMedia::NAMES`]).
    pub fn get(&self, name: &str) -> Option<LinkMedium> {
        Self::NAMES
            .iter()
            .position(|n| *n == name)
            .map(|i| self.0[i])
    }

    /// Whether any link uses `medium`.
    pub fn uses(&self, medium: LinkMedium) -> bool {
        self.0.contains(&medium)
    }

    /// `shm` or `dds` when every link uses it, else `steps=shm,actions=shm,...`: the form
    /// [`LinkMedia::parse`] reads.
    pub fn describe(&self) -> String {
        if let Some(m) = [LinkMedium::Shm, LinkMedium::Dds]
            .into_iter()
            .find(|&m| *self == LinkMedia::all(m))
        {
            return m.name().into();
        }
        Self::NAMES
            .iter()
            .zip(self.0)
            .map(|(n, m)| format!("{n}={}", m.name()))
            .collect::<Vec<_>>()
            .join(",")
    }

    /// Reads [`LinkMedia::describe`]'s form back.
    pub fn parse(text: &str) -> Option<Self> {
        let medium = |name: &str| {
            LinkMedium::TABLE
                .iter()
                .find(|(n, _)| *n == name)
                .map(|t| t.1)
        };
        if let Some(m) = medium(text) {
            return Some(LinkMedia::all(m));
        }
        let mut media = LinkMedia::all(LinkMedium::Shm);
        let mut seen = 0;
        for part in text.split(',') {
            let (name, m) = part.split_once('=')?;
            let i = Self::NAMES.iter().position(|n| *n == name)?;
            media.0[i] = medium(m)?;
            seen |= 1 << i;
        }
        (seen == (1 << Self::NAMES.len()) - 1).then_some(media)
    }
}

/// Which online changepoint detector the curiosity node runs on each signal.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum DetectorKind {
    /// Page-Hinkley on standardised samples (default: cheap, a documented false-alarm rate).
    PageHinkley,
    /// Bayesian online changepoint detection (Adams & MacKay, 2007).
    Bocpd,
}

impl Choice for DetectorKind {
    const CHOICES: &'static [(&'static str, Self)] =
        &[("page_hinkley", Self::PageHinkley), ("bocpd", Self::Bocpd)];
}

impl DetectorKind {
    /// The detector's name in configs and in `changepoints.csv`.
    pub fn name(self) -> &'static str {
        self.choice_name()
    }
}

settings! {
    /// How long a run is and how often it writes: top-level keys of an experiment config.
    #[derive(Debug, Clone, Copy, PartialEq, Serialize)]
    pub struct StepSettings {
        /// Environment steps per run. Default (and the paper's): 2,000,000.
        total_steps: u64 = 2_000_000, AtLeast(1);
        /// Steps per learning episode (GAE bootstraps and DQN targets stop there); the world
        /// never resets. Default (and the paper's): 10,000.
        soft_horizon: u64 = lifelong_shift::SOFT_HORIZON, AtLeast(1);
        /// Steps per row of `metrics.csv` (the paper averages rewards every 1,000 steps).
        /// Default: 1,000.
        metrics_interval: u64 = 1000, AtLeast(1);
        /// Environment steps between learner checkpoints (`lifelong run --resume` continues
        /// from the last one). Default: 100,000.
        checkpoint_interval: u64 = 100_000, AtLeast(1);
    }
}

settings! {
    /// Changepoint detection settings.
    #[derive(Debug, Clone, Copy, PartialEq, Serialize)]
    pub struct ChangepointConfig {
        /// The detector. Default: page_hinkley.
        detector: DetectorKind = DetectorKind::PageHinkley, OneOf;
        /// A detection within this many steps after a true shift counts as finding it
        /// (`detection.csv`). Default: 100,000.
        max_delay: u64 = 100_000, AtLeast(1);
        /// The score at which a change is declared; absent takes the detector's default
        /// (Page-Hinkley 10, BOCPD 0.8), and BOCPD's must be below 1. Live: ROS parameter
        /// `changepoint.threshold`.
        threshold: Option<f64> = None, Given(Range::Positive), omit_if "Option::is_none";
        /// Page-Hinkley's drift allowed per sample before it counts as change, in standard
        /// deviations. Default 0.5. Live: `changepoint.drift`.
        drift: f64 = 0.5, Range::NonNegative;
        /// BOCPD's prior probability of a change at each sample. Default 1/250. Live:
        /// `changepoint.hazard`.
        hazard: f64 = 1.0 / 250.0, Range::UnitOpen;
    }
}

impl ChangepointConfig {
    /// The threshold in force: the configured one, else the detector's default (Page-Hinkley
    /// 10 standard deviations of cumulative drift, BOCPD 0.8 of posterior mass on short runs).
    pub fn threshold(&self) -> f64 {
        self.threshold.unwrap_or(match self.detector {
            DetectorKind::PageHinkley => 10.0,
            DetectorKind::Bocpd => 0.8,
        })
    }

    /// The range the threshold must lie in: a score for Page-Hinkley, a probability for BOCPD.
    pub fn threshold_range(&self) -> Range {
        match self.detector {
            DetectorKind::PageHinkley => Range::Positive,
            DetectorKind::Bocpd => Range::UnitOpen,
        }
    }
}

settings! {
    /// ROS 2 settings of a run.
    #[derive(Debug, Clone, PartialEq, Serialize)]
    pub struct RosConfig {
        /// DDS domain; absent takes `ROS_DOMAIN_ID`, else 0.
        domain_id: Option<u32> = None, DomainId, omit_if "Option::is_none";
        /// Namespace of the run's nodes; absent makes `/<name>/<seed>`.
        namespace: Option<String> = None, Namespace, omit_if "Option::is_none";
        /// IPv4 addresses of the interfaces DDS may use. Default: loopback only, so nothing
        /// leaves the machine.
        networks: Vec<Ipv4Addr> = vec![Ipv4Addr::LOCALHOST], Networks;
        /// Record the run's ROS traffic (changepoints, shift events and commands, progress,
        /// `/clock`, `/rosout`) to an MCAP file in the run directory. Default: true.
        record: bool = true, Flag;
    }
}

/// A DDS domain id: DDS maps domain d to UDP ports 7400 + 250 d and up; 232 is the last that
/// fits.
struct DomainId;

impl Check<Option<u32>> for DomainId {
    fn read(&self, node: &Node<'_>, ctx: &mut Ctx, target: &mut Option<u32>) {
        if let Some(v) = node.u64(ctx) {
            match u32::try_from(v) {
                Ok(d) if d <= 232 => *target = Some(d),
                _ => ctx.problem(node, format!("found {v}: expected {}", self.expected())),
            }
        }
    }

    fn expected(&self) -> String {
        "a domain id from 0 to 232 (0 to 101 avoids ephemeral ports)".into()
    }
}

/// An absolute ROS namespace.
struct Namespace;

impl Check<Option<String>> for Namespace {
    fn read(&self, node: &Node<'_>, ctx: &mut Ctx, target: &mut Option<String>) {
        if let Some(ns) = node.str(ctx) {
            match lifelong_msgs::check_namespace(&ns) {
                Ok(()) => *target = Some(ns),
                Err(reason) => ctx.problem(node, reason),
            }
        }
    }

    fn expected(&self) -> String {
        "an absolute ROS namespace such as /lifelong/run1".into()
    }
}

/// A non-empty list of interface addresses.
struct Networks;

impl Check<Vec<Ipv4Addr>> for Networks {
    fn read(&self, node: &Node<'_>, ctx: &mut Ctx, target: &mut Vec<Ipv4Addr>) {
        let Some(items) = node.seq(ctx) else { return };
        let mut networks = Vec::new();
        for item in &items {
            if let Some(text) = item.str(ctx) {
                match text.parse::<Ipv4Addr>() {
                    Ok(ip) => networks.push(ip),
                    Err(_) => ctx.problem(item, format!("found {text:?}: expected an IPv4 address of an interface, such as 127.0.0.1")),
                }
            }
        }
        if networks.is_empty() && items.is_empty() {
            ctx.problem(node, "found an empty list: expected at least one interface address (127.0.0.1 keeps DDS on this machine)");
        } else if !networks.is_empty() {
            *target = networks;
        }
    }

    fn expected(&self) -> String {
        "a list of IPv4 addresses of this host's interfaces".into()
    }
}

/// One experiment, fully resolved: every default filled in, every preset applied.
#[derive(Debug, Clone, PartialEq)]
pub struct ExperimentConfig {
    /// Name of the experiment (default: the file's stem).
    pub name: String,
    /// What the experiment shows, for people.
    pub description: String,
    /// The world and its parameters.
    pub world: WorldConfig,
    /// Shifts, applied in this order at every step.
    pub shifts: Vec<ScheduledShift>,
    /// The learner.
    pub algorithm: Algorithm,
    /// One run per seed. Paper: 1 to 5.
    pub seeds: Vec<u64>,
    /// How long a run is and how often it writes (`total_steps`, `soft_horizon`,
    /// `metrics_interval`, `checkpoint_interval`: top-level keys of the config).
    pub steps: StepSettings,
    /// Where run directories go.
    pub output_dir: PathBuf,
    /// How nodes talk.
    pub transport: TransportMode,
    /// Over what each link travels between node processes: all shm for `shm`, all dds for `dds`,
    /// unless `transport.links` names a link's medium.
    pub links: LinkMedia,
    /// `transport.compose: [env, actor]`: env and actor as one process (as ROS 2 composes nodes
    /// in one container), their per-step links in memory; the other three stay processes.
    pub compose_env_actor: bool,
    /// ROS 2 settings.
    pub ros: RosConfig,
    /// Changepoint detection.
    pub changepoint: ChangepointConfig,
    /// Which of the reference code's quirks the run reproduces (default: none). The pairing
    /// quirk shows here as what runs: on when the curiosity models train on the reference's
    /// pairs, whichever setting asked for it.
    pub fidelity: Fidelity,
}

/// The one home of the defaults of every optional field: JellyBean-Base, stationary, PPO with
/// Stable-Baselines3's defaults, seed 1, the paper's 2e6 steps and 10,000-step soft horizon,
/// metrics every 1000 steps, a checkpoint every 100,000, `runs/`, shared-memory links, ROS on
/// loopback, Page-Hinkley, the corrected fidelity. A config file must still name its world and
/// its algorithm: a run of the wrong world by default would be worse than an error.
impl Default for ExperimentConfig {
    fn default() -> Self {
        ExperimentConfig {
            name: "experiment".into(),
            description: String::new(),
            world: WorldConfig::JellyBean(JellyBeanConfig::default()),
            shifts: Vec::new(),
            algorithm: Algorithm {
                label: "ppo".into(),
                config: AlgorithmConfig::Ppo(PpoConfig::default()),
            },
            seeds: vec![1],
            steps: StepSettings::default(),
            output_dir: "runs".into(),
            transport: TransportMode::Shm,
            links: LinkMedia::for_mode(TransportMode::Shm),
            compose_env_actor: false,
            ros: RosConfig::default(),
            changepoint: ChangepointConfig::default(),
            fidelity: Fidelity::default(),
        }
    }
}

impl ExperimentConfig {
    /// The name of a run's directory: `<experiment>-<algorithm label>-seed<seed>`.
    pub fn run_dir_name(&self, seed: u64) -> String {
        format!("{}-{}-seed{seed}", self.name, self.algorithm.label)
    }

    /// About how many bytes one run of this config holds at its peak, for the sizes that grow
    /// with the config: PPO's rollout in four places at once (the actor's, the message, the
    /// learner's and the curiosity node's copy), DQN's replay buffer (one byte per JellyBean
    /// value, an f32 per CartPole value, and its per-transition fields), plus 256 MiB for the
    /// five processes, their networks and buffers.
    pub fn memory_estimate(&self) -> u64 {
        let obs_len = self.world.obs_len() as u64;
        let sizes = match &self.algorithm.config {
            AlgorithmConfig::Ppo(p) => 4 * p.n_steps.saturating_mul(obs_len * 4 + 32),
            AlgorithmConfig::Dqn(d) => {
                let value = match self.world {
                    WorldConfig::JellyBean(_) => 1,
                    WorldConfig::CartPole(_) => 4,
                };
                d.buffer_size.saturating_mul(obs_len * value + 24)
            }
            AlgorithmConfig::Random => 0,
        };
        sizes.saturating_add(256 << 20)
    }

    /// The curiosity settings of a PPO run with Reactive Exploration, with its PPO settings (the
    /// curiosity models train on PPO's schedule).
    pub fn curiosity(&self) -> Option<(&CuriosityConfig, &PpoConfig)> {
        match &self.algorithm.config {
            AlgorithmConfig::Ppo(p) => p.curiosity.as_ref().map(|c| (c, p)),
            _ => None,
        }
    }

    /// The period of the first periodic shift (what DQN's informed epsilon restarts with).
    pub fn first_shift_period(&self) -> Option<u64> {
        self.shifts.iter().find_map(|s| match s.schedule {
            Schedule::Toggle { period } | Schedule::Gradual { period } => Some(period),
            _ => None,
        })
    }

    /// The run's shift plan (valid by construction: the loader checked it).
    pub fn plan(&self) -> ShiftPlan {
        ShiftPlan::new(self.world.kind(), self.shifts.clone())
            .expect("shifts were checked at load time")
    }

    /// The resolved config as JSON, which is also YAML: loading it gives this config back.
    pub fn to_json(&self) -> Value {
        let world = match &self.world {
            WorldConfig::JellyBean(c) => json!({
                "kind": "jellybean",
                "vision_range": c.vision_range,
                "banana_probability": c.banana_probability,
                "onion_probability": c.onion_probability,
            }),
            WorldConfig::CartPole(p) => json!({
                "kind": "cartpole",
                "gravity": p.gravity,
                "cart_mass": p.cart_mass,
                "pole_mass": p.pole_mass,
                "pole_half_length": p.pole_half_length,
                "force_mag": p.force_mag,
                "tau": p.tau,
                "x_limit": p.x_limit,
            }),
        };
        let mut algorithm =
            serde_json::to_value(&self.algorithm.config).expect("configs serialise");
        algorithm["label"] = json!(self.algorithm.label);
        let mut resolved = json!({
            "name": self.name,
            "description": self.description,
            "world": world,
            "shifts": self.shifts.iter().map(shift_to_json).collect::<Vec<_>>(),
            "algorithm": algorithm,
            "seeds": self.seeds,
            "output_dir": self.output_dir.display().to_string(),
            "transport": transport_to_json(self.transport, &self.links, self.compose_env_actor),
            "ros": serde_json::to_value(&self.ros).expect("configs serialise"),
            "changepoint": serde_json::to_value(self.changepoint).expect("configs serialise"),
            "fidelity": self.fidelity.to_json(),
        });
        // The step settings are top-level keys, written from their settings! block.
        if let (Value::Object(top), Value::Object(steps)) = (
            &mut resolved,
            serde_json::to_value(self.steps).expect("configs serialise"),
        ) {
            top.extend(steps);
        }
        resolved
    }
}

fn transport_to_json(mode: TransportMode, links: &LinkMedia, compose_env_actor: bool) -> Value {
    let mut t = json!({ "mode": mode.name() });
    if *links != LinkMedia::for_mode(mode) {
        let named: serde_json::Map<String, Value> = LinkMedia::NAMES
            .iter()
            .map(|&n| {
                (
                    n.to_string(),
                    json!(links.get(n).expect("a link name").name()),
                )
            })
            .collect();
        t["links"] = Value::Object(named);
    }
    if compose_env_actor {
        t["compose"] = json!(["env", "actor"]);
    }
    t
}

fn shift_to_json(s: &ScheduledShift) -> Value {
    let mut v = json!({ "name": s.name, "kind": s.kind.name() });
    match s.kind {
        ShiftKind::Rotation { quarter_turns } => v["degrees"] = json!(quarter_turns as i64 * 90),
        ShiftKind::CartPoleParams(t) => {
            for (key, value) in [
                ("cart_mass", t.cart_mass),
                ("pole_half_length", t.pole_half_length),
                ("force_mag", t.force_mag),
            ] {
                if let Some(value) = value {
                    v[key] = json!(value);
                }
            }
        }
        _ => {}
    }
    v["schedule"] = match s.schedule {
        Schedule::Toggle { period }
        | Schedule::Gradual { period }
        | Schedule::Sawtooth { period } => {
            json!({ "kind": s.schedule.name(), "period": period })
        }
        Schedule::Once { at } => json!({ "kind": "once", "at": at }),
        Schedule::Window { start, end } => json!({ "kind": "window", "start": start, "end": end }),
    };
    v
}

/// Why a config could not be loaded.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The config has problems; all of them are listed.
    #[error("{} problem{} in the config:\n{}", .0.len(), if .0.len() == 1 { "" } else { "s" },
        .0.iter().map(|p| format!("  {p}")).collect::<Vec<_>>().join("\n"))]
    Invalid(Vec<Problem>),
}

/// Changes applied on top of a file (the command line's).
#[derive(Debug, Clone, Default)]
pub struct Overrides {
    /// Use this algorithm preset instead of the file's `algorithm`.
    pub algorithm_preset: Option<String>,
    /// Use this fidelity instead of the file's `fidelity` (`--fidelity`).
    pub fidelity: Option<Fidelity>,
}

/// Loads and checks the experiment in `path`.
pub fn load_file(path: &Path, overrides: &Overrides) -> Result<ExperimentConfig, ConfigError> {
    let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    load_str(&text, &path.display().to_string(), &stem, overrides)
}

/// Loads and checks an experiment from YAML text. `file` names it in problems; `default_name`
/// is the name when the text gives none.
pub fn load_str(
    text: &str,
    file: &str,
    default_name: &str,
    overrides: &Overrides,
) -> Result<ExperimentConfig, ConfigError> {
    let mut ctx = Ctx::new(file);
    let config = parse_document(text, &mut ctx)
        .and_then(|doc| read_experiment(&root(&doc), &mut ctx, default_name, overrides));
    let problems = ctx.into_problems();
    match config {
        Some(config) if problems.is_empty() => Ok(config),
        _ => Err(ConfigError::Invalid(problems)),
    }
}

/// `transport.links`: a medium per named link, the others taking the mode's.
fn read_links(node: &Node<'_>, mode: TransportMode, ctx: &mut Ctx) -> Option<LinkMedia> {
    if mode == TransportMode::InProcess {
        ctx.problem(
            node,
            "transport.links: in_process runs every link in memory; links are for the \
             multi-process modes (shm, dds)",
        );
        return None;
    }
    let mut m = node.map(ctx)?;
    let mut media = LinkMedia::for_mode(mode);
    for (i, name) in LinkMedia::NAMES.iter().enumerate() {
        m.choice_into(ctx, name, &mut media.0[i], &LinkMedium::TABLE);
    }
    m.finish(ctx);
    Some(media)
}

/// `transport.compose`: the nodes that share a process. Only the lock-step pair, env and actor,
/// for now: the one pair whose links carry a message every step.
fn read_compose(node: &Node<'_>, mode: TransportMode, ctx: &mut Ctx) -> bool {
    let Some(items) = node.seq(ctx) else {
        return false;
    };
    let mut names: Vec<String> = items.iter().filter_map(|n| n.str(ctx)).collect();
    if names.len() != items.len() {
        return false;
    }
    names.sort();
    if names != ["actor", "env"] {
        ctx.problem(
            node,
            format!(
                "transport.compose: found [{}]: expected [env, actor], the one pair of nodes that \
                 can share a process yet",
                names.join(", ")
            ),
        );
        return false;
    }
    if mode == TransportMode::InProcess {
        ctx.problem(
            node,
            "transport.compose: in_process already runs every node in one process",
        );
        return false;
    }
    true
}

fn missing(ctx: &mut Ctx, at: &Node<'_>, key: &str, expected: &str) {
    ctx.problem(at, format!("missing key {key:?}: expected {expected}"));
}

fn read_experiment(
    node: &Node<'_>,
    ctx: &mut Ctx,
    default_name: &str,
    overrides: &Overrides,
) -> Option<ExperimentConfig> {
    let mut m = node.map(ctx)?;
    let name = match m.take("name") {
        Some(n) => n.str(ctx).filter(|name| {
            let plain = !name.is_empty()
                && !name.starts_with('.')
                && name
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || "_-.".contains(c));
            if !plain {
                // The name becomes a directory under --out: a path would escape it.
                ctx.problem(
                    &n,
                    format!(
                        "found {name:?}: expected a plain name of letters, digits, '_', '-' and \
                         '.' (not starting with '.'), since it names the run's directory"
                    ),
                );
            }
            plain
        }),
        None => None,
    }
    .unwrap_or_else(|| default_name.to_string());
    let description = m
        .take("description")
        .and_then(|n| n.str(ctx))
        .unwrap_or_default();

    let world = match m.take("world") {
        Some(n) => read_world(&n, ctx),
        None => {
            missing(
                ctx,
                node,
                "world",
                "a mapping with kind: jellybean or kind: cartpole",
            );
            None
        }
    };
    let shifts = match (m.take("shifts"), &world) {
        (Some(n), Some(w)) => read_shifts(&n, ctx, w.kind()),
        (None, _) => Some(Vec::new()),
        (Some(_), None) => None, // checked once the world is readable
    };

    let algorithm_node = m.take("algorithm");
    let algorithm = match (&overrides.algorithm_preset, &algorithm_node) {
        (Some(preset), _) => {
            let at = algorithm_node.clone().unwrap_or_else(|| node.clone());
            preset_layer(preset, &at, ctx).inspect(|a| algorithm::check(&a.config, &at, ctx))
        }
        (None, Some(n)) => read_algorithm(n, ctx),
        (None, None) => {
            missing(
                ctx,
                node,
                "algorithm",
                "a preset name such as ppo, or a mapping with kind: ppo, dqn or random",
            );
            None
        }
    };

    let defaults = ExperimentConfig::default();
    let mut seeds = defaults.seeds;
    if let Some(n) = m.take("seeds") {
        seeds = read_seeds(&n, ctx).unwrap_or(seeds);
    }
    let mut steps = defaults.steps;
    steps.apply(&mut m, ctx);
    let output_dir = m
        .take("output_dir")
        .and_then(|n| n.str(ctx))
        .map(PathBuf::from)
        .unwrap_or(defaults.output_dir);

    let mut transport = defaults.transport;
    let mut links = None;
    let mut compose_env_actor = defaults.compose_env_actor;
    if let Some(n) = m.take("transport")
        && let Some(mut t) = n.map(ctx)
    {
        t.choice_into(ctx, "mode", &mut transport, &TransportMode::TABLE);
        if let Some(ln) = t.take("links") {
            links = Some(read_links(&ln, transport, ctx));
        }
        if let Some(cn) = t.take("compose") {
            compose_env_actor = read_compose(&cn, transport, ctx);
        }
        t.finish(ctx);
    }
    let links = links
        .flatten()
        .unwrap_or_else(|| LinkMedia::for_mode(transport));
    let ros = m
        .take("ros")
        .map(|n| read_ros(&n, ctx))
        .unwrap_or(defaults.ros);
    let mut changepoint = defaults.changepoint;
    if let Some(n) = m.take("changepoint")
        && let Some(mut c) = n.map(ctx)
    {
        changepoint.apply(&mut c, ctx);
        // The threshold's range depends on the detector: a probability for BOCPD.
        let range = changepoint.threshold_range();
        if let Some(t) = changepoint.threshold
            && !range.contains(t)
            && let Some(at) = c.take("threshold")
        {
            ctx.problem(
                &at,
                format!(
                    "found {}: expected {}",
                    crate::yaml::compact(t),
                    range.expected()
                ),
            );
        }
        c.finish(ctx);
    }
    let fidelity_node = m.take("fidelity");
    let fidelity = match (overrides.fidelity, &fidelity_node) {
        (Some(f), _) => Some(f),
        (None, Some(n)) => fidelity::read(n, ctx),
        (None, None) => Some(defaults.fidelity),
    };
    // A label the config spells out is kept (config.resolved.json spells out the suffixed one).
    let label_given = overrides.algorithm_preset.is_none()
        && algorithm_node
            .as_ref()
            .and_then(|n| n.map(&mut Ctx::new("")))
            .is_some_and(|a| a.has("label"));
    m.finish(ctx);

    let (world, shifts, mut algorithm, mut fidelity) = (world?, shifts?, algorithm?, fidelity?);
    let curiosity = match &mut algorithm.config {
        AlgorithmConfig::Ppo(PpoConfig {
            curiosity: Some(c), ..
        }) => Some(c),
        _ => None,
    };
    let jellybean = matches!(world, WorldConfig::JellyBean(_));
    if !label_given {
        let suffix = fidelity.label_suffix(jellybean, curiosity.is_some());
        algorithm.label.push_str(&suffix);
    }
    match curiosity {
        Some(c) => {
            if fidelity.icm_reference_pairs {
                c.minibatches = Minibatches::ReferencePairs;
            }
            fidelity.icm_reference_pairs = c.minibatches == Minibatches::ReferencePairs;
        }
        None => fidelity.icm_reference_pairs = false,
    }
    if let AlgorithmConfig::Ppo(PpoConfig {
        first_layer_divisor: d @ 2..,
        ..
    }) = &algorithm.config
    {
        if !jellybean {
            let at = algorithm_node.clone().unwrap_or_else(|| node.clone());
            ctx.problem(&at, format!("first_layer_divisor is {d}, which reparametrises JellyBean's CNN: expected 1 for this world"));
        } else if !label_given {
            algorithm.label.push_str(&format!("_reparam{d}"));
        }
    }
    if let AlgorithmConfig::Dqn(DqnConfig {
        exploration: Exploration::Informed,
        ..
    }) = &algorithm.config
        && !shifts.iter().any(|s| {
            matches!(
                s.schedule,
                Schedule::Toggle { .. } | Schedule::Gradual { .. }
            )
        })
    {
        let at = algorithm_node.unwrap_or_else(|| node.clone());
        ctx.problem(&at, "exploration is informed, which restarts epsilon at each shift of a periodic schedule: expected a shift with a toggle or gradual schedule");
    }
    Some(ExperimentConfig {
        name,
        description,
        world,
        shifts,
        algorithm,
        seeds,
        steps,
        output_dir,
        transport,
        links,
        compose_env_actor,
        ros,
        changepoint,
        fidelity,
    })
}

fn read_world(node: &Node<'_>, ctx: &mut Ctx) -> Option<WorldConfig> {
    let mut m = node.map(ctx)?;
    let kind = match m.take("kind") {
        Some(k) => k.choice(ctx, &["jellybean", "cartpole"]),
        None => {
            missing(ctx, node, "kind", "jellybean or cartpole");
            None
        }
    };
    let world = match kind.as_deref() {
        Some("jellybean") => {
            let mut c = JellyBeanConfig::default();
            let mut range = c.vision_range as u64;
            m.u64_into(ctx, "vision_range", &mut range, 1);
            c.vision_range = range.min(u32::MAX as u64) as u32;
            m.f64_into(
                ctx,
                "banana_probability",
                &mut c.banana_probability,
                Range::Probability,
            );
            m.f64_into(
                ctx,
                "onion_probability",
                &mut c.onion_probability,
                Range::Probability,
            );
            match c.validate() {
                Ok(()) => Some(WorldConfig::JellyBean(c)),
                Err(e) => {
                    ctx.problem(node, e.to_string());
                    None
                }
            }
        }
        Some("cartpole") => {
            let mut p = CartPoleParams::default();
            for (key, value) in [
                ("gravity", &mut p.gravity),
                ("cart_mass", &mut p.cart_mass),
                ("pole_mass", &mut p.pole_mass),
                ("pole_half_length", &mut p.pole_half_length),
                ("force_mag", &mut p.force_mag),
                ("tau", &mut p.tau),
                ("x_limit", &mut p.x_limit),
            ] {
                m.f64_into(ctx, key, value, cartpole_range(key));
            }
            Some(WorldConfig::CartPole(p))
        }
        _ => {
            // The kind is unreadable: its other keys cannot be judged.
            m.allow(&[
                "vision_range",
                "banana_probability",
                "onion_probability",
                "gravity",
                "cart_mass",
                "pole_mass",
                "pole_half_length",
                "force_mag",
                "tau",
                "x_limit",
            ]);
            None
        }
    };
    m.finish(ctx);
    world
}

fn read_shifts(node: &Node<'_>, ctx: &mut Ctx, world: WorldKind) -> Option<Vec<ScheduledShift>> {
    let items = node.seq(ctx)?;
    let mut shifts: Vec<ScheduledShift> = Vec::new();
    let mut ok = true;
    for item in &items {
        match read_shift(item, ctx, world) {
            Some(s) if shifts.iter().any(|o| o.name == s.name) => {
                ctx.problem(
                    item,
                    format!(
                        "a second shift is named {:?}: expected unique names (set name: on one)",
                        s.name
                    ),
                );
                ok = false;
            }
            Some(s) => shifts.push(s),
            None => ok = false,
        }
    }
    ok.then_some(shifts)
}

fn read_shift(node: &Node<'_>, ctx: &mut Ctx, world: WorldKind) -> Option<ScheduledShift> {
    let mut m = node.map(ctx)?;
    let name = m.take("name").and_then(|n| n.str(ctx));
    let kind_name = match m.take("kind") {
        Some(k) => k.choice(ctx, &ShiftKind::NAMES),
        None => {
            missing(ctx, node, "kind", &ShiftKind::NAMES.join(", "));
            None
        }
    };
    let kind = match kind_name.as_deref() {
        Some("reward_inversion") => Some(ShiftKind::RewardInversion),
        Some("colour_swap") => Some(ShiftKind::ColourSwap),
        Some("gw_swap") => Some(ShiftKind::GreenWhiteSwap),
        Some("rotation") => match m.take("degrees") {
            Some(d) => d.i64(ctx).and_then(|deg| match ShiftKind::rotation(deg) {
                Ok(k) => Some(k),
                Err(e) => {
                    ctx.problem(&d, e.to_string());
                    None
                }
            }),
            None => {
                missing(
                    ctx,
                    node,
                    "degrees",
                    "a multiple of 90 (the paper's presets use 180)",
                );
                None
            }
        },
        Some("cartpole_params") => {
            let mut targets = CartPoleTargets::default();
            let read = |key: &'static str, m: &mut Map<'_>, ctx: &mut Ctx| {
                let mut v = f64::NAN;
                m.f64_into(ctx, key, &mut v, cartpole_range(key));
                (!v.is_nan()).then_some(v)
            };
            targets.cart_mass = read("cart_mass", &mut m, ctx);
            targets.pole_half_length = read("pole_half_length", &mut m, ctx);
            targets.force_mag = read("force_mag", &mut m, ctx);
            match ShiftKind::cartpole_params(targets) {
                Ok(k) => Some(k),
                Err(e) => {
                    ctx.problem(node, e.to_string());
                    None
                }
            }
        }
        _ => {
            m.allow(&["degrees", "cart_mass", "pole_half_length", "force_mag"]);
            None
        }
    };
    let schedule = match m.take("schedule") {
        Some(s) => read_schedule(&s, ctx),
        None => {
            missing(
                ctx,
                node,
                "schedule",
                "a mapping such as {kind: toggle, period: 500000}",
            );
            None
        }
    };
    m.finish(ctx);
    let kind = kind?;
    let shift = ScheduledShift {
        name: name.unwrap_or_else(|| kind.name().to_string()),
        kind,
        schedule: schedule?,
    };
    if let Err(e) = shift.validate(world) {
        ctx.problem(node, e.to_string());
        return None;
    }
    Some(shift)
}

fn read_schedule(node: &Node<'_>, ctx: &mut Ctx) -> Option<Schedule> {
    let mut m = node.map(ctx)?;
    let kind = match m.take("kind") {
        Some(k) => k.choice(ctx, &Schedule::NAMES),
        None => {
            missing(ctx, node, "kind", &Schedule::NAMES.join(", "));
            None
        }
    };
    let required = |key: &'static str, min: u64, m: &mut Map<'_>, ctx: &mut Ctx| {
        if !m.has(key) {
            missing(ctx, node, key, &format!("a whole number of steps >= {min}"));
            m.take(key);
            return None;
        }
        let mut v = u64::MAX;
        m.u64_into(ctx, key, &mut v, min);
        (v != u64::MAX).then_some(v)
    };
    let schedule = match kind.as_deref() {
        Some("toggle") => {
            required("period", 1, &mut m, ctx).map(|period| Schedule::Toggle { period })
        }
        Some("gradual") => {
            required("period", 1, &mut m, ctx).map(|period| Schedule::Gradual { period })
        }
        Some("sawtooth") => {
            required("period", 1, &mut m, ctx).map(|period| Schedule::Sawtooth { period })
        }
        Some("once") => required("at", 0, &mut m, ctx).map(|at| Schedule::Once { at }),
        Some("window") => {
            let start = required("start", 0, &mut m, ctx);
            let end = required("end", 0, &mut m, ctx);
            match (start, end) {
                (Some(start), Some(end)) => {
                    let s = Schedule::Window { start, end };
                    match s.validate() {
                        Ok(()) => Some(s),
                        Err(e) => {
                            ctx.problem(node, e.to_string());
                            None
                        }
                    }
                }
                _ => None,
            }
        }
        _ => {
            m.allow(&["period", "at", "start", "end"]);
            None
        }
    };
    m.finish(ctx);
    schedule
}

pub(crate) fn read_seeds(node: &Node<'_>, ctx: &mut Ctx) -> Option<Vec<u64>> {
    let seeds: Vec<u64> = if node.is_str() {
        // "1..5": an inclusive range, as `lifelong sweep --seeds 1..5` takes.
        let text = node.str(ctx)?;
        let parsed = text.split_once("..").and_then(|(a, b)| {
            Some((a.trim().parse::<u64>().ok()?, b.trim().parse::<u64>().ok()?))
        });
        match parsed {
            Some((a, b)) if a <= b && b - a < 10_000 => (a..=b).collect(),
            _ => {
                ctx.problem(node, format!("found {text:?}: expected a list of seeds or an inclusive range such as \"1..5\""));
                return None;
            }
        }
    } else {
        let items = node.seq(ctx)?;
        let values: Vec<Option<u64>> = items.iter().map(|n| n.u64(ctx)).collect();
        values.into_iter().collect::<Option<Vec<_>>>()?
    };
    if seeds.is_empty() {
        ctx.problem(node, "found an empty list: expected at least one seed");
        return None;
    }
    let mut sorted = seeds.clone();
    sorted.sort_unstable();
    if let Some(w) = sorted.windows(2).find(|w| w[0] == w[1]) {
        ctx.problem(
            node,
            format!("seed {} appears twice: expected distinct seeds", w[0]),
        );
        return None;
    }
    Some(seeds)
}

fn read_ros(node: &Node<'_>, ctx: &mut Ctx) -> RosConfig {
    let mut ros = RosConfig::default();
    settings::read_section(node, ctx, &mut ros);
    ros
}

fn read_algorithm(node: &Node<'_>, ctx: &mut Ctx) -> Option<Algorithm> {
    if node.is_str() {
        let name = node.str(ctx)?;
        return preset_layer(&name, node, ctx).inspect(|a| algorithm::check(&a.config, node, ctx));
    }
    let mut m = node.map(ctx)?;
    let mut algorithm = if let Some(p) = m.take("preset") {
        let name = p.str(ctx)?;
        preset_layer(&name, &p, ctx)
    } else {
        match m.take("kind") {
            None => {
                missing(ctx, node, "kind", "ppo, dqn or random (or preset: NAME)");
                None
            }
            Some(k) => k.choice(ctx, &ALGORITHM_KINDS).map(|kind| Algorithm {
                label: kind.clone(),
                config: new_kind(&kind),
            }),
        }
    };
    if let Some(a) = &mut algorithm {
        if let Some(k) = m.take("kind")
            && let Some(kind) = k.choice(ctx, &ALGORITHM_KINDS)
            && kind != a.config.kind()
        {
            ctx.problem(
                &k,
                format!(
                    "found {kind:?}, but the preset is a {} config: expected {:?} or no kind",
                    a.config.kind(),
                    a.config.kind()
                ),
            );
        }
        apply_layer(a, &mut m, ctx);
    }
    m.allow(&["kind"]);
    m.finish(ctx);
    let algorithm = algorithm?;
    algorithm::check(&algorithm.config, node, ctx);
    Some(algorithm)
}

fn new_kind(kind: &str) -> AlgorithmConfig {
    match kind {
        "ppo" => AlgorithmConfig::Ppo(PpoConfig::default()),
        "dqn" => AlgorithmConfig::Dqn(DqnConfig::default()),
        _ => AlgorithmConfig::Random,
    }
}

fn apply_layer(a: &mut Algorithm, m: &mut Map<'_>, ctx: &mut Ctx) {
    if let Some(l) = m.take("label")
        && let Some(label) = l.str(ctx)
    {
        a.label = label;
    }
    algorithm::apply(&mut a.config, m, ctx);
}

/// The algorithm preset `name` (from `launch_configs/algorithms/`); problems inside it are
/// reported against the preset's file, an unknown name at `at`. Checks between fields are the
/// caller's, after any overrides.
fn preset_layer(name: &str, at: &Node<'_>, ctx: &mut Ctx) -> Option<Algorithm> {
    let Some(text) = presets::algorithm(name) else {
        let names: Vec<&str> = presets::ALGORITHMS.iter().map(|(n, _)| *n).collect();
        let hint = crate::yaml::suggestion(name, names.iter().copied());
        ctx.problem(
            at,
            format!(
                "no algorithm preset is named {name:?}{hint}: expected one of {}",
                names.join(", ")
            ),
        );
        return None;
    };
    let mut preset_ctx = Ctx::new(format!("launch_configs/algorithms/{name}.yaml"));
    let algorithm = parse_document(text, &mut preset_ctx).and_then(|doc| {
        let node = root(&doc);
        let mut m = node.map(&mut preset_ctx)?;
        let kind = match m.take("kind") {
            Some(k) => k.choice(&mut preset_ctx, &ALGORITHM_KINDS),
            None => {
                missing(&mut preset_ctx, &node, "kind", "ppo, dqn or random");
                None
            }
        };
        let mut a = kind.map(|k| Algorithm {
            label: name.to_string(),
            config: new_kind(&k),
        });
        if let Some(a) = &mut a {
            apply_layer(a, &mut m, &mut preset_ctx);
            m.allow(&["description"]);
        }
        m.finish(&mut preset_ctx);
        a
    });
    ctx.absorb(preset_ctx);
    algorithm
}

/// The range a CartPole quantity is read in: the world's plausible one
/// ([`lifelong_env::cartpole::PLAUSIBLE`]).
fn cartpole_range(key: &str) -> Range {
    match lifelong_env::cartpole::plausible(key) {
        Some((lo, hi)) => Range::Between(lo, hi),
        None => Range::Any,
    }
}
