//! The node runtime: what every sbw process that is a node of the bus stands on.
//!
//! - [`Runtime`] and [`Node`]: the life cycle (Ready, start, Running, Stopped / Fault), the
//!   heartbeat and NodeStatus, the control topic, the stop flag; a node implements a small trait
//!   and the runtime owns the loop around it.
//! - [`RigSide`] and [`RigLoop`]: the rig side of the control loop (the simulated plant and the
//!   hardware bridge), in lockstep or in real time, safe on every exit path.
//! - [`NodeHeader`] and [`Start`]: the common header of every node config and its start.
//! - [`StopFlag`], [`die_with_launcher`]: signals and the launcher's death.

pub mod error;
pub mod header;
pub mod node;
pub mod pace;
pub mod realtime;
pub mod rig;
pub mod sequence;
pub mod signals;
pub mod status;

pub use error::NodeError;
pub use header::{LAUNCHER_SOURCE, NodeHeader, OPERATOR_SOURCE, Sources, Start, StartPolicy};
pub use node::{Ctx, Exit, Flow, Node, POLL, Runtime, addressed};
pub use realtime::RealtimeConfig;
pub use rig::{LoopSummary, Pacing, RigLoop, RigLoopConfig, RigSide};
pub use sbw_stats::{LatencyStats, Timing};
pub use sequence::{extend_sequence, sim_ns};
pub use signals::{PARENT_PID_ENV, StopFlag, die_with_launcher};
pub use status::StatusReporter;
