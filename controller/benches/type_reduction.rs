//! Type reduction (KM, EKM, EIASC) of random IT2 rule bases with M = 5, 20, 100 rules, plus the
//! Section 5 firing stage. `cargo bench -p sbw-controller --bench type_reduction`.
//!
//! Consequents are fixed across iterations (sorted permutation kept, as when Θ adapts slowly);
//! the `resort` variant rotates them every call so the permutation must be rebuilt.

use std::hint::black_box;
use std::time::Duration;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use sbw_controller::ait2fls::Ait2flsConfig;
use sbw_controller::fuzzy::{It2RuleBase, TypeReducer, TypeReductionWorkspace};

/// Deterministic pseudo-random numbers in [0, 1) (64-bit LCG, top 53 bits).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn rule_base(m: usize, seed: u64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let mut r = Lcg(seed);
    let b = (0..m).map(|_| 1000.0 * (r.next() - 0.5)).collect();
    let (mut lo, mut hi) = (Vec::new(), Vec::new());
    for _ in 0..m {
        let (a, c) = (r.next(), r.next());
        lo.push(a.min(c));
        hi.push(a.max(c));
    }
    (b, lo, hi)
}

const REDUCERS: [(&str, TypeReducer); 3] = [
    ("km", TypeReducer::KarnikMendel),
    ("ekm", TypeReducer::EnhancedKarnikMendel),
    ("eiasc", TypeReducer::Eiasc),
];

fn reducers(c: &mut Criterion) {
    let mut g = c.benchmark_group("type_reduction");
    for m in [5usize, 20, 100] {
        let (b, lo, hi) = rule_base(m, 42 + m as u64);
        for (name, reducer) in REDUCERS {
            let mut ws = TypeReductionWorkspace::new(m);
            g.bench_with_input(BenchmarkId::new(name, m), &m, |bench, _| {
                bench.iter(|| black_box(ws.reduce(reducer, black_box(&b), &lo, &hi).unwrap()))
            });
        }
        let mut ws = TypeReductionWorkspace::new(m);
        let mut rotated = b.clone();
        g.bench_with_input(BenchmarkId::new("km_resort", m), &m, |bench, _| {
            bench.iter(|| {
                rotated.rotate_left(1);
                black_box(
                    ws.reduce(TypeReducer::KarnikMendel, &rotated, &lo, &hi)
                        .unwrap(),
                )
            })
        });
        let mut ws = TypeReductionWorkspace::new(m);
        g.bench_with_input(BenchmarkId::new("type1", m), &m, |bench, _| {
            bench.iter(|| black_box(ws.reduce_type1(black_box(&b), &hi).unwrap()))
        });
    }
    g.finish();
}

fn firing(c: &mut Criterion) {
    let cfg = Ait2flsConfig::section5();
    let mut rb = It2RuleBase::new(&cfg.rule_base).unwrap();
    let mut x = [0.001, -0.004];
    c.bench_function("section5_firing_it2", |bench| {
        bench.iter(|| {
            x[0] = -x[0];
            let (lo, hi) = rb.fire(black_box(&x)).unwrap();
            black_box((lo[0], hi[4]));
        })
    });
    c.bench_function("section5_firing_upper_only", |bench| {
        bench.iter(|| {
            x[0] = -x[0];
            black_box(rb.fire_upper(black_box(&x)).unwrap()[0]);
        })
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    targets = reducers, firing
}
criterion_main!(benches);
