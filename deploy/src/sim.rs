//! The in-process closed loop: plant, reference generator and controller, and the one per-step
//! sequence that moves values between them.
//!
//! [`LoopCore`] owns the three objects; each control step k (t_k = k·Ts) is
//!
//! 1. [`LoopCore::sample`]: the rig side reads the sensor and the reference generator gives
//!    δ_d(t_k) → `(Measurement, Reference)`;
//! 2. [`LoopCore::control`]: the controller turns them into τ_sm (and diagnostics);
//! 3. [`Recorder::record`]: metrics on the *true* tracking error e = δ_f(t_k) − δ_d(t_k) and the
//!    time series, from the plant's true state, the reference and the controller output;
//! 4. [`LoopCore::apply`]: the plant integrates [t_k, t_k+1) holding τ_sm (zero-order hold),
//!    then the divergence check.
//!
//! After the last step the final state at t_N is recorded once more (so the windows of Tables
//! 2-3, [0, 30] … (150, 180], include t = 180 s). The process-per-node deployment calls the
//! same four functions with the same values in the same order, so its metrics equal these bit
//! for bit. No allocation happens inside a step (the recorder preallocates its rows).

use std::time::Instant;

use sbw_controller::kalman::{Filtered, MeasurementFilterConfig};
use sbw_controller::metrics::{MetricsReport, StepMetrics, StepResult, WindowedMetrics};
use sbw_controller::nastsm::Nastsm;
use sbw_controller::pid::Pid;
use sbw_controller::reference::ReferenceGenerator;
use sbw_controller::{ControlInput, ControlOutput, Controller, Reference};
use sbw_plant::{Plant, PlantConfig};
use serde::Serialize;

use crate::scenario::{ControllerKind, DivergenceConfig, FieldError, Scenario};

/// What the rig side publishes at sample k.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Measurement {
    /// Sample index k.
    pub k: u64,
    /// t_k = k·Ts (s), computed as `k as f64 * ts` on both sides of a bus.
    pub t: f64,
    /// Measured angle (sensor model applied), rad.
    pub delta: f64,
    /// True friction torque τ_fric (N·m): the simulation offers it (Eq. 59's NASTSM uses it).
    pub friction_torque: f64,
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

/// A controller object (static set of kinds, dynamic dispatch).
pub type DynController = Box<dyn Controller>;

/// `Box<dyn Controller>` as a [`Controller`], so wrappers like [`Filtered`] can hold one.
#[derive(Debug)]
struct Boxed(DynController);

impl Controller for Boxed {
    fn name(&self) -> &'static str {
        self.0.name()
    }
    fn period(&self) -> f64 {
        self.0.period()
    }
    fn step(&mut self, input: &ControlInput) -> ControlOutput {
        self.0.step(input)
    }
    fn reset(&mut self) {
        self.0.reset();
    }
    fn theta(&self) -> &[f64] {
        self.0.theta()
    }
}

/// Builds the controller `kind` from the scenario's sections (period = the scenario's `ts`),
/// wrapped in the scenario's measurement filter if one is configured.
pub fn build_controller(
    scenario: &Scenario,
    kind: ControllerKind,
) -> Result<DynController, FieldError> {
    let ts = scenario.ts;
    let sections = &scenario.controller;
    let lib = |section: &str, e: String| crate::scenario::field_error_from_library(section, e);
    let inner: DynController = match kind {
        ControllerKind::Pid => {
            let mut c = sections.pid.unwrap_or_default();
            c.ts = ts;
            Box::new(Pid::new(c).map_err(|e| lib("controller.pid", e.to_string()))?)
        }
        ControllerKind::Nastsm => {
            let mut c = sections.nastsm.unwrap_or_default();
            c.ts = ts;
            Box::new(Nastsm::new(c).map_err(|e| lib("controller.nastsm", e.to_string()))?)
        }
        ControllerKind::Ait2fls | ControllerKind::At1fls => {
            crate::fuzzy_bridge::build(scenario, kind)?
        }
    };
    match sections.filter {
        MeasurementFilterConfig::None => Ok(inner),
        ref f => Ok(Box::new(
            Filtered::new(Boxed(inner), f).map_err(|e| lib("controller.filter", e.to_string()))?,
        )),
    }
}

/// The plant with the scenario's seed folded into the sensor's noise stream.
pub fn build_plant(scenario: &Scenario) -> Result<Plant, FieldError> {
    let mut config: PlantConfig = scenario.plant.clone();
    config.sensor.seed = config.sensor.seed.wrapping_add(scenario.seed);
    Plant::new(config)
        .map_err(|e| crate::scenario::field_error_from_library("plant", e.to_string()))
}

