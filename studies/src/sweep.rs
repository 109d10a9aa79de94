//! Parameter studies: many variants of a scenario, run in parallel on all cores (rayon).
//!
//! A variant is the scenario's TOML value tree with some dotted paths set to other values, then
//! deserialised and validated like a file, so any parameter can be varied and a bad path or
//! value is reported by name. The base tree is the scenario *re-serialised*, so every field
//! exists explicitly (defaults and presets expanded: `plant.friction.segments[2].fc` works on
//! a file that says `preset = "table1_environment1"`).
//!
//! Axes (one per `--vary`, or named levels of a preset) span a grid (cartesian product); each
//! grid point runs with every Monte Carlo seed. A run that diverges is reported as diverged
//! (no numbers), a variant that does not validate as invalid with the reason.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use rayon::prelude::*;
use serde::Serialize;
use thiserror::Error;

use crate::progress::Progress;
use sbw_sim::output::{OverallJson, WindowJson};
use sbw_sim::scenario::{ControllerKind, Scenario};
use sbw_sim::toml_loc::{Segment, format_path, parse_path};
use sbw_sim::{Divergence, RunOptions, run};

/// A bad `--vary` or path.
#[derive(Debug, Error, PartialEq)]
pub enum SweepError {
    /// `--vary` is not `PARAM=V1,V2,...`.
    #[error("--vary `{arg}`: {reason}")]
    Syntax {
        /// The argument.
        arg: String,
        /// What is wrong.
        reason: String,
    },
    /// The path cannot be set in the scenario tree.
    #[error("parameter `{path}`: {reason}")]
    Path {
        /// The dotted path.
        path: String,
        /// What is wrong.
        reason: String,
    },
}

/// One value of an axis: a label and the assignments it makes.
#[derive(Debug, Clone, PartialEq)]
pub struct Level {
    /// Shown in tables and plots.
    pub label: String,
    /// Numeric position for plots (the value, when it is a number).
    pub x: Option<f64>,
    /// `(dotted path, value)` pairs.
    pub assignments: Vec<(String, toml::Value)>,
}

/// One dimension of the grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// Name (the parameter path for `--vary`).
    pub name: String,
    /// Its values.
    pub levels: Vec<Level>,
}

/// A whole study.
#[derive(Debug, Clone)]
pub struct SweepSpec {
    /// Title.
    pub title: String,
    /// What the study asks (printed and written into the outputs).
    pub description: String,
    /// The scenario's (explicit) value tree.
    pub base: toml::Value,
    /// The grid.
    pub axes: Vec<Axis>,
    /// Monte Carlo seeds.
    pub seeds: Vec<u64>,
}

/// Splits `a,b,[1,2],"x,y"` at top-level commas.
fn split_values(s: &str) -> Vec<&str> {
    let mut out = Vec::new();
    let (mut depth, mut quote, mut start) = (0i32, None::<char>, 0);
    for (i, c) in s.char_indices() {
        match (quote, c) {
            (Some(q), c) if c == q => quote = None,
            (Some(_), _) => {}
            (None, '"' | '\'') => quote = Some(c),
            (None, '[' | '{') => depth += 1,
            (None, ']' | '}') => depth -= 1,
            (None, ',') if depth == 0 => {
                out.push(s[start..i].trim());
                start = i + 1;
            }
            _ => {}
        }
    }
    out.push(s[start..].trim());
    out
}

/// A TOML value from the command line; a bare word that is not TOML is a string.
pub fn parse_value(s: &str) -> toml::Value {
    let doc = format!("v = {s}");
    match toml::from_str::<toml::Table>(&doc) {
        Ok(mut t) => t
            .remove("v")
            .unwrap_or_else(|| toml::Value::String(s.to_owned())),
        Err(_) => toml::Value::String(s.to_owned()),
    }
}

fn numeric(v: &toml::Value) -> Option<f64> {
    match v {
        toml::Value::Float(f) => Some(*f),
        toml::Value::Integer(i) => Some(*i as f64),
        _ => None,
    }
}

