#![cfg_attr(not(feature = "std"), no_std)]
//! Wire messages of sbw: the frame header, the end-to-end checks and the postcard codec.
//!
//! A frame is a fixed 32-byte little-endian [`Header`] (schema version, data id, body length,
//! source node id, sequence counter, simulation and monotonic time, CRC-32/AUTOSAR) followed by
//! the postcard encoding of one [`Message`]. `schemas/WIRE.md` specifies every byte.
//!
//! ```
//! use sbw_schemas::{encode, E2eChecker, E2eConfig, E2eStatus, FrameMeta, SensorSample, Signal};
//! let mut buf = [0u8; sbw_schemas::MAX_FRAME_LEN];
//! let sample = SensorSample { steering_angle: 0.1, ..Default::default() };
//! let n = encode(&sample, &FrameMeta { source: 7, sequence: 0, ..Default::default() }, &mut buf)?;
//! let mut checker = E2eChecker::new(Signal::Sensor, E2eConfig::default());
//! let got = checker.check::<SensorSample>(&buf[..n], 0);
//! assert_eq!(got.status, E2eStatus::Ok);
//! assert_eq!(got.message, Some(sample));
//! # Ok::<(), sbw_schemas::EncodeError>(())
//! ```
//!
//! `no_std` (no allocation at all) without the default `std` feature; `std` adds [`Topic`].

mod e2e;
mod frame;
mod messages;
mod theta;
mod topic;

pub use e2e::{
    Checked, E2eChecker, E2eConfig, E2eConfigError, E2eStatus, MAX_PINNED, MAX_SOURCES, PinError,
    SourcePin,
};
pub use frame::{
    CRC_OFFSET, DecodeError, E2E_CRC, EncodeError, FrameMeta, HEADER_LEN, Header, MAX_FRAME_LEN,
    check_frame, decode, decode_body, encode, frame_crc, split_frame,
};
pub use messages::{
    ActuatorCommand, CommandMode, Control, ControlCommand, ControllerTelemetry, E2eCounters,
    Interventions, InvalidValue, MAX_BODY_LEN, Message, NodeRole, NodeState, NodeStatus,
    ReferenceSample, SCHEMA_VERSION, SensorSample, SensorStatus,
};
pub use theta::{THETA_CAPACITY, Theta, ThetaTooLong};
#[cfg(feature = "std")]
pub use topic::Topic;
pub use topic::{
    MAX_NAME_LEN, Signal, TopicError, parse_topic_name, validate_name, write_topic_name,
};
