//! What a sweep leaves: the table on stdout, the CSV, and the RMSE/MAE plot against the first
//! axis.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::run::SweepResult;
use super::spec::SweepSpec;
use crate::plot::{Panel, Series, write_figure};

/// The human-readable table.
pub fn table(result: &SweepResult) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "{}", result.title);
    if !result.description.is_empty() {
        let _ = writeln!(s, "{}", result.description);
    }
    let widths: Vec<usize> = result
        .axes
        .iter()
        .map(|a| {
            result
                .runs
                .iter()
                .map(|r| r.params.get(a).map_or(0, String::len))
                .chain([a.len()])
                .max()
                .unwrap_or(8)
        })
        .collect();
    let mut head = String::new();
    for (a, w) in result.axes.iter().zip(&widths) {
        let _ = write!(head, "{a:<w$}  ");
    }
    let _ = writeln!(
        s,
        "{head}{:>6}  {:<8}  {:<9}  {:>11}  {:>11}  {:>11}",
        "seed", "ctrl", "status", "MAE", "RMSE", "SD"
    );
    for r in &result.runs {
        let mut line = String::new();
        for (a, w) in result.axes.iter().zip(&widths) {
            let _ = write!(line, "{:<w$}  ", r.params.get(a).map_or("", String::as_str));
        }
        let ctrl = r.controller.as_deref().unwrap_or("-");
        match (&r.overall, &r.diverged, &r.error) {
            (Some(o), _, _) => {
                let _ = writeln!(
                    s,
                    "{line}{:>6}  {ctrl:<8}  {:<9}  {:>11.4e}  {:>11.4e}  {:>11.4e}",
                    r.seed, r.status, o.mae, o.rmse, o.sd
                );
            }
            (None, Some(d), _) => {
                let _ = writeln!(
                    s,
                    "{line}{:>6}  {ctrl:<8}  {:<9}  at t = {:.3} s: {}",
                    r.seed, "DIVERGED", d.t, d.reason
                );
            }
            (None, None, e) => {
                let _ = writeln!(
                    s,
                    "{line}{:>6}  {ctrl:<8}  {:<9}  {}",
                    r.seed,
                    "INVALID",
                    e.as_deref().unwrap_or("")
                );
            }
        }
    }
    s
}

/// CSV of every run (one line per run; diverged and invalid runs have empty metrics).
pub fn csv(result: &SweepResult) -> String {
    let mut s = String::new();
    let mut head: Vec<String> = result.axes.clone();
    head.extend(
        [
            "seed",
            "controller",
            "status",
            "mae",
            "rmse",
            "variance",
            "sd",
            "diverged_at_s",
            "error",
            "wall_s",
        ]
        .map(String::from),
    );
    let _ = writeln!(s, "{}", head.join(","));
    let quote = |x: &str| {
        if x.contains([',', '"', '\n']) {
            format!("\"{}\"", x.replace('"', "\"\""))
        } else {
            x.to_owned()
        }
    };
    for r in &result.runs {
        let mut cells: Vec<String> = result
            .axes
            .iter()
            .map(|a| quote(r.params.get(a).map_or("", String::as_str)))
            .collect();
        cells.push(r.seed.to_string());
        cells.push(r.controller.clone().unwrap_or_default());
        cells.push(r.status.to_owned());
        match &r.overall {
            Some(o) => cells.extend([o.mae, o.rmse, o.variance, o.sd].map(|v| v.to_string())),
            None => cells.extend(std::iter::repeat_n(String::new(), 4)),
        }
        cells.push(
            r.diverged
                .as_ref()
                .map(|d| d.t.to_string())
                .unwrap_or_default(),
        );
        cells.push(quote(r.error.as_deref().unwrap_or("")));
        cells.push(format!("{:.3}", r.wall_s));
        let _ = writeln!(s, "{}", cells.join(","));
    }
    s
}

/// Plots overall RMSE and MAE against the first axis (numeric: its values; otherwise its level
/// index), one line per combination of the other axes (mean over seeds; diverged runs left out).
pub fn plot(result: &SweepResult, spec: &SweepSpec, stem: &Path) -> Result<Vec<PathBuf>, String> {
    let Some(first) = spec.axes.first() else {
        return Ok(Vec::new());
    };
    // Line label → level index → (x, RMSE, MAE) of each seed.
    type Points = Vec<(f64, f64, f64)>;
    let mut groups: BTreeMap<String, BTreeMap<usize, Points>> = BTreeMap::new();
    for r in &result.runs {
        let Some(o) = &r.overall else {
            continue;
        };
        let level = first
            .levels
            .iter()
            .position(|l| Some(&l.label) == r.params.get(&first.name))
            .unwrap_or(0);
        let x = r.x.unwrap_or(level as f64);
        let others: Vec<String> = result.axes[1..]
            .iter()
            .map(|a| format!("{}={}", a, r.params.get(a).map_or("", String::as_str)))
            .collect();
        let key = if others.is_empty() {
            "all".to_owned()
        } else {
            others.join(", ")
        };
        groups
            .entry(key)
            .or_default()
            .entry(level)
            .or_default()
            .push((x, o.rmse, o.mae));
    }
    let series = |pick: fn(&(f64, f64, f64)) -> f64| {
        groups
            .iter()
            .map(|(label, levels)| Series {
                label: label.clone(),
                points: levels
                    .values()
                    .map(|runs| {
                        let n = runs.len() as f64;
                        (runs[0].0, runs.iter().map(pick).sum::<f64>() / n)
                    })
                    .collect(),
                dashed: false,
            })
            .collect::<Vec<_>>()
    };
    let x_label = if first.levels.iter().all(|l| l.x.is_some()) {
        first.name.clone()
    } else {
        let names: Vec<String> = first
            .levels
            .iter()
            .enumerate()
            .map(|(i, l)| format!("{i}={}", l.label))
            .collect();
        format!("{} ({})", first.name, names.join(", "))
    };
    let panels = [
        Panel {
            title: format!("Overall RMSE against {}", first.name),
            x_label: x_label.clone(),
            y_label: "RMSE (rad)".into(),
            series: series(|p| p.1),
            markers: true,
        },
        Panel {
            title: format!("Overall MAE against {}", first.name),
            x_label,
            y_label: "MAE (rad)".into(),
            series: series(|p| p.2),
            markers: true,
        },
    ];
    write_figure(stem, &panels, 2)
}
