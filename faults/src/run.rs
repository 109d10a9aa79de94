//! One matrix case over one transport: a short `sbw run` of the case's graph as a child
//! process, with the case's fault plans on its nodes, a kill or garbage injected by this
//! process, and every observation the pass criteria need.
//!
//! The child is `sbw run <case manifest> --json --out <case dir>` in its own process group (so
//! a run that overstays `timeout_s` is killed with every node), its stderr (the launcher's and
//! every node's) goes to `<case dir>/stderr.log` and is scanned for panics. This process also
//! opens the rig's bus (before the launcher, as the launcher does before its nodes) to see the
//! plant's status (the time origin of kills and garbage) and to publish garbage frames.

mod child;
mod collect;
mod judge;
mod observed;
mod prepare;
mod supervise;

use std::time::Duration;

use anyhow::Result;

pub use observed::{CaseResult, NodeSummary, Observed, RunCtx};
pub use supervise::FAULTS_NODE_ID;

use child::RunChild;
use prepare::prepare;
use supervise::{Watch, supervise};

/// Runs one case over one transport.
pub fn run_case(ctx: &RunCtx<'_>) -> CaseResult {
    let mut obs = Observed::default();
    let mut failures = Vec::new();
    match run_inner(ctx, &mut obs, &mut failures) {
        Ok(()) => {}
        Err(e) => failures.push(format!("run: {e:#}")),
    }
    CaseResult {
        name: ctx.case.name.clone(),
        transport: ctx.transport.to_string(),
        pass: failures.is_empty(),
        expect: ctx.case.expect.clone(),
        failures,
        observed: obs,
    }
}

/// Prepares, runs, observes and judges one case; `obs` and `failures` keep what was found
/// even when a step fails.
fn run_inner(ctx: &RunCtx<'_>, obs: &mut Observed, failures: &mut Vec<String>) -> Result<()> {
    let prepared = prepare(ctx)?;
    obs.safe_bound_ms = prepared.safe_bound_ms;
    obs.command_hold_ms = prepared.command_hold_ms;
    let mut watch = Watch::open(ctx, &prepared)?;
    let log = prepared.dir.join("stderr.log");
    obs.log = log.clone();
    let mut child = RunChild::spawn(ctx, &prepared.manifest_path, &prepared.dir, &log)?;
    let ended = supervise(ctx, &prepared, &mut watch, &mut child, obs, failures)?;
    obs.wall_s = child.started.elapsed().as_secs_f64();
    obs.exit_code = ended.status.and_then(|s| s.code());
    let topics = watch.close();
    // Whatever of the run is still alive now is left over.
    std::thread::sleep(Duration::from_millis(100));
    obs.leftover = collect::leftovers(&ended);
    let stdout = child.finish();
    obs.restarted = collect::restarted(&ended);
    obs.panics = collect::panics(&log);
    collect::metrics(&stdout, ctx.baseline_mae, obs);
    let reports = collect::fault_reports(ctx, &prepared.dir, obs, failures);
    obs.leftover_services = collect::leftover_services(ctx.transport, &topics);
    let recording = collect::recording(ctx, &prepared, failures);
    if let Some(r) = &recording {
        collect::from_recording(ctx, &prepared, r, obs);
        obs.answers_to_rejected = judge::answers_to_rejected(obs, &reports, r);
        if let Some(x) = &ctx.case.foreign {
            let target = judge::foreign_target(x.signal, obs);
            obs.foreign_counted = obs.nodes.get(target).map_or(0, |n| n.e2e.foreign);
        }
    }
    judge::judge(
        ctx,
        obs,
        &reports,
        recording.as_ref(),
        prepared.rig_is_plant,
        failures,
    );
    Ok(())
}
