//! The friction-model trait and what every model shares: the caller-owned state vector, the
//! stiffness bounds, the F_s ≥ F_c check and the sign with sign(0) = 0.

use sbw_config::FieldError;

/// Largest number of internal states any friction model here has (LuGre and Dahl: the bristle `z`).
pub const MAX_FRICTION_STATES: usize = 1;

/// Internal state vector of a friction model; a model uses the first [`FrictionModel::state_dim`]
/// entries and leaves the others untouched.
pub type FrictionState = [f64; MAX_FRICTION_STATES];

/// Bounds on how stiff a friction model can make the mechanics, used to pick safe substeps.
///
/// `damping` bounds ∂τ_fric/∂v (N·m·s/rad), `spring` bounds the pre-sliding stiffness ∂τ_fric/∂δ
/// (N·m/rad). For LuGre these are the pre-sliding values σ1 + σ2 and σ0; the bristle rate
/// σ0|v|/g(v) is *not* included, since it is the stiff-safe integrator's job.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FrictionStiffness {
    /// Upper bound of ∂τ_fric/∂v.
    pub damping: f64,
    /// Upper bound of the pre-sliding stiffness.
    pub spring: f64,
}

/// The Stribeck exponential e^{−r²} (r = v/v_s) at the velocity a substep starts from, for the
/// substep's later Runge–Kutta stages. Their velocities differ from it by about |v̇|·h, so their
/// exponentials follow from this one by a short series instead of a call to `exp` each, which
/// would sit on the step's critical path (each stage's velocity needs the previous stage's torque).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StageAnchor {
    r2: f64,
    exp: f64,
}

impl StageAnchor {
    /// No anchor: [`Self::scaled_exp_near`] calls `exp` every time.
    pub const NONE: Self = Self {
        r2: f64::NAN,
        exp: f64::NAN,
    };

    /// Largest |r² − r0²| for the series: its remainder, |r² − r0²|⁵/120, stays below 1e-17.
    const REACH: f64 = 1e-3;

    /// The anchor at r², with e^{−r²} (returned too).
    #[inline]
    pub fn at(r2: f64) -> (Self, f64) {
        let exp = (-r2).exp();
        (Self { r2, exp }, exp)
    }

    /// c·e^{−r²}: c·e^{−r0²} (the same for every stage of a substep, so off each stage's chain)
    /// times e^{r0² − r²} by its Taylor series to degree 4 when |r² − r0²| ≤ 1e-3 (within two
    /// ulp of `exp`), else c·`exp`.
    #[inline]
    pub fn scaled_exp_near(&self, c: f64, r2: f64) -> f64 {
        let d = self.r2 - r2;
        if d.abs() <= Self::REACH {
            // Estrin's scheme: half the dependent steps of Horner's.
            let d2 = d * d;
            (c * self.exp) * ((1.0 + d) + d2 * ((0.5 + d * (1.0 / 6.0)) + d2 * (1.0 / 24.0)))
        } else {
            c * (-r2).exp()
        }
    }
}

/// A friction model: torque, internal-state derivative and a stiff-safe state update.
pub trait FrictionModel {
    /// Number of internal states this model uses (0 for static maps, 1 for LuGre and Dahl).
    fn state_dim(&self) -> usize;

    /// Names of the internal states, for recorders (`["z"]` for bristle models).
    fn state_names(&self) -> &'static [&'static str];

    /// Friction torque τ_fric at velocity `v` (rad/s) and internal state `state`.
    fn torque(&self, v: f64, state: &FrictionState) -> f64;

    /// Time derivative of the internal state at velocity `v`.
    fn state_derivative(&self, v: f64, state: &FrictionState) -> FrictionState;

    /// Advances the internal state over `dt` with `v` held constant, stably for any `dt`.
    ///
    /// For the bristle models ż = v − a(v) z is linear in z at constant v, so this is the exact
    /// exponential solution; it never overshoots the steady state, whatever a·dt is.
    fn advance_state(&self, v: f64, state: &mut FrictionState, dt: f64);

    /// [`Self::torque`] and [`Self::state_derivative`] together (models share work between them).
    fn torque_and_derivative(&self, v: f64, state: &FrictionState) -> (f64, FrictionState) {
        (self.torque(v, state), self.state_derivative(v, state))
    }

    /// [`Self::torque_and_derivative`] at the velocity `v` a substep starts from, and the
    /// [`StageAnchor`] its later stages share. Models without a Stribeck exponential return
    /// [`StageAnchor::NONE`].
    fn torque_and_derivative_anchored(
        &self,
        v: f64,
        state: &FrictionState,
    ) -> (f64, FrictionState, StageAnchor) {
        let (torque, derivative) = self.torque_and_derivative(v, state);
        (torque, derivative, StageAnchor::NONE)
    }

    /// [`Self::torque_and_derivative`] at a later stage's velocity `v`, near the `anchor`'s.
    fn torque_and_derivative_near(
        &self,
        v: f64,
        state: &FrictionState,
        _anchor: &StageAnchor,
    ) -> (f64, FrictionState) {
        self.torque_and_derivative(v, state)
    }

    /// [`Self::advance_and_torque`] at a later stage's velocity `v`, near the `anchor`'s.
    fn advance_and_torque_near(
        &self,
        v: f64,
        state0: &FrictionState,
        dt: f64,
        _anchor: &StageAnchor,
    ) -> (FrictionState, f64) {
        self.advance_and_torque(v, state0, dt)
    }

    /// [`Self::advance_state`] from `state0`, then [`Self::torque`] at the advanced state.
    /// Models override it to share work (the Stribeck level) between the two.
    fn advance_and_torque(&self, v: f64, state0: &FrictionState, dt: f64) -> (FrictionState, f64) {
        let mut s = *state0;
        self.advance_state(v, &mut s, dt);
        (s, self.torque(v, &s))
    }

    /// Torque in steady sliding at constant `v` (internal state at its equilibrium): the model's
    /// static friction curve.
    fn steady_state_torque(&self, v: f64) -> f64;

    /// Internal state in steady sliding at constant `v`.
    fn steady_state(&self, v: f64) -> FrictionState;

    /// Stiffness bounds, see [`FrictionStiffness`].
    fn stiffness(&self) -> FrictionStiffness;

    /// Upper bound of the bristle decay rate per unit speed, max over v of a(v)/|v|
    /// (σ0/F_c for LuGre and Dahl, 0 without state). [`crate::Integrator::Hybrid`] uses it.
    fn bristle_rate_per_velocity(&self) -> f64 {
        0.0
    }
}

/// F_s ≥ F_c: the break-away level is never below the sliding one (Stribeck, LuGre).
pub(crate) fn static_not_below_coulomb(field: &str, fs: f64, fc: f64) -> Result<(), FieldError> {
    sbw_config::require(
        fs >= fc,
        &format!("{field}.fs"),
        fs,
        format!("must not be below fc = {fc}"),
    )
}

/// sign(v) with sign(0) = 0 (the steady-state maps are odd and vanish at rest).
#[inline]
pub(crate) fn sign0(v: f64) -> f64 {
    if v > 0.0 {
        1.0
    } else if v < 0.0 {
        -1.0
    } else {
        0.0
    }
}
