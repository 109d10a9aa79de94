//! The steer-by-wire plant of Eq. 5 with its actuator, sensor and friction schedule.

use serde::{Deserialize, Serialize};

use crate::error::PlantConfigError;
use crate::friction::{Friction, FrictionModel, FrictionState, MAX_FRICTION_STATES, with_model};
use crate::integrate::{Integrator, MechState, Mechanics};
use crate::params::{ActuatorConfig, PlantParams};
use crate::schedule::FrictionSchedule;
use crate::sensor::{Sensor, SensorConfig};

/// How one control period is integrated.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct IntegratorConfig {
    /// Integration method. Default: the stiff-safe [`Integrator::Rk4ExponentialBristle`].
    pub method: Integrator,
    /// Fixed number of substeps per control period. Default: none, i.e. the fewest substeps with
    /// h ≤ `max_substep`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub substeps: Option<u32>,
    /// Largest substep when `substeps` is not given (s). Default 1e-4.
    pub max_substep: f64,
    /// Add substeps so that h·λ ≤ 1 for the active segment, with λ a bound on the mechanics'
    /// stiffness (viscous and smoothed-sign slopes, pre-sliding spring). It only acts when the
    /// friction is stiffer than Section 5's (e.g. Table 4's 200 N·m Coulomb, where explicit RK4 at
    /// 1e-4 s would chatter); it never includes LuGre's bristle rate, which the stiff-safe method
    /// handles. Default true.
    pub stiffness_guard: bool,
}

impl Default for IntegratorConfig {
    fn default() -> Self {
        Self {
            method: Integrator::default(),
            substeps: None,
            max_substep: 1e-4,
            stiffness_guard: true,
        }
    }
}

impl IntegratorConfig {
    /// Rejects zero substeps and a non-positive or non-finite `max_substep`.
    pub fn validate(&self, field: &str) -> Result<(), PlantConfigError> {
        if self.substeps == Some(0) {
            return Err(PlantConfigError::ZeroCount {
                field: format!("{field}.substeps"),
                value: 0,
            });
        }
        PlantConfigError::check_positive(&format!("{field}.max_substep"), self.max_substep)
    }
}

/// Initial state at t = 0. Default: everything at rest, δ(0) = 0 as in Section 5.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InitialState {
    /// δ_f(0) (rad).
    pub angle: f64,
    /// δ̇_f(0) (rad/s).
    pub rate: f64,
    /// Bristle deflection z(0) (rad).
    pub bristle: f64,
    /// Motor torque τ_sm(0) (N·m), the lag's initial output.
    pub actuator_torque: f64,
}

impl InitialState {
    /// Rejects non-finite numbers.
    pub fn validate(&self, field: &str) -> Result<(), PlantConfigError> {
        PlantConfigError::check_finite(&format!("{field}.angle"), self.angle)?;
        PlantConfigError::check_finite(&format!("{field}.rate"), self.rate)?;
        PlantConfigError::check_finite(&format!("{field}.bristle"), self.bristle)?;
        PlantConfigError::check_finite(&format!("{field}.actuator_torque"), self.actuator_torque)
    }
}

/// Everything that defines a [`Plant`]. Defaults: Section 5 with Table 1, Environment 1.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantConfig {
    /// Eq. 5 parameters.
    pub params: PlantParams,
    /// Torque limit and motor lag.
    pub actuator: ActuatorConfig,
    /// Angle sensor.
    pub sensor: SensorConfig,
    /// Friction schedule.
    pub friction: FrictionSchedule,
    /// Integration method and substeps.
    pub integrator: IntegratorConfig,
    /// State at t = 0.
    pub initial: InitialState,
}

impl PlantConfig {
    /// Checks every field; the error names the first bad field (TOML path) and its value.
    pub fn validate(&self) -> Result<(), PlantConfigError> {
        self.params.validate("params")?;
        self.actuator.validate("actuator")?;
        self.sensor.validate("sensor")?;
        self.friction.validate("friction")?;
        self.integrator.validate("integrator")?;
        self.initial.validate("initial")
    }
}

