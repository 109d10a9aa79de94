//! Why a fault plan was rejected.

/// A rejected fault plan.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FaultError {
    /// A value was rejected.
    #[error("fault plan: {field} = {value}: {reason}")]
    Config {
        /// Dotted field name, e.g. `topic[0].fault[2].probability`.
        field: String,
        /// The value found.
        value: String,
        /// Why it was rejected.
        reason: String,
    },
    /// The TOML text did not parse (unknown field, wrong type, ...).
    #[error("fault plan does not parse: {0}")]
    Parse(String),
}

/// A [`FaultError::Config`].
pub(super) fn bad(
    field: String,
    value: impl std::fmt::Display,
    reason: impl Into<String>,
) -> FaultError {
    FaultError::Config {
        field,
        value: value.to_string(),
        reason: reason.into(),
    }
}
