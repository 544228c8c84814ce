//! Links over iceoryx2 shared memory, between the processes of one run on one host. The sender
//! loans a sample in shared memory, encodes the message straight into it and publishes it; the
//! reader decodes from the same memory. Every run has its own iceoryx2 prefix, so parallel runs
//! never see each other, and a run's leftovers after a crash are removed by [`remove_stale`].

use crate::link::{LinkError, Receiver, Sender};
use crate::wire::{Encoder, Wire};
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use iceoryx2::service::ipc_threadsafe;
use iceoryx2::service::port_factory::PortFactory as _;
use iceoryx2::service::port_factory::event::PortFactory as EventFactory;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;
use std::marker::PhantomData;
use std::time::{Duration, Instant};

type Service = ipc_threadsafe::Service;

/// Why a shared-memory operation failed.
#[derive(Debug, thiserror::Error)]
pub enum ShmError {
    /// iceoryx2 refused a name (a prefix, node or service name too long or with bad bytes).
    #[error("shared memory: {what} {name:?} is not a name iceoryx2 takes: {reason}")]
    Name {
        /// What the name is for: "prefix", "node name", "service name".
        what: &'static str,
        /// The name.
        name: String,
        /// iceoryx2's error.
        reason: String,
    },
    /// iceoryx2 could not make or open a node, service or port.
    #[error("shared memory: {what}: {reason}")]
    Iceoryx {
        /// What was being made, with its name: "publisher on rollouts".
        what: String,
        /// iceoryx2's error (its types differ per operation; their Debug text names the case).
        reason: String,
    },
    /// A run's shared memory cannot be removed while its nodes live.
    #[error("shared memory: {left} iceoryx2 node(s) under {prefix} are still alive")]
    NodesAlive {
        /// The run's prefix.
        prefix: String,
        /// How many nodes are registered under it.
        left: usize,
    },
    /// A file of a run could not be removed.
    #[error("shared memory: cannot remove {}: {source}", path.display())]
    Remove {
        /// The file.
        path: std::path::PathBuf,
        /// Why.
        source: std::io::Error,
    },
}

fn refused(what: impl Into<String>, e: impl std::fmt::Debug) -> ShmError {
    ShmError::Iceoryx {
        what: what.into(),
        reason: format!("{e:?}"),
    }
}

fn bad_name(what: &'static str, name: &str, e: impl std::fmt::Debug) -> ShmError {
    ShmError::Name {
        what,
        name: name.to_string(),
        reason: format!("{e:?}"),
    }
}

/// The iceoryx2 config of a run: its own prefix for every file in /dev/shm and /tmp/iceoryx2.
pub fn config(prefix: &str) -> Result<Config, ShmError> {
    let mut config = Config::default();
    config.global.prefix =
        FileName::new(prefix.as_bytes()).map_err(|e| bad_name("prefix", prefix, e))?;
    Ok(config)
}

/// Where iceoryx2 keeps files named after a run's prefix.
const FILE_ROOTS: [&str; 3] = ["/dev/shm", "/tmp/iceoryx2/services", "/tmp/iceoryx2/nodes"];

/// The iceoryx2 prefix of a run launched by process `launcher`: `lifelong_p<pid>_<nonce>_`.
/// The launcher's pid in the name tells a run whose launcher is gone (killed with SIGKILL, or
/// ended with its login session) from one that is starting and has no nodes yet.
pub fn run_prefix(launcher: u32, nonce: u32) -> String {
    format!("lifelong_p{launcher}_{nonce:08x}_")
}

/// The launcher pid and run prefix a file name starts with, if it is one of [`run_prefix`]'s.
fn parse_run_prefix(name: &str) -> Option<(u32, String)> {
    let (pid, rest) = name.strip_prefix("lifelong_p")?.split_once('_')?;
    if pid.is_empty() || !pid.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    let nonce = rest.get(..8)?;
    if !nonce.bytes().all(|b| b.is_ascii_hexdigit()) || !rest[8..].starts_with('_') {
        return None;
    }
    Some((pid.parse().ok()?, format!("lifelong_p{pid}_{nonce}_")))
}

/// Removes the shared memory of every run whose launcher process is gone and whose iceoryx2
/// nodes are all dead; a run with a live launcher or a live node is left alone. Returns each
/// prefix it tried, with the files removed or why not.
pub fn remove_abandoned_runs() -> Vec<(String, Result<usize, ShmError>)> {
    let mut prefixes = std::collections::BTreeSet::new();
    for root in FILE_ROOTS {
        let Ok(entries) = std::fs::read_dir(root) else {
            continue;
        };
        for entry in entries.flatten() {
            if let Some((pid, prefix)) = parse_run_prefix(&entry.file_name().to_string_lossy())
                && !std::path::Path::new(&format!("/proc/{pid}")).exists()
            {
                prefixes.insert(prefix);
            }
        }
    }
    prefixes
        .into_iter()
        .map(|p| {
            let removed = remove_run(&p);
            (p, removed)
        })
        .collect()
}

