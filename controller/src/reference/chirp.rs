//! The linear chirp: a sine whose frequency sweeps linearly, for frequency responses.

use sbw_config::{finite, positive};
use serde::{Deserialize, Serialize};

use super::error::ReferenceError;
use crate::Reference;

/// offset + amplitude · sin(φ(t)) with the instantaneous frequency sweeping linearly from
/// `omega_start` to `omega_end` over [0, duration_s]: φ(t) = phase + ω0 t + (ω1 − ω0) t² / (2T).
/// After `duration_s` the frequency stays at ω1 (phase continuous); before 0 it is ω0.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ChirpConfig {
    /// Amplitude (rad). Default 0.3.
    pub amplitude: f64,
    /// Start angular frequency ω0 (rad/s). Default 0.1.
    pub omega_start: f64,
    /// End angular frequency ω1 (rad/s). Default 10.
    pub omega_end: f64,
    /// Sweep duration T (s), > 0. Default 100.
    pub duration_s: f64,
    /// Phase at t = 0 (rad). Default 0.
    pub phase: f64,
    /// Offset (rad). Default 0.
    pub offset: f64,
}

impl Default for ChirpConfig {
    fn default() -> Self {
        Self {
            amplitude: 0.3,
            omega_start: 0.1,
            omega_end: 10.0,
            duration_s: 100.0,
            phase: 0.0,
            offset: 0.0,
        }
    }
}

/// A linear chirp (see [`ChirpConfig`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Chirp {
    config: ChirpConfig,
    /// (ω1 − ω0) / T.
    beta: f64,
}

impl Chirp {
    /// Validates and builds.
    pub fn new(config: ChirpConfig) -> Result<Self, ReferenceError> {
        finite("amplitude", config.amplitude)?;
        finite("omega_start", config.omega_start)?;
        finite("omega_end", config.omega_end)?;
        positive("duration_s", config.duration_s)?;
        finite("phase", config.phase)?;
        finite("offset", config.offset)?;
        Ok(Self {
            config,
            beta: (config.omega_end - config.omega_start) / config.duration_s,
        })
    }

    /// δ_d, δ̇_d, δ̈_d at `t`.
    #[inline]
    pub fn sample(&self, t: f64) -> Reference {
        let c = self.config;
        let w0 = c.omega_start;
        let big_t = c.duration_s;
        // Phase φ, instantaneous frequency φ̇ and its derivative φ̈ on the three pieces.
        let (phi, w, dw) = if t <= 0.0 {
            (c.phase + w0 * t, w0, 0.0)
        } else if t <= big_t {
            (
                c.phase + w0 * t + 0.5 * self.beta * t * t,
                w0 + self.beta * t,
                self.beta,
            )
        } else {
            let phi_t = c.phase + w0 * big_t + 0.5 * self.beta * big_t * big_t;
            (phi_t + c.omega_end * (t - big_t), c.omega_end, 0.0)
        };
        let (s, co) = super::trig::sin_cos(phi);
        let a = c.amplitude;
        Reference {
            delta_d: c.offset + a * s,
            delta_d_dot: a * w * co,
            delta_d_ddot: a * (dw * co - w * w * s),
        }
    }
}
