//! NodeStatus announcements and heartbeats.

use std::time::{Duration, Instant};

use sbw_bus::{Bus, Publisher};
use sbw_schemas::{NodeRole, NodeState, NodeStatus, Topic};

use crate::error::NodeError;

/// Publishes a node's NodeStatus on `sbw/<rig>/status/<name>`: on every state change and every
/// heartbeat period. Counters are filled in by the caller before a publication.
#[derive(Debug)]
pub struct StatusReporter {
    publ: Publisher<NodeStatus>,
    status: NodeStatus,
    started: Instant,
    period: Duration,
    next: Instant,
}

impl StatusReporter {
    /// Creates the publisher; publishes nothing yet.
    pub fn new(
        bus: &Bus,
        rig: &str,
        name: &str,
        role: NodeRole,
        heartbeat: Duration,
    ) -> Result<Self, NodeError> {
        let topic = Topic::status(rig, name)?;
        let now = Instant::now();
        Ok(Self {
            publ: bus.publisher::<NodeStatus>(&topic)?,
            status: NodeStatus {
                role,
                ..NodeStatus::default()
            },
            started: now,
            period: heartbeat,
            next: now,
        })
    }

    /// The status as it stands.
    pub fn status(&self) -> &NodeStatus {
        &self.status
    }

    /// The status to fill in before a publication (counters).
    pub fn status_mut(&mut self) -> &mut NodeStatus {
        &mut self.status
    }

    /// The state as it stands.
    pub fn state(&self) -> NodeState {
        self.status.state
    }

    /// Whether the heartbeat period has passed at `now`.
    #[inline]
    pub fn due(&self, now: Instant) -> bool {
        now >= self.next
    }

    /// When the next heartbeat is due.
    pub fn next_due(&self) -> Instant {
        self.next
    }

    /// Changes the state and publishes at once.
    pub fn set_state(&mut self, state: NodeState, sim_time_ns: u64) -> Result<(), NodeError> {
        self.status.state = state;
        self.publish(Instant::now(), sim_time_ns)
    }

    /// Publishes if the heartbeat period passed.
    #[inline]
    pub fn tick(&mut self, now: Instant, sim_time_ns: u64) -> Result<(), NodeError> {
        if self.due(now) {
            self.publish(now, sim_time_ns)?;
        }
        Ok(())
    }

    /// Publishes now (and starts the next heartbeat period).
    pub fn publish(&mut self, now: Instant, sim_time_ns: u64) -> Result<(), NodeError> {
        self.status.heartbeat = self.status.heartbeat.wrapping_add(1);
        self.status.uptime_ms = now.saturating_duration_since(self.started).as_millis() as u64;
        self.publ.publish(&self.status, sim_time_ns)?;
        self.next = now + self.period;
        Ok(())
    }
}
