//! `sbw reproduce`: the paper's experiments with the controllers it compares, run in parallel,
//! against its tables.
//!
//! | experiment   | scenario            | controllers          | paper            |
//! |--------------|---------------------|----------------------|------------------|
//! | env1         | paper-env1.toml     | AT1FLSC, AIT2FLSC    | Table 2, Fig. 7  |
//! | env2         | paper-env2.toml     | AT1FLSC, AIT2FLSC    | Table 3, Fig. 8  |
//! | case1, case2 | nastsm-case*.toml   | NASTSM, AIT2FLSC     | Table 4, Figs 9-10 (no numbers) |
//! | hil-sine     | hil-sine.toml       | AT1FLSC, AIT2FLSC    | Table 5, Fig. 12 |
//! | hil-step     | hil-step.toml       | AT1FLSC, AIT2FLSC    | Table 6, Fig. 14 |
//!
//! Tables 2-3 are expected within 1 % (relative difference |ours − paper| / paper). Table 4
//! has no numbers: the check is the paper's claim (similar before the friction change at 100 s,
//! AIT2FLSC better after). Tables 5-6 come from hardware whose dynamics the paper does not give:
//! they are compared, and flagged as not expected to reproduce.
//!
//! The scenario files are compiled into the binary (so `sbw reproduce` works from any
//! directory); `--scenarios DIR` reads them from disk instead. With `--out` the time series are
//! recorded every 10 ms (instead of the scenarios' 1 ms) to keep twelve runs in memory.

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result, anyhow};
use rayon::prelude::*;
use serde::Serialize;

use crate::paper::{self, Metric, WindowTable};
use crate::progress::Progress;
use sbw_sim::scenario::{ControllerKind, Scenario};
use sbw_sim::{RunOptions, RunResult, run};

/// Tolerance of Tables 2-3 (relative).
pub const TOLERANCE: f64 = 0.01;

/// One experiment of the paper.
#[derive(Debug, Clone, Copy)]
pub struct Experiment {
    /// Short id.
    pub id: &'static str,
    /// Scenario file name.
    pub file: &'static str,
    /// The file, compiled in.
    pub source: &'static str,
    /// The controllers compared (baseline first).
    pub controllers: [ControllerKind; 2],
    /// Where it is in the paper.
    pub paper: &'static str,
}

/// The paper's experiments.
pub const EXPERIMENTS: [Experiment; 6] = [
    Experiment {
        id: "env1",
        file: "paper-env1.toml",
        source: include_str!("../../deploy/scenarios/paper-env1.toml"),
        controllers: [ControllerKind::At1fls, ControllerKind::Ait2fls],
        paper: "Table 2, Fig. 7",
    },
    Experiment {
        id: "env2",
        file: "paper-env2.toml",
        source: include_str!("../../deploy/scenarios/paper-env2.toml"),
        controllers: [ControllerKind::At1fls, ControllerKind::Ait2fls],
        paper: "Table 3, Fig. 8",
    },
    Experiment {
        id: "case1",
        file: "nastsm-case1.toml",
        source: include_str!("../../deploy/scenarios/nastsm-case1.toml"),
        controllers: [ControllerKind::Nastsm, ControllerKind::Ait2fls],
        paper: "Table 4 Case 1, Fig. 9",
    },
    Experiment {
        id: "case2",
        file: "nastsm-case2.toml",
        source: include_str!("../../deploy/scenarios/nastsm-case2.toml"),
        controllers: [ControllerKind::Nastsm, ControllerKind::Ait2fls],
        paper: "Table 4 Case 2, Fig. 10",
    },
    Experiment {
        id: "hil-sine",
        file: "hil-sine.toml",
        source: include_str!("../../deploy/scenarios/hil-sine.toml"),
        controllers: [ControllerKind::At1fls, ControllerKind::Ait2fls],
        paper: "Table 5, Fig. 12",
    },
    Experiment {
        id: "hil-step",
        file: "hil-step.toml",
        source: include_str!("../../deploy/scenarios/hil-step.toml"),
        controllers: [ControllerKind::At1fls, ControllerKind::Ait2fls],
        paper: "Table 6, Figs. 13-14",
    },
];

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

