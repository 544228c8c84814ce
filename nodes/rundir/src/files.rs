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
//! | `logs/<node>.log` | launcher | each node process's standard error |
//! | `sweep.csv`, `sweep.json` | `lifelong sweep` | in a sweep's folder, one row per run |
//! | `sweep-logs/<run>.log` | `lifelong sweep` | in a sweep's folder, each run's output |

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
/// The run's ROS traffic (a resumed run's: [`resumed_recording`]).
pub const RECORDING: &str = "ros.mcap";
/// Live parameter changes.
pub const PARAMS: &str = "params.csv";
/// Detectors against the true shifts.
pub const DETECTION: &str = "detection.csv";
/// Memory and CPU per node process.
pub const RESOURCES: &str = "resources.csv";
/// The folder of the node processes' logs.
pub const LOGS: &str = "logs";

/// `<name>.log`: a node process's log in [`LOGS`], a sweep's run's output in [`SWEEP_LOGS`].
pub fn log(name: &str) -> String {
    format!("{name}.log")
}

/// A sweep's folder of its runs' output.
pub const SWEEP_LOGS: &str = "sweep-logs";

/// A sweep's runs and their status.
pub const SWEEP_CSV: &str = "sweep.csv";
/// A sweep's settings (figure preset, scale, wall time).
pub const SWEEP_JSON: &str = "sweep.json";

/// The recording of a run resumed at `step` (which replays the steps before its checkpoint, so
/// it publishes the whole run again, beside the first recording).
pub fn resumed_recording(step: u64) -> String {
    format!("ros-resumed-at-{step}.mcap")
}

/// The learner's checkpoint at `step`, in [`CHECKPOINTS`].
pub fn checkpoint(step: u64) -> String {
    format!("learner-{step}.ckpt")
}

/// The step of a [`checkpoint`] file name; `None` for any other name.
pub fn checkpoint_step(name: &str) -> Option<u64> {
    name.strip_prefix("learner-")?
        .strip_suffix(".ckpt")?
        .parse()
        .ok()
}

/// A checkpoint being written, in [`CHECKPOINTS`]: renamed to its [`checkpoint`] name when whole.
pub const CHECKPOINT_PARTIAL: &str = "learner.ckpt.tmp";

/// A damaged checkpoint set aside for `--resume` keeps its name with this after it.
pub const DAMAGED_SUFFIX: &str = ".damaged";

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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn checkpoint_names_give_back_their_step_and_no_other_name_does() {
        assert_eq!(checkpoint(8192), "learner-8192.ckpt");
        assert_eq!(checkpoint_step(&checkpoint(8192)), Some(8192));
        let damaged = format!("{}{DAMAGED_SUFFIX}", checkpoint(8192));
        for other in [
            CHECKPOINT_PARTIAL,
            &damaged,
            "learner-.ckpt",
            "learner-x.ckpt",
        ] {
            assert_eq!(checkpoint_step(other), None, "{other}");
        }
    }
}
