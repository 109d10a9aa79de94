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
mod options;
mod plan;
pub mod supervisor;

use std::path::PathBuf;

use anyhow::{Context, Result};
pub use manifest::{Manifest, ManifestNode, RestartPolicy};

use sbw_runtime::StopFlag;

pub use options::{DEFAULT_MANIFEST, LAUNCHER_NODE_ID, LaunchOptions, Outcome};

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
    let outcome = launch(m, o, stop, &dir);
    if outcome.is_err() {
        // The caller gets no `Outcome` to clean up after: nothing is left behind in /tmp.
        let _ = std::fs::remove_dir_all(&dir);
    }
    outcome
}

fn launch(
    m: &Manifest,
    o: &LaunchOptions,
    stop: &StopFlag,
    dir: &std::path::Path,
) -> Result<Outcome> {
    let plan = plan::plan(m, o, dir)?;
    let mut graph = graph::Graph::open(m, plan)?;
    graph.start_processes()?;
    graph.wait_ready(stop)?;
    let rig_exit = graph.supervise(o, stop)?;
    graph.finish(rig_exit, dir.to_path_buf())
}
