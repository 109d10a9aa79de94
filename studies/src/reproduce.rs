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

mod analysis;
pub(crate) mod experiments;
mod report;
mod text;

use std::io::Write as _;
use std::path::Path;
use std::process::ExitCode;

use anyhow::Result;

pub use analysis::{Claim, Comparison, Reproduction, RunSummary, TOLERANCE, analyse};
pub use experiments::{EXPERIMENTS, Experiment, run_experiments, scenario_of, total_steps};
pub use report::write_report;
pub use text::{summary_text, window_tables};

use crate::progress::Progress;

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
