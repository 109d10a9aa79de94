//! Hardware bridge between the sbw bus and a real servo bench (the paper's Section 6 rig: servo
//! drive with reducer, linear position sensor on the steering arm), with its safety envelope.
//!
//! - [`envelope`]: the pure safety envelope (limits, watchdog, e-stop latch, drive fault).
//! - [`kalman`]: the angle filter, the controller crate's Section 6 scalar Kalman filter.

pub mod emulator;
pub mod envelope;
pub mod error;
pub mod hw;
pub mod kalman;
pub mod modbus;
pub mod regmap;
pub mod rig;

pub use envelope::{
    CommandRejection, EnvelopeOutput, EnvelopeState, InterventionCounters, SafetyConfig,
    SafetyEnvelope,
};
pub use error::ConfigError;
pub use kalman::{AngleFilter, KalmanConfig};
