//! The controller node: answers every SensorSample with an ActuatorCommand (and a
//! ControllerTelemetry), through [`LoopCore::control`] with the values `sbw sim` passes.
//!
//! Sample k is identified by the header sequence counter of the SensorSample (extended to 64
//! bits); its time is t_k = k·Ts ([`LoopCore::time_of`], the one formula both sides use) and
//! the command carries `answers = sequence`. The reference is the controller's own generator
//! sampled at t_k, or the latest ReferenceSample of the reference topic (zero-order hold).
//!
//! Missing and late samples (documented reactions):
//! - a gap in the sequence (lost samples) is counted; the control law then steps once with the
//!   new sample at its own t_k: the sampled observer and adaptive laws advance one period per
//!   step and are not re-integrated over the gap (they see a larger error, which they correct);
//! - a sample older than the last one used (reordered, late) is dropped: its command could only
//!   be applied after a newer one;
//! - a sample whose status is `Fault` gets a SafeStop command (torque 0) and no control step;
//! - no sample for `safe_after_missed` periods after the loop started: one SafeStop command
//!   (answering the last sample), state Degraded; the next valid sample resumes Running
//!   (observer and adaptive states kept as they were: the law continues where it stopped);
//! - the simulation's true friction torque is not on the wire: the node passes τ_fric = 0
//!   (only NASTSM with `friction = "input"` reads it; AIT2FLSC, AT1FLSC and PID ignore it).

use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use sbw_bus::Bus;
use sbw_controller::Reference;
use sbw_schemas::{
    ActuatorCommand, CommandMode, Control, ControlCommand, ControllerTelemetry, NodeState,
    ReferenceSample, SensorSample, SensorStatus, Signal, Theta, Topic,
};

use super::{NodeConfig, ReferenceSource, StatusReporter, StopFlag, extend_sequence};
use crate::sim::{LoopCore, Measurement};

