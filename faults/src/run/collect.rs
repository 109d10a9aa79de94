//! What a run left behind, read into the observations: leftover processes and iceoryx2
//! services, panics in stderr, the metrics on stdout, the nodes' fault reports, the recording.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use sbw_bus::{FaultReport, TransportKind};
use sbw_launch::LAUNCHER_NODE_ID;
use sbw_schemas::{NodeState, Topic};

use super::observed::{NodeSummary, Observed, RunCtx};
use super::prepare::PreparedCase;
use super::supervise::Ended;
use crate::observe::{Recording, alive, cmdline};

/// Processes of the run still alive: same pid and same command line (the node itself, not a
/// reused pid).
pub(super) fn leftovers(ended: &Ended) -> Vec<u32> {
    let mut left = Vec::new();
    for (pid, seen) in &ended.seen {
        let now = cmdline(*pid);
        if alive(*pid) && &now == seen {
            left.push(*pid);
        }
    }
    left
}

/// Nodes started more than once.
pub(super) fn restarted(ended: &Ended) -> Vec<String> {
    ended
        .pids_of
        .iter()
        .filter(|(_, p)| p.len() > 1)
        .map(|(n, _)| n.clone())
        .collect()
}

/// `panicked at` lines in the run's stderr.
pub(super) fn panics(log: &Path) -> u64 {
    let err = std::fs::read_to_string(log).unwrap_or_default();
    err.lines().filter(|l| l.contains("panicked at")).count() as u64
}

/// Steps and MAE from the metrics object `sbw run --json` printed, and the MAE ratio to the
/// fault-free run.
pub(super) fn metrics(stdout: &str, baseline_mae: Option<f64>, obs: &mut Observed) {
    if let Ok(v) = serde_json::from_str::<serde_json::Value>(stdout.trim()) {
        obs.steps = v.get("steps").and_then(serde_json::Value::as_u64);
        obs.mae = v
            .get("overall")
            .and_then(|o| o.get("mae"))
            .and_then(serde_json::Value::as_f64);
        obs.recorder_reported = recorder_reported(&v);
    }
    if let (Some(mae), Some(b)) = (obs.mae, baseline_mae)
        && b > 0.0
    {
        obs.mae_ratio = Some(mae / b);
    }
}

/// Per topic signal, the frames the recorder reported lost or refused.
fn recorder_reported(v: &serde_json::Value) -> BTreeMap<String, u64> {
    let Some(topics) = v
        .get("recording")
        .and_then(|r| r.get("topics"))
        .and_then(serde_json::Value::as_object)
    else {
        return BTreeMap::new();
    };
    let count = |t: &serde_json::Value, k: &str| t.get(k).and_then(serde_json::Value::as_u64);
    topics
        .iter()
        .map(|(name, t)| {
            let n = count(t, "lost").unwrap_or(0) + count(t, "rejected").unwrap_or(0);
            (name.clone(), n)
        })
        .collect()
}

/// The fault report of every node with a plan (a killed node may have none).
pub(super) fn fault_reports(
    ctx: &RunCtx<'_>,
    dir: &Path,
    obs: &mut Observed,
    failures: &mut Vec<String>,
) -> BTreeMap<String, FaultReport> {
    let case = ctx.case;
    let mut reports: BTreeMap<String, FaultReport> = BTreeMap::new();
    for node in case.faults.keys() {
        let path = dir.join(format!("{node}-faults.json"));
        match FaultReport::read(&path) {
            Ok(r) => {
                obs.injected.insert(node.clone(), r.total("*"));
                reports.insert(node.clone(), r);
            }
            Err(e) => {
                if case.kill.as_ref().is_none_or(|k| &k.node != node) {
                    failures.push(format!("fault report of {node}: {e}"));
                }
            }
        }
    }
    reports
}

/// iceoryx2 services of the rig left behind.
pub(super) fn leftover_services(transport: TransportKind, topics: &[Topic]) -> Vec<String> {
    let mut left = Vec::new();
    if transport == TransportKind::Iceoryx2 {
        for t in topics {
            if sbw_bus::service_exists(t).unwrap_or(false) {
                left.push(t.as_str().to_owned());
            }
        }
    }
    left
}

/// The run's recording, if there is a readable one.
pub(super) fn recording(
    ctx: &RunCtx<'_>,
    prepared: &PreparedCase,
    failures: &mut Vec<String>,
) -> Option<Recording> {
    let case = ctx.case;
    let mcap = prepared.dir.join(format!("{}.mcap", prepared.rig));
    if !mcap.exists() {
        return None;
    }
    match Recording::read(&mcap) {
        Ok(r) => Some(r),
        Err(e) => {
            // A recorder killed mid-write leaves a truncated file: only a failure where the
            // case checks the recording.
            if case.pass.recorder_complete || case.pass.e2e {
                failures.push(format!("recording: {e:#}"));
            }
            None
        }
    }
}

/// What the recording shows: continuity, every node's last status, answers to rejected
/// samples, foreign sources and the time to the safe state.
pub(super) fn from_recording(
    ctx: &RunCtx<'_>,
    prepared: &PreparedCase,
    r: &Recording,
    obs: &mut Observed,
) {
    let case = ctx.case;
    let names = &prepared.names;
    obs.recorder = r.topics.clone();
    for n in names {
        if let Some(s) = r.last_status(n) {
            obs.nodes.insert(
                n.clone(),
                NodeSummary {
                    state: format!("{:?}", s.state),
                    degraded: r.ever(n, NodeState::Degraded),
                    fault: r.ever(n, NodeState::Fault),
                    safe_state: r.ever(n, NodeState::SafeState),
                    e2e: s.e2e,
                    deadline_misses: s.deadline_misses,
                    timeouts: s.timeouts,
                    interventions: s.interventions.total(),
                },
            );
        }
    }
    obs.answers_to_unrecorded = r.answers_to_unrecorded();
    obs.longest_command_gap_ms = r
        .longest_command_gap()
        .map(|(from, to)| (to - from) as f64 * 1e-6);
    let known: BTreeSet<u32> = (1..=names.len() as u32).chain([LAUNCHER_NODE_ID]).collect();
    obs.foreign_sources = r.sources.difference(&known).copied().collect();
    let rig_node = &prepared.rig_node;
    // Only where something was done to the graph (a fault-free run has no "safe reaction").
    if case.pass.safe_within.is_some() {
        // The reaction to the command stream going silent: the first safe status within the
        // longest gap of the command topic, from the last command before it.
        obs.time_to_safe_ms = r.longest_command_gap().and_then(|(from, to)| {
            r.time_to_safe_ms(rig_node, from)
                .filter(|ms| from + (ms * 1e6) as u64 <= to)
        });
    } else if !case.faults.is_empty() || case.kill.is_some() {
        obs.time_to_safe_ms = r.time_to_safe_ms(rig_node, 0);
    }
}
