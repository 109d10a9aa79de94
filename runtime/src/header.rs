//! The part of every node config file that the runtime reads: who the node is, where it talks,
//! how often it says it is alive, and when it starts.

use serde::{Deserialize, Serialize};
use std::time::Duration;

use sbw_bus::BusConfig;
use sbw_schemas::{MAX_PINNED, Signal, SourcePin, Topic};

use crate::error::NodeError;
use crate::realtime::RealtimeConfig;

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
    /// Who may publish on the control path to this node.
    pub sources: Sources,
    /// Real-time scheduling of its loop (`[realtime]`).
    pub realtime: RealtimeConfig,
}

/// The source id of the launcher (`sbw run`) on the bus.
pub const LAUNCHER_SOURCE: u32 = 1000;
/// The source id `sbw control` publishes with by default (an operator).
pub const OPERATOR_SOURCE: u32 = 250;

/// Source pinning of a node's control-path subscribers: the `[sources]` table of its config.
///
/// ```toml
/// [sources]
/// sensor = [1]          # the rig side
/// command = [2]         # the controller
/// control = [7]         # besides the launcher (1000), `sbw control` (250) and the rig side
/// ```
///
/// An empty `sensor` or `command` list locks onto the first source heard (configure them on a
/// bench). The control topic admits the launcher, the operator, the rig side of `sensor` (it
/// stops a run at its end) and the sources of `control`.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Sources {
    /// Publishers of `sbw/<rig>/sensor` (the rig side).
    pub sensor: Vec<u32>,
    /// Publishers of `sbw/<rig>/command` (the controller).
    pub command: Vec<u32>,
    /// Publishers of `sbw/<rig>/control` besides the launcher, the operator and the rig side.
    pub control: Vec<u32>,
}

impl Sources {
    /// The pin of a subscriber of `signal`: the list given, or the first source heard; the
    /// control topic admits the launcher and the operator too. Other topics are not pinned.
    pub fn pin(&self, signal: Signal) -> SourcePin {
        let ids: Vec<u32> = match signal {
            Signal::Sensor => self.sensor.clone(),
            Signal::Command => self.command.clone(),
            Signal::Control => [LAUNCHER_SOURCE, OPERATOR_SOURCE]
                .iter()
                .chain(&self.sensor)
                .chain(&self.control)
                .copied()
                .collect(),
            _ => return SourcePin::ANY,
        };
        if ids.is_empty() {
            return SourcePin::first();
        }
        let mut ids = ids;
        ids.sort_unstable();
        ids.dedup();
        ids.truncate(MAX_PINNED);
        SourcePin::only(&ids).unwrap_or(SourcePin::first())
    }

    /// Rejects lists longer than the pin can hold.
    pub fn validate(&self) -> Result<(), NodeError> {
        for (field, list, room) in [
            ("sources.sensor", &self.sensor, MAX_PINNED),
            ("sources.command", &self.command, MAX_PINNED),
            (
                "sources.control",
                &self.control,
                MAX_PINNED - 2 - self.sensor.len().min(6),
            ),
        ] {
            if list.len() > room {
                return Err(NodeError::config(
                    field,
                    format!("{list:?}"),
                    format!("at most {room} source ids"),
                ));
            }
        }
        Ok(())
    }
}

/// Largest heartbeat period (ms): a status slower than a minute tells a supervisor nothing.
pub const MAX_HEARTBEAT_MS: u64 = 60_000;

impl NodeHeader {
    /// Rejects names that cannot form topics, a heartbeat outside 1..=60 000 ms and a bad bus.
    pub fn validate(&self) -> Result<(), NodeError> {
        Topic::new(&self.rig, Signal::Sensor)
            .map_err(|e| NodeError::config("rig", format!("{:?}", self.rig), e))?;
        Topic::status(&self.rig, &self.name)
            .map_err(|e| NodeError::config("name", format!("{:?}", self.name), e))?;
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
        self.realtime.validate(self.bus.effective_wait())?;
        self.sources.validate()
    }

    /// A subscriber of `signal` on `bus`, pinned to this node's sources on the control path.
    pub fn subscriber<T: sbw_schemas::Message>(
        &self,
        bus: &sbw_bus::Bus,
    ) -> Result<sbw_bus::Subscriber<T>, NodeError> {
        let mut sub = bus.subscriber::<T>(&self.topic(T::SIGNAL)?)?;
        sub.pin(self.sources.pin(T::SIGNAL));
        Ok(sub)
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
