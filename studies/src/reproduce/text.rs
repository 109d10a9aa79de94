//! The reproduction as text: the tables side by side with the paper and the claims, plain for
//! the terminal or as Markdown for the report.

use std::fmt::Write as _;

use super::analysis::{Comparison, Reproduction, TOLERANCE, window_label};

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

pub(super) fn other_tables(rep: &Reproduction, md: bool) -> String {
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

pub(super) fn table4(rep: &Reproduction, md: bool) -> String {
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

pub(super) fn claims_text(rep: &Reproduction, md: bool) -> String {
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
