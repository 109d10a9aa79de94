//! The rig side of the loop: one contract ([`RigSide`]) for the simulated plant and the hardware
//! bridge, and one loop ([`RigLoop`]) that runs it in lockstep or in real time, so that which rig
//! runs is a change of config and the controller cannot tell them apart.
//!
//! Every period k (t_k = k·Ts):
//! 1. [`RigSide::read`]: the sensor sample of period k, published as the SensorSample whose
//!    header sequence counter identifies k, after the reference δ_d(t_k) the rig scores
//!    against ([`RigSide::reference`], where it has one), so a recording holds both;
//! 2. the commands that arrive are offered to [`RigSide::offer`]; the one answering k ends the
//!    wait;
//! 3. [`RigSide::apply`]: the command in force over [t_k, t_k+1).
//!
//! - **Lockstep** (simulation only): waits for the command answering k without a time limit
//!   other than `command_timeout` (then the run fails: going on would break determinism);
//!   commands answering an older sample are counted `late` and not offered. Deterministic.
//! - **Realtime**: period k starts at t0 + k·Ts on the monotonic clock (sleep, then spin the
//!   last `spin`); every command that arrives within `answer_window` of the period start is
//!   offered (the rig decides what is in force: zero-order hold, watchdog); the wait also ends
//!   when [`RigSide::due`] says the rig must act. A rig waking more than a period late counts an
//!   overrun and its schedule slips (the period starts now): periods run back to back would
//!   hand the controller periods it had no chance to answer. Wake-up lateness is the jitter.
//!
//! On every exit path the rig is put into its safe state ([`RigSide::safe_state`]): at the end
//! of the run, on an error, and when the loop is dropped (a panic unwinding through it).

use std::time::{Duration, Instant};

use sbw_bus::{Publisher, Subscriber};
use sbw_schemas::{
    ActuatorCommand, Control, ControlCommand, NodeState, NodeStatus, ReferenceSample, SensorSample,
    Signal,
};
use sbw_stats::{LatencyStats, Timing};

use crate::error::NodeError;
use crate::node::{Ctx, Exit, Flow, Node};
use crate::pace::sleep_until;

/// What the rig side of the loop is: the simulated plant, or the bridge to a bench.
pub trait RigSide {
    /// What a finished run returns.
    type Report;

    /// The sample of period k and its simulation time t_k (ns).
    fn read(&mut self, k: u64) -> (SensorSample, u64);

    /// The reference δ_d of the sample just read (by [`Self::read`] or [`Self::last_sample`]):
    /// what the rig scores the run against. Published on the reference topic before the
    /// sample; none (the default) publishes nothing.
    fn reference(&self) -> Option<ReferenceSample> {
        None
    }

    /// A command that passed the end-to-end checks, received while sample `latest` is the newest
    /// published. Returns whether the rig accepted it (it is in force now).
    fn offer(&mut self, command: &ActuatorCommand, latest: u32) -> bool;

    /// Ends period k: the command in force over [t_k, t_k+1). Finish ends the run (diverged).
    fn apply(&mut self, k: u64, answered: bool) -> Result<Flow, NodeError>;

    /// When the rig must act at the latest, whatever the command wait (a watchdog stage).
    fn due(&self) -> Option<Instant> {
        None
    }

    /// The loop starts now (sample 0 is next); `by_control`: started by `Control::Start`.
    fn begin(&mut self, by_control: bool) {
        let _ = by_control;
    }

    /// An operator or launcher command (Enable, Disable, EStop; Start while running).
    fn on_control(&mut self, command: ControlCommand) {
        let _ = command;
    }

    /// The node state the rig wants reported, if it has one of its own.
    fn state(&self) -> Option<NodeState> {
        None
    }

    /// Adds the rig's own counters to the status.
    fn status(&self, summary: &LoopSummary, status: &mut NodeStatus) {
        let _ = (summary, status);
    }

    /// The sample of t_N after the last period, published so that a recording holds every
    /// sample the metrics used (the simulated plant); none by default.
    fn last_sample(&mut self, n: u64) -> Option<(SensorSample, u64)> {
        let _ = n;
        None
    }