/// Removes the shared-memory resources of dead iceoryx2 nodes under `prefix` (a node killed
/// before it could clean up). Returns how many dead nodes were cleaned.
pub fn remove_stale(prefix: &str) -> Result<usize, ShmError> {
    let config = config(prefix)?;
    let mut removed = 0;
    Node::<Service>::list(&config, |state| {
        if let NodeState::Dead(view) = state
            && view.try_remove_stale_resources().is_ok()
        {
            removed += 1;
        }
        CallbackProgression::Continue
    })
    .map_err(|e| refused("listing nodes", e))?;
    Ok(removed)
}

/// Removes everything of a finished run: dead nodes' resources, then, once no node is left under
/// `prefix`, the files that outlive their nodes (iceoryx2's global management segment in
/// /dev/shm, empty service and node entries under /tmp/iceoryx2). The prefix is unique to the
/// run, so nothing of another run is touched. Returns the number of files removed.
pub fn remove_run(prefix: &str) -> Result<usize, ShmError> {
    remove_stale(prefix)?;
    let left = nodes_left(prefix)?;
    if left > 0 {
        return Err(ShmError::NodesAlive {
            prefix: prefix.to_string(),
            left,
        });
    }
    let mut removed = 0;
    for root in FILE_ROOTS {
        let Ok(entries) = std::fs::read_dir(root) else {
            continue;
        };
        for entry in entries.flatten() {
            if !entry.file_name().to_string_lossy().starts_with(prefix) {
                continue;
            }
            let path = entry.path();
            let gone = if path.is_dir() {
                std::fs::remove_dir_all(&path)
            } else {
                std::fs::remove_file(&path)
            };
            match gone {
                Ok(()) => removed += 1,
                // Another launcher's sweep removed it first.
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                Err(source) => return Err(ShmError::Remove { path, source }),
            }
        }
    }
    Ok(removed)
}

/// Whether any iceoryx2 node under `prefix` is still registered (alive or dead).
pub fn nodes_left(prefix: &str) -> Result<usize, ShmError> {
    let config = config(prefix)?;
    let mut n = 0;
    Node::<Service>::list(&config, |_| {
        n += 1;
        CallbackProgression::Continue
    })
    .map_err(|e| refused("listing nodes", e))?;
    Ok(n)
}

/// One process's iceoryx2 node.
pub struct ShmNode {
    node: Node<Service>,
    prefix: String,
}

impl ShmNode {
    /// A node named `name` under the run's `prefix`. Signal handling stays with the program.
    pub fn new(prefix: &str, name: &str) -> Result<Self, ShmError> {
        let config = config(prefix)?;
        let node = NodeBuilder::new()
            .name(&NodeName::new(name).map_err(|e| bad_name("node name", name, e))?)
            .config(&config)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Service>()
            .map_err(|e| refused(format!("node {name}"), e))?;
        Ok(ShmNode {
            node,
            prefix: prefix.to_string(),
        })
    }

    fn service(&self, name: &str) -> Result<PortFactory<Service, [u8], ()>, ShmError> {
        // Every port of a link opens the service with the same settings, whoever comes first.
        self.node
            .service_builder(
                &name
                    .try_into()
                    .map_err(|e| bad_name("service name", name, e))?,
            )
            .publish_subscribe::<[u8]>()
            .max_publishers(1)
            .max_subscribers(4)
            .subscriber_max_buffer_size(16)
            .history_size(0)
            // A full reader makes the writer wait; nothing is dropped or overwritten.
            .enable_safe_overflow(false)
            .open_or_create()
            .map_err(|e| refused(format!("service {name} under {}", self.prefix), e))
    }

    /// The wake-up events of link `name`: its patient readers sleep on a listener until the
    /// sender says a sample is there (an iceoryx2 event service beside the data).
    fn events(&self, name: &str) -> Result<EventFactory<Service>, ShmError> {
        let event_name = format!("{name}.wake");
        self.node
            .service_builder(
                &event_name
                    .as_str()
                    .try_into()
                    .map_err(|e| bad_name("service name", &event_name, e))?,
            )
            .event()
            .open_or_create()
            .map_err(|e| {
                refused(
                    format!("event service {event_name} under {}", self.prefix),
                    e,
                )
            })
    }

