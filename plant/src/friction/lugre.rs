//! LuGre dynamic friction, Eq. 6: the bristle model with the Stribeck effect.

use serde::{Deserialize, Serialize};

use sbw_config::{FieldError, non_negative, positive};

use super::bristle::bristle_advance;
use super::model::{
    FrictionModel, FrictionState, FrictionStiffness, StageAnchor, sign0, static_not_below_coulomb,
};

/// LuGre dynamic friction, Eq. 6, with σ2 on the *velocity*:
///
/// τ = σ0 z + σ1 ż + σ2 v,   ż = v − σ0 |v| z / G(v),   G(v) = σ0 g(v) = F_c + (F_s − F_c) e^{−(v/v_s)²}.
///
/// Eq. 6 prints `σ2 δ_f` (the angle); that is a typo: σ2 is the viscous coefficient (the paper's own
/// list of symbols says so) and only the velocity reading reproduces Tables 2–3.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LuGre {
    /// Bristle stiffness σ0 (N·m/rad). Default 39000 (Section 5).
    pub sigma0: f64,
    /// Bristle damping σ1 (N·m·s/rad). Default 780 (Section 5).
    pub sigma1: f64,
    /// Viscous coefficient σ2 (N·m·s/rad). Default 30 (Section 5).
    pub sigma2: f64,
    /// Coulomb level F_c > 0 (N·m). Default 25 (Table 1, Environment 1, first segment).
    pub fc: f64,
    /// Static level F_s ≥ F_c (N·m). Default 30.
    pub fs: f64,
    /// Stribeck velocity v_s (rad/s). Default 0.03 (Section 5).
    pub vs: f64,
}

impl Default for LuGre {
    fn default() -> Self {
        Self {
            sigma0: 39_000.0,
            sigma1: 780.0,
            sigma2: 30.0,
            fc: 25.0,
            fs: 30.0,
            vs: 0.03,
        }
    }
}

impl LuGre {
    /// LuGre friction with levels `fc`, `fs` and the Section 5 σ0, σ1, σ2, v_s.
    pub fn new(fc: f64, fs: f64) -> Self {
        Self {
            fc,
            fs,
            ..Self::default()
        }
    }

    /// Stribeck level G(v) = σ0 g(v) = F_c + (F_s − F_c) e^{−(v/v_s)²} (Eq. 6).
    #[inline]
    pub fn level(&self, v: f64) -> f64 {
        self.level_from((-self.stribeck_exponent(v)).exp())
    }

    /// r² = (v/v_s)², the Stribeck exponent.
    #[inline]
    fn stribeck_exponent(&self, v: f64) -> f64 {
        // 1/v_s does not depend on v: off the step's critical path, where v / v_s would be.
        let r = v * self.vs.recip();
        r * r
    }

    /// G(v) from the Stribeck exponential e^{−(v/v_s)²}.
    #[inline]
    fn level_from(&self, exp: f64) -> f64 {
        self.fc + (self.fs - self.fc) * exp
    }

    /// G(v) at a stage velocity near the `anchor`'s ([`StageAnchor::scaled_exp_near`]).
    #[inline]
    fn level_near(&self, v: f64, anchor: &StageAnchor) -> f64 {
        self.fc + anchor.scaled_exp_near(self.fs - self.fc, self.stribeck_exponent(v))
    }

    /// ż = v − a(v)·z and τ = σ0 z + σ1 ż + σ2 v at the level G(v), a(v) = σ0|v|/G(v). Both
    /// come from a(v)·z = σ0|v|z/G, and τ is summed as (σ0 z + (σ1 + σ2) v) − σ1·a(v)·z: the
    /// division of the level is then two steps from τ instead of five (it ends an RK stage's
    /// chain of dependent operations).
    #[inline]
    fn torque_and_derivative_with_level(&self, v: f64, z: f64, level: f64) -> (f64, FrictionState) {
        let decay = self.sigma0 * v.abs() * z / level;
        let free = self.sigma0 * z + (self.sigma1 + self.sigma2) * v;
        (free - self.sigma1 * decay, [v - decay])
    }

    /// Bristle decay rate a(v) = σ0 |v| / G(v), from `level` = G(v).
    #[inline]
    fn rate(&self, v: f64, level: f64) -> f64 {
        self.sigma0 * v.abs() / level
    }

