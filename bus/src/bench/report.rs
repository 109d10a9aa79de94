//! What `sbw bench bus` measures and what it reports.

use std::time::Duration;

use serde::Serialize;

use crate::config::{TransportKind, WaitStrategy};

/// What to measure.
#[derive(Debug, Clone, PartialEq)]
pub struct BenchOptions {
    /// Transports to measure (default: all three).
    pub transports: Vec<TransportKind>,
    /// Wait strategies (default: spin and block).
    pub waits: Vec<WaitStrategy>,
    /// Measured round trips per transport and wait strategy, for ours and for raw each.
    pub samples: usize,
    /// Unmeasured round trips at the start of every phase.
    pub warmup: usize,
    /// Alternating raw/ours phases the samples are split into.
    pub rounds: usize,
    /// A round trip that takes longer than this aborts the run.
    pub timeout: Duration,
}

impl Default for BenchOptions {
    fn default() -> Self {
        BenchOptions {
            transports: TransportKind::ALL.to_vec(),
            waits: vec![WaitStrategy::Spin, WaitStrategy::Block],
            samples: 10_000,
            warmup: 500,
            rounds: 4,
            timeout: Duration::from_secs(5),
        }
    }
}

/// One line of the report: round-trip percentiles in µs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TransportResult {
    /// `inproc`, `iceoryx2` or `zenoh`.
    pub name: String,
    /// Wait strategy label (`spin`, `block`, `spin_then_block(N)`).
    pub wait: String,
    /// Measured round trips (each of ours and raw).
    pub samples: usize,
    /// Our layer: median round trip [µs].
    pub p50_us: f64,
    /// Our layer: 90th percentile [µs].
    pub p90_us: f64,
    /// Our layer: 99th percentile [µs].
    pub p99_us: f64,
    /// Our layer: maximum [µs].
    pub max_us: f64,
    /// Raw transport: median [µs]; `null` for inproc (nothing underneath).
    pub raw_p50_us: Option<f64>,
    /// Raw transport: 99th percentile [µs]; `null` for inproc.
    pub raw_p99_us: Option<f64>,
}

impl TransportResult {
    /// p50 of ours over p50 of raw (target ≤ 1.2).
    pub fn ratio_p50(&self) -> Option<f64> {
        self.raw_p50_us.map(|r| self.p50_us / r)
    }
}

/// The report: `{"transports": [...]}`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BenchReport {
    /// One entry per transport and wait strategy.
    pub transports: Vec<TransportResult>,
}

impl BenchReport {
    /// A human-readable table with the p50 ratio.
    pub fn table(&self) -> String {
        let mut s = format!(
            "{:<9} {:<20} {:>8} {:>9} {:>9} {:>9} {:>10} {:>10} {:>10} {:>7}\n",
            "transport",
            "wait",
            "samples",
            "p50 µs",
            "p90 µs",
            "p99 µs",
            "max µs",
            "raw p50",
            "raw p99",
            "ratio"
        );
        let opt = |v: Option<f64>| v.map_or("-".to_owned(), |v| format!("{v:.2}"));
        for t in &self.transports {
            s += &format!(
                "{:<9} {:<20} {:>8} {:>9.2} {:>9.2} {:>9.2} {:>10.2} {:>10} {:>10} {:>7}\n",
                t.name,
                t.wait,
                t.samples,
                t.p50_us,
                t.p90_us,
                t.p99_us,
                t.max_us,
                opt(t.raw_p50_us),
                opt(t.raw_p99_us),
                opt(t.ratio_p50())
            );
        }
        s
    }
}

/// Percentiles of one set of round trips [µs].
pub(super) struct Quantiles {
    pub(super) p50: f64,
    pub(super) p90: f64,
    pub(super) p99: f64,
    pub(super) max: f64,
}

impl Quantiles {
    /// Nearest-rank percentiles of round trips in ns, returned in µs.
    pub(super) fn of(ns: &mut [u64]) -> Quantiles {
        ns.sort_unstable();
        let at = |q: f64| {
            let rank = ((q * ns.len() as f64).ceil() as usize).clamp(1, ns.len());
            ns[rank - 1] as f64 / 1000.0
        };
        Quantiles {
            p50: at(0.50),
            p90: at(0.90),
            p99: at(0.99),
            max: at(1.0),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_nearest_rank() {
        let mut v: Vec<u64> = (1..=100).map(|i| i * 1000).collect();
        v.reverse();
        let q = Quantiles::of(&mut v);
        assert_eq!((q.p50, q.p90, q.p99, q.max), (50.0, 90.0, 99.0, 100.0));
        let mut one = vec![7000];
        let q = Quantiles::of(&mut one);
        assert_eq!((q.p50, q.max), (7.0, 7.0));
    }
}