    /// The sending end of link `name`, which waits for `readers` readers before its first send
    /// (a sample published before a reader exists would be lost).
    pub fn sender<T: Wire>(
        &self,
        name: &str,
        readers: usize,
        patience: Duration,
    ) -> Result<ShmSender<T>, ShmError> {
        let service = self.service(name)?;
        let publisher = service
            .publisher_builder()
            .initial_max_slice_len(4096)
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
            .max_loaned_samples(2)
            .create()
            .map_err(|e| refused(format!("publisher on {name}"), e))?;
        let events = self.events(name)?;
        let notifier = events
            .notifier_builder()
            .create()
            .map_err(|e| refused(format!("notifier on {name}"), e))?;
        Ok(ShmSender {
            name: name.to_string(),
            service,
            publisher,
            events,
            notifier,
            readers,
            connected: false,
            patience,
            _t: PhantomData,
        })
    }

    /// The receiving end of link `name`.
    pub fn receiver<T: Wire>(
        &self,
        name: &str,
        waiting: Waiting,
    ) -> Result<ShmReceiver<T>, ShmError> {
        let service = self.service(name)?;
        // Before the subscriber: a sender that sees the subscriber also sees the listener.
        let pause = match waiting {
            Waiting::Eager => Pause::Eager { quiet_since: None },
            Waiting::Napping => Pause::Napping,
            Waiting::Patient => {
                let events = self.events(name)?;
                let listener = events
                    .listener_builder()
                    .create()
                    .map_err(|e| refused(format!("listener on {name}"), e))?;
                Pause::Patient(Box::new(Wake {
                    _events: events,
                    listener,
                }))
            }
        };
        let subscriber = service
            .subscriber_builder()
            .create()
            .map_err(|e| refused(format!("subscriber on {name}"), e))?;
        Ok(ShmReceiver {
            name: name.to_string(),
            _service: service,
            subscriber,
            pause,
            _t: PhantomData,
        })
    }
}

/// The sending end of a shared-memory link.
pub struct ShmSender<T> {
    name: String,
    service: PortFactory<Service, [u8], ()>,
    publisher: iceoryx2::port::publisher::Publisher<Service, [u8], ()>,
    events: EventFactory<Service>,
    /// Wakes the patient readers after each send (only when there are any: a notification
    /// costs microseconds, which the per-step links cannot spare).
    notifier: iceoryx2::port::notifier::Notifier<Service>,
    readers: usize,
    connected: bool,
    patience: Duration,
    _t: PhantomData<fn(T)>,
}

/// A dropped sender waits for its readers to leave, for at most this long (or its patience).
pub const LINGER: Duration = Duration::from_secs(10);

