//! Transaction-time statistics: a preallocated ring of the last samples, summarised on demand.

use serde::Serialize;

/// Summary of measured durations [µs].
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct LatencySummary {
    /// Samples over the whole run (the percentiles cover the last `capacity` of them).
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

/// Durations recorded without allocation after construction.
#[derive(Debug, Clone)]
pub struct LatencyStats {
    ring: Vec<u32>,
    next: usize,
    count: u64,
    max_ns: u64,
}

impl LatencyStats {
    /// Keeps the last `capacity` samples (at least 1).
    pub fn new(capacity: usize) -> Self {
        Self {
            ring: Vec::with_capacity(capacity.max(1)),
            next: 0,
            count: 0,
            max_ns: 0,
        }
    }

    /// Records one duration [ns] (saturated at u32::MAX ≈ 4.3 s in the ring).
    pub fn record(&mut self, ns: u64) {
        let v = ns.min(u32::MAX as u64) as u32;
        if self.ring.len() < self.ring.capacity() {
            self.ring.push(v);
        } else {
            self.ring[self.next] = v;
            self.next = (self.next + 1) % self.ring.len();
        }
        self.count += 1;
        self.max_ns = self.max_ns.max(ns);
    }

    /// Samples so far.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// p50, p99 (nearest rank over the ring) and max. Allocates: call it for reports only.
    pub fn summary(&self) -> LatencySummary {
        if self.ring.is_empty() {
            return LatencySummary::default();
        }
        let mut v = self.ring.clone();
        v.sort_unstable();
        let rank = |p: f64| {
            let i = ((p * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1;
            v[i] as f64 / 1e3
        };
        LatencySummary {
            count: self.count,
            p50_us: rank(0.50),
            p90_us: rank(0.90),
            p99_us: rank(0.99),
            max_us: self.max_ns as f64 / 1e3,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_nearest_rank() {
        let mut s = LatencyStats::new(100);
        for i in 1..=100u64 {
            s.record(i * 1000);
        }
        let m = s.summary();
        assert_eq!(
            (m.count, m.p50_us, m.p99_us, m.max_us),
            (100, 50.0, 99.0, 100.0)
        );
        assert_eq!(LatencyStats::new(4).summary(), LatencySummary::default());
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
}
