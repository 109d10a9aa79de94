//! Bus configuration (TOML), with defaults and validation.
//!
//! ```toml
//! transport = "iceoryx2"             # "inproc" | "iceoryx2" | "zenoh"
//! wait = "block"                     # "block" | "spin" | { spin_then_block = { spins = 1000 } }
//! queue_depth = 64                   # frames buffered per subscriber (oldest dropped beyond)
//! max_message_len = 512              # bytes; iceoryx2 allocates slices of this size up front
//!
//! [e2e]
//! max_delta_counter = 1000
//! resync_after = 3
//! # max_age_ns = 5_000_000          # STALE bound; same machine only
//!
//! [iceoryx2]
//! max_publishers = 4
//! max_subscribers = 8
//! max_nodes = 16
//! cleanup_dead_nodes = true
//! lossless = ["sensor", "command", "telemetry"]   # no overflow: publishers wait (backpressure)
//! lossless_retry_ms = 1000           # ... at most this long per frame and subscriber
//!
//! [zenoh]
//! mode = "peer"                      # "peer" | "client"
//! connect = ["tcp/192.168.1.20:7447"]
//! listen = ["tcp/0.0.0.0:7447"]
//! multicast_scouting = false
//! congestion_control = "block"       # "block" | "drop"
//! # config_file = "deploy/zenoh/secure.json5"   # TLS, ACL, ...: applied first
//! ```
//!
//! Top-level `faults = "plan.toml"` (and `faults_report = "counts.json"`) wrap the backend in
//! the fault layer (bus/FAULTS.md, "Installing a plan from config").

use std::path::PathBuf;
use std::str::FromStr;
use std::time::Duration;

use sbw_schemas::{E2eConfig, MAX_FRAME_LEN};
use serde::{Deserialize, Serialize};

use crate::error::BusError;

/// Which backend carries the frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum TransportKind {
    /// In-process, deterministic (tests, single-process runs).
    #[default]
    Inproc,
    /// iceoryx2 shared memory (processes on one machine).
    Iceoryx2,
    /// Zenoh over TCP (processes on one or several machines).
    Zenoh,
}

impl TransportKind {
    /// The config / CLI name.
    pub const fn as_str(self) -> &'static str {
        match self {
            TransportKind::Inproc => "inproc",
            TransportKind::Iceoryx2 => "iceoryx2",
            TransportKind::Zenoh => "zenoh",
        }
    }

    /// Every backend.
    pub const ALL: [TransportKind; 3] = [
        TransportKind::Inproc,
        TransportKind::Iceoryx2,
        TransportKind::Zenoh,
    ];
}

impl std::fmt::Display for TransportKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for TransportKind {
    type Err = BusError;
    fn from_str(s: &str) -> Result<Self, BusError> {
        TransportKind::ALL
            .into_iter()
            .find(|k| k.as_str() == s)
            .ok_or_else(|| BusError::config("transport", s, "expected inproc, iceoryx2 or zenoh"))
    }
}

/// How a subscriber waits in `recv_deadline`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum WaitStrategy {
    /// Sleep in the backend until woken (iceoryx2 event, condition variable, channel).
    #[default]
    Block,
    /// Poll in a busy loop: lowest latency, one core at 100 %. With iceoryx2, a subscriber that
    /// only spins opens no event listener, so publishers make no wake-up syscall for it.
    Spin,
    /// Poll `spins` times, then block.
    SpinThenBlock {
        /// Polls before blocking.
        spins: u32,
    },
}

impl WaitStrategy {
    /// Whether the strategy may block (and so needs wake-ups from publishers).
    pub const fn may_block(self) -> bool {
        !matches!(self, WaitStrategy::Spin)
    }

    /// Short name: `block`, `spin`, `spin_then_block(N)`.
    pub fn label(self) -> String {
        match self {
            WaitStrategy::Block => "block".into(),
            WaitStrategy::Spin => "spin".into(),
            WaitStrategy::SpinThenBlock { spins } => format!("spin_then_block({spins})"),
        }
    }
}