    /// The bristle advanced over `dt` from `z0` at the level G(v), and τ there.
    #[inline]
    fn advance_and_torque_with_level(
        &self,
        v: f64,
        z0: f64,
        dt: f64,
        level: f64,
    ) -> (FrictionState, f64) {
        let z = bristle_advance(z0, v, self.rate(v, level), dt);
        ([z], self.torque_with_level(v, z, level))
    }

    #[inline]
    fn torque_with_level(&self, v: f64, z: f64, level: f64) -> f64 {
        self.torque_and_derivative_with_level(v, z, level).0
    }

    /// Rejects a non-positive σ0, v_s or F_c, negative σ1/σ2, `fs < fc`, non-finite numbers.
    pub fn validate(&self, field: &str) -> Result<(), FieldError> {
        positive(&format!("{field}.sigma0"), self.sigma0)?;
        non_negative(&format!("{field}.sigma1"), self.sigma1)?;
        non_negative(&format!("{field}.sigma2"), self.sigma2)?;
        // F_c > 0 keeps G(v) > 0 at all speeds (ż divides by it).
        positive(&format!("{field}.fc"), self.fc)?;
        positive(&format!("{field}.fs"), self.fs)?;
        static_not_below_coulomb(field, self.fs, self.fc)?;
        positive(&format!("{field}.vs"), self.vs)?;
        Ok(())
    }
}

impl FrictionModel for LuGre {
    fn state_dim(&self) -> usize {
        1
    }
    fn state_names(&self) -> &'static [&'static str] {
        &["z"]
    }
    #[inline]
    fn torque(&self, v: f64, state: &FrictionState) -> f64 {
        self.torque_with_level(v, state[0], self.level(v))
    }
    #[inline]
    fn state_derivative(&self, v: f64, state: &FrictionState) -> FrictionState {
        self.torque_and_derivative_with_level(v, state[0], self.level(v))
            .1
    }
    #[inline]
    fn advance_state(&self, v: f64, state: &mut FrictionState, dt: f64) {
        state[0] = bristle_advance(state[0], v, self.rate(v, self.level(v)), dt);
    }
    #[inline]
    fn torque_and_derivative(&self, v: f64, state: &FrictionState) -> (f64, FrictionState) {
        self.torque_and_derivative_with_level(v, state[0], self.level(v))
    }
    #[inline]
    fn advance_and_torque(&self, v: f64, state0: &FrictionState, dt: f64) -> (FrictionState, f64) {
        self.advance_and_torque_with_level(v, state0[0], dt, self.level(v))
    }
    #[inline]
    fn torque_and_derivative_anchored(
        &self,
        v: f64,
        state: &FrictionState,
    ) -> (f64, FrictionState, StageAnchor) {
        let (anchor, exp) = StageAnchor::at(self.stribeck_exponent(v));
        let (torque, derivative) =
            self.torque_and_derivative_with_level(v, state[0], self.level_from(exp));
        (torque, derivative, anchor)
    }
    #[inline]
    fn torque_and_derivative_near(
        &self,
        v: f64,
        state: &FrictionState,
        anchor: &StageAnchor,
    ) -> (f64, FrictionState) {
        self.torque_and_derivative_with_level(v, state[0], self.level_near(v, anchor))
    }
    #[inline]
    fn advance_and_torque_near(
        &self,
        v: f64,
        state0: &FrictionState,
        dt: f64,
        anchor: &StageAnchor,
    ) -> (FrictionState, f64) {
        self.advance_and_torque_with_level(v, state0[0], dt, self.level_near(v, anchor))
    }
    fn steady_state_torque(&self, v: f64) -> f64 {
        self.level(v) * sign0(v) + self.sigma2 * v
    }
    fn steady_state(&self, v: f64) -> FrictionState {
        [self.level(v) * sign0(v) / self.sigma0]
    }
    fn stiffness(&self) -> FrictionStiffness {
        FrictionStiffness {
            damping: self.sigma1 + self.sigma2,
            spring: self.sigma0,
        }
    }
    fn bristle_rate_per_velocity(&self) -> f64 {
        // G(v) ≥ F_c.
        self.sigma0 / self.fc
    }
}
