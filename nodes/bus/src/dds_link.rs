//! Links over DDS, for nodes that may run on different hosts (transport.mode dds). Each link is a
//! ROS topic `<ns>/link/<name>` of `lifelong_msgs/LinkFrame`, reliable and transient-local so the
//! first frames wait for a reader that joins late. Frames are numbered: a gap is an error.

use crate::link::{LinkError, Receiver, Sender};
use crate::ros::{RosNode, RosPublisher, RosSubscription};
use crate::wire::Wire;
use crate::{BusError, QosProfile};
use lifelong_msgs::LinkFrame;
use ros2_client::qos::Durability;
use std::marker::PhantomData;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// The QoS of a link: reliable, transient-local, keep-last 64 (a lock-step link has one or two
/// frames in flight; the depth covers a reader that joins after the first ones).
pub fn link_qos() -> QosProfile {
    crate::qos::reliable(Durability::TransientLocal, 64, Duration::from_secs(1))
}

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

/// The longest a dropped sender waits for its readers to leave.
pub const LINGER: Duration = Duration::from_secs(5);

impl<T> Drop for DdsSender<T> {
    fn drop(&mut self) {
        if self.sequence == 0 {
            return;
        }
        let started = Instant::now();
        let bound = self.patience.min(LINGER);
        while started.elapsed() < bound {
            let readers = match self.node.lock() {
                Ok(node) => self.publisher.subscription_count(&node),
                Err(_) => return,
            };
            if readers == 0 {
                return;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        tracing::warn!(
            "{}: readers still there after {} s; leaving anyway",
            self.publisher.topic(),
            self.patience.as_secs()
        );
    }
}

/// The receiving end of a DDS link.
pub struct DdsReceiver<T> {
    subscription: RosSubscription<LinkFrame>,
    expected: u64,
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
        expected: 0,
        _t: PhantomData,
    })
}

impl<T: Wire> Sender<T> for DdsSender<T> {
    fn send(&mut self, message: &T) -> Result<(), LinkError> {
        let frame = LinkFrame {
            sequence: self.sequence,
            data: message.to_bytes(),
        };
        self.publisher
            .publish(frame)
            .map_err(|e| LinkError::Transport {
                link: self.publisher.topic().to_string(),
                reason: e.to_string(),
            })?;
        self.sequence += 1;
        Ok(())
    }
}

impl<T: Wire + Send> Receiver<T> for DdsReceiver<T> {
    fn recv_timeout(&mut self, timeout: Duration) -> Result<Option<T>, LinkError> {
        let started = Instant::now();
        let link = || self.subscription.topic().to_string();
        loop {
            if let Some(frame) = self.subscription.try_take() {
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
                let m = T::from_bytes(&frame.data).map_err(|e| LinkError::Transport {
                    link: link(),
                    reason: e.to_string(),
                })?;
                return Ok(Some(m));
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
