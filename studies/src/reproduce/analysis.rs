//! The runs against the paper: every number of Tables 2, 3, 5 and 6 compared, and the
//! paper's claims checked.

use sbw_sim::RunResult;
use sbw_sim::scenario::ControllerKind;
use serde::Serialize;

use super::experiments::find;
use crate::paper::{self, Metric, WindowTable};
pub use crate::paper::{TOLERANCE, window_label};

/// One number compared with the paper.
#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    /// `table2`, `table3`, `table5`, `table6`.
    pub table: &'static str,
    /// Experiment id.
    pub experiment: &'static str,
    /// Controller.
    pub controller: &'static str,
    /// Window (`[0, 30]`) or switch (`53 s`).
    pub window: String,
    /// `mae`, `rmse`, `variance`, `sd`, `overshoot`, `settling_time`.
    pub metric: &'static str,
    /// The paper's value.
    pub paper: f64,
    /// Ours (`None` when the run diverged or a step never settled).
    pub ours: Option<f64>,
    /// (ours − paper) / paper.
    pub relative_difference: Option<f64>,
    /// Tolerance for this table (`None`: not expected to reproduce).
    pub tolerance: Option<f64>,
    /// |relative difference| ≤ tolerance (`None` without a tolerance).
    pub within_tolerance: Option<bool>,
}

/// A claim of the paper checked on our runs.
#[derive(Debug, Clone, Serialize)]
pub struct Claim {
    /// Experiment id.
    pub experiment: &'static str,
    /// What is claimed.
    pub claim: String,
    /// Whether our runs show it.
    pub holds: bool,
    /// The numbers behind it.
    pub detail: String,
}

/// One run of the reproduction.
#[derive(Debug, Serialize)]
pub struct RunSummary {
    /// Experiment id.
    pub experiment: &'static str,
    /// Controller.
    pub controller: &'static str,
    /// The `sbw sim --json` object of the run.
    pub result: sbw_sim::output::SimJson,
}

/// Everything `sbw reproduce` found.
#[derive(Debug, Serialize)]
pub struct Reproduction {
    /// Every number compared with the paper.
    pub comparisons: Vec<Comparison>,
    /// The paper's qualitative claims.
    pub claims: Vec<Claim>,
    /// Entries of Tables 2-3 within tolerance / total.
    pub tables_2_3_within: (usize, usize),
    /// Every run.
    pub runs: Vec<RunSummary>,
    /// Wall time of all runs (s).
    pub wall_s: f64,
    /// Kept out of the JSON: the full runs (traces for plots).
    #[serde(skip)]
    pub results: Vec<(&'static str, RunResult)>,
}

fn metric_name(m: Metric) -> &'static str {
    match m {
        Metric::Mae => "mae",
        Metric::Rmse => "rmse",
        Metric::Variance => "variance",
        Metric::Sd => "sd",
    }
}

#[allow(clippy::too_many_arguments)] // one flat record of a comparison
fn compare(
    table: &'static str,
    experiment: &'static str,
    controller: ControllerKind,
    window: String,
    metric: &'static str,
    paper: f64,
    ours: Option<f64>,
    tolerance: Option<f64>,
) -> Comparison {
    let rel = ours.map(|o| (o - paper) / paper);
    Comparison {
        table,
        experiment,
        controller: controller.paper_name(),
        window,
        metric,
        paper,
        ours,
        relative_difference: rel,
        tolerance,
        within_tolerance: tolerance.map(|t| rel.is_some_and(|r| r.abs() <= t)),
    }
}

