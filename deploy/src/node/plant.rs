//! The plant node: the rig side of the simulated loop.
//!
//! Every step k it calls, in `sbw sim`'s order, [`LoopCore::sample`] (published as a
//! SensorSample whose header sequence counter identifies k), waits for the ActuatorCommand,
//! [`Recorder::record`] on the true state, and [`LoopCore::apply`] with the commanded torque
//! held over [t_k, t_k+1). The metrics are computed here, on the true tracking error, as
//! `sbw sim` does; the controller's final state stays in the controller.
//!
//! - **lockstep**: waits (without a time limit other than `command_timeout_s`) for the command
//!   whose `answers` equals the sample's sequence counter; commands answering older samples
//!   are counted as `late` and ignored. Deterministic.
//! - **realtime**: sample k is published at t0 + k·Ts on the monotonic clock; the command that
//!   answers it must arrive before t0 + (k+1)·Ts, else the period counts as a deadline miss and
//!   the latest valid command is held (zero-order hold). A command that arrives after its period
//!   counts as `late` and becomes the command in force, unless it is a Run command answering a
//!   sample more than `plant.max_command_lag` periods back (refused, counted `late`: a backlog
//!   delivered after a partition). The plant itself waking later than one full period counts as
//!   an overrun, and its schedule slips (t0 moves by the lateness): a simulator that was
//!   descheduled must not hand the controller periods it had no chance to answer. Wake-up jitter
//!   (actual − ideal publish time) is measured.
//!
//! After the last step the state at t_N is sampled (and published, so a recording holds every
//! sample the metrics used) and recorded once more, as `sbw sim` does.
//!
//! Modes SafeStop and Disable of a command apply zero torque.
//!
//! **Command-timeout policy (realtime, issue 8).** The command in force is held (ZOH) while it
//! is at most `plant.command_hold_s` old (time since it arrived); after that the plant applies
//! zero torque — a steering motor must not keep pushing on the word of a controller that went
//! silent — and counts each such period in `NodeStatus.timeouts`. The next command that arrives
//! is applied again at once. In lockstep a missing command ends the run (exit status 3) after
//! `plant.command_timeout_s`: going on would break determinism.

use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use sbw_bus::{Bus, Subscriber};
use sbw_controller::ControlOutput;
use sbw_controller::metrics::{MetricsReport, StepResult};
use sbw_schemas::{
    ActuatorCommand, CommandMode, Control, ControlCommand, NodeState, NodeStatus, SensorSample,
    SensorStatus, Signal, Topic,
};
use serde::{Deserialize, Serialize};

use super::{
    EXIT_DIVERGED, EXIT_TIMEOUT, NodeConfig, PlantMode, StartPolicy, StatusReporter, StopFlag,
    sim_ns,
};
use crate::scenario::{ControllerKind, Scenario};
use crate::sim::{Divergence, LoopCore, Measurement, Recorder, RunResult, Truth};

/// Largest number of per-step timings kept (RTT, jitter): 4 M × 4 bytes.
const MAX_TIMINGS: usize = 1 << 22;

/// Percentiles of a timing distribution (µs).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    /// Samples.
    pub count: u64,
    /// Median (µs).
    pub p50_us: f64,
    /// 90th percentile (µs).
    pub p90_us: f64,
    /// 99th percentile (µs).
    pub p99_us: f64,
    /// Largest (µs).
    pub max_us: f64,
}

impl Timing {
    /// From nanosecond samples (sorted in place).
    pub fn of(ns: &mut [u32]) -> Self {
        if ns.is_empty() {
            return Self::default();
        }
        ns.sort_unstable();
        let q = |p: f64| {
            let i = ((ns.len() - 1) as f64 * p).round() as usize;
            f64::from(ns[i]) / 1e3
        };
        Self {
            count: ns.len() as u64,
            p50_us: q(0.5),
            p90_us: q(0.9),
            p99_us: q(0.99),
            max_us: f64::from(ns[ns.len() - 1]) / 1e3,
        }
    }
}

