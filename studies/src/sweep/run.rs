//! Running a sweep: the grid of variants, one scenario per grid point and seed, all in
//! parallel.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use rayon::prelude::*;
use sbw_sim::output::{OverallJson, WindowJson};
use sbw_sim::scenario::Scenario;
use sbw_sim::{Divergence, RunOptions, run};
use serde::Serialize;

use super::spec::{Axis, SweepSpec};
use super::tree::set_path;
use crate::progress::Progress;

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

/// One point of the grid: a level index per axis.
pub(super) struct Variant {
    pub(super) index: usize,
    pub(super) levels: Vec<usize>,
}

/// Every point of the grid (cartesian product of the axes), the last axis varying fastest.
pub(super) fn grid(axes: &[Axis]) -> Vec<Variant> {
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
        .map(|&(v, seed)| run_variant(spec, v, seed, progress))
        .collect();
    SweepResult {
        title: spec.title.clone(),
        description: spec.description.clone(),
        axes: spec.axes.iter().map(|a| a.name.clone()).collect(),
        seeds: spec.seeds.clone(),
        runs,
    }
}

/// Runs one grid point with one seed (an invalid variant is a row with its error).
fn run_variant(spec: &SweepSpec, v: &Variant, seed: u64, progress: &Progress) -> SweepRun {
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
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sweep::spec::parse_vary;
    use crate::sweep::tree::scenario_tree;

    const BASE: &str = "name = \"t\"\nts = 1e-4\nduration = 0.01\n";

    fn base_tree() -> toml::Value {
        scenario_tree(&Scenario::from_toml_str(BASE, "t.toml").unwrap()).unwrap()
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
