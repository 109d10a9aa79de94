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
//!   so does every sample while the angle has not changed by a single bit for
//!   `controller.frozen_after` samples (a stuck sensor behind a valid CRC; state Degraded until
//!   the reading moves; off by default, 200 in controller-realtime.toml);
//! - missing samples ([`SampleWatchdog`], realtime rigs; `safe_after_missed` = N, 0 = off):
//!   one period without a sample beyond the expected one → state **Degraded** (status
//!   published); N periods without a sample → a SafeStop command (torque 0, answering the last
//!   sample) and state **SafeState**; while it lasts, one more SafeStop every period. Each
//!   SafeStop counts one in `NodeStatus.timeouts`. Before the first sample nothing is missed
//!   (the loop has not started);
//! - recovery: the first OK sample after an outage steps the law and returns to Running. The
//!   law keeps its whole state: Θ (Eq. 16) is what it learned about the plant and stays valid
//!   across an outage; the observer (Eq. 22) is driven by y − ŷ, so its correction term pulls
//!   ê to the new measurement within a few periods — re-initialising it to zero would assume
//!   e = ė = 0, a worse guess than the held estimate — and the generic `Controller::reset`
//!   would discard Θ too. The adaptive laws advance one period per sample (no re-integration
//!   over the gap), as for lost samples;
//! - τ_fric: the simulated plant puts its true friction torque in `SensorSample.friction_torque`
//!   and the node passes it on, exactly as `sbw sim` does; a rig that sends none gives 0
//!   (only NASTSM with `friction = "input"` reads it; AIT2FLSC, AT1FLSC and PID ignore it).

use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::Result;
use sbw_bus::{Publisher, Received, Subscriber};
use sbw_controller::Reference;
use sbw_runtime::{Ctx, Exit, Flow, Node, NodeError, Runtime, Start, StopFlag, extend_sequence};
use sbw_schemas::{
    ActuatorCommand, CommandMode, ControllerTelemetry, NodeRole, NodeState, NodeStatus,
    ReferenceSample, SensorSample, SensorStatus, Signal, Theta,
};
use sbw_sim::{ControlCore, Measurement};

use crate::watchdog::{FrozenSensor, SampleWatchdog, WatchAction, WatchState};
use crate::{NodeConfig, ReferenceSource};

/// The controller node: its law, its ports and its input monitors.
#[derive(Debug)]
pub struct ControllerNode {
    core: ControlCore,
    sensor: Subscriber<SensorSample>,
    reference: Option<Subscriber<ReferenceSample>>,
    command: Publisher<ActuatorCommand>,
    telemetry: Option<Publisher<ControllerTelemetry>>,
    watchdog: SampleWatchdog,
    frozen: FrozenSensor,
    last_k: Option<u64>,
    last_seq: u32,
    latest_ref: Option<Reference>,
    gaps: u64,
    stale: u64,
    steps: u64,
}

/// What the node reports when it stops.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ControllerReport {
    /// Control steps taken.
    pub steps: u64,
    /// Samples lost (sequence gaps).
    pub gaps: u64,
    /// Samples older than the last one used (dropped).
    pub stale: u64,
    /// Times the sensor reading froze.
    pub frozen_episodes: u64,
    /// SafeStop commands sent by the missing-sample watchdog.
    pub timeouts: u64,
}

impl ControllerNode {
    /// The law of `cfg`'s scenario with its ports on `bus` (subscribers first).
    pub fn open(cfg: &NodeConfig, bus: &sbw_bus::Bus) -> Result<Self> {
        let scenario = cfg.load_scenario()?;
        let kind = cfg.kind(&scenario);
        let core = ControlCore::new(&scenario, kind)
            .map_err(|e| anyhow::anyhow!("scenario: field `{}`: {}", e.field, e.message()))?;
        let h = cfg.header();
        let sensor = bus.subscriber::<SensorSample>(&h.topic(Signal::Sensor)?)?;
        let reference = match cfg.controller.reference {
            ReferenceSource::Topic => Some(bus.subscriber(&h.topic(Signal::Reference)?)?),
            ReferenceSource::Internal => None,
        };
        let command = bus.publisher(&h.topic(Signal::Command)?)?;
        let telemetry = match cfg.controller.telemetry {
            true => Some(bus.publisher(&h.topic(Signal::Telemetry)?)?),
            false => None,
        };
        let period = Duration::from_secs_f64(core.ts());
        tracing::info!(controller = %kind, "controller ready");
        Ok(Self {
            core,
            sensor,
            reference,
            command,
            telemetry,
            watchdog: SampleWatchdog::new(period, cfg.controller.safe_after_missed),
            frozen: FrozenSensor::new(cfg.controller.frozen_after),
            last_k: None,
            last_seq: 0,
            latest_ref: None,
            gaps: 0,
            stale: 0,
            steps: 0,
        })
    }

    /// A SafeStop (torque 0) answering `sequence`.
    fn safe_stop(&mut self, sequence: u32, sim_ns: u64) -> Result<(), NodeError> {
        let c = ActuatorCommand {
            torque: 0.0,
            mode: CommandMode::SafeStop,
            answers: sequence,
        };
        self.command.publish(&c, sim_ns)?;
        Ok(())
    }

