//! `sbw node bridge`: the rig side on a servo bench, a [`RigSide`] run by the runtime's realtime
//! [`RigLoop`] (as the simulated plant is).
//!
//! Every period P (the envelope's `period_s`): read and condition the angle, publish
//! `SensorSample` k; offer every OK command that arrives to the envelope until 0.8 P after the
//! tick (the one answering k ends the wait; the wait also ends when the watchdog's next stage
//! falls due, so zero torque is written within the watchdog time of the last command's arrival
//! plus one drive write); step the envelope and write the drive. Control messages (Enable,
//! Disable, E-stop; `Start` with `enable_on_start` also enables) go to the envelope. On every
//! exit path (the end, Stop, a signal, an error, a panic) the drive is zeroed and disabled.
//!
//! `NodeStatus.interventions` carries the envelope's counters, `NodeStatus.timeouts` the periods
//! in which the command watchdog held the output, and the envelope state maps to the node state
//! (Running → Running, watchdog zero stage → Degraded, disabled before the first Enable →
//! Ready, watchdog-disabled, e-stop and drive fault → SafeState). The status header's
//! `sim_time_ns` is k·P, so a launcher can show progress.
//!
//!
//! **Who computes the metrics.** On a real bench only the bridge sees the angle, and only as
//! measured. So `sbw node bridge`, given a scenario (`scenario = ...` in its config; `sbw run`
//! sets it), scores every period k with the scenario's reference at t_k = k·P (published before
//! each sample on `sbw/<rig>/reference`, so a recording holds it) and its
//! `[metrics]`/`[step_analysis]` on the **measured** angle: the raw potentiometer reading as it
//! came over Modbus, before the bridge's own (optional) Kalman filter, so the metrics do not
//! depend on the bridge's filter setting. A failed read holds the last good reading. The
//! measured error includes the sensor noise (σ = 0.002 rad in the shipped emulator: it adds
//! about 4σ to the MAE and σ² to the variance, against the simulation's true-angle metrics).
//! The emulator knows the true angle; it reports its final state (`sbw emulator --json`) but no
//! metrics. The result file is the plant node's [`PlantResult`] (so `sbw run` prints the same
//! table and `--json` object as `sbw sim`) plus a `"bridge"` object: the bridge's report
//! (Modbus transaction times, interventions, deadline misses, command round trip).

pub mod config;
pub mod scoring;

use std::path::Path;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use sbw_bridge::EnvelopeState;
use sbw_bridge::hw::{AngleSensor, Drive, SharedDevice};
use sbw_bridge::modbus::{ModbusDevice, ModbusStats};
use sbw_bridge::regmap::RegisterMap;
use sbw_bridge::rig::{AngleSample, Rig};
use sbw_runtime::{
    Flow, LoopSummary, NodeError, Pacing, RigLoop, RigLoopConfig, RigSide, Runtime, Start,
    StartPolicy, StopFlag,
};
use sbw_schemas::{
    ActuatorCommand, ControlCommand, NodeRole, NodeState, NodeStatus, ReferenceSample, SensorSample,
};

pub use config::{BridgeNodeConfig, BridgeReport};
pub use scoring::{BridgeResult, PeriodRecord, Scoring};

use crate::result::PlantResult;

/// The node state of an envelope state.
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

/// Reads the drive's (and a separate sensor's) Modbus statistics off a rig.
type ModbusStatsOf<D, S> = fn(&Rig<D, S>) -> (ModbusStats, Option<ModbusStats>);

/// The bench as the rig side: the rig (drive, sensor, envelope, filter) and the run's scoring.
#[derive(Debug)]
struct BridgeRig<D: Drive, S: AngleSensor> {
    rig: Rig<D, S>,
    /// The origin of the envelope's clock.
    origin: Instant,
    period_s: f64,
    enable_on_start: bool,
    scoring: Option<Scoring>,
    last: Option<AngleSample>,
    /// t_k of the period being run (s).
    t: f64,
    watchdog_periods: u64,
    modbus: ModbusStatsOf<D, S>,
}

/// What a bridge run returns: its report and, with a scenario, the scored result.
#[derive(Debug, Clone)]
pub struct BridgeRun {
    /// The bridge's own report.
    pub report: BridgeReport,
    /// The metrics of the measured angle, in the plant node's shape.
    pub scored: Option<PlantResult>,
}

impl<D: Drive, S: AngleSensor> BridgeRig<D, S> {
    fn clock(&self) -> u64 {
        self.origin.elapsed().as_nanos() as u64
    }
}

impl<D: Drive, S: AngleSensor> RigSide for BridgeRig<D, S> {
    type Report = BridgeRun;