fn label_of(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// `controller` alone means the controller to run.
fn canonical_path(path: &str) -> String {
    if path == "controller" {
        "controller.default".to_owned()
    } else {
        path.to_owned()
    }
}

/// Parses `PARAM=V1,V2,...` into an axis.
pub fn parse_vary(arg: &str) -> Result<Axis, SweepError> {
    let syntax = |reason: &str| SweepError::Syntax {
        arg: arg.to_owned(),
        reason: reason.to_owned(),
    };
    let (path, values) = arg
        .split_once('=')
        .ok_or_else(|| syntax("expected PARAM=V1,V2,..."))?;
    let path = canonical_path(path.trim());
    parse_path(&path).map_err(|e| SweepError::Path {
        path: path.clone(),
        reason: e,
    })?;
    let parts = split_values(values);
    if parts.iter().any(|p| p.is_empty()) {
        return Err(syntax("empty value"));
    }
    let levels = parts
        .into_iter()
        .map(|p| {
            let v = parse_value(p);
            Level {
                label: label_of(&v),
                x: numeric(&v),
                assignments: vec![(path.clone(), v)],
            }
        })
        .collect();
    Ok(Axis { name: path, levels })
}

fn kind_name(v: &toml::Value) -> &'static str {
    match v {
        toml::Value::String(_) => "a string",
        toml::Value::Integer(_) => "an integer",
        toml::Value::Float(_) => "a number",
        toml::Value::Boolean(_) => "a boolean",
        toml::Value::Datetime(_) => "a date",
        toml::Value::Array(_) => "an array",
        toml::Value::Table(_) => "a table",
    }
}

/// Sets `path` in `root` to `value`. Missing tables on the way are created (the scenario's
/// `deny_unknown_fields` then rejects a misspelt key by name); descending into a non-table,
/// indexing a non-array or an index out of range is an error naming the path.
pub fn set_path(root: &mut toml::Value, path: &str, value: toml::Value) -> Result<(), SweepError> {
    let segments = parse_path(path).map_err(|reason| SweepError::Path {
        path: path.to_owned(),
        reason,
    })?;
    let err = |upto: usize, reason: String| SweepError::Path {
        path: path.to_owned(),
        reason: if upto == 0 {
            reason
        } else {
            format!("{} {reason}", format_path(&segments[..upto]))
        },
    };
    let mut node = root;
    let last = segments.len() - 1;
    for (i, seg) in segments.iter().enumerate() {
        match seg {
            Segment::Key(k) => {
                let kind = kind_name(node);
                let toml::Value::Table(t) = node else {
                    return Err(err(
                        i,
                        format!("is {kind}, not a table: it has no field `{k}`"),
                    ));
                };
                if i == last {
                    t.insert(k.clone(), value);
                    return Ok(());
                }
                node = t
                    .entry(k.clone())
                    .or_insert_with(|| toml::Value::Table(toml::Table::new()));
            }
            Segment::Index(idx) => {
                let kind = kind_name(node);
                let toml::Value::Array(a) = node else {
                    return Err(err(
                        i,
                        format!("is {kind}, not an array: it has no index [{idx}]"),
                    ));
                };
                let len = a.len();
                let Some(slot) = a.get_mut(*idx) else {
                    return Err(err(
                        i,
                        format!("has {len} entries: index [{idx}] is out of range"),
                    ));
                };
                if i == last {
                    *slot = value;
                    return Ok(());
                }
                node = slot;
            }
        }
    }
    Ok(())
}

/// The explicit value tree of a scenario (every default written out).
pub fn scenario_tree(s: &Scenario) -> Result<toml::Value> {
    toml::Value::try_from(s).context("serialising the scenario for the sweep")
}

/// One run of a sweep.
#[derive(Debug, Clone, Serialize)]
pub struct SweepRun {
    /// Axis name → level label.
    pub params: BTreeMap<String, String>,
    /// Numeric position on the first axis, if numeric.
    #[serde(skip)]
    pub x: Option<f64>,
    /// Index of the grid point.
    pub variant: usize,
    /// Monte Carlo seed.
    pub seed: u64,
    /// Controller run.
    pub controller: Option<String>,
    /// `ok`, `diverged` or `invalid`.
    pub status: &'static str,
    /// Overall metrics (ok runs).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub overall: Option<OverallJson>,
    /// Per-window metrics (ok runs).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub windows: Vec<WindowJson>,
    /// Divergence details.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub diverged: Option<Divergence>,
    /// Why the variant is invalid.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// Control steps completed.
    pub steps: u64,
    /// Wall time (s).
    pub wall_s: f64,
}

