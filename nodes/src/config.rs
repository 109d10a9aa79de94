//! Node configuration files (`deploy/nodes/*.toml`).
//!
//! ```toml
//! name = "plant"                 # node name: status topic sbw/<rig>/status/<name>
//! rig = "sim0"                   # topics sbw/<rig>/...
//! node_id = 1                    # source id in every header this node publishes
//! scenario = "../scenarios/paper-env1.toml"   # relative to this file
//! # controller = "ait2fls"       # default: the scenario's controller.default
//! heartbeat_ms = 200
//! [bus]                          # sbw_bus::BusConfig
//! transport = "iceoryx2"
//! [plant]
//! mode = "lockstep"              # "lockstep" | "realtime"
//! start = "control"              # "control" (wait for Control::Start) | "ready" (wait_for)
//! wait_for = ["controller", "recorder"]
//! ```

use std::path::{Path, PathBuf};

use std::time::Duration;

use anyhow::{Context, Result};
use sbw_bus::BusConfig;
use sbw_config::{FieldError, at_least, at_most, in_range, positive, seconds};
use serde::{Deserialize, Serialize};

pub use sbw_runtime::StartPolicy;
use sbw_runtime::{NodeHeader, RealtimeConfig, Sources, Start};
use sbw_sim::{ControllerKind, Scenario};

/// How the rig side advances.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "snake_case")]
pub enum PlantMode {
    /// Waits for the ActuatorCommand answering sample k before advancing to k+1: deterministic,
    /// as fast as the bus allows, equal to `sbw sim` bit for bit.
    #[default]
    Lockstep,
    /// Paced by the monotonic clock every Ts; the command in force is the latest valid one
    /// (zero-order hold); commands that miss their period are counted.
    Realtime,
}

/// The `[plant]` section.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantNodeConfig {
    /// Lockstep or realtime.
    pub mode: PlantMode,
    /// What starts the loop.
    pub start: StartPolicy,
    /// Node names whose Ready the plant waits for before it starts (with either policy).
    pub wait_for: Vec<String>,
    /// Give up when not started within this time (s).
    pub start_timeout_s: f64,
    /// Lockstep: give up (exit status 3) when the command answering a sample does not come
    /// within this time (s). Continuing without it would break determinism.
    pub command_timeout_s: f64,
    /// Realtime command-timeout policy: the command in force is held while it is at most this
    /// old (s); then the plant applies zero torque (counted in `NodeStatus.timeouts`).
    pub command_hold_s: f64,
    /// Realtime: a Run command answering a sample more than this many periods older than the
    /// latest published one is refused (counted `late`); SafeStop and Disable always apply.
    /// After a network partition a transport may deliver a backlog of commands computed from
    /// samples hundreds of periods old: applying them would steer on a stale state. Default 5,
    /// as the bridge's `bench.safety.max_command_lag`.
    pub max_command_lag: u32,
    /// Pause between "everybody is ready" and the first sample (ms): Zenoh propagates
    /// subscriber declarations asynchronously, so a Ready status can overtake them.
    pub settle_ms: u64,
    /// Where to write the run's metrics (JSON, read by `sbw run`); none: not written.
    pub result: Option<PathBuf>,
    /// Realtime: stop after this many steps instead of the scenario's (benchmarks).
    pub max_steps: Option<u64>,
    /// Realtime: wake this long before each period and spin the rest (µs), for low jitter.
    pub spin_us: u64,
    /// Publish Control::Stop to the rig when the run is over (a plant started by hand ends the
    /// whole graph this way).
    pub stop_rig_at_end: bool,
}

impl Default for PlantNodeConfig {
    fn default() -> Self {
        Self {
            mode: PlantMode::Lockstep,
            start: StartPolicy::Control,
            wait_for: Vec::new(),
            start_timeout_s: 60.0,
            command_timeout_s: 10.0,
            command_hold_s: 0.02,
            max_command_lag: 5,
            settle_ms: 100,
            result: None,
            max_steps: None,
            spin_us: 50,
            stop_rig_at_end: true,
        }
    }
}

