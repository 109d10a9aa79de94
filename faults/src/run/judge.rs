//! The pass criteria of a case against what its run showed.

use std::collections::BTreeMap;

use sbw_bus::{FaultCounts, FaultReport};

use super::observed::{Observed, RunCtx};
use crate::matrix::{ExitExpect, Pass};
use crate::observe::Recording;

/// Losses a publisher's fault layer explains on one topic (publisher side).
fn explained_losses(reports: &BTreeMap<String, FaultReport>, signal: &str) -> u64 {
    let mut t = FaultCounts::default();
    for r in reports.values() {
        for c in &r.counts {
            if c.side == sbw_bus::ApplySide::Publisher
                && c.topic.splitn(3, '/').nth(2) == Some(signal)
            {
                t.add(&c.counts);
            }
        }
    }
    t.dropped + t.stalled + t.partitioned + t.damaged() + t.reordered + t.hold_overflow + t.delayed
}

/// Frames of `signal` missing from the recording that the recorder accounted for: the larger
/// of what the fault layers explain and what the recorder reported lost or refused (a realtime
/// loop does not wait for the recorder; only a silent loss is a failure).
fn accounted_losses(obs: &Observed, reports: &BTreeMap<String, FaultReport>, signal: &str) -> u64 {
    let reported = obs.recorder_reported.get(signal).copied().unwrap_or(0);
    explained_losses(reports, signal).max(reported)
}

/// Answers to sensor samples the E2E check rejected: the answers to unrecorded samples less
/// the samples that only the recorder missed (gaps and a lost tail beyond what the fault layers
/// explain; the controller may well have received those).
pub(super) fn answers_to_rejected(
    obs: &Observed,
    reports: &BTreeMap<String, FaultReport>,
    rec: &Recording,
) -> u64 {
    // What the recorder missed: the gaps in the file, or more where the recorder's report
    // (with the tail `sbw run` counts: samples that never reached it) says so.
    let missing = rec.topics.get("sensor").map_or(0, |c| c.missing);
    let reported = obs.recorder_reported.get("sensor").copied().unwrap_or(0);
    let recorder_only = missing
        .max(reported)
        .saturating_sub(explained_losses(reports, "sensor"));
    obs.answers_to_unrecorded.saturating_sub(recorder_only)
}

/// Adds a failure for every criterion of the case's `pass` that the run broke.
pub(super) fn judge(
    ctx: &RunCtx<'_>,
    obs: &Observed,
    reports: &BTreeMap<String, FaultReport>,
    rec: Option<&Recording>,
    rig_is_plant: bool,
    failures: &mut Vec<String>,
) {
    let p = &ctx.case.pass;
    judge_run(ctx, obs, failures);
    judge_metrics(p, obs, failures);
    judge_nodes(p, obs, failures);
    judge_foreign(ctx, obs, failures);
    let needs_rec = p.recorder_complete || p.e2e;
    let finished = obs.exit_code == Some(0);
    let Some(rec) = rec else {
        if needs_rec && finished {
            failures.push("no recording to check".into());
        }
        return;
    };
    if p.e2e {
        judge_e2e(obs, reports, failures);
    }
    if p.recorder_complete {
        judge_recorder(obs, reports, rec, rig_is_plant, failures);
    }
}

/// The run itself: it ended in time with the expected status, no panic, nothing left over,
/// and the faults and the garbage were injected.
fn judge_run(ctx: &RunCtx<'_>, obs: &Observed, failures: &mut Vec<String>) {
    let p = &ctx.case.pass;
    if obs.timed_out {
        failures.push(format!(
            "the run did not end within timeout_s = {} s (killed)",
            ctx.matrix.defaults.timeout_s
        ));
    }
    match (p.exit, obs.exit_code) {
        (ExitExpect::Success, Some(0)) | (ExitExpect::Any, _) => {}
        (ExitExpect::Failure, Some(c)) if c != 0 => {}
        (want, got) => failures.push(format!(
            "exit: expected {want:?}, got status {got:?} (see {})",
            obs.log.display()
        )),
    }
    if obs.panics > 0 {
        failures.push(format!("{} panic(s) in {}", obs.panics, obs.log.display()));
    }
    if !obs.leftover.is_empty() {
        failures.push(format!(
            "processes left over after the run: {:?}",
            obs.leftover
        ));
    }
    if !obs.leftover_services.is_empty() {
        failures.push(format!(
            "iceoryx2 services left over: {:?}",
            obs.leftover_services
        ));
    }
    // A case whose plans injected nothing tested nothing (a low-traffic node's layer alone
    // may well inject nothing: the sum over the case's layers counts).
    if !obs.injected.is_empty()
        && obs
            .injected
            .values()
            .map(FaultCounts::injected)
            .sum::<u64>()
            == 0
    {
        failures.push("the fault layers injected nothing (the case tested nothing)".into());
    }
    if ctx.case.garbage.is_some() && obs.garbage.values().sum::<u64>() == 0 {
        failures.push("no garbage frame could be published".into());
    }
}