/// All runs of a sweep.
#[derive(Debug, Clone, Serialize)]
pub struct SweepResult {
    /// Title.
    pub title: String,
    /// What the study asks.
    pub description: String,
    /// Axis names.
    pub axes: Vec<String>,
    /// Seeds used.
    pub seeds: Vec<u64>,
    /// Every run, grid-major, seeds inner.
    pub runs: Vec<SweepRun>,
}

struct Variant {
    index: usize,
    levels: Vec<usize>,
}

fn grid(axes: &[Axis]) -> Vec<Variant> {
    let mut out = vec![Variant {
        index: 0,
        levels: Vec::new(),
    }];
    for axis in axes {
        let mut next = Vec::with_capacity(out.len() * axis.levels.len());
        for v in &out {
            for l in 0..axis.levels.len() {
                let mut levels = v.levels.clone();
                levels.push(l);
                next.push(Variant { index: 0, levels });
            }
        }
        out = next;
    }
    for (i, v) in out.iter_mut().enumerate() {
        v.index = i;
    }
    out
}

/// Builds the scenario of one grid point and seed.
pub fn variant_scenario(spec: &SweepSpec, levels: &[usize], seed: u64) -> Result<Scenario, String> {
    let mut tree = spec.base.clone();
    for (axis, &l) in spec.axes.iter().zip(levels) {
        for (path, value) in &axis.levels[l].assignments {
            set_path(&mut tree, path, value.clone()).map_err(|e| e.to_string())?;
        }
    }
    set_path(&mut tree, "seed", toml::Value::Integer(seed as i64)).map_err(|e| e.to_string())?;
    let origin = describe(spec, levels, seed);
    Scenario::from_value(tree, &origin).map_err(|e| e.to_string())
}

fn describe(spec: &SweepSpec, levels: &[usize], seed: u64) -> String {
    let mut s = String::from("variant");
    for (axis, &l) in spec.axes.iter().zip(levels) {
        let _ = write!(s, " {}={}", axis.name, axis.levels[l].label);
    }
    if spec.seeds.len() > 1 {
        let _ = write!(s, " seed={seed}");
    }
    s
}

/// Runs every variant × seed in parallel.
pub fn run_sweep(spec: &SweepSpec, progress: &Progress) -> SweepResult {
    let variants = grid(&spec.axes);
    let jobs: Vec<(&Variant, u64)> = variants
        .iter()
        .flat_map(|v| spec.seeds.iter().map(move |&s| (v, s)))
        .collect();
    let runs = jobs
        .par_iter()
        .map(|&(v, seed)| {
            let params = spec
                .axes
                .iter()
                .zip(&v.levels)
                .map(|(a, &l)| (a.name.clone(), a.levels[l].label.clone()))
                .collect();
            let x = spec.axes.first().and_then(|a| a.levels[v.levels[0]].x);
            let mut row = SweepRun {
                params,
                x,
                variant: v.index,
                seed,
                controller: None,
                status: "invalid",
                overall: None,
                windows: Vec::new(),
                diverged: None,
                error: None,
                steps: 0,
                wall_s: 0.0,
            };
            let scenario = match variant_scenario(spec, &v.levels, seed) {
                Ok(s) => s,
                Err(e) => {
                    row.error = Some(e);
                    return row;
                }
            };
            let kind = scenario.controller.default;
            row.controller = Some(kind.name().to_owned());
            match run(
                &scenario,
                kind,
                RunOptions::default(),
                &mut progress.run_callback(),
            ) {
                Err(e) => row.error = Some(format!("field `{}`: {}", e.field, e.message())),
                Ok(r) => {
                    row.steps = r.steps;
                    row.wall_s = r.wall_s;
                    if let Some(d) = r.diverged {
                        row.status = "diverged";
                        row.diverged = Some(d);
                    } else {
                        let o = &r.metrics.overall;
                        row.status = "ok";
                        row.overall = Some(OverallJson {
                            mae: o.mae,
                            rmse: o.rmse,
                            variance: o.variance,
                            sd: o.sd,
                        });
                        row.windows = r.metrics.windows.iter().map(WindowJson::from).collect();
                    }
                }
            }
            row
        })
        .collect();
    SweepResult {
        title: spec.title.clone(),
        description: spec.description.clone(),
        axes: spec.axes.iter().map(|a| a.name.clone()).collect(),
        seeds: spec.seeds.clone(),
        runs,
    }
}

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
            .map(|(label, levels)| crate::plot::Series {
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
        crate::plot::Panel {
            title: format!("Overall RMSE against {}", first.name),
            x_label: x_label.clone(),
            y_label: "RMSE (rad)".into(),
            series: series(|p| p.1),
            markers: true,
        },
        crate::plot::Panel {
            title: format!("Overall MAE against {}", first.name),
            x_label,
            y_label: "MAE (rad)".into(),
            series: series(|p| p.2),
            markers: true,
        },
    ];
    crate::plot::write_figure(stem, &panels, 2)
}

