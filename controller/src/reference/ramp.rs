//! The ramp reference.

use sbw_config::{finite, require};
use serde::{Deserialize, Serialize};

use super::error::ReferenceError;
use crate::Reference;

/// `start_value` until `start_s`, then slope · (t − start_s) added until `end_s` (if any),
/// then held.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RampConfig {
    /// Start time (s). Default 0.
    pub start_s: f64,
    /// Value before the start (rad). Default 0.
    pub start_value: f64,
    /// Slope (rad/s). Default 0.1.
    pub slope: f64,
    /// End time (s), after which the value is held. Default: never.
    pub end_s: Option<f64>,
}

impl Default for RampConfig {
    fn default() -> Self {
        Self {
            start_s: 0.0,
            start_value: 0.0,
            slope: 0.1,
            end_s: None,
        }
    }
}

/// A ramp (see [`RampConfig`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ramp {
    config: RampConfig,
}

impl Ramp {
    /// Validates and builds.
    pub fn new(config: RampConfig) -> Result<Self, ReferenceError> {
        finite("start_s", config.start_s)?;
        finite("start_value", config.start_value)?;
        finite("slope", config.slope)?;
        if let Some(end) = config.end_s {
            finite("end_s", end)?;
            require(end >= config.start_s, "end_s", end, "must be >= start_s")?;
        }
        Ok(Self { config })
    }

    /// δ_d, δ̇_d, δ̈_d at `t`. On [start_s, end_s) the slope is the derivative.
    #[inline]
    pub fn sample(&self, t: f64) -> Reference {
        let c = self.config;
        let end = c.end_s.unwrap_or(f64::INFINITY);
        if t < c.start_s {
            Reference {
                delta_d: c.start_value,
                ..Reference::default()
            }
        } else if t < end {
            Reference {
                delta_d: c.start_value + c.slope * (t - c.start_s),
                delta_d_dot: c.slope,
                delta_d_ddot: 0.0,
            }
        } else {
            Reference {
                delta_d: c.start_value + c.slope * (end - c.start_s),
                ..Reference::default()
            }
        }
    }
}
