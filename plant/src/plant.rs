//! The steer-by-wire plant of Eq. 5 with its actuator, sensor and friction schedule.

use serde::{Deserialize, Serialize};

use sbw_config::{FieldError, at_least, finite, positive};

use crate::friction::{Friction, FrictionModel, FrictionState, MAX_FRICTION_STATES, with_model};
use crate::integrate::{Integrator, MechState, Mechanics};
use crate::params::{ActuatorConfig, PlantParams};
use crate::schedule::FrictionSchedule;
use crate::sensor::{Sensor, SensorConfig};

/// How one control period is integrated.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct IntegratorConfig {
    /// Integration method. Default: [`Integrator::Hybrid`] (RK4, switching to the stiff-safe
    /// exponential bristle update per substep when a·h is not small).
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
    pub fn validate(&self, field: &str) -> Result<(), FieldError> {
        if let Some(n) = self.substeps {
            at_least(&format!("{field}.substeps"), n, 1)?;
        }
        positive(&format!("{field}.max_substep"), self.max_substep)?;
        Ok(())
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
    pub fn validate(&self, field: &str) -> Result<(), FieldError> {
        finite(&format!("{field}.angle"), self.angle)?;
        finite(&format!("{field}.rate"), self.rate)?;
        finite(&format!("{field}.bristle"), self.bristle)?;
        finite(&format!("{field}.actuator_torque"), self.actuator_torque)?;
        Ok(())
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
    pub fn validate(&self) -> Result<(), FieldError> {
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
    /// δ at the substep start and tanh of it, for the expansion in [`Self::tanh_near`].
    x0: f64,
    tanh_x0: f64,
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

impl SbwMechanics {
    /// tanh(x) by its Taylor expansion about the substep start x0 when |x − x0| ≤ 1e-3 (the RK
    /// stages move δ by |δ̇| h ≈ 1e-5 rad), else `tanh`. With T = tanh x0, s = 1 − T²:
    /// tanh(x0 + d) = T + s d (1 − T d + (T² − 1/3) d²) + O(d⁴), and |tanh⁗|/24 < 0.1, so the
    /// error is below 1e-13 (below 1e-18 at Section 5 steps). Saves three `tanh` per substep.
    #[inline]
    fn tanh_near(&self, x: f64) -> f64 {
        let d = x - self.x0;
        if d.abs() <= 1e-3 {
            let t = self.tanh_x0;
            let s = 1.0 - t * t;
            t + s * d * (1.0 - t * d + (t * t - 1.0 / 3.0) * d * d)
        } else {
            x.tanh()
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
        self.k * self.actuator_torque(t) - self.b_e * v - self.eta * self.tanh_near(x)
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
    /// (ts, base substeps, segment window, substeps) of the last [`Self::substeps_cached`].
    substep_cache: (f64, u32, (usize, usize), u32),
    rejected_commands: u64,
    ignored_steps: u64,
}

impl Plant {
    /// Validates `config` and builds the plant at its initial state (all allocation happens here).
    pub fn new(config: PlantConfig) -> Result<Self, FieldError> {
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
            substep_cache: (f64::NAN, 1, (0, 0), 1),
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
        let n = self.substeps_cached(ts);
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
                x0: self.state.x,
                tanh_x0: self.state.x.tanh(),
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
        let base = self.base_substeps(ts);
        match self.guarded_segments(ts, base) {
            Some((first, last)) => self.guarded(ts, base, first, last),
            None => base,
        }
    }

    /// [`Self::substeps_for`], remembered for the last period and segment window: the same
    /// period over the same segments needs the same substeps, and a run asks with one period.
    fn substeps_cached(&mut self, ts: f64) -> u32 {
        let (cached_ts, cached_base, window, n) = self.substep_cache;
        let base = if cached_ts == ts {
            cached_base
        } else {
            self.base_substeps(ts)
        };
        let Some(segments) = self.guarded_segments(ts, base) else {
            return base;
        };
        if cached_ts == ts && window == segments {
            return n;
        }
        let n = self.guarded(ts, base, segments.0, segments.1);
        self.substep_cache = (ts, base, segments, n);
        n
    }

    /// Substeps before the stiffness guard.
    fn base_substeps(&self, ts: f64) -> u32 {
        let ic = &self.config.integrator;
        match ic.substeps {
            Some(n) => n,
            // The small slack keeps ts = max_substep from rounding up to two substeps.
            None => ((ts / ic.max_substep) * (1.0 - 1e-12)).ceil().max(1.0) as u32,
        }
    }

    /// The first and last friction segment the period touches, where the stiffness guard is on.
    fn guarded_segments(&self, ts: f64, base: u32) -> Option<(usize, usize)> {
        if !self.config.integrator.stiffness_guard {
            return None;
        }
        let h = ts / f64::from(base);
        let first = self.segment_from(self.segment, self.time + 0.5 * h);
        Some((first, self.segment_from(first, self.time + ts - 0.5 * h)))
    }

    /// `base` raised to ts·λ for the stiffest of segments `first..=last`.
    fn guarded(&self, ts: f64, base: u32, first: usize, last: usize) -> u32 {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::friction::{Coulomb, LuGre, Viscous};
    use crate::schedule::{FrictionPreset, FrictionSegment};
    use proptest::prelude::*;

    const TS: f64 = 1e-4;

    fn frictionless() -> PlantConfig {
        PlantConfig {
            friction: FrictionSchedule::constant(Friction::Viscous(Viscous { sigma2: 0.0 })),
            ..Default::default()
        }
    }

    #[test]
    fn default_config_is_section_5_environment_1() {
        let c = PlantConfig::default();
        assert_eq!(c.params, PlantParams::default());
        assert_eq!(c.friction, FrictionPreset::Table1Environment1.schedule());
        assert!(c.sensor.is_ideal());
        assert_eq!(c.actuator, ActuatorConfig::default());
        assert_eq!(c.integrator.max_substep, 1e-4);
        let p = Plant::new(c).unwrap();
        assert_eq!(p.substeps_for(TS), 1);
        assert_eq!(p.substeps_for(1e-3), 10);
        assert_eq!(
            (p.time(), p.angle(), p.rate(), p.bristle_state()),
            (0.0, 0.0, 0.0, 0.0)
        );
    }

    #[test]
    fn settles_where_motor_torque_balances_self_aligning_torque() {
        // Eq. 5 at rest without friction: k τ = η tanh δ.
        let mut p = Plant::new(frictionless()).unwrap();
        for _ in 0..200_000 {
            p.step(20.0, TS);
        }
        let expected = (18.0 * 20.0 / 950.0_f64).atanh();
        assert!(
            (p.angle() - expected).abs() < 1e-9,
            "{} vs {expected}",
            p.angle()
        );
        assert!(p.rate().abs() < 1e-9);
        assert_eq!(p.measure(), p.angle());
    }

    #[test]
    fn matches_the_linearised_solution_for_a_small_step_input() {
        // For small δ, J_e δ̈ + B_e δ̇ + η δ = k τ: compare the early response with the linear ODE
        // integrated by hand at a much finer step.
        let tau = 1e-3;
        let mut p = Plant::new(frictionless()).unwrap();
        let pp = PlantParams::default();
        let (mut x, mut v) = (0.0_f64, 0.0_f64);
        let h = 1e-6;
        for _ in 0..1000 {
            p.step(tau, TS);
            for _ in 0..100 {
                let a = (pp.k * tau - pp.b_e() * v - pp.eta * x) / pp.j_e();
                v += h * a;
                x += h * v;
            }
        }
        assert!(
            (p.angle() - x).abs() < 1e-4 * x.abs(),
            "{} vs {x}",
            p.angle()
        );
    }

    #[test]
    fn friction_switches_at_the_table_times() {
        // Environment 2: Coulomb on [0, 30], Stribeck on (30, 60], LuGre on (60, 90], ...
        let cfg = PlantConfig {
            friction: FrictionPreset::Table1Environment2.schedule(),
            ..Default::default()
        };
        let mut p = Plant::new(cfg).unwrap();
        let mut seen = Vec::new();
        let mut last = p.active_segment();
        let mut k: u64 = 0;
        while k < 1_000_000 {
            p.step(100.0 * (0.4 * p.time()).sin(), TS);
            k += 1;
            if p.active_segment() != last {
                last = p.active_segment();
                seen.push(k);
            }
        }
        // Step k covers ((k-1) Ts, k Ts]: the first step in segment i is k = t_i / Ts + 1.
        assert_eq!(seen, [300_001, 600_001, 900_001]);
        assert_eq!(p.active_friction().name(), "lugre");
    }

    #[test]
    fn bristle_state_is_carried_through_a_static_segment() {
        let lugre = Friction::LuGre(LuGre::default());
        let seg = |start, friction| FrictionSegment { start, friction };
        let cfg = PlantConfig {
            friction: FrictionSchedule {
                segments: vec![
                    seg(0.0, lugre),
                    seg(0.5, Friction::Coulomb(Coulomb::new(25.0))),
                    seg(1.0, lugre),
                ],
                end: None,
            },
            ..Default::default()
        };
        let mut p = Plant::new(cfg).unwrap();
        let drive = |t: f64| 60.0 * (10.0 * t).sin();
        for _ in 0..5000 {
            p.step(drive(p.time()), TS);
        }
        let z_switch = p.bristle_state();
        assert!(
            z_switch.abs() > 1e-5,
            "the bristle must be loaded, z = {z_switch}"
        );
        for _ in 0..5000 {
            p.step(drive(p.time()), TS);
            assert_eq!(
                p.bristle_state(),
                z_switch,
                "frozen during the Coulomb segment"
            );
        }
        // The first LuGre step starts from the carried z: its result is the bristle update from
        // z_switch (within the velocity change over one step), far from the update from z = 0.
        let v = p.rate();
        let m = LuGre::default();
        let from = |z0: f64| {
            let mut z = [z0];
            m.advance_state(v, &mut z, TS);
            z[0]
        };
        p.step(drive(p.time()), TS);
        assert_eq!(p.active_segment(), 2);
        let z_after = p.bristle_state();
        let (carried, reset) = (from(z_switch), from(0.0));
        assert!(
            (z_after - carried).abs() < 0.05 * (carried - reset).abs(),
            "z after {z_after}, carried {carried}, reset {reset}"
        );
    }

    #[test]
    fn bristle_state_is_continuous_across_a_lugre_parameter_switch() {
        let mut p = Plant::new(PlantConfig::default()).unwrap();
        let (mut z_prev, mut v_prev) = (0.0, 0.0_f64);
        let mut z_at_switch = 0.0;
        for k in 1..=300_100u32 {
            let t = p.time();
            p.step(150.0 * (0.4 * t).sin() + 20.0 * (3.0 * t).cos(), TS);
            if (299_990..300_010).contains(&k) {
                // |ż| ≤ |v| (1 + F_s/F_c) for |z| ≤ F_s/σ0: no reset, no jump at t = 30 s.
                let bound = 1.01 * TS * v_prev.abs().max(p.rate().abs()) * (1.0 + 35.0 / 25.0);
                let dz = (p.bristle_state() - z_prev).abs();
                assert!(dz <= bound, "step {k}: dz {dz:e} > {bound:e}");
                if k == 300_000 {
                    z_at_switch = p.bristle_state();
                }
            }
            z_prev = p.bristle_state();
            v_prev = p.rate();
        }
        assert!(
            z_at_switch.abs() > 1e-5,
            "bristle loaded at the switch: {z_at_switch}"
        );
        assert_eq!(p.active_segment(), 1);
    }

    #[test]
    fn actuator_limit_and_lag() {
        let cfg = PlantConfig {
            actuator: ActuatorConfig {
                torque_limit: Some(5.0),
                lag_time_constant: Some(0.01),
            },
            ..frictionless()
        };
        let mut p = Plant::new(cfg).unwrap();
        p.step(100.0, TS);
        let expected = 5.0 * (1.0 - (-TS / 0.01_f64).exp());
        assert!((p.actuator_torque() - expected).abs() < 1e-12);
        for _ in 0..3000 {
            p.step(-100.0, TS);
        }
        assert!((p.actuator_torque() + 5.0).abs() < 1e-8);
        // Without lag the saturated command applies at once.
        let cfg = PlantConfig {
            actuator: ActuatorConfig {
                torque_limit: Some(5.0),
                lag_time_constant: None,
            },
            ..frictionless()
        };
        let mut p = Plant::new(cfg).unwrap();
        p.step(-7.0, TS);
        assert_eq!(p.actuator_torque(), -5.0);
    }

    #[test]
    fn lag_matches_an_exact_first_order_response_in_the_dynamics() {
        // A slower lag with more substeps must give the same angle as fewer: the lag is exact.
        let mk = |n| {
            let cfg = PlantConfig {
                actuator: ActuatorConfig {
                    torque_limit: None,
                    lag_time_constant: Some(0.05),
                },
                integrator: IntegratorConfig {
                    substeps: Some(n),
                    ..Default::default()
                },
                ..frictionless()
            };
            let mut p = Plant::new(cfg).unwrap();
            for _ in 0..1000 {
                p.step(30.0, 1e-3);
            }
            p.angle()
        };
        let (a, b) = (mk(10), mk(20));
        assert!((a - b).abs() < 1e-12, "{a} vs {b}");
    }

    #[test]
    fn bad_inputs_are_counted_not_propagated() {
        let mut p = Plant::new(PlantConfig::default()).unwrap();
        p.step(f64::NAN, TS);
        p.step(1.0, f64::NAN);
        p.step(1.0, -1.0);
        p.step(1.0, 0.0);
        assert_eq!(p.rejected_commands(), 1);
        assert_eq!(p.ignored_steps(), 3);
        assert!(p.angle().is_finite());
        assert!((p.time() - TS).abs() < 1e-18);
        p.reset();
        assert_eq!(
            (p.rejected_commands(), p.ignored_steps(), p.time()),
            (0, 0, 0.0)
        );
    }

    #[test]
    fn reset_reproduces_a_run_bit_for_bit() {
        let cfg = PlantConfig {
            sensor: SensorConfig {
                noise_std: 1e-3,
                quantization: 1e-4,
                update_rate: Some(2000.0),
                seed: 3,
                ..Default::default()
            },
            ..Default::default()
        };
        let mut p = Plant::new(cfg).unwrap();
        let run = |p: &mut Plant| {
            let mut out = Vec::new();
            for _ in 0..3000 {
                p.step(50.0 - 400.0 * p.measure(), TS);
                out.push(p.snapshot());
            }
            out
        };
        let a = run(&mut p);
        p.reset();
        let b = run(&mut p);
        assert_eq!(a, b);
        // Sample-and-hold at 2 kHz: the reading changes at most every 5th step.
        let changes = a
            .windows(2)
            .filter(|w| w[0].measurement != w[1].measurement)
            .count();
        assert!(changes <= 600 && changes > 500, "{changes}");
    }

    #[test]
    fn time_lands_on_the_grid_after_many_steps() {
        let mut p = Plant::new(frictionless()).unwrap();
        for _ in 0..1_800_000 {
            p.step(0.0, TS);
        }
        assert!((p.time() - 180.0).abs() < 1e-11, "{}", p.time());
    }

    #[test]
    fn stiffness_guard_adds_substeps_only_for_stiff_friction() {
        let p = Plant::new(PlantConfig {
            friction: FrictionPreset::Table1Environment2.schedule(),
            ..Default::default()
        })
        .unwrap();
        assert_eq!(
            p.substeps_for(TS),
            1,
            "Section 5 friction needs no extra substeps"
        );
        let mut p = Plant::new(PlantConfig {
            friction: FrictionPreset::Table4Case1.schedule(),
            ..Default::default()
        })
        .unwrap();
        assert_eq!(p.substeps_for(TS), 1);
        for _ in 0..1_000_000 {
            p.step(0.0, TS);
        }
        // Coulomb 200 N·m with width 1e-3: slope 2e5 / J_e ≈ 3.8e4 /s, so 4 substeps of 25 µs.
        assert_eq!(p.substeps_for(TS), 4);
        let unguarded = Plant::new(PlantConfig {
            friction: FrictionPreset::Table4Case1.schedule(),
            integrator: IntegratorConfig {
                stiffness_guard: false,
                ..Default::default()
            },
            ..Default::default()
        })
        .unwrap();
        assert_eq!(unguarded.substeps_for(TS), 1);
    }

    #[test]
    fn stiff_coulomb_is_smooth_with_the_guard() {
        // A 200 N·m Coulomb level (Table 4) with width 1e-3: hλ ≈ 3.8 at 1e-4 s. With the guard the
        // creeping velocity matches a 20-substep reference; without it RK4 chatters.
        let run = |guard: bool, substeps: Option<u32>| {
            let mut p = Plant::new(PlantConfig {
                friction: FrictionSchedule::constant(Friction::Coulomb(Coulomb::new(200.0))),
                integrator: IntegratorConfig {
                    stiffness_guard: guard,
                    substeps,
                    ..Default::default()
                },
                ..Default::default()
            })
            .unwrap();
            (0..20_000)
                .map(|_| {
                    p.step(5.0, TS);
                    p.rate()
                })
                .collect::<Vec<_>>()
        };
        let reference = run(false, Some(20));
        let err = |v: &[f64]| {
            v.iter()
                .zip(&reference)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max)
        };
        let (guarded, unguarded) = (err(&run(true, None)), err(&run(false, None)));
        assert!(guarded < 2e-6, "guarded {guarded}");
        assert!(unguarded > 100.0 * guarded, "unguarded {unguarded}");
    }

    #[test]
    fn new_rejects_invalid_configs_naming_the_field() {
        let mut c = PlantConfig::default();
        c.params.j_sm = -1.0;
        assert_eq!(
            Plant::new(c).unwrap_err().to_string(),
            "params.j_sm = -1: must be positive"
        );
        let mut c = PlantConfig::default();
        c.integrator.substeps = Some(0);
        assert_eq!(
            Plant::new(c).unwrap_err().to_string(),
            "integrator.substeps = 0: must be at least 1"
        );
        let mut c = PlantConfig::default();
        c.initial.rate = f64::NAN;
        assert_eq!(
            Plant::new(c).unwrap_err().to_string(),
            "initial.rate = NaN: must be a finite number"
        );
        let mut c = PlantConfig::default();
        c.friction.segments[4].start = 200.0;
        assert!(
            Plant::new(c)
                .unwrap_err()
                .to_string()
                .starts_with("friction.segments[5].start = 150")
        );
    }

    const EXAMPLE: &str = r#"
[params]
j_f = 3.8
k = 18
b_sm = 0.05
j_sm = 0.0045
eta = 950

[actuator]
torque_limit = 400.0
lag_time_constant = 0.002

[sensor]
noise_std = 1e-4
quantization = 1e-5
bias = 0.0
update_rate = 10000.0
seed = 42

[integrator]
method = "rk4_exponential_bristle"
max_substep = 1e-4
stiffness_guard = true

[initial]
angle = 0.0

[friction]
end = 180.0

[[friction.segments]]
start = 0.0
model = "coulomb"
fc = 35

[[friction.segments]]
start = 30.0
model = "stribeck"
fc = 37.0
fs = 42.0

[[friction.segments]]
start = 60.0
model = "lugre"
fc = 30.0
fs = 35.0
sigma0 = 39000.0
"#;

    #[test]
    fn toml_example_parses_and_round_trips() {
        let c: PlantConfig = toml::from_str(EXAMPLE).unwrap();
        c.validate().unwrap();
        assert_eq!(c.friction.segments.len(), 3);
        assert_eq!(
            c.friction.segments[0].friction,
            Friction::Coulomb(Coulomb::new(35.0))
        );
        assert_eq!(c.actuator.torque_limit, Some(400.0));
        let text = toml::to_string(&c).unwrap();
        let back: PlantConfig = toml::from_str(&text).unwrap();
        assert_eq!(back, c);
    }

    #[test]
    fn toml_defaults_presets_and_unknown_fields() {
        let c: PlantConfig = toml::from_str("").unwrap();
        assert_eq!(c, PlantConfig::default());
        let c: PlantConfig = toml::from_str("[friction]\npreset = \"table4_case2\"\n").unwrap();
        assert_eq!(c.friction, FrictionPreset::Table4Case2.schedule());
        let back: PlantConfig = toml::from_str(&toml::to_string(&c).unwrap()).unwrap();
        assert_eq!(back, c);
        for bad in [
            "[params]\nj_e = 5.0\n",
            "typo = 1\n",
            "[friction]\npreset = \"table9\"\n",
            "[friction]\n[[friction.segments]]\nstart = 0.0\nmodel = \"coulomb\"\nfs = 3.0\n",
            "[friction]\n[[friction.segments]]\nstart = 0.0\nmodel = \"karnopp\"\n",
            "[friction]\npreset = \"table4_case1\"\n[[friction.segments]]\nstart = 0.0\nmodel = \"viscous\"\n",
            "[friction]\nend = 3.0\n",
            "[integrator]\nmethod = \"euler\"\n",
        ] {
            assert!(
                toml::from_str::<PlantConfig>(bad).is_err(),
                "accepted: {bad}"
            );
        }
        let e = toml::from_str::<PlantConfig>("[friction]\nend = 3.0\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("exactly one of `preset` and `segments`"), "{e}");
    }

    proptest! {
        #[test]
        fn config_round_trips_through_toml(
            j_f in 0.1..10.0_f64, eta in 0.0..2000.0_f64, noise in 0.0..1e-2_f64,
            seed in any::<u64>(), starts in proptest::collection::vec(0.01..100.0_f64, 0..5),
            fc in 0.1..100.0_f64,
        ) {
            let mut starts = starts;
            starts.sort_by(f64::total_cmp);
            starts.dedup();
            let mut segments = vec![FrictionSegment { start: 0.0, friction: Friction::Dahl(crate::friction::Dahl::default()) }];
            segments.extend(starts.iter().map(|&start| FrictionSegment { start, friction: Friction::LuGre(LuGre::new(fc, fc * 1.2)) }));
            let c = PlantConfig {
                params: PlantParams { j_f, eta, ..Default::default() },
                sensor: SensorConfig { noise_std: noise, seed, ..Default::default() },
                friction: FrictionSchedule { segments, end: None },
                ..Default::default()
            };
            prop_assert!(c.validate().is_ok());
            let back: PlantConfig = toml::from_str(&toml::to_string(&c).unwrap()).unwrap();
            prop_assert_eq!(back, c);
        }

        #[test]
        fn validate_rejects_any_non_finite_number(which in 0usize..8, bad in prop_oneof![Just(f64::NAN), Just(f64::INFINITY), Just(f64::NEG_INFINITY)]) {
            let mut c = PlantConfig::default();
            let field = match which {
                0 => { c.params.j_f = bad; "params.j_f" }
                1 => { c.params.k = bad; "params.k" }
                2 => { c.params.eta = bad; "params.eta" }
                3 => { c.sensor.bias = bad; "sensor.bias" }
                4 => { c.integrator.max_substep = bad; "integrator.max_substep" }
                5 => { c.initial.angle = bad; "initial.angle" }
                6 => { c.friction.segments[2].start = bad; "friction.segments[2].start" }
                _ => { if let Friction::LuGre(l) = &mut c.friction.segments[1].friction { l.vs = bad; } "friction.segments[1].vs" }
            };
            let e = c.validate().unwrap_err().to_string();
            prop_assert!(e.starts_with(field), "{}", e);
        }

        /// Switch times anywhere on the step grid: the segment changes exactly on the first step
        /// after each start time, whatever the schedule.
        #[test]
        fn schedule_switches_at_the_stated_times(gaps in proptest::collection::vec(1u32..400, 1..6)) {
            let mut segments = vec![FrictionSegment { start: 0.0, friction: Friction::Coulomb(Coulomb::new(5.0)) }];
            let mut k_switch = Vec::new();
            let mut k = 0u32;
            for (i, g) in gaps.iter().enumerate() {
                k += g;
                k_switch.push(k + 1);
                let friction = if i % 2 == 0 { Friction::LuGre(LuGre::default()) } else { Friction::Viscous(Viscous::default()) };
                segments.push(FrictionSegment { start: f64::from(k) * TS, friction });
            }
            let mut p = Plant::new(PlantConfig { friction: FrictionSchedule { segments, end: None }, ..Default::default() }).unwrap();
            let mut seen = Vec::new();
            let mut last = 0;
            for step in 1..=k + 5 {
                p.step(40.0, TS);
                if p.active_segment() != last {
                    last = p.active_segment();
                    seen.push(step);
                }
            }
            prop_assert_eq!(seen, k_switch);
        }
    }
}
