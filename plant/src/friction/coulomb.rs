//! Coulomb friction with a smoothed sign.

use serde::{Deserialize, Serialize};

use sbw_config::{FieldError, non_negative, positive};

use super::model::{FrictionModel, FrictionState, FrictionStiffness, MAX_FRICTION_STATES};

/// Coulomb friction with a smoothed sign: τ = F_c tanh(v / width).
///
/// The smoothing makes the right-hand side Lipschitz, so fixed-step integration is well defined;
/// width = 1e-3 rad/s reproduces Tables 2–3 (1e-4 changes them by < 0.1 %, paper-notes.md).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Coulomb {
    /// Coulomb level F_c (N·m). Default 35 (Table 1, Environment 2, first segment).
    pub fc: f64,
    /// Velocity scale of the tanh sign smoothing (rad/s). Default 1e-3.
    pub width: f64,
}

impl Default for Coulomb {
    fn default() -> Self {
        Self {
            fc: 35.0,
            width: 1e-3,
        }
    }
}

impl Coulomb {
    /// Coulomb friction of level `fc` with the default smoothing width.
    pub fn new(fc: f64) -> Self {
        Self {
            fc,
            ..Self::default()
        }
    }

    /// Rejects negative or non-finite levels and a non-positive width.
    pub fn validate(&self, field: &str) -> Result<(), FieldError> {
        non_negative(&format!("{field}.fc"), self.fc)?;
        positive(&format!("{field}.width"), self.width)?;
        Ok(())
    }
}

impl FrictionModel for Coulomb {
    fn state_dim(&self) -> usize {
        0
    }
    fn state_names(&self) -> &'static [&'static str] {
        &[]
    }
    #[inline]
    fn torque(&self, v: f64, _state: &FrictionState) -> f64 {
        self.fc * (v / self.width).tanh()
    }
    #[inline]
    fn state_derivative(&self, _v: f64, _state: &FrictionState) -> FrictionState {
        [0.0; MAX_FRICTION_STATES]
    }
    #[inline]
    fn advance_state(&self, _v: f64, _state: &mut FrictionState, _dt: f64) {}
    fn steady_state_torque(&self, v: f64) -> f64 {
        self.torque(v, &[0.0; MAX_FRICTION_STATES])
    }
    fn steady_state(&self, _v: f64) -> FrictionState {
        [0.0; MAX_FRICTION_STATES]
    }
    fn stiffness(&self) -> FrictionStiffness {
        FrictionStiffness {
            damping: self.fc / self.width,
            spring: 0.0,
        }
    }
}