impl FromStr for WaitStrategy {
    type Err = BusError;
    /// `block`, `spin`, `spin-then-block` (1000 spins) or `spin-then-block:N`
    /// (underscores accepted for dashes).
    fn from_str(s: &str) -> Result<Self, BusError> {
        let norm = s.replace('_', "-");
        match norm.as_str() {
            "block" => Ok(WaitStrategy::Block),
            "spin" => Ok(WaitStrategy::Spin),
            "spin-then-block" => Ok(WaitStrategy::SpinThenBlock { spins: 1000 }),
            _ => norm
                .strip_prefix("spin-then-block:")
                .and_then(|n| n.parse().ok())
                .map(|spins| WaitStrategy::SpinThenBlock { spins })
                .ok_or_else(|| {
                    BusError::config(
                        "wait",
                        s,
                        "expected block, spin, spin-then-block or spin-then-block:N",
                    )
                }),
        }
    }
}

/// In-process backend settings.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct InprocConfig {
    /// Buses of one process with the same domain name see each other's topics.
    pub domain: String,
}

impl Default for InprocConfig {
    fn default() -> Self {
        InprocConfig {
            domain: "default".into(),
        }
    }
}

/// iceoryx2 backend settings. Every process using a service must use compatible values (the
/// first one creates the service with them; the others open it requiring at most as much).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Iceoryx2Config {
    /// Publishers per topic (service).
    pub max_publishers: usize,
    /// Subscribers per topic (service).
    pub max_subscribers: usize,
    /// Nodes (processes) per topic (service).
    pub max_nodes: usize,
    /// Remove the stale resources of dead iceoryx2 nodes (crashed or killed processes) when the
    /// transport starts.
    pub cleanup_dead_nodes: bool,
    /// iceoryx2 node name (shows in `iox2 node list`); default: none.
    pub node_name: Option<String>,
    /// Topics delivered without loss, by signal name (`sensor`, `command`, `reference`,
    /// `telemetry`, `control`, `status`): their services are created without safe overflow and
    /// a publisher facing a full subscriber buffer retries (backpressure) instead of dropping
    /// the subscriber's oldest frame. A recorder then loses nothing; a slow subscriber slows the
    /// publisher down. Must be the same in every process (iceoryx2 rejects a mismatch with
    /// "incompatible overflow behavior").
    pub lossless: Vec<String>,
    /// Lossless topics: how long a publisher retries into a full subscriber buffer before it
    /// gives that subscriber up for this frame (ms; the subscriber then counts a gap). Bounds
    /// the stall a dead or stuck subscriber can cause.
    pub lossless_retry_ms: u64,
}

impl Default for Iceoryx2Config {
    fn default() -> Self {
        Iceoryx2Config {
            max_publishers: 4,
            max_subscribers: 8,
            max_nodes: 16,
            cleanup_dead_nodes: true,
            node_name: None,
            lossless: Vec::new(),
            lossless_retry_ms: 1000,
        }
    }
}

/// Zenoh session mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ZenohMode {
    /// Peer to peer with explicit endpoints.
    #[default]
    Peer,
    /// Client of a Zenoh router.
    Client,
}

/// What a Zenoh publisher does when the network cannot keep up.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum CongestionControl {
    /// Wait for room (no silent loss; the default so that the recorder loses nothing).
    #[default]
    Block,
    /// Drop the frame (receivers then count a gap).
    Drop,
}

