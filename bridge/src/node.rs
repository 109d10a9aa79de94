//! `sbw node bridge --config FILE`: the bridge process between the bus and the bench.
//!
//! Every period P (the envelope's `period_s`), paced by the monotonic clock:
//! 1. drain `sbw/<rig>/control` (Enable, Disable, E-stop, Stop; `Start` starts the loop and,
//!    with `enable_on_start`, also enables — a launcher convenience, off by default);
//! 2. read and condition the angle, publish `SensorSample` k on `sbw/<rig>/sensor`;
//! 3. wait for the `ActuatorCommand` answering k on `sbw/<rig>/command` until 0.8 P after the
//!    tick (every OK command that arrives is offered to the envelope; the one answering k ends
//!    the wait; none: counted late, the last one stays in force under the watchdog; the wait
//!    also ends when the watchdog's next stage falls due, so zero torque is written within the
//!    watchdog time of the last command's arrival plus one drive write, not one period later);
//! 4. step the envelope and write the drive;
//! 5. publish `NodeStatus` every `heartbeat_ms` on `sbw/<rig>/status/<name>`.
//!
//! On Stop, the stop flag (SIGINT/SIGTERM in `sbw`) or `max_steps`, the drive is zeroed and
//! disabled, `Stopped` is published and a [`BridgeReport`] is returned (and written as JSON to
//! `result` when set).
//!
//! `NodeStatus.interventions` carries the envelope's counters (the wire type itself),
//! `NodeStatus.timeouts` the periods in which the command watchdog held the output (zero-torque
//! or disabled stage), and the envelope state maps to the node state (Running → Running,
//! watchdog zero stage → Degraded, disabled before the first Enable → Ready, watchdog-disabled,
//! e-stop and drive fault → SafeState). The status header's `sim_time_ns` is k·P, so a launcher
//! can show progress.
//!
//! [`run_with`] calls an observer once per period with the sample and the envelope's output:
//! `sbw node bridge` scores the measured angle against a scenario's reference through it.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use sbw_bus::{Bus, BusConfig};
use sbw_schemas::{
    ActuatorCommand, Control, ControlCommand, NodeRole, NodeState, NodeStatus, SensorSample,
    Signal, Topic,
};
use serde::{Deserialize, Serialize};

use crate::envelope::{EnvelopeOutput, EnvelopeState, InterventionCounters};
use crate::error::ConfigError;
use crate::hw::SharedDevice;
use crate::modbus::{ModbusConfig, ModbusDevice, ModbusStats};
use crate::regmap::RegisterMap;
use crate::rig::{AngleSample, HwCounters, Rig, RigConfig};
use crate::stats::{LatencyStats, LatencySummary};

/// When the loop starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BridgeStart {
    /// On `Control::Start` (the launcher sends it once every node announced Ready).
    #[default]
    OnControl,
    /// At once.
    Immediately,
}

/// The bridge node's configuration file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BridgeNodeConfig {
    /// Node name (status topic `sbw/<rig>/status/<name>`). Default "bridge".
    #[serde(default = "default_name")]
    pub name: String,
    /// Rig name. Default "bench".
    #[serde(default = "default_rig")]
    pub rig: String,
    /// Source id in every header. Default 10.
    #[serde(default = "default_node_id")]
    pub node_id: u32,
    /// Heartbeat period [ms]. Default 100.
    #[serde(default = "default_heartbeat")]
    pub heartbeat_ms: u64,
    /// When to start.
    #[serde(default)]
    pub start: BridgeStart,
    /// Treat `Control::Start` as Start + Enable. Default false: an explicit Enable is needed.
    #[serde(default)]
    pub enable_on_start: bool,
    /// Give up when not started within this long [s]. Default 60.
    #[serde(default = "default_start_timeout")]
    pub start_timeout_s: f64,
    /// Stop after this many periods (tests, benchmarks). Default: run until Stop.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_steps: Option<u64>,
    /// The register map file (relative to this file).
    pub register_map: PathBuf,
    /// The drive's Modbus device.
    pub drive: ModbusConfig,
    /// The sensor's Modbus device; none: the drive's device also serves the angle.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensor: Option<ModbusConfig>,
    /// Envelope, filter, polling (`[bench.safety]`, `[bench.kalman]`, ...).
    #[serde(default)]
    pub bench: RigConfig,
    /// The bus.
    #[serde(default)]
    pub bus: BusConfig,
    /// Where to write the report (JSON; relative to this file).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub result: Option<PathBuf>,
    /// A scenario to score the run against (relative to this file). The bridge crate only
    /// resolves the path; `sbw node bridge` computes the scenario's metrics on the measured
    /// angle with its reference at t_k = k·P.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scenario: Option<PathBuf>,
    /// Name of the controller on the other side of the bus, for reports (`sbw run` sets it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub controller: Option<String>,
}