    /// Zero torque, drive disabled: the safe state, now. Called on every exit path (more than
    /// once is harmless).
    fn safe_state(&mut self);

    /// The report of the run.
    fn report(&mut self, summary: &LoopSummary) -> Self::Report;
}

/// How the rig side advances.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Pacing {
    /// Wait for the command answering each sample (simulation only).
    Lockstep {
        /// Give up (fail) when it does not come within this time.
        command_timeout: Duration,
    },
    /// On the clock, every `period`.
    Realtime {
        /// The control period Ts.
        period: Duration,
        /// How long after the start of a period commands are waited for.
        answer_window: Duration,
        /// Wake this long before each period and spin the rest (low jitter).
        spin: Duration,
    },
}

/// Settings of a [`RigLoop`].
#[derive(Clone, Debug, PartialEq)]
pub struct RigLoopConfig {
    /// Lockstep or realtime.
    pub pacing: Pacing,
    /// Periods to run (none: until stopped).
    pub steps: Option<u64>,
    /// Wait for a subscriber of the sensor topic before sample 0 (up to `start_timeout`), then
    /// `settle`: the controller must see sample 0.
    pub wait_for_subscriber: bool,
    /// How long to wait for it.
    pub start_timeout: Duration,
    /// Pause between the subscriber and sample 0 (Zenoh declarations travel asynchronously).
    pub settle: Duration,
    /// Publish `Control::Stop` to the rig when the run is over (ends a hand-started graph).
    pub stop_rig_at_end: bool,
}

/// What the loop measured and counted, for the rig's report and status.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LoopSummary {
    /// Periods completed.
    pub steps: u64,
    /// Wall time of the loop (s).
    pub wall_s: f64,
    /// Sample published → the command answering it received.
    pub rtt: Timing,
    /// Realtime: wake-up lateness of the periods.
    pub jitter: Timing,
    /// Commands received (every one that passed the end-to-end checks).
    pub commands: u64,
    /// Commands that did not answer the period they arrived in, or that the rig refused.
    pub late: u64,
    /// Periods without the command answering their sample.
    pub unanswered: u64,
    /// Realtime: periods the rig itself started more than one period late.
    pub overruns: u64,
    /// Stopped before its last period (signal, Control::Stop, failure).
    pub interrupted: bool,
    /// Ended by the rig (a diverged simulation).
    pub ended_by_rig: bool,
}

/// A lockstep command wait in progress.
#[derive(Clone, Copy, Debug)]
struct Awaiting {
    sequence: u32,
    sent: Instant,
    give_up: Instant,
}

/// The loop of the rig side around a [`RigSide`]: a [`Node`] for the runtime.
#[derive(Debug)]
pub struct RigLoop<R: RigSide> {
    rig: R,
    config: RigLoopConfig,
    sensor: Publisher<SensorSample>,
    reference: Publisher<ReferenceSample>,
    command: Subscriber<ActuatorCommand>,
    control: Option<Publisher<Control>>,
    k: u64,
    awaiting: Option<Awaiting>,
    t0: Instant,
    begun: Instant,
    rtt: LatencyStats,
    jitter: LatencyStats,
    summary: LoopSummary,
    safe: bool,
}

/// Largest number of per-period timings kept (round trip, jitter): 4 M × 4 bytes each.
const MAX_TIMINGS: usize = 1 << 22;

impl<R: RigSide> RigLoop<R> {
    /// The loop around `rig`, with its ports on `ctx`'s bus (subscribers first).
    pub fn open(
        rig: R,
        config: RigLoopConfig,
        bus: &sbw_bus::Bus,
        header: &crate::header::NodeHeader,
    ) -> Result<Self, NodeError> {
        let command = header.subscriber::<ActuatorCommand>(bus)?;
        let sensor = bus.publisher::<SensorSample>(&header.topic(Signal::Sensor)?)?;
        let reference = bus.publisher::<ReferenceSample>(&header.topic(Signal::Reference)?)?;
        let control = match config.stop_rig_at_end {
            true => Some(bus.publisher::<Control>(&header.topic(Signal::Control)?)?),
            false => None,
        };
        let cap = config
            .steps
            .map_or(1 << 20, |n| n.min(MAX_TIMINGS as u64) as usize);
        let now = Instant::now();
        Ok(Self {
            rig,
            config,
            sensor,
            reference,
            command,
            control,
            k: 0,
            awaiting: None,
            t0: now,
            begun: now,
            rtt: LatencyStats::new(cap),
            jitter: LatencyStats::new(cap),
            summary: LoopSummary::default(),
            safe: false,
        })
    }

