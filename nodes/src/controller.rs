//! The controller node: answers every SensorSample with an ActuatorCommand (and, for the steps k
//! that are multiples of `controller.telemetry_every`, a ControllerTelemetry), through
//! `ControlCore::control` with the values `sbw sim` passes.
//!
//! Sample k is identified by the header sequence counter of the SensorSample (extended to 64
//! bits); its time is t_k = k·Ts (`ControlCore::time_of`, the one formula both sides use) and
//! the command carries `answers = sequence`. The reference is the controller's own generator
//! sampled at t_k, or the latest ReferenceSample of the reference topic (zero-order hold).
//!
//! Missing and late samples (documented reactions):
//! - a gap in the sequence (lost samples) is counted; the control law then steps once with the
//!   new sample at its own t_k: the sampled observer and adaptive laws advance one period per
//!   step and are not re-integrated over the gap (they see a larger error, which they correct);
//! - a sample whose sequence counter is not ahead of the last one used, yet passed the
//!   end-to-end checks, comes from a **restarted rig side** (the E2E check rejects reordered and
//!   replayed frames and admits a new incarnation of the pinned source only): the index starts
//!   again from its counter, so the controller answers the new process at once (counted in
//!   `restarts`); its law keeps its state, as after an outage;
//! - **its own output is checked**: a non-finite torque, or one beyond `controller.max_torque`,
//!   is a law that blew up, not a command: the controller sends a SafeStop instead, reports
//!   **Fault** and answers every further sample with a SafeStop (the fault latches until the
//!   process restarts);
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
use sbw_controller::{ControlOutput, Reference};
use sbw_runtime::{Ctx, Exit, Flow, Node, NodeError, Runtime, Start, StopFlag, extend_sequence};
use sbw_schemas::{
    ActuatorCommand, CommandMode, ControllerTelemetry, NodeRole, NodeState, NodeStatus,
    ReferenceSample, SensorSample, SensorStatus, Signal, Theta,
};
use sbw_sim::{ControlCore, Measurement};

use crate::config::{NodeConfig, ReferenceSource};
use crate::watchdog::{FrozenSensor, SampleWatchdog, WatchAction, WatchState};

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
    restarts: u64,
    steps: u64,
    max_torque: Option<f64>,
    /// Telemetry for the steps k that are multiples of this.
    telemetry_every: u64,
    /// The law's output was not a torque: SafeStop from now on.
    faulted: bool,
}