/// Realtime-mode counters.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RealtimeStats {
    /// Control rate 1/Ts (Hz).
    pub rate_hz: f64,
    /// Periods whose command did not arrive before the next sample time, plus overruns.
    pub deadline_misses: u64,
    /// Periods in which the plant itself woke more than one period late.
    pub overruns: u64,
    /// Commands that arrived after their period.
    pub late: u64,
    /// Wake-up jitter: actual − ideal sample time.
    pub jitter: Timing,
}

/// A divergence, as written to the result file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DivergenceRecord {
    /// Step.
    pub k: u64,
    /// Time (s).
    pub t: f64,
    /// Why.
    pub reason: String,
}

impl From<crate::sim::Divergence> for DivergenceRecord {
    fn from(d: crate::sim::Divergence) -> Self {
        DivergenceRecord {
            k: d.k,
            t: d.t,
            reason: d.reason,
        }
    }
}

/// What the plant node writes to `plant.result`: everything `sbw run` needs to print the same
/// table and JSON object as `sbw sim`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlantResult {
    /// Scenario name.
    pub scenario: String,
    /// Controller kind.
    pub controller: ControllerKind,
    /// Lockstep or realtime.
    pub mode: PlantMode,
    /// Steps completed.
    pub steps: u64,
    /// Metrics on the true tracking error.
    pub metrics: MetricsReport,
    /// Step responses.
    pub step_results: Vec<StepResult>,
    /// Set when the run diverged.
    pub diverged: Option<DivergenceRecord>,
    /// Wall time of the loop (s).
    pub wall_s: f64,
    /// Sample published → its command received (lockstep and realtime).
    pub rtt: Timing,
    /// Realtime counters.
    pub realtime: Option<RealtimeStats>,
    /// Commands answering an older sample (ignored in lockstep).
    pub late: u64,
    /// True when stopped early (signal or Control::Stop).
    pub interrupted: bool,
}

impl PlantResult {
    /// As the sim's [`RunResult`] (no trace, no Θ: those stay in the controller).
    pub fn to_run_result(&self) -> RunResult {
        RunResult {
            scenario: self.scenario.clone(),
            controller: self.controller,
            steps: self.steps,
            metrics: self.metrics.clone(),
            step_results: self.step_results.clone(),
            diverged: self.diverged.as_ref().map(|d| Divergence {
                k: d.k,
                t: d.t,
                reason: d.reason.clone(),
            }),
            trace: None,
            theta: Vec::new(),
            wall_s: self.wall_s,
        }
    }

    /// Lockstep steps per second of wall time.
    pub fn steps_per_s(&self) -> f64 {
        if self.wall_s > 0.0 {
            self.steps as f64 / self.wall_s
        } else {
            0.0
        }
    }
}

fn field_err(e: crate::scenario::FieldError) -> anyhow::Error {
    anyhow::anyhow!("scenario: field `{}`: {}", e.field, e.message)
}

/// Ports of the plant node.
#[derive(Debug)]
struct Ports {
    sensor: sbw_bus::Publisher<SensorSample>,
    command: Subscriber<ActuatorCommand>,
    control: Subscriber<Control>,
    control_pub: sbw_bus::Publisher<Control>,
    peers: Vec<(String, Subscriber<NodeStatus>)>,
    status: StatusReporter,
    node_id: u32,
    /// Kept open: dropping the last handle closes a Zenoh session under the ports.
    _bus: Bus,
}

