//! What every node of a run shares: the resolved run, its directory, its ROS context, and the
//! live counters the launcher shows.

use crate::links::Link;
use crate::links::{LinkTransport, NodeName};
use lifelong_bus::link::LinkError;
use lifelong_bus::{BusError, QosProfile, RosContext, RosNode, RosPublisher};
use lifelong_config::{ExperimentConfig, LinkMedia};
use lifelong_msgs::RosMessage;
use lifelong_rundir::{CsvWriter, RunDirError, files};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicI64, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

pub use lifelong_msgs::topics;

/// One run: one experiment config with one seed.
#[derive(Debug, Clone)]
pub struct RunSpec {
    /// The resolved experiment.
    pub config: ExperimentConfig,
    /// The seed of this run.
    pub seed: u64,
    /// Environment steps to take.
    pub total_steps: u64,
    /// ROS namespace of the run's nodes, e.g. `/jbw_colour_swap/seed1`.
    pub namespace: String,
    /// Where the run's files go.
    pub run_dir: PathBuf,
    /// How long a node waits for a message before declaring its peer stuck.
    pub patience: Duration,
    /// Continue a run from its learner checkpoint at this step (`lifelong run --resume`): the
    /// steps before it are replayed from the action log, the learner loads its state.
    pub resume_step: Option<u64>,
}

impl RunSpec {
    /// The default namespace of a run: `/<experiment>/seed<seed>` (ROS names may not start a
    /// part with a digit, hence `seed1` rather than `1`).
    pub fn default_namespace(name: &str, seed: u64) -> String {
        let clean: String = name
            .chars()
            .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
            .collect();
        let clean = if clean.starts_with(|c: char| c.is_ascii_digit()) || clean.is_empty() {
            format!("run_{clean}")
        } else {
            clean
        };
        format!("/{}/seed{seed}", clean.trim_end_matches('_'))
    }

    /// Whether a rollout ending at `end_step` is followed by a learner checkpoint: the first
    /// rollout end at or after each multiple of the checkpoint interval. The env flushes its
    /// action log there too, so a checkpoint never refers to actions not yet on disk.
    pub fn is_checkpoint_boundary(&self, end_step: u64) -> bool {
        lifelong_learner::learning::checkpoint_boundary(
            end_step,
            self.rollout_steps() as u64,
            self.config.steps.checkpoint_interval,
        )
    }

    /// Steps per rollout: PPO's n_steps, DQN's train_freq (the actor hands its transitions
    /// over and waits for the weights after each gradient step), 2048 for the random policy.
    pub fn rollout_steps(&self) -> usize {
        match &self.config.algorithm.config {
            lifelong_config::AlgorithmConfig::Ppo(p) => p.n_steps as usize,
            lifelong_config::AlgorithmConfig::Dqn(d) => d.train_freq.max(1) as usize,
            lifelong_config::AlgorithmConfig::Random => 2048,
        }
    }
}

/// Why a node stopped early.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum NodeError {
    /// A link to another node failed.
    #[error(transparent)]
    Link(#[from] LinkError),
    /// A file of the run directory could not be written (or read back on resume).
    #[error(transparent)]
    RunDir(#[from] RunDirError),
    /// A run file could not be written.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The world refused a step (an invalid action from the actor).
    #[error(transparent)]
    Env(#[from] lifelong_env::EnvError),
    /// ROS entities could not be made.
    #[error(transparent)]
    Bus(#[from] BusError),
    /// Shared-memory ports could not be made.
    #[error(transparent)]
    Shm(#[from] lifelong_bus::shm::ShmError),
    /// Told to stop (Ctrl-C, or another node failed).
    #[error("stopped")]
    Stopped,
    /// A loss, gradient or reward became NaN or infinite: the run stops as failed rather than
    /// going on with it.
    #[error("diverged: {0}")]
    Diverged(String),
    /// The config asks for something this version cannot do.
    #[error("{0}")]
    Unsupported(String),
    /// Nothing came from another node for longer than the patience.
    #[error(
        "link {}: nothing arrived from the {} node for {seconds} s: it has stopped, or its host cannot be reached",
        link.name(),
        peer.as_str()
    )]
    Silent {
        /// The link waited on.
        link: Link,
        /// The node that writes it.
        peer: NodeName,
        /// How long it was waited for.
        seconds: u64,
    },
    /// A message from another node does not fit this run ([`crate::fit`]).
    #[error(
        "link {}: a message from the {} node does not fit this run: {reason}",
        link.name(),
        peer.as_str()
    )]
    Misfit {
        /// The link it came on.
        link: Link,
        /// The node that sent it (the link's writer).
        peer: NodeName,
        /// What does not fit.
        reason: String,
    },
}

