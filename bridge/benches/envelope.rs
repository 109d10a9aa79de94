//! Cost of one safety-envelope period and one Kalman step (the bridge's per-period pure work).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use sbw_bridge::{AngleFilter, KalmanConfig, SafetyConfig, SafetyEnvelope};
use sbw_schemas::{ActuatorCommand, CommandMode, ControlCommand};

fn bench(c: &mut Criterion) {
    let mut env = SafetyEnvelope::new(SafetyConfig::default()).expect("defaults are valid");
    env.on_control(ControlCommand::Enable, 0);
    let mut k: u32 = 0;
    let mut now: u64 = 0;
    c.bench_function("envelope_command_and_step", |b| {
        b.iter(|| {
            k = k.wrapping_add(1);
            now += 1_000_000;
            let cmd = ActuatorCommand {
                torque: black_box(((k % 200) as f64 - 100.0) * 3.0),
                mode: CommandMode::Run,
                answers: k,
            };
            let _ = env.on_command(&cmd, k, now);
            black_box(env.step(now, Some(black_box(0.1))))
        })
    });
    let mut f = AngleFilter::new(KalmanConfig::default()).expect("defaults are valid");
    c.bench_function("kalman_step", |b| {
        b.iter(|| black_box(f.step(black_box(0.1))))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
