//! Configuration errors. Every message names the offending field (as a TOML path) and its value.

use thiserror::Error;

/// Why a [`crate::PlantConfig`] (or one of its parts) was rejected.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum PlantConfigError {
    /// A number that must be finite is NaN or infinite.
    #[error("{field} = {value}: must be a finite number")]
    NotFinite {
        /// TOML path of the field, e.g. `params.j_f`.
        field: String,
        /// The rejected value.
        value: f64,
    },
    /// A number that must be strictly positive is zero or negative.
    #[error("{field} = {value}: must be positive")]
    NotPositive {
        /// TOML path of the field.
        field: String,
        /// The rejected value.
        value: f64,
    },
    /// A number that must be zero or positive is negative.
    #[error("{field} = {value}: must not be negative")]
    Negative {
        /// TOML path of the field.
        field: String,
        /// The rejected value.
        value: f64,
    },
    /// The static friction level is below the Coulomb level (`Fs < Fc`).
    #[error("{field}.fs = {fs}: must not be below {field}.fc = {fc}")]
    StaticBelowCoulomb {
        /// TOML path of the friction model.
        field: String,
        /// Static friction level `F_s`.
        fs: f64,
        /// Coulomb friction level `F_c`.
        fc: f64,
    },
    /// A friction schedule without segments.
    #[error("{field}: a friction schedule needs at least one segment")]
    EmptySchedule {
        /// TOML path of the schedule.
        field: String,
    },
    /// The first segment of a schedule does not start at t = 0.
    #[error("{field} = {value}: the first segment must start at 0")]
    FirstStartNotZero {
        /// TOML path of the first segment's `start`.
        field: String,
        /// The rejected start time.
        value: f64,
    },
    /// Segment start times are not strictly increasing.
    #[error(
        "{field} = {value}: segment start times must increase strictly (previous start {previous})"
    )]
    UnsortedSchedule {
        /// TOML path of the offending `start`.
        field: String,
        /// The rejected start time.
        value: f64,
        /// The start time of the segment before it.
        previous: f64,
    },
    /// The nominal end of a schedule is not after its last segment's start.
    #[error("{field} = {value}: must be after the last segment start {last_start}")]
    EndBeforeLastStart {
        /// TOML path of `end`.
        field: String,
        /// The rejected end time.
        value: f64,
        /// Start of the last segment.
        last_start: f64,
    },
    /// A friction schedule gives both or neither of `preset` and `segments`.
    #[error("{field}: give exactly one of `preset` and `segments` ({found})")]
    ScheduleSource {
        /// TOML path of the schedule.
        field: String,
        /// What was found instead.
        found: &'static str,
    },
    /// An integer setting is zero where at least one is needed.
    #[error("{field} = {value}: must be at least 1")]
    ZeroCount {
        /// TOML path of the field.
        field: String,
        /// The rejected value.
        value: u64,
    },
}

impl PlantConfigError {
    pub(crate) fn check_finite(field: &str, value: f64) -> Result<(), Self> {
        if value.is_finite() {
            Ok(())
        } else {
            Err(Self::NotFinite {
                field: field.to_owned(),
                value,
            })
        }
    }

    /// Finite and strictly positive.
    pub(crate) fn check_positive(field: &str, value: f64) -> Result<(), Self> {
        Self::check_finite(field, value)?;
        if value > 0.0 {
            Ok(())
        } else {
            Err(Self::NotPositive {
                field: field.to_owned(),
                value,
            })
        }
    }

    /// Finite and zero or positive.
    pub(crate) fn check_non_negative(field: &str, value: f64) -> Result<(), Self> {
        Self::check_finite(field, value)?;
        if value >= 0.0 {
            Ok(())
        } else {
            Err(Self::Negative {
                field: field.to_owned(),
                value,
            })
        }
    }
}
