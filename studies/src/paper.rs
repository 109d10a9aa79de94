//! The paper's published numbers, transcribed once: Tables 2, 3, 5 and 6.
//!
//! Units: rad for MAE, RMSE and SD, rad² for the variance, s for settling times. Table 2 and 3
//! windows are [0, 30], (30, 60], …, (150, 180] s. Tables 2-3 print "RSME" for RMSE.
//!
//! Inconsistencies kept as printed (and pointed out in the report):
//! - Table 5 gives SD > RMSE (3.68e-2 > 1.11e-2 for AIT2FLSC), impossible for the same error
//!   signal since SD² = RMSE² − mean²; the variance and SD agree with each other (√1.4e-3 ≈
//!   3.7e-2), so the RMSE column is the odd one.
//! - The text of Section 6 gives 0.2532 rad as the AT1FLSC overshoot at 53 s; Table 6 says 0.1952.
//!   The table is used.
//! - Table 3's last AT1FLSC variance is printed with two digits (1.0e-5).

use std::fmt::Write as _;

use sbw_controller::metrics::WindowStats;
use sbw_sim::{ControllerKind, RunResult};

/// The four metrics of the tables.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Metric {
    /// Maximum absolute error.
    Mae,
    /// Root mean square error.
    Rmse,
    /// Variance about the mean.
    Variance,
    /// Standard deviation.
    Sd,
}

impl Metric {
    /// All four, in table order.
    pub const ALL: [Self; 4] = [Self::Mae, Self::Rmse, Self::Variance, Self::Sd];

    /// This metric of a window.
    pub fn of(self, w: &WindowStats) -> f64 {
        match self {
            Self::Mae => w.mae,
            Self::Rmse => w.rmse,
            Self::Variance => w.variance,
            Self::Sd => w.sd,
        }
    }

    /// Name as in the paper.
    pub fn label(self) -> &'static str {
        match self {
            Self::Mae => "MAE",
            Self::Rmse => "RMSE",
            Self::Variance => "Variance",
            Self::Sd => "SD",
        }
    }
}

/// Table 2 (Environment 1) or 3 (Environment 2): `[metric][window]` for one controller.
pub type WindowTable = [[f64; 6]; 4];

/// Table 2, AT1FLSC.
pub const TABLE2_AT1FLSC: WindowTable = [
    [4.81e-3, 4.79e-3, 4.81e-3, 4.86e-3, 4.91e-3, 4.80e-3],
    [3.12e-3, 3.10e-3, 3.05e-3, 3.03e-3, 3.13e-3, 3.16e-3],
    [9.72e-6, 9.58e-6, 9.26e-6, 9.16e-6, 9.78e-6, 9.98e-6],
    [3.12e-3, 3.10e-3, 3.04e-3, 3.03e-3, 3.13e-3, 3.16e-3],
];

/// Table 2, AIT2FLSC.
pub const TABLE2_AIT2FLSC: WindowTable = [
    [4.30e-3, 4.28e-3, 4.30e-3, 4.34e-3, 4.39e-3, 4.28e-3],
    [2.79e-3, 2.76e-3, 2.72e-3, 2.70e-3, 2.79e-3, 2.81e-3],
    [7.75e-6, 7.63e-6, 7.37e-6, 7.29e-6, 7.77e-6, 7.93e-6],
    [2.78e-3, 2.76e-3, 2.71e-3, 2.70e-3, 2.79e-3, 2.82e-3],
];

/// Table 3, AT1FLSC.
pub const TABLE3_AT1FLSC: WindowTable = [
    [4.88e-3, 4.89e-3, 4.73e-3, 4.70e-3, 4.77e-3, 4.82e-3],
    [3.13e-3, 3.11e-3, 3.02e-3, 2.98e-3, 3.06e-3, 3.17e-3],
    [9.78e-6, 9.66e-6, 9.12e-6, 8.84e-6, 9.37e-6, 1.0e-5],
    [3.13e-3, 3.11e-3, 3.02e-3, 2.97e-3, 3.06e-3, 3.17e-3],
];