/// The longest wait a node config may ask for (s): a day.
pub const MAX_WAIT_S: f64 = 86_400.0;
/// The longest pause a node config may ask for (ms): a minute.
pub const MAX_PAUSE_MS: u64 = 60_000;

impl PlantNodeConfig {
    /// Every time bounded (no `Duration` arithmetic can overflow), every count in range.
    pub fn validate(&self) -> Result<(), FieldError> {
        seconds("plant.start_timeout_s", self.start_timeout_s, MAX_WAIT_S)?;
        seconds(
            "plant.command_timeout_s",
            self.command_timeout_s,
            MAX_WAIT_S,
        )?;
        in_range("plant.command_hold_s", self.command_hold_s, 0.0..=60.0)?;
        // A command answers the sample before the one being published: at least 1.
        in_range("plant.max_command_lag", self.max_command_lag, 1..=1 << 20)?;
        at_most("plant.settle_ms", self.settle_ms, MAX_PAUSE_MS)?;
        at_most("plant.spin_us", self.spin_us, 100_000)?;
        if let Some(m) = self.max_steps {
            at_least("plant.max_steps", m, 1)?;
        }
        Ok(())
    }
}

/// Where the controller takes δ_d from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ReferenceSource {
    /// Its own reference generator (the scenario's `[reference]`), sampled at t_k = k·Ts.
    #[default]
    Internal,
    /// The latest ReferenceSample on `sbw/<rig>/reference` (zero-order hold; the internal
    /// generator until the first one arrives).
    Topic,
}

/// The `[controller]` section.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerNodeConfig {
    /// Reference source.
    pub reference: ReferenceSource,
    /// Realtime rigs: after this many missed sample periods the controller publishes a SafeStop
    /// command (zero torque) and reports SafeState; after one it reports Degraded (0: never
    /// react; the launcher sets 0 for lockstep runs: a paused lockstep plant is not a fault).
    pub safe_after_missed: u32,
    /// Frozen-sensor plausibility monitor: after this many consecutive samples whose angle is
    /// bit-for-bit the same, the sensor is taken as stuck (a frozen value behind a valid CRC,
    /// which no end-to-end check can see): SafeStop commands, no control step, state Degraded,
    /// until the reading moves again. A moving or noisy sensor never repeats its reading exactly
    /// for long; a wheel at rest with a noiseless, quantised sensor can, so keep N well above
    /// the samples a standstill lasts in your scenario. 0 (default): off.
    pub frozen_after: u32,
    /// Publish ControllerTelemetry (false: none at all).
    pub telemetry: bool,
    /// Publish telemetry for one step in this many: the steps k that are multiples of it (the
    /// law's internal state is the largest frame of the loop: sent every step, it was more than
    /// half of the loop's bytes on the bus). 1: every step.
    pub telemetry_every: u32,
    /// Output check: a torque beyond this magnitude (N·m) is a law that blew up, not a command
    /// (the rig saturates at its own limit; set this well above it): SafeStop and Fault, as for
    /// a non-finite torque. None (default): only non-finite torques fail the check.
    pub max_torque: Option<f64>,
}

impl Default for ControllerNodeConfig {
    fn default() -> Self {
        Self {
            reference: ReferenceSource::Internal,
            safe_after_missed: 3,
            frozen_after: 0,
            telemetry: true,
            telemetry_every: 10,
            max_torque: None,
        }
    }
}

impl ControllerNodeConfig {
    /// Counts in range, the output limit positive.
    pub fn validate(&self) -> Result<(), FieldError> {
        at_most(
            "controller.safe_after_missed",
            self.safe_after_missed,
            1_000_000,
        )?;
        in_range(
            "controller.telemetry_every",
            self.telemetry_every,
            1..=100_000,
        )?;
        if let Some(m) = self.max_torque {
            positive("controller.max_torque", m)?;
        }
        Ok(())
    }
}