    /// The rig.
    pub fn rig(&self) -> &R {
        &self.rig
    }

    /// End-to-end counts of the command topic.
    pub fn command_counters(&self) -> &sbw_schemas::E2eCounters {
        self.command.counters()
    }

    /// The summary as it stands.
    pub fn summary(&self) -> LoopSummary {
        LoopSummary {
            steps: self.k,
            wall_s: self.begun.elapsed().as_secs_f64(),
            rtt: self.rtt.summary(),
            jitter: self.jitter.summary(),
            ..self.summary.clone()
        }
    }

    fn done(&self) -> bool {
        self.config.steps.is_some_and(|n| self.k >= n)
    }

    /// Publishes the sample of period k; its sequence counter.
    fn publish(&mut self, ctx: &mut Ctx<'_>) -> Result<u32, NodeError> {
        let (sample, sim_ns) = self.rig.read(self.k);
        self.publish_sample(ctx, &sample, sim_ns)
    }

    /// The reference of `sample` (if the rig has one), then `sample`, at `sim_ns`.
    fn publish_sample(
        &mut self,
        ctx: &mut Ctx<'_>,
        sample: &SensorSample,
        sim_ns: u64,
    ) -> Result<u32, NodeError> {
        ctx.set_sim_time(sim_ns);
        if let Some(r) = self.rig.reference() {
            self.reference.publish(&r, sim_ns)?;
        }
        Ok(self.sensor.publish(sample, sim_ns)?)
    }

    fn end_period(&mut self, ctx: &mut Ctx<'_>, answered: bool) -> Result<Flow, NodeError> {
        if !answered {
            self.summary.unanswered += 1;
        }
        let flow = self.rig.apply(self.k, answered)?;
        self.k += 1;
        if let Some(s) = self.rig.state() {
            ctx.set_state(s);
        }
        if flow == Flow::Finish {
            self.summary.ended_by_rig = true;
        }
        Ok(if self.done() { Flow::Finish } else { flow })
    }

    fn lockstep(&mut self, ctx: &mut Ctx<'_>, timeout: Duration) -> Result<Flow, NodeError> {
        let a = match self.awaiting {
            Some(a) => a,
            None => {
                let sent = Instant::now();
                let sequence = self.publish(ctx)?;
                let a = Awaiting {
                    sequence,
                    sent,
                    give_up: sent + timeout,
                };
                self.awaiting = Some(a);
                a
            }
        };
        loop {
            match self.command.recv_deadline(ctx.until().min(a.give_up))? {
                Some(c) if c.message.answers == a.sequence => {
                    self.rtt.record_since(a.sent);
                    self.summary.commands += 1;
                    self.awaiting = None;
                    self.rig.offer(&c.message, a.sequence);
                    return self.end_period(ctx, true);
                }
                Some(_) => {
                    self.summary.commands += 1;
                    self.summary.late += 1;
                }
                None if Instant::now() >= a.give_up => {
                    return Err(NodeError::CommandTimeout {
                        k: self.k,
                        sequence: a.sequence,
                        timeout_s: timeout.as_secs_f64(),
                    });
                }
                // Back to the runtime (control topic, heartbeat); the wait goes on.
                None => return Ok(Flow::Continue),
            }
        }
    }