/// What the node reports when it stops.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ControllerReport {
    /// Control steps taken.
    pub steps: u64,
    /// Samples lost (sequence gaps).
    pub gaps: u64,
    /// Restarts of the rig side seen (a new incarnation of the sensor's publisher).
    pub restarts: u64,
    /// Whether the law's output failed the output check (non-finite or beyond the limit).
    pub faulted: bool,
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
        let sensor = h.subscriber::<SensorSample>(bus)?;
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
            restarts: 0,
            steps: 0,
            max_torque: cfg.controller.max_torque,
            telemetry_every: u64::from(cfg.controller.telemetry_every.max(1)),
            faulted: false,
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
        let k = self.index_of(s.header.sequence);
        if let Some(prev) = self.last_k {
            self.gaps += k.saturating_sub(prev + 1);
        }
        self.last_k = Some(k);
        self.last_seq = s.header.sequence;
        if self.watchdog.sample(now) != WatchState::Running && !self.faulted {
            ctx.set_state(if self.frozen.is_frozen() {
                NodeState::Degraded
            } else {
                NodeState::Running
            });
        }
        if let Some(frozen) = self.frozen.observe(s.message.steering_angle)
            && !self.faulted
        {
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
        if s.message.status == SensorStatus::Fault || self.frozen.is_frozen() || self.faulted {
            return self.safe_stop(s.header.sequence, s.header.sim_time_ns);
        }
        self.control(k, s, ctx)
    }

    /// The sample index of an OK sample with counter `sequence`. A counter that is not ahead of
    /// the last one belongs to a restarted rig side (the E2E check admits nothing else): its
    /// index starts again from the counter.
    fn index_of(&mut self, sequence: u32) -> u64 {
        let delta = sequence.wrapping_sub(self.last_seq);
        if self.last_k.is_some() && (delta == 0 || delta >= 1 << 31) {
            self.restarts += 1;
            tracing::info!(
                from = self.last_seq,
                to = sequence,
                "the rig side restarted: answering its new samples"
            );
            self.last_k = None;
        }
        extend_sequence(self.last_k, sequence)
    }

    /// The law on sample k, its command and telemetry.
    fn control(
        &mut self,
        k: u64,
        s: &Received<SensorSample>,
        ctx: &mut Ctx<'_>,
    ) -> Result<(), NodeError> {
        let m = Measurement {
            k,
            t: self.core.time_of(k),
            delta: s.message.steering_angle,
            // The simulated plant sends its true τ_f (what `sbw sim` passes); a real rig does
            // not (only NASTSM's friction-from-input reads it, and takes 0 then).
            friction_torque: s.message.friction_torque,
        };
        if let Some(sub) = &mut self.reference {
            while let Some(r) = sub.try_recv()? {
                self.latest_ref = Some(crate::reference::from_wire(&r.message));
            }
        }
        let r = self
            .latest_ref
            .unwrap_or_else(|| self.core.reference.sample(m.t));
        let c0 = Instant::now();
        let out = self.core.control(&m, &r);
        let compute = c0.elapsed().as_nanos().min(u128::from(u32::MAX)) as u32;
        if let Err(why) = check_output(&out, self.max_torque) {
            tracing::error!(
                torque = out.tau_sm,
                "the control law failed ({why}): SafeStop from now on, state Fault"
            );
            self.faulted = true;
            ctx.set_state(NodeState::Fault);
            return self.safe_stop(s.header.sequence, s.header.sim_time_ns);
        }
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
        if !k.is_multiple_of(self.telemetry_every) {
            return Ok(());
        }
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
        let action = self.watchdog.poll(Instant::now());
        if let WatchAction::SafeStop { .. } = action {
            self.safe_stop(self.last_seq, 0)?;
        }
        match action {
            _ if self.faulted => {} // the Fault stays what is reported
            WatchAction::None => {}
            WatchAction::Degraded => ctx.set_state(NodeState::Degraded),
            WatchAction::SafeStop { first } => {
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
        status.timeouts = self.watchdog.timeouts();
    }

    fn finish(&mut self, _ctx: &mut Ctx<'_>, _exit: Exit) -> Result<ControllerReport, NodeError> {
        let report = ControllerReport {
            steps: self.steps,
            gaps: self.gaps,
            restarts: self.restarts,
            faulted: self.faulted,
            frozen_episodes: self.frozen.episodes(),
            timeouts: self.watchdog.timeouts(),
        };
        tracing::info!(?report, "controller stopped");
        Ok(report)
    }
}

/// Why a law's output is not a torque to send: non-finite (or replaced by the law because it
/// was), or beyond `max` in magnitude.
pub fn check_output(out: &ControlOutput, max: Option<f64>) -> Result<(), String> {
    let tau = out.tau_sm;
    if !tau.is_finite() {
        return Err(format!("non-finite torque {tau}"));
    }
    if out.diagnostics.diverged {
        return Err("the law diverged (its torque was not finite)".into());
    }
    match max {
        Some(m) if tau.abs() > m => Err(format!(
            "|τ_sm| = {:.3} N·m beyond controller.max_torque = {m}",
            tau.abs()
        )),
        _ => Ok(()),
    }
}

/// Runs the controller node until Control::Stop or a signal.
pub fn run(cfg: &NodeConfig, stop: &StopFlag) -> Result<ExitCode> {
    let mut runtime = Runtime::open(&cfg.header(), NodeRole::Controller, stop.clone())?;
    let mut node = ControllerNode::open(cfg, runtime.bus())?;
    runtime.run(&mut node, &Start::immediately())?;
    Ok(ExitCode::SUCCESS)
}