/// The `[recorder]` section.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RecorderNodeConfig {
    /// The MCAP file to write.
    pub output: PathBuf,
    /// Also write one CSV per topic next to it (`<stem>-<signal>.csv`).
    pub csv: bool,
    /// Status topics to record (node names).
    pub nodes: Vec<String>,
    /// After Control::Stop, keep draining until no frame came for this long (ms): frames of
    /// other topics may still be in flight behind the stop.
    pub linger_ms: u64,
    /// zstd-compress the MCAP chunks.
    pub compress: bool,
    /// Samples per recorded message on the loop's topics (sensor, command, reference,
    /// telemetry): more than 1 writes column batches (a fifth of the size of one message per
    /// sample; `sbw report` and the Python reader read them, Foxglove shows each batch as one
    /// message); 1 writes every sample as its own message, which Foxglove plots directly.
    pub batch: u32,
    /// Record one telemetry message in this many (those whose sequence is a multiple of it),
    /// on top of the controller's own `telemetry_every`; 1 (default) records every one that
    /// comes. Thinned messages are counted (`thinned`), never lost.
    pub telemetry_every: u32,
    /// Frames the reader thread may queue ahead of the writer (MCAP, CSV). Beyond it the
    /// reader waits (and with `bus.iceoryx2.lossless` topics so do the publishers).
    pub buffer: usize,
    /// Where to write what the recording holds and lost per topic (JSON, read by `sbw run`);
    /// none: not written.
    pub report: Option<PathBuf>,
    /// Serve the recorded channels live to Foxglove (`[recorder.live]`); none: no server.
    pub live: Option<LiveConfig>,
}

/// The `[recorder.live]` section: a Foxglove WebSocket server (protocol `foxglove.sdk.v1`,
/// formerly `foxglove.websocket.v1`) with the recording's channels, each thinned to `rate_hz`.
/// It runs in the recorder, off the control path: a slow viewer loses messages, never the loop
/// or the recording.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LiveConfig {
    /// Address to listen on, `IP:PORT` (127.0.0.1: this machine only; 0.0.0.0: every
    /// interface, e.g. a bench PC watched from a laptop; port 0 picks a free one).
    pub addr: std::net::SocketAddr,
    /// Most messages per second sent per channel (a 10 kHz loop would flood a browser): the
    /// first message of each 1/rate_hz interval of reception time goes out.
    pub rate_hz: f64,
}

impl Default for LiveConfig {
    fn default() -> Self {
        Self {
            addr: std::net::SocketAddr::from(([127, 0, 0, 1], 8765)),
            rate_hz: 30.0,
        }
    }
}

impl LiveConfig {
    /// The rate bounded.
    pub fn validate(&self) -> Result<(), FieldError> {
        in_range("recorder.live.rate_hz", self.rate_hz, 0.1..=10_000.0)?;
        Ok(())
    }

    /// Nanoseconds between two messages of one channel.
    pub fn period_ns(&self) -> u64 {
        (1e9 / self.rate_hz) as u64
    }
}

impl Default for RecorderNodeConfig {
    fn default() -> Self {
        Self {
            output: PathBuf::from("out/recording.mcap"),
            csv: false,
            nodes: vec!["plant".into(), "controller".into(), "recorder".into()],
            linger_ms: 300,
            compress: true,
            batch: 1000,
            telemetry_every: 1,
            buffer: 65_536,
            report: None,
            live: None,
        }
    }
}

impl RecorderNodeConfig {
    /// The queue and the linger bounded.
    pub fn validate(&self) -> Result<(), FieldError> {
        in_range("recorder.buffer", self.buffer, 1..=1 << 24)?;
        in_range("recorder.batch", self.batch, 1..=100_000)?;
        in_range(
            "recorder.telemetry_every",
            self.telemetry_every,
            1..=100_000,
        )?;
        at_most("recorder.linger_ms", self.linger_ms, MAX_PAUSE_MS)?;
        if let Some(l) = &self.live {
            l.validate()?;
        }
        Ok(())
    }
}

fn default_heartbeat_ms() -> u64 {
    200
}

