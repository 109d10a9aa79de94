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
    let mut watchdog = SampleWatchdog::new(
        Duration::from_secs_f64(ts),
        cfg.controller.safe_after_missed,
    );
    let mut last_k: Option<u64> = None;
    let mut last_seq = 0u32;
    let mut latest_ref: Option<Reference> = None;
    let (mut gaps, mut stale) = (0u64, 0u64);
    let mut frozen_sensor = FrozenSensor::new(cfg.controller.frozen_after);
    let mut steps = 0u64;
    loop {
        let mut until = Instant::now() + slice;
        if let Some(d) = watchdog.next_deadline() {
            until = until.min(d);
        }
        let got = sensor.recv_deadline(until)?;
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
            if watchdog.sample(now) != WatchState::Running {
                let back = if frozen_sensor.is_frozen() {
                    NodeState::Degraded
                } else {
                    NodeState::Running
                };
                status.set_state(back, s.header.sim_time_ns)?;
            }
            // The frozen-sensor monitor (`controller.frozen_after`).
            if let Some(frozen) = frozen_sensor.observe(s.message.steering_angle) {
                if frozen {
                    tracing::warn!(
                        angle = s.message.steering_angle,
                        "the angle reading is frozen: SafeStop until it moves"
                    );
                    status.set_state(NodeState::Degraded, s.header.sim_time_ns)?;
                } else {
                    status.set_state(NodeState::Running, s.header.sim_time_ns)?;
                }
            }
            if s.message.status == SensorStatus::Fault || frozen_sensor.is_frozen() {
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
                // The simulated plant sends its true τ_f (what `sbw sim` passes); a real rig
                // does not, and then the law gets 0 (only NASTSM's friction-from-input reads it).
                friction_torque: s.message.friction_torque.unwrap_or(0.0),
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
        } else {
            match watchdog.poll(now) {
                WatchAction::None => {}
                WatchAction::Degraded => status.set_state(NodeState::Degraded, 0)?,
                WatchAction::SafeStop { first } => {
                    command.publish(
                        &ActuatorCommand {
                            torque: 0.0,
                            mode: CommandMode::SafeStop,
                            answers: last_seq,
                        },
                        0,
                    )?;
                    if first {
                        status.set_state(NodeState::SafeState, 0)?;
                    }
                }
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
            watchdog.missed_periods(),
            stale,
        );
        status.set_timeouts(watchdog.timeouts());
        status.tick(now, 0)?;
    }
    status.set_timeouts(watchdog.timeouts());
    status.set_state(NodeState::Stopped, 0)?;
    tracing::info!(
        steps,
        gaps,
        stale,
        frozen_episodes = frozen_sensor.episodes(),
        timeouts = watchdog.timeouts(),
        "controller stopped"
    );
    Ok(ExitCode::SUCCESS)
}

/// Where the controller stands with respect to its samples.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WatchState {
    /// Samples come every period (or the loop has not started).
    Running,
    /// At least one period passed without the expected sample.
    Degraded,
    /// `safe_after_missed` periods without a sample: SafeStop commands are being sent.
    SafeState,
}

/// What the node must do now ([`SampleWatchdog::poll`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WatchAction {
    /// Nothing.
    None,
    /// Report Degraded.
    Degraded,
    /// Publish a SafeStop command (and report SafeState when `first`).
    SafeStop {
        /// First SafeStop of this outage.
        first: bool,
    },
}

/// The frozen-sensor plausibility monitor (`controller.frozen_after` = N, 0 = off): the angle
/// is taken as stuck once N consecutive readings are the same bit for bit, until it changes.
#[derive(Clone, Debug)]
pub struct FrozenSensor {
    n: u32,
    last: Option<u64>,
    same: u32,
    frozen: bool,
    episodes: u64,
}

impl FrozenSensor {
    /// A monitor for N identical readings (0: never frozen).
    pub fn new(n: u32) -> Self {
        Self {
            n,
            last: None,
            same: 0,
            frozen: false,
            episodes: 0,
        }
    }