/// The spec of `sbw sweep SCENARIO --vary ... --seeds N`.
pub fn spec_from_args(path: &Path, vary: &[String], seeds: u64) -> Result<SweepSpec> {
    let scenario = Scenario::load(path)?;
    let axes = vary
        .iter()
        .map(|v| parse_vary(v).map_err(anyhow::Error::new))
        .collect::<Result<Vec<_>>>()?;
    let base = scenario_tree(&scenario)?;
    if seeds == 0 {
        bail!("--seeds must be at least 1");
    }
    Ok(SweepSpec {
        title: format!("sweep of {}", scenario.name),
        description: String::new(),
        base,
        axes,
        seeds: (0..seeds).map(|i| scenario.seed.wrapping_add(i)).collect(),
    })
}

/// `sbw sweep`.
pub fn command(
    scenario: Option<&Path>,
    vary: &[String],
    seeds: u64,
    preset: Option<&str>,
    out: Option<&Path>,
    json: bool,
) -> Result<ExitCode> {
    let mut spec = match (preset, scenario) {
        (Some(p), _) => crate::presets::preset(p, scenario)?,
        (None, Some(path)) => spec_from_args(path, vary, seeds)?,
        (None, None) => bail!("give a SCENARIO file or --preset NAME (see sbw sweep --help)"),
    };
    if preset.is_some() {
        for v in vary {
            spec.axes.push(parse_vary(v)?);
        }
        if seeds > 1 {
            let base = spec.seeds.first().copied().unwrap_or(0);
            spec.seeds = (0..seeds).map(|i| base.wrapping_add(i)).collect();
        }
    }
    // Validate every path on the base tree before spending time on runs.
    for axis in &spec.axes {
        for level in &axis.levels {
            for (path, value) in &level.assignments {
                let mut probe = spec.base.clone();
                set_path(&mut probe, path, value.clone())?;
            }
        }
    }
    let total_steps: u64 = grid(&spec.axes)
        .iter()
        .map(|v| {
            variant_scenario(&spec, &v.levels, spec.seeds[0])
                .map(|s| s.steps())
                .unwrap_or(0)
        })
        .sum::<u64>()
        * spec.seeds.len() as u64;
    let progress = Progress::new(total_steps, &spec.title, !json);
    tracing::info!(runs = grid(&spec.axes).len() * spec.seeds.len(), "sweep");
    let result = run_sweep(&spec, &progress);
    progress.finish();
    if let Some(dir) = out {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        std::fs::write(dir.join("sweep.csv"), csv(&result)).context("writing sweep.csv")?;
        std::fs::write(
            dir.join("sweep.json"),
            serde_json::to_string_pretty(&result)?,
        )
        .context("writing sweep.json")?;
        crate::figures::warn_if_no_font();
        let files = plot(&result, &spec, &dir.join("sweep"))
            .map_err(|e| anyhow::anyhow!("plotting: {e}"))?;
        for f in files {
            tracing::info!(file = %f.display(), "wrote");
        }
    }
    let mut stdout = std::io::stdout().lock();
    if json {
        serde_json::to_writer(&mut stdout, &result)?;
        writeln!(stdout)?;
    } else {
        write!(stdout, "{}", table(&result))?;
        let diverged = result
            .runs
            .iter()
            .filter(|r| r.status == "diverged")
            .count();
        let invalid = result.runs.iter().filter(|r| r.status == "invalid").count();
        if diverged + invalid > 0 {
            writeln!(
                stdout,
                "{diverged} run(s) diverged, {invalid} variant(s) invalid"
            )?;
        }
    }
    let all_invalid = result.runs.iter().all(|r| r.status == "invalid");
    Ok(if all_invalid {
        ExitCode::from(2)
    } else {
        ExitCode::SUCCESS
    })
}

