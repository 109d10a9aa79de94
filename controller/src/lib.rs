//! Interval type-2 fuzzy systems and the steering controllers of the paper
//! ("Observer-based interval type-2 fuzzy friction modeling and compensation control for
//! steer-by-wire system"), plus the baselines it compares against and a PID.
//!
//! Every controller implements [`Controller`]: a discrete-time law with period `Ts` whose
//! input is the measured steering angle and the reference (δ_d, δ̇_d, δ̈_d) and whose output
//! is the motor torque τ_sm plus [`Diagnostics`] for telemetry. Control steps are pure and
//! allocation-free; everything that needs memory is allocated when a controller is built.
//!
//! Configurations are checked when a controller is built; a refused field comes back as an
//! [`sbw_config::FieldError`] whose path is relative to the controller's own section (`ts`,
//! `rule_base.inputs[0].sets[2].upper.sigma`), for the caller to place with
//! [`sbw_config::FieldError::within`].
//!
//! This crate never depends on the plant (its tests may).

// Fuzzy systems, observer and adaptive fuzzy controllers (AIT2FLSC, AT1FLSC): module list below.
// -- fuzzy-core modules --
pub mod ait2fls;
pub mod design;
pub mod fuzzy;
pub mod nussbaum;
pub mod observer;

// Baselines, filters, references and metrics: module list below.
// -- baseline modules --
pub mod kalman;
pub mod metrics;
pub mod nastsm;
pub mod pid;
pub mod reference;

use serde::{Deserialize, Serialize};

/// The reference trajectory at one instant: δ_d and its first two time derivatives.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Reference {
    /// δ_d, desired front-wheel steering angle (rad).
    pub delta_d: f64,
    /// δ̇_d (rad/s).
    pub delta_d_dot: f64,
    /// δ̈_d (rad/s²), used by the feed-forward term of Eq. 26.
    pub delta_d_ddot: f64,
}

/// What a controller sees at sample k (time t_k = k·Ts).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ControlInput {
    /// Time of the sample t_k (s).
    pub t: f64,
    /// Measured front-wheel steering angle δ_f (rad), after any sensor model.
    pub delta: f64,
    /// Reference at t_k.
    pub reference: Reference,
    /// Measured angular rate δ̇_f (rad/s) where a rate sensor exists. The observer-based
    /// controllers ignore it (the paper's point is that they do not need it).
    pub rate: Option<f64>,
    /// The true friction torque τ_fric (N·m), only where a simulation offers it. Only the
    /// model-based NASTSM reading uses it (Eq. 59 assumes the friction torque is known);
    /// a real bench never provides it.
    pub friction_torque: Option<f64>,
}

/// Internal signals of one control step, for telemetry, CSV export and plots.
/// Fields that a controller does not have stay at 0.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Diagnostics {
    /// Tracking error e = δ_f − δ_d (rad).
    pub e: f64,
    /// Observer state ê = [ê1, ê2] (Eq. 22).
    pub e_hat: [f64; 2],
    /// Observation output error ỹ = e − ê1.
    pub y_tilde: f64,
    /// τ_c of Eq. 26 (N·m).
    pub tau_c: f64,
    /// τ_r of Eq. 35 (N·m).
    pub tau_r: f64,
    /// Fuzzy estimate of the lumped friction τ̂_Δfric (Eq. 24).
    pub tau_fric_hat: f64,
    /// Nussbaum argument ζ (Eq. 36).
    pub zeta: f64,
    /// Nussbaum gain N(ζ).
    pub nussbaum: f64,
    /// ϖ̂, estimate of the modelling-error bound (Eq. 38).
    pub varpi_hat: f64,
    /// σ of Eq. 39.
    pub sigma: f64,
    /// ‖Θ‖.
    pub theta_norm: f64,
    /// True when the projection of Eq. 40 acted in this step.
    pub projection_active: bool,
    /// True when the torque command was clipped by the controller's own output limit.
    pub saturated: bool,
    /// True when the law's arithmetic left the finite numbers (an input far outside anything
    /// physical): its torque was not finite, τ_sm is 0, and its state is not to be trusted. A
    /// node stops using the law (SafeStop, Fault); a simulation at least runs on.
    #[serde(default)]
    pub diverged: bool,
}

/// The result of one control step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ControlOutput {
    /// Motor torque command τ_sm (N·m), held over [t_k, t_k + Ts).
    pub tau_sm: f64,
    /// Internal signals.
    pub diagnostics: Diagnostics,
}

/// A discrete-time steering controller with period `Ts`.
pub trait Controller: Send + std::fmt::Debug {
    /// Short name used on the command line and in reports (`ait2fls`, `at1fls`, `nastsm`, `pid`).
    fn name(&self) -> &'static str;
    /// Control period Ts (s).
    fn period(&self) -> f64;
    /// One control step at sample k: consume the measurement, return the torque to hold
    /// until the next sample. Must not allocate, log or block.
    fn step(&mut self, input: &ControlInput) -> ControlOutput;
    /// Back to the initial state of the configuration.
    fn reset(&mut self);
    /// Adaptive consequent parameters Θ (Eq. 16); empty for controllers without them.
    fn theta(&self) -> &[f64] {
        &[]
    }
    /// Whether [`Self::step`] reads [`ControlInput::friction_torque`]; a simulation computes
    /// the true friction torque every step only for a law that does.
    fn uses_friction_torque(&self) -> bool {
        false
    }
}

/// A boxed controller is a controller, so wrappers such as [`kalman::Filtered`] can hold a
/// law chosen at run time.
impl Controller for Box<dyn Controller> {
    fn name(&self) -> &'static str {
        (**self).name()
    }
    fn period(&self) -> f64 {
        (**self).period()
    }
    #[inline]
    fn step(&mut self, input: &ControlInput) -> ControlOutput {
        (**self).step(input)
    }
    fn reset(&mut self) {
        (**self).reset();
    }
    fn theta(&self) -> &[f64] {
        (**self).theta()
    }
    fn uses_friction_torque(&self) -> bool {
        (**self).uses_friction_torque()
    }
}
