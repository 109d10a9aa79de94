//! The benchmark runs end to end over every backend (structure only: no timing asserts).

use std::time::Duration;

use sbw_bus::bench::{BenchOptions, run};
use sbw_bus::{TransportKind, WaitStrategy};

#[test]
fn bench_runs_over_every_transport_and_wait_strategy() {
    let opts = BenchOptions {
        transports: TransportKind::ALL.to_vec(),
        waits: vec![
            WaitStrategy::Spin,
            WaitStrategy::Block,
            WaitStrategy::SpinThenBlock { spins: 100 },
        ],
        samples: 100,
        warmup: 10,
        rounds: 2,
        timeout: Duration::from_secs(10),
    };
    let r = run(&opts).unwrap();
    assert_eq!(r.transports.len(), 9);
    for t in &r.transports {
        assert_eq!(t.samples, 100);
        assert!(
            t.p50_us > 0.0 && t.p50_us <= t.p99_us && t.p99_us <= t.max_us,
            "{t:?}"
        );
        assert_eq!(t.raw_p50_us.is_some(), t.name != "inproc", "{t:?}");
    }
    println!("{}", r.table());
}