/// A copy of the plant's observable state, for recorders and telemetry.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct PlantSnapshot {
    /// Time t (s).
    pub time: f64,
    /// δ_f (rad).
    pub angle: f64,
    /// δ̇_f (rad/s).
    pub rate: f64,
    /// Friction state (bristle z).
    pub friction_state: FrictionState,
    /// τ_fric at the current state (N·m).
    pub friction_torque: f64,
    /// τ_sm applied by the actuator (N·m).
    pub actuator_torque: f64,
    /// Index of the active friction segment.
    pub segment: usize,
    /// Sensor reading (rad).
    pub measurement: f64,
}

/// Eq. 5 without friction, with the actuator: J_e δ̈ = k τ_sm(t) − B_e δ̇ − η tanh δ − τ_fric.
#[derive(Debug, Clone, Copy)]
struct SbwMechanics {
    inv_j_e: f64,
    k: f64,
    b_e: f64,
    eta: f64,
    /// Saturated command held over the control period.
    u: f64,
    /// Actuator output at `t0`.
    tau0: f64,
    t0: f64,
    /// 1/T of the motor lag, 0 without lag.
    inv_lag: f64,
}

impl SbwMechanics {
    #[inline]
    fn actuator_torque(&self, t: f64) -> f64 {
        if self.inv_lag > 0.0 {
            self.u + (self.tau0 - self.u) * (-(t - self.t0) * self.inv_lag).exp()
        } else {
            self.u
        }
    }
}

impl Mechanics for SbwMechanics {
    #[inline]
    fn inv_inertia(&self) -> f64 {
        self.inv_j_e
    }
    #[inline]
    fn force(&self, t: f64, x: f64, v: f64) -> f64 {
        self.k * self.actuator_torque(t) - self.b_e * v - self.eta * x.tanh()
    }
}

/// The steer-by-wire plant simulator.
///
/// ```
/// use sbw_plant::{Plant, PlantConfig};
/// let mut plant = Plant::new(PlantConfig::default()).unwrap();
/// for _ in 0..1000 {
///     let tau = 2.0 - 50.0 * plant.measure(); // any control law
///     plant.step(tau, 1e-4);
/// }
/// assert!((plant.time() - 0.1).abs() < 1e-12);
/// ```
#[derive(Debug, Clone)]
pub struct Plant {
    config: PlantConfig,
    method: Integrator,
    inv_j_e: f64,
    b_e: f64,
    inv_lag: f64,
    /// Start time of each segment, and its stiffness bound λ (1/s) for the substep guard.
    starts: Vec<f64>,
    stiffness: Vec<f64>,
    state: MechState,
    actuator_torque: f64,
    /// Time as a compensated (Kahan) sum, so 1.8 M steps of 1e-4 s land on 180 s.
    time: f64,
    time_carry: f64,
    /// Segment used by the most recent substep (0 before the first step).
    segment: usize,
    sensor: Sensor,
    /// Cache of the lag's per-substep decay e^{−h/T}.
    lag_h: f64,
    lag_decay: f64,
    rejected_commands: u64,
    ignored_steps: u64,
}

