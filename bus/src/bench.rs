//! Ping-pong round trips over our layer and over the raw transports, in one run.
//!
//! For each transport and wait strategy a *ping* (the calling thread) publishes a
//! [`SensorSample`] and waits for the echo of a *pong* thread; the round trip is timed with
//! `Instant`. The same exchange is then done with the raw backend, without our layer (no frame,
//! no CRC, no checks, no trait objects; iceoryx2 with its default single-threaded `ipc`
//! service, Zenoh with plain `put` and a ring-channel subscriber), with payloads of the same
//! length and the same wait strategy. Raw and ours alternate in `rounds` phases so that load
//! drift hits both alike; only their ratio is meaningful (absolute figures move 2× with load).
//!
//! `sbw bench bus` calls [`run`] and prints [`BenchReport`] as JSON or [`BenchReport::table`].

mod exchange;
mod ours;
mod raw_iceoryx2;
mod raw_zenoh;
mod report;

pub use exchange::free_port;
pub use report::{BenchOptions, BenchReport, TransportResult};

use crate::config::TransportKind;
use crate::error::BusError;
use ours::measure_ours;
use raw_iceoryx2::raw_iceoryx2;
use raw_zenoh::raw_zenoh;
use report::Quantiles;

/// Runs the benchmark.
pub fn run(opts: &BenchOptions) -> Result<BenchReport, BusError> {
    if opts.samples == 0 || opts.rounds == 0 {
        return Err(BusError::config(
            "bench.samples",
            opts.samples,
            "samples and rounds must be positive",
        ));
    }
    let mut out = Vec::new();
    for &kind in &opts.transports {
        for &wait in &opts.waits {
            let mut ours = Vec::with_capacity(opts.samples);
            let mut raw = Vec::with_capacity(opts.samples);
            for round in 0..opts.rounds {
                let n = phase_len(opts.samples, opts.rounds, round);
                if kind != TransportKind::Inproc {
                    raw.extend(match kind {
                        TransportKind::Iceoryx2 => raw_iceoryx2(wait, n, opts)?,
                        _ => raw_zenoh(wait, n, opts)?,
                    });
                }
                ours.extend(measure_ours(kind, wait, n, opts)?);
            }
            let q = Quantiles::of(&mut ours);
            let rq = (!raw.is_empty()).then(|| Quantiles::of(&mut raw));
            out.push(TransportResult {
                name: kind.as_str().to_owned(),
                wait: wait.label(),
                samples: ours.len(),
                p50_us: q.p50,
                p90_us: q.p90,
                p99_us: q.p99,
                max_us: q.max,
                raw_p50_us: rq.as_ref().map(|r| r.p50),
                raw_p99_us: rq.as_ref().map(|r| r.p99),
            });
        }
    }
    Ok(BenchReport { transports: out })
}

fn phase_len(samples: usize, rounds: usize, round: usize) -> usize {
    samples / rounds + usize::from(round < samples % rounds)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::WaitStrategy;

    #[test]
    fn phases_add_up() {
        for (s, r) in [(10, 4), (3, 4), (10_000, 3)] {
            assert_eq!((0..r).map(|i| phase_len(s, r, i)).sum::<usize>(), s);
        }
    }

    #[test]
    fn inproc_report_has_the_json_shape() {
        let opts = BenchOptions {
            transports: vec![TransportKind::Inproc],
            waits: vec![WaitStrategy::Block],
            samples: 200,
            warmup: 10,
            rounds: 2,
            ..BenchOptions::default()
        };
        let r = run(&opts).unwrap();
        let v = serde_json::to_value(&r).unwrap();
        let t = &v["transports"][0];
        let mut keys: Vec<_> = t.as_object().unwrap().keys().cloned().collect();
        keys.sort();
        assert_eq!(
            keys,
            [
                "max_us",
                "name",
                "p50_us",
                "p90_us",
                "p99_us",
                "raw_p50_us",
                "raw_p99_us",
                "samples",
                "wait"
            ]
        );
        assert_eq!(t["name"], "inproc");
        assert_eq!(t["samples"], 200);
        assert!(t["raw_p50_us"].is_null());
        let (p50, p90, p99, max) = (
            r.transports[0].p50_us,
            r.transports[0].p90_us,
            r.transports[0].p99_us,
            r.transports[0].max_us,
        );
        assert!(p50 > 0.0 && p50 <= p90 && p90 <= p99 && p99 <= max);
        assert!(r.table().contains("inproc"));
    }
}