impl NodeError {
    /// A misfit on `link`, blamed on the node that writes it.
    pub fn misfit(link: Link, reason: impl Into<String>) -> Self {
        NodeError::Misfit {
            link,
            peer: link.writer(),
            reason: reason.into(),
        }
    }
}

/// Counters the launcher reads to show progress, and the flag that stops every node.
#[derive(Debug, Default)]
pub struct Live {
    /// Environment steps taken.
    pub step: AtomicU64,
    /// Mean reward of the last metrics window, in thousandths.
    pub reward_milli: AtomicI64,
    /// The last detected changepoint: (step, component).
    pub last_changepoint: Mutex<Option<(u64, String)>>,
    /// Set to stop every node at its next check.
    pub stop: AtomicBool,
}

impl Live {
    /// Whether the run was told to stop.
    pub fn stopped(&self) -> bool {
        self.stop.load(Ordering::Relaxed)
    }
}

/// What a node is handed besides its links.
#[derive(Clone)]
pub struct NodeContext {
    /// The run.
    pub spec: Arc<RunSpec>,
    /// The ROS context of this process, if ROS is on.
    pub ros: Option<RosContext>,
    /// Live counters and the stop flag.
    pub live: Arc<Live>,
    /// `Some` when this process runs one node (multi-process mode): its one ROS node, made on
    /// first use and shared by the node loop and the node's DDS links. Two ros2-client nodes in
    /// one process split the participant's match events between their spinners, so each would
    /// miss some of its writers' readers, and would declare `/clock` twice.
    pub process_node: Option<Arc<Mutex<Option<SharedRosNode>>>>,
}

/// A ROS node shared by the parts of a node process.
pub type SharedRosNode = Arc<Mutex<RosNode>>;

impl NodeContext {
    /// The context of a process that runs one node.
    pub fn for_process(spec: RunSpec, ros: Option<RosContext>, live: Arc<Live>) -> Self {
        NodeContext {
            spec: Arc::new(spec),
            ros,
            live,
            process_node: Some(Arc::default()),
        }
    }

    /// The context the node threads of an in-process run share: each makes its own ROS node.
    pub fn in_process(spec: RunSpec, ros: Option<RosContext>, live: Arc<Live>) -> Self {
        NodeContext {
            spec: Arc::new(spec),
            ros,
            live,
            process_node: None,
        }
    }

    /// This node's ROS node, if ROS is on, with its spinner running (the process's one node in
    /// multi-process mode). The calling thread's log lines go to its `/rosout` from now on.
    pub fn ros_node(&self, name: NodeName) -> Result<Option<SharedRosNode>, NodeError> {
        let Some(ros) = &self.ros else {
            return Ok(None);
        };
        let make = || -> Result<SharedRosNode, NodeError> {
            let parameters = crate::live_settings::declaration(&self.spec.config, name);
            let mut node =
                ros.node_with_parameters(&self.spec.namespace, name.as_str(), parameters)?;
            // The spinner publishes the node on the ROS graph (ros_discovery_info), so
            // `ros2 node list` and rclpy's graph queries see it.
            node.spin_in_background()?;
            Ok(Arc::new(Mutex::new(node)))
        };
        let node = match &self.process_node {
            Some(cell) => {
                let mut cell = cell.lock().unwrap_or_else(|e| e.into_inner());
                match cell.as_ref() {
                    Some(node) => node.clone(),
                    None => cell.insert(make()?).clone(),
                }
            }
            None => make()?,
        };
        lifelong_bus::rosout::attach(&node.lock().unwrap_or_else(|e| e.into_inner()));
        Ok(Some(node))
    }