/// Zenoh backend settings.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ZenohConfig {
    /// Peer or client.
    pub mode: ZenohMode,
    /// Endpoints to connect to, e.g. `tcp/192.168.1.20:7447`.
    pub connect: Vec<String>,
    /// Endpoints to listen on, e.g. `tcp/0.0.0.0:7447`.
    pub listen: Vec<String>,
    /// Multicast scouting (off by default: explicit endpoints only).
    pub multicast_scouting: bool,
    /// Congestion control of every publisher.
    pub congestion_control: CongestionControl,
    /// A Zenoh JSON5 configuration file applied before the fields above (TLS, access control,
    /// ...); `connect` / `listen` override its endpoints only when non-empty. A relative path in a
    /// `sbw node` config file is resolved against that file's folder.
    pub config_file: Option<PathBuf>,
    /// Wait strategy of this backend's subscribers, overriding `[bus] wait` when the transport
    /// is Zenoh. Zenoh delivers on its own threads, so a receiver that spins competes with the
    /// thread that fills its queue: on a 2-core machine `sbw faults` measured a 4 kHz loop late
    /// in most periods with spinning receivers. The shipped realtime manifests set `"block"`
    /// here and keep `spin_then_block` for iceoryx2. None: `[bus] wait`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub wait: Option<WaitStrategy>,
}

impl Default for ZenohConfig {
    fn default() -> Self {
        ZenohConfig {
            mode: ZenohMode::Peer,
            connect: Vec::new(),
            listen: Vec::new(),
            multicast_scouting: false,
            congestion_control: CongestionControl::Block,
            config_file: None,
            wait: None,
        }
    }
}

/// The whole bus configuration of one node.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BusConfig {
    /// Backend.
    pub transport: TransportKind,
    /// Wait strategy of every subscriber.
    pub wait: WaitStrategy,
    /// Frames buffered per subscriber; beyond it the oldest is dropped (and the receiver counts
    /// a gap). Must be the same in every process of an iceoryx2 deployment.
    pub queue_depth: usize,
    /// Largest frame in bytes (at least the largest sbw frame, 251 bytes).
    pub max_message_len: usize,
    /// End-to-end check limits of every subscriber.
    pub e2e: E2eConfig,
    /// This node is part of a loop on the clock: none of its publishers ever waits for a slow
    /// subscriber (every publish happens on the control thread). A frame that does not fit a
    /// subscriber's queue is dropped for it (Zenoh `Drop` congestion control; no
    /// `iceoryx2.lossless` retry) and the receiver counts the gap. Default false (lockstep: a
    /// recorder that keeps up with the loop loses nothing, and a slow one slows the loop down).
    pub realtime: bool,
    /// In-process backend.
    pub inproc: InprocConfig,
    /// iceoryx2 backend.
    pub iceoryx2: Iceoryx2Config,
    /// Zenoh backend.
    pub zenoh: ZenohConfig,
    /// A fault plan (bus/FAULTS.md) to wrap the backend in: every port of this node goes
    /// through the fault layer (`sbw faults` sets it per node). Node config files resolve a
    /// relative path against their folder.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub faults: Option<PathBuf>,
    /// Where the fault layer writes its counters (JSON `FaultReport`) when the bus closes.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub faults_report: Option<PathBuf>,
}

impl Default for BusConfig {
    fn default() -> Self {
        BusConfig {
            transport: TransportKind::Inproc,
            wait: WaitStrategy::Block,
            queue_depth: 64,
            max_message_len: 512,
            e2e: E2eConfig::default(),
            realtime: false,
            inproc: InprocConfig::default(),
            iceoryx2: Iceoryx2Config::default(),
            zenoh: ZenohConfig::default(),
            faults: None,
            faults_report: None,
        }
    }
}

/// Upper bound of `max_message_len`: the header's u16 body length.
pub const MAX_MESSAGE_LEN_LIMIT: usize = sbw_schemas::HEADER_LEN + u16::MAX as usize;

impl BusConfig {
    /// Parses TOML and validates.
    pub fn from_toml(text: &str) -> Result<BusConfig, BusError> {
        let c: BusConfig =
            toml::from_str(text).map_err(|e| BusError::ConfigParse(e.to_string()))?;
        c.validate()?;
        Ok(c)
    }

    /// Serialises to TOML (for handing a config to a child process).
    pub fn to_toml(&self) -> Result<String, BusError> {
        toml::to_string(self).map_err(|e| BusError::ConfigParse(e.to_string()))
    }