/// Tracking (MAE, and its ratio to the fault-free run) and the time to the safe state.
fn judge_metrics(p: &Pass, obs: &Observed, failures: &mut Vec<String>) {
    if let Some(max) = p.mae_ratio_max {
        match obs.mae_ratio {
            Some(r) if r <= max => {}
            Some(r) => failures.push(format!(
                "MAE ratio {r:.3} > {max} (MAE {:.3e})",
                obs.mae.unwrap_or(f64::NAN)
            )),
            None => failures.push("MAE ratio: no MAE (run or baseline failed)".into()),
        }
    }
    if let Some(max) = p.mae_max {
        match obs.mae {
            Some(m) if m <= max => {}
            Some(m) => failures.push(format!("MAE {m:.3e} > {max:e}")),
            None => failures.push("MAE: the run printed no metrics".into()),
        }
    }
    if let Some(bound) = obs.safe_bound_ms {
        match obs.time_to_safe_ms {
            Some(t) if t <= bound => {}
            Some(t) => failures.push(format!("time to safe state {t:.1} ms > {bound:.1} ms")),
            None => failures.push("the rig side never reported a safe state".into()),
        }
    }
}

/// What the nodes reported: Degraded, input timeouts, restarts.
fn judge_nodes(p: &Pass, obs: &Observed, failures: &mut Vec<String>) {
    for n in &p.degraded {
        if !obs.nodes.get(n).is_some_and(|s| s.degraded) {
            failures.push(format!("node {n} never reported Degraded"));
        }
    }
    for n in &p.faulted {
        if !obs.nodes.get(n).is_some_and(|s| s.fault) {
            failures.push(format!("node {n} never reported Fault"));
        }
    }
    // A restarted controller may answer again before the plant's hold ran out (a fast
    // restart): then the timeout policy had nothing to act on, which is no failure.
    let gap_within_hold = match (obs.longest_command_gap_ms, obs.command_hold_ms) {
        (Some(gap), Some(hold)) => gap < hold,
        _ => false,
    };
    for n in &p.timeouts {
        if obs.nodes.get(n).is_none_or(|s| s.timeouts == 0) && !gap_within_hold {
            failures.push(format!(
                "node {n} reported no input timeout (longest command gap {:.1} ms)",
                obs.longest_command_gap_ms.unwrap_or(f64::NAN)
            ));
        }
    }
    for n in &p.restarted {
        if !obs.restarted.contains(n) {
            failures.push(format!("node {n} was not restarted"));
        }
    }
}

/// A foreign publisher: its frames went out and the node they were aimed at refused them as
/// FOREIGN (a command answering one shows up in the answers to unrecorded samples).
fn judge_foreign(ctx: &RunCtx<'_>, obs: &Observed, failures: &mut Vec<String>) {
    let Some(x) = &ctx.case.foreign else {
        return;
    };
    if obs.foreign_sent == 0 {
        failures.push("no foreign frame could be published".into());
        return;
    }
    let target = foreign_target(x.signal, obs);
    if obs.foreign_counted == 0 && obs.exit_code == Some(0) {
        failures.push(format!(
            "{target} counted no FOREIGN frame of the {} sent",
            obs.foreign_sent
        ));
    }
}

/// The node a foreign frame on `signal` is aimed at: the controller (sensor) or the rig side.
pub(super) fn foreign_target(signal: crate::matrix::ForeignSignal, obs: &Observed) -> &'static str {
    match signal {
        crate::matrix::ForeignSignal::Sensor => "controller",
        crate::matrix::ForeignSignal::Command if obs.nodes.contains_key("bridge") => "bridge",
        crate::matrix::ForeignSignal::Command => "plant",
    }
}