    fn realtime(
        &mut self,
        ctx: &mut Ctx<'_>,
        period: Duration,
        window: Duration,
        spin: Duration,
    ) -> Result<Flow, NodeError> {
        let mut tick = self.t0 + period.mul_f64(self.k as f64);
        sleep_until(tick, spin);
        let woke = Instant::now();
        let lag = woke.saturating_duration_since(tick);
        if lag > period {
            self.summary.overruns += 1;
            self.t0 += lag;
            tick = woke;
        }
        self.jitter.record(lag.as_nanos() as u64);
        let sent = Instant::now();
        let sequence = self.publish(ctx)?;
        let answer_by = tick + window;
        let mut answered = false;
        while !answered {
            let deadline = self.rig.due().map_or(answer_by, |d| d.min(answer_by));
            let Some(c) = self.command.recv_deadline(deadline)? else {
                break;
            };
            self.summary.commands += 1;
            let accepted = self.rig.offer(&c.message, sequence);
            answered = accepted && c.message.answers == sequence;
            if answered {
                self.rtt.record_since(sent);
            } else {
                self.summary.late += 1;
            }
        }
        self.end_period(ctx, answered)
    }

    fn make_safe(&mut self) {
        if !self.safe {
            self.rig.safe_state();
            self.safe = true;
        }
    }
}

impl<R: RigSide> Node for RigLoop<R> {
    type Report = R::Report;

    fn start(&mut self, ctx: &mut Ctx<'_>, by_control: bool) -> Result<Flow, NodeError> {
        if self.config.wait_for_subscriber {
            let deadline = Instant::now() + self.config.start_timeout;
            if !self.sensor.wait_for_subscribers(deadline)? {
                return Err(NodeError::StartTimeout {
                    timeout_s: self.config.start_timeout.as_secs_f64(),
                    detail: format!("nobody subscribed to {}", self.sensor.topic().as_str()),
                });
            }
            std::thread::sleep(self.config.settle);
        }
        self.rig.begin(by_control);
        if let Some(s) = self.rig.state() {
            ctx.set_state(s);
        }
        self.begun = Instant::now();
        self.t0 = self.begun + Duration::from_millis(1);
        Ok(if self.done() {
            Flow::Finish
        } else {
            Flow::Continue
        })
    }

    fn step(&mut self, ctx: &mut Ctx<'_>) -> Result<Flow, NodeError> {
        match self.config.pacing {
            Pacing::Lockstep { command_timeout } => self.lockstep(ctx, command_timeout),
            Pacing::Realtime {
                period,
                answer_window,
                spin,
            } => self.realtime(ctx, period, answer_window, spin),
        }
    }

    fn on_control(
        &mut self,
        command: ControlCommand,
        ctx: &mut Ctx<'_>,
    ) -> Result<Flow, NodeError> {
        match command {
            ControlCommand::Stop => return Ok(Flow::Finish),
            // A simulated plant has no e-stop latch of its own: an e-stop ends its run.
            ControlCommand::EStop if self.rig.state().is_none() => return Ok(Flow::Finish),
            other => self.rig.on_control(other),
        }
        if let Some(s) = self.rig.state() {
            ctx.set_state(s);
        }
        Ok(Flow::Continue)
    }

    fn status(&self, status: &mut NodeStatus) {
        let summary = LoopSummary {
            steps: self.k,
            ..self.summary.clone()
        };
        status.published = self.sensor.published();
        status.e2e = *self.command.counters();
        status.late = summary.late;
        status.deadline_misses = summary.unanswered + summary.overruns;
        self.rig.status(&summary, status);
    }

    fn finish(&mut self, ctx: &mut Ctx<'_>, exit: Exit) -> Result<Self::Report, NodeError> {
        self.make_safe();
        let complete = exit == Exit::Finished && !self.summary.ended_by_rig && self.done();
        if complete && let Some((s, ns)) = self.rig.last_sample(self.k) {
            self.publish_sample(ctx, &s, ns)?;
        }
        self.summary.interrupted = exit != Exit::Finished;
        if let Some(c) = &mut self.control {
            let stop = Control {
                command: ControlCommand::Stop,
                target: None,
            };
            c.publish(&stop, 0)?;
        }
        let summary = self.summary();
        Ok(self.rig.report(&summary))
    }
}

impl<R: RigSide> Drop for RigLoop<R> {
    /// A panic unwinding through the loop (or any other way out) leaves the rig safe.
    fn drop(&mut self) {
        self.make_safe();
    }
}
