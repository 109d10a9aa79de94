//! What the layer did, per topic and kind.

use std::sync::atomic::{AtomicU64, Ordering};

use serde::{Deserialize, Serialize};

/// Counts of one topic (a snapshot). A frame can be counted under several kinds (delayed and
/// duplicated, say); `frames_in` and `frames_out` are the totals into and out of the layer.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct FaultCounts {
    /// Frames handed to the layer (published, or received from the backend).
    pub frames_in: u64,
    /// Frames the layer passed on (to the backend, or to the receiver).
    pub frames_out: u64,
    /// Dropped by `drop` or `burst_drop`.
    pub dropped: u64,
    /// Of those, dropped by `burst_drop`.
    pub burst_dropped: u64,
    /// Held for a later release (`delay`).
    pub delayed: u64,
    /// Extra copies sent (`duplicate`).
    pub duplicated: u64,
    /// Held back behind later frames (`reorder`).
    pub reordered: u64,
    /// Bits flipped (`corrupt`): frames, not bits.
    pub corrupted: u64,
    /// Cut short (`truncate`).
    pub truncated: u64,
    /// Discarded by a `stall` window.
    pub stalled: u64,
    /// Discarded by a `partition` window.
    pub partitioned: u64,
    /// Sensor values changed (`stuck`, `bias`, `spike`) with a valid CRC.
    pub value_faulted: u64,
    /// Dropped because the hold ring was full.
    pub hold_overflow: u64,
    /// Publishes and receives refused by a `fail` window (each returned an error).
    #[serde(default)]
    pub failed: u64,
}

impl FaultCounts {
    /// Adds `o` field by field (saturating).
    pub fn add(&mut self, o: &FaultCounts) {
        let pairs = [
            (&mut self.frames_in, o.frames_in),
            (&mut self.frames_out, o.frames_out),
            (&mut self.dropped, o.dropped),
            (&mut self.burst_dropped, o.burst_dropped),
            (&mut self.delayed, o.delayed),
            (&mut self.duplicated, o.duplicated),
            (&mut self.reordered, o.reordered),
            (&mut self.corrupted, o.corrupted),
            (&mut self.truncated, o.truncated),
            (&mut self.stalled, o.stalled),
            (&mut self.partitioned, o.partitioned),
            (&mut self.value_faulted, o.value_faulted),
            (&mut self.hold_overflow, o.hold_overflow),
            (&mut self.failed, o.failed),
        ];
        for (a, b) in pairs {
            *a = a.saturating_add(b);
        }
    }

    /// Frames that left the layer damaged (`corrupted` + `truncated`): every one must be
    /// classified CORRUPT by its receivers.
    pub fn damaged(&self) -> u64 {
        self.corrupted.saturating_add(self.truncated)
    }

    /// Frames (and port calls, for `fail`) the layer did something to: every kind but the
    /// totals `frames_in` / `frames_out` (a burst drop is a drop already).
    pub fn injected(&self) -> u64 {
        [
            self.dropped,
            self.delayed,
            self.duplicated,
            self.reordered,
            self.damaged(),
            self.stalled,
            self.partitioned,
            self.value_faulted,
            self.failed,
        ]
        .iter()
        .fold(0u64, |a, b| a.saturating_add(*b))
    }
}

/// Counts of one topic, as seen by [`crate::FaultHandle::counts`].
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct TopicFaultCounts {
    /// Full topic name.
    pub topic: String,
    /// Where the faults were applied (`publisher` or `subscriber`).
    pub side: super::config::ApplySide,
    /// The counts (summed over the ports of this topic and side in this process).
    pub counts: FaultCounts,
}

/// Live counters, shared by the ports of one topic and side.
#[derive(Debug, Default)]
pub(crate) struct Counters {
    pub frames_in: AtomicU64,
    pub frames_out: AtomicU64,
    pub dropped: AtomicU64,
    pub burst_dropped: AtomicU64,
    pub delayed: AtomicU64,
    pub duplicated: AtomicU64,
    pub reordered: AtomicU64,
    pub corrupted: AtomicU64,
    pub truncated: AtomicU64,
    pub stalled: AtomicU64,
    pub partitioned: AtomicU64,
    pub value_faulted: AtomicU64,
    pub hold_overflow: AtomicU64,
    pub failed: AtomicU64,
}

pub(crate) fn bump(c: &AtomicU64) {
    c.fetch_add(1, Ordering::Relaxed);
}

impl Counters {
    pub fn snapshot(&self) -> FaultCounts {
        let l = |c: &AtomicU64| c.load(Ordering::Relaxed);
        FaultCounts {
            frames_in: l(&self.frames_in),
            frames_out: l(&self.frames_out),
            dropped: l(&self.dropped),
            burst_dropped: l(&self.burst_dropped),
            delayed: l(&self.delayed),
            duplicated: l(&self.duplicated),
            reordered: l(&self.reordered),
            corrupted: l(&self.corrupted),
            truncated: l(&self.truncated),
            stalled: l(&self.stalled),
            partitioned: l(&self.partitioned),
            value_faulted: l(&self.value_faulted),
            hold_overflow: l(&self.hold_overflow),
            failed: l(&self.failed),
        }
    }

    pub fn reset(&self) {
        for c in [
            &self.frames_in,
            &self.frames_out,
            &self.dropped,
            &self.burst_dropped,
            &self.delayed,
            &self.duplicated,
            &self.reordered,
            &self.corrupted,
            &self.truncated,
            &self.stalled,
            &self.partitioned,
            &self.value_faulted,
            &self.hold_overflow,
            &self.failed,
        ] {
            c.store(0, Ordering::Relaxed);
        }
    }
}