impl Ports {
    fn open(cfg: &NodeConfig) -> Result<Self> {
        let bus = Bus::new(&cfg.bus, cfg.node_id).context("opening the bus")?;
        let t = |s| Topic::new(&cfg.rig, s);
        // Subscribers first: nothing published to us can be lost once we announce Ready.
        let command = bus.subscriber::<ActuatorCommand>(&t(Signal::Command)?)?;
        let control = bus.subscriber::<Control>(&t(Signal::Control)?)?;
        let mut peers = Vec::new();
        for n in &cfg.plant.wait_for {
            peers.push((
                n.clone(),
                bus.subscriber::<NodeStatus>(&Topic::status(&cfg.rig, n)?)?,
            ));
        }
        let sensor = bus.publisher::<SensorSample>(&t(Signal::Sensor)?)?;
        let control_pub = bus.publisher::<Control>(&t(Signal::Control)?)?;
        let status = StatusReporter::new(
            &bus,
            &cfg.rig,
            &cfg.name,
            sbw_schemas::NodeRole::Plant,
            cfg.heartbeat_ms,
        )?;
        Ok(Self {
            sensor,
            command,
            control,
            control_pub,
            peers,
            status,
            node_id: cfg.node_id,
            _bus: bus,
        })
    }

    /// Drains the control topic; true when a Stop / EStop for us arrived; sets `start`.
    fn poll_control(&mut self, start: &mut bool) -> Result<bool> {
        while let Some(c) = self.control.try_recv()? {
            if c.message.target.is_some_and(|t| t != self.node_id) {
                continue;
            }
            match c.message.command {
                ControlCommand::Start => *start = true,
                ControlCommand::Stop | ControlCommand::EStop => return Ok(true),
                ControlCommand::Enable | ControlCommand::Disable => {}
            }
        }
        Ok(false)
    }

    fn update_status(&mut self, late: u64, misses: u64) {
        let mut e2e = *self.command.counters();
        e2e.add(self.control.counters());
        let published = self.sensor.published();
        self.status.update(published, e2e, misses, late);
    }
}

enum Outcome {
    Finished,
    Interrupted,
}

/// Runs the plant node until the scenario ends or it is stopped.
pub fn run(cfg: &NodeConfig, stop: &StopFlag) -> Result<ExitCode> {
    let scenario = cfg.load_scenario()?;
    let kind = cfg.kind(&scenario);
    let mut ports = Ports::open(cfg)?;
    let mut core = LoopCore::new(&scenario, kind).map_err(field_err)?;
    let mut rec = Recorder::new(&scenario, 0, false).map_err(field_err)?;

    ports.status.set_state(NodeState::Ready, 0)?;
    if matches!(wait_for_start(cfg, &mut ports, stop)?, Outcome::Interrupted) {
        ports.status.set_state(NodeState::Stopped, 0)?;
        return Ok(ExitCode::SUCCESS);
    }
    ports.status.set_state(NodeState::Running, 0)?;
    tracing::info!(steps = core.steps(), mode = ?cfg.plant.mode, "plant running");

    let result = match cfg.plant.mode {
        PlantMode::Lockstep => {
            lockstep(cfg, &scenario, kind, &mut ports, &mut core, &mut rec, stop)
        }
        PlantMode::Realtime => {
            realtime(cfg, &scenario, kind, &mut ports, &mut core, &mut rec, stop)
        }
    };
    let code = match &result {
        Ok(r) if r.diverged.is_some() => ExitCode::from(EXIT_DIVERGED),
        Ok(_) => ExitCode::SUCCESS,
        Err(_) => ExitCode::from(EXIT_TIMEOUT),
    };
    if cfg.plant.stop_rig_at_end {
        ports.control_pub.publish(
            &Control {
                command: ControlCommand::Stop,
                target: None,
            },
            0,
        )?;
    }
    ports.status.set_state(
        if result.is_ok() {
            NodeState::Stopped
        } else {
            NodeState::Fault
        },
        0,
    )?;
    let result = match result {
        Ok(r) => r,
        Err(e) => {
            tracing::error!("plant loop failed: {e:#}");
            eprintln!("error: plant: {e:#}");
            return Ok(ExitCode::from(EXIT_TIMEOUT));
        }
    };
    if let Some(path) = &cfg.plant.result {
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        }
        let text = serde_json::to_string_pretty(&result)?;
        std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))?;
    }
    tracing::info!(steps = result.steps, wall_s = result.wall_s, "plant done");
    Ok(code)
}

