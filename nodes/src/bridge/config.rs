//! The bridge node's config file and the report of a run.

use std::path::{Path, PathBuf};

use sbw_bridge::InterventionCounters;
use sbw_bridge::error::ConfigError;
use sbw_bridge::modbus::{ModbusConfig, ModbusStats};
use sbw_bridge::regmap::RegisterMap;
use sbw_bridge::rig::{HwCounters, RigConfig};
use sbw_bus::BusConfig;
use sbw_runtime::{NodeError, NodeHeader, RealtimeConfig, Sources, StartPolicy};
use sbw_stats::Timing;
use serde::{Deserialize, Serialize};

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
    /// When to start: `control` (alias `on_control`, the default: on `Control::Start`) or
    /// `immediately` (a bench bridge started by systemd, the drive disabled until Enable).
    #[serde(default)]
    pub start: StartPolicy,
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
    /// Who may publish on this node's control-path topics (source pinning).
    #[serde(default)]
    pub sources: Sources,
    /// Real-time scheduling of the bridge's loop (SCHED_FIFO, locked memory, CPU affinity).
    #[serde(default, skip_serializing_if = "RealtimeConfig::is_unset")]
    pub realtime: RealtimeConfig,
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
        sbw_config::seconds(
            "start_timeout_s",
            self.start_timeout_s,
            crate::config::MAX_WAIT_S,
        )?;
        if let Some(m) = self.max_steps {
            sbw_config::at_least("max_steps", m, 1)?;
        }
        self.header().validate().map_err(|e| match e {
            NodeError::Config {
                field,
                value,
                reason,
            } => ConfigError::invalid(&field, value, reason),
            other => ConfigError::invalid("node", "…", other.to_string()),
        })
    }

    /// The header the runtime reads (name, rig, node id, heartbeat, bus).
    pub fn header(&self) -> NodeHeader {
        NodeHeader {
            name: self.name.clone(),
            rig: self.rig.clone(),
            node_id: self.node_id,
            heartbeat_ms: self.heartbeat_ms,
            bus: self.bus.clone(),
            sources: self.sources.clone(),
            realtime: self.realtime.clone(),
        }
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
    pub command_rtt: Timing,
    /// Wake-up lateness of the periods (actual − ideal start) [µs].
    pub jitter: Timing,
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
