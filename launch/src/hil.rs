//! The launcher's plan for hardware in the loop: the bridge's config, the emulators (started
//! first, waited for until their Modbus port or pty is up), and the bridge's lines in the run's
//! printout.

use std::fmt::Write as _;
use std::net::{SocketAddr, TcpStream};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use sbw_nodes::bridge::BridgeNodeConfig;
use sbw_nodes::{NodeConfig, PlantMode};
use sbw_runtime::StartPolicy;

/// A stand-in [`NodeConfig`] for a bridge node in the launcher's plan: the
/// launcher fills in name, rig, node id and bus as for every node, then
/// [`plan_bridge`] writes the bridge's own config.
pub fn placeholder_node_config() -> NodeConfig {
    NodeConfig {
        name: "bridge".into(),
        rig: "bench".into(),
        node_id: 0,
        scenario: PathBuf::new(),
        controller_kind: None,
        heartbeat_ms: 100,
        bus: sbw_bus::BusConfig::default(),
        sources: Default::default(),
        realtime: Default::default(),
        plant: Default::default(),
        controller: Default::default(),
        recorder: Default::default(),
    }
}

/// The launcher's completion of a bridge config: the header, scenario, controller, mode,
/// result file and step limit the launcher gave `node`; paths made absolute. Written to `out`.
/// A bridge runs on the clock: the mode must be realtime.
pub fn plan_bridge(node: &NodeConfig, config: &Path, out: &Path) -> Result<()> {
    let mode = node.plant.mode;
    if mode != PlantMode::Realtime {
        bail!("mode = {mode:?}: a bridge runs on the clock of its bench; use mode = \"realtime\"");
    }
    let (mut cfg, _map) =
        BridgeNodeConfig::load(config).map_err(|e| anyhow::anyhow!("{}: {e}", config.display()))?;
    cfg.name = node.name.clone();
    cfg.rig = node.rig.clone();
    cfg.node_id = node.node_id;
    cfg.bus = node.bus.clone();
    cfg.sources = node.sources.clone();
    cfg.start = StartPolicy::Control;
    cfg.register_map = std::fs::canonicalize(&cfg.register_map)
        .with_context(|| format!("{}: register_map", config.display()))?;
    cfg.scenario = Some(node.scenario.clone());
    cfg.controller = node.controller_kind.map(|k| k.name().to_owned());
    cfg.result = node.plant.result.clone();
    if node.plant.max_steps.is_some() {
        cfg.max_steps = node.plant.max_steps;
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
    sbw_nodes::emulator::load(config)?;
    let mut file = sbw_nodes::emulator::read_file(config)?;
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
