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

mod output;
mod run;
pub(crate) mod spec;
pub(crate) mod tree;

use std::io::Write as _;
use std::path::Path;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use sbw_sim::scenario::Scenario;

pub use output::{csv, plot, table};
pub use run::{SweepResult, SweepRun, run_sweep, variant_scenario};
pub use spec::{Axis, Level, SweepError, SweepSpec, controller_level, parse_value, parse_vary};
pub use tree::{scenario_tree, set_path};

use crate::presets;
use crate::progress::Progress;
use run::grid;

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
        (Some(p), _) => presets::preset(p, scenario)?,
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