    fn read(&mut self, k: u64) -> (SensorSample, u64) {
        let origin = self.origin;
        let s = self.rig.sample(|| origin.elapsed().as_nanos() as u64);
        self.last = Some(s);
        self.t = k as f64 * self.period_s;
        let sample = SensorSample {
            steering_angle: s.angle,
            motor_angle: None,
            motor_velocity: None,
            status: s.status,
            friction_torque: None,
        };
        (sample, (self.t * 1e9) as u64)
    }

    /// With a scenario, the δ_d(t_k) the period is scored against.
    fn reference(&self) -> Option<ReferenceSample> {
        self.scoring.as_ref().map(|s| s.reference_at(self.t))
    }

    /// Every command reaches the envelope, whose verdict is counted in its interventions.
    fn offer(&mut self, command: &ActuatorCommand, latest: u32) -> bool {
        let now = self.clock();
        let _ = self.rig.envelope_mut().on_command(command, latest, now);
        true
    }

    fn apply(&mut self, k: u64, answered: bool) -> Result<Flow, NodeError> {
        let out = self.rig.apply(self.clock());
        if matches!(
            out.state,
            EnvelopeState::WatchdogZero | EnvelopeState::WatchdogDisabled
        ) {
            self.watchdog_periods += 1;
        }
        if let (Some(s), Some(sample)) = (self.scoring.as_mut(), self.last) {
            s.record(&PeriodRecord {
                k,
                t: k as f64 * self.period_s,
                sample,
                output: out,
                answered,
            });
        }
        Ok(Flow::Continue)
    }

    fn due(&self) -> Option<Instant> {
        let ns = self.rig.envelope().watchdog_due_ns()?;
        Some(self.origin + Duration::from_nanos(ns))
    }

    /// `enable_on_start` arms the drive right before sample 0: armed at the Start itself, a
    /// wait for the controller's subscription longer than the watchdog would disable it first.
    fn begin(&mut self, by_control: bool) {
        if by_control && self.enable_on_start {
            self.rig.on_control(ControlCommand::Enable, self.clock());
        }
    }

    fn on_control(&mut self, command: ControlCommand) {
        let now = self.clock();
        match command {
            ControlCommand::Start if self.enable_on_start => {
                self.rig.on_control(ControlCommand::Enable, now);
            }
            ControlCommand::Start | ControlCommand::Stop => {}
            other => self.rig.on_control(other, now),
        }
    }

    fn state(&self) -> Option<NodeState> {
        Some(node_state(self.rig.envelope().state()))
    }

    fn status(&self, summary: &LoopSummary, status: &mut NodeStatus) {
        status.late = summary.unanswered;
        status.deadline_misses = summary.overruns;
        status.timeouts = self.watchdog_periods;
        status.interventions = *self.rig.envelope().counters();
    }

    fn safe_state(&mut self) {
        self.rig.shutdown();
    }

    fn report(&mut self, s: &LoopSummary) -> BridgeRun {
        let (drive_modbus, sensor_modbus) = (self.modbus)(&self.rig);
        let report = BridgeReport {
            steps: s.steps,
            deadline_misses: s.overruns,
            late_commands: s.unanswered,
            watchdog_periods: self.watchdog_periods,
            wall_s: s.wall_s,
            command_rtt: s.rtt,
            jitter: s.jitter,
            commands: s.commands,
            interventions: *self.rig.envelope().counters(),
            hw: *self.rig.hw_counters(),
            drive_modbus,
            sensor_modbus,
            e2e: sbw_schemas::E2eCounters::default(),
            final_state: format!("{:?}", self.rig.envelope().state()),
        };
        let scored = self
            .scoring
            .as_ref()
            .map(|sc| sc.finish(&report, s.interrupted));
        BridgeRun { report, scored }
    }
}

/// The realtime loop of a bridge config (validated: no `Duration` arithmetic here can overflow).
pub fn loop_config(config: &BridgeNodeConfig) -> RigLoopConfig {
    let period = Duration::from_secs_f64(config.bench.safety.period_s);
    RigLoopConfig {
        pacing: Pacing::Realtime {
            period,
            answer_window: period.mul_f64(0.8),
            spin: Duration::ZERO,
        },
        steps: config.max_steps,
        wait_for_subscriber: config.start != StartPolicy::Immediately,
        start_timeout: Duration::from_secs_f64(config.start_timeout_s),
        settle: Duration::ZERO,
        stop_rig_at_end: false,
    }
}

