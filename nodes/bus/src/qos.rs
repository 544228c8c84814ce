//! The QoS profiles of the house (docs/design.md section 5): never the crate defaults.
//!
//! rclpy and rclcpp default to reliable, volatile, keep-last 10. A reader and a writer match only
//! when the writer offers at least what the reader requests (reliable >= best-effort,
//! transient-local >= volatile), so our writers offer the stronger side.

use ros2_client::QosProfile;
use ros2_client::qos::{Durability, History, Reliability, WhenFull};
use std::time::Duration;

/// Reliable (a full writer waits up to `wait`), with `durability` and keep-last `depth`.
pub fn reliable(durability: Durability, depth: usize, wait: Duration) -> QosProfile {
    QosProfile::publisher_default()
        .reliability(Reliability::Reliable {
            when_full: WhenFull::Wait(wait),
        })
        .durability(durability)
        .history(History::KeepLast { depth })
}

const WAIT: Duration = Duration::from_millis(100);

/// State-like topics (the shift schedule): reliable, transient-local, keep-last 1, so a node or a
/// `ros2 topic echo` that joins late still gets the current value.
pub fn state() -> QosProfile {
    reliable(Durability::TransientLocal, 1, WAIT)
}

/// How many commands, and answers, a control topic keeps. A keep-last writer evicts its oldest
/// sample even when a reader has not acknowledged it yet, so under a burst of other clients'
/// commands (live_run.sh sends 1,000 in a second) a depth of 32 lost one client's answer before
/// its slower reader had it; 1,024 answers of about 100 bytes cost 100 kB.
pub const CONTROL_DEPTH: usize = 1024;

/// Commands and their answers (ShiftCommand, CommandResult): reliable, transient-local,
/// keep-last [`CONTROL_DEPTH`], so a command sent just before discovery completes is not lost, nor
/// an answer sent while a burst of others' answers goes out.
pub fn control() -> QosProfile {
    reliable(Durability::TransientLocal, CONTROL_DEPTH, WAIT)
}

/// The scheduler's reader of ShiftCommands: reliable, **volatile**, keep-last [`CONTROL_DEPTH`].
/// A writer matches a reader when it offers at least the durability the reader asks for, so a
/// volatile reader takes commands from ROS's default publishers (`ros2 topic pub`, an rclpy
/// publisher with the default profile: volatile) as well as from transient-local ones; a
/// transient-local reader would never match the former (`ros2 topic pub` waited forever for a
/// subscription). The price: a command written before the writer has matched the reader is not
/// kept for it, so every injector here waits for the match first, as `ros2 topic pub` does.
pub fn inject() -> QosProfile {
    reliable(Durability::Volatile, CONTROL_DEPTH, WAIT)
}

/// Signals (changepoints, shift events, progress, clock): reliable, volatile, keep-last 10, as
/// rclpy's default profile, which `ros2 topic echo` requests.
pub fn signal() -> QosProfile {
    reliable(Durability::Volatile, 10, WAIT)
}

/// How many signals a writer keeps for readers that join late.
pub const SIGNAL_HISTORY: usize = 64;

/// The writers of signals (changepoints, shift events, progress): reliable, **transient-local**,
/// keep-last [`SIGNAL_HISTORY`]. Volatile readers (`ros2 topic echo`, rclpy's default) match
/// them as they match [`signal`]; a transient-local reader (the run's recorder, `ros2 topic echo
/// --qos-durability transient_local`) also gets the last [`SIGNAL_HISTORY`] signals written
/// before it matched, so a recording misses none of the first ones.
pub fn signal_writer() -> QosProfile {
    reliable(Durability::TransientLocal, SIGNAL_HISTORY, WAIT)
}

/// The recorder's readers: reliable and deep; transient-local where the writers keep a history
/// for late readers (signals, schedule, results), volatile where they may not (`/clock`,
/// `/rosout`, users' commands, which a transient-local reader would never match).
pub fn record(transient: bool) -> QosProfile {
    let durability = if transient {
        Durability::TransientLocal
    } else {
        Durability::Volatile
    };
    reliable(durability, CONTROL_DEPTH, WAIT)
}

/// Service calls (a parameter client's requests and replies): ROS's services profile
/// (`rmw_qos_profile_services_default`: reliable, volatile, keep-last 10).
pub fn services() -> QosProfile {
    reliable(Durability::Volatile, 10, WAIT)
}
