//! Pluggable transports for sbw behind one synchronous API.
//!
//! Nodes open a [`Bus`] from a [`BusConfig`] (`transport = "inproc" | "iceoryx2" | "zenoh"`) and
//! create typed [`Publisher<T>`] / [`Subscriber<T>`] per topic. Every frame carries the sbw
//! header of `sbw-schemas` (source, sequence counter, times, CRC-32); every subscriber classifies
//! every frame (OK, REPEATED, WRONG_SEQUENCE, CORRUPT, STALE, WRONG_VERSION) and hands out OK
//! messages only, counting the rest.
//!
//! ```
//! use std::time::{Duration, Instant};
//! use sbw_bus::{Bus, BusConfig};
//! use sbw_schemas::{SensorSample, Signal, Topic};
//!
//! let bus = Bus::new(&BusConfig::default(), 1)?; // in-process
//! let topic = Topic::new("doc", Signal::Sensor)?;
//! let mut sub = bus.subscriber::<SensorSample>(&topic)?;
//! let mut publ = bus.publisher::<SensorSample>(&topic)?;
//! publ.publish(&SensorSample { steering_angle: 0.1, ..Default::default() }, 0)?;
//! let got = sub.recv_deadline(Instant::now() + Duration::from_secs(1))?.unwrap();
//! assert_eq!(got.message.steering_angle, 0.1);
//! # Ok::<(), sbw_bus::BusError>(())
//! ```
//!
//! Backends implement [`Transport`] (raw byte ports); a decorator wraps any
//! `Arc<dyn Transport>` and is handed to [`Bus::with_transport`].

pub mod bench;
mod config;
mod error;
pub mod fault;
mod inproc;
mod iox2;
mod transport;
mod typed;
mod zenoh_backend;

pub use config::{
    BusConfig, CongestionControl, Iceoryx2Config, InprocConfig, MAX_MESSAGE_LEN_LIMIT,
    TransportKind, WaitStrategy, ZenohConfig, ZenohMode,
};
pub use error::BusError;
pub use fault::{
    ApplySide, FaultClock, FaultCounts, FaultError, FaultHandle, FaultPlan, FaultReport, FaultSpec,
    FaultTransport, ManualClock, MonotonicClock, TopicFaultCounts,
};
pub use inproc::InprocTransport;
pub use iox2::{Cleanup, Iceoryx2Transport, Iox2Service, cleanup_dead_nodes, service_exists};
pub use transport::{
    PublisherOptions, RawPublisher, RawSubscriber, SubscriberOptions, Transport, monotonic_ns,
    recv_with,
};
pub use typed::{Bus, Publisher, Received, Subscriber, build_transport};
pub use zenoh_backend::{ZenohTransport, zenoh_config};
