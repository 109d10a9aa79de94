//! Errors of the bus.

use sbw_schemas::{EncodeError, Signal, TopicError};

/// Everything that can go wrong on the bus. Messages name the field, topic or value concerned.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    /// A configuration value was rejected.
    #[error("bus config: {field} = {value}: {reason}")]
    Config {
        /// Dotted field name, e.g. `zenoh.connect[0]`.
        field: &'static str,
        /// The value found.
        value: String,
        /// Why it was rejected.
        reason: String,
    },
    /// The configuration text did not parse.
    #[error("bus config does not parse: {0}")]
    ConfigParse(String),
    /// A topic name was invalid.
    #[error(transparent)]
    Topic(#[from] TopicError),
    /// A typed port was opened on a topic of another signal.
    #[error("topic {topic} carries {topic_signal} messages, not {message_signal}")]
    SignalMismatch {
        /// Topic name.
        topic: String,
        /// Signal of the topic.
        topic_signal: Signal,
        /// Signal of the message type.
        message_signal: Signal,
    },
    /// A frame was larger than the configured maximum message length.
    #[error("frame of {len} bytes on {topic} exceeds max_message_len = {max}")]
    MessageTooLarge {
        /// Topic name.
        topic: String,
        /// Frame length.
        len: usize,
        /// Configured maximum.
        max: usize,
    },
    /// Encoding failed.
    #[error(transparent)]
    Encode(#[from] EncodeError),
    /// The backend failed (the message carries the backend's own error text).
    #[error("{backend} on {topic}: {what}: {detail}")]
    Backend {
        /// `inproc`, `iceoryx2` or `zenoh`.
        backend: &'static str,
        /// Topic name, or `-` for transport-wide operations.
        topic: String,
        /// The operation that failed.
        what: &'static str,
        /// Backend error text.
        detail: String,
    },
    /// The other side is gone (in-process domain dropped, Zenoh session closed).
    #[error("{backend} on {topic}: disconnected")]
    Disconnected {
        /// Backend name.
        backend: &'static str,
        /// Topic name.
        topic: String,
    },
}

impl BusError {
    /// Ok when a frame of `len` bytes fits `max_message_len` = `max`; the error every
    /// publisher returns otherwise.
    pub(crate) fn check_frame_len(topic: &str, len: usize, max: usize) -> Result<(), BusError> {
        if len > max {
            return Err(BusError::MessageTooLarge {
                topic: topic.to_owned(),
                len,
                max,
            });
        }
        Ok(())
    }

    pub(crate) fn backend(
        backend: &'static str,
        topic: &str,
        what: &'static str,
        detail: impl std::fmt::Display,
    ) -> BusError {
        BusError::Backend {
            backend,
            topic: topic.to_owned(),
            what,
            detail: detail.to_string(),
        }
    }

    pub(crate) fn config(
        field: &'static str,
        value: impl std::fmt::Display,
        reason: impl Into<String>,
    ) -> BusError {
        BusError::Config {
            field,
            value: value.to_string(),
            reason: reason.into(),
        }
    }
}
