//! `sbw faults [MATRIX.toml] [--json] [--transport T] [--filter NAME]`: the fault matrix.
//!
//! Every case of the matrix (deploy/faults/matrix.toml, see [`matrix`]) runs once per transport
//! as a short realtime `sbw run` of the multi-process graph ([`run`]): the case's fault plans
//! are installed in the nodes' transports (`[bus] faults`, through the manifest's per-node
//! `faults`), kills and garbage come from this process, and the recording, the nodes' fault
//! counters, the exit statuses and the stderr of every process are checked against the case's
//! pass criteria. The fault-free baseline runs first over each transport; MAE ratios compare
//! with it. A table (or one JSON object) goes to stdout, progress to stderr; the exit status is
//! 1 if any case failed.

pub mod matrix;
pub mod observe;
pub mod run;

use std::fmt::Write as _;

use anyhow::Result;
use sbw_bus::TransportKind;
use serde::Serialize;

pub use matrix::{DEFAULT_MATRIX, Matrix};
pub use run::CaseResult;

/// The `--json` object.
#[derive(Debug, Serialize)]
pub struct FaultsJson {
    /// One entry per case and transport.
    pub cases: Vec<CaseResult>,
}

/// Runs the selected cases of `m`; progress on stderr when `progress`.
pub fn run_matrix(
    m: &Matrix,
    transport: Option<TransportKind>,
    filter: Option<&str>,
    out: &std::path::Path,
    progress: bool,
    stop: &sbw_runtime::StopFlag,
) -> Result<Vec<CaseResult>> {
    let selected: Vec<&matrix::Case> = m
        .cases
        .iter()
        .filter(|c| filter.is_none_or(|f| c.name.contains(f)))
        .collect();
    if selected.is_empty() {
        anyhow::bail!(
            "--filter {:?}: no case matches (cases: {})",
            filter.unwrap_or(""),
            m.cases
                .iter()
                .map(|c| c.name.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    let needs_baseline = selected.iter().any(|c| c.pass.mae_ratio_max.is_some());
    let baseline = m.cases.iter().find(|c| c.baseline);
    let mut order: Vec<&matrix::Case> = Vec::new();
    if let Some(b) = baseline.filter(|b| needs_baseline || selected.contains(b)) {
        order.push(b);
    }
    order.extend(selected.iter().copied().filter(|c| !c.baseline));
    let mut runs = Vec::new();
    for c in &order {
        for t in m.transports(c) {
            if transport.is_none_or(|x| x == *t) {
                runs.push((*c, *t));
            }
        }
    }
    if runs.is_empty() {
        anyhow::bail!("--transport {:?}: no selected case runs over it", transport);
    }
    std::fs::create_dir_all(out)?;
    let mut baseline_mae: Vec<(TransportKind, f64)> = Vec::new();
    let mut results = Vec::new();
    let total = runs.len();
    for (i, (c, t)) in runs.into_iter().enumerate() {
        if stop.is_set() {
            eprintln!(
                "sbw faults: interrupted: {} of {total} runs not started",
                total - i
            );
            break;
        }
        if progress {
            eprintln!("sbw faults: [{}/{total}] {} over {t} ...", i + 1, c.name);
        }
        let ctx = run::RunCtx {
            matrix: m,
            case: c,
            transport: t,
            index: i,
            out,
            baseline_mae: baseline_mae.iter().find(|(x, _)| *x == t).map(|(_, v)| *v),
            stop,
        };
        let r = run::run_case(&ctx);
        if c.baseline
            && let Some(mae) = r.observed.mae.filter(|_| r.pass)
        {
            baseline_mae.push((t, mae));
        }
        if progress {
            eprintln!(
                "sbw faults: [{}/{total}] {} over {t}: {} in {:.1} s{}",
                i + 1,
                c.name,
                if r.pass { "pass" } else { "FAIL" },
                r.observed.wall_s,
                if r.pass {
                    String::new()
                } else {
                    format!(": {}", r.failures.join("; "))
                }
            );
        }
        results.push(r);
    }
    Ok(results)
}

fn observed_line(r: &CaseResult) -> String {
    let o = &r.observed;
    let mut s = String::new();
    if let Some(m) = o.mae {
        let _ = write!(s, "MAE {m:.2e}");
        if let Some(x) = o.mae_ratio {
            let _ = write!(s, " ({x:.2}x)");
        }
    } else {
        let _ = write!(s, "exit {:?}", o.exit_code);
    }
    if let Some(t) = o.time_to_safe_ms {
        let _ = write!(s, "; safe in {t:.1} ms");
        if let Some(b) = o.safe_bound_ms {
            let _ = write!(s, " (<= {b:.1})");
        }
    }
    let inj: u64 = o
        .injected
        .values()
        .map(sbw_bus::FaultCounts::injected)
        .sum();
    if inj > 0 {
        let _ = write!(s, "; injected {inj}");
    }
    let g: u64 = o.garbage.values().sum();
    if g > 0 {
        let _ = write!(s, "; garbage {g}");
    }
    if let Some(c) = o.nodes.get("controller") {
        let _ = write!(
            s,
            "; ctrl e2e ok {} corrupt {} lost {}",
            c.e2e.ok, c.e2e.corrupt, c.e2e.lost
        );
    }
    if let Some(c) = o.recorder.get("sensor") {
        let _ = write!(s, "; rec sensor {} (gaps {})", c.recorded, c.missing);
    }
    if let Some(p) = &o.partitioned {
        let _ = write!(s, "; link cut: {p}");
    }
    if let Some(k) = &o.killed {
        let _ = write!(s, "; killed {k}");
    }
    if !o.restarted.is_empty() {
        let _ = write!(s, "; restarted {:?}", o.restarted);
    }
    s
}

/// The table.
pub fn table(results: &[CaseResult]) -> String {
    let mut s = String::new();
    let w = results
        .iter()
        .map(|r| r.name.len())
        .max()
        .unwrap_or(4)
        .max(4);
    let _ = writeln!(
        s,
        "{:<w$}  {:<8}  {:<4}  expected / observed",
        "case", "transport", "pass"
    );
    for r in results {
        let _ = writeln!(
            s,
            "{:<w$}  {:<8}  {:<4}  expect: {}",
            r.name,
            r.transport,
            if r.pass { "ok" } else { "FAIL" },
            r.expect
        );
        let _ = writeln!(
            s,
            "{:<w$}  {:<8}  {:<4}  seen:   {}",
            "",
            "",
            "",
            observed_line(r)
        );
        for f in &r.failures {
            let _ = writeln!(s, "{:<w$}  {:<8}  {:<4}  failed: {f}", "", "", "");
        }
    }
    let failed = results.iter().filter(|r| !r.pass).count();
    let _ = writeln!(s, "{} of {} passed", results.len() - failed, results.len());
    s
}