/// Table 3, AIT2FLSC.
pub const TABLE3_AIT2FLSC: WindowTable = [
    [4.36e-3, 4.37e-3, 4.23e-3, 4.20e-3, 4.26e-3, 4.30e-3],
    [2.80e-3, 2.77e-3, 2.70e-3, 2.66e-3, 2.73e-3, 2.82e-3],
    [7.80e-6, 7.70e-6, 7.26e-6, 7.03e-6, 7.45e-6, 7.97e-6],
    [2.79e-3, 2.77e-3, 2.69e-3, 2.65e-3, 2.73e-3, 2.82e-3],
];

/// Table 5 (HIL sine), `[MAE, RMSE, variance, SD]`, AIT2FLSC.
pub const TABLE5_AIT2FLSC: [f64; 4] = [6.52e-2, 1.11e-2, 1.4e-3, 3.68e-2];
/// Table 5, AT1FLSC.
pub const TABLE5_AT1FLSC: [f64; 4] = [7.18e-2, 1.42e-2, 1.7e-3, 4.07e-2];

/// One row of Table 6.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepRow {
    /// Switching time (s).
    pub switch_s: f64,
    /// Set-point before (rad).
    pub from: f64,
    /// Set-point after (rad).
    pub to: f64,
    /// AT1FLSC overshoot (rad) and settling time (s).
    pub at1fls: (f64, f64),
    /// AIT2FLSC overshoot (rad) and settling time (s).
    pub ait2fls: (f64, f64),
}

/// Table 6 (HIL steps).
pub const TABLE6: [StepRow; 4] = [
    StepRow {
        switch_s: 53.0,
        from: 0.0,
        to: -0.3,
        at1fls: (0.1952, 5.41),
        ait2fls: (0.1826, 4.21),
    },
    StepRow {
        switch_s: 124.0,
        from: -0.3,
        to: 0.0,
        at1fls: (0.2128, 5.93),
        ait2fls: (0.1975, 5.03),
    },
    StepRow {
        switch_s: 233.0,
        from: 0.0,
        to: 0.3,
        at1fls: (0.1724, 5.0),
        ait2fls: (0.1437, 2.91),
    },
    StepRow {
        switch_s: 304.0,
        from: 0.3,
        to: 0.0,
        at1fls: (0.185, 4.7),
        ait2fls: (0.1586, 3.0),
    },
];

/// Relative difference (ours − paper) / paper.
fn rel(ours: f64, paper: f64) -> f64 {
    (ours - paper) / paper
}

/// Width of the windows of Tables 2-3 (s).
const TABLE23_WINDOW_S: f64 = 30.0;

/// Tolerance of Tables 2-3 (relative).
pub const TOLERANCE: f64 = 0.01;

/// `[0, 30]` for the first window, `(30, 60]` for the others: the paper's window labels.
pub fn window_label(i: usize, w: &WindowStats) -> String {
    let open = if i == 0 { '[' } else { '(' };
    format!("{open}{}, {}]", w.start_s, w.end_s)
}

