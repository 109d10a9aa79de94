//! The in-process closed loop: plant, reference generator and controller, and the one per-step
//! sequence that moves values between them.
//!
//! [`LoopCore`] owns the three objects; each control step k (t_k = k·Ts) is
//!
//! 1. [`LoopCore::sample`]: the rig side reads the sensor and the reference generator gives
//!    δ_d(t_k) → `(Measurement, Reference)`;
//! 2. [`LoopCore::control`]: the controller turns them into τ_sm (and diagnostics);
//! 3. [`Scorer::record`](crate::Scorer::record): metrics on the *true* tracking error e = δ_f(t_k) − δ_d(t_k) and the
//!    time series, from the plant's true state, the reference and the controller output;
//! 4. [`LoopCore::apply`]: the plant integrates [t_k, t_k+1) holding τ_sm (zero-order hold),
//!    then the divergence check.
//!
//! After the last step the final state at t_N is recorded once more (so the windows of Tables
//! 2-3, [0, 30] … (150, 180], include t = 180 s). The process-per-node deployment calls the
//! same four functions with the same values in the same order, so its metrics equal these bit
//! for bit. No allocation happens inside a step (the recorder preallocates its rows).

use sbw_controller::reference::ReferenceGenerator;
use sbw_controller::{ControlInput, ControlOutput, Controller, Reference};
use sbw_plant::{Plant, PlantConfig};
use serde::Serialize;

use crate::controllers::{ControllerKind, DynController};
use crate::scenario::{DivergenceConfig, Scenario};
use sbw_config::FieldError;

/// What the rig side publishes at sample k.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Measurement {
    /// Sample index k.
    pub k: u64,
    /// t_k = k·Ts (s), computed as `k as f64 * ts` on both sides of a bus.
    pub t: f64,
    /// Measured angle (sensor model applied), rad.
    pub delta: f64,
    /// True friction torque τ_fric (N·m): the simulation offers it (Eq. 59's NASTSM uses it);
    /// `None` where the in-process loop's law does not read it.
    pub friction_torque: Option<f64>,
}

/// Why a run was stopped.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Divergence {
    /// Step at which it was detected (after applying the command of step k).
    pub k: u64,
    /// Time (s) of the state that failed the check, t_{k+1}.
    pub t: f64,
    /// What failed.
    pub reason: String,
}

/// The plant with the scenario's seed folded into the sensor's noise stream.
pub fn build_plant(scenario: &Scenario) -> Result<Plant, FieldError> {
    let mut config: PlantConfig = scenario.plant.clone();
    config.sensor.seed = config.sensor.seed.wrapping_add(scenario.seed);
    Plant::new(config).map_err(|e| e.within("plant"))
}

/// The rig half of the loop: the plant and the reference it is scored against (steps 1 and 4).
#[derive(Debug)]
pub struct PlantCore {
    ts: f64,
    steps: u64,
    /// The plant.
    pub plant: Plant,
    /// δ_d(t).
    pub reference: ReferenceGenerator,
    divergence: DivergenceConfig,
}

impl PlantCore {
    /// The plant and reference of a validated scenario.
    pub fn new(scenario: &Scenario) -> Result<Self, FieldError> {
        Ok(Self {
            ts: scenario.ts,
            steps: scenario.steps(),
            plant: build_plant(scenario)?,
            reference: build_reference(scenario)?,
            divergence: scenario.divergence.clone(),
        })
    }

    /// Control period Ts (s).
    pub fn ts(&self) -> f64 {
        self.ts
    }

    /// Number of control steps N of the scenario.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// t_k = k·Ts (the one formula every side uses).
    #[inline]
    pub fn time_of(&self, k: u64) -> f64 {
        k as f64 * self.ts
    }

    /// Step 1: the measurement the rig side publishes at sample k and the reference at t_k.
    #[inline]
    pub fn sample(&self, k: u64) -> (Measurement, Reference) {
        self.sample_with(k, true)
    }

    /// [`Self::sample`], with the friction torque only if `friction` (it costs an `exp`).
    #[inline]
    pub fn sample_with(&self, k: u64, friction: bool) -> (Measurement, Reference) {
        let t = self.time_of(k);
        let m = Measurement {
            k,
            t,
            delta: self.plant.measure(),
            friction_torque: friction.then(|| self.plant.friction_torque()),
        };
        (m, self.reference.sample(t))
    }

