//! Hardware in the loop: `sbw node bridge`, the launcher's `bridge` and `emulator` roles, and
//! the comparison of an emulated-bench run with the paper's Tables 5 and 6.
//!
//! **Who computes the metrics.** On a real bench only the bridge sees the angle, and only as
//! measured. So `sbw node bridge`, given a scenario (`scenario = ...` in its config; `sbw run`
//! sets it), scores every period k with the scenario's reference at t_k = k·P and its
//! `[metrics]`/`[step_analysis]` on the **measured** angle: the raw potentiometer reading as it
//! came over Modbus, before the bridge's own (optional) Kalman filter, so the metrics do not
//! depend on the bridge's filter setting. A failed read holds the last good reading. The
//! measured error includes the sensor noise (σ = 0.002 rad in the shipped emulator: it adds
//! about 4σ to the MAE and σ² to the variance, against the simulation's true-angle metrics).
//! The emulator knows the true angle; it reports its final state (`sbw emulator --json`) but no
//! metrics. The result file is the plant node's [`PlantResult`] (so `sbw run` prints the same
//! table and `--json` object as `sbw sim`) plus a `"bridge"` object: the bridge's report
//! (Modbus transaction times, interventions, deadline misses, command round trip).

use std::fmt::Write as _;
use std::net::{SocketAddr, TcpStream};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use sbw_bridge::node::{BridgeNodeConfig, BridgeReport, BridgeStart, PeriodRecord};
use sbw_controller::reference::ReferenceGenerator;
use sbw_controller::{ControlOutput, Reference};
use serde::Serialize;

use crate::node::PlantMode;
use crate::node::plant::{PlantResult, RealtimeStats, Timing};
use crate::paper;
use crate::scenario::{ControllerKind, Scenario};
use crate::sim::{Recorder, RunResult, Truth};

/// What `sbw node bridge` writes to its `result` file when it scored a scenario.
#[derive(Debug, Serialize)]
pub struct BridgeResult {
    /// The same fields as the plant node's result (metrics on the measured angle).
    #[serde(flatten)]
    pub plant: PlantResult,
    /// The bridge's own report.
    pub bridge: BridgeReport,
}

/// Scores bridge periods against a scenario.
#[derive(Debug)]
pub struct Scoring {
    scenario: Scenario,
    kind: ControllerKind,
    reference: ReferenceGenerator,
    rec: Recorder,
    /// Last good raw reading.
    last: Option<f64>,
}

impl Scoring {
    /// For `scenario`, checking that the bridge period is its Ts.
    pub fn new(scenario: Scenario, kind: ControllerKind, period_s: f64) -> Result<Self> {
        if (period_s - scenario.ts).abs() > 1e-12 * scenario.ts.max(1.0) {
            bail!(
                "bench.safety.period_s = {period_s}: must equal the scenario's ts = {} (sample k is at t_k = k·Ts on both sides)",
                scenario.ts
            );
        }
        let reference = ReferenceGenerator::new(&scenario.reference)
            .map_err(|e| anyhow::anyhow!("scenario: field `reference`: {e}"))?;
        let rec = Recorder::new(&scenario, 0, false)
            .map_err(|e| anyhow::anyhow!("scenario: field `{}`: {}", e.field, e.message))?;
        Ok(Self {
            scenario,
            kind,
            reference,
            rec,
            last: None,
        })
    }

    /// Control steps of the scenario.
    pub fn steps(&self) -> u64 {
        self.scenario.steps()
    }

    /// One period: the measured angle against δ_d(t_k). A failed read holds the last good
    /// reading (none yet: the period is not scored): a bench has no other measurement.
    pub fn record(&mut self, p: &PeriodRecord) {
        if let Some(raw) = p.sample.raw {
            self.last = Some(raw);
        }
        let Some(angle) = self.last else {
            return;
        };
        let truth = Truth {
            angle,
            measured: angle,
            actuator_torque: p.output.torque,
            ..Truth::default()
        };
        let r: Reference = self.reference.sample(p.t);
        let out = ControlOutput {
            tau_sm: p.output.torque,
            ..ControlOutput::default()
        };
        self.rec.record(p.k, p.t, &truth, &r, &out, &[]);
    }

