//! One control step of NASTSM (both readings) and PID, one Kalman update, one reference sample
//! and one metrics update. `cargo bench -p sbw-controller --bench baselines`.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use sbw_controller::kalman::ScalarKalman;
use sbw_controller::metrics::{MetricsConfig, WindowedMetrics};
use sbw_controller::nastsm::{Nastsm, NastsmConfig, NastsmReading};
use sbw_controller::pid::{Pid, PidConfig};
use sbw_controller::reference::{ReferenceConfig, ReferenceGenerator, ReferencePreset};
use sbw_controller::{ControlInput, Controller};

/// Steps `ctrl` along 0.3 sin(0.4 t) with a slightly perturbed angle so that sign(S) and the
/// integrators keep changing; the time index wraps so the inputs stay realistic.
fn bench_controller(c: &mut Criterion, name: &str, mut ctrl: impl Controller) {
    let reference = ReferenceGenerator::new(&ReferenceConfig::default()).unwrap();
    let ts = ctrl.period();
    let mut k: u32 = 0;
    c.bench_function(name, |b| {
        b.iter(|| {
            k = (k + 1) % 1_000_000;
            let t = f64::from(k) * ts;
            let r = reference.sample(t);
            let input = ControlInput {
                t,
                delta: r.delta_d + 1e-3 * (t * 37.0).sin(),
                reference: r,
                rate: None,
                friction_torque: Some(10.0),
            };
            black_box(ctrl.step(black_box(&input)))
        });
    });
}

fn controllers(c: &mut Criterion) {
    bench_controller(
        c,
        "nastsm_literal_step",
        Nastsm::new(NastsmConfig::default()).unwrap(),
    );
    bench_controller(
        c,
        "nastsm_completed_step",
        Nastsm::new(NastsmConfig {
            reading: NastsmReading::Completed,
            ..NastsmConfig::default()
        })
        .unwrap(),
    );
    bench_controller(c, "pid_step", Pid::new(PidConfig::default()).unwrap());
}

fn filters_references_metrics(c: &mut Criterion) {
    let mut kalman = ScalarKalman::section6();
    let mut z = 0.0f64;
    c.bench_function("kalman_update", |b| {
        b.iter(|| {
            z += 1e-4;
            black_box(kalman.update(black_box(z.sin()), 0.0))
        });
    });
    let steps = ReferenceGenerator::new(&ReferenceConfig::Preset {
        name: ReferencePreset::Table6Steps,
    })
    .unwrap();
    let mut t = 0.0f64;
    c.bench_function("reference_steps_sample", |b| {
        b.iter(|| {
            t = (t + 0.37) % 360.0;
            black_box(steps.sample(black_box(t)))
        });
    });
    let mut m = WindowedMetrics::new(&MetricsConfig {
        sample_interval_s: None,
        ..MetricsConfig::default()
    })
    .unwrap();
    let mut tm = 0.0f64;
    c.bench_function("windowed_metrics_push", |b| {
        b.iter(|| {
            tm = (tm + 1e-3) % 180.0;
            black_box(m.push(black_box(tm), 1e-3))
        });
    });
}

criterion_group!(benches, controllers, filters_references_metrics);
criterion_main!(benches);