fn wait_for_start(cfg: &NodeConfig, ports: &mut Ports, stop: &StopFlag) -> Result<Outcome> {
    let deadline = Instant::now() + Duration::from_secs_f64(cfg.plant.start_timeout_s);
    let mut ready = vec![false; ports.peers.len()];
    let mut start = false;
    loop {
        if stop.is_set() || ports.poll_control(&mut start)? {
            return Ok(Outcome::Interrupted);
        }
        for (i, (_, sub)) in ports.peers.iter_mut().enumerate() {
            while let Some(s) = sub.try_recv()? {
                if matches!(s.message.state, NodeState::Ready | NodeState::Running) {
                    ready[i] = true;
                }
            }
        }
        let peers_ready = ready.iter().all(|r| *r);
        if peers_ready && (start || cfg.plant.start == StartPolicy::Ready) {
            break;
        }
        let now = Instant::now();
        if now >= deadline {
            let missing: Vec<&str> = ports
                .peers
                .iter()
                .zip(&ready)
                .filter(|(_, r)| !**r)
                .map(|((n, _), _)| n.as_str())
                .collect();
            bail!(
                "not started within plant.start_timeout_s = {} s (start = {:?}; start received: {start}; not ready: {missing:?})",
                cfg.plant.start_timeout_s,
                cfg.plant.start
            );
        }
        ports.status.tick(now, 0)?;
        std::thread::sleep(Duration::from_millis(1));
    }
    // The sensor topic must have a subscriber (the controller) before sample 0.
    if !ports.sensor.wait_for_subscribers(deadline)? {
        bail!(
            "nobody subscribed to {} within plant.start_timeout_s",
            ports.sensor.topic().as_str()
        );
    }
    std::thread::sleep(Duration::from_millis(cfg.plant.settle_ms));
    Ok(Outcome::Finished)
}

/// The SensorSample of measurement `m`. The simulated plant also sends its true friction
/// torque τ_f (the value `sbw sim` hands to `ControlInput::friction_torque`), so a controller
/// given the friction (NASTSM, `friction = "input"`) sees over the bus what it sees in sim.
#[inline]
fn sample_of(m: &Measurement) -> SensorSample {
    SensorSample {
        steering_angle: m.delta,
        motor_angle: None,
        motor_velocity: None,
        status: SensorStatus::Ok,
        friction_torque: Some(m.friction_torque),
    }
}

#[inline]
fn torque_of(c: &ActuatorCommand) -> f64 {
    match c.mode {
        CommandMode::Run => c.torque,
        CommandMode::SafeStop | CommandMode::Disable => 0.0,
    }
}

