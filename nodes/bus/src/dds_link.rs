//! Links over DDS, for nodes that may run on different hosts (transport.mode dds). Each link is a
//! ROS topic `<ns>/link/<name>` of `lifelong_msgs/LinkFrame`, reliable and transient-local so the
//! first frames wait for a reader that joins late. Frames are numbered: a gap is an error.
//!
//! A link has one writer. The receiver takes the writer of the first frame that can begin a
//! link (frame 0, part 0) as the link's, and skips, with a warning, every frame of another
//! writer on the topic (a stranger's, a script's mistake): those cannot end the run. A stranger
//! whose plausible frame 0 comes before the node's own is taken for the writer; the run then
//! fails on the node's frames (never silently): plain DDS cannot tell them apart any better.
//!
//! A message is cut into frames of at most [`FRAME_PAYLOAD`] bytes, each `[part u32][parts u32]`
//! then its bytes, so no frame needs DDS fragmentation (a JellyBean rollout is 3 MB): lost whole
//! samples are re-sent by the ordinary reliable protocol. A run's last message depends on its
//! writer lingering (see [`DdsSender`]); if it is lost anyway, the reader fails after its
//! patience, never silently.

use crate::link::{LinkError, Receiver, Sender};
use crate::ros::{RosNode, RosPublisher, RosSubscription, WriterId};
use crate::wire::Wire;
use crate::{BusError, QosProfile};
use lifelong_msgs::LinkFrame;
use ros2_client::qos::Durability;
use std::marker::PhantomData;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// The QoS of a link: reliable, transient-local, keep-last 1024 (a lock-step link has one or two
/// messages in flight, a rollout of 2048 JellyBean steps is 50 frames; the depth also covers a
/// reader that joins after the first ones).
pub fn link_qos() -> QosProfile {
    crate::qos::reliable(Durability::TransientLocal, 1024, Duration::from_secs(1))
}

/// Bytes of a message per frame: one UDP datagram with the RTPS headers.
pub const FRAME_PAYLOAD: usize = 60_000;

/// The sending end of a DDS link. Dropped, it lingers until its readers have left, at most
/// [`LINGER`]: reliable DDS delivers a frame only while its writer lives, so a writer that quits
/// at once would lose the last frames to a slow reader. The node must have its spinner running
/// (matches are learned through it), and receivers must be dropped before senders, or two nodes
/// that read each other would wait for each other. RustDDS does not always report a reader that
/// left with its process, hence the bound: a reader more than [`LINGER`] behind at the end of a
/// run can still miss the last frames (it then fails with a timeout, never silently).
pub struct DdsSender<T> {
    publisher: RosPublisher<LinkFrame>,
    node: Arc<Mutex<RosNode>>,
    sequence: u64,
    patience: Duration,
    _t: PhantomData<fn(T)>,
}

/// The longest a dropped sender waits for its readers to leave (and how long it stays when it
/// cannot tell whether they are there).
pub const LINGER: Duration = Duration::from_secs(5);

