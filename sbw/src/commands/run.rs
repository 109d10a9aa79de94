//! `sbw run`: the process graph of a manifest as separate OS processes.

use std::io::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use sbw_bus::TransportKind;
use sbw_launch::{DEFAULT_MANIFEST, LaunchOptions, Manifest, run_graph};
use sbw_nodes::recorder::RecordingSummary;
use sbw_nodes::{EXIT_DIVERGED, PlantMode};
use sbw_runtime::StopFlag;
use sbw_sim::ControllerKind;
use sbw_sim::output::{SimJson, metrics_table};

/// `sbw run` arguments.
#[derive(Debug, Clone, clap::Args)]
#[command(
    after_help = "Examples:\n  sbw run\n  sbw run deploy/launch/zenoh.toml --json\n  sbw run --transport zenoh --scenario deploy/scenarios/paper-env2.toml\n  sbw run deploy/launch/bench-emulated.toml   # controller - bus - bridge - Modbus TCP - emulated bench, vs Table 5\n  sbw run --live   # and watch it in Foxglove at ws://127.0.0.1:8765"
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
    /// Also write the recording as one CSV per topic beside the MCAP file
    /// (`sbw report --csv DIR` makes them from any recording later).
    #[arg(long, conflicts_with = "no_recorder")]
    pub csv: bool,
    /// Serve the recorded channels live to Foxglove on ADDR (default 127.0.0.1:8765; 0.0.0.0:PORT
    /// for other machines), each thinned to `[recorder.live] rate_hz` (default 30 Hz). In
    /// Foxglove: Open connection > Foxglove WebSocket > ws://ADDR; layout deploy/foxglove/sbw.json.
    #[arg(
        long,
        value_name = "ADDR",
        num_args = 0..=1,
        default_missing_value = "127.0.0.1:8765",
        conflicts_with = "no_recorder"
    )]
    pub live: Option<std::net::SocketAddr>,
}

/// Exit status of a lockstep run whose recording lost frames (a lockstep recording loses
/// nothing; a realtime one may, and says so in its `recording` object and on stderr).
const EXIT_RECORDING_INCOMPLETE: u8 = 4;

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
        csv: a.csv,
        live: a.live,
        max_steps: None,
        progress: !a.json,
        realtime: None,
    };
    let m = Manifest::load(&manifest)?;
    let stop = StopFlag::install()?;
    let outcome = run_graph(&m, &o, &stop)?;
    let result = outcome.plant.to_run_result();
    // The bridge's figures (Modbus times, interventions) when the rig side was a bridge.
    let bridge = sbw_launch::hil::bridge_lines(&outcome.run_dir.join("plant-result.json"));
    let _ = std::fs::remove_dir_all(&outcome.run_dir);
    let mut recording = outcome.recordings.first().cloned();
    if let Some(r) = &mut recording
        && !outcome.plant.interrupted
        && result.diverged.is_none()
    {
        // Sensor samples the rig side published: one per period, plus t_N (simulated plant).
        let published = outcome.plant.steps + u64::from(bridge.is_empty());
        account_tail(r, published);
    }
    let recording = recording.as_ref();
    report_recording(recording, json);
    if json {
        let mut v = serde_json::to_value(SimJson::of(&result))?;
        v["recording"] = serde_json::to_value(recording)?;
        let mut stdout = std::io::stdout().lock();
        serde_json::to_writer(&mut stdout, &v)?;
        writeln!(stdout)?;
    } else {
        print_table(&outcome, &result, &bridge)?;
    }
    if outcome.plant.interrupted {
        return Ok(ExitCode::from(130));
    }
    if result.diverged.is_some() {
        return Ok(ExitCode::from(EXIT_DIVERGED));
    }
    let lockstep = outcome.plant.mode == PlantMode::Lockstep;
    if lockstep && recording.is_some_and(|r| r.lost() > 0) {
        return Ok(ExitCode::from(EXIT_RECORDING_INCOMPLETE));
    }
    Ok(ExitCode::SUCCESS)
}

/// Adds to the sensor topic's `lost` the samples that never reached the recorder, not even as a
/// gap: the tail a publisher still held in its queues when it ended (a recorder that fell far
/// behind a realtime loop). Without it that loss would be silent.
fn account_tail(r: &mut RecordingSummary, published: u64) {
    let Some(t) = r.topics.get_mut("sensor") else {
        return;
    };
    let seen = t.written + t.thinned + t.lost + t.rejected;
    t.lost += published.saturating_sub(seen);
}

/// Where the recording is, and what it lost.
fn report_recording(recording: Option<&RecordingSummary>, json: bool) {
    let Some(r) = recording else {
        return;
    };
    tracing::info!(file = %r.file.display(), "recording");
    if !json {
        eprintln!("recording: {}", r.file.display());
    }
    if r.lost() > 0 {
        eprintln!("recording: {}", r.loss_line());
    }
    if !r.complete {
        eprintln!("recording: the recorder failed; the file may be cut short");
    }
}

/// The table of `sbw sim`, and the realtime and bridge lines.
fn print_table(
    outcome: &sbw_launch::Outcome,
    result: &sbw_sim::RunResult,
    bridge: &str,
) -> Result<()> {
    let mut stdout = std::io::stdout().lock();
    write!(stdout, "{}", metrics_table(result))?;
    if let Some(rt) = &outcome.plant.realtime {
        writeln!(
            stdout,
            "realtime {:.0} Hz: {} deadline misses ({} overruns), {} late commands, jitter p99 {:.1} µs",
            rt.rate_hz, rt.deadline_misses, rt.overruns, rt.late, rt.jitter.p99_us
        )?;
    }
    write!(stdout, "{bridge}")?;
    let what = match bridge.is_empty() {
        true => "true angle, simulated plant",
        false => "measured angle, emulated bench",
    };
    if result.diverged.is_none()
        && let Some(t) = sbw_studies::paper::paper_comparison(result, what)
    {
        write!(stdout, "{t}")?;
    }
    Ok(())
}