fn lockstep(
    cfg: &NodeConfig,
    scenario: &Scenario,
    kind: ControllerKind,
    ports: &mut Ports,
    core: &mut LoopCore,
    rec: &mut Recorder,
    stop: &StopFlag,
) -> Result<PlantResult> {
    let n = core.steps();
    let timeout = Duration::from_secs_f64(cfg.plant.command_timeout_s);
    let slice = Duration::from_millis(100);
    let mut rtt: Vec<u32> = Vec::with_capacity((n as usize).min(MAX_TIMINGS));
    let mut late = 0u64;
    let mut last = ControlOutput::default();
    let mut diverged = None;
    let mut done = n;
    let mut interrupted = false;
    let mut unused = false;
    let start = Instant::now();
    for k in 0..n {
        if k & 0x3FF == 0 {
            if stop.is_set() || ports.poll_control(&mut unused)? {
                interrupted = true;
                done = k;
                break;
            }
            ports.update_status(late, 0);
            ports.status.tick(Instant::now(), sim_ns(core.time_of(k)))?;
        }
        let (m, r) = core.sample(k);
        let sent = Instant::now();
        let seq = ports.sensor.publish(&sample_of(&m), sim_ns(m.t))?;
        let give_up = sent + timeout;
        let cmd = loop {
            let until = (Instant::now() + slice).min(give_up);
            match ports.command.recv_deadline(until)? {
                Some(c) if c.message.answers == seq => break c.message,
                Some(_) => late += 1,
                None => {
                    // A Stop to the rig also reaches the controller, which may quit before it
                    // answers this sample: look at the control topic while waiting too.
                    if stop.is_set() || ports.poll_control(&mut unused)? {
                        interrupted = true;
                        break ActuatorCommand::default();
                    }
                    if Instant::now() >= give_up {
                        bail!(
                            "lockstep: no command answering sample {k} (sequence {seq}) within plant.command_timeout_s = {} s",
                            cfg.plant.command_timeout_s
                        );
                    }
                }
            }
        };
        if interrupted {
            done = k;
            break;
        }
        if rtt.len() < rtt.capacity() {
            rtt.push(sent.elapsed().as_nanos().min(u128::from(u32::MAX)) as u32);
        }
        let out = ControlOutput {
            tau_sm: torque_of(&cmd),
            ..ControlOutput::default()
        };
        rec.record(k, m.t, &Truth::of(&core.plant), &r, &out, &[]);
        last = out;
        if let Err(d) = core.apply(k, out.tau_sm) {
            diverged = Some(d);
            done = k + 1;
            break;
        }
    }
    if diverged.is_none() && !interrupted {
        let (m, r) = core.sample(n);
        ports.sensor.publish(&sample_of(&m), sim_ns(m.t))?;
        rec.record(n, m.t, &Truth::of(&core.plant), &r, &last, &[]);
    }
    let wall_s = start.elapsed().as_secs_f64();
    ports.update_status(late, 0);
    Ok(PlantResult {
        scenario: scenario.name.clone(),
        controller: kind,
        mode: PlantMode::Lockstep,
        steps: done,
        metrics: rec.report(),
        step_results: rec.step_results(),
        diverged: diverged.map(DivergenceRecord::from),
        wall_s,
        rtt: Timing::of(&mut rtt),
        realtime: None,
        late,
        interrupted,
    })
}

/// Sleeps until `spin` before `at`, then spins.
#[inline]
fn sleep_until(at: Instant, spin: Duration) {
    let now = Instant::now();
    if at > now + spin {
        std::thread::sleep(at - now - spin);
    }
    while Instant::now() < at {
        std::hint::spin_loop();
    }
}

