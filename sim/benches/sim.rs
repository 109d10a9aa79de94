//! Hot paths of `sbw sim`: one closed-loop step (sample, control, record, apply) of the paper's
//! Environment 1 with AIT2FLSC and AT1FLSC at Ts = 1e-4 s, and a whole 1 s run.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use sbw_sim::{ControllerKind, Scenario};
use sbw_sim::{LoopCore, RunOptions, Scorer, Truth, run};

fn env1(duration: f64) -> Scenario {
    let src = include_str!("../../deploy/scenarios/paper-env1.toml");
    let mut s = Scenario::from_toml_str(src, "paper-env1.toml").expect("paper-env1");
    s.duration = duration;
    s
}

fn step(c: &mut Criterion) {
    for kind in [ControllerKind::Ait2fls, ControllerKind::At1fls] {
        let s = env1(1e9);
        let mut core = LoopCore::new(&s, kind).expect("core");
        let mut rec = Scorer::new(&s, 0, false).expect("recorder");
        let mut k = 0u64;
        c.bench_function(&format!("loop step env1 {kind}"), |b| {
            b.iter(|| {
                let (m, r) = core.sample(k);
                let out = core.control(&m, &r);
                rec.record(k, m.t, &Truth::of(&core.rig.plant), &r, &out, &[]);
                let _ = core.apply(k, black_box(out.tau_sm));
                k += 1;
            });
        });
    }
    let s = env1(1.0);
    c.bench_function("run env1 ait2fls 1 s (10000 steps)", |b| {
        b.iter(|| {
            run(
                black_box(&s),
                ControllerKind::Ait2fls,
                RunOptions::default(),
                &mut |_| {},
            )
            .expect("run")
        });
    });
}

criterion_group!(benches, step);
criterion_main!(benches);
