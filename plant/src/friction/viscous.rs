//! Viscous friction.

use serde::{Deserialize, Serialize};

use sbw_config::{FieldError, non_negative};

use super::model::{FrictionModel, FrictionState, FrictionStiffness, MAX_FRICTION_STATES};

/// Viscous friction: τ = σ2 v.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Viscous {
    /// Viscous coefficient σ2 (N·m·s/rad). Default 30 (Section 5).
    pub sigma2: f64,
}

impl Default for Viscous {
    fn default() -> Self {
        Self { sigma2: 30.0 }
    }
}

impl Viscous {
    /// Rejects a negative or non-finite coefficient.
    pub fn validate(&self, field: &str) -> Result<(), FieldError> {
        non_negative(&format!("{field}.sigma2"), self.sigma2)?;
        Ok(())
    }
}

impl FrictionModel for Viscous {
    fn state_dim(&self) -> usize {
        0
    }
    fn state_names(&self) -> &'static [&'static str] {
        &[]
    }
    #[inline]
    fn torque(&self, v: f64, _state: &FrictionState) -> f64 {
        self.sigma2 * v
    }
    #[inline]
    fn state_derivative(&self, _v: f64, _state: &FrictionState) -> FrictionState {
        [0.0; MAX_FRICTION_STATES]
    }
    #[inline]
    fn advance_state(&self, _v: f64, _state: &mut FrictionState, _dt: f64) {}
    fn steady_state_torque(&self, v: f64) -> f64 {
        self.sigma2 * v
    }
    fn steady_state(&self, _v: f64) -> FrictionState {
        [0.0; MAX_FRICTION_STATES]
    }
    fn stiffness(&self) -> FrictionStiffness {
        FrictionStiffness {
            damping: self.sigma2,
            spring: 0.0,
        }
    }
}
