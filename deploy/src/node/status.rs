//! NodeStatus announcements and heartbeats.

use std::time::{Duration, Instant};

use anyhow::Result;
use sbw_bus::{Bus, Publisher};
use sbw_schemas::{E2eCounters, NodeRole, NodeState, NodeStatus, Topic};

/// Publishes this node's NodeStatus on `sbw/<rig>/status/<name>`: on every state change and
/// every heartbeat period. The caller passes `now` (it reads the clock anyway).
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
        heartbeat_ms: u64,
    ) -> Result<Self> {
        let topic = Topic::status(rig, name)?;
        let now = Instant::now();
        Ok(Self {
            publ: bus.publisher::<NodeStatus>(&topic)?,
            status: NodeStatus {
                role,
                ..NodeStatus::default()
            },
            started: now,
            period: Duration::from_millis(heartbeat_ms),
            next: now,
        })
    }

    /// The status as it stands.
    pub fn status(&self) -> &NodeStatus {
        &self.status
    }

    /// Counters to report with the next status.
    pub fn update(&mut self, published: u64, e2e: E2eCounters, deadline_misses: u64, late: u64) {
        self.status.published = published;
        self.status.e2e = e2e;
        self.status.deadline_misses = deadline_misses;
        self.status.late = late;
    }

    /// Periods in which an input timed out and the node's timeout policy acted.
    pub fn set_timeouts(&mut self, timeouts: u64) {
        self.status.timeouts = timeouts;
    }

    /// Changes the state and publishes at once.
    pub fn set_state(&mut self, state: NodeState, sim_time_ns: u64) -> Result<()> {
        self.status.state = state;
        self.publish(Instant::now(), sim_time_ns)
    }

    /// Publishes if the heartbeat period passed.
    #[inline]
    pub fn tick(&mut self, now: Instant, sim_time_ns: u64) -> Result<()> {
        if now >= self.next {
            self.publish(now, sim_time_ns)?;
        }
        Ok(())
    }

    fn publish(&mut self, now: Instant, sim_time_ns: u64) -> Result<()> {
        self.status.heartbeat = self.status.heartbeat.wrapping_add(1);
        self.status.uptime_ms = now.saturating_duration_since(self.started).as_millis() as u64;
        self.publ.publish(&self.status, sim_time_ns)?;
        self.next = now + self.period;
        Ok(())
    }
}
