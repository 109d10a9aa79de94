//! Scoring a run: the windowed metrics of the true tracking error e = δ_f(t_k) − δ_d(t_k), the
//! step responses, and the optional time series.

use sbw_controller::metrics::{MetricsReport, StepMetrics, StepResult, WindowedMetrics};
use sbw_controller::reference::ReferenceGenerator;
use sbw_controller::{ControlOutput, Reference};

use sbw_config::FieldError;

use crate::scenario::Scenario;
use crate::trace::{Trace, Truth};

/// Metrics (windowed, step responses) and the optional time series.
#[derive(Debug)]
pub struct Scorer {
    metrics: WindowedMetrics,
    steps: Option<StepMetrics>,
    trace: Option<Trace>,
    record_every: u64,
}

impl Scorer {
    /// For `scenario`; `trace` enables the time series (`theta_len` Θ columns).
    pub fn new(scenario: &Scenario, theta_len: usize, trace: bool) -> Result<Self, FieldError> {
        let metrics = WindowedMetrics::new(&scenario.metrics).map_err(|e| e.within("metrics"))?;
        let steps = if scenario.step_analysis.enabled {
            let reference = scenario.reference_generator()?;
            let ReferenceGenerator::Steps(schedule) = &reference else {
                return Err(FieldError::new(
                    "step_analysis.enabled",
                    true,
                    "step_analysis needs a reference of kind \"steps\"",
                ));
            };
            Some(
                StepMetrics::new(schedule.switches(), scenario.step_analysis.band)
                    .map_err(|e| e.within("step_analysis"))?,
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
        self.trace.is_some() && k.is_multiple_of(self.record_every)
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
        if let Some(trace) = &mut self.trace
            && k.is_multiple_of(self.record_every)
        {
            trace.push(t, truth, r, out, theta);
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