impl<T> Drop for ShmSender<T> {
    /// A sample lives in its publisher's memory: a publisher that went away at once would take its
    /// last, unread samples (the "run is over" message, say) with it. So a sender that has sent
    /// waits until its readers have left. Receivers must be dropped before senders, or two nodes
    /// that read each other would wait for each other (the ports structs list receivers first).
    fn drop(&mut self) {
        if !self.connected {
            return;
        }
        let started = Instant::now();
        let bound = self.patience.min(LINGER);
        while self.service.dynamic_config().number_of_subscribers() > 0 {
            if started.elapsed() > bound {
                tracing::debug!(
                    "link {}: readers still there after {} s; leaving",
                    self.name,
                    bound.as_secs()
                );
                return;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }
}

/// The receiving end of a shared-memory link.
pub struct ShmReceiver<T> {
    name: String,
    _service: PortFactory<Service, [u8], ()>,
    subscriber: iceoryx2::port::subscriber::Subscriber<Service, [u8], ()>,
    pause: Pause,
    _t: PhantomData<fn() -> T>,
}

/// A receiver's way of waiting, with what it needs.
enum Pause {
    Eager {
        /// Since when the link has been quiet: the back-off carries across `recv_timeout`
        /// calls (a node waits in short calls so that it can check its stop flag in between).
        quiet_since: Option<Instant>,
    },
    Napping,
    Patient(Box<Wake>),
}

/// A patient reader's wake-ups.
struct Wake {
    /// The event service, which must outlive its port.
    _events: EventFactory<Service>,
    listener: iceoryx2::port::listener::Listener<Service>,
}

/// How a receiver waits between polls.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Waiting {
    /// Yield the core between polls for up to 2 ms, then sleep 50 us, and after 20 ms 1 ms: for
    /// lock-step links whose answer comes within microseconds (observations, actions), but
    /// which also wait out a policy update once per rollout, when polling every 50 us would take
    /// a tenth of a core from the nodes doing the work.
    Eager,
    /// Sleep until the sender says a sample is there (an iceoryx2 event): for links that are
    /// quiet most of the time (rollouts, policy, control), so that their readers leave the cores
    /// to the lock-step pair and still take a rollout the moment it is published (a wake-up
    /// costs tens of microseconds, where polling every 1 ms cost half a millisecond per
    /// hand-over).
    Patient,
    /// Sleep 1 ms between polls: for a reader of frequent messages that nothing waits for (the
    /// curiosity node's rollouts under DQN's 4-step rollouts), which takes them in batches and
    /// costs the sender no wake-up (one per rollout slowed DQN CartPole by 15%).
    Napping,
}

/// A napping reader's sleep between polls, and an eager one's once a link has been quiet 20 ms.
const NAP: Duration = Duration::from_millis(1);

/// An eager reader's back-off between polls.
fn back_off(quiet_since: Instant) {
    match quiet_since.elapsed() {
        t if t < Duration::from_millis(2) => std::thread::yield_now(),
        t if t < Duration::from_millis(20) => std::thread::sleep(Duration::from_micros(50)),
        _ => std::thread::sleep(NAP),
    }
}

fn transport(link: &str, e: &dyn std::fmt::Debug) -> LinkError {
    LinkError::Transport {
        link: link.to_string(),
        reason: format!("{e:?}"),
    }
}

impl<T: Wire> Sender<T> for ShmSender<T> {
    fn send(&mut self, message: &T) -> Result<(), LinkError> {
        if !self.connected {
            let started = Instant::now();
            while self.service.dynamic_config().number_of_subscribers() < self.readers {
                if started.elapsed() > self.patience {
                    return Err(LinkError::Timeout {
                        link: self.name.clone(),
                        seconds: self.patience.as_secs(),
                    });
                }
                std::thread::sleep(Duration::from_millis(1));
            }
            // The publisher learns of new subscribers when it next updates its connections.
            self.publisher
                .update_connections()
                .map_err(|e| transport(&self.name, &e))?;
            self.connected = true;
        }
        let mut sample = self
            .publisher
            .loan_slice(message.encoded_len())
            .map_err(|e| transport(&self.name, &e))?;
        message.encode(&mut Encoder::new(sample.payload_mut()));
        sample.send().map_err(|e| transport(&self.name, &e))?;
        if self.events.dynamic_config().number_of_listeners() > 0 {
            self.notifier
                .notify()
                .map_err(|e| transport(&self.name, &e))?;
        }
        Ok(())
    }
}

impl<T: Wire + Send> Receiver<T> for ShmReceiver<T> {
    fn recv_timeout(&mut self, timeout: Duration) -> Result<Option<T>, LinkError> {
        let started = Instant::now();
        loop {
            match self.subscriber.receive() {
                Ok(Some(sample)) => {
                    match &mut self.pause {
                        Pause::Eager { quiet_since } => *quiet_since = None,
                        Pause::Napping => {}
                        // The notifications of samples taken: a reader that never waits (the
                        // environment's control link) would otherwise let them pile up.
                        Pause::Patient(wake) => {
                            wake.listener
                                .try_wait(|_| {})
                                .map_err(|e| transport(&self.name, &e))?;
                        }
                    }
                    // Whole: bytes left over are as wrong as bytes missing (as on a DDS link).
                    let m = T::from_bytes(sample.payload()).map_err(|e| LinkError::Transport {
                        link: self.name.clone(),
                        reason: e.to_string(),
                    })?;
                    return Ok(Some(m));
                }
                Ok(None) => {}
                Err(e) => return Err(transport(&self.name, &e)),
            }
            let waited = started.elapsed();
            if waited >= timeout {
                return Ok(None);
            }
            match &mut self.pause {
                Pause::Eager { quiet_since } => back_off(*quiet_since.get_or_insert(started)),
                Pause::Napping => std::thread::sleep((timeout - waited).min(NAP)),
                // The samples decide, not the events: a wake-up only makes the loop look again.
                Pause::Patient(wake) => match wake.listener.timed_wait(|_| {}, timeout - waited) {
                    Ok(_) => {}
                    // A signal (Ctrl-C, SIGTERM) cut the wait short: back to the node, which
                    // looks whether its run is stopping (a failed link would blame the node).
                    Err(iceoryx2::port::listener::ListenerWaitError::InterruptSignal) => {
                        return Ok(None);
                    }
                    Err(e) => return Err(transport(&self.name, &e)),
                },
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn run_prefixes_name_their_launcher() {
        let prefix = run_prefix(4242, 0x00ab_cdef);
        assert_eq!(prefix, "lifelong_p4242_00abcdef_");
        // iceoryx2 appends its own names to the prefix.
        let file = format!("{prefix}3969_mgmt.data");
        assert_eq!(parse_run_prefix(&file), Some((4242, prefix.clone())));
        assert_eq!(parse_run_prefix(&prefix), Some((4242, prefix)));
        for other in [
            "lifelong_89344341_0354a2_mgmt.data", // before launchers named themselves
            "lifelong_p_00abcdef_x",
            "lifelong_p12x_00abcdef_x",
            "lifelong_p12_00abcdeg_x",
            "lifelong_p12_00abcd_x",
            "lifelong_p12_00abcdef",
            "iox2_lifelong_p12_00abcdef_",
        ] {
            assert_eq!(parse_run_prefix(other), None, "{other}");
        }
    }
}
