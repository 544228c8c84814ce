//! Links between nodes: one typed sender, one or more receivers. The node loops see only these
//! traits, so the same loop runs over in-memory channels (in-process mode, here) or shared
//! memory between processes.

use std::sync::mpsc;
use std::time::Duration;

/// A link failed: the other side is gone, or a message did not fit or decode.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum LinkError {
    /// The other end was closed (its node finished or died).
    #[error("link {0}: the other side is gone")]
    Disconnected(String),
    /// Nothing arrived in time.
    #[error("link {link}: nothing arrived for {seconds} s")]
    Timeout {
        /// The link.
        link: String,
        /// How long we waited.
        seconds: u64,
    },
    /// The transport refused or mangled a message.
    #[error("link {link}: {reason}")]
    Transport {
        /// The link.
        link: String,
        /// Why.
        reason: String,
    },
}

/// The sending end of a link.
pub trait Sender<T>: Send {
    /// Sends one message.
    fn send(&mut self, message: &T) -> Result<(), LinkError>;
}

/// The receiving end of a link.
pub trait Receiver<T>: Send {
    /// Waits up to `timeout` for the next message; `Ok(None)` when none came.
    fn recv_timeout(&mut self, timeout: Duration) -> Result<Option<T>, LinkError>;

    /// The next message if one is waiting.
    fn try_recv(&mut self) -> Result<Option<T>, LinkError> {
        self.recv_timeout(Duration::ZERO)
    }

    /// Waits for the next message, giving up after `patience` without one.
    fn recv(&mut self, patience: Duration, name: &str) -> Result<T, LinkError> {
        match self.recv_timeout(patience)? {
            Some(m) => Ok(m),
            None => Err(LinkError::Timeout {
                link: name.to_string(),
                seconds: patience.as_secs(),
            }),
        }
    }
}

/// An in-memory link: `Sender` clones the message into a channel.
pub struct MemSender<T> {
    name: String,
    tx: Vec<mpsc::Sender<T>>,
}

/// The receiving end of an in-memory link.
pub struct MemReceiver<T> {
    name: String,
    rx: mpsc::Receiver<T>,
}

/// An in-memory link named `name` from one sender to `readers` receivers, each of which gets
/// every message (as one shared-memory writer serves several readers).
pub fn mem_link<T: Clone + Send + 'static>(
    name: &str,
    readers: usize,
) -> (MemSender<T>, Vec<MemReceiver<T>>) {
    let (tx, rx): (Vec<_>, Vec<_>) = (0..readers).map(|_| mpsc::channel()).unzip();
    let receivers = rx
        .into_iter()
        .map(|rx| MemReceiver {
            name: name.to_string(),
            rx,
        })
        .collect();
    (
        MemSender {
            name: name.to_string(),
            tx,
        },
        receivers,
    )
}

impl<T: Clone + Send> Sender<T> for MemSender<T> {
    fn send(&mut self, message: &T) -> Result<(), LinkError> {
        for tx in &self.tx {
            tx.send(message.clone())
                .map_err(|_| LinkError::Disconnected(self.name.clone()))?;
        }
        Ok(())
    }
}

impl<T: Send> Receiver<T> for MemReceiver<T> {
    fn recv_timeout(&mut self, timeout: Duration) -> Result<Option<T>, LinkError> {
        // Lock-step peers answer within microseconds: poll briefly before parking the thread,
        // which costs tens of microseconds to wake.
        let spin_until = std::time::Instant::now() + timeout.min(Duration::from_micros(200));
        while std::time::Instant::now() < spin_until {
            match self.rx.try_recv() {
                Ok(m) => return Ok(Some(m)),
                Err(mpsc::TryRecvError::Empty) => std::thread::yield_now(),
                Err(mpsc::TryRecvError::Disconnected) => {
                    return Err(LinkError::Disconnected(self.name.clone()));
                }
            }
        }
        let got = if timeout.is_zero() {
            match self.rx.try_recv() {
                Ok(m) => Ok(m),
                Err(mpsc::TryRecvError::Empty) => return Ok(None),
                Err(mpsc::TryRecvError::Disconnected) => Err(()),
            }
        } else {
            match self.rx.recv_timeout(timeout) {
                Ok(m) => Ok(m),
                Err(mpsc::RecvTimeoutError::Timeout) => return Ok(None),
                Err(mpsc::RecvTimeoutError::Disconnected) => Err(()),
            }
        };
        got.map(Some)
            .map_err(|()| LinkError::Disconnected(self.name.clone()))
    }
}