/// End-to-end protection: no damaged frame reached the control law, no garbage passed, and
/// the controller counted what was injected on its inputs.
fn judge_e2e(obs: &Observed, reports: &BTreeMap<String, FaultReport>, failures: &mut Vec<String>) {
    if obs.answers_to_rejected > 0 {
        failures.push(format!(
            "{} commands/telemetry answer samples the E2E check rejected (a damaged frame reached the control law)",
            obs.answers_to_rejected
        ));
    }
    if !obs.foreign_sources.is_empty() {
        failures.push(format!(
            "recorded frames from unknown sources {:?} (garbage passed the E2E check)",
            obs.foreign_sources
        ));
    }
    // The controller counted no more damaged frames than were injected on its inputs, and
    // at least the garbage (sent well before its last status).
    if let Some(c) = obs.nodes.get("controller") {
        let inputs = ["sensor", "control", "reference"];
        let injected: u64 = inputs
            .iter()
            .map(|s| {
                reports
                    .values()
                    .flat_map(|r| &r.counts)
                    .filter(|c| c.topic.splitn(3, '/').nth(2) == Some(*s))
                    .map(|c| c.counts.damaged())
                    .sum::<u64>()
                    + obs.garbage.get(*s).copied().unwrap_or(0)
            })
            .sum();
        // Lower bound: the topics every controller subscribes to (the reference topic only
        // with `reference = "topic"`).
        let garbage: u64 = ["sensor", "control"]
            .iter()
            .map(|s| obs.garbage.get(*s).copied().unwrap_or(0))
            .sum();
        let counted = c.e2e.corrupt + c.e2e.wrong_version;
        if counted > injected {
            failures.push(format!(
                "controller counted {counted} damaged frames, only {injected} were injected"
            ));
        }
        // (only when the run completed: a run stopped early may report before the garbage)
        if counted < garbage && obs.exit_code == Some(0) {
            failures.push(format!("controller counted {counted} damaged frames, {garbage} garbage frames were sent to it"));
        }
    }
}

/// The recorder lost nothing that the fault layers do not explain.
fn judge_recorder(
    obs: &Observed,
    reports: &BTreeMap<String, FaultReport>,
    rec: &Recording,
    rig_is_plant: bool,
    failures: &mut Vec<String>,
) {
    let finished = obs.exit_code == Some(0);
    for (signal, c) in &rec.topics {
        let allowed = accounted_losses(obs, reports, signal);
        if c.missing > allowed {
            failures.push(format!(
                "recorder: {signal}: {} sequence numbers missing, the fault layers and the recorder's report account for {allowed}",
                c.missing
            ));
        }
        if c.duplicates > 0 {
            failures.push(format!(
                "recorder: {signal}: {} frames recorded twice",
                c.duplicates
            ));
        }
    }
    if let (Some(steps), true) = (obs.steps, finished) {
        let c = rec.topics.get("sensor").cloned().unwrap_or_default();
        let allowed = accounted_losses(obs, reports, "sensor");
        let expected = steps + u64::from(rig_is_plant);
        if c.recorded + allowed < expected {
            failures.push(format!(
                "recorder: sensor: {} of {expected} samples recorded, the fault layers and the recorder's report account for {allowed} losses",
                c.recorded
            ));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run::observed::NodeSummary;

    fn plant(timeouts: u64) -> Observed {
        let mut obs = Observed::default();
        obs.nodes.insert(
            "plant".into(),
            NodeSummary {
                timeouts,
                ..NodeSummary::default()
            },
        );
        obs.command_hold_ms = Some(20.0);
        obs
    }

    #[test]
    fn no_timeout_is_a_failure_only_when_a_gap_reached_the_hold() {
        let p = Pass {
            timeouts: vec!["plant".into()],
            ..Pass::default()
        };
        let judged = |obs: &Observed| {
            let mut f = Vec::new();
            judge_nodes(&p, obs, &mut f);
            f
        };
        let mut obs = plant(0);
        obs.longest_command_gap_ms = Some(7.6);
        assert!(judged(&obs).is_empty(), "restarted within the hold");
        obs.longest_command_gap_ms = Some(200.0);
        assert_eq!(judged(&obs).len(), 1, "a 200 ms stall without a timeout");
        let mut obs = plant(3);
        obs.longest_command_gap_ms = Some(200.0);
        assert!(judged(&obs).is_empty());
    }
}