    /// A CSV file in the run directory (a name of [`lifelong_rundir::files`]), its header
    /// written.
    pub fn csv<S: AsRef<str>>(&self, name: &str, header: &[S]) -> Result<Csv, NodeError> {
        Ok(CsvWriter::create(&self.spec.run_dir.join(name), header)?)
    }

    /// A CSV of the run directory that a user tails while the run goes on (shifts, commands,
    /// changepoints): each row reaches the file as it is written.
    pub fn tailed_csv<S: AsRef<str>>(&self, name: &str, header: &[S]) -> Result<Csv, NodeError> {
        Ok(CsvWriter::tailed(&self.spec.run_dir.join(name), header)?)
    }
}

/// A publisher that exists only when ROS is on.
pub struct MaybePublisher<M: RosMessage>(Option<RosPublisher<M>>);

impl<M: RosMessage> MaybePublisher<M> {
    /// A publisher on `topic` of `node`, if there is a node.
    pub fn new(
        node: &Option<SharedRosNode>,
        topic: &str,
        qos: QosProfile,
    ) -> Result<Self, NodeError> {
        Ok(MaybePublisher(match node {
            Some(n) => Some(
                n.lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .publisher::<M>(topic, qos)?,
            ),
            None => None,
        }))
    }

    /// A publisher that publishes nothing.
    pub fn none() -> Self {
        MaybePublisher(None)
    }

    /// Publishes, logging (not failing) on error: a signal lost must not stop the run.
    pub fn publish(&self, message: M) {
        if let Some(p) = &self.0
            && let Err(e) = p.publish(message)
        {
            tracing::warn!("{e}");
        }
    }
}

/// A publisher whose readers a node that ends waits for.
pub trait Acknowledged {
    /// Waits (at most [`CATCH_UP`]) until the readers matched so far have acknowledged every
    /// message; whether there was a publisher to wait for.
    fn wait_for_readers(&self) -> bool;
}

impl<M: RosMessage> Acknowledged for MaybePublisher<M> {
    fn wait_for_readers(&self) -> bool {
        let Some(p) = &self.0 else {
            return false;
        };
        if !p.wait_for_acknowledgments(CATCH_UP) {
            tracing::debug!("a reader of {} did not acknowledge in time", p.topic());
        }
        true
    }
}

/// At the end of a node: waits until the readers of `publishers` (the run's recorder among
/// them) have acknowledged every message, then stays [`LINGER`] once, so none is lost with the
/// node's participant. A reader that stays behind is logged, not waited for.
pub fn let_readers_catch_up(publishers: &[&dyn Acknowledged]) {
    let mut any = false;
    for p in publishers {
        any |= p.wait_for_readers();
    }
    if any {
        std::thread::sleep(LINGER);
    }
}

/// The longest a node that ends waits for its readers to acknowledge its last messages.
pub const CATCH_UP: Duration = Duration::from_secs(2);

/// How long a node stays after its readers acknowledged: an acknowledged sample is in the
/// reader's DDS cache but may not be taken by the program yet, and a sample not taken when the
/// writer's participant went was lost (seen here: without this, the recorder missed a curiosity
/// node's last ten evaluations in about 1 run of 3; with it, in none of 8).
pub const LINGER: Duration = Duration::from_millis(300);

/// A CSV file of the run directory (see [`lifelong_rundir::CsvWriter`]).
pub type Csv = CsvWriter;

/// How a run's nodes are wired: threads of one process with in-memory links, or processes of
/// their own whose links travel as the run's transport says.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Wiring {
    /// The five nodes as threads, every link in memory.
    InProcess,
    /// Each node (or the composed env and actor) a process of its own.
    MultiProcess(LinkTransport),
}

impl Wiring {
    /// `in_process` or `multi_process`, as `config.resolved.json` and `run.json` say.
    pub fn mode(&self) -> &'static str {
        match self {
            Wiring::InProcess => "in_process",
            Wiring::MultiProcess(_) => "multi_process",
        }
    }

    /// How the links travel, as `config.resolved.json` says: `memory`, or
    /// [`LinkMedia::describe`]'s form (`shm`, `dds`, `steps=shm,actions=shm,...`).
    pub fn links(&self) -> String {
        match self {
            Wiring::InProcess => "memory".into(),
            Wiring::MultiProcess(t) => t.media.describe(),
        }
    }
}

