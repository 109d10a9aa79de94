//! The part of every node config file that the runtime reads: who the node is, where it talks,
//! how often it says it is alive, and when it starts.

use serde::{Deserialize, Serialize};
use std::time::Duration;

use sbw_bus::BusConfig;
use sbw_schemas::{Signal, Topic};

use crate::error::NodeError;

/// Who a node is and where it talks: the header of its config file (`name`, `rig`, `node_id`,
/// `heartbeat_ms`, `[bus]`). Built by each node config from its top-level fields.
#[derive(Clone, Debug, PartialEq)]
pub struct NodeHeader {
    /// Node name: its status topic is `sbw/<rig>/status/<name>`.
    pub name: String,
    /// Rig name: topics `sbw/<rig>/...`.
    pub rig: String,
    /// Source id stamped in every header this node publishes.
    pub node_id: u32,
    /// Period of the NodeStatus heartbeat (ms).
    pub heartbeat_ms: u64,
    /// The bus.
    pub bus: BusConfig,
}

/// Largest heartbeat period (ms): a status slower than a minute tells a supervisor nothing.
pub const MAX_HEARTBEAT_MS: u64 = 60_000;

impl NodeHeader {
    /// Rejects names that cannot form topics, a heartbeat outside 1..=60 000 ms and a bad bus.
    pub fn validate(&self) -> Result<(), NodeError> {
        Topic::new(&self.rig, Signal::Sensor)
            .map_err(|e| NodeError::config("rig", &self.rig, e))?;
        Topic::status(&self.rig, &self.name)
            .map_err(|e| NodeError::config("name", &self.name, e))?;
        if !(1..=MAX_HEARTBEAT_MS).contains(&self.heartbeat_ms) {
            return Err(NodeError::config(
                "heartbeat_ms",
                self.heartbeat_ms,
                format!("must be in 1..={MAX_HEARTBEAT_MS}"),
            ));
        }
        self.bus
            .validate()
            .map_err(|e| NodeError::config("bus", "…", e))?;
        Ok(())
    }

    /// The topic `sbw/<rig>/<signal>`.
    pub fn topic(&self, signal: Signal) -> Result<Topic, NodeError> {
        Ok(Topic::new(&self.rig, signal)?)
    }

    /// The heartbeat period.
    pub fn heartbeat(&self) -> Duration {
        Duration::from_millis(self.heartbeat_ms)
    }
}

/// When a node's loop starts.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StartPolicy {
    /// On `Control::Start` (the launcher sends it once every node announced Ready), after the
    /// nodes it waits for announced Ready.
    #[default]
    #[serde(alias = "on_control")]
    Control,
    /// As soon as every node it waits for has announced Ready (manual deployments).
    Ready,
    /// At once, without waiting for anybody (a bench bridge started by systemd: it runs with
    /// the drive disabled until an operator enables it).
    Immediately,
}

/// How a node starts: the policy, the peers it waits for, and how long it waits.
#[derive(Clone, Debug, PartialEq)]
pub struct Start {
    /// What starts the loop.
    pub policy: StartPolicy,
    /// Node names whose Ready (or Running) the node waits for first.
    pub wait_for: Vec<String>,
    /// Give up when not started within this time.
    pub timeout: Duration,
}

impl Start {
    /// Starts at once.
    pub fn immediately() -> Self {
        Self {
            policy: StartPolicy::Immediately,
            wait_for: Vec::new(),
            timeout: Duration::ZERO,
        }
    }
}