/// Tables 2 / 3 / 5 / 6 next to a run of `paper-env1` / `paper-env2` / `hil-sine` /
/// `hil-step` with AIT2FLSC or AT1FLSC (None for other scenarios and controllers).
pub fn paper_comparison(r: &RunResult, what: &str) -> Option<String> {
    let mut s = String::new();
    let (name, kind) = (r.scenario.as_str(), r.controller);
    let col = match kind {
        ControllerKind::Ait2fls => 0,
        ControllerKind::At1fls => 1,
        _ => return None,
    };
    match name {
        "paper-env1" | "paper-env2" => {
            let (number, table) = match (name, col) {
                ("paper-env1", 0) => (2, TABLE2_AIT2FLSC),
                ("paper-env1", _) => (2, TABLE2_AT1FLSC),
                (_, 0) => (3, TABLE3_AIT2FLSC),
                _ => (3, TABLE3_AT1FLSC),
            };
            window_table(&mut s, r, number, &table, what);
        }
        "hil-sine" => {
            let p = if col == 0 {
                TABLE5_AIT2FLSC
            } else {
                TABLE5_AT1FLSC
            };
            let o = &r.metrics.overall;
            let ours = [o.mae, o.rmse, o.variance, o.sd];
            let _ = writeln!(
                s,
                "\nTable 5 ({}), {what}: the paper's rig is not modelled (see bridge/README.md)",
                kind.paper_name()
            );
            let _ = writeln!(
                s,
                "{:<9} {:>10} {:>10} {:>9}",
                "metric", "paper", "ours", "diff"
            );
            for (i, m) in Metric::ALL.iter().enumerate() {
                let _ = writeln!(
                    s,
                    "{:<9} {:>10.3e} {:>10.3e} {:>+8.0}%",
                    m.label(),
                    p[i],
                    ours[i],
                    100.0 * rel(ours[i], p[i])
                );
            }
            // Table 5 is over [0, 180] s; a cut run still has the adaptive transient in it.
            let covered = o.samples as f64 * 1e-3;
            if covered < 0.99 * TABLE5_SPAN_S {
                let _ = writeln!(
                    s,
                    "note: this run scored {covered:.1} s of the {TABLE5_SPAN_S:.0} s Table 5 is over: not comparable (the first seconds hold the adaptive transient)"
                );
            }
        }
        "hil-step" => {
            let _ = writeln!(
                s,
                "\nTable 6 ({}), {what}: the paper's rig is not modelled (see bridge/README.md)",
                kind.paper_name()
            );
            let _ = writeln!(
                s,
                "{:<22} {:>10} {:>10} {:>7}   {:>10} {:>10} {:>7}",
                "switch", "overshoot", "ours", "diff", "settling", "ours", "diff"
            );
            for row in TABLE6 {
                let (po, ps) = if col == 0 { row.ait2fls } else { row.at1fls };
                let ours = r
                    .step_results
                    .iter()
                    .find(|x| (x.switch_s - row.switch_s).abs() < 1e-9);
                let oo = ours.map(|x| x.overshoot);
                let os = ours.and_then(|x| x.settling_time_s);
                let num = |v: Option<f64>| v.map_or("-".to_owned(), |v| format!("{v:.4}"));
                let pct = |v: Option<f64>, p: f64| {
                    v.map_or("-".to_owned(), |v| format!("{:+.0}%", 100.0 * rel(v, p)))
                };
                let _ = writeln!(
                    s,
                    "{:<22} {:>10.4} {:>10} {:>7}   {:>10.2} {:>10} {:>7}",
                    format!("{} s: {} → {}", row.switch_s, row.from, row.to),
                    po,
                    num(oo),
                    pct(oo, po),
                    ps,
                    num(os),
                    pct(os, ps)
                );
            }
        }
        _ => return None,
    }
    let missing = if name == "hil-step" {
        TABLE6
            .iter()
            .filter(|row| {
                !r.step_results
                    .iter()
                    .any(|x| (x.switch_s - row.switch_s).abs() < 1e-9)
            })
            .count()
    } else {
        0
    };
    if missing > 0 {
        let _ = writeln!(
            s,
            "note: {missing} of the {} switches of Table 6 are past the end of this run (\"-\"): run the whole scenario to compare",
            TABLE6.len()
        );
    }
    Some(s)
}

/// Table 2 or 3 beside the run's windows: the paper's value of each metric and the run's
/// relative difference from it, for the windows the run scored on the paper's grid.
fn window_table(s: &mut String, r: &RunResult, number: u8, table: &WindowTable, what: &str) {
    let _ = writeln!(
        s,
        "\nTable {number} ({}), {what}: the paper's values and this run's difference",
        r.controller.paper_name()
    );
    let _ = write!(s, "{:<12}", "window");
    for m in Metric::ALL {
        let _ = write!(s, " {:>9} {:>7}", m.label(), "diff");
    }
    let _ = writeln!(s);
    let (mut shown, mut within) = (0, 0);
    for (w, stats) in r.metrics.windows.iter().enumerate().take(6) {
        let on_grid = (stats.start_s - w as f64 * TABLE23_WINDOW_S).abs() < 1e-9
            && (stats.end_s - (w + 1) as f64 * TABLE23_WINDOW_S).abs() < 1e-9;
        if !on_grid || stats.samples == 0 {
            continue;
        }
        let _ = write!(s, "{:<12}", window_label(w, stats));
        for (mi, m) in Metric::ALL.into_iter().enumerate() {
            let d = rel(m.of(stats), table[mi][w]);
            within += usize::from(d.abs() <= TOLERANCE);
            let _ = write!(s, " {:>9.3e} {:>+6.2}%", table[mi][w], 100.0 * d);
        }
        let _ = writeln!(s);
        shown += 1;
    }
    if shown < 6 {
        let _ = writeln!(
            s,
            "note: this run scored {shown} of the table's 6 windows of {TABLE23_WINDOW_S} s: run the whole 180 s scenario to compare all"
        );
    }
    if shown > 0 {
        let _ = writeln!(
            s,
            "{within} of {} values within {} % of the paper",
            4 * shown,
            100.0 * TOLERANCE
        );
    }
}

