//! The run's ROS traffic recorded as MCAP in ROS 2's layout (profile `ros2`, `cdr` messages,
//! `ros2msg` schemas), as `ros2 bag record -s mcap` writes it: the `mcap` Python package with
//! `mcap-ros2-support`, Foxglove and `ros2 bag info` read it.
//!
//! The recorder is a ROS node of its own (`<ns>/recorder`) on a participant of its own, in the
//! launcher's process, started before the run's nodes. It subscribes to what a user would record:
//! changepoints, shift events, the schedule, the answers to commands, progress, `/clock`, and
//! the run's lines on `/rosout`. Not `shift/inject` itself: with a second reader there, 76 of a
//! burst of 1,000 Cyclone DDS commands never reached the scheduler (live_run.sh's flood); each
//! command is in its answer on `shift/result` and in `commands.csv`. The signal writers keep their last messages for late readers
//! (`lifelong_bus::qos::signal_writer`), and each node waits for its readers' acknowledgments
//! before it ends, so the recording holds every message from the first to the last.

use lifelong_bus::{RosContext, RosNode, RosSubscription, qos};
use lifelong_msgs::{self as msgs, RosMessage, RosType};
use mcap::records::MessageHeader;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::net::Ipv4Addr;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Why a recording failed.
#[derive(Debug, thiserror::Error)]
#[error("recording {path}: {reason}")]
pub struct RecordError {
    /// The MCAP file.
    pub path: PathBuf,
    /// Why.
    pub reason: String,
}

/// The name of a run's recording: `ros.mcap`, or for a resumed run (which replays the steps
/// before its checkpoint, so it publishes the whole run again) `ros-resumed-at-<step>.mcap`.
pub fn file_name(resume_step: Option<u64>) -> String {
    match resume_step {
        None => lifelong_rundir::files::RECORDING.to_string(),
        Some(step) => lifelong_rundir::files::resumed_recording(step),
    }
}

/// What a finished recording holds.
#[derive(Debug, Clone, PartialEq)]
pub struct Recorded {
    /// The file.
    pub path: PathBuf,
    /// Messages per topic, by topic name.
    pub messages: BTreeMap<String, u64>,
}

impl Recorded {
    /// All messages.
    pub fn total(&self) -> u64 {
        self.messages.values().sum()
    }
}

/// A recording under way.
pub struct Recorder {
    stop: Arc<AtomicBool>,
    thread: JoinHandle<Result<Recorded, RecordError>>,
}

type Out = mcap::Writer<BufWriter<File>>;

/// One recorded topic: its subscription and MCAP channel.
trait Tap: Send {
    /// Writes what has arrived; how many messages.
    fn drain(&mut self, out: &mut Out, sequence: &mut u32) -> Result<u64, String>;
    /// The topic, resolved.
    fn topic(&self) -> &str;
    /// Messages written so far.
    fn count(&self) -> u64;
}

struct Typed<M: RosMessage + Send + 'static> {
    subscription: RosSubscription<M>,
    channel: u16,
    keep: Box<dyn Fn(&M) -> bool + Send>,
    count: u64,
}

impl<M: RosMessage + Send + 'static> Tap for Typed<M> {
    fn drain(&mut self, out: &mut Out, sequence: &mut u32) -> Result<u64, String> {
        let mut n = 0;
        while let Some((message, stamp)) = self.subscription.try_take_stamped() {
            if !(self.keep)(&message) {
                continue;
            }
            let now = unix_nanos();
            let data = msgs::to_cdr(&message).map_err(|e| e.to_string())?;
            *sequence = sequence.wrapping_add(1);
            let header = MessageHeader {
                channel_id: self.channel,
                sequence: *sequence,
                log_time: now,
                publish_time: stamp.and_then(|t| u64::try_from(t).ok()).unwrap_or(now),
            };
            out.write_to_known_channel(&header, &data)
                .map_err(|e| e.to_string())?;
            n += 1;
        }
        self.count += n;
        Ok(n)
    }

    fn topic(&self) -> &str {
        self.subscription.topic()
    }

    fn count(&self) -> u64 {
        self.count
    }
}

/// Writes what arrives until told to stop, then until nothing more has come for [`SETTLE`].
fn record(out: &mut Out, taps: &mut [Box<dyn Tap>], stop: &AtomicBool) -> Result<(), String> {
    let mut sequence = 0;
    let mut quiet_since: Option<Instant> = None;
    loop {
        let mut n = 0;
        for tap in taps.iter_mut() {
            n += tap.drain(out, &mut sequence)?;
        }
        if stop.load(Ordering::Relaxed) {
            if n > 0 {
                quiet_since = None;
            }
            if quiet_since.get_or_insert_with(Instant::now).elapsed() >= SETTLE {
                return Ok(());
            }
        }
        if n == 0 {
            std::thread::sleep(Duration::from_millis(2));
        }
    }
}