    /// One reading; `Some(frozen)` when the verdict changed with it.
    pub fn observe(&mut self, angle: f64) -> Option<bool> {
        let bits = angle.to_bits();
        self.same = if self.last == Some(bits) {
            self.same.saturating_add(1)
        } else {
            1
        };
        self.last = Some(bits);
        let frozen = self.n > 0 && self.same >= self.n;
        if frozen == self.frozen {
            return None;
        }
        self.frozen = frozen;
        self.episodes += u64::from(frozen);
        Some(frozen)
    }

    /// Whether the reading is frozen now.
    pub fn is_frozen(&self) -> bool {
        self.frozen
    }

    /// Times the reading froze so far.
    pub fn episodes(&self) -> u64 {
        self.episodes
    }
}

/// The missing-sample reaction of the controller (issue 8), a pure state machine on the
/// monotonic time: the node tells it when samples come and asks it what to do when none came.
///
/// With period Ts and N = `safe_after_missed`: the sample after the one at t_s is due at
/// t_s + Ts; at t_s + 2·Ts one sample is missing (Degraded); at t_s + (N + 1)·Ts, N are
/// missing (SafeStop, SafeState), then one SafeStop per further period.
#[derive(Clone, Debug)]
pub struct SampleWatchdog {
    period: Duration,
    n: u32,
    last: Option<Instant>,
    state: WatchState,
    next: Option<Instant>,
    timeouts: u64,
    missed: u64,
}

impl SampleWatchdog {
    /// A watchdog for period `period`, SafeStop after `n` missed periods (0: never react).
    pub fn new(period: Duration, n: u32) -> Self {
        Self {
            period,
            n,
            last: None,
            state: WatchState::Running,
            next: None,
            timeouts: 0,
            missed: 0,
        }
    }

    /// A sample arrived at `now`; returns the state it ends (Running: none ended).
    pub fn sample(&mut self, now: Instant) -> WatchState {
        let was = self.state;
        self.last = Some(now);
        self.state = WatchState::Running;
        self.next = (self.n > 0).then(|| now + self.period * 2);
        was
    }

    /// When the node must call [`SampleWatchdog::poll`] at the latest (none: nothing pending).
    pub fn next_deadline(&self) -> Option<Instant> {
        self.next
    }

    /// What to do at `now` (call when no sample came).
    pub fn poll(&mut self, now: Instant) -> WatchAction {
        let (Some(last), Some(next)) = (self.last, self.next) else {
            return WatchAction::None;
        };
        if now < next {
            return WatchAction::None;
        }
        let since = now.saturating_duration_since(last);
        let missing = (since.as_nanos() / self.period.as_nanos().max(1)).saturating_sub(1) as u64;
        match self.state {
            WatchState::Running => {
                self.missed += 1;
                if missing >= u64::from(self.n) {
                    self.enter_safe(last, missing)
                } else {
                    self.state = WatchState::Degraded;
                    self.next = Some(last + self.period * (self.n + 1));
                    WatchAction::Degraded
                }
            }
            WatchState::Degraded => {
                if missing >= u64::from(self.n) {
                    self.enter_safe(last, missing)
                } else {
                    self.next = Some(last + self.period * (self.n + 1));
                    WatchAction::None
                }
            }
            WatchState::SafeState => {
                self.timeouts += 1;
                self.next = Some(last + self.period * (missing as u32).saturating_add(2));
                WatchAction::SafeStop { first: false }
            }
        }
    }

    fn enter_safe(&mut self, last: Instant, missing: u64) -> WatchAction {
        self.state = WatchState::SafeState;
        self.timeouts += 1;
        self.next = Some(last + self.period * (missing as u32).saturating_add(2));
        WatchAction::SafeStop { first: true }
    }

    /// The state.
    pub fn state(&self) -> WatchState {
        self.state
    }

    /// SafeStop commands asked for so far (`NodeStatus.timeouts`).
    pub fn timeouts(&self) -> u64 {
        self.timeouts
    }