fn default_name() -> String {
    "bridge".into()
}
fn default_rig() -> String {
    "bench".into()
}
fn default_node_id() -> u32 {
    10
}
fn default_heartbeat() -> u64 {
    100
}
fn default_start_timeout() -> f64 {
    60.0
}

impl BridgeNodeConfig {
    /// Reads, resolves relative paths against the file's directory, validates.
    pub fn load(path: &Path) -> Result<(Self, RegisterMap), ConfigError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| ConfigError::invalid("config", path.display(), e.to_string()))?;
        let mut cfg: Self = toml::from_str(&text)
            .map_err(|e| ConfigError::Toml(format!("{}: {e}", path.display())))?;
        let dir = path.parent().unwrap_or(Path::new("."));
        cfg.register_map = dir.join(&cfg.register_map);
        if let Some(r) = &cfg.result {
            cfg.result = Some(dir.join(r));
        }
        if let Some(r) = &cfg.scenario {
            cfg.scenario = Some(dir.join(r));
        }
        let map_text = std::fs::read_to_string(&cfg.register_map).map_err(|e| {
            ConfigError::invalid("register_map", cfg.register_map.display(), e.to_string())
        })?;
        let map = RegisterMap::from_toml(&map_text)
            .map_err(|e| ConfigError::Toml(format!("{}: {e}", cfg.register_map.display())))?;
        cfg.validate()?;
        let (lo, hi) = map.drive.torque_setpoint.range();
        let max = cfg.bench.safety.max_torque;
        if -max < lo || max > hi {
            return Err(ConfigError::invalid(
                "bench.safety.max_torque",
                max,
                format!("the map's drive.torque_setpoint holds only [{lo}, {hi}]"),
            ));
        }
        Ok((cfg, map))
    }

    /// Checks every part (`load` also checks that the map's torque field holds ±max_torque).
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.bench.validate("bench")?;
        self.drive.validate("drive")?;
        if let Some(s) = &self.sensor {
            s.validate("sensor")?;
        }
        ConfigError::positive("start_timeout_s", self.start_timeout_s)?;
        if self.heartbeat_ms == 0 {
            return Err(ConfigError::invalid(
                "heartbeat_ms",
                0,
                "must be at least 1",
            ));
        }
        Topic::new(&self.rig, Signal::Sensor)
            .map_err(|e| ConfigError::invalid("rig", &self.rig, e.to_string()))?;
        Topic::status(&self.rig, &self.name)
            .map_err(|e| ConfigError::invalid("name", &self.name, e.to_string()))?;
        self.bus
            .validate()
            .map_err(|e| ConfigError::invalid("bus", "…", e.to_string()))?;
        Ok(())
    }
}