impl Plant {
    /// Validates `config` and builds the plant at its initial state (all allocation happens here).
    pub fn new(config: PlantConfig) -> Result<Self, PlantConfigError> {
        config.validate()?;
        let p = config.params;
        let j_e = p.j_e();
        let starts = config.friction.segments.iter().map(|s| s.start).collect();
        let stiffness = config
            .friction
            .segments
            .iter()
            .map(|s| {
                let st = s.friction.stiffness();
                (p.b_e() + st.damping) / j_e + ((p.eta + st.spring) / j_e).sqrt()
            })
            .collect();
        let sensor = Sensor::new(config.sensor, config.initial.angle);
        let mut plant = Self {
            method: config.integrator.method,
            inv_j_e: 1.0 / j_e,
            b_e: p.b_e(),
            inv_lag: config.actuator.lag_time_constant.map_or(0.0, |t| 1.0 / t),
            starts,
            stiffness,
            state: MechState::default(),
            actuator_torque: 0.0,
            time: 0.0,
            time_carry: 0.0,
            segment: 0,
            sensor,
            lag_h: f64::NAN,
            lag_decay: 0.0,
            rejected_commands: 0,
            ignored_steps: 0,
            config,
        };
        plant.reset();
        Ok(plant)
    }

    /// Back to the initial state at t = 0 (sensor noise stream restarted, counters cleared).
    pub fn reset(&mut self) {
        let init = self.config.initial;
        let mut z = [0.0; MAX_FRICTION_STATES];
        z[0] = init.bristle;
        self.state = MechState {
            x: init.angle,
            v: init.rate,
            z,
        };
        self.actuator_torque = if self.inv_lag > 0.0 {
            init.actuator_torque
        } else {
            0.0
        };
        self.time = 0.0;
        self.time_carry = 0.0;
        self.segment = 0;
        self.sensor.reset(init.angle);
        self.rejected_commands = 0;
        self.ignored_steps = 0;
    }

    /// Advances one control period `ts` (s) holding `tau_cmd` (N·m, motor side; zero-order hold).
    ///
    /// The period is split into [`Self::substeps_for`]`(ts)` equal substeps. A non-finite command is
    /// treated as 0 (the motor driver rejects it) and counted in [`Self::rejected_commands`]; a
    /// non-positive or non-finite `ts` leaves the plant untouched and is counted in
    /// [`Self::ignored_steps`]. No allocation.
    pub fn step(&mut self, tau_cmd: f64, ts: f64) {
        if !(ts.is_finite() && ts > 0.0) {
            self.ignored_steps += 1;
            return;
        }
        let cmd = if tau_cmd.is_finite() {
            tau_cmd
        } else {
            self.rejected_commands += 1;
            0.0
        };
        let u = self.config.actuator.saturate(cmd);
        let n = self.substeps_for(ts);
        let h = ts / f64::from(n);
        if self.inv_lag > 0.0 && h != self.lag_h {
            self.lag_h = h;
            self.lag_decay = (-h * self.inv_lag).exp();
        }
        let p = self.config.params;
        let t_start = self.time;
        for j in 0..n {
            let t0 = t_start + f64::from(j) * h;
            self.segment = self.segment_from(self.segment, t0 + 0.5 * h);
            let mech = SbwMechanics {
                inv_j_e: self.inv_j_e,
                k: p.k,
                b_e: self.b_e,
                eta: p.eta,
                u,
                tau0: self.actuator_torque,
                t0,
                inv_lag: self.inv_lag,
            };
            let friction = &self.config.friction.segments[self.segment].friction;
            let method = self.method;
            let state = &mut self.state;
            with_model!(friction, m => method.step(&mech, m, t0, h, state));
            self.actuator_torque = if self.inv_lag > 0.0 {
                u + (self.actuator_torque - u) * self.lag_decay
            } else {
                u
            };
        }
        // Kahan summation of the time.
        let y = ts - self.time_carry;
        let t = self.time + y;
        self.time_carry = (t - self.time) - y;
        self.time = t;
        self.sensor.update(self.time, self.state.x);
    }

