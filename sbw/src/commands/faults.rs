//! `sbw faults`: the fault matrix against the multi-process graph.

use std::io::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use sbw_bus::TransportKind;
use sbw_faults::{DEFAULT_MATRIX, FaultsJson, Matrix, run_matrix, table};
use sbw_runtime::StopFlag;

/// `sbw faults` arguments.
#[derive(Debug, Clone, clap::Args)]
#[command(
    after_help = "Every case runs as a short realtime `sbw run` per transport, with fault plans on the\n\
nodes' transports, kills and garbage frames; prints expected vs observed and pass/fail, and exits\n\
non-zero if a case failed.\n\n\
Examples:\n  sbw faults\n  sbw faults --transport zenoh --filter sensor-loss\n  sbw faults deploy/faults/matrix.toml --json"
)]
pub struct Args {
    /// Fault matrix (TOML). Default: deploy/faults/matrix.toml.
    pub matrix: Option<PathBuf>,
    /// Print exactly one JSON object {"cases": [...]} on stdout.
    #[arg(long)]
    pub json: bool,
    /// Run only over this transport.
    #[arg(long)]
    pub transport: Option<TransportKind>,
    /// Run only the cases whose name contains NAME (the baseline runs too when a selected case
    /// compares with it).
    #[arg(long, value_name = "NAME")]
    pub filter: Option<String>,
    /// Directory of the case directories (recordings, logs, fault counters).
    #[arg(long, value_name = "DIR", default_value = "out/faults")]
    pub out: PathBuf,
}

/// `sbw faults`.
pub fn run(a: Args) -> Result<ExitCode> {
    let path = a.matrix.unwrap_or_else(|| PathBuf::from(DEFAULT_MATRIX));
    let m = Matrix::load(&path)?;
    let stop = StopFlag::install()?;
    let results = run_matrix(&m, a.transport, a.filter.as_deref(), &a.out, true, &stop)?;
    let mut stdout = std::io::stdout().lock();
    if a.json {
        serde_json::to_writer(
            &mut stdout,
            &FaultsJson {
                cases: results.clone(),
            },
        )?;
        writeln!(stdout)?;
    } else {
        write!(stdout, "{}", table(&results))?;
    }
    Ok(if results.iter().all(|r| r.pass) {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
