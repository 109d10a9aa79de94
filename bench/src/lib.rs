//! `sbw bench loop` and `sbw bench bus`: the closed loop over the bus, next to the raw
//! transport round trip measured in the same run.
//!
//! - **raw round trip**: this process publishes a SensorSample-sized frame on
//!   `sbw/<rig>/sensor`; an echo node (`sbw node echo`, a separate process) republishes the
//!   bytes unchanged on `sbw/<rig>/command`; the time until they are back is one round trip.
//! - **lockstep loop**: `sbw run`'s graph without recorder (plant + AIT2FLSC controller,
//!   paper-env1 cut to `--steps` steps): steps per second of wall time, and the plant's
//!   per-step round trip (sample published → its command received). One closed-loop step
//!   is one round trip plus the control law and the plant integration, so the target is
//!   ≥ 0.8 × 1 / (raw round-trip p50) steps per second.
//! - **wait strategies**: the lockstep loop and the raw round trip once per wait strategy
//!   (block, spin, spin-then-block), every node of the loop with the same one (not with
//!   `--wait`, which fixes one).
//! - **realtime**: the same graph paced by the clock at 1 kHz (Ts = 1 ms) and 10 kHz
//!   (Ts = 0.1 ms): deadline misses (a command not there before the next sample, or the plant
//!   waking more than one period late) and the p99 of the wake-up jitter.

mod echo;
mod files;
mod report;
pub mod tls;

use std::path::Path;

use anyhow::Result;
use sbw_bus::{TransportKind, WaitStrategy};
use sbw_launch::{LaunchOptions, Manifest};
use sbw_nodes::PlantMode;
use sbw_runtime::StopFlag;

pub use echo::{raw_rtt, wait_for_echo};
pub use files::{repo_file, short_scenario};
pub use report::{LockstepFigures, LoopOptions, LoopReport, RealtimeFigures, WaitFigures};

use files::{tempdir, unique};

fn transports(t: Option<TransportKind>) -> Vec<TransportKind> {
    t.map_or_else(
        || vec![TransportKind::Iceoryx2, TransportKind::Zenoh],
        |t| vec![t],
    )
}

/// Runs `sbw bench loop`: per transport the raw round trip, the lockstep loop and (unless
/// `no_realtime`) the realtime loop at 1 kHz and 10 kHz; with `tls`, the cost of TLS.
pub fn run_loop(a: &LoopOptions, stop: &StopFlag) -> Result<LoopReport> {
    let dir = tempdir()?;
    let mut manifest = Manifest::load(&repo_file(sbw_launch::DEFAULT_MANIFEST))?;
    // One wait strategy for the loop and the raw round trip it is compared with.
    if let Some(w) = a.wait {
        manifest = with_wait(&manifest, w);
    }
    let mut report = LoopReport {
        transports: Vec::new(),
        tls: None,
    };
    let lock_scn = short_scenario(&dir, 1e-4, a.steps)?;
    for (i, t) in transports(a.transport).into_iter().enumerate() {
        let port = a.zenoh_port + 20 * i as u16;
        // The manifest's wait strategy on this transport (`[bus.zenoh] wait` over Zenoh).
        let wait = sbw_bus::BusConfig {
            transport: t,
            ..manifest.bus.clone()
        }
        .effective_wait();
        eprintln!("bench loop: {t}: raw round trip ({} samples)", a.samples);
        let raw = raw_rtt(t, wait, a.samples, port, &dir, stop)?;
        eprintln!("bench loop: {t}: lockstep, {} steps", a.steps);
        let p = &lockstep(&manifest, t, &lock_scn, port + 5, stop)?;
        let target = if raw.p50_us > 0.0 {
            0.8e6 / raw.p50_us
        } else {
            0.0
        };
        let mut figures = LockstepFigures {
            transport: t.to_string(),
            steps_per_s: p.steps_per_s(),
            rtt_p50_us: p.rtt.p50_us,
            rtt_p99_us: p.rtt.p99_us,
            raw_rtt_p50_us: raw.p50_us,
            raw_rtt_p99_us: raw.p99_us,
            target_steps_per_s: target,
            meets_target: p.steps_per_s() >= target,
            steps: p.steps,
            realtime: Vec::new(),
            waits: Vec::new(),
        };
        if a.wait.is_none() {
            let base = a.zenoh_port + 200 + 20 * i as u16;
            figures.waits = waits(&manifest, t, a, base, &lock_scn, &dir, stop)?;
        }
        if !a.no_realtime {
            figures.realtime = realtime(&manifest, t, port, &dir, None, stop)?;
            if let Some(p) = a.rt_priority {
                let rt = sbw_runtime::RealtimeConfig {
                    priority: Some(p),
                    lock_memory: true,
                    ..Default::default()
                };
                figures
                    .realtime
                    .extend(realtime(&manifest, t, port + 40, &dir, Some(rt), stop)?);
            }
        }
        report.transports.push(figures);
    }
    if a.tls {
        report.tls = Some(tls::tls_cost(a.samples, a.steps, a.zenoh_port + 90, stop)?);
    }
    let _ = std::fs::remove_dir_all(&dir);
    Ok(report)
}

