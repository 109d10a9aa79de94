//! One AIT2FLSC / AT1FLSC control step (Section 5 preset), with each type reducer.
//! `cargo bench -p sbw-controller --bench ait2fls_step`.

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use sbw_controller::ait2fls::{Ait2fls, Ait2flsConfig};
use sbw_controller::fuzzy::TypeReducer;
use sbw_controller::{ControlInput, Controller, Reference};

/// Inputs along 0.3 sin(0.4 t) with a few mrad of error (the operating regime of Table 2):
/// 10 s at 10 kHz, computed before the measurement so that the bench times the step alone.
fn inputs(ts: f64) -> Vec<ControlInput> {
    (0..100_000u32)
        .map(|k| {
            let t = f64::from(k) * ts;
            let w = 0.4;
            let (s, co) = (w * t).sin_cos();
            ControlInput {
                t,
                delta: 0.3 * s + 3e-3 * (t * 2.3).sin(),
                reference: Reference {
                    delta_d: 0.3 * s,
                    delta_d_dot: 0.3 * w * co,
                    delta_d_ddot: -0.3 * w * w * s,
                },
                rate: None,
                friction_torque: None,
            }
        })
        .collect()
}

/// One step per iteration, walking the inputs in order (and round again).
fn bench(c: &mut Criterion, name: &str, config: Ait2flsConfig) {
    let ts = 1e-4;
    let mut ctrl = Ait2fls::new(config, ts).unwrap();
    let inputs = inputs(ts);
    let mut k = 0;
    c.bench_function(name, |b| {
        b.iter(|| {
            k = (k + 1) % inputs.len();
            black_box(ctrl.step(black_box(&inputs[k])).tau_sm)
        })
    });
}

fn steps(c: &mut Criterion) {
    bench(c, "ait2fls_step_km", Ait2flsConfig::section5());
    bench(
        c,
        "ait2fls_step_ekm",
        Ait2flsConfig {
            type_reducer: TypeReducer::EnhancedKarnikMendel,
            ..Ait2flsConfig::section5()
        },
    );
    bench(
        c,
        "ait2fls_step_eiasc",
        Ait2flsConfig {
            type_reducer: TypeReducer::Eiasc,
            ..Ait2flsConfig::section5()
        },
    );
    bench(
        c,
        "ait2fls_step_exhaustive",
        Ait2flsConfig {
            type_reducer: TypeReducer::Exhaustive,
            ..Ait2flsConfig::section5()
        },
    );
    bench(c, "at1fls_step", Ait2flsConfig::section5_at1fls());
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    targets = steps
}
criterion_main!(benches);
