//! Fault points: the places where the fault suite makes a node die as `kill -9` would, at an
//! instant that a signal sent from outside cannot hit on purpose (the microseconds between two
//! writes). `LIFELONG_FAULT=<point>` in a node's environment arms one point; unset, as always
//! outside the fault suite, a point costs one read of a value set at the first call.

use std::sync::OnceLock;

/// The scheduler has the environment's acceptance of an injected shift, and has neither written
/// its `commands.csv` row nor answered: the window in which a crash leaves no trace of an
/// accepted command in the scheduler's own files.
pub const SCHEDULER_ACCEPTED_UNLOGGED: &str = "scheduler_accepted_unlogged";

/// The variable that arms a fault point.
pub const VARIABLE: &str = "LIFELONG_FAULT";

/// Dies by SIGKILL, as `kill -9` from outside would end the process, if `point` is the armed one:
/// no destructor runs and no buffer is flushed.
pub fn point(point: &str) {
    static ARMED: OnceLock<Option<String>> = OnceLock::new();
    let armed = ARMED.get_or_init(|| std::env::var(VARIABLE).ok());
    if armed.as_deref() == Some(point) {
        tracing::warn!("{VARIABLE}={point}: dying here by SIGKILL");
        // SAFETY: raise(3) with a signal that cannot be caught; the process ends here.
        unsafe {
            libc::raise(libc::SIGKILL);
        }
    }
}