fn realtime(
    cfg: &NodeConfig,
    scenario: &Scenario,
    kind: ControllerKind,
    ports: &mut Ports,
    core: &mut LoopCore,
    rec: &mut Recorder,
    stop: &StopFlag,
) -> Result<PlantResult> {
    let n = cfg
        .plant
        .max_steps
        .map_or(core.steps(), |m| m.min(core.steps()));
    let period = Duration::from_secs_f64(core.ts());
    let spin = Duration::from_micros(cfg.plant.spin_us);
    let cap = (n as usize).min(MAX_TIMINGS);
    let mut rtt: Vec<u32> = Vec::with_capacity(cap);
    let mut jitter: Vec<u32> = Vec::with_capacity(cap);
    let (mut late, mut misses, mut overruns, mut timeouts) = (0u64, 0u64, 0u64, 0u64);
    let mut held = 0.0_f64;
    let hold = Duration::from_secs_f64(cfg.plant.command_hold_s);
    let mut command_at: Option<Instant> = None;
    let mut last = ControlOutput::default();
    let mut diverged = None;
    let mut done = n;
    let mut interrupted = false;
    let mut unused = false;
    let mut t0 = Instant::now() + Duration::from_millis(1);
    let start = Instant::now();
    for k in 0..n {
        let mut tick = t0 + period.mul_f64(k as f64);
        sleep_until(tick, spin);
        let woke = Instant::now();
        let lag = woke.saturating_duration_since(tick);
        if lag > period {
            overruns += 1;
            // The simulator itself fell behind (descheduled). Running the missed periods back
            // to back would leave them without commands, an open loop that a real plant, which
            // never stalls, would not see. The schedule slips instead: simulated time is paced
            // by us, so this period starts now and its command gets a whole period.
            t0 += lag;
            tick = woke;
        }
        let next = tick + period;
        if jitter.len() < cap {
            jitter.push(lag.as_nanos().min(u128::from(u32::MAX)) as u32);
        }
        let (m, r) = core.sample(k);
        let seq = ports.sensor.publish(&sample_of(&m), sim_ns(m.t))?;
        let mut answered = false;
        while let Some(c) = ports
            .command
            .recv_deadline(next.checked_sub(spin).unwrap_or(next))?
        {
            // A Run command answering a sample too far back is refused (a backlog after a
            // partition); safe modes always apply.
            if c.message.mode == CommandMode::Run
                && seq.wrapping_sub(c.message.answers) > cfg.plant.max_command_lag
            {
                late += 1;
                continue;
            }
            held = torque_of(&c.message);
            command_at = Some(Instant::now());
            if c.message.answers == seq {
                answered = true;
                if rtt.len() < cap {
                    rtt.push(woke.elapsed().as_nanos().min(u128::from(u32::MAX)) as u32);
                }
                break;
            }
            late += 1;
        }
        if !answered {
            misses += 1;
        }
        if command_at.is_some_and(|at| at.elapsed() > hold) {
            // The command-timeout policy: the held command expired.
            held = 0.0;
            timeouts += 1;
        }
        let out = ControlOutput {
            tau_sm: held,
            ..ControlOutput::default()
        };
        rec.record(k, m.t, &Truth::of(&core.plant), &r, &out, &[]);
        last = out;
        if let Err(d) = core.apply(k, held) {
            diverged = Some(d);
            done = k + 1;
            break;
        }
        if k & 0xFF == 0 {
            if stop.is_set() || ports.poll_control(&mut unused)? {
                interrupted = true;
                done = k + 1;
                break;
            }
            ports.update_status(late, misses + overruns);
            ports.status.set_timeouts(timeouts);
            ports.status.tick(Instant::now(), sim_ns(m.t))?;
        }
    }
    if diverged.is_none() && !interrupted {
        let (m, r) = core.sample(done);
        ports.sensor.publish(&sample_of(&m), sim_ns(m.t))?;
        rec.record(done, m.t, &Truth::of(&core.plant), &r, &last, &[]);
    }
    let wall_s = start.elapsed().as_secs_f64();
    ports.update_status(late, misses + overruns);
    ports.status.set_timeouts(timeouts);
    Ok(PlantResult {
        scenario: scenario.name.clone(),
        controller: kind,
        mode: PlantMode::Realtime,
        steps: done,
        metrics: rec.report(),
        step_results: rec.step_results(),
        diverged: diverged.map(DivergenceRecord::from),
        wall_s,
        rtt: Timing::of(&mut rtt),
        realtime: Some(RealtimeStats {
            rate_hz: 1.0 / core.ts(),
            deadline_misses: misses + overruns,
            overruns,
            late,
            jitter: Timing::of(&mut jitter),
        }),
        late,
        interrupted,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timing_percentiles() {
        let mut v: Vec<u32> = (1..=100).map(|i| i * 1000).collect();
        let t = Timing::of(&mut v);
        assert_eq!(t.count, 100);
        assert_eq!(t.max_us, 100.0);
        assert!((t.p50_us - 50.0).abs() <= 1.0, "{t:?}");
        assert!((t.p99_us - 99.0).abs() <= 1.0, "{t:?}");
        assert_eq!(Timing::of(&mut []), Timing::default());
    }

    #[test]
    fn safe_modes_apply_zero_torque() {
        let c = |mode| ActuatorCommand {
            torque: 5.0,
            mode,
            answers: 0,
        };
        assert_eq!(torque_of(&c(CommandMode::Run)), 5.0);
        assert_eq!(torque_of(&c(CommandMode::SafeStop)), 0.0);
        assert_eq!(torque_of(&c(CommandMode::Disable)), 0.0);
    }
}