/// The span Table 5's metrics cover (s): hil-sine's whole run.
const TABLE5_SPAN_S: f64 = 180.0;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn transcription_is_self_consistent() {
        // SD² = variance in Tables 2-3 to the printed precision (3 significant figures).
        for t in [
            TABLE2_AT1FLSC,
            TABLE2_AIT2FLSC,
            TABLE3_AT1FLSC,
            TABLE3_AIT2FLSC,
        ] {
            for (w, ((&var, &sd), &rmse)) in t[2].iter().zip(&t[3]).zip(&t[1]).enumerate() {
                assert!((var.sqrt() - sd).abs() / sd < 0.01, "window {w}");
                // SD ≤ RMSE up to rounding.
                assert!(sd <= rmse * 1.004, "window {w}");
            }
        }
        for (a, b) in [
            (TABLE2_AIT2FLSC, TABLE2_AT1FLSC),
            (TABLE3_AIT2FLSC, TABLE3_AT1FLSC),
        ] {
            for m in [0, 1, 3] {
                for (w, (x, y)) in a[m].iter().zip(&b[m]).enumerate() {
                    let r = x / y;
                    assert!((0.88..0.91).contains(&r), "metric {m} window {w}: {r}");
                }
            }
        }
        assert!(TABLE6.windows(2).all(|w| w[0].switch_s < w[1].switch_s));
        assert!(
            TABLE6
                .iter()
                .all(|r| r.ait2fls.0 < r.at1fls.0 && r.ait2fls.1 < r.at1fls.1)
        );
    }

    fn run_with(windows: Vec<WindowStats>) -> RunResult {
        RunResult {
            scenario: "paper-env1".into(),
            controller: ControllerKind::Ait2fls,
            steps: 0,
            metrics: sbw_controller::metrics::MetricsReport {
                overall: windows[0],
                windows,
            },
            step_results: Vec::new(),
            diverged: None,
            trace: None,
            theta: Vec::new(),
            wall_s: 0.0,
        }
    }

    fn window(w: usize, scale: f64) -> WindowStats {
        let t = TABLE2_AIT2FLSC;
        WindowStats {
            start_s: 30.0 * w as f64,
            end_s: 30.0 * (w + 1) as f64,
            mae: t[0][w] * scale,
            rmse: t[1][w] * scale,
            variance: t[2][w] * scale,
            sd: t[3][w] * scale,
            mean: 0.0,
            samples: 30_000,
        }
    }

    #[test]
    fn tables_2_3_beside_a_run() {
        let exact = run_with((0..6).map(|w| window(w, 1.0)).collect());
        let t = paper_comparison(&exact, "true angle").unwrap();
        assert!(t.contains("Table 2 (AIT2FLSC), true angle"), "{t}");
        assert!(t.contains("(150, 180]"), "{t}");
        assert!(t.contains("24 of 24 values within 1 %"), "{t}");
        assert!(!t.contains("note:"), "{t}");
        // Table 2 + 5 % against Table 3 (over 2 % off everywhere), in a run cut to two windows
        // plus a shorter third one.
        let mut cut: Vec<_> = (0..3).map(|w| window(w, 1.05)).collect();
        cut[2].end_s = 75.0;
        let mut r = run_with(cut);
        r.scenario = "paper-env2".into();
        let t = paper_comparison(&r, "x").unwrap();
        assert!(t.starts_with("\nTable 3 (AIT2FLSC)"), "{t}");
        assert!(!t.contains("(60, 75]"), "{t}");
        assert!(t.contains("scored 2 of the table's 6 windows"), "{t}");
        assert!(t.contains("0 of 8 values within 1 %"), "{t}");
        r.scenario = "clean-road".into();
        assert!(paper_comparison(&r, "x").is_none());
    }

    #[test]
    fn relative_difference() {
        assert!((rel(1.1, 1.0) - 0.1).abs() < 1e-12);
        assert!(rel(0.5, 1.0) < 0.0);
    }
}