/// One node's configuration file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NodeConfig {
    /// Node name (its status topic is `sbw/<rig>/status/<name>`).
    pub name: String,
    /// Rig name (topics `sbw/<rig>/...`).
    pub rig: String,
    /// Source id stamped in every header.
    pub node_id: u32,
    /// Scenario file (relative to the config file).
    pub scenario: PathBuf,
    /// Controller kind (default: the scenario's `controller.default`).
    #[serde(default)]
    pub controller_kind: Option<ControllerKind>,
    /// Period of the NodeStatus heartbeat (ms).
    #[serde(default = "default_heartbeat_ms")]
    pub heartbeat_ms: u64,
    /// The bus.
    #[serde(default)]
    pub bus: BusConfig,
    /// Who may publish on this node's control-path topics (source pinning).
    #[serde(default)]
    pub sources: Sources,
    /// Real-time scheduling of the node's loop (SCHED_FIFO, locked memory, CPU affinity).
    #[serde(default, skip_serializing_if = "RealtimeConfig::is_unset")]
    pub realtime: RealtimeConfig,
    /// Plant node settings.
    #[serde(default)]
    pub plant: PlantNodeConfig,
    /// Controller node settings.
    #[serde(default)]
    pub controller: ControllerNodeConfig,
    /// Recorder node settings.
    #[serde(default)]
    pub recorder: RecorderNodeConfig,
}

impl NodeConfig {
    /// Reads, resolves relative paths against the file's directory, validates.
    pub fn load(path: &Path) -> Result<Self> {
        let text =
            std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        let mut cfg: Self =
            toml::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
        let base = path.parent().unwrap_or(Path::new("."));
        cfg.resolve_paths(base);
        cfg.validate()
            .with_context(|| format!("in {}", path.display()))?;
        Ok(cfg)
    }

    /// Makes relative paths relative to `base`.
    pub fn resolve_paths(&mut self, base: &Path) {
        let fix = |p: &mut PathBuf| {
            if p.is_relative() {
                *p = base.join(&*p);
            }
        };
        fix(&mut self.scenario);
        fix(&mut self.recorder.output);
        if let Some(r) = &mut self.plant.result {
            fix(r);
        }
        if let Some(r) = &mut self.recorder.report {
            fix(r);
        }
        sbw_bus::fault::resolve_paths(&mut self.bus, base); // `[bus] faults` plan and report
        // A Zenoh JSON5 file (TLS, ACL) next to the node config must not depend on the cwd.
        if let Some(z) = &mut self.bus.zenoh.config_file {
            fix(z);
        }
    }

    /// Rejects values that cannot work, naming the field and the value.
    pub fn validate(&self) -> Result<()> {
        self.header().validate()?;
        for n in self.plant.wait_for.iter().chain(&self.recorder.nodes) {
            sbw_schemas::validate_name("node", n)
                .map_err(|e| anyhow::anyhow!("node name {n:?}: {e}"))?;
        }
        self.plant.validate()?;
        self.controller.validate()?;
        self.recorder.validate()?;
        Ok(())
    }