/// What the bridge did.
#[derive(Debug, Clone, Default, Serialize)]
pub struct BridgeReport {
    /// Periods run.
    pub steps: u64,
    /// Periods that started more than one period late.
    pub deadline_misses: u64,
    /// Periods without the command answering their sample in time.
    pub late_commands: u64,
    /// Periods in which the watchdog held the output (zero-torque or disabled stage).
    pub watchdog_periods: u64,
    /// Wall time of the loop [s].
    pub wall_s: f64,
    /// Sample published → the command answering it received [µs].
    pub command_rtt: LatencySummary,
    /// Wake-up lateness of the periods (actual − ideal start) [µs].
    pub jitter: LatencySummary,
    /// Commands received (OK by the end-to-end checks).
    pub commands: u64,
    /// Envelope interventions.
    pub interventions: InterventionCounters,
    /// Hardware errors.
    pub hw: HwCounters,
    /// Drive device transaction statistics.
    pub drive_modbus: ModbusStats,
    /// Sensor device statistics, when separate.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sensor_modbus: Option<ModbusStats>,
    /// End-to-end counts over every received topic.
    pub e2e: sbw_schemas::E2eCounters,
    /// State at the end.
    pub final_state: String,
}

/// Failure of the node.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// Configuration.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// Bus.
    #[error("bus: {0}")]
    Bus(#[from] sbw_bus::BusError),
    /// Not started in time.
    #[error("not started within {0} s (no Control::Start)")]
    StartTimeout(f64),
    /// Report file.
    #[error("writing {path}: {message}")]
    Report {
        /// File.
        path: String,
        /// Error.
        message: String,
    },
}

fn node_state(s: EnvelopeState) -> NodeState {
    match s {
        EnvelopeState::Running | EnvelopeState::SafeStop => NodeState::Running,
        EnvelopeState::WatchdogZero => NodeState::Degraded,
        EnvelopeState::Disabled => NodeState::Ready,
        EnvelopeState::WatchdogDisabled | EnvelopeState::EStop | EnvelopeState::DriveFault => {
            NodeState::SafeState
        }
    }
}

/// One period as the observer of [`run_with`] sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PeriodRecord {
    /// Period index k (sample k, sequence counter of its SensorSample before wrapping).
    pub k: u64,
    /// t_k = k·P [s].
    pub t: f64,
    /// The angle read in this period (raw and conditioned).
    pub sample: AngleSample,
    /// What the envelope sent to the drive.
    pub output: EnvelopeOutput,
    /// Whether the command answering sample k arrived in time.
    pub answered: bool,
}

/// Runs the node until Stop, `stop`, or `max_steps`.
pub fn run(
    config: &BridgeNodeConfig,
    map: RegisterMap,
    stop: &AtomicBool,
) -> Result<BridgeReport, NodeError> {
    run_with(config, map, stop, &mut |_| {})
}

