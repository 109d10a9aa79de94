//! `sbw sweep`: many variants of a scenario in parallel.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;

/// `sbw sweep` arguments.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "PARAM is a dotted path into the scenario TOML (e.g. ts, plant.params.eta,\n\
controller.ait2fls.gamma1, plant.friction.segments[0].fc); values are TOML values separated\n\
by commas (strings may be bare: controller.default=ait2fls,at1fls; `controller` is short for\n\
controller.default). Several --vary make a grid (cartesian product).\n\n\
Examples:\n  sbw sweep deploy/scenarios/paper-env1.toml --vary ts=1e-4,2e-4,5e-4,1e-3\n  sbw sweep deploy/scenarios/clean-road.toml --vary plant.params.eta=500,950,1500 --vary controller=ait2fls,at1fls\n  sbw sweep deploy/scenarios/worst-case.toml --seeds 8 --json\n  sbw sweep --preset fairness\n  sbw sweep --preset sampling-period --out out/ts"
)]
pub struct Args {
    /// Scenario file (not needed with --preset).
    scenario: Option<PathBuf>,
    /// PARAM=V1,V2,... (repeatable).
    #[arg(long, value_name = "PARAM=V1,V2,...")]
    vary: Vec<String>,
    /// Monte Carlo: run every variant with seeds seed, seed+1, …, seed+N-1.
    #[arg(long, value_name = "N", default_value_t = 1)]
    seeds: u64,
    /// A ready-made study: fairness, sampling-period (or a file in deploy/sweeps/).
    #[arg(long)]
    preset: Option<String>,
    /// Write the table (CSV, JSON) and the plots into DIR.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Print one JSON object with every variant.
    #[arg(long)]
    json: bool,
}

/// Runs `sbw sweep`.
pub fn run(a: Args) -> Result<ExitCode> {
    sbw_studies::sweep::command(
        a.scenario.as_deref(),
        &a.vary,
        a.seeds,
        a.preset.as_deref(),
        a.out.as_deref(),
        a.json,
    )
}