/// How a run was launched, beside its config in `config.resolved.json`; a node process started on
/// its own (`lifelong node NAME --run-dir DIR`) reads both from there, checked once.
#[derive(Debug, Clone, PartialEq)]
pub struct Launch {
    /// How the nodes are wired.
    pub wiring: Wiring,
    /// The ROS domain, or `None` when ROS is off.
    pub ros_domain_id: Option<u16>,
}

/// Writes `config.resolved.json`: the resolved config plus a `run` section.
pub fn write_resolved(spec: &RunSpec, launch: &Launch) -> Result<(), NodeError> {
    let mut json = spec.config.to_json();
    json["run"] = serde_json::json!({
        "seed": spec.seed,
        "total_steps": spec.total_steps,
        "namespace": spec.namespace,
        "patience_s": spec.patience.as_secs(),
        "mode": launch.wiring.mode(),
        "ros_domain_id": launch.ros_domain_id,
        "shm_prefix": match &launch.wiring {
            Wiring::MultiProcess(t) => t.shm_prefix.clone(),
            Wiring::InProcess => None,
        },
        "links": launch.wiring.links(),
        "resume_step": spec.resume_step,
    });
    let path = spec.run_dir.join(files::CONFIG_RESOLVED);
    let text = serde_json::to_string_pretty(&json).expect("JSON values serialise");
    // Atomic: a resume rewrites it, and a crash then must leave the old one, not half a file.
    Ok(lifelong_rundir::write_atomic(&path, text.as_bytes())?)
}

/// Reads what [`write_resolved`] wrote. Errors name the file and the field.
pub fn read_resolved(run_dir: &Path) -> Result<(RunSpec, Launch), String> {
    let path = run_dir.join(files::CONFIG_RESOLVED);
    let text = std::fs::read_to_string(&path)
        .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let mut json: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| format!("{}: not JSON: {e}", path.display()))?;
    let run = json
        .as_object_mut()
        .and_then(|o| o.remove("run"))
        .ok_or_else(|| format!("{}: no \"run\" section", path.display()))?;
    let file = path.display().to_string();
    let config = lifelong_config::load_str(
        &json.to_string(),
        &file,
        "run",
        &lifelong_config::Overrides::default(),
    )
    .map_err(|e| e.to_string())?;
    let field = |key: &str| {
        run.get(key)
            .ok_or_else(|| format!("{file}: run.{key} is missing"))
    };
    let u64_field = |key: &str| {
        field(key)?
            .as_u64()
            .ok_or_else(|| format!("{file}: run.{key} is not a whole number"))
    };
    let spec = RunSpec {
        seed: u64_field("seed")?,
        total_steps: u64_field("total_steps")?,
        namespace: field("namespace")?
            .as_str()
            .ok_or_else(|| format!("{file}: run.namespace is not a string"))?
            .to_string(),
        patience: Duration::from_secs(u64_field("patience_s")?),
        resume_step: run.get("resume_step").and_then(|v| v.as_u64()),
        run_dir: run_dir.to_path_buf(),
        config,
    };
    let text_field = |key: &str| {
        field(key)?
            .as_str()
            .ok_or_else(|| format!("{file}: run.{key} is not a string"))
    };
    let wiring = match text_field("mode")? {
        "in_process" => Wiring::InProcess,
        "multi_process" => {
            let links = text_field("links")?;
            let media = LinkMedia::parse(links).ok_or_else(|| {
                format!(
                    "{file}: run.links is {links:?}; expected shm, dds or steps=shm,actions=shm,... naming every link"
                )
            })?;
            Wiring::MultiProcess(LinkTransport {
                shm_prefix: field("shm_prefix")?.as_str().map(String::from),
                media,
            })
        }
        other => {
            return Err(format!(
                "{file}: run.mode is {other:?}; expected in_process or multi_process"
            ));
        }
    };
    let launch = Launch {
        wiring,
        ros_domain_id: match field("ros_domain_id")? {
            serde_json::Value::Null => None,
            v => Some(
                v.as_u64()
                    .and_then(|d| u16::try_from(d).ok())
                    .ok_or_else(|| format!("{file}: run.ros_domain_id is not a domain id"))?,
            ),
        },
    };
    Ok((spec, launch))
}
