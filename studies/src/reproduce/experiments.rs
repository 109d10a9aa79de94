//! The paper's experiments (scenario and the two controllers compared) and running them.

use std::path::Path;

use anyhow::{Result, anyhow};
use rayon::prelude::*;
use sbw_sim::scenario::{ControllerKind, Scenario};
use sbw_sim::{RunOptions, RunResult, run};

use crate::progress::Progress;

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
        source: include_str!("../../../deploy/scenarios/paper-env1.toml"),
        controllers: [ControllerKind::At1fls, ControllerKind::Ait2fls],
        paper: "Table 2, Fig. 7",
    },
    Experiment {
        id: "env2",
        file: "paper-env2.toml",
        source: include_str!("../../../deploy/scenarios/paper-env2.toml"),
        controllers: [ControllerKind::At1fls, ControllerKind::Ait2fls],
        paper: "Table 3, Fig. 8",
    },
    Experiment {
        id: "case1",
        file: "nastsm-case1.toml",
        source: include_str!("../../../deploy/scenarios/nastsm-case1.toml"),
        controllers: [ControllerKind::Nastsm, ControllerKind::Ait2fls],
        paper: "Table 4 Case 1, Fig. 9",
    },
    Experiment {
        id: "case2",
        file: "nastsm-case2.toml",
        source: include_str!("../../../deploy/scenarios/nastsm-case2.toml"),
        controllers: [ControllerKind::Nastsm, ControllerKind::Ait2fls],
        paper: "Table 4 Case 2, Fig. 10",
    },
    Experiment {
        id: "hil-sine",
        file: "hil-sine.toml",
        source: include_str!("../../../deploy/scenarios/hil-sine.toml"),
        controllers: [ControllerKind::At1fls, ControllerKind::Ait2fls],
        paper: "Table 5, Fig. 12",
    },
    Experiment {
        id: "hil-step",
        file: "hil-step.toml",
        source: include_str!("../../../deploy/scenarios/hil-step.toml"),
        controllers: [ControllerKind::At1fls, ControllerKind::Ait2fls],
        paper: "Table 6, Figs. 13-14",
    },
];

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

/// The run of experiment `id` with controller `c`, if it ran.
pub(super) fn find<'a>(
    results: &'a [(&'static str, RunResult)],
    id: &str,
    c: ControllerKind,
) -> Option<&'a RunResult> {
    results
        .iter()
        .find(|(i, r)| *i == id && r.controller == c)
        .map(|(_, r)| r)
}