    /// The wait strategy subscribers use: `[bus.zenoh] wait` over Zenoh when set, else
    /// `[bus] wait`.
    pub fn effective_wait(&self) -> WaitStrategy {
        match (self.transport, self.zenoh.wait) {
            (TransportKind::Zenoh, Some(w)) => w,
            _ => self.wait,
        }
    }

    /// Rejects values that cannot work, naming the field and the value.
    pub fn validate(&self) -> Result<(), BusError> {
        if !(1..=65_536).contains(&self.queue_depth) {
            return Err(BusError::config(
                "queue_depth",
                self.queue_depth,
                "must be in 1..=65536",
            ));
        }
        if !(MAX_FRAME_LEN..=MAX_MESSAGE_LEN_LIMIT).contains(&self.max_message_len) {
            return Err(BusError::config(
                "max_message_len",
                self.max_message_len,
                format!("must be in {MAX_FRAME_LEN}..={MAX_MESSAGE_LEN_LIMIT}"),
            ));
        }
        self.e2e
            .validate()
            .map_err(|e| BusError::config("e2e", format!("{:?}", self.e2e), e.to_string()))?;
        if self.inproc.domain.is_empty() {
            return Err(BusError::config(
                "inproc.domain",
                "\"\"",
                "must not be empty",
            ));
        }
        let i = &self.iceoryx2;
        for (field, v) in [
            ("iceoryx2.max_publishers", i.max_publishers),
            ("iceoryx2.max_subscribers", i.max_subscribers),
            ("iceoryx2.max_nodes", i.max_nodes),
        ] {
            if !(1..=1024).contains(&v) {
                return Err(BusError::config(field, v, "must be in 1..=1024"));
            }
        }
        if let Some(name) = &i.node_name {
            iceoryx2::prelude::NodeName::new(name)
                .map_err(|e| BusError::config("iceoryx2.node_name", name, format!("{e:?}")))?;
        }
        for name in &i.lossless {
            if !sbw_schemas::Signal::ALL.iter().any(|s| s.name() == name) {
                return Err(BusError::config(
                    "iceoryx2.lossless",
                    name,
                    "expected sensor, command, reference, telemetry, control or status",
                ));
            }
        }
        if !(1..=60_000).contains(&i.lossless_retry_ms) {
            return Err(BusError::config(
                "iceoryx2.lossless_retry_ms",
                i.lossless_retry_ms,
                "must be in 1..=60000",
            ));
        }
        let z = &self.zenoh;
        for (field, list) in [("zenoh.connect", &z.connect), ("zenoh.listen", &z.listen)] {
            for ep in list {
                zenoh::config::EndPoint::from_str(ep).map_err(|e| {
                    BusError::config(field, ep, format!("not a Zenoh endpoint: {e}"))
                })?;
            }
        }
        if self.transport == TransportKind::Zenoh && z.config_file.is_none() {
            if z.mode == ZenohMode::Client && z.connect.is_empty() {
                return Err(BusError::config(
                    "zenoh.connect",
                    "[]",
                    "client mode needs a router endpoint to connect to",
                ));
            }
            if z.connect.is_empty() && z.listen.is_empty() && !z.multicast_scouting {
                return Err(BusError::config(
                    "zenoh.connect",
                    "[]",
                    "with no listen endpoint and multicast scouting off this peer reaches nobody",
                ));
            }
        }
        Ok(())
    }
}

