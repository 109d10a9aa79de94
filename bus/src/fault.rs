//! Fault injection: a [`Transport`](crate::Transport) decorator that drops, delays,
//! duplicates, reorders, corrupts, truncates, stalls and partitions frames, and falsifies
//! sensor values behind a valid CRC, per topic, from a seeded TOML [`FaultPlan`].
//!
//! ```
//! use std::sync::Arc;
//! use std::time::{Duration, Instant};
//! use sbw_bus::{ApplySide, Bus, BusConfig, FaultPlan, FaultTransport, InprocTransport};
//! use sbw_schemas::{SensorSample, Signal, Topic};
//!
//! let plan = FaultPlan::from_toml(r#"
//! seed = 1
//! [[topic]]
//! match = "sensor"
//! fault = [{ kind = "drop", probability = 1.0, start_ms = 0, end_ms = 1e9 }]
//! "#)?;
//! let layer = FaultTransport::new(Arc::new(InprocTransport::isolated()), plan)?;
//! let handle = layer.handle();
//! let bus = Bus::with_transport(Arc::new(layer), &BusConfig::default(), 1)?;
//! let topic = Topic::new("doc", Signal::Sensor)?;
//! let mut sub = bus.subscriber::<SensorSample>(&topic)?;
//! let mut publ = bus.publisher::<SensorSample>(&topic)?;
//! publ.publish(&SensorSample::default(), 0)?;
//! assert!(sub.try_recv()?.is_none());
//! handle.set_enabled(false);
//! publ.publish(&SensorSample::default(), 0)?;
//! assert!(sub.recv_deadline(Instant::now() + Duration::from_secs(1))?.is_some());
//! assert_eq!(handle.counts_for(&topic, ApplySide::Publisher).dropped, 1);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! Semantics, the TOML schema and determinism are documented in `bus/FAULTS.md`.

mod clock;
mod compile;
mod config;
mod counters;
mod engine;
mod error;
pub(crate) mod hook;
mod layer;
mod report;
mod ring;
mod spec;

pub use clock::{FaultClock, ManualClock, MonotonicClock};
pub use config::{
    ApplySide, FaultPlan, MAX_HOLD_CAPACITY, Origin, Partition, TopicRule, pattern_matches,
};
pub use counters::{FaultCounts, TopicFaultCounts};
pub use error::FaultError;
pub use hook::{apply_config, load_plan, resolve_paths};
pub use layer::{FaultHandle, FaultTransport};
pub use report::FaultReport;
pub use spec::FaultSpec;
