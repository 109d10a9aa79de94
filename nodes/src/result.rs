//! The result file of a rig-side node (`plant.result`, the bridge's `result`): everything
//! `sbw run` needs to print the same table and JSON object as `sbw sim`.

use sbw_controller::metrics::{MetricsReport, StepResult};
use sbw_sim::{ControllerKind, Divergence, RunResult};
pub use sbw_stats::Timing;
use serde::{Deserialize, Serialize};

use anyhow::Context as _;

use crate::config::PlantMode;

/// Realtime-mode counters.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RealtimeStats {
    /// Control rate 1/Ts (Hz).
    pub rate_hz: f64,
    /// Periods whose command did not arrive before the next sample time, plus overruns.
    pub deadline_misses: u64,
    /// Periods in which the plant itself woke more than one period late.
    pub overruns: u64,
    /// Commands that arrived after their period.
    pub late: u64,
    /// Wake-up jitter: actual − ideal sample time.
    pub jitter: Timing,
}

/// A divergence, as written to the result file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DivergenceRecord {
    /// Step.
    pub k: u64,
    /// Time (s).
    pub t: f64,
    /// Why.
    pub reason: String,
}

impl From<sbw_sim::Divergence> for DivergenceRecord {
    fn from(d: sbw_sim::Divergence) -> Self {
        DivergenceRecord {
            k: d.k,
            t: d.t,
            reason: d.reason,
        }
    }
}

/// What the plant node writes to `plant.result`: everything `sbw run` needs to print the same
/// table and JSON object as `sbw sim`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlantResult {
    /// Scenario name.
    pub scenario: String,
    /// Controller kind.
    pub controller: ControllerKind,
    /// Lockstep or realtime.
    pub mode: PlantMode,
    /// Steps completed.
    pub steps: u64,
    /// Metrics on the true tracking error.
    pub metrics: MetricsReport,
    /// Step responses.
    pub step_results: Vec<StepResult>,
    /// Set when the run diverged.
    pub diverged: Option<DivergenceRecord>,
    /// Wall time of the loop (s).
    pub wall_s: f64,
    /// Sample published → its command received (lockstep and realtime).
    pub rtt: Timing,
    /// Realtime counters.
    pub realtime: Option<RealtimeStats>,
    /// Commands answering an older sample (ignored in lockstep).
    pub late: u64,
    /// True when stopped early (signal or Control::Stop).
    pub interrupted: bool,
}

impl PlantResult {
    /// As the sim's [`RunResult`] (no trace, no Θ: those stay in the controller).
    pub fn to_run_result(&self) -> RunResult {
        RunResult {
            scenario: self.scenario.clone(),
            controller: self.controller,
            steps: self.steps,
            metrics: self.metrics.clone(),
            step_results: self.step_results.clone(),
            diverged: self.diverged.as_ref().map(|d| Divergence {
                k: d.k,
                t: d.t,
                reason: d.reason.clone(),
            }),
            trace: None,
            theta: Vec::new(),
            wall_s: self.wall_s,
        }
    }

    /// Lockstep steps per second of wall time.
    pub fn steps_per_s(&self) -> f64 {
        if self.wall_s > 0.0 {
            self.steps as f64 / self.wall_s
        } else {
            0.0
        }
    }
}

/// Writes a result file (JSON), creating its folder.
pub fn write_result(path: &std::path::Path, result: &impl serde::Serialize) -> anyhow::Result<()> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let text = serde_json::to_string_pretty(result)?;
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}
