//! Errors of the bridge crate. Messages name the field and the value.

use std::fmt::Display;

/// A configuration (safety envelope, register map, backend, filter) was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// A field holds a value it must not.
    #[error("field `{field}` = {value}: {reason}")]
    Invalid {
        /// Dotted path of the field.
        field: String,
        /// The value, printed.
        value: String,
        /// What is wrong with it.
        reason: String,
    },
    /// The TOML text did not parse or did not match the schema.
    #[error("{0}")]
    Toml(String),
}

impl ConfigError {
    /// An invalid value.
    pub fn invalid(field: &str, value: impl Display, reason: impl Into<String>) -> Self {
        ConfigError::Invalid {
            field: field.to_string(),
            value: value.to_string(),
            reason: reason.into(),
        }
    }

    /// Ok when `v` is finite.
    pub fn finite(field: &str, v: f64) -> Result<(), Self> {
        if v.is_finite() {
            Ok(())
        } else {
            Err(Self::invalid(field, v, "must be a finite number"))
        }
    }

    /// Ok when `v` is finite and > 0.
    pub fn positive(field: &str, v: f64) -> Result<(), Self> {
        Self::finite(field, v)?;
        if v > 0.0 {
            Ok(())
        } else {
            Err(Self::invalid(field, v, "must be greater than 0"))
        }
    }

    /// Ok when `v` is finite and ≥ 0.
    pub fn non_negative(field: &str, v: f64) -> Result<(), Self> {
        Self::finite(field, v)?;
        if v >= 0.0 {
            Ok(())
        } else {
            Err(Self::invalid(field, v, "must not be negative"))
        }
    }
}
