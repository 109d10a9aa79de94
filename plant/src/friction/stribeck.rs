//! The static Stribeck map (LuGre's steady-state curve) plus viscous friction.

use serde::{Deserialize, Serialize};

use sbw_config::{FieldError, non_negative, positive};

use super::model::{
    FrictionModel, FrictionState, FrictionStiffness, MAX_FRICTION_STATES, static_not_below_coulomb,
};

/// Static Stribeck map plus viscous friction:
/// τ = (F_c + (F_s − F_c) e^{−(v/v_s)²}) tanh(v / width) + σ2 v.
///
/// This is exactly LuGre's steady-state curve (Eq. 6 with ż = 0), with the sign smoothed like
/// [`Coulomb`](super::Coulomb). The paper gives only F_c and F_s for its Stribeck segments (Table 1); v_s and σ2
/// default to the Section 5 LuGre values.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Stribeck {
    /// Coulomb level F_c (N·m). Default 37 (Table 1, Environment 2, second segment).
    pub fc: f64,
    /// Static (break-away) level F_s ≥ F_c (N·m). Default 42.
    pub fs: f64,
    /// Stribeck velocity v_s (rad/s). Default 0.03 (Section 5).
    pub vs: f64,
    /// Viscous coefficient σ2 (N·m·s/rad). Default 30 (Section 5).
    pub sigma2: f64,
    /// Velocity scale of the tanh sign smoothing (rad/s). Default 1e-3.
    pub width: f64,
}

impl Default for Stribeck {
    fn default() -> Self {
        Self {
            fc: 37.0,
            fs: 42.0,
            vs: 0.03,
            sigma2: 30.0,
            width: 1e-3,
        }
    }
}

impl Stribeck {
    /// Stribeck friction with levels `fc`, `fs` and the Section 5 defaults otherwise.
    pub fn new(fc: f64, fs: f64) -> Self {
        Self {
            fc,
            fs,
            ..Self::default()
        }
    }

    /// Stribeck level F_c + (F_s − F_c) e^{−(v/v_s)²}.
    #[inline]
    pub fn level(&self, v: f64) -> f64 {
        // 1/v_s does not depend on v: off the step's critical path, where v / v_s would be.
        let r = v * self.vs.recip();
        self.fc + (self.fs - self.fc) * (-r * r).exp()
    }

    /// Rejects negative levels, `fs < fc`, a non-positive `vs` or width, non-finite numbers.
    pub fn validate(&self, field: &str) -> Result<(), FieldError> {
        non_negative(&format!("{field}.fc"), self.fc)?;
        non_negative(&format!("{field}.fs"), self.fs)?;
        static_not_below_coulomb(field, self.fs, self.fc)?;
        positive(&format!("{field}.vs"), self.vs)?;
        non_negative(&format!("{field}.sigma2"), self.sigma2)?;
        positive(&format!("{field}.width"), self.width)?;
        Ok(())
    }
}

impl FrictionModel for Stribeck {
    fn state_dim(&self) -> usize {
        0
    }
    fn state_names(&self) -> &'static [&'static str] {
        &[]
    }
    #[inline]
    fn torque(&self, v: f64, _state: &FrictionState) -> f64 {
        self.level(v) * (v / self.width).tanh() + self.sigma2 * v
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
            damping: self.fs / self.width + self.sigma2,
            spring: 0.0,
        }
    }
}