impl<T> Drop for DdsSender<T> {
    fn drop(&mut self) {
        if self.sequence == 0 {
            return;
        }
        let started = Instant::now();
        let bound = self.patience.min(LINGER);
        // ros2-client answers 0 both when the readers have left and when its spinner has not
        // (yet) recorded this writer's matches ("Publisher ... not known to node"): leaving on
        // the first 0 lost a run's last message under load. So a writer leaves early only after
        // it has seen its readers and then seen them go; otherwise it stays the whole bound.
        let mut seen_readers = false;
        while started.elapsed() < bound {
            let readers = match self.node.lock() {
                Ok(node) => self.publisher.subscription_count(&node),
                Err(_) => return,
            };
            if readers > 0 {
                seen_readers = true;
            } else if seen_readers {
                return;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        if !seen_readers {
            return;
        }
        tracing::warn!(
            "{}: readers still there after {} s; leaving anyway",
            self.publisher.topic(),
            bound.as_secs()
        );
    }
}

/// The receiving end of a DDS link.
pub struct DdsReceiver<T> {
    subscription: RosSubscription<LinkFrame>,
    /// The link's writer, once its first frame came.
    writer: Option<WriterId>,
    /// Frames of other writers skipped so far.
    skipped: u64,
    expected: u64,
    partial: Vec<u8>,
    next_part: u32,
    _t: PhantomData<fn() -> T>,
}

/// The sending end of link `name` on `node` (whose spinner runs).
pub fn sender<T: Wire>(
    node: &Arc<Mutex<RosNode>>,
    name: &str,
    patience: Duration,
) -> Result<DdsSender<T>, BusError> {
    let publisher = node
        .lock()
        .expect("not poisoned")
        .publisher(&format!("link/{name}"), link_qos())?;
    Ok(DdsSender {
        publisher,
        node: node.clone(),
        sequence: 0,
        patience,
        _t: PhantomData,
    })
}

/// The receiving end of link `name` on `node`.
pub fn receiver<T: Wire>(
    node: &Arc<Mutex<RosNode>>,
    name: &str,
) -> Result<DdsReceiver<T>, BusError> {
    let subscription = node
        .lock()
        .expect("not poisoned")
        .subscription(&format!("link/{name}"), link_qos())?;
    Ok(DdsReceiver {
        subscription,
        writer: None,
        skipped: 0,
        expected: 0,
        partial: Vec::new(),
        next_part: 0,
        _t: PhantomData,
    })
}

impl<T: Wire> Sender<T> for DdsSender<T> {
    fn send(&mut self, message: &T) -> Result<(), LinkError> {
        let bytes = message.to_bytes();
        let parts = bytes.len().div_ceil(FRAME_PAYLOAD).max(1);
        for part in 0..parts {
            let chunk = &bytes[(part * FRAME_PAYLOAD).min(bytes.len())
                ..((part + 1) * FRAME_PAYLOAD).min(bytes.len())];
            let mut data = Vec::with_capacity(8 + chunk.len());
            data.extend_from_slice(&(part as u32).to_le_bytes());
            data.extend_from_slice(&(parts as u32).to_le_bytes());
            data.extend_from_slice(chunk);
            self.publisher
                .publish(LinkFrame {
                    sequence: self.sequence,
                    data,
                })
                .map_err(|e| LinkError::Transport {
                    link: self.publisher.topic().to_string(),
                    reason: e.to_string(),
                })?;
            self.sequence += 1;
        }
        Ok(())
    }
}

impl<T> DdsReceiver<T> {
    /// Frames of writers other than the link's own that were skipped.
    pub fn skipped(&self) -> u64 {
        self.skipped
    }

    fn skip(skipped: &mut u64, topic: &str, frame: &LinkFrame) {
        *skipped += 1;
        // The first, then every 1000th: a flood must not flood the log too.
        if *skipped % 1000 == 1 {
            tracing::warn!(
                "{topic}: skipped frame {} ({} bytes) of another writer than the link's, or before its first ({skipped} skipped so far)",
                frame.sequence,
                frame.data.len(),
            );
        }
    }
}

impl<T: Wire + Send> Receiver<T> for DdsReceiver<T> {
    fn recv_timeout(&mut self, timeout: Duration) -> Result<Option<T>, LinkError> {
        let started = Instant::now();
        let link = || self.subscription.topic().to_string();
        loop {
            if let Some((frame, from)) = self.subscription.try_take_from() {
                let starts_a_link =
                    frame.sequence == 0 && frame.data.get(0..4) == Some(&0u32.to_le_bytes()[..]);
                let ours = self.writer.map_or(starts_a_link, |w| w == from);
                if !ours {
                    Self::skip(&mut self.skipped, self.subscription.topic(), &frame);
                    continue;
                }
                self.writer = Some(from);
                if frame.sequence != self.expected {
                    return Err(LinkError::Transport {
                        link: link(),
                        reason: format!(
                            "frame {} arrived, frame {} was expected",
                            frame.sequence, self.expected
                        ),
                    });
                }
                self.expected += 1;
                let header = |i: usize| {
                    frame
                        .data
                        .get(i..i + 4)
                        .map(|b| u32::from_le_bytes(b.try_into().expect("4 bytes")))
                };
                let (Some(part), Some(parts)) = (header(0), header(4)) else {
                    return Err(LinkError::Transport {
                        link: link(),
                        reason: format!(
                            "frame {} of {} bytes has no header",
                            frame.sequence,
                            frame.data.len()
                        ),
                    });
                };
                if parts == 0 || part >= parts || part != self.next_part {
                    return Err(LinkError::Transport {
                        link: link(),
                        reason: format!(
                            "frame part {part} of {parts} where part {} was expected",
                            self.next_part
                        ),
                    });
                }
                self.partial.extend_from_slice(&frame.data[8..]);
                if part + 1 < parts {
                    self.next_part = part + 1;
                    continue;
                }
                self.next_part = 0;
                let m = T::from_bytes(&self.partial).map_err(|e| LinkError::Transport {
                    link: link(),
                    reason: e.to_string(),
                });
                self.partial.clear();
                return m.map(Some);
            }
            if started.elapsed() >= timeout {
                return Ok(None);
            }
            if started.elapsed() < Duration::from_millis(2) {
                std::thread::yield_now();
            } else {
                std::thread::sleep(Duration::from_micros(200));
            }
        }
    }
}
