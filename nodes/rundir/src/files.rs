//! The names of a run directory's files and the columns of those whose columns are fixed.
//!
//! | file | written by | what |
//! |---|---|---|
//! | `config.resolved.json` | launcher | the config with every default filled in, and how the run was launched |
//! | `run.json` | launcher | status at the end: finished, interrupted or failed, and which node failed |
//! | `run.lock` | launcher | held while the launcher runs (see [`crate::RunLock`]) |
//! | `metrics.csv` | env | reward per window of steps |
//! | `shifts.csv` | env | every shift as it took effect, tailed |
//! | `actions.u8` | env | one byte per action, replayed on resume |
//! | `commands.csv` | scheduler | every injected command and its answer, tailed |
//! | `train.csv` | learner | one row per update |
//! | `checkpoints/learner-<step>.ckpt` | learner | the learner's state at a rollout boundary |
//! | `curiosity.csv` | curiosity | the intrinsic signals per rollout |
//! | `detector_signals.csv` | curiosity | every detector evaluation |
//! | `changepoints.csv` | curiosity | the detections, tailed |
//! | `params.csv` | learner, curiosity | every live parameter change with its step, tailed |
//! | `ros.mcap` | launcher | the run's ROS traffic, as `ros2 bag record -s mcap` writes it |
//! | `detection.csv` | launcher | each detector against the true shifts |
//! | `resources.csv` | node processes | peak memory and CPU time per node |
//! | `sweep.csv`, `sweep.json` | `lifelong sweep` | in a sweep's folder, one row per run |

/// The config with every default filled in.
pub const CONFIG_RESOLVED: &str = "config.resolved.json";
/// How the run ended.
pub const RUN_JSON: &str = "run.json";
/// The launcher's lock.
pub const LOCK: &str = "run.lock";
/// Reward per window of steps.
pub const METRICS: &str = "metrics.csv";
/// Shifts as they took effect.
pub const SHIFTS: &str = "shifts.csv";
/// The action log, one byte per step.
pub const ACTIONS: &str = "actions.u8";
/// Injected commands and their answers.
pub const COMMANDS: &str = "commands.csv";
/// The learner's updates.
pub const TRAIN: &str = "train.csv";
/// The folder of the learner's checkpoints.
pub const CHECKPOINTS: &str = "checkpoints";
/// Intrinsic signals per rollout.
pub const CURIOSITY: &str = "curiosity.csv";
/// Every detector evaluation.
pub const DETECTOR_SIGNALS: &str = "detector_signals.csv";
/// Detections.
pub const CHANGEPOINTS: &str = "changepoints.csv";
/// The run's ROS traffic (a resumed run's: `ros-resumed-at-<step>.mcap`).
pub const RECORDING: &str = "ros.mcap";
/// Live parameter changes.
pub const PARAMS: &str = "params.csv";
/// Detectors against the true shifts.
pub const DETECTION: &str = "detection.csv";
/// Memory and CPU per node process.
pub const RESOURCES: &str = "resources.csv";
/// A sweep's runs and their status.
pub const SWEEP_CSV: &str = "sweep.csv";
/// A sweep's settings (figure preset, scale, wall time).
pub const SWEEP_JSON: &str = "sweep.json";

/// `metrics.csv` of a JellyBean world.
pub const METRICS_JELLYBEAN: [&str; 6] = [
    "step",
    "reward_sum",
    "reward_mean",
    "bananas",
    "onions",
    "reward_weight",
];
/// `metrics.csv` of CartPole.
pub const METRICS_CARTPOLE: [&str; 7] = [
    "step",
    "reward_sum",
    "reward_mean",
    "pole_resets",
    "cart_mass",
    "pole_half_length",
    "force_mag",
];
/// `shifts.csv`.
pub const SHIFTS_HEADER: [&str; 6] = ["step", "name", "kind", "intensity", "source", "request_id"];
/// `commands.csv`.
pub const COMMANDS_HEADER: [&str; 7] = [
    "request_id",
    "kind",
    "at_step",
    "duration_steps",
    "accepted",
    "effective_step",
    "reason",
];
/// `detector_signals.csv`.
pub const DETECTOR_SIGNALS_HEADER: [&str; 7] = [
    "step",
    "detector",
    "component",
    "value",
    "score",
    "threshold",
    "detected",
];
/// `changepoints.csv`.
pub const CHANGEPOINTS_HEADER: [&str; 6] = [
    "step",
    "detector",
    "component",
    "value",
    "score",
    "threshold",
];
/// `params.csv`: from the rollout that starts at `step`, `node` uses `new_value` for
/// `parameter` instead of `old_value`.
pub const PARAMS_HEADER: [&str; 5] = ["step", "node", "parameter", "old_value", "new_value"];
/// `resources.csv`.
pub const RESOURCES_HEADER: [&str; 3] = ["node", "peak_rss_mib", "cpu_seconds"];
