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
    static HANDLE: RefCell<Option<NodeLoggingHandle>> = const { RefCell::new(None) };
    // rosout_raw logs through tracing itself: never forward from inside a forward.
    static FORWARDING: Cell<bool> = const { Cell::new(false) };
}

/// From now on, this thread's log lines also go to `node`'s `/rosout`.
pub fn attach(node: &RosNode) {
    let handle = node.inner().logging_handle();
    HANDLE.with(|h| *h.borrow_mut() = Some(handle));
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
            if let Some(handle) = h.borrow().as_ref() {
                let mut text = Message(String::new());
                event.record(&mut text);
                FORWARDING.with(|f| f.set(true));
                handle.rosout_raw(
                    Time::now(),
                    level,
                    handle.base_name(),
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
