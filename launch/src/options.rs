//! What a launch is asked for (the command line's overrides of a manifest) and what it produced.

use std::path::PathBuf;

use sbw_bus::TransportKind;
use sbw_nodes::PlantMode;
use sbw_nodes::recorder::RecordingSummary;
use sbw_nodes::result::PlantResult;
use sbw_sim::ControllerKind;

/// Default manifest of `sbw run`.
pub const DEFAULT_MANIFEST: &str = "deploy/launch/local.toml";

/// Source id of the launcher on the bus.
pub const LAUNCHER_NODE_ID: u32 = sbw_runtime::LAUNCHER_SOURCE;

/// Command-line overrides of a manifest.
#[derive(Clone, Debug, Default)]
pub struct LaunchOptions {
    /// Transport instead of the manifest's.
    pub transport: Option<TransportKind>,
    /// Rig name instead of the manifest's (unique names keep runs apart).
    pub rig: Option<String>,
    /// Scenario instead of the manifest's.
    pub scenario: Option<PathBuf>,
    /// Controller instead of the manifest's (and the scenario's).
    pub controller: Option<ControllerKind>,
    /// Plant mode instead of the manifest's.
    pub mode: Option<PlantMode>,
    /// First Zenoh port instead of the manifest's.
    pub zenoh_port: Option<u16>,
    /// Directory of the recording (default `out/<manifest name>`).
    pub out: Option<PathBuf>,
    /// Leave out the recorder nodes (benchmarks).
    pub no_recorder: bool,
    /// Recorders also write one CSV per topic beside the MCAP file (whatever their config says).
    pub csv: bool,
    /// Serve the recorder's channels live to Foxglove on this address (`[recorder.live]`).
    pub live: Option<std::net::SocketAddr>,
    /// Realtime: stop the plant after this many steps.
    pub max_steps: Option<u64>,
    /// Show progress on stderr.
    pub progress: bool,
    /// Real-time scheduling of the plant and controller nodes instead of their configs'.
    pub realtime: Option<sbw_runtime::RealtimeConfig>,
}

/// What a launch produced.
#[derive(Debug)]
pub struct Outcome {
    /// The plant's result.
    pub plant: PlantResult,
    /// The MCAP file, if a recorder ran.
    pub recording: Option<PathBuf>,
    /// What each recorder wrote and lost, per topic.
    pub recordings: Vec<RecordingSummary>,
    /// Run directory (node configs, result file).
    pub run_dir: PathBuf,
    /// Exit statuses of the nodes (name, status).
    pub exits: Vec<(String, Option<std::process::ExitStatus>)>,
}
