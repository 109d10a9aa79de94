//! What a run prints and writes: the `--json` object, the human-readable metrics table, the
//! CSV time series.

use std::fmt::Write as _;
use std::path::Path;

use sbw_controller::metrics::{StepResult, WindowStats};
use serde::Serialize;

use crate::{Divergence, RunResult};

/// Metrics of one window in the `--json` object.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct WindowJson {
    /// Window start (s).
    pub start_s: f64,
    /// Window end (s).
    pub end_s: f64,
    /// max |e| (rad).
    pub mae: f64,
    /// Root mean square error (rad).
    pub rmse: f64,
    /// Variance about the mean (rad²).
    pub variance: f64,
    /// Standard deviation (rad).
    pub sd: f64,
}

impl From<&WindowStats> for WindowJson {
    fn from(w: &WindowStats) -> Self {
        Self {
            start_s: w.start_s,
            end_s: w.end_s,
            mae: w.mae,
            rmse: w.rmse,
            variance: w.variance,
            sd: w.sd,
        }
    }
}

/// Overall metrics in the `--json` object.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct OverallJson {
    /// max |e| (rad).
    pub mae: f64,
    /// Root mean square error (rad).
    pub rmse: f64,
    /// Variance about the mean (rad²).
    pub variance: f64,
    /// Standard deviation (rad).
    pub sd: f64,
}

/// The one object `sbw sim --json` prints. `diverged` and `steps_response` appear only when
/// they have something to say (a diverged run; a step analysis).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SimJson {
    /// Scenario name.
    pub scenario: String,
    /// Controller name (`ait2fls`, …).
    pub controller: String,
    /// Per-window metrics.
    pub windows: Vec<WindowJson>,
    /// Metrics over all windows.
    pub overall: OverallJson,
    /// Control steps completed.
    pub steps: u64,
    /// Wall time of the simulation loop (s).
    pub wall_s: f64,
    /// Why the run was stopped early.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub diverged: Option<Divergence>,
    /// Overshoot and settling per switch.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub step_response: Vec<StepResult>,
}

impl SimJson {
    /// From a run.
    pub fn of(r: &RunResult) -> Self {
        let o = &r.metrics.overall;
        Self {
            scenario: r.scenario.clone(),
            controller: r.controller.name().to_owned(),
            windows: r.metrics.windows.iter().map(WindowJson::from).collect(),
            overall: OverallJson {
                mae: o.mae,
                rmse: o.rmse,
                variance: o.variance,
                sd: o.sd,
            },
            steps: r.steps,
            wall_s: r.wall_s,
            diverged: r.diverged.clone(),
            step_response: r.step_results.clone(),
        }
    }
}

/// The human-readable metrics table of one run.
pub fn metrics_table(r: &RunResult) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "scenario {}, controller {} ({}), {} steps in {:.3} s wall",
        r.scenario,
        r.controller,
        r.controller.paper_name(),
        r.steps,
        r.wall_s
    );
    if let Some(d) = &r.diverged {
        let _ = writeln!(
            s,
            "DIVERGED at t = {:.4} s (step {}): {}",
            d.t, d.k, d.reason
        );
    }
    let _ = writeln!(
        s,
        "{:>18}  {:>11}  {:>11}  {:>11}  {:>11}  {:>8}",
        "window (s)", "MAE", "RMSE", "variance", "SD", "samples"
    );
    let row = |s: &mut String, label: String, w: &WindowStats| {
        let _ = writeln!(
            s,
            "{label:>18}  {:>11.4e}  {:>11.4e}  {:>11.4e}  {:>11.4e}  {:>8}",
            w.mae, w.rmse, w.variance, w.sd, w.samples
        );
    };
    for (i, w) in r.metrics.windows.iter().enumerate() {
        let open = if i == 0 { '[' } else { '(' };
        row(&mut s, format!("{open}{}, {}]", w.start_s, w.end_s), w);
    }
    row(&mut s, "overall".to_owned(), &r.metrics.overall);
    if !r.step_results.is_empty() {
        let _ = writeln!(s, "\nstep responses:");
        let _ = writeln!(
            s,
            "{:>10}  {:>14}  {:>14}  {:>12}",
            "switch (s)", "step (rad)", "overshoot (rad)", "settling (s)"
        );
        for st in &r.step_results {
            let settle = st
                .settling_time_s
                .map_or_else(|| "not settled".to_owned(), |t| format!("{t:.3}"));
            let _ = writeln!(
                s,
                "{:>10}  {:>14}  {:>15.4}  {:>12}",
                st.switch_s,
                format!("{} -> {}", st.from, st.to),
                st.overshoot,
                settle
            );
        }
    }
    s
}

/// Writes `trace.csv` of a run into `dir` (created if needed); returns the path.
pub fn write_trace_csv(
    r: &RunResult,
    dir: &Path,
    stem: &str,
) -> std::io::Result<Option<std::path::PathBuf>> {
    let Some(trace) = &r.trace else {
        return Ok(None);
    };
    std::fs::create_dir_all(dir)?;
    let path = dir.join(format!("{stem}.csv"));
    let file = std::fs::File::create(&path)?;
    trace.write_csv(std::io::BufWriter::new(file))?;
    Ok(Some(path))
}
