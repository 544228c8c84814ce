//! Log lines to `/rosout`, as ROS users read logs: a tracing layer that forwards the program's
//! own events (info and above) to the rosout publisher of the ROS node that the current thread
//! works for. A node thread (or a node process's main thread) calls [`attach`] once.

use crate::ros::RosNode;
use ros2_client::builtin_interfaces::Time;
use ros2_client::dds::{NodeLoggingHandle, RosoutRaw};
use ros2_client::ros2::LogLevel;
use std::cell::{Cell, RefCell};
use std::fmt::Write as _;
use tracing::field::{Field, Visit};
use tracing::{Event, Level, Subscriber};
use tracing_subscriber::layer::{Context, Layer};

thread_local! {
    // The node's logging handle and its logger name.
    static HANDLE: RefCell<Option<(NodeLoggingHandle, String)>> = const { RefCell::new(None) };
    // rosout_raw logs through tracing itself: never forward from inside a forward.
    static FORWARDING: Cell<bool> = const { Cell::new(false) };
}

/// From now on, this thread's log lines also go to `node`'s `/rosout`.
pub fn attach(node: &RosNode) {
    let inner = node.inner();
    let name = logger_name(&inner.fully_qualified_name());
    let handle = inner.logging_handle();
    HANDLE.with(|h| *h.borrow_mut() = Some((handle, name)));
}

/// ROS 2's logger name of a node: its fully qualified name with dots for slashes
/// (`/exp/seed1/env` gives `exp.seed1.env`, as rclcpp and rclpy name loggers), so that two runs'
/// lines can be told apart.
pub fn logger_name(fully_qualified_name: &str) -> String {
    fully_qualified_name
        .split('/')
        .filter(|part| !part.is_empty())
        .collect::<Vec<_>>()
        .join(".")
}

/// The layer; add it to the program's tracing subscriber.
#[derive(Debug, Default)]
pub struct RosoutLayer;

struct Message(String);

impl Visit for Message {
    fn record_debug(&mut self, field: &Field, value: &dyn std::fmt::Debug) {
        if field.name() == "message" {
            let _ = write!(self.0, "{value:?}");
        } else {
            let _ = write!(self.0, " {}={value:?}", field.name());
        }
    }
}

impl<S: Subscriber> Layer<S> for RosoutLayer {
    fn on_event(&self, event: &Event<'_>, _ctx: Context<'_, S>) {
        let meta = event.metadata();
        let level = match *meta.level() {
            Level::ERROR => LogLevel::Error,
            Level::WARN => LogLevel::Warn,
            Level::INFO => LogLevel::Info,
            _ => return,
        };
        // Only the program's own lines: the DDS stack's would feed back into itself.
        if !meta.target().starts_with("lifelong") || FORWARDING.with(Cell::get) {
            return;
        }
        HANDLE.with(|h| {
            if let Some((handle, name)) = h.borrow().as_ref() {
                let mut text = Message(String::new());
                event.record(&mut text);
                FORWARDING.with(|f| f.set(true));
                handle.rosout_raw(
                    Time::now(),
                    level,
                    name,
                    &text.0,
                    meta.file().unwrap_or(""),
                    meta.module_path().unwrap_or(""),
                    meta.line().unwrap_or(0),
                );
                FORWARDING.with(|f| f.set(false));
            }
        });
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn logger_names_are_fully_qualified_with_dots() {
        assert_eq!(
            super::logger_name("/interop/seed1/env"),
            "interop.seed1.env"
        );
        assert_eq!(super::logger_name("/learner"), "learner");
    }
}