    /// The result in the plant node's shape.
    pub fn finish(&self, report: &BridgeReport, interrupted: bool) -> PlantResult {
        let us = |l: &sbw_bridge::stats::LatencySummary| Timing {
            count: l.count,
            p50_us: l.p50_us,
            p90_us: l.p90_us,
            p99_us: l.p99_us,
            max_us: l.max_us,
        };
        PlantResult {
            scenario: self.scenario.name.clone(),
            controller: self.kind,
            mode: PlantMode::Realtime,
            steps: report.steps,
            metrics: self.rec.report(),
            step_results: self.rec.step_results(),
            diverged: None,
            wall_s: report.wall_s,
            rtt: us(&report.command_rtt),
            realtime: Some(RealtimeStats {
                rate_hz: 1.0 / self.scenario.ts,
                deadline_misses: report.deadline_misses + report.late_commands,
                overruns: report.deadline_misses,
                late: report.late_commands,
                jitter: us(&report.jitter),
            }),
            late: report.late_commands,
            interrupted,
        }
    }
}

/// `sbw node bridge --config FILE`.
pub fn bridge_node(path: &Path) -> Result<ExitCode> {
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, Arc::clone(&stop))
            .context("installing a signal handler")?;
    }
    let (mut cfg, map) =
        BridgeNodeConfig::load(path).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    let result_path = cfg.result.take();
    let mut scoring = match &cfg.scenario {
        None => None,
        Some(p) => {
            let scenario = crate::cli::load_scenario(p)
                .with_context(|| format!("{}: scenario", path.display()))?;
            let kind = match &cfg.controller {
                None => scenario.controller_kind(None),
                Some(name) => serde_json::from_value(serde_json::Value::String(name.clone()))
                    .map_err(|_| {
                        anyhow::anyhow!(
                            "{}: controller = {name:?}: not one of ait2fls, at1fls, nastsm, pid",
                            path.display()
                        )
                    })?,
            };
            Some(
                Scoring::new(scenario, kind, cfg.bench.safety.period_s)
                    .with_context(|| format!("{}", path.display()))?,
            )
        }
    };
    if let Some(s) = &scoring {
        cfg.max_steps = Some(cfg.max_steps.map_or(s.steps(), |m| m.min(s.steps())));
    }
    tracing::info!(rig = %cfg.rig, name = %cfg.name, drive = ?cfg.drive.endpoint, "bridge starting");
    let report = sbw_bridge::node::run_with(&cfg, map, &stop, &mut |p| {
        if let Some(s) = scoring.as_mut() {
            s.record(p);
        }
    })
    .with_context(|| format!("bridge node ({})", path.display()))?;
    let interrupted = stop.load(std::sync::atomic::Ordering::Relaxed)
        || cfg.max_steps.is_some_and(|m| report.steps < m);
    eprintln!("sbw node bridge: {}", summary_line(&report));
    if let Some(out) = &result_path {
        if let Some(dir) = out.parent() {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        }
        let text = match &scoring {
            Some(s) => serde_json::to_string_pretty(&BridgeResult {
                plant: s.finish(&report, interrupted),
                bridge: report.clone(),
            })?,
            None => serde_json::to_string_pretty(&report)?,
        };
        std::fs::write(out, text).with_context(|| format!("writing {}", out.display()))?;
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

/// A stand-in [`crate::node::NodeConfig`] for a bridge node in the launcher's plan: the
/// launcher fills in name, rig, node id and bus as for every node, then
/// [`plan_bridge`] writes the bridge's own config.
pub fn placeholder_node_config() -> crate::node::NodeConfig {
    crate::node::NodeConfig {
        name: "bridge".into(),
        rig: "bench".into(),
        node_id: 0,
        scenario: PathBuf::new(),
        controller_kind: None,
        heartbeat_ms: 100,
        bus: sbw_bus::BusConfig::default(),
        plant: Default::default(),
        controller: Default::default(),
        recorder: Default::default(),
    }
}

/// The launcher's completion of a bridge config: rig, name, bus, scenario, result; paths made
/// absolute. Written to `out`. A bridge runs on the clock: `mode` must be realtime.
#[allow(clippy::too_many_arguments)]
pub fn plan_bridge(
    mode: PlantMode,
    config: &Path,
    name: &str,
    rig: &str,
    node_id: u32,
    scenario: &Path,
    controller: Option<ControllerKind>,
    bus: sbw_bus::BusConfig,
    result: &Path,
    max_steps: Option<u64>,
    out: &Path,
) -> Result<()> {
    if mode != PlantMode::Realtime {
        bail!("mode = {mode:?}: a bridge runs on the clock of its bench; use mode = \"realtime\"");
    }
    let (mut cfg, _map) =
        BridgeNodeConfig::load(config).map_err(|e| anyhow::anyhow!("{}: {e}", config.display()))?;
    cfg.name = name.to_owned();
    cfg.rig = rig.to_owned();
    cfg.node_id = node_id;
    cfg.bus = bus;
    cfg.start = BridgeStart::OnControl;
    cfg.register_map = std::fs::canonicalize(&cfg.register_map)
        .with_context(|| format!("{}: register_map", config.display()))?;
    cfg.scenario = Some(scenario.to_owned());
    cfg.controller = controller.map(|k| k.name().to_owned());
    cfg.result = Some(result.to_owned());
    if max_steps.is_some() {
        cfg.max_steps = max_steps;
    }
    cfg.validate()
        .map_err(|e| anyhow::anyhow!("{}: {e}", config.display()))?;
    let text = toml::to_string(&cfg).context("serialising the bridge config")?;
    std::fs::write(out, text).with_context(|| format!("writing {}", out.display()))
}

/// How the launcher knows an emulator is up.
#[derive(Debug, Clone, PartialEq)]
pub enum EmulatorReady {
    /// Its Modbus TCP port accepts connections.
    Tcp(SocketAddr),
    /// Its serial device (or pseudo-terminal link) exists.
    Path(PathBuf),
}

/// An emulator of a launch: its completed config and how to see it is up.
#[derive(Debug, Clone)]
pub struct PlannedEmulator {
    /// Node name.
    pub name: String,
    /// Completed config file.
    pub path: PathBuf,
    /// Readiness probe.
    pub ready: EmulatorReady,
}

/// The launcher's completion of an emulator config: the run's scenario (its plant is
/// emulated), absolute paths. Written to `out`.
pub fn plan_emulator(
    config: &Path,
    name: &str,
    scenario: &Path,
    out: &Path,
) -> Result<PlannedEmulator> {
    // Load once as given: errors name the user's file.
    crate::emulator::load(config)?;
    let mut file = crate::emulator::read_file(config)?;
    file.scenario = scenario.to_owned();
    file.register_map = std::fs::canonicalize(&file.register_map)
        .with_context(|| format!("{}: register_map", config.display()))?;
    let ready = match (&file.emulator.tcp, &file.emulator.rtu) {
        (Some(a), _) => {
            let addr: SocketAddr = a
                .parse()
                .with_context(|| format!("{}: emulator.tcp = {a:?}", config.display()))?;
            if addr.port() == 0 {
                bail!(
                    "{}: emulator.tcp = {a:?}: a launched emulator needs a fixed port (the bridge's drive.endpoint names it)",
                    config.display()
                );
            }
            EmulatorReady::Tcp(addr)
        }
        (None, Some(rtu)) => match (&rtu.path, &rtu.pty_link) {
            (Some(p), _) => EmulatorReady::Path(PathBuf::from(p)),
            (None, Some(l)) => EmulatorReady::Path(PathBuf::from(l)),
            (None, None) => bail!(
                "{}: emulator.rtu: a launched emulator on a pseudo-terminal needs pty_link (the bridge's drive.endpoint names it)",
                config.display()
            ),
        },
        (None, None) => bail!("{}: emulator: give tcp or rtu", config.display()),
    };
    if let EmulatorReady::Path(p) = &ready
        && file.emulator.rtu.as_ref().is_some_and(|r| r.path.is_none())
    {
        // A stale link from an earlier run would look ready at once.
        let _ = std::fs::remove_file(p);
    }
    let text = toml::to_string(&file).context("serialising the emulator config")?;
    std::fs::write(out, text).with_context(|| format!("writing {}", out.display()))?;
    Ok(PlannedEmulator {
        name: name.to_owned(),
        path: out.to_owned(),
        ready,
    })
}

/// Whether the emulator answers its probe now.
pub fn emulator_is_up(ready: &EmulatorReady) -> bool {
    match ready {
        EmulatorReady::Tcp(a) => TcpStream::connect_timeout(a, Duration::from_millis(200)).is_ok(),
        EmulatorReady::Path(p) => p.exists(),
    }
}

/// Waits until the emulator is up; fails at `deadline` or when `exited()` says it died.
pub fn wait_emulator(
    e: &PlannedEmulator,
    deadline: Instant,
    mut exited: impl FnMut() -> bool,
) -> Result<()> {
    loop {
        if emulator_is_up(&e.ready) {
            tracing::info!(node = %e.name, ready = ?e.ready, "emulator up");
            return Ok(());
        }
        if exited() {
            bail!(
                "emulator {} exited before it was up; its log is above",
                e.name
            );
        }
        if Instant::now() >= deadline {
            bail!(
                "emulator {} not up within start_timeout_s ({:?} not reachable)",
                e.name,
                e.ready
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Lines about the bridge from a run directory's result file (empty when the rig side was
/// not a bridge).
pub fn bridge_lines(result_file: &Path) -> String {
    let Ok(text) = std::fs::read_to_string(result_file) else {
        return String::new();
    };
    let Ok(v) = serde_json::from_str::<serde_json::Value>(&text) else {
        return String::new();
    };
    let Some(b) = v.get("bridge") else {
        return String::new();
    };
    let f = |path: &[&str]| {
        let mut x = b;
        for p in path {
            x = &x[*p];
        }
        x.as_f64().unwrap_or(f64::NAN)
    };
    let mut s = String::new();
    let _ = writeln!(
        s,
        "bridge: metrics on the measured angle (raw potentiometer reading over Modbus); {} periods, {} deadline misses, {} late commands, final state {}",
        f(&["steps"]),
        f(&["deadline_misses"]),
        f(&["late_commands"]),
        b["final_state"].as_str().unwrap_or("?")
    );
    for op in ["read_angle", "write_torque", "read_status", "write_enable"] {
        if f(&["drive_modbus", op, "count"]) > 0.0 {
            let _ = writeln!(
                s,
                "bridge: Modbus {op:<12} p50 {:>7.1} µs  p99 {:>7.1} µs  max {:>8.1} µs  ({} transactions)",
                f(&["drive_modbus", op, "p50_us"]),
                f(&["drive_modbus", op, "p99_us"]),
                f(&["drive_modbus", op, "max_us"]),
                f(&["drive_modbus", op, "count"])
            );
        }
    }
    let _ = writeln!(
        s,
        "bridge: command round trip p50 {:.1} µs p99 {:.1} µs; interventions: {}",
        f(&["command_rtt", "p50_us"]),
        f(&["command_rtt", "p99_us"]),
        b["interventions"]
    );
    s
}

/// Relative difference (ours − paper) / paper.
fn rel(ours: f64, paper: f64) -> f64 {
    (ours - paper) / paper
}

/// Tables 5 / 6 next to a run of `hil-sine` / `hil-step` (None for other scenarios).
pub fn paper_comparison(r: &RunResult, what: &str) -> Option<String> {
    let mut s = String::new();
    let (name, kind) = (r.scenario.as_str(), r.controller);
    let col = match kind {
        ControllerKind::Ait2fls => 0,
        ControllerKind::At1fls => 1,
        _ => return None,
    };
    match name {
        "hil-sine" => {
            let p = if col == 0 {
                paper::TABLE5_AIT2FLSC
            } else {
                paper::TABLE5_AT1FLSC
            };
            let o = &r.metrics.overall;
            let ours = [o.mae, o.rmse, o.variance, o.sd];
            let _ = writeln!(
                s,
                "\nTable 5 ({}), {what}: the paper's rig is not modelled (see bridge/README.md)",
                kind.paper_name()
            );
            let _ = writeln!(
                s,
                "{:<9} {:>10} {:>10} {:>9}",
                "metric", "paper", "ours", "diff"
            );
            for (i, m) in paper::Metric::ALL.iter().enumerate() {
                let _ = writeln!(
                    s,
                    "{:<9} {:>10.3e} {:>10.3e} {:>+8.0}%",
                    m.label(),
                    p[i],
                    ours[i],
                    100.0 * rel(ours[i], p[i])
                );
            }
            // Table 5 is over [0, 180] s; a cut run still has the adaptive transient in it.
            let covered = o.samples as f64 * 1e-3;
            if covered < 0.99 * TABLE5_SPAN_S {
                let _ = writeln!(
                    s,
                    "note: this run scored {covered:.1} s of the {TABLE5_SPAN_S:.0} s Table 5 is over: not comparable (the first seconds hold the adaptive transient)"
                );
            }
        }
        "hil-step" => {
            let _ = writeln!(
                s,
                "\nTable 6 ({}), {what}: the paper's rig is not modelled (see bridge/README.md)",
                kind.paper_name()
            );
            let _ = writeln!(
                s,
                "{:<22} {:>10} {:>10} {:>7}   {:>10} {:>10} {:>7}",
                "switch", "overshoot", "ours", "diff", "settling", "ours", "diff"
            );
            for row in paper::TABLE6 {
                let (po, ps) = if col == 0 { row.ait2fls } else { row.at1fls };
                let ours = r
                    .step_results
                    .iter()
                    .find(|x| (x.switch_s - row.switch_s).abs() < 1e-9);
                let oo = ours.map(|x| x.overshoot);
                let os = ours.and_then(|x| x.settling_time_s);
                let num = |v: Option<f64>| v.map_or("-".to_owned(), |v| format!("{v:.4}"));
                let pct = |v: Option<f64>, p: f64| {
                    v.map_or("-".to_owned(), |v| format!("{:+.0}%", 100.0 * rel(v, p)))
                };
                let _ = writeln!(
                    s,
                    "{:<22} {:>10.4} {:>10} {:>7}   {:>10.2} {:>10} {:>7}",
                    format!("{} s: {} → {}", row.switch_s, row.from, row.to),
                    po,
                    num(oo),
                    pct(oo, po),
                    ps,
                    num(os),
                    pct(os, ps)
                );
            }
        }
        _ => return None,
    }
    let missing = if name == "hil-step" {
        paper::TABLE6
            .iter()
            .filter(|row| {
                !r.step_results
                    .iter()
                    .any(|x| (x.switch_s - row.switch_s).abs() < 1e-9)
            })
            .count()
    } else {
        0
    };
    if missing > 0 {
        let _ = writeln!(
            s,
            "note: {missing} of the {} switches of Table 6 are past the end of this run (\"-\"): run the whole scenario to compare",
            paper::TABLE6.len()
        );
    }
    Some(s)
}

/// The span Table 5's metrics cover (s): hil-sine's whole run.
const TABLE5_SPAN_S: f64 = 180.0;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relative_difference() {
        assert!((rel(1.1, 1.0) - 0.1).abs() < 1e-12);
        assert!(rel(0.5, 1.0) < 0.0);
    }
}