    /// Number of substeps used for a control period `ts`: `substeps` if configured, otherwise the
    /// fewest with h ≤ `max_substep`; raised by the stiffness guard where enabled.
    pub fn substeps_for(&self, ts: f64) -> u32 {
        let ic = &self.config.integrator;
        let base = match ic.substeps {
            Some(n) => n,
            // The small slack keeps ts = max_substep from rounding up to two substeps.
            None => ((ts / ic.max_substep) * (1.0 - 1e-12)).ceil().max(1.0) as u32,
        };
        if !ic.stiffness_guard {
            return base;
        }
        let h = ts / f64::from(base);
        let first = self.segment_from(self.segment, self.time + 0.5 * h);
        let last = self.segment_from(first, self.time + ts - 0.5 * h);
        let lambda = self.stiffness[first..=last]
            .iter()
            .fold(0.0_f64, |a, &b| a.max(b));
        let guard = (ts * lambda).ceil().max(1.0);
        base.max(guard as u32)
    }

    /// Segment covering time `t`, searching forward from `from` ((t_i, t_{i+1}] convention).
    #[inline]
    fn segment_from(&self, from: usize, t: f64) -> usize {
        let mut i = from;
        while i + 1 < self.starts.len() && self.starts[i + 1] < t {
            i += 1;
        }
        i
    }

    /// Time t (s).
    #[inline]
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Front-wheel angle δ_f (rad).
    #[inline]
    pub fn angle(&self) -> f64 {
        self.state.x
    }

    /// Front-wheel rate δ̇_f (rad/s).
    #[inline]
    pub fn rate(&self) -> f64 {
        self.state.v
    }

    /// The full mechanical state (δ_f, δ̇_f, friction state).
    #[inline]
    pub fn mech_state(&self) -> &MechState {
        &self.state
    }

    /// Friction state vector (the bristle z; carried across schedule switches).
    #[inline]
    pub fn friction_state(&self) -> &FrictionState {
        &self.state.z
    }

    /// LuGre / Dahl bristle deflection z (rad). Frozen while a model without state is active.
    #[inline]
    pub fn bristle_state(&self) -> f64 {
        self.state.z[0]
    }

    /// Index of the active friction segment: the one used by the most recent substep (0 before
    /// the first step). With switch times on the step grid this is the segment covering
    /// [`Self::time`] under the (t_i, t_{i+1}] convention.
    #[inline]
    pub fn active_segment(&self) -> usize {
        self.segment
    }

    /// The active friction model.
    #[inline]
    pub fn active_friction(&self) -> &Friction {
        &self.config.friction.segments[self.segment].friction
    }

    /// τ_fric of the active model at the current state (N·m).
    #[inline]
    pub fn friction_torque(&self) -> f64 {
        self.active_friction().torque(self.state.v, &self.state.z)
    }

    /// Self-aligning torque τ_e = η tanh(δ_f) at the current state (N·m).
    #[inline]
    pub fn self_aligning_torque(&self) -> f64 {
        self.config.params.self_aligning_torque(self.state.x)
    }

    /// Motor torque τ_sm currently applied (after saturation and lag), N·m.
    #[inline]
    pub fn actuator_torque(&self) -> f64 {
        self.actuator_torque
    }

    /// The sensor reading (sensor model applied; held between sensor updates).
    #[inline]
    pub fn measure(&self) -> f64 {
        self.sensor.reading()
    }

    /// Everything observable, in one copy.
    pub fn snapshot(&self) -> PlantSnapshot {
        PlantSnapshot {
            time: self.time,
            angle: self.state.x,
            rate: self.state.v,
            friction_state: self.state.z,
            friction_torque: self.friction_torque(),
            actuator_torque: self.actuator_torque,
            segment: self.segment,
            measurement: self.measure(),
        }
    }

    /// Commands that were not finite and were replaced by 0 since the last reset.
    pub fn rejected_commands(&self) -> u64 {
        self.rejected_commands
    }

    /// Calls of [`Self::step`] with an unusable period since the last reset.
    pub fn ignored_steps(&self) -> u64 {
        self.ignored_steps
    }

    /// The configuration the plant was built from.
    pub fn config(&self) -> &PlantConfig {
        &self.config
    }

    /// Eq. 5 parameters.
    pub fn params(&self) -> &PlantParams {
        &self.config.params
    }
}