/// Runs the bridge of `config` (its register map `map`) until Stop, `stop`, or `max_steps`,
/// scoring it with `scoring` when given.
pub fn run_bridge(
    config: &BridgeNodeConfig,
    map: RegisterMap,
    stop: &StopFlag,
    scoring: Option<Scoring>,
) -> Result<BridgeRun, NodeError> {
    config.validate().map_err(NodeError::node)?;
    let drive = ModbusDevice::new(config.drive.clone(), map).map_err(NodeError::node)?;
    match &config.sensor {
        None => {
            let (d, s) = SharedDevice::pair(drive);
            let rig = Rig::new(config.bench, d, s).map_err(NodeError::node)?;
            type Shared = SharedDevice<ModbusDevice>;
            let modbus = |r: &Rig<Shared, Shared>| (r.drive().with(ModbusDevice::stats), None);
            run_rig(config, rig, modbus, stop, scoring)
        }
        Some(sc) => {
            let sensor = ModbusDevice::new(sc.clone(), map).map_err(NodeError::node)?;
            let rig = Rig::new(config.bench, drive, sensor).map_err(NodeError::node)?;
            let modbus =
                |r: &Rig<ModbusDevice, ModbusDevice>| (r.drive().stats(), Some(r.sensor().stats()));
            run_rig(config, rig, modbus, stop, scoring)
        }
    }
}

fn run_rig<D: Drive, S: AngleSensor>(
    config: &BridgeNodeConfig,
    rig: Rig<D, S>,
    modbus: ModbusStatsOf<D, S>,
    stop: &StopFlag,
    scoring: Option<Scoring>,
) -> Result<BridgeRun, NodeError> {
    let mut header = config.header();
    // A bench runs on the clock: its control path never waits for a slow subscriber.
    header.bus.realtime = true;
    let mut runtime = Runtime::open(&header, NodeRole::Bridge, stop.clone())?;
    let side = BridgeRig {
        rig,
        origin: Instant::now(),
        period_s: config.bench.safety.period_s,
        enable_on_start: config.enable_on_start,
        scoring,
        last: None,
        t: 0.0,
        watchdog_periods: 0,
        modbus,
    };
    let mut node = RigLoop::open(side, loop_config(config), runtime.bus(), runtime.header())?;
    let start = Start {
        policy: config.start,
        wait_for: Vec::new(),
        timeout: Duration::from_secs_f64(config.start_timeout_s),
    };
    let (mut run, _) = runtime.run(&mut node, &start)?;
    run.report.e2e = *node_e2e(&node);
    Ok(run)
}

fn node_e2e<R: RigSide>(node: &RigLoop<R>) -> &sbw_schemas::E2eCounters {
    node.command_counters()
}

/// [`run_bridge`] without scoring: the bridge's report.
pub fn run(
    config: &BridgeNodeConfig,
    map: RegisterMap,
    stop: &StopFlag,
) -> Result<BridgeReport, NodeError> {
    Ok(run_bridge(config, map, stop, None)?.report)
}

/// `sbw node bridge --config FILE`.
pub fn bridge_node(path: &Path) -> Result<ExitCode> {
    let stop = StopFlag::install()?;
    let (mut cfg, map) =
        BridgeNodeConfig::load(path).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    let result_path = cfg.result.take();
    let scoring = match &cfg.scenario {
        None => None,
        Some(p) => {
            Some(Scoring::for_config(&cfg, p).with_context(|| format!("{}", path.display()))?)
        }
    };
    if let Some(s) = &scoring {
        cfg.max_steps = Some(cfg.max_steps.map_or(s.steps(), |m| m.min(s.steps())));
    }
    tracing::info!(rig = %cfg.rig, name = %cfg.name, drive = ?cfg.drive.endpoint, "bridge starting");
    let run = run_bridge(&cfg, map, &stop, scoring)
        .with_context(|| format!("bridge node ({})", path.display()))?;
    eprintln!("sbw node bridge: {}", summary_line(&run.report));
    if let Some(out) = &result_path {
        match run.scored {
            Some(plant) => crate::result::write_result(
                out,
                &BridgeResult {
                    plant,
                    bridge: run.report.clone(),
                },
            )?,
            None => crate::result::write_result(out, &run.report)?,
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// One line about a bridge run: Modbus times, deadline misses, interventions.
pub fn summary_line(r: &BridgeReport) -> String {
    let m = &r.drive_modbus;
    format!(
        "{} periods, {} deadline misses, {} late commands; Modbus read_angle p50 {:.0} µs p99 {:.0} µs, write_torque p50 {:.0} µs p99 {:.0} µs; command round trip p50 {:.0} µs p99 {:.0} µs; interventions {} (watchdog zero {}, disable {}); final state {}",
        r.steps,
        r.deadline_misses,
        r.late_commands,
        m.read_angle.p50_us,
        m.read_angle.p99_us,
        m.write_torque.p50_us,
        m.write_torque.p99_us,
        r.command_rtt.p50_us,
        r.command_rtt.p99_us,
        r.interventions.total(),
        r.interventions.watchdog_zero,
        r.interventions.watchdog_disable,
        r.final_state
    )
}