/// `manifest` with `wait` for every subscriber on every transport.
fn with_wait(manifest: &Manifest, wait: WaitStrategy) -> Manifest {
    let mut m = manifest.clone();
    m.bus.wait = wait;
    m.bus.zenoh.wait = None;
    m
}

/// The lockstep loop (plant + controller, no recorder) of `manifest` on transport `t`.
fn lockstep(
    manifest: &Manifest,
    t: TransportKind,
    scenario: &Path,
    zenoh_port: u16,
    stop: &StopFlag,
) -> Result<sbw_nodes::result::PlantResult> {
    let o = LaunchOptions {
        transport: Some(t),
        rig: Some(unique("bl")),
        scenario: Some(scenario.to_owned()),
        mode: Some(PlantMode::Lockstep),
        zenoh_port: Some(zenoh_port),
        no_recorder: true,
        ..LaunchOptions::default()
    };
    let out = sbw_launch::run_graph(manifest, &o, stop)?;
    let _ = std::fs::remove_dir_all(&out.run_dir);
    Ok(out.plant)
}

/// The lockstep loop and the raw round trip of transport `t` under each wait strategy.
fn waits(
    manifest: &Manifest,
    t: TransportKind,
    a: &LoopOptions,
    port: u16,
    scenario: &Path,
    dir: &Path,
    stop: &StopFlag,
) -> Result<Vec<WaitFigures>> {
    let strategies = [
        WaitStrategy::Block,
        WaitStrategy::Spin,
        WaitStrategy::SpinThenBlock { spins: 1000 },
    ];
    let mut figures = Vec::new();
    for (j, wait) in strategies.into_iter().enumerate() {
        let port = port + 6 * j as u16;
        eprintln!(
            "bench loop: {t}: lockstep and raw round trip, wait {}",
            wait.label()
        );
        let raw = raw_rtt(t, wait, a.samples, port, dir, stop)?;
        let p = lockstep(&with_wait(manifest, wait), t, scenario, port + 3, stop)?;
        figures.push(WaitFigures {
            wait: wait.label(),
            steps_per_s: p.steps_per_s(),
            rtt_p50_us: p.rtt.p50_us,
            raw_rtt_p50_us: raw.p50_us,
            raw_steps_per_s: if raw.p50_us > 0.0 {
                1e6 / raw.p50_us
            } else {
                0.0
            },
        });
    }
    Ok(figures)
}

/// The realtime loop of transport `t` at 1 kHz and 10 kHz, with `rt` scheduling if given.
fn realtime(
    manifest: &Manifest,
    t: TransportKind,
    port: u16,
    dir: &Path,
    rt: Option<sbw_runtime::RealtimeConfig>,
    stop: &StopFlag,
) -> Result<Vec<RealtimeFigures>> {
    let priority = rt.as_ref().and_then(|r| r.priority);
    let mut figures = Vec::new();
    for (j, (ts, steps)) in [(1e-3, 2_000u64), (1e-4, 10_000u64)]
        .into_iter()
        .enumerate()
    {
        let sched = priority.map_or("normal scheduling".into(), |p| format!("SCHED_FIFO {p}"));
        eprintln!(
            "bench loop: {t}: realtime {:.0} Hz, {steps} steps, {sched}",
            1.0 / ts
        );
        let scn = short_scenario(dir, ts, steps)?;
        let o = LaunchOptions {
            transport: Some(t),
            rig: Some(unique("br")),
            scenario: Some(scn),
            mode: Some(PlantMode::Realtime),
            zenoh_port: Some(port + 10 + 5 * j as u16),
            no_recorder: true,
            realtime: rt.clone(),
            ..LaunchOptions::default()
        };
        let out = sbw_launch::run_graph(manifest, &o, stop)?;
        let _ = std::fs::remove_dir_all(&out.run_dir);
        let p = &out.plant;
        let rt = p.realtime.unwrap_or_default();
        figures.push(RealtimeFigures {
            rate_hz: rt.rate_hz,
            priority,
            steps: p.steps,
            deadline_misses: rt.deadline_misses,
            overruns: rt.overruns,
            late: rt.late,
            jitter_p99_us: rt.jitter.p99_us,
            jitter_max_us: rt.jitter.max_us,
            rtt_p99_us: p.rtt.p99_us,
        });
    }
    Ok(figures)
}
