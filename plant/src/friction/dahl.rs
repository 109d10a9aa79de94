//! Dahl friction: the bristle model without Stribeck effect, damping or viscous term.

use serde::{Deserialize, Serialize};

use sbw_config::{FieldError, positive};

use super::bristle::bristle_advance;
use super::model::{FrictionModel, FrictionState, FrictionStiffness, sign0};

/// Dahl friction (exponent α = 1): τ = σ0 z, ż = v − σ0 |v| z / F_c.
///
/// Dahl's general law dF/dx = σ0 |1 − F/F_c sgn v|^α sgn(1 − F/F_c sgn v) with α = 1, the usual
/// choice, written in the bristle variable z = F/σ0; it is LuGre without Stribeck effect, bristle
/// damping and viscous term, so it shares LuGre's bristle state across schedule switches.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Dahl {
    /// Rest stiffness σ0 (N·m/rad). Default 39000 (Section 5's LuGre σ0).
    pub sigma0: f64,
    /// Coulomb level F_c > 0 (N·m). Default 25.
    pub fc: f64,
}

impl Default for Dahl {
    fn default() -> Self {
        Self {
            sigma0: 39_000.0,
            fc: 25.0,
        }
    }
}

impl Dahl {
    /// Rejects a non-positive σ0 or F_c and non-finite numbers.
    pub fn validate(&self, field: &str) -> Result<(), FieldError> {
        positive(&format!("{field}.sigma0"), self.sigma0)?;
        positive(&format!("{field}.fc"), self.fc)?;
        Ok(())
    }

    #[inline]
    fn rate(&self, v: f64) -> f64 {
        self.sigma0 * v.abs() / self.fc
    }
}

impl FrictionModel for Dahl {
    fn state_dim(&self) -> usize {
        1
    }
    fn state_names(&self) -> &'static [&'static str] {
        &["z"]
    }
    #[inline]
    fn torque(&self, _v: f64, state: &FrictionState) -> f64 {
        self.sigma0 * state[0]
    }
    #[inline]
    fn state_derivative(&self, v: f64, state: &FrictionState) -> FrictionState {
        [v - self.rate(v) * state[0]]
    }
    #[inline]
    fn advance_state(&self, v: f64, state: &mut FrictionState, dt: f64) {
        state[0] = bristle_advance(state[0], v, self.rate(v), dt);
    }
    fn steady_state_torque(&self, v: f64) -> f64 {
        self.fc * sign0(v)
    }
    fn steady_state(&self, v: f64) -> FrictionState {
        [self.fc * sign0(v) / self.sigma0]
    }
    fn stiffness(&self) -> FrictionStiffness {
        FrictionStiffness {
            damping: 0.0,
            spring: self.sigma0,
        }
    }
    fn bristle_rate_per_velocity(&self) -> f64 {
        self.sigma0 / self.fc
    }
}