/// Plant, reference generator and controller, and the per-step functions between them.
#[derive(Debug)]
pub struct LoopCore {
    ts: f64,
    steps: u64,
    /// The plant (rig side).
    pub plant: Plant,
    /// δ_d(t).
    pub reference: ReferenceGenerator,
    /// The control law.
    pub controller: DynController,
    divergence: DivergenceConfig,
}

impl LoopCore {
    /// Builds the three objects from a validated scenario.
    pub fn new(scenario: &Scenario, kind: ControllerKind) -> Result<Self, FieldError> {
        let reference = ReferenceGenerator::new(&scenario.reference)
            .map_err(|e| crate::scenario::field_error_from_library("reference", e.to_string()))?;
        Ok(Self {
            ts: scenario.ts,
            steps: scenario.steps(),
            plant: build_plant(scenario)?,
            reference,
            controller: build_controller(scenario, kind)?,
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
        let t = self.time_of(k);
        let m = Measurement {
            k,
            t,
            delta: self.plant.measure(),
            friction_torque: self.plant.friction_torque(),
        };
        (m, self.reference.sample(t))
    }

    /// Step 2: the control law.
    #[inline]
    pub fn control(&mut self, m: &Measurement, r: &Reference) -> ControlOutput {
        self.controller.step(&control_input(m, r))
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

/// The controller's input from a measurement and a reference (the observer-based controllers
/// get no rate).
#[inline]
pub fn control_input(m: &Measurement, r: &Reference) -> ControlInput {
    ControlInput {
        t: m.t,
        delta: m.delta,
        reference: *r,
        rate: None,
        friction_torque: Some(m.friction_torque),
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

/// The true state of the rig at t_k, as the recorder needs it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Truth {
    /// δ_f (rad).
    pub angle: f64,
    /// δ̇_f (rad/s).
    pub rate: f64,
    /// Sensor reading (rad).
    pub measured: f64,
    /// τ_fric (N·m).
    pub friction_torque: f64,
    /// τ_e = η tanh δ_f (N·m).
    pub self_aligning_torque: f64,
    /// τ_sm applied by the actuator (N·m).
    pub actuator_torque: f64,
    /// LuGre bristle z.
    pub bristle: f64,
    /// Active friction segment.
    pub segment: usize,
}

impl Truth {
    /// Reads the plant.
    #[inline]
    pub fn of(plant: &Plant) -> Self {
        Self {
            angle: plant.angle(),
            rate: plant.rate(),
            measured: plant.measure(),
            friction_torque: plant.friction_torque(),
            self_aligning_torque: plant.self_aligning_torque(),
            actuator_torque: plant.actuator_torque(),
            bristle: plant.bristle_state(),
            segment: plant.active_segment(),
        }
    }
}

/// Names of the fixed CSV columns; `theta_1..theta_M` follow `theta_norm`, then the rest.
const HEAD: [&str; 21] = [
    "t",
    "delta",
    "delta_meas",
    "delta_d",
    "delta_d_dot",
    "e",
    "e_hat1",
    "e_hat2",
    "y_tilde",
    "delta_hat",
    "rate",
    "tau_sm",
    "tau_applied",
    "tau_c",
    "tau_r",
    "tau_fric_hat",
    "zeta",
    "nussbaum",
    "varpi_hat",
    "sigma",
    "theta_norm",
];
const TAIL: [&str; 5] = [
    "tau_fric",
    "tau_e",
    "bristle_z",
    "segment",
    "projection_active",
];

/// A decimated time series of every signal, preallocated.
#[derive(Clone, Debug, PartialEq)]
pub struct Trace {
    columns: Vec<String>,
    data: Vec<f64>,
    width: usize,
}

impl Trace {
    fn new(theta_len: usize, rows: usize) -> Self {
        let mut columns: Vec<String> = HEAD.iter().map(|s| (*s).to_owned()).collect();
        columns.extend((1..=theta_len).map(|i| format!("theta_{i}")));
        columns.extend(TAIL.iter().map(|s| (*s).to_owned()));
        let width = columns.len();
        Self {
            columns,
            data: Vec::with_capacity(rows * width),
            width,
        }
    }

    /// Column names, in order.
    pub fn columns(&self) -> &[String] {
        &self.columns
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.data.len() / self.width
    }

    /// True without rows.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// Row `i`.
    pub fn row(&self, i: usize) -> &[f64] {
        &self.data[i * self.width..(i + 1) * self.width]
    }

    /// Values of the column `name` (allocates; for plots and tests).
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let j = self.columns.iter().position(|c| c == name)?;
        Some(self.data.chunks_exact(self.width).map(|r| r[j]).collect())
    }

    #[inline]
    fn push(&mut self, t: f64, truth: &Truth, r: &Reference, out: &ControlOutput, theta: &[f64]) {
        let d = &out.diagnostics;
        // Capacity was reserved for every row; this never reallocates.
        self.data.extend_from_slice(&[
            t,
            truth.angle,
            truth.measured,
            r.delta_d,
            r.delta_d_dot,
            truth.angle - r.delta_d,
            d.e_hat[0],
            d.e_hat[1],
            d.y_tilde,
            r.delta_d + d.e_hat[0],
            truth.rate,
            out.tau_sm,
            truth.actuator_torque,
            d.tau_c,
            d.tau_r,
            d.tau_fric_hat,
            d.zeta,
            d.nussbaum,
            d.varpi_hat,
            d.sigma,
            d.theta_norm,
        ]);
        let want = self.width - HEAD.len() - TAIL.len();
        for i in 0..want {
            self.data.push(theta.get(i).copied().unwrap_or(f64::NAN));
        }
        self.data.extend_from_slice(&[
            truth.friction_torque,
            truth.self_aligning_torque,
            truth.bristle,
            truth.segment as f64,
            f64::from(u8::from(d.projection_active)),
        ]);
    }

    /// Writes the trace as CSV (header line, then one line per row; `{}` formatting of f64,
    /// which round-trips exactly).
    pub fn write_csv(&self, mut w: impl std::io::Write) -> std::io::Result<()> {
        writeln!(w, "{}", self.columns.join(","))?;
        let mut line = String::new();
        for row in self.data.chunks_exact(self.width) {
            line.clear();
            for (j, v) in row.iter().enumerate() {
                if j > 0 {
                    line.push(',');
                }
                line.push_str(&v.to_string());
            }
            writeln!(w, "{line}")?;
        }
        Ok(())
    }
}

/// Metrics (windowed, step responses) and the optional time series.
#[derive(Debug)]
pub struct Recorder {
    metrics: WindowedMetrics,
    steps: Option<StepMetrics>,
    trace: Option<Trace>,
    record_every: u64,
}

impl Recorder {
    /// For `scenario`; `trace` enables the time series (`theta_len` Θ columns).
    pub fn new(scenario: &Scenario, theta_len: usize, trace: bool) -> Result<Self, FieldError> {
        let lib = crate::scenario::field_error_from_library;
        let metrics =
            WindowedMetrics::new(&scenario.metrics).map_err(|e| lib("metrics", e.to_string()))?;
        let steps = if scenario.step_analysis.enabled {
            let reference = ReferenceGenerator::new(&scenario.reference)
                .map_err(|e| lib("reference", e.to_string()))?;
            let ReferenceGenerator::Steps(schedule) = &reference else {
                return Err(FieldError {
                    field: "step_analysis.enabled".into(),
                    message: "step_analysis needs a reference of kind \"steps\"".into(),
                });
            };
            Some(
                StepMetrics::new(schedule.switches(), scenario.step_analysis.band)
                    .map_err(|e| lib("step_analysis", e.to_string()))?,
            )
        } else {
            None
        };
        let record_every = ((scenario.output.record_period / scenario.ts).round() as u64).max(1);
        let trace = trace.then(|| {
            let rows = (scenario.steps() / record_every + 2) as usize;
            Trace::new(theta_len, rows)
        });
        Ok(Self {
            metrics,
            steps,
            trace,
            record_every,
        })
    }

    /// Whether [`Self::record`] at step `k` writes a trace row (and so needs every field of
    /// [`Truth`]; otherwise only `angle` is read).
    #[inline]
    pub fn wants_row(&self, k: u64) -> bool {
        self.trace.is_some() && k % self.record_every == 0
    }

    /// Step 3: one sample at t_k from the true state, the reference and the controller output.
    #[inline]
    pub fn record(
        &mut self,
        k: u64,
        t: f64,
        truth: &Truth,
        r: &Reference,
        out: &ControlOutput,
        theta: &[f64],
    ) {
        self.metrics.push(t, truth.angle - r.delta_d);
        if let Some(s) = &mut self.steps {
            s.push(t, truth.angle);
        }
        if let Some(trace) = &mut self.trace {
            if k % self.record_every == 0 {
                trace.push(t, truth, r, out, theta);
            }
        }
    }

    /// The windowed metrics so far.
    pub fn report(&self) -> MetricsReport {
        self.metrics.report()
    }

    /// Step-response results (empty without step analysis).
    pub fn step_results(&self) -> Vec<StepResult> {
        self.steps
            .as_ref()
            .map(|s| s.results().collect())
            .unwrap_or_default()
    }

    /// The recorded trace.
    pub fn into_trace(self) -> Option<Trace> {
        self.trace
    }
}

/// Options of one run.
#[derive(Debug, Clone, Copy, Default)]
pub struct RunOptions {
    /// Keep the decimated time series.
    pub trace: bool,
}

/// Everything a run produces.
#[derive(Debug)]
pub struct RunResult {
    /// Scenario name.
    pub scenario: String,
    /// Controller run.
    pub controller: ControllerKind,
    /// Control steps completed.
    pub steps: u64,
    /// Per-window and overall metrics of the true tracking error.
    pub metrics: MetricsReport,
    /// Overshoot and settling per switch (step analysis).
    pub step_results: Vec<StepResult>,
    /// Set when the run was stopped early.
    pub diverged: Option<Divergence>,
    /// Time series (with [`RunOptions::trace`]).
    pub trace: Option<Trace>,
    /// Final Θ.
    pub theta: Vec<f64>,
    /// Wall time of the loop (s).
    pub wall_s: f64,
}

/// Runs `scenario` with `kind`; `progress(done_steps)` is called every 2^16 steps.
pub fn run(
    scenario: &Scenario,
    kind: ControllerKind,
    options: RunOptions,
    progress: &mut dyn FnMut(u64),
) -> Result<RunResult, FieldError> {
    let mut core = LoopCore::new(scenario, kind)?;
    let theta_len = core.controller.theta().len();
    let mut rec = Recorder::new(scenario, theta_len, options.trace)?;
    let n = core.steps();
    let start = Instant::now();
    let mut diverged = None;
    let mut last = ControlOutput::default();
    let mut done = n;
    for k in 0..n {
        let (m, r) = core.sample(k);
        let out = core.control(&m, &r);
        // Only trace rows need the whole true state (friction torque, τ_e, …).
        let truth = if rec.wants_row(k) {
            Truth::of(&core.plant)
        } else {
            Truth {
                angle: core.plant.angle(),
                ..Truth::default()
            }
        };
        rec.record(k, m.t, &truth, &r, &out, core.controller.theta());
        last = out;
        if let Err(d) = core.apply(k, out.tau_sm) {
            diverged = Some(d);
            done = k + 1;
            break;
        }
        if k & 0xFFFF == 0xFFFF {
            progress(k + 1);
        }
    }
    if diverged.is_none() {
        let (m, r) = core.sample(n);
        rec.record(
            n,
            m.t,
            &Truth::of(&core.plant),
            &r,
            &last,
            core.controller.theta(),
        );
    }
    progress(done);
    let wall_s = start.elapsed().as_secs_f64();
    Ok(RunResult {
        scenario: scenario.name.clone(),
        controller: kind,
        steps: done,
        metrics: rec.report(),
        step_results: rec.step_results(),
        diverged,
        theta: core.controller.theta().to_vec(),
        trace: rec.into_trace(),
        wall_s,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn scenario(extra: &str) -> Scenario {
        let src = format!(
            "name = \"t\"\nts = 1e-4\nduration = 0.5\n[metrics]\nend_s = 0.5\nwindow_s = 0.25\n{extra}"
        );
        Scenario::from_toml_str(&src, "t.toml").expect("valid")
    }

    #[test]
    fn run_equals_the_four_step_sequence_called_by_hand() {
        let s = scenario("");
        let r = run(
            &s,
            ControllerKind::Ait2fls,
            RunOptions::default(),
            &mut |_| {},
        )
        .unwrap();
        // The same calls a node pair makes, by hand.
        let mut core = LoopCore::new(&s, ControllerKind::Ait2fls).unwrap();
        let mut rec = Recorder::new(&s, 0, false).unwrap();
        let mut last = ControlOutput::default();
        for k in 0..core.steps() {
            let (m, reference) = core.sample(k);
            let out = core.control(&m, &reference);
            rec.record(k, m.t, &Truth::of(&core.plant), &reference, &out, &[]);
            last = out;
            core.apply(k, out.tau_sm).unwrap();
        }
        let (m, reference) = core.sample(core.steps());
        rec.record(
            core.steps(),
            m.t,
            &Truth::of(&core.plant),
            &reference,
            &last,
            &[],
        );
        assert_eq!(rec.report(), r.metrics);
        assert_eq!(r.steps, 5000);
        assert!(r.diverged.is_none());
        assert_eq!(r.metrics.windows.len(), 2);
        assert_eq!(r.metrics.overall.samples, 501);
    }

    #[test]
    fn divergence_stops_the_run_and_says_why() {
        let s = scenario("[divergence]\nmax_angle = 0.05\n");
        let r = run(&s, ControllerKind::Pid, RunOptions::default(), &mut |_| {}).unwrap();
        let d = r
            .diverged
            .expect("the 0.3 rad sine leaves a 0.05 rad bound");
        assert!(d.reason.contains("max_angle"), "{}", d.reason);
        assert!(r.steps < 5000 && r.steps == d.k + 1);
        assert!((d.t - (d.k + 1) as f64 * 1e-4).abs() < 1e-12);
    }

    #[test]
    fn non_finite_torque_is_a_divergence() {
        let s = scenario("");
        let mut core = LoopCore::new(&s, ControllerKind::Pid).unwrap();
        let d = core.apply(3, f64::NAN).unwrap_err();
        assert!(d.reason.contains("non-finite torque"), "{}", d.reason);
        assert_eq!(d.k, 3);
    }

    #[test]
    fn trace_has_every_signal_at_the_record_period() {
        let s = scenario("[output]\nrecord_period = 1e-2\n");
        let r = run(
            &s,
            ControllerKind::Ait2fls,
            RunOptions { trace: true },
            &mut |_| {},
        )
        .unwrap();
        let t = r.trace.as_ref().unwrap();
        assert_eq!(t.len(), 51);
        assert_eq!(
            t.columns()
                .iter()
                .filter(|c| c.starts_with("theta_") && c.as_str() != "theta_norm")
                .count(),
            5
        );
        let time = t.column("t").unwrap();
        assert!((time[1] - 0.01).abs() < 1e-12 && (time[50] - 0.5).abs() < 1e-12);
        let e = t.column("e").unwrap();
        let d = t.column("delta").unwrap();
        let dd = t.column("delta_d").unwrap();
        for i in 0..t.len() {
            assert_eq!(e[i], d[i] - dd[i]);
        }
        assert!(t.column("theta_5").unwrap().iter().all(|v| v.is_finite()));
        let mut csv = Vec::new();
        t.write_csv(&mut csv).unwrap();
        let text = String::from_utf8(csv).unwrap();
        assert_eq!(text.lines().count(), 52);
        assert!(text.starts_with("t,delta,delta_meas,delta_d"));
    }

    #[test]
    fn the_seed_moves_only_the_noise() {
        let noisy = "[plant.sensor]\nnoise_std = 1e-3\n";
        let a = run(
            &scenario(noisy),
            ControllerKind::Pid,
            RunOptions::default(),
            &mut |_| {},
        )
        .unwrap();
        let b = run(
            &scenario(noisy),
            ControllerKind::Pid,
            RunOptions::default(),
            &mut |_| {},
        )
        .unwrap();
        assert_eq!(a.metrics, b.metrics);
        let c = run(
            &scenario(&format!("{noisy}[controller]\n")).clone_with_seed(5),
            ControllerKind::Pid,
            RunOptions::default(),
            &mut |_| {},
        )
        .unwrap();
        assert_ne!(a.metrics, c.metrics);
        let quiet = run(
            &scenario("").clone_with_seed(5),
            ControllerKind::Pid,
            RunOptions::default(),
            &mut |_| {},
        )
        .unwrap();
        let quiet0 = run(
            &scenario(""),
            ControllerKind::Pid,
            RunOptions::default(),
            &mut |_| {},
        )
        .unwrap();
        assert_eq!(
            quiet.metrics, quiet0.metrics,
            "no noise: the seed changes nothing"
        );
    }

    impl Scenario {
        fn clone_with_seed(&self, seed: u64) -> Self {
            Self {
                seed,
                ..self.clone()
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(12))]
        /// Whatever the (stable) PID gains and period, a run is finite or reported as diverged.
        #[test]
        fn runs_are_finite_or_diverged(kp in 10.0f64..5000.0, ts_ms in 0.05f64..2.0) {
            let src = format!(
                "name = \"p\"\nts = {}\nduration = 0.2\n[metrics]\nend_s = 0.2\nwindow_s = 0.1\n[controller]\ndefault = \"pid\"\n[controller.pid]\nkp = {kp}\n",
                ts_ms * 1e-3
            );
            let s = Scenario::from_toml_str(&src, "p.toml").unwrap();
            let r = run(&s, ControllerKind::Pid, RunOptions::default(), &mut |_| {}).unwrap();
            if r.diverged.is_none() {
                prop_assert!(r.metrics.overall.rmse.is_finite());
                prop_assert!(r.metrics.overall.mae <= s.divergence.max_angle + 0.3);
            }
        }
    }
}
