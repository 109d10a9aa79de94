//! The one error type of a node's run.

use sbw_bus::BusError;
use sbw_schemas::TopicError;

/// Why a node's run failed.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// A config value that cannot work.
    #[error("{field} = {value}: {reason}")]
    Config {
        /// Dotted path of the field.
        field: String,
        /// The value as written.
        value: String,
        /// Why it cannot work.
        reason: String,
    },
    /// The bus failed (open, publish, receive).
    #[error("bus: {0}")]
    Bus(#[from] BusError),
    /// A topic name cannot be formed.
    #[error("topic: {0}")]
    Topic(#[from] TopicError),
    /// The loop was not started in time.
    #[error("not started within {timeout_s} s ({detail})")]
    StartTimeout {
        /// The start timeout (s).
        timeout_s: f64,
        /// What was missing.
        detail: String,
    },
    /// Lockstep: the command answering a sample did not come in time.
    #[error(
        "lockstep: no command answering sample {k} (sequence {sequence}) within plant.command_timeout_s = {timeout_s} s"
    )]
    CommandTimeout {
        /// The sample index.
        k: u64,
        /// Its header sequence counter.
        sequence: u32,
        /// The timeout (s).
        timeout_s: f64,
    },
    /// The node's own work failed (hardware, files, a law that blew up).
    #[error("{0}")]
    Node(String),
}

impl NodeError {
    /// A config error naming the field, the value and the reason.
    pub fn config(
        field: &str,
        value: impl std::fmt::Display,
        reason: impl std::fmt::Display,
    ) -> Self {
        Self::Config {
            field: field.to_owned(),
            value: value.to_string(),
            reason: reason.to_string(),
        }
    }

    /// The node's own failure, with its message.
    pub fn node(message: impl std::fmt::Display) -> Self {
        Self::Node(message.to_string())
    }
}