/// How long the recorder goes on reading after the run's end with nothing new arriving: the
/// nodes have had their last messages acknowledged by then, so this only covers the reader's
/// own queue.
const SETTLE: Duration = Duration::from_millis(500);

fn unix_nanos() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0)
}

/// The recorder's node and file while it sets up its channels.
struct Channels<'a> {
    node: &'a mut RosNode,
    out: &'a mut Out,
    taps: Vec<Box<dyn Tap>>,
}

impl Channels<'_> {
    /// Records `topic` (relative names under the run's namespace) of type `M`, keeping the
    /// messages `keep` takes.
    fn add<M: RosMessage + RosType + Send + 'static>(
        &mut self,
        topic: &str,
        transient: bool,
        keep: impl Fn(&M) -> bool + Send + 'static,
    ) -> Result<(), String> {
        let subscription = self
            .node
            .subscription::<M>(topic, qos::record(transient))
            .map_err(|e| e.to_string())?;
        let schema = self
            .out
            .add_schema(
                &M::type_name(),
                "ros2msg",
                msgs::ros2msg_schema::<M>().as_bytes(),
            )
            .map_err(|e| e.to_string())?;
        let channel = self
            .out
            .add_channel(schema, subscription.topic(), "cdr", &BTreeMap::new())
            .map_err(|e| e.to_string())?;
        self.taps.push(Box::new(Typed {
            subscription,
            channel,
            keep: Box::new(keep),
            count: 0,
        }));
        Ok(())
    }
}

impl Recorder {
    /// Starts recording the run in `namespace` on `domain_id` into `path`, on a participant of
    /// its own that uses only `networks`.
    pub fn start(
        path: &Path,
        namespace: &str,
        domain_id: u16,
        networks: &[Ipv4Addr],
    ) -> Result<Self, RecordError> {
        let fail = |reason: String| RecordError {
            path: path.to_path_buf(),
            reason,
        };
        let ros = RosContext::new(domain_id, networks).map_err(|e| fail(e.to_string()))?;
        let mut node = ros
            .node(namespace, "recorder")
            .map_err(|e| fail(e.to_string()))?;
        node.spin_in_background().map_err(|e| fail(e.to_string()))?;
        let file = File::create(path).map_err(|e| fail(e.to_string()))?;
        let options = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("lifelong ", env!("CARGO_PKG_VERSION")))
            .compression(None);
        let mut out = options
            .create(BufWriter::new(file))
            .map_err(|e| fail(e.to_string()))?;
        let mut channels = Channels {
            node: &mut node,
            out: &mut out,
            taps: Vec::new(),
        };
        use crate::run::topics as t;
        let run_logger = format!("{}.", lifelong_bus::rosout::logger_name(namespace));
        let add = |c: &mut Channels<'_>| -> Result<(), String> {
            c.add::<msgs::Changepoint>(t::CHANGEPOINT, true, |_| true)?;
            c.add::<msgs::ShiftEvent>(t::SHIFT_EVENTS, true, |_| true)?;
            c.add::<msgs::ShiftSchedule>(t::SHIFT_SCHEDULE, true, |_| true)?;
            c.add::<msgs::CommandResult>(t::SHIFT_RESULT, true, |_| true)?;
            c.add::<msgs::Progress>(t::PROGRESS, true, |_| true)?;
            c.add::<msgs::Clock>(t::CLOCK, false, |_| true)?;
            // Another run's lines on the same domain are not this run's.
            c.add::<msgs::Log>("/rosout", false, move |l: &msgs::Log| {
                l.name.starts_with(&run_logger)
            })?;
            Ok(())
        };
        add(&mut channels).map_err(fail)?;
        let mut taps = channels.taps;
        let stop = Arc::new(AtomicBool::new(false));
        let path = path.to_path_buf();
        let thread = {
            let stop = stop.clone();
            std::thread::Builder::new()
                .name("recorder".into())
                .spawn(move || {
                    // The node lives as long as its subscriptions are read.
                    let _node = node;
                    let _ros = ros;
                    record(&mut out, &mut taps, &stop).map_err(|reason| RecordError {
                        path: path.clone(),
                        reason,
                    })?;
                    out.finish().map_err(|e| RecordError {
                        path: path.clone(),
                        reason: e.to_string(),
                    })?;
                    Ok(Recorded {
                        path,
                        messages: taps
                            .iter()
                            .map(|t| (t.topic().to_string(), t.count()))
                            .collect(),
                    })
                })
                .map_err(|e| fail(e.to_string()))?
        };
        Ok(Recorder { stop, thread })
    }

    /// Ends the recording once nothing more arrives (the run's nodes have ended and their
    /// readers caught up), writes the file's summary and says what it holds.
    pub fn finish(self) -> Result<Recorded, RecordError> {
        self.stop.store(true, Ordering::Relaxed);
        self.thread.join().unwrap_or_else(|_| {
            Err(RecordError {
                path: PathBuf::new(),
                reason: "the recorder thread panicked".into(),
            })
        })
    }
}