/// Runs the controller node until Control::Stop or a signal.
pub fn run(cfg: &NodeConfig, stop: &StopFlag) -> Result<ExitCode> {
    let scenario = cfg.load_scenario()?;
    let kind = cfg.kind(&scenario);
    let mut core = LoopCore::new(&scenario, kind)
        .map_err(|e| anyhow::anyhow!("scenario: field `{}`: {}", e.field, e.message))?;
    let bus = Bus::new(&cfg.bus, cfg.node_id).context("opening the bus")?;
    let t = |s| Topic::new(&cfg.rig, s);
    let mut sensor = bus.subscriber::<SensorSample>(&t(Signal::Sensor)?)?;
    let mut control = bus.subscriber::<Control>(&t(Signal::Control)?)?;
    let mut reference_sub = match cfg.controller.reference {
        ReferenceSource::Topic => Some(bus.subscriber::<ReferenceSample>(&t(Signal::Reference)?)?),
        ReferenceSource::Internal => None,
    };
    let mut command = bus.publisher::<ActuatorCommand>(&t(Signal::Command)?)?;
    let mut telemetry = bus.publisher::<ControllerTelemetry>(&t(Signal::Telemetry)?)?;
    let mut status = StatusReporter::new(
        &bus,
        &cfg.rig,
        &cfg.name,
        sbw_schemas::NodeRole::Controller,
        cfg.heartbeat_ms,
    )?;
    status.set_state(NodeState::Ready, 0)?;
    tracing::info!(controller = %kind, "controller ready");

    let ts = core.ts();
    let slice = Duration::from_millis(20);
    let safe_after = (cfg.controller.safe_after_missed > 0)
        .then(|| Duration::from_secs_f64(ts * f64::from(cfg.controller.safe_after_missed)));
    let mut last_k: Option<u64> = None;
    let mut last_seq = 0u32;
    let mut last_sample_at = Instant::now();
    let mut latest_ref: Option<Reference> = None;
    let (mut gaps, mut stale, mut late_cmds) = (0u64, 0u64, 0u64);
    let mut degraded = false;
    let mut steps = 0u64;
    loop {
        let got = sensor.recv_deadline(Instant::now() + slice)?;
        let now = Instant::now();
        if let Some(s) = got {
            let k = extend_sequence(last_k, s.header.sequence);
            if let Some(prev) = last_k {
                if k <= prev || k - prev > u64::from(u32::MAX / 2) {
                    stale += 1; // older than the sample already answered
                    continue;
                }
                gaps += k - prev - 1;
            }
            last_k = Some(k);
            last_seq = s.header.sequence;
            last_sample_at = now;
            if degraded {
                degraded = false;
                status.set_state(NodeState::Running, s.header.sim_time_ns)?;
            }
            if s.message.status == SensorStatus::Fault {
                command.publish(
                    &ActuatorCommand {
                        torque: 0.0,
                        mode: CommandMode::SafeStop,
                        answers: s.header.sequence,
                    },
                    s.header.sim_time_ns,
                )?;
                continue;
            }
            let m = Measurement {
                k,
                t: core.time_of(k),
                delta: s.message.steering_angle,
                friction_torque: 0.0,
            };
            if let Some(sub) = &mut reference_sub {
                while let Some(r) = sub.try_recv()? {
                    latest_ref = Some(Reference {
                        delta_d: r.message.delta_d,
                        delta_d_dot: r.message.delta_d_dot,
                        delta_d_ddot: r.message.delta_d_ddot,
                    });
                }
            }
            let r = latest_ref.unwrap_or_else(|| core.reference.sample(m.t));
            let c0 = Instant::now();
            let out = core.control(&m, &r);
            let compute = c0.elapsed().as_nanos().min(u128::from(u32::MAX)) as u32;
            command.publish(
                &ActuatorCommand {
                    torque: out.tau_sm,
                    mode: CommandMode::Run,
                    answers: s.header.sequence,
                },
                s.header.sim_time_ns,
            )?;
            if cfg.controller.telemetry {
                let d = &out.diagnostics;
                let tel = ControllerTelemetry {
                    answers: s.header.sequence,
                    e: d.e,
                    y_tilde: d.y_tilde,
                    e_hat: d.e_hat,
                    tau_c: d.tau_c,
                    tau_r: d.tau_r,
                    tau_sm: out.tau_sm,
                    theta: Theta::from_slice(core.controller.theta()).unwrap_or(Theta::EMPTY),
                    zeta: d.zeta,
                    varpi_hat: d.varpi_hat,
                    sigma: d.sigma,
                    compute_time_ns: compute,
                };
                telemetry.publish(&tel, s.header.sim_time_ns)?;
            }
            steps += 1;
            if steps & 0xFF != 0 {
                continue;
            }
        } else if let (Some(limit), Some(_)) = (safe_after, last_k) {
            if !degraded && now.saturating_duration_since(last_sample_at) >= limit {
                degraded = true;
                late_cmds += 1;
                command.publish(
                    &ActuatorCommand {
                        torque: 0.0,
                        mode: CommandMode::SafeStop,
                        answers: last_seq,
                    },
                    0,
                )?;
                status.set_state(NodeState::Degraded, 0)?;
            }
        }
        // Every 256 steps, and whenever no sample came: control topic, heartbeat.
        if stop.is_set() {
            break;
        }
        let mut quit = false;
        while let Some(c) = control.try_recv()? {
            if c.message.target.is_some_and(|t| t != cfg.node_id) {
                continue;
            }
            if matches!(
                c.message.command,
                ControlCommand::Stop | ControlCommand::EStop
            ) {
                quit = true;
            }
        }
        if quit {
            break;
        }
        let mut e2e = *sensor.counters();
        e2e.add(control.counters());
        e2e.lost = e2e.lost.max(gaps);
        status.update(
            command.published() + telemetry.published(),
            e2e,
            late_cmds,
            stale,
        );
        status.tick(now, 0)?;
    }
    status.set_state(NodeState::Stopped, 0)?;
    tracing::info!(steps, gaps, stale, "controller stopped");
    Ok(ExitCode::SUCCESS)
}