    /// One OK sample: the monitors, then the law (or a SafeStop).
    fn on_sample(
        &mut self,
        s: &Received<SensorSample>,
        ctx: &mut Ctx<'_>,
    ) -> Result<(), NodeError> {
        let now = Instant::now();
        let k = extend_sequence(self.last_k, s.header.sequence);
        if let Some(prev) = self.last_k {
            if k <= prev || k - prev > u64::from(u32::MAX / 2) {
                self.stale += 1; // older than the sample already answered
                return Ok(());
            }
            self.gaps += k - prev - 1;
        }
        self.last_k = Some(k);
        self.last_seq = s.header.sequence;
        if self.watchdog.sample(now) != WatchState::Running {
            ctx.set_state(if self.frozen.is_frozen() {
                NodeState::Degraded
            } else {
                NodeState::Running
            });
        }
        if let Some(frozen) = self.frozen.observe(s.message.steering_angle) {
            if frozen {
                tracing::warn!(
                    angle = s.message.steering_angle,
                    "the angle reading is frozen: SafeStop until it moves"
                );
            }
            ctx.set_state(if frozen {
                NodeState::Degraded
            } else {
                NodeState::Running
            });
        }
        if s.message.status == SensorStatus::Fault || self.frozen.is_frozen() {
            return self.safe_stop(s.header.sequence, s.header.sim_time_ns);
        }
        self.control(k, s)
    }

    /// The law on sample k, its command and telemetry.
    fn control(&mut self, k: u64, s: &Received<SensorSample>) -> Result<(), NodeError> {
        let m = Measurement {
            k,
            t: self.core.time_of(k),
            delta: s.message.steering_angle,
            // The simulated plant sends its true τ_f (what `sbw sim` passes); a real rig does
            // not, and then the law gets 0 (only NASTSM's friction-from-input reads it).
            friction_torque: s.message.friction_torque.unwrap_or(0.0),
        };
        if let Some(sub) = &mut self.reference {
            while let Some(r) = sub.try_recv()? {
                self.latest_ref = Some(Reference {
                    delta_d: r.message.delta_d,
                    delta_d_dot: r.message.delta_d_dot,
                    delta_d_ddot: r.message.delta_d_ddot,
                });
            }
        }
        let r = self
            .latest_ref
            .unwrap_or_else(|| self.core.reference.sample(m.t));
        let c0 = Instant::now();
        let out = self.core.control(&m, &r);
        let compute = c0.elapsed().as_nanos().min(u128::from(u32::MAX)) as u32;
        let cmd = ActuatorCommand {
            torque: out.tau_sm,
            mode: CommandMode::Run,
            answers: s.header.sequence,
        };
        self.command.publish(&cmd, s.header.sim_time_ns)?;
        self.steps += 1;
        let Some(telemetry) = &mut self.telemetry else {
            return Ok(());
        };
        let d = &out.diagnostics;
        let tel = ControllerTelemetry {
            answers: s.header.sequence,
            e: d.e,
            y_tilde: d.y_tilde,
            e_hat: d.e_hat,
            tau_c: d.tau_c,
            tau_r: d.tau_r,
            tau_sm: out.tau_sm,
            theta: Theta::from_slice(self.core.controller.theta()).unwrap_or(Theta::EMPTY),
            zeta: d.zeta,
            varpi_hat: d.varpi_hat,
            sigma: d.sigma,
            compute_time_ns: compute,
        };
        telemetry.publish(&tel, s.header.sim_time_ns)?;
        Ok(())
    }

    /// No sample came: what the missing-sample watchdog says.
    fn on_silence(&mut self, ctx: &mut Ctx<'_>) -> Result<(), NodeError> {
        match self.watchdog.poll(Instant::now()) {
            WatchAction::None => {}
            WatchAction::Degraded => ctx.set_state(NodeState::Degraded),
            WatchAction::SafeStop { first } => {
                self.safe_stop(self.last_seq, 0)?;
                if first {
                    ctx.set_state(NodeState::SafeState);
                }
            }
        }
        Ok(())
    }
}

impl Node for ControllerNode {
    type Report = ControllerReport;

    fn step(&mut self, ctx: &mut Ctx<'_>) -> Result<Flow, NodeError> {
        let until = self
            .watchdog
            .next_deadline()
            .map_or(ctx.until(), |d| d.min(ctx.until()));
        match self.sensor.recv_deadline(until)? {
            Some(s) => self.on_sample(&s, ctx)?,
            None => self.on_silence(ctx)?,
        }
        Ok(Flow::Continue)
    }

    fn status(&self, status: &mut NodeStatus) {
        let mut e2e = *self.sensor.counters();
        e2e.lost = e2e.lost.max(self.gaps);
        status.e2e = e2e;
        status.published =
            self.command.published() + self.telemetry.as_ref().map_or(0, Publisher::published);
        status.deadline_misses = self.watchdog.missed_periods();
        status.late = self.stale;
        status.timeouts = self.watchdog.timeouts();
    }

    fn finish(&mut self, _ctx: &mut Ctx<'_>, _exit: Exit) -> Result<ControllerReport, NodeError> {
        let report = ControllerReport {
            steps: self.steps,
            gaps: self.gaps,
            stale: self.stale,
            frozen_episodes: self.frozen.episodes(),
            timeouts: self.watchdog.timeouts(),
        };
        tracing::info!(?report, "controller stopped");
        Ok(report)
    }
}

/// Runs the controller node until Control::Stop or a signal.
pub fn run(cfg: &NodeConfig, stop: &StopFlag) -> Result<ExitCode> {
    let mut runtime = Runtime::open(&cfg.header(), NodeRole::Controller, stop.clone())?;
    let mut node = ControllerNode::open(cfg, runtime.bus())?;
    runtime.run(&mut node, &Start::immediately())?;
    Ok(ExitCode::SUCCESS)
}