/// Backoff used while services are being created by another process.
pub(crate) const OPEN_RETRY: Duration = Duration::from_millis(10);
/// How long to keep retrying a service that another process is creating.
pub(crate) const OPEN_TIMEOUT: Duration = Duration::from_secs(2);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate_and_round_trip() {
        let c = BusConfig::default();
        c.validate().unwrap();
        let back = BusConfig::from_toml(&c.to_toml().unwrap()).unwrap();
        assert_eq!(back, c);
    }

    #[test]
    fn parses_documented_example() {
        let text = r#"
            transport = "zenoh"
            wait = { spin_then_block = { spins = 500 } }
            queue_depth = 16
            [e2e]
            max_delta_counter = 10
            max_age_ns = 5000000
            [zenoh]
            mode = "peer"
            connect = ["tcp/127.0.0.1:7447"]
            listen = ["tcp/127.0.0.1:7448"]
            congestion_control = "drop"
        "#;
        let c = BusConfig::from_toml(text).unwrap();
        assert_eq!(c.transport, TransportKind::Zenoh);
        assert_eq!(c.wait, WaitStrategy::SpinThenBlock { spins: 500 });
        assert_eq!(c.e2e.max_age_ns, Some(5_000_000));
        assert_eq!(c.zenoh.congestion_control, CongestionControl::Drop);
        assert!(!c.zenoh.multicast_scouting);
        let spin = BusConfig::from_toml("wait = \"spin\"").unwrap();
        assert_eq!(spin.wait, WaitStrategy::Spin);
    }

    #[test]
    fn rejects_unknown_fields_and_bad_values() {
        assert!(matches!(
            BusConfig::from_toml("transprot = \"zenoh\""),
            Err(BusError::ConfigParse(_))
        ));
        assert!(matches!(
            BusConfig::from_toml("[zenoh]\nmulticast = true"),
            Err(BusError::ConfigParse(_))
        ));
        let e = BusConfig::from_toml("queue_depth = 0")
            .unwrap_err()
            .to_string();
        assert!(e.contains("queue_depth = 0"), "{e}");
        let e = BusConfig::from_toml("max_message_len = 100")
            .unwrap_err()
            .to_string();
        assert!(e.contains("max_message_len = 100"), "{e}");
        let e = BusConfig::from_toml("[e2e]\nresync_after = 0")
            .unwrap_err()
            .to_string();
        assert!(e.contains("resync_after"), "{e}");
        let e = BusConfig::from_toml("transport = \"zenoh\"\n[zenoh]\nconnect = [\"nonsense\"]")
            .unwrap_err()
            .to_string();
        assert!(e.contains("zenoh.connect = nonsense"), "{e}");
        let e = BusConfig::from_toml("transport = \"zenoh\"")
            .unwrap_err()
            .to_string();
        assert!(e.contains("reaches nobody"), "{e}");
        let e = BusConfig::from_toml("transport = \"zenoh\"\n[zenoh]\nmode = \"client\"")
            .unwrap_err()
            .to_string();
        assert!(e.contains("router"), "{e}");
        let e = BusConfig::from_toml("[iceoryx2]\nlossless = [\"sensors\"]")
            .unwrap_err()
            .to_string();
        assert!(e.contains("iceoryx2.lossless = sensors"), "{e}");
        let e = BusConfig::from_toml("[iceoryx2]\nlossless_retry_ms = 0")
            .unwrap_err()
            .to_string();
        assert!(e.contains("iceoryx2.lossless_retry_ms = 0"), "{e}");
        let e = BusConfig::from_toml("[iceoryx2]\nmax_nodes = 0")
            .unwrap_err()
            .to_string();
        assert!(e.contains("iceoryx2.max_nodes = 0"), "{e}");
        assert!(BusConfig::from_toml("transport = \"carrier-pigeon\"").is_err());
    }

    #[test]
    fn wait_strategy_from_str() {
        assert_eq!(
            "block".parse::<WaitStrategy>().unwrap(),
            WaitStrategy::Block
        );
        assert_eq!("spin".parse::<WaitStrategy>().unwrap(), WaitStrategy::Spin);
        assert_eq!(
            "spin_then_block:20".parse::<WaitStrategy>().unwrap(),
            WaitStrategy::SpinThenBlock { spins: 20 }
        );
        assert!("spin-then-block:x".parse::<WaitStrategy>().is_err());
        assert_eq!(
            "zenoh".parse::<TransportKind>().unwrap(),
            TransportKind::Zenoh
        );
    }
}
