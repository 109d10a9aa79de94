//! `sbw reproduce`: the paper's experiments against its Tables 2-6.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;

/// `sbw reproduce` arguments.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Examples:\n  sbw reproduce\n  sbw reproduce --out out/report   # report.md with the plots\n  sbw reproduce --json"
)]
pub struct Args {
    /// Write report.md, CSV time series and plots into DIR.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Print one JSON object with every comparison.
    #[arg(long)]
    json: bool,
    /// Directory with the scenario files (default: the shipped deploy/scenarios).
    #[arg(long, value_name = "DIR")]
    scenarios: Option<PathBuf>,
}

/// Runs `sbw reproduce`.
pub fn run(a: Args) -> Result<ExitCode> {
    sbw_studies::reproduce::command(a.out.as_deref(), a.json, a.scenarios.as_deref())
}
