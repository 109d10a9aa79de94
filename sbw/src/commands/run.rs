//! `sbw run`: the process graph of a manifest as separate OS processes.

use std::io::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use sbw_bus::TransportKind;
use sbw_launch::{DEFAULT_MANIFEST, LaunchOptions, Manifest, run_graph};
use sbw_nodes::{EXIT_DIVERGED, PlantMode};
use sbw_runtime::StopFlag;
use sbw_sim::ControllerKind;
use sbw_sim::output::{SimJson, metrics_table};

/// `sbw run` arguments.
#[derive(Debug, Clone, clap::Args)]
#[command(
    after_help = "Examples:\n  sbw run\n  sbw run deploy/launch/zenoh.toml --json\n  sbw run --transport zenoh --scenario deploy/scenarios/paper-env2.toml\n  sbw run deploy/launch/bench-emulated.toml   # controller - bus - bridge - Modbus TCP - emulated bench, vs Table 5"
)]
pub struct Args {
    /// Launch manifest (TOML; see deploy/launch/). Default: deploy/launch/local.toml.
    pub manifest: Option<PathBuf>,
    /// Transport of every node instead of the manifest's.
    #[arg(long)]
    pub transport: Option<TransportKind>,
    /// Print exactly one JSON object on stdout (the `sbw sim --json` object).
    #[arg(long)]
    pub json: bool,
    /// Rig name instead of the manifest's (topics sbw/<rig>/...; unique names keep runs apart).
    #[arg(long)]
    pub rig: Option<String>,
    /// Scenario file instead of the manifest's.
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Controller instead of the manifest's `controller` (default: the scenario's).
    #[arg(long, value_enum)]
    pub controller: Option<ControllerKind>,
    /// Plant mode instead of the manifest's.
    #[arg(long, value_enum)]
    pub mode: Option<PlantMode>,
    /// First Zenoh port instead of the manifest's (node i listens on port + i).
    #[arg(long, value_name = "PORT")]
    pub zenoh_port: Option<u16>,
    /// Directory of the MCAP recording (default out/<manifest name>).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Start no recorder.
    #[arg(long)]
    pub no_recorder: bool,
}

/// Runs `sbw run`.
pub fn run(a: Args) -> Result<ExitCode> {
    let manifest = a
        .manifest
        .clone()
        .unwrap_or_else(|| PathBuf::from(DEFAULT_MANIFEST));
    let json = a.json;
    let o = LaunchOptions {
        transport: a.transport,
        rig: a.rig,
        scenario: a.scenario,
        controller: a.controller,
        mode: a.mode,
        zenoh_port: a.zenoh_port,
        out: a.out,
        no_recorder: a.no_recorder,
        max_steps: None,
        progress: !a.json,
    };
    let o = &o;
    let m = Manifest::load(&manifest)?;
    let stop = StopFlag::install()?;
    let outcome = run_graph(&m, o, &stop)?;
    let result = outcome.plant.to_run_result();
    if let Some(rec) = &outcome.recording {
        tracing::info!(file = %rec.display(), "recording");
        if !json {
            eprintln!("recording: {}", rec.display());
        }
    }
    // The bridge's figures (Modbus times, interventions) when the rig side was a bridge.
    let bridge = sbw_launch::hil::bridge_lines(&outcome.run_dir.join("plant-result.json"));
    let _ = std::fs::remove_dir_all(&outcome.run_dir);
    let mut stdout = std::io::stdout().lock();
    if json {
        serde_json::to_writer(&mut stdout, &SimJson::of(&result))?;
        writeln!(stdout)?;
    } else {
        write!(stdout, "{}", metrics_table(&result))?;
        if let Some(rt) = &outcome.plant.realtime {
            writeln!(
                stdout,
                "realtime {:.0} Hz: {} deadline misses ({} overruns), {} late commands, jitter p99 {:.1} µs",
                rt.rate_hz, rt.deadline_misses, rt.overruns, rt.late, rt.jitter.p99_us
            )?;
        }
        if !bridge.is_empty() {
            write!(stdout, "{bridge}")?;
            let what = "measured angle, emulated bench";
            if let Some(t) = sbw_studies::paper::paper_comparison(&result, what) {
                write!(stdout, "{t}")?;
            }
        }
    }
    if outcome.plant.interrupted {
        return Ok(ExitCode::from(130));
    }
    if result.diverged.is_some() {
        return Ok(ExitCode::from(EXIT_DIVERGED));
    }
    Ok(ExitCode::SUCCESS)
}