/// Loads the scenario of an experiment (compiled in, or from `dir`).
pub fn scenario_of(e: &Experiment, dir: Option<&Path>) -> Result<Scenario> {
    match dir {
        None => Scenario::from_toml_str(e.source, e.file).map_err(anyhow::Error::new),
        Some(d) => Scenario::load(&d.join(e.file)).map_err(anyhow::Error::new),
    }
}

/// Runs the experiments `ids` (all when empty) with both controllers each, in parallel.
pub fn run_experiments(
    ids: &[&str],
    dir: Option<&Path>,
    trace: bool,
    progress: &Progress,
) -> Result<Vec<(&'static str, RunResult)>> {
    let mut jobs = Vec::new();
    for e in EXPERIMENTS
        .iter()
        .filter(|e| ids.is_empty() || ids.contains(&e.id))
    {
        let mut s = scenario_of(e, dir)?;
        if trace {
            s.output.record_period = s.output.record_period.max(1e-2);
        }
        for &c in &e.controllers {
            jobs.push((e.id, s.clone(), c));
        }
    }
    jobs.par_iter()
        .map(|(id, s, c)| {
            run(s, *c, RunOptions { trace }, &mut progress.run_callback())
                .map(|r| (*id, r))
                .map_err(|e| anyhow!("{id} {c}: field `{}`: {}", e.field, e.message()))
        })
        .collect()
}

/// Total control steps of the experiments `ids`, for the progress bar.
pub fn total_steps(ids: &[&str], dir: Option<&Path>) -> u64 {
    EXPERIMENTS
        .iter()
        .filter(|e| ids.is_empty() || ids.contains(&e.id))
        .filter_map(|e| scenario_of(e, dir).ok())
        .map(|s| 2 * s.steps())
        .sum()
}

fn find<'a>(
    results: &'a [(&'static str, RunResult)],
    id: &str,
    c: ControllerKind,
) -> Option<&'a RunResult> {
    results
        .iter()
        .find(|(i, r)| *i == id && r.controller == c)
        .map(|(_, r)| r)
}

