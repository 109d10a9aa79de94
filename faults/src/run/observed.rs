//! What one case over one transport is given and what it reports: the run-time context, the
//! observations and the result (the shape of `sbw faults --json`).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use sbw_bus::{FaultCounts, TransportKind};
use sbw_schemas::E2eCounters;
use serde::Serialize;

use crate::matrix::{Case, Matrix};
use crate::observe::Continuity;

/// One node's final state as the recording shows it.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct NodeSummary {
    /// Last state reported.
    pub state: String,
    /// Whether it ever reported Degraded.
    pub degraded: bool,
    /// Whether it ever reported Fault.
    pub fault: bool,
    /// Whether it ever reported SafeState.
    pub safe_state: bool,
    /// Its end-to-end counters (last status).
    pub e2e: E2eCounters,
    /// Deadline misses (last status).
    pub deadline_misses: u64,
    /// Input timeouts acted on (last status).
    pub timeouts: u64,
    /// Interventions of a safety envelope (sum, last status).
    pub interventions: u64,
}

/// Everything observed in one run.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Observed {
    /// Exit status of `sbw run` (none: killed by a signal or timed out).
    pub exit_code: Option<i32>,
    /// Wall time of the run (s).
    pub wall_s: f64,
    /// Whether it overstayed `timeout_s`.
    pub timed_out: bool,
    /// Control steps (from the metrics object).
    pub steps: Option<u64>,
    /// Overall MAE of the true tracking error (rad).
    pub mae: Option<f64>,
    /// MAE / the fault-free run's MAE over the same transport.
    pub mae_ratio: Option<f64>,
    /// Rig side: last command → safe reaction (ms).
    pub time_to_safe_ms: Option<f64>,
    /// The bound it was held to (ms).
    pub safe_bound_ms: Option<f64>,
    /// The longest time between two recorded commands (ms).
    pub longest_command_gap_ms: Option<f64>,
    /// The simulated plant's command hold (`command_hold_s`, ms).
    pub command_hold_ms: Option<f64>,
    /// Injected by each node's fault layer (every topic and side).
    pub injected: BTreeMap<String, FaultCounts>,
    /// Garbage frames this process published, per topic signal.
    pub garbage: BTreeMap<String, u64>,
    /// Recorder: continuity per topic.
    pub recorder: BTreeMap<String, Continuity>,
    /// Per node, from its last recorded status.
    pub nodes: BTreeMap<String, NodeSummary>,
    /// What the recorder itself reported per topic signal (`recording` of `sbw run --json`):
    /// frames lost on the bus before it (sequence gaps) plus frames its E2E check refused. A
    /// realtime loop never waits for the recorder, so under load it may lose frames; the judge
    /// accepts every loss the recorder reported and fails on silent ones.
    pub recorder_reported: BTreeMap<String, u64>,
    /// Sensor samples not in the recording (rejected by the E2E check, or lost on the way to
    /// the recorder) that a command (mode Run) or telemetry answers, each counted once.
    pub answers_to_unrecorded: u64,
    /// Of those, the ones that answer a sample the E2E check rejected (a damaged frame that
    /// reached the control law): `answers_to_unrecorded` less the sensor samples lost on the
    /// way to the recorder alone (gaps the fault layers do not explain). A lower bound, exact
    /// when the recorder lost nothing.
    pub answers_to_rejected: u64,
    /// Sources in the recording that are no node of the graph.
    pub foreign_sources: Vec<u32>,
    /// Node killed, and when (s after the plant ran).
    pub killed: Option<String>,
    /// Well-formed frames the foreign publisher sent.
    pub foreign_sent: u64,
    /// Of those, counted FOREIGN by the node they were aimed at (last status).
    pub foreign_counted: u64,
    /// Node stopped (SIGSTOP), when and for how long.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub paused: Option<String>,
    /// The namespace link cut, and when (s after the plant ran).
    pub partitioned: Option<String>,
    /// Nodes started more than once.
    pub restarted: Vec<String>,
    /// `panicked at` lines in the stderr of the run.
    pub panics: u64,
    /// Processes of the run still alive after it ended (killed then).
    pub leftover: Vec<u32>,
    /// iceoryx2 services of the rig still present after the run.
    pub leftover_services: Vec<String>,
    /// The run's stderr.
    pub log: PathBuf,
}

/// Result of one case over one transport.
#[derive(Clone, Debug, Serialize)]
pub struct CaseResult {
    /// Case name.
    pub name: String,
    /// Transport.
    pub transport: String,
    /// Whether every criterion held.
    pub pass: bool,
    /// Expected behaviour.
    pub expect: String,
    /// Criteria that failed (empty when it passed).
    pub failures: Vec<String>,
    /// What was seen.
    pub observed: Observed,
}

/// The run-time context of one case.
#[derive(Debug)]
pub struct RunCtx<'a> {
    /// The matrix.
    pub matrix: &'a Matrix,
    /// The case.
    pub case: &'a Case,
    /// Transport.
    pub transport: TransportKind,
    /// Index of the run (unique rig name and port block).
    pub index: usize,
    /// Where case directories go.
    pub out: &'a Path,
    /// Fault-free MAE over this transport.
    pub baseline_mae: Option<f64>,
    /// SIGINT / SIGTERM: the run is killed and the case fails as interrupted.
    pub stop: &'a sbw_runtime::StopFlag,
}