    /// How the plant node starts.
    pub fn start(&self) -> Start {
        Start {
            policy: self.plant.start,
            wait_for: self.plant.wait_for.clone(),
            timeout: Duration::from_secs_f64(self.plant.start_timeout_s),
        }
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

    /// The scenario it names.
    pub fn load_scenario(&self) -> Result<Scenario> {
        Scenario::load(&self.scenario).map_err(anyhow::Error::new)
    }

    /// The controller kind for `scenario`.
    pub fn kind(&self, scenario: &Scenario) -> ControllerKind {
        scenario.controller_kind(self.controller_kind)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MIN: &str = "name = \"plant\"\nrig = \"r1\"\nnode_id = 1\nscenario = \"s.toml\"\n";

    #[test]
    fn minimal_file_parses_with_defaults() {
        let c: NodeConfig = toml::from_str(MIN).unwrap();
        c.validate().unwrap();
        assert_eq!(c.plant.mode, PlantMode::Lockstep);
        assert_eq!(c.heartbeat_ms, 200);
        assert!(!c.recorder.csv);
    }

    #[test]
    fn relative_paths_follow_the_file() {
        let mut c: NodeConfig = toml::from_str(MIN).unwrap();
        c.resolve_paths(Path::new("/etc/sbw"));
        assert_eq!(c.scenario, PathBuf::from("/etc/sbw/s.toml"));
        assert_eq!(
            c.recorder.output,
            PathBuf::from("/etc/sbw/out/recording.mcap")
        );
        c.bus.zenoh.config_file = Some(PathBuf::from("zenoh/controller.json5"));
        c.resolve_paths(Path::new("/etc/sbw"));
        assert_eq!(
            c.bus.zenoh.config_file,
            Some(PathBuf::from("/etc/sbw/zenoh/controller.json5"))
        );
        // Absolute paths stay as they are.
        c.resolve_paths(Path::new("/elsewhere"));
        assert_eq!(
            c.bus.zenoh.config_file,
            Some(PathBuf::from("/etc/sbw/zenoh/controller.json5"))
        );
    }

    #[test]
    fn bad_values_are_named() {
        let c: NodeConfig =
            toml::from_str(&format!("{MIN}[plant]\ncommand_timeout_s = nan\n")).unwrap();
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("plant.command_timeout_s = NaN"), "{e}");
        let c: NodeConfig =
            toml::from_str(&format!("{MIN}[plant]\nmax_command_lag = 0\n")).unwrap();
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("plant.max_command_lag = 0"), "{e}");
        let c: NodeConfig = toml::from_str(&MIN.replace("r1", "a/b")).unwrap();
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("rig = \"a/b\""), "{e}");
        assert!(toml::from_str::<NodeConfig>(&format!("{MIN}colour = 1\n")).is_err());
        assert!(toml::from_str::<NodeConfig>(&format!("{MIN}[plant]\nmode = \"fast\"\n")).is_err());
    }

    /// A valid-looking but huge time would panic in `Duration`/`Instant` arithmetic later: every
    /// time and count is bounded, and what the node builds from a valid file never panics.
    #[test]
    fn huge_times_and_counts_are_refused_and_valid_files_build() {
        for (section, line, field) in [
            ("plant", "start_timeout_s = 1e20", "plant.start_timeout_s"),
            (
                "plant",
                "command_timeout_s = 1e300",
                "plant.command_timeout_s",
            ),
            ("plant", "command_hold_s = 1e20", "plant.command_hold_s"),
            (
                "plant",
                "settle_ms = 18446744073709551615",
                "plant.settle_ms",
            ),
            ("plant", "spin_us = 18446744073709551615", "plant.spin_us"),
            (
                "plant",
                "max_command_lag = 4294967295",
                "plant.max_command_lag",
            ),
            (
                "controller",
                "safe_after_missed = 4294967295",
                "controller.safe_after_missed",
            ),
            (
                "recorder",
                "linger_ms = 18446744073709551615",
                "recorder.linger_ms",
            ),
        ] {
            let c: NodeConfig = toml::from_str(&format!("{MIN}[{section}]\n{line}\n")).unwrap();
            let e = c.validate().unwrap_err().to_string();
            assert!(e.contains(field), "{line}: {e}");
        }
        let c: NodeConfig =
            toml::from_str(&format!("{MIN}heartbeat_ms = 18446744073709551615\n")).unwrap();
        assert!(
            c.validate()
                .unwrap_err()
                .to_string()
                .contains("heartbeat_ms")
        );
        // The largest accepted values build their durations.
        let c: NodeConfig = toml::from_str(&format!(
            "{MIN}[plant]\nstart_timeout_s = 86400\ncommand_timeout_s = 86400\ncommand_hold_s = 60\n"
        ))
        .unwrap();
        c.validate().unwrap();
        let _ = c.start();
        let _ = crate::plant::loop_config(&c.plant, 1.0, u64::MAX);
    }

    #[test]
    fn shipped_node_files_load() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/nodes");
        let mut n = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let p = entry.unwrap().path();
            if p.extension().is_some_and(|e| e == "toml") {
                let c = NodeConfig::load(&p).unwrap_or_else(|e| panic!("{}: {e:#}", p.display()));
                c.load_scenario().unwrap();
                n += 1;
            }
        }
        assert!(n >= 3);
    }
}
