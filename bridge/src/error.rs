//! Errors of the bridge crate. A refused field is an [`sbw_config::FieldError`]: its TOML path,
//! the value and the reason.

use std::fmt::Display;

use sbw_config::FieldError;

/// A configuration (safety envelope, register map, backend, filter) was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// A field holds a value it must not.
    #[error(transparent)]
    Invalid(#[from] FieldError),
    /// The TOML text did not parse or did not match the schema.
    #[error("{0}")]
    Toml(String),
}

impl ConfigError {
    /// `field = value: reason`.
    pub fn invalid(field: &str, value: impl Display, reason: impl Into<String>) -> Self {
        ConfigError::Invalid(FieldError::new(field, value, reason))
    }
}
