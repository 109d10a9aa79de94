//! `sbw run [MANIFEST]`: the process graph of a manifest as separate OS processes.
//!
//! 1. Every node's config file is loaded and completed with the manifest's rig, scenario,
//!    controller, plant mode and bus (transport; for Zenoh, node i listens on
//!    `tcp/127.0.0.1:(zenoh_port + i)` and connects to every node started before it, so the
//!    graph is a full mesh with multicast scouting off); the completed files go to a run
//!    directory and each node is started as `<current exe> node ROLE --config FILE`.
//! 2. The launcher (itself a bus node) waits until every node announced Ready on its status
//!    topic, then sends `Control::Start` (repeated until the plant reports Running) — so the
//!    controller and the recorder are subscribed before the first sample.
//! 3. It supervises: exit statuses (a failed node is restarted per its policy or stops the
//!    graph), SIGINT / SIGTERM become a `Control::Stop` to the rig and, after
//!    `stop_timeout_s`, SIGTERM and then SIGKILL to the children. Progress (the plant's
//!    simulation time from its heartbeats) goes to stderr.
//! 4. When the plant exits it has sent `Control::Stop`; the others get `stop_timeout_s` to
//!    finish (the recorder drains and closes its MCAP file). iceoryx2 resources of dead nodes
//!    are cleaned at the end. The plant's result file gives the table or JSON object, the same
//!    as `sbw sim` prints.

mod graph;
pub mod hil;
pub mod manifest;
pub mod netns;
mod plan;
pub mod supervisor;

use std::path::PathBuf;

use anyhow::{Context, Result};
use sbw_bus::TransportKind;

pub use manifest::{Manifest, ManifestNode, RestartPolicy};

use sbw_nodes::PlantMode;
use sbw_nodes::recorder::RecordingSummary;
use sbw_nodes::result::PlantResult;
use sbw_runtime::StopFlag;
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
    /// Realtime: stop the plant after this many steps.
    pub max_steps: Option<u64>,
    /// Show progress on stderr.
    pub progress: bool,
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

/// A fresh run directory under the system's temporary directory.
fn run_dir(rig: &str) -> Result<PathBuf> {
    let stamp = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos());
    let dir = std::env::temp_dir().join(format!("sbw-run-{rig}-{}-{stamp}", std::process::id()));
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    Ok(dir)
}

/// Runs the graph of `m` to the end (or until `stop`).
pub fn run_graph(m: &Manifest, o: &LaunchOptions, stop: &StopFlag) -> Result<Outcome> {
    let dir = run_dir(o.rig.as_deref().unwrap_or(&m.rig))?;
    let plan = plan::plan(m, o, &dir)?;
    let mut graph = graph::Graph::open(m, plan)?;
    graph.start_processes()?;
    graph.wait_ready(stop)?;
    let rig_exit = graph.supervise(o, stop)?;
    graph.finish(rig_exit, dir)
}