/// Compares the runs with the paper.
pub fn analyse(results: Vec<(&'static str, RunResult)>, wall_s: f64) -> Reproduction {
    let mut comparisons = Vec::new();
    let mut claims = Vec::new();
    tables_2_3(&results, &mut comparisons, &mut claims);
    table4_claims(&results, &mut claims);
    table5(&results, &mut comparisons, &mut claims);
    table6(&results, &mut comparisons, &mut claims);
    let t23: Vec<&Comparison> = comparisons
        .iter()
        .filter(|c| c.table == "table2" || c.table == "table3")
        .collect();
    let within = t23
        .iter()
        .filter(|c| c.within_tolerance == Some(true))
        .count();
    let runs = results
        .iter()
        .map(|(id, r)| RunSummary {
            experiment: id,
            controller: r.controller.name(),
            result: sbw_sim::output::SimJson::of(r),
        })
        .collect();
    Reproduction {
        tables_2_3_within: (within, t23.len()),
        comparisons,
        claims,
        runs,
        wall_s,
        results,
    }
}

/// Tables 2-3: every window and metric against the paper, and the claim that AIT2FLSC is better.
fn tables_2_3(
    results: &[(&'static str, RunResult)],
    comparisons: &mut Vec<Comparison>,
    claims: &mut Vec<Claim>,
) {
    let tables: [(&'static str, &'static str, WindowTable, WindowTable); 2] = [
        (
            "table2",
            "env1",
            paper::TABLE2_AT1FLSC,
            paper::TABLE2_AIT2FLSC,
        ),
        (
            "table3",
            "env2",
            paper::TABLE3_AT1FLSC,
            paper::TABLE3_AIT2FLSC,
        ),
    ];
    for (table, id, at1, ait2) in tables {
        let runs = [
            (
                ControllerKind::At1fls,
                at1,
                find(results, id, ControllerKind::At1fls),
            ),
            (
                ControllerKind::Ait2fls,
                ait2,
                find(results, id, ControllerKind::Ait2fls),
            ),
        ];
        if runs.iter().all(|r| r.2.is_none()) {
            continue;
        }
        for (kind, values, run) in runs {
            for (mi, m) in Metric::ALL.into_iter().enumerate() {
                for (w, &paper_value) in values[mi].iter().enumerate() {
                    let stats = run
                        .filter(|r| r.diverged.is_none())
                        .and_then(|r| r.metrics.windows.get(w));
                    let label =
                        stats.map_or_else(|| format!("window {}", w + 1), |s| window_label(w, s));
                    comparisons.push(compare(
                        table,
                        id,
                        kind,
                        label,
                        metric_name(m),
                        paper_value,
                        stats.map(|s| m.of(s)),
                        Some(TOLERANCE),
                    ));
                }
            }
        }
        // AIT2FLSC better than AT1FLSC in every window and metric.
        if let (Some(a), Some(b)) = (runs[1].2, runs[0].2) {
            let mut worse = Vec::new();
            for (i, (wa, wb)) in a.metrics.windows.iter().zip(&b.metrics.windows).enumerate() {
                for m in Metric::ALL {
                    if m.of(wa) >= m.of(wb) {
                        worse.push(format!("{} {}", window_label(i, wa), m.label()));
                    }
                }
            }
            let ratio = a.metrics.overall.rmse / b.metrics.overall.rmse;
            claims.push(Claim {
                experiment: id,
                claim:
                    "AIT2FLSC has smaller MAE, RMSE, variance and SD than AT1FLSC in every window"
                        .into(),
                holds: worse.is_empty() && a.diverged.is_none() && b.diverged.is_none(),
                detail: if worse.is_empty() {
                    format!("overall RMSE ratio AIT2FLSC / AT1FLSC = {ratio:.3} (paper ≈ 0.89)")
                } else {
                    format!("not better in: {}", worse.join(", "))
                },
            });
        }
    }
}

/// Table 4 has no numbers: the paper's story before and after the friction change.
fn table4_claims(results: &[(&'static str, RunResult)], claims: &mut Vec<Claim>) {
    for id in ["case1", "case2"] {
        let (Some(n), Some(a)) = (
            find(results, id, ControllerKind::Nastsm),
            find(results, id, ControllerKind::Ait2fls),
        ) else {
            continue;
        };
        let w = |r: &RunResult, i: usize| r.metrics.windows.get(i).map_or(f64::NAN, |w| w.rmse);
        let before = w(a, 0) / w(n, 0);
        let after = w(a, 1) / w(n, 1);
        claims.push(Claim {
            experiment: id,
            claim: "NASTSM and AIT2FLSC are similar on [0, 100] s".into(),
            holds: (0.67..=1.5).contains(&before),
            detail: format!(
                "RMSE AIT2FLSC {:.3e} vs NASTSM {:.3e} (ratio {before:.2}; 'similar' = within a factor 1.5)",
                w(a, 0),
                w(n, 0)
            ),
        });
        claims.push(Claim {
            experiment: id,
            claim: "AIT2FLSC is better than NASTSM on (100, 200] s, after the friction change"
                .into(),
            holds: after < 1.0
                && a.metrics
                    .windows
                    .get(1)
                    .zip(n.metrics.windows.get(1))
                    .is_some_and(|(x, y)| x.mae < y.mae),
            detail: format!(
                "RMSE AIT2FLSC {:.3e} vs NASTSM {:.3e} (ratio {after:.2})",
                w(a, 1),
                w(n, 1)
            ),
        });
    }
}

/// Table 5 (HIL sine): the whole run against the paper, and the claim that AIT2FLSC is better.
fn table5(
    results: &[(&'static str, RunResult)],
    comparisons: &mut Vec<Comparison>,
    claims: &mut Vec<Claim>,
) {
    for (kind, values) in [
        (ControllerKind::Ait2fls, paper::TABLE5_AIT2FLSC),
        (ControllerKind::At1fls, paper::TABLE5_AT1FLSC),
    ] {
        if let Some(r) = find(results, "hil-sine", kind) {
            for (mi, m) in Metric::ALL.into_iter().enumerate() {
                let ours = r.diverged.is_none().then(|| m.of(&r.metrics.overall));
                comparisons.push(compare(
                    "table5",
                    "hil-sine",
                    kind,
                    "whole run".into(),
                    metric_name(m),
                    values[mi],
                    ours,
                    None,
                ));
            }
        }
    }
    if let (Some(a), Some(b)) = (
        find(results, "hil-sine", ControllerKind::Ait2fls),
        find(results, "hil-sine", ControllerKind::At1fls),
    ) {
        let better = Metric::ALL
            .iter()
            .all(|&m| m.of(&a.metrics.overall) < m.of(&b.metrics.overall));
        claims.push(Claim {
            experiment: "hil-sine",
            claim: "AIT2FLSC better than AT1FLSC in every metric (Table 5)".into(),
            holds: better,
            detail: format!(
                "RMSE {:.3e} vs {:.3e}",
                a.metrics.overall.rmse, b.metrics.overall.rmse
            ),
        });
    }
}

/// Table 6 (HIL steps): overshoot and settling per switch, and the claim that AIT2FLSC is better.
fn table6(
    results: &[(&'static str, RunResult)],
    comparisons: &mut Vec<Comparison>,
    claims: &mut Vec<Claim>,
) {
    for kind in [ControllerKind::At1fls, ControllerKind::Ait2fls] {
        let Some(r) = find(results, "hil-step", kind) else {
            continue;
        };
        for row in paper::TABLE6 {
            let ours = r
                .step_results
                .iter()
                .find(|s| (s.switch_s - row.switch_s).abs() < 1e-9 && r.diverged.is_none());
            let (po, ps) = if kind == ControllerKind::Ait2fls {
                row.ait2fls
            } else {
                row.at1fls
            };
            let label = format!("{} s: {} → {} rad", row.switch_s, row.from, row.to);
            comparisons.push(compare(
                "table6",
                "hil-step",
                kind,
                label.clone(),
                "overshoot",
                po,
                ours.map(|s| s.overshoot),
                None,
            ));
            comparisons.push(compare(
                "table6",
                "hil-step",
                kind,
                label,
                "settling_time",
                ps,
                ours.and_then(|s| s.settling_time_s),
                None,
            ));
        }
    }
    if let (Some(a), Some(b)) = (
        find(results, "hil-step", ControllerKind::Ait2fls),
        find(results, "hil-step", ControllerKind::At1fls),
    ) {
        let pairs: Vec<_> = a.step_results.iter().zip(&b.step_results).collect();
        let overshoot = pairs.iter().all(|(x, y)| x.overshoot < y.overshoot);
        let settle = pairs.iter().all(
            |(x, y)| matches!((x.settling_time_s, y.settling_time_s), (Some(p), Some(q)) if p < q),
        );
        claims.push(Claim {
            experiment: "hil-step",
            claim: "AIT2FLSC has smaller overshoot and shorter settling than AT1FLSC at every switch (Table 6)".into(),
            holds: overshoot && settle && !pairs.is_empty(),
            detail: format!("overshoot smaller at every switch: {overshoot}; settling shorter: {settle}"),
        });
    }
}
