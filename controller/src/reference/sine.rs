//! The sine reference offset + amplitude · sin(ω t + phase) of Sections 5 and 6, with its
//! analytic derivatives.

use sbw_config::finite;
use serde::{Deserialize, Serialize};

use super::error::ReferenceError;
use crate::Reference;

/// offset + amplitude · sin(omega · t + phase).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SineConfig {
    /// Amplitude (rad). Default 0.3.
    pub amplitude: f64,
    /// Angular frequency ω (rad/s). Default 0.4.
    pub omega: f64,
    /// Phase (rad). Default 0.
    pub phase: f64,
    /// Offset (rad). Default 0.
    pub offset: f64,
}

impl Default for SineConfig {
    fn default() -> Self {
        Self {
            amplitude: 0.3,
            omega: 0.4,
            phase: 0.0,
            offset: 0.0,
        }
    }
}

/// A sine reference (analytic derivatives).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sine {
    config: SineConfig,
}

impl Default for Sine {
    /// δ_d = 0.3 sin(0.4 t), Sections 5 and 6.
    fn default() -> Self {
        Self {
            config: SineConfig::default(),
        }
    }
}

impl Sine {
    /// Validates and builds.
    pub fn new(config: SineConfig) -> Result<Self, ReferenceError> {
        finite("amplitude", config.amplitude)?;
        finite("omega", config.omega)?;
        finite("phase", config.phase)?;
        finite("offset", config.offset)?;
        Ok(Self { config })
    }

    /// δ_d, δ̇_d, δ̈_d at `t`.
    #[inline]
    pub fn sample(&self, t: f64) -> Reference {
        let SineConfig {
            amplitude: a,
            omega: w,
            phase,
            offset,
        } = self.config;
        let (s, c) = super::trig::sin_cos(w * t + phase);
        Reference {
            delta_d: offset + a * s,
            delta_d_dot: a * w * c,
            delta_d_ddot: -a * w * w * s,
        }
    }
}
