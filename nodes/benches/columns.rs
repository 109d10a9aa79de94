//! The recorder's writer side: rows of the 10 kHz topics into column batches (1000 rows a
//! batch, as `deploy/nodes/recorder.toml`), the part of the recording's cost per frame that is
//! ours (zstd and the file come after it).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use sbw_nodes::recorder::columns::{BatchBuilder, Pushed};
use sbw_nodes::recorder::proto::RecordHeader;
use sbw_schemas::{ControllerTelemetry, SensorSample, SensorStatus, Theta};

const ROWS: u32 = 1000;

fn header(k: u32) -> RecordHeader {
    RecordHeader {
        source: 1,
        sequence: k,
        sim_time_ns: u64::from(k) * 100_000,
        mono_time_ns: 5_000_000_000 + u64::from(k) * 2_731,
    }
}

fn sensor(k: u32) -> SensorSample {
    SensorSample {
        steering_angle: (f64::from(k) * 1e-4).sin(),
        motor_angle: Some(f64::from(k) * 1e-3),
        motor_velocity: None,
        status: SensorStatus::Ok,
        friction_torque: Some(-0.25),
    }
}

fn telemetry(k: u32) -> ControllerTelemetry {
    let theta: Vec<f64> = (0..15).map(|i| f64::from(k + i) * 1e-3).collect();
    ControllerTelemetry {
        answers: k,
        e: 1e-3,
        e_hat: [1e-3, -2e-3],
        tau_sm: f64::from(k),
        theta: Theta::from_slice(&theta).unwrap_or(Theta::EMPTY),
        ..ControllerTelemetry::default()
    }
}

/// `ROWS` rows pushed and the batch taken, per row.
fn batch_of<M: serde::Serialize>(rows: &[(RecordHeader, M)], b: &mut BatchBuilder) -> usize {
    for (h, m) in rows {
        let pushed = b.push(black_box(h), black_box(m));
        assert!(matches!(pushed, Ok(Pushed::Added)));
    }
    b.take().map_or(0, |batch| batch.columns.len())
}

fn bench(c: &mut Criterion) {
    let sensors: Vec<_> = (0..ROWS).map(|k| (header(k), sensor(k))).collect();
    let tel: Vec<_> = (0..ROWS).map(|k| (header(k), telemetry(k))).collect();
    let mut b = BatchBuilder::default();
    c.bench_function("columns/sensor_batch_1000", |bench| {
        bench.iter(|| batch_of(&sensors, &mut b))
    });
    c.bench_function("columns/telemetry_batch_1000", |bench| {
        bench.iter(|| batch_of(&tel, &mut b))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