fn metric_of(w: &sbw_controller::metrics::WindowStats, m: Metric) -> f64 {
    match m {
        Metric::Mae => w.mae,
        Metric::Rmse => w.rmse,
        Metric::Variance => w.variance,
        Metric::Sd => w.sd,
    }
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

fn window_label(i: usize, w: &sbw_controller::metrics::WindowStats) -> String {
    let open = if i == 0 { '[' } else { '(' };
    format!("{open}{}, {}]", w.start_s, w.end_s)
}

/// Compares the runs with the paper.
pub fn analyse(results: Vec<(&'static str, RunResult)>, wall_s: f64) -> Reproduction {
    let mut comparisons = Vec::new();
    let mut claims = Vec::new();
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
                find(&results, id, ControllerKind::At1fls),
            ),
            (
                ControllerKind::Ait2fls,
                ait2,
                find(&results, id, ControllerKind::Ait2fls),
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
                        stats.map(|s| metric_of(s, m)),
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
                    if metric_of(wa, m) >= metric_of(wb, m) {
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
    // Table 4: no numbers; the paper's story.
    for id in ["case1", "case2"] {
        let (Some(n), Some(a)) = (
            find(&results, id, ControllerKind::Nastsm),
            find(&results, id, ControllerKind::Ait2fls),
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
    // Table 5.
    for (kind, values) in [
        (ControllerKind::Ait2fls, paper::TABLE5_AIT2FLSC),
        (ControllerKind::At1fls, paper::TABLE5_AT1FLSC),
    ] {
        if let Some(r) = find(&results, "hil-sine", kind) {
            for (mi, m) in Metric::ALL.into_iter().enumerate() {
                let ours = r
                    .diverged
                    .is_none()
                    .then(|| metric_of(&r.metrics.overall, m));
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
        find(&results, "hil-sine", ControllerKind::Ait2fls),
        find(&results, "hil-sine", ControllerKind::At1fls),
    ) {
        let better = Metric::ALL
            .iter()
            .all(|&m| metric_of(&a.metrics.overall, m) < metric_of(&b.metrics.overall, m));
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
    // Table 6.
    for kind in [ControllerKind::At1fls, ControllerKind::Ait2fls] {
        let Some(r) = find(&results, "hil-step", kind) else {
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
        find(&results, "hil-step", ControllerKind::Ait2fls),
        find(&results, "hil-step", ControllerKind::At1fls),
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

fn pct(x: Option<f64>) -> String {
    x.map_or_else(|| "—".to_owned(), |r| format!("{:+.2} %", 100.0 * r))
}

fn num(x: Option<f64>) -> String {
    x.map_or_else(|| "—".to_owned(), |v| format!("{v:.3e}"))
}

/// Tables 2-3 side by side with the paper, as text (`md`: Markdown table syntax).
pub fn window_tables(rep: &Reproduction, md: bool) -> String {
    let mut s = String::new();
    for (table, title) in [
        ("table2", "Table 2 (Environment 1)"),
        ("table3", "Table 3 (Environment 2)"),
    ] {
        let rows: Vec<&Comparison> = rep
            .comparisons
            .iter()
            .filter(|c| c.table == table)
            .collect();
        if rows.is_empty() {
            continue;
        }
        let _ = writeln!(
            s,
            "\n{}{title}: ours against the paper (tolerance ±{} %)\n",
            if md { "### " } else { "" },
            TOLERANCE * 100.0
        );
        if md {
            let _ = writeln!(
                s,
                "| metric | controller | window | paper | ours | difference | within |"
            );
            let _ = writeln!(s, "|---|---|---|---:|---:|---:|:---:|");
        } else {
            let _ = writeln!(
                s,
                "{:<9} {:<9} {:<11} {:>10} {:>10} {:>9}  ok",
                "metric", "ctrl", "window", "paper", "ours", "diff"
            );
        }
        for c in rows {
            let ok = match c.within_tolerance {
                Some(true) => "yes",
                Some(false) => "NO",
                None => "-",
            };
            if md {
                let _ = writeln!(
                    s,
                    "| {} | {} | {} | {:.3e} | {} | {} | {ok} |",
                    c.metric,
                    c.controller,
                    c.window,
                    c.paper,
                    num(c.ours),
                    pct(c.relative_difference)
                );
            } else {
                let _ = writeln!(
                    s,
                    "{:<9} {:<9} {:<11} {:>10.3e} {:>10} {:>9}  {ok}",
                    c.metric,
                    c.controller,
                    c.window,
                    c.paper,
                    num(c.ours),
                    pct(c.relative_difference)
                );
            }
        }
    }
    s
}

fn other_tables(rep: &Reproduction, md: bool) -> String {
    let mut s = String::new();
    for (table, title) in [
        (
            "table5",
            "Table 5 (HIL sine): not expected to reproduce (different hardware)",
        ),
        (
            "table6",
            "Table 6 (HIL steps): not expected to reproduce (different hardware)",
        ),
    ] {
        let rows: Vec<&Comparison> = rep
            .comparisons
            .iter()
            .filter(|c| c.table == table)
            .collect();
        if rows.is_empty() {
            continue;
        }
        let _ = writeln!(s, "\n{}{title}\n", if md { "### " } else { "" });
        if md {
            let _ = writeln!(
                s,
                "| controller | case | metric | paper | ours | difference |"
            );
            let _ = writeln!(s, "|---|---|---|---:|---:|---:|");
        }
        for c in rows {
            if md {
                let _ = writeln!(
                    s,
                    "| {} | {} | {} | {:.4} | {} | {} |",
                    c.controller,
                    c.window,
                    c.metric,
                    c.paper,
                    c.ours.map_or_else(|| "—".into(), |v| format!("{v:.4}")),
                    pct(c.relative_difference)
                );
            } else {
                let _ = writeln!(
                    s,
                    "{:<9} {:<24} {:<14} {:>9.4} {:>10} {:>10}",
                    c.controller,
                    c.window,
                    c.metric,
                    c.paper,
                    c.ours.map_or_else(|| "—".into(), |v| format!("{v:.4}")),
                    pct(c.relative_difference)
                );
            }
        }
    }
    s
}

fn table4(rep: &Reproduction, md: bool) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "\n{}Table 4 cases (the paper prints the friction cases, not metrics): ours\n",
        if md { "### " } else { "" }
    );
    if md {
        let _ = writeln!(
            s,
            "| case | controller | window | MAE | RMSE | variance | SD |"
        );
        let _ = writeln!(s, "|---|---|---|---:|---:|---:|---:|");
    }
    for (id, r) in &rep.results {
        if !id.starts_with("case") {
            continue;
        }
        for (i, w) in r.metrics.windows.iter().enumerate() {
            let label = window_label(i, w);
            if md {
                let _ = writeln!(
                    s,
                    "| {id} | {} | {label} | {:.3e} | {:.3e} | {:.3e} | {:.3e} |",
                    r.controller.paper_name(),
                    w.mae,
                    w.rmse,
                    w.variance,
                    w.sd
                );
            } else {
                let _ = writeln!(
                    s,
                    "{id:<6} {:<9} {label:<11} MAE {:.3e}  RMSE {:.3e}  var {:.3e}  SD {:.3e}",
                    r.controller.paper_name(),
                    w.mae,
                    w.rmse,
                    w.variance,
                    w.sd
                );
            }
        }
    }
    s
}

fn claims_text(rep: &Reproduction, md: bool) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "\n{}The paper's claims on our runs\n",
        if md { "### " } else { "" }
    );
    for c in &rep.claims {
        let mark = if c.holds { "holds" } else { "DOES NOT HOLD" };
        let _ = writeln!(
            s,
            "{}{}: {} — {mark} ({})",
            if md { "- " } else { "  " },
            c.experiment,
            c.claim,
            c.detail
        );
    }
    s
}

/// The text `sbw reproduce` prints.
pub fn summary_text(rep: &Reproduction) -> String {
    let mut s = String::new();
    let (w, n) = rep.tables_2_3_within;
    let _ = writeln!(
        s,
        "Reproduction of the paper: {w} of {n} entries of Tables 2-3 within ±{} % ({} runs, {:.1} s wall)",
        TOLERANCE * 100.0,
        rep.results.len(),
        rep.wall_s
    );
    for (id, r) in &rep.results {
        if let Some(d) = &r.diverged {
            let _ = writeln!(
                s,
                "  {id} {}: DIVERGED at t = {:.3} s: {}",
                r.controller, d.t, d.reason
            );
        }
    }
    s.push_str(&window_tables(rep, false));
    s.push_str(&table4(rep, false));
    s.push_str(&other_tables(rep, false));
    s.push_str(&claims_text(rep, false));
    s
}

const NOTES: &str = "
## What does not reproduce, and why

- **Tables 5 and 6 (HIL)** come from a dSPACE rig with a servo motor, a reducer and a linear
  sensor whose dynamics the paper does not give. Our `hil-*` scenarios are a stand-in: the
  Section 5 plant with one LuGre friction level, sensor noise (2 mrad), the Section 6 Kalman
  filter and controller parameters, at 1 kHz. The comparison AIT2FLSC vs AT1FLSC is
  meaningful; the absolute numbers are not expected to match. Table 5 is also internally
  inconsistent (SD 3.68e-2 > RMSE 1.11e-2 is impossible for one error signal), and the text
  gives 0.2532 rad for an overshoot that Table 6 prints as 0.1952.
- **Ideal steps** make the Nussbaum gain of the Section 6 controller run away on the stand-in
  plant (|e| = 0.3 rad is 3 ε at the switch); the `hil-step` reference therefore moves by a 2 s
  minimum-jerk blend. Settling times count from the switch and include that blend.
- **Table 4 / NASTSM**: the paper prints the friction cases but no metrics, and Eq. 59 is
  incomplete (no δ̈_d, no λė, no self-aligning torque, no h(0)). We run the literal reading,
  with the friction compensation identified on [0, 100] s (Coulomb 10 N·m) and not updated
  afterwards: the paper's argument is that NASTSM depends on an accurate friction torque. Fed
  the true friction torque (`controller.nastsm.friction = { kind = \"input\" }`, an oracle no
  real controller has), NASTSM is better than AIT2FLSC after 100 s.
- **The IT2 advantage** over AT1FLSC is to a large part a gain effect (see the caveat in
  paper-notes.md): `sbw sweep --preset fairness` separates it from the footprint of uncertainty.
";

/// Writes `report.md` with the plots into `dir`; returns its path.
pub fn write_report(rep: &Reproduction, dir: &Path) -> Result<PathBuf> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    crate::figures::warn_if_no_font();
    let mut md = String::new();
    let (w, n) = rep.tables_2_3_within;
    let _ = writeln!(
        md,
        "# sbw reproduce: the paper's experiments against its tables\n"
    );
    let _ = writeln!(
        md,
        "**{w} of {n}** entries of Tables 2-3 are within ±{} % of the paper. {} runs, {:.1} s of wall time in total.\n",
        TOLERANCE * 100.0,
        rep.results.len(),
        rep.wall_s
    );
    md.push_str(&claims_text(rep, true));
    md.push_str(&window_tables(rep, true));
    md.push_str(&table4(rep, true));
    md.push_str(&other_tables(rep, true));
    md.push_str(NOTES);
    let _ = writeln!(
        md,
        "\n## Figures (like the paper's Figs. 7-10, 12 and 14)\n"
    );
    for e in EXPERIMENTS {
        let runs: Vec<(&str, &sbw_sim::Trace)> = e
            .controllers
            .iter()
            .filter_map(|&c| find(&rep.results, e.id, c))
            .filter_map(|r| r.trace.as_ref().map(|t| (r.controller.paper_name(), t)))
            .collect();
        if runs.is_empty() {
            continue;
        }
        let stem = dir.join(format!("fig-{}", e.id));
        crate::plot::write_figure(&stem, &crate::plot::paper_panels(&runs), 2)
            .map_err(|e| anyhow!("plotting: {e}"))?;
        let _ = writeln!(
            md,
            "### {} ({})\n\n![{}](fig-{}.png)\n",
            e.id, e.paper, e.id, e.id
        );
        for (id, r) in rep.results.iter().filter(|(id, _)| *id == e.id) {
            sbw_sim::output::write_trace_csv(r, dir, &format!("{id}-{}", r.controller))?;
        }
    }
    let _ = writeln!(
        md,
        "\n## Runs\n\n| experiment | controller | steps | wall (s) | status |\n|---|---|---:|---:|---|"
    );
    for (id, r) in &rep.results {
        let status = r.diverged.as_ref().map_or_else(
            || "ok".to_owned(),
            |d| format!("diverged at {:.3} s: {}", d.t, d.reason),
        );
        let _ = writeln!(
            md,
            "| {id} | {} | {} | {:.2} | {status} |",
            r.controller.paper_name(),
            r.steps,
            r.wall_s
        );
    }
    let path = dir.join("report.md");
    std::fs::write(&path, md).with_context(|| format!("writing {}", path.display()))?;
    Ok(path)
}

/// `sbw reproduce`.
pub fn command(out: Option<&Path>, json: bool, scenarios: Option<&Path>) -> Result<ExitCode> {
    let progress = Progress::new(total_steps(&[], scenarios), "reproduce", !json);
    let start = std::time::Instant::now();
    let results = run_experiments(&[], scenarios, out.is_some(), &progress)?;
    progress.finish();
    let rep = analyse(results, start.elapsed().as_secs_f64());
    if let Some(dir) = out {
        let path = write_report(&rep, dir)?;
        tracing::info!(file = %path.display(), "wrote the report");
        if !json {
            eprintln!("report: {}", path.display());
        }
    }
    let mut stdout = std::io::stdout().lock();
    if json {
        serde_json::to_writer(&mut stdout, &rep)?;
        writeln!(stdout)?;
    } else {
        write!(stdout, "{}", summary_text(&rep))?;
    }
    let (w, n) = rep.tables_2_3_within;
    Ok(if w == n {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(3)
    })
}
