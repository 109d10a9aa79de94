//! The layer's clock, injectable so that tests are deterministic.

use std::fmt::Debug;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

/// A monotonic time source in nanoseconds. Windows, delays and hold timeouts are read from it.
pub trait FaultClock: Send + Sync + Debug {
    /// Current time [ns]; must never go backwards.
    fn now_ns(&self) -> u64;
}

/// `CLOCK_MONOTONIC` ([`crate::monotonic_ns`]), the default.
#[derive(Debug, Clone, Copy, Default)]
pub struct MonotonicClock;

impl FaultClock for MonotonicClock {
    fn now_ns(&self) -> u64 {
        crate::transport::monotonic_ns()
    }
}

/// A clock that moves only when told to: for tests, and for lockstep runs that drive the
/// layer with simulation time. Clones share the same time.
#[derive(Debug, Clone, Default)]
pub struct ManualClock {
    ns: Arc<AtomicU64>,
}

impl ManualClock {
    /// A clock at `start_ns`.
    pub fn new(start_ns: u64) -> ManualClock {
        ManualClock {
            ns: Arc::new(AtomicU64::new(start_ns)),
        }
    }

    /// Moves the clock forward by `ns`.
    pub fn advance_ns(&self, ns: u64) {
        self.ns.fetch_add(ns, Ordering::SeqCst);
    }

    /// Moves the clock forward by `ms` milliseconds.
    pub fn advance_ms(&self, ms: u64) {
        self.advance_ns(ms.saturating_mul(1_000_000));
    }

    /// Sets the time (ignored if it would go backwards).
    pub fn set_ns(&self, ns: u64) {
        self.ns.fetch_max(ns, Ordering::SeqCst);
    }
}

impl FaultClock for ManualClock {
    fn now_ns(&self) -> u64 {
        self.ns.load(Ordering::SeqCst)
    }
}
