//! Timing statistics, one kind for every process of sbw: a node's command round trip and
//! wake-up jitter, a Modbus transaction's duration, a bus benchmark's round trip.
//!
//! [`LatencyStats`] records durations into a ring preallocated at construction (recording never
//! allocates, so it may sit in a control loop); [`Timing`] is the summary a report prints:
//! nearest-rank percentiles over the ring and the largest value of the whole run.

use serde::{Deserialize, Serialize};

/// Summary of measured durations [µs].
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Timing {
    /// Durations recorded over the whole run (the percentiles cover the last `capacity`).
    pub count: u64,
    /// Median [µs].
    pub p50_us: f64,
    /// 90th percentile [µs].
    pub p90_us: f64,
    /// 99th percentile [µs].
    pub p99_us: f64,
    /// Largest over the whole run [µs].
    pub max_us: f64,
}

impl Timing {
    /// Nearest-rank percentiles of `ns` (nanoseconds; sorted in place).
    pub fn of<T: Copy + Into<u64> + Ord>(ns: &mut [T]) -> Self {
        ns.sort_unstable();
        let Some(&largest) = ns.last() else {
            return Self::default();
        };
        let rank = |p: f64| {
            let i = ((p * ns.len() as f64).ceil() as usize).clamp(1, ns.len()) - 1;
            ns[i].into() as f64 / 1e3
        };
        Self {
            count: ns.len() as u64,
            p50_us: rank(0.50),
            p90_us: rank(0.90),
            p99_us: rank(0.99),
            max_us: largest.into() as f64 / 1e3,
        }
    }
}

/// Durations recorded without allocation after construction: the last `capacity` of them in a
/// ring, the count and the largest over the whole run.
#[derive(Debug, Clone)]
pub struct LatencyStats {
    ring: Vec<u32>,
    next: usize,
    count: u64,
    max_ns: u64,
}

impl LatencyStats {
    /// Keeps the last `capacity` durations (at least 1).
    pub fn new(capacity: usize) -> Self {
        Self {
            ring: Vec::with_capacity(capacity.max(1)),
            next: 0,
            count: 0,
            max_ns: 0,
        }
    }

    /// Records one duration [ns] (saturated at u32::MAX ≈ 4.3 s in the ring).
    #[inline]
    pub fn record(&mut self, ns: u64) {
        let v = ns.min(u64::from(u32::MAX)) as u32;
        if self.ring.len() < self.ring.capacity() {
            self.ring.push(v);
        } else {
            self.ring[self.next] = v;
            self.next = (self.next + 1) % self.ring.len();
        }
        self.count += 1;
        self.max_ns = self.max_ns.max(ns);
    }

    /// Records the time since `since`.
    #[inline]
    pub fn record_since(&mut self, since: std::time::Instant) {
        self.record(since.elapsed().as_nanos().min(u128::from(u64::MAX)) as u64);
    }

    /// Durations recorded so far.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// The summary. Allocates: call it for reports only.
    pub fn summary(&self) -> Timing {
        let mut v = self.ring.clone();
        let t = Timing::of(&mut v);
        if t.count == 0 {
            return t;
        }
        Timing {
            count: self.count,
            max_us: self.max_ns as f64 / 1e3,
            ..t
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn percentiles_nearest_rank() {
        let mut s = LatencyStats::new(100);
        for i in 1..=100u64 {
            s.record(i * 1000);
        }
        let m = s.summary();
        assert_eq!(
            (m.count, m.p50_us, m.p90_us, m.p99_us, m.max_us),
            (100, 50.0, 90.0, 99.0, 100.0)
        );
        assert_eq!(LatencyStats::new(4).summary(), Timing::default());
        assert_eq!(Timing::of::<u32>(&mut []), Timing::default());
    }

    #[test]
    fn ring_keeps_the_last_samples_and_the_overall_max() {
        let mut s = LatencyStats::new(3);
        for v in [9_000u64, 1_000, 2_000, 3_000] {
            s.record(v);
        }
        let m = s.summary();
        assert_eq!((m.count, m.p50_us, m.max_us), (4, 2.0, 9.0));
    }

    proptest! {
        /// The percentiles are ordered and within the recorded range.
        #[test]
        fn percentiles_are_ordered(mut v in proptest::collection::vec(0u32..1_000_000, 1..200)) {
            let t = Timing::of(&mut v);
            let lo = f64::from(v[0]) / 1e3;
            prop_assert!(lo <= t.p50_us && t.p50_us <= t.p90_us && t.p90_us <= t.p99_us);
            prop_assert!(t.p99_us <= t.max_us);
            prop_assert_eq!(t.count, v.len() as u64);
        }
    }
}
