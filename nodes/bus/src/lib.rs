//! Transport for the lifelong nodes: typed links between nodes ([`link`]: in-memory channels,
//! or iceoryx2 shared memory in [`shm`] for messages that implement [`wire::Wire`]), and ROS 2
//! topics over RustDDS (through `ros2-client`) with the house rules built in:
//!
//! - every DDS participant is restricted to the configured interfaces, loopback by default, so
//!   discovery never sprays multicast on a user's network;
//! - QoS is always explicit ([`qos`]): state-like topics are reliable + transient-local, signals
//!   reliable keep-last 10, never the crate's defaults (best-effort, depth 1);
//! - the domain id comes from the config, else `ROS_DOMAIN_ID`, else 0 ([`domain_id`]);
//! - messages from strangers that do not decode are logged and skipped, never a panic.
//!
//! ```no_run
//! use lifelong_bus::{RosContext, qos};
//! use lifelong_msgs::ShiftEvent;
//!
//! let ros = RosContext::new(lifelong_bus::domain_id(None).unwrap(), &[std::net::Ipv4Addr::LOCALHOST]).unwrap();
//! let mut node = ros.node("/demo/seed1", "env").unwrap();
//! let events = node.publisher::<ShiftEvent>("shift/events", qos::signal()).unwrap();
//! events.publish(ShiftEvent::default()).unwrap();
//! ```
#![warn(missing_docs)]

pub mod dds_link;
pub mod link;
mod param_client;
pub mod qos;
pub mod record;
mod ros;
pub mod rosout;
pub mod shm;
pub mod trust;
/// The byte encoding of link messages; it lives with the message types so that a crate can give
/// its own types a link encoding without depending on the transport.
pub use lifelong_msgs::wire;

pub use param_client::{ParameterClient, ParameterDescription, split_node_name};
pub use ros::{
    BusError, DeclaredParameter, LiveParameters, PARTICIPANT_LINE, ParticipantId, RosContext,
    RosNode, RosPublisher, RosSubscription, Sample, WriterId, domain_id, domain_id_from,
};
/// A ROS 2 parameter's value (ros2-client's).
pub use ros2_client::ParameterValue;
/// A ROS 2 QoS profile (ros2-client's).
pub use ros2_client::QosProfile;