/// [`run`], calling `observe` after every period (keep it short: it runs inside the period).
pub fn run_with(
    config: &BridgeNodeConfig,
    map: RegisterMap,
    stop: &AtomicBool,
    observe: &mut dyn FnMut(&PeriodRecord),
) -> Result<BridgeReport, NodeError> {
    config.validate()?;
    let drive = ModbusDevice::new(config.drive.clone(), map)?;
    let report = match &config.sensor {
        None => {
            let (d, s) = SharedDevice::pair(drive);
            let mut r = Rig::new(config.bench, d, s)?;
            let mut rep = run_loop(config, &mut r, stop, observe)?;
            rep.drive_modbus = r.drive().with(|d| d.stats());
            rep
        }
        Some(sc) => {
            let mut r = Rig::new(config.bench, drive, ModbusDevice::new(sc.clone(), map)?)?;
            let mut rep = run_loop(config, &mut r, stop, observe)?;
            rep.drive_modbus = r.drive().stats();
            rep.sensor_modbus = Some(r.sensor().stats());
            rep
        }
    };
    if let Some(path) = &config.result {
        let json = serde_json_string(&report);
        std::fs::write(path, json).map_err(|e| NodeError::Report {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
    }
    Ok(report)
}

fn serde_json_string(r: &BridgeReport) -> String {
    serde_json::to_string_pretty(r)
        .unwrap_or_else(|e| format!("{{\"error\": {:?}}}", e.to_string()))
}

fn run_loop<D: crate::hw::Drive, S: crate::hw::AngleSensor>(
    config: &BridgeNodeConfig,
    rig: &mut Rig<D, S>,
    stop: &AtomicBool,
    observe: &mut dyn FnMut(&PeriodRecord),
) -> Result<BridgeReport, NodeError> {
    let bus = Bus::new(&config.bus, config.node_id)?;
    let topic = |s| {
        Topic::new(&config.rig, s)
            .map_err(|e| ConfigError::invalid("rig", &config.rig, e.to_string()))
    };
    let mut sensor_pub = bus.publisher::<SensorSample>(&topic(Signal::Sensor)?)?;
    let mut command_sub = bus.subscriber::<ActuatorCommand>(&topic(Signal::Command)?)?;
    let mut control_sub = bus.subscriber::<Control>(&topic(Signal::Control)?)?;
    let status_topic = Topic::status(&config.rig, &config.name)
        .map_err(|e| ConfigError::invalid("name", &config.name, e.to_string()))?;
    let mut status_pub = bus.publisher::<NodeStatus>(&status_topic)?;
    let t_start = Instant::now();
    let clock = || t_start.elapsed().as_nanos() as u64;
    let mut status = NodeStatus {
        role: NodeRole::Bridge,
        state: NodeState::Ready,
        ..NodeStatus::default()
    };
    let mut report = BridgeReport::default();
    let heartbeat = Duration::from_millis(config.heartbeat_ms);
    let mut next_beat = Instant::now();
    let mut beat = |status: &mut NodeStatus,
                    e2e: sbw_schemas::E2eCounters,
                    published: u64,
                    sim_ns: u64,
                    force: bool| {
        if force || Instant::now() >= next_beat {
            status.heartbeat = status.heartbeat.wrapping_add(1);
            status.uptime_ms = t_start.elapsed().as_millis() as u64;
            status.e2e = e2e;
            status.published = published;
            let _ = status_pub.publish(status, sim_ns);
            next_beat = Instant::now() + heartbeat;
        }
    };
    let mine = |c: &Control| c.target.is_none_or(|t| t == config.node_id);
    // Wait for Start.
    let mut stopped = false;
    let mut enable_at_start = false;
    if config.start == BridgeStart::OnControl {
        let give_up = Instant::now() + Duration::from_secs_f64(config.start_timeout_s);
        'wait: loop {
            if stop.load(Ordering::Relaxed) {
                stopped = true;
                break;
            }
            if Instant::now() > give_up {
                return Err(NodeError::StartTimeout(config.start_timeout_s));
            }
            let mut e2e = *command_sub.counters();
            e2e.add(control_sub.counters());
            beat(&mut status, e2e, sensor_pub.published(), 0, false);
            if let Some(c) =
                control_sub.recv_deadline(Instant::now() + Duration::from_millis(20))?
            {
                if !mine(&c.message) {
                    continue;
                }
                match c.message.command {
                    ControlCommand::Start => {
                        // `enable_on_start` arms the drive right before sample 0 (below): armed
                        // here, a wait for the controller's subscription longer than the
                        // watchdog would disable it before the loop began.
                        enable_at_start = config.enable_on_start;
                        break 'wait;
                    }
                    ControlCommand::Stop => {
                        stopped = true;
                        break 'wait;
                    }
                    other => rig.on_control(other, clock()),
                }
            }
        }
    }
    // The controller must be subscribed before sample 0 (the launcher's Start comes after every
    // node announced Ready, but a hand-started bridge may be first).
    if !stopped && config.start == BridgeStart::OnControl {
        let until = Instant::now() + Duration::from_secs_f64(config.start_timeout_s);
        if !sensor_pub.wait_for_subscribers(until)? {
            return Err(NodeError::StartTimeout(config.start_timeout_s));
        }
    }
    if enable_at_start && !stopped {
        rig.on_control(ControlCommand::Enable, clock());
    }
    let period = Duration::from_secs_f64(config.bench.safety.period_s);
    let cap = config
        .max_steps
        .map_or(1 << 20, |m| m.min(1 << 22) as usize);
    let mut rtt = LatencyStats::new(cap);
    let mut jitter = LatencyStats::new(cap);
    let t0 = Instant::now();
    let mut k: u64 = 0;
    while !stopped && !stop.load(Ordering::Relaxed) && config.max_steps.is_none_or(|m| k < m) {
        let tick = t0 + period.mul_f64(k as f64);
        jitter.record(Instant::now().saturating_duration_since(tick).as_nanos() as u64);
        // 1. control.
        while let Some(c) = control_sub.try_recv()? {
            if !mine(&c.message) {
                continue;
            }
            match c.message.command {
                ControlCommand::Stop => stopped = true,
                ControlCommand::Start => {
                    if config.enable_on_start {
                        rig.on_control(ControlCommand::Enable, clock());
                    }
                }
                other => rig.on_control(other, clock()),
            }
        }
        if stopped {
            break;
        }
        // 2. sample.
        let s = rig.sample(clock);
        let sample = SensorSample {
            steering_angle: s.angle,
            motor_angle: None,
            motor_velocity: None,
            status: s.status,
            friction_torque: None,
        };
        let sim_ns = (k as f64 * config.bench.safety.period_s * 1e9) as u64;
        let seq = sensor_pub.publish(&sample, sim_ns)?;
        let sent = Instant::now();
        // 3. the answer.
        let answer_by = tick + period.mul_f64(0.8);
        let mut answered = false;
        while !answered {
            // Wait no longer than the watchdog's next stage: it then acts on time, not at the
            // end of the wait (up to one period later).
            let deadline = rig.envelope().watchdog_due_ns().map_or(answer_by, |ns| {
                answer_by.min(t_start + Duration::from_nanos(ns))
            });
            match command_sub.recv_deadline(deadline)? {
                None => break,
                Some(c) => {
                    report.commands += 1;
                    let _ = rig.envelope_mut().on_command(&c.message, seq, clock());
                    answered = c.message.answers == seq;
                    if answered {
                        rtt.record(sent.elapsed().as_nanos() as u64);
                    }
                }
            }
        }
        if !answered {
            report.late_commands += 1;
        }
        // 4. apply.
        let out = rig.apply(clock());
        if matches!(
            out.state,
            EnvelopeState::WatchdogZero | EnvelopeState::WatchdogDisabled
        ) {
            report.watchdog_periods += 1;
        }
        observe(&PeriodRecord {
            k,
            t: k as f64 * config.bench.safety.period_s,
            sample: s,
            output: out,
            answered,
        });
        // A state change is published at once (time to safe state is observable on the bus).
        let changed = status.state != node_state(out.state);
        status.state = node_state(out.state);
        status.late = report.late_commands;
        status.deadline_misses = report.deadline_misses;
        status.timeouts = report.watchdog_periods;
        status.interventions = *rig.envelope().counters();
        let mut e2e = *command_sub.counters();
        e2e.add(control_sub.counters());
        beat(&mut status, e2e, sensor_pub.published(), sim_ns, changed);
        k += 1;
        // 5. pace.
        let next = t0 + period.mul_f64(k as f64);
        let now = Instant::now();
        if next > now {
            std::thread::sleep(next - now);
        } else if now - next > period {
            report.deadline_misses += 1;
        }
    }
    rig.shutdown();
    report.wall_s = t0.elapsed().as_secs_f64();
    status.state = NodeState::Stopped;
    status.interventions = *rig.envelope().counters();
    status.timeouts = report.watchdog_periods;
    let mut e2e = *command_sub.counters();
    e2e.add(control_sub.counters());
    let sim_ns = (k as f64 * config.bench.safety.period_s * 1e9) as u64;
    beat(&mut status, e2e, sensor_pub.published(), sim_ns, true);
    report.steps = k;
    report.command_rtt = rtt.summary();
    report.jitter = jitter.summary();
    report.interventions = *rig.envelope().counters();
    report.hw = *rig.hw_counters();
    report.e2e = e2e;
    report.final_state = format!("{:?}", rig.envelope().state());
    Ok(report)
}
