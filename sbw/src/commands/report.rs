//! `sbw report`: metrics and plots from an MCAP recording.

use std::io::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use sbw_sim::output::{SimJson, metrics_table};

/// `sbw report` arguments.
#[derive(Debug, Clone, clap::Args)]
#[command(
    after_help = "Examples:\n  sbw report out/local/local.mcap\n  sbw report out/local/local.mcap --out out/report --json\n  sbw report out/local/local.mcap --csv out/csv"
)]
pub struct Args {
    /// An MCAP file written by `sbw node recorder` (or `sbw run`).
    recording: PathBuf,
    /// Write the CSV time series and the figures into DIR.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Write the recording as one CSV file per topic into DIR (`<stem>-<signal>.csv`: the
    /// columns of `sbw run --csv`).
    #[arg(long, value_name = "DIR")]
    csv: Option<PathBuf>,
    /// Print exactly one JSON object on stdout.
    #[arg(long)]
    json: bool,
}

/// Runs `sbw report`.
pub fn run(a: Args) -> Result<ExitCode> {
    if let Some(dir) = &a.csv {
        let files = sbw_nodes::recorder::write_csv(&a.recording, dir)?;
        eprintln!("report: {} CSV files in {}", files.len(), dir.display());
    }
    let result = sbw_nodes::report::analyse(&a.recording)?;
    if let Some(dir) = &a.out {
        let stem = a
            .recording
            .file_stem()
            .map_or_else(|| "recording".into(), |s| s.to_string_lossy().into_owned());
        sbw_studies::figures::write_run_outputs(&result, dir, &format!("{stem}-report"))?;
    }
    let mut stdout = std::io::stdout().lock();
    if a.json {
        serde_json::to_writer(&mut stdout, &SimJson::of(&result))?;
        writeln!(stdout)?;
    } else {
        write!(stdout, "{}", metrics_table(&result))?;
    }
    Ok(ExitCode::SUCCESS)
}