    /// Outages seen (a sample overdue by at least one period), for `deadline_misses`.
    pub fn missed_periods(&self) -> u64 {
        self.missed
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const TS: Duration = Duration::from_millis(1);

    #[test]
    fn frozen_sensor_after_n_identical_readings_until_it_moves() {
        let mut f = FrozenSensor::new(3);
        assert_eq!(f.observe(0.1), None);
        assert_eq!(f.observe(0.1), None);
        assert_eq!(f.observe(0.1), Some(true));
        assert_eq!(f.observe(0.1), None);
        // One bit of change is movement.
        assert_eq!(f.observe(f64::from_bits(0.1f64.to_bits() + 1)), Some(false));
        assert_eq!(f.observe(0.2), None);
        assert_eq!(f.episodes(), 1);
        let mut off = FrozenSensor::new(0);
        assert!((0..1000).all(|_| off.observe(0.0).is_none()));
    }

    #[test]
    fn degraded_then_safe_state_then_recovery() {
        let t0 = Instant::now();
        let mut w = SampleWatchdog::new(TS, 3);
        // Nothing before the first sample.
        assert_eq!(w.poll(t0 + TS * 100), WatchAction::None);
        assert_eq!(w.next_deadline(), None);
        assert_eq!(w.sample(t0), WatchState::Running);
        assert_eq!(
            w.poll(t0 + TS),
            WatchAction::None,
            "the next sample is not late yet"
        );
        assert_eq!(w.next_deadline(), Some(t0 + TS * 2));
        assert_eq!(w.poll(t0 + TS * 2), WatchAction::Degraded);
        assert_eq!(w.state(), WatchState::Degraded);
        assert_eq!(w.poll(t0 + TS * 3), WatchAction::None);
        assert_eq!(w.next_deadline(), Some(t0 + TS * 4));
        assert_eq!(w.poll(t0 + TS * 4), WatchAction::SafeStop { first: true });
        assert_eq!(w.state(), WatchState::SafeState);
        assert_eq!(w.timeouts(), 1);
        // One SafeStop per further period.
        let next = w.next_deadline().unwrap();
        assert_eq!(next, t0 + TS * 5);
        assert_eq!(w.poll(next), WatchAction::SafeStop { first: false });
        assert_eq!(w.timeouts(), 2);
        // Samples return: Running, the outage is over.
        assert_eq!(w.sample(t0 + TS * 6), WatchState::SafeState);
        assert_eq!(w.state(), WatchState::Running);
        assert_eq!(w.poll(t0 + TS * 7), WatchAction::None);
        assert_eq!(w.missed_periods(), 1);
    }

    #[test]
    fn zero_never_reacts() {
        let t0 = Instant::now();
        let mut w = SampleWatchdog::new(TS, 0);
        w.sample(t0);
        assert_eq!(w.next_deadline(), None);
        assert_eq!(w.poll(t0 + TS * 1000), WatchAction::None);
        assert_eq!(w.timeouts(), 0);
    }

    proptest! {
        /// However the node is woken, the first SafeStop comes once N periods are missing and
        /// never before; SafeStops are counted one each.
        #[test]
        fn safe_stop_exactly_after_n_missed(n in 1u32..20, wakes in proptest::collection::vec(1u64..3000, 1..60)) {
            let t0 = Instant::now();
            let mut w = SampleWatchdog::new(TS, n);
            w.sample(t0);
            let mut t = t0;
            let mut stops = 0u64;
            for dt in wakes {
                t += Duration::from_micros(dt);
                let missing = (t - t0).as_micros() / 1000;
                let missing = missing.saturating_sub(1);
                match w.poll(t) {
                    WatchAction::SafeStop { first } => {
                        prop_assert!(missing >= u128::from(n), "SafeStop with {missing} missing < {n}");
                        prop_assert_eq!(first, stops == 0);
                        stops += 1;
                    }
                    WatchAction::Degraded => prop_assert!(missing >= 1),
                    WatchAction::None => {}
                }
                if missing >= u128::from(n) {
                    prop_assert_eq!(w.state(), WatchState::SafeState);
                }
            }
            prop_assert_eq!(w.timeouts(), stops);
        }
    }
}