/// The controller named by a level, for presets.
pub fn controller_level(kind: ControllerKind) -> Level {
    Level {
        label: kind.name().to_owned(),
        x: None,
        assignments: vec![(
            "controller.default".into(),
            toml::Value::String(kind.name().into()),
        )],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const BASE: &str = "name = \"t\"\nts = 1e-4\nduration = 0.01\n";

    fn base_tree() -> toml::Value {
        scenario_tree(&Scenario::from_toml_str(BASE, "t.toml").unwrap()).unwrap()
    }

    #[test]
    fn values_split_at_top_level_commas() {
        assert_eq!(split_values("1e-4, 2e-4"), ["1e-4", "2e-4"]);
        assert_eq!(split_values("[1,2],[3,4]"), ["[1,2]", "[3,4]"]);
        assert_eq!(split_values("\"a,b\",c"), ["\"a,b\"", "c"]);
        assert_eq!(
            parse_value("ait2fls"),
            toml::Value::String("ait2fls".into())
        );
        assert_eq!(parse_value("3"), toml::Value::Integer(3));
        assert_eq!(parse_value("2.5e-4"), toml::Value::Float(2.5e-4));
        assert!(matches!(parse_value("[1, 2]"), toml::Value::Array(a) if a.len() == 2));
    }

    #[test]
    fn vary_parses_and_rejects() {
        let a = parse_vary("plant.params.eta=500,950").unwrap();
        assert_eq!(a.name, "plant.params.eta");
        assert_eq!(a.levels.len(), 2);
        assert_eq!(a.levels[1].x, Some(950.0));
        assert_eq!(
            parse_vary("controller=pid,nastsm").unwrap().name,
            "controller.default"
        );
        assert!(matches!(parse_vary("eta"), Err(SweepError::Syntax { .. })));
        assert!(matches!(
            parse_vary("eta=1,,2"),
            Err(SweepError::Syntax { .. })
        ));
        assert!(matches!(parse_vary("a..b=1"), Err(SweepError::Path { .. })));
    }

    #[test]
    fn set_path_on_the_explicit_tree() {
        let mut t = base_tree();
        set_path(&mut t, "plant.params.eta", toml::Value::Float(500.0)).unwrap();
        set_path(
            &mut t,
            "plant.friction.segments[2].fc",
            toml::Value::Float(31.0),
        )
        .unwrap();
        let s = Scenario::from_value(t.clone(), "v").unwrap();
        assert_eq!(s.plant.params.eta, 500.0);
        let e = set_path(
            &mut t,
            "plant.friction.segments[9].fc",
            toml::Value::Float(1.0),
        )
        .unwrap_err();
        assert_eq!(
            e.to_string(),
            "parameter `plant.friction.segments[9].fc`: plant.friction.segments has 6 entries: index [9] is out of range"
        );
        let e = set_path(&mut t, "ts.x", toml::Value::Float(1.0)).unwrap_err();
        assert!(e.to_string().contains("ts is a number, not a table"), "{e}");
        let e = set_path(&mut t, "plant[0]", toml::Value::Float(1.0)).unwrap_err();
        assert!(e.to_string().contains("not an array"), "{e}");
    }

    #[test]
    fn misspelt_paths_are_rejected_by_name() {
        let spec = SweepSpec {
            title: "t".into(),
            description: String::new(),
            base: base_tree(),
            axes: vec![parse_vary("plant.params.etaa=1").unwrap()],
            seeds: vec![0],
        };
        let e = variant_scenario(&spec, &[0], 0).unwrap_err();
        assert!(e.contains("etaa"), "{e}");
        assert!(e.contains("plant.params"), "{e}");
        let spec = SweepSpec {
            axes: vec![parse_vary("ts=-1").unwrap()],
            ..spec
        };
        let e = variant_scenario(&spec, &[0], 0).unwrap_err();
        assert!(e.contains("field `ts`"), "{e}");
    }

    #[test]
    fn grid_is_the_cartesian_product() {
        let axes = vec![parse_vary("a=1,2,3").unwrap(), parse_vary("b=x,y").unwrap()];
        let g = grid(&axes);
        assert_eq!(g.len(), 6);
        assert_eq!(g[0].levels, [0, 0]);
        assert_eq!(g[1].levels, [0, 1]);
        assert_eq!(g[5].levels, [2, 1]);
        assert_eq!(grid(&[]).len(), 1);
    }
}
