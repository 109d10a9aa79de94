//! Encode and decode of a SensorSample frame (the hot path of every control period).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use sbw_schemas::{
    E2eChecker, E2eConfig, FrameMeta, MAX_FRAME_LEN, SensorSample, SensorStatus, Signal, decode,
    encode,
};

fn sample() -> SensorSample {
    SensorSample {
        steering_angle: 0.123_456,
        motor_angle: Some(2.5),
        motor_velocity: Some(-0.75),
        status: SensorStatus::Ok,
        friction_torque: None,
    }
}

fn bench(c: &mut Criterion) {
    let s = sample();
    let mut buf = [0u8; MAX_FRAME_LEN];
    let mut meta = FrameMeta {
        source: 1,
        sequence: 0,
        sim_time_ns: 100_000,
        mono_time_ns: 1_000_000_000,
    };
    c.bench_function("sensor_sample/encode", |b| {
        b.iter(|| {
            meta.sequence = meta.sequence.wrapping_add(1);
            encode(black_box(&s), black_box(&meta), black_box(&mut buf)).unwrap()
        })
    });
    let n = encode(&s, &meta, &mut buf).unwrap();
    let frame = buf[..n].to_vec();
    // The parts: the CRC over the frame and the postcard body alone.
    c.bench_function("sensor_sample/crc", |b| {
        b.iter(|| sbw_schemas::frame_crc(black_box(&frame[..32]), black_box(&frame[32..])))
    });
    let mut body = [0u8; 64];
    c.bench_function("sensor_sample/postcard_body", |b| {
        b.iter(|| postcard::to_slice(black_box(&s), &mut body).unwrap().len())
    });
    c.bench_function("sensor_sample/decode", |b| {
        b.iter(|| decode::<SensorSample>(black_box(&frame)).unwrap())
    });
    // Decode plus the stateful sequence check, as a subscriber does it.
    let mut frames: Vec<Vec<u8>> = Vec::new();
    for seq in 0..1024u32 {
        let m = FrameMeta {
            sequence: seq,
            ..meta
        };
        let n = encode(&s, &m, &mut buf).unwrap();
        frames.push(buf[..n].to_vec());
    }
    let mut checker = E2eChecker::new(Signal::Sensor, E2eConfig::default());
    let mut i = 0usize;
    c.bench_function("sensor_sample/check", |b| {
        b.iter(|| {
            i = (i + 1) % frames.len();
            if i == 0 {
                checker.reset_sources();
            }
            checker
                .check::<SensorSample>(black_box(&frames[i]), 0)
                .status
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