    /// Step 4: the plant advances one period holding `tau_sm`; then the divergence check.
    #[inline]
    pub fn apply(&mut self, k: u64, tau_sm: f64) -> Result<(), Divergence> {
        if !tau_sm.is_finite() {
            return Err(Divergence {
                k,
                t: self.time_of(k),
                reason: format!("the controller commanded a non-finite torque ({tau_sm})"),
            });
        }
        self.plant.step(tau_sm, self.ts);
        check_divergence(&self.plant, &self.divergence, k, self.time_of(k + 1))
    }
}

/// The control half of the loop: the law and its reference generator (step 2).
#[derive(Debug)]
pub struct ControlCore {
    ts: f64,
    /// δ_d(t), sampled at t_k.
    pub reference: ReferenceGenerator,
    /// The control law.
    pub controller: DynController,
}

impl ControlCore {
    /// The controller `kind` of a validated scenario and its reference.
    pub fn new(scenario: &Scenario, kind: ControllerKind) -> Result<Self, FieldError> {
        Ok(Self {
            ts: scenario.ts,
            reference: build_reference(scenario)?,
            controller: scenario.controller.build(kind, scenario.ts)?,
        })
    }

    /// Control period Ts (s).
    pub fn ts(&self) -> f64 {
        self.ts
    }

    /// t_k = k·Ts (the one formula every side uses).
    #[inline]
    pub fn time_of(&self, k: u64) -> f64 {
        k as f64 * self.ts
    }

    /// Step 2: the control law.
    #[inline]
    pub fn control(&mut self, m: &Measurement, r: &Reference) -> ControlOutput {
        self.controller.step(&control_input(m, r))
    }
}

/// Both halves, for the in-process loop of `sbw sim`.
#[derive(Debug)]
pub struct LoopCore {
    /// Plant and reference (steps 1 and 4).
    pub rig: PlantCore,
    /// The law (step 2).
    pub law: ControlCore,
    /// Whether the law reads the true friction torque.
    friction: bool,
}

impl LoopCore {
    /// Builds both halves from a validated scenario.
    pub fn new(scenario: &Scenario, kind: ControllerKind) -> Result<Self, FieldError> {
        let law = ControlCore::new(scenario, kind)?;
        Ok(Self {
            rig: PlantCore::new(scenario)?,
            friction: law.controller.uses_friction_torque(),
            law,
        })
    }

    /// Number of control steps N of the scenario.
    pub fn steps(&self) -> u64 {
        self.rig.steps()
    }

    /// Step 1 ([`PlantCore::sample`]; the friction torque only for a law that reads it).
    #[inline]
    pub fn sample(&self, k: u64) -> (Measurement, Reference) {
        self.rig.sample_with(k, self.friction)
    }

    /// Step 2 ([`ControlCore::control`]).
    #[inline]
    pub fn control(&mut self, m: &Measurement, r: &Reference) -> ControlOutput {
        self.law.control(m, r)
    }

    /// Step 4 ([`PlantCore::apply`]).
    #[inline]
    pub fn apply(&mut self, k: u64, tau_sm: f64) -> Result<(), Divergence> {
        self.rig.apply(k, tau_sm)
    }
}

fn build_reference(scenario: &Scenario) -> Result<ReferenceGenerator, FieldError> {
    scenario.reference_generator()
}

/// The controller's input from a measurement and a reference (the observer-based controllers
/// get no rate).
#[inline]
pub fn control_input(m: &Measurement, r: &Reference) -> ControlInput {
    ControlInput {
        t: m.t,
        delta: m.delta,
        reference: *r,
        rate: None,
        friction_torque: m.friction_torque,
    }
}

/// Non-finite state, |δ_f| or |δ̇_f| beyond the configured bounds.
#[inline]
pub fn check_divergence(
    plant: &Plant,
    cfg: &DivergenceConfig,
    k: u64,
    t: f64,
) -> Result<(), Divergence> {
    let (a, v) = (plant.angle(), plant.rate());
    if a.is_finite() && v.is_finite() && a.abs() <= cfg.max_angle && v.abs() <= cfg.max_rate {
        return Ok(());
    }
    let reason = if !a.is_finite() || !v.is_finite() {
        format!("non-finite state (δ_f = {a}, δ̇_f = {v})")
    } else if a.abs() > cfg.max_angle {
        format!(
            "|δ_f| = {:.4} rad exceeds divergence.max_angle = {}",
            a.abs(),
            cfg.max_angle
        )
    } else {
        format!(
            "|δ̇_f| = {:.4} rad/s exceeds divergence.max_rate = {}",
            v.abs(),
            cfg.max_rate
        )
    };
    Err(Divergence { k, t, reason })
}
