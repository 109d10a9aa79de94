//! Per-frame cost of the fault layer over inproc, raw ports, publish + receive in one thread:
//! the bare backend, the layer as a pass-through, and with faults active on each side.

use std::hint::black_box;
use std::sync::Arc;

use criterion::{Criterion, criterion_group, criterion_main};
use sbw_bus::{
    FaultPlan, FaultTransport, InprocTransport, PublisherOptions, RawPublisher, RawSubscriber,
    SubscriberOptions, Transport, WaitStrategy,
};
use sbw_schemas::{FrameMeta, MAX_FRAME_LEN, SensorSample, Signal, Topic, encode};

fn ports(t: &dyn Transport) -> (Box<dyn RawPublisher>, Box<dyn RawSubscriber>) {
    let topic = Topic::new("bench", Signal::Sensor).expect("topic");
    let sub = t
        .subscriber(
            &topic,
            &SubscriberOptions {
                max_message_len: 256,
                queue_depth: 64,
                wait: WaitStrategy::Spin,
                lossless: false,
            },
        )
        .expect("subscriber");
    let publ = t
        .publisher(
            &topic,
            &PublisherOptions {
                max_message_len: 256,
                control_path: true,
                never_block: false,
            },
        )
        .expect("publisher");
    (publ, sub)
}

fn layer(plan: &str) -> FaultTransport {
    FaultTransport::new(
        Arc::new(InprocTransport::isolated()),
        FaultPlan::from_toml(plan).expect("plan"),
    )
    .expect("layer")
}

const ACTIVE: &str = r#"seed = 1
[[topic]]
match = "sensor"
apply = "SIDE"
fault = [
  { kind = "drop", probability = 0.05 },
  { kind = "bias", offset = 0.01 },
  { kind = "corrupt", probability = 0.05, bits = 3 },
  { kind = "duplicate", probability = 0.05 },
]
"#;

fn bench(c: &mut Criterion) {
    let mut frame = [0u8; MAX_FRAME_LEN];
    let sample = SensorSample {
        steering_angle: 0.1,
        motor_angle: Some(1.0),
        motor_velocity: Some(2.0),
        ..Default::default()
    };
    let n = encode(&sample, &FrameMeta::default(), &mut frame).expect("encode");
    let frame = &frame[..n];
    let mut g = c.benchmark_group("fault");
    let cases: [(&str, Arc<dyn Transport>); 4] = [
        ("inproc", Arc::new(InprocTransport::isolated())),
        ("pass_through", Arc::new(layer("seed = 1"))),
        (
            "active_publisher",
            Arc::new(layer(&ACTIVE.replace("SIDE", "publisher"))),
        ),
        (
            "active_subscriber",
            Arc::new(layer(&ACTIVE.replace("SIDE", "subscriber"))),
        ),
    ];
    for (name, t) in cases {
        let (mut p, mut s) = ports(t.as_ref());
        let mut buf = [0u8; 256];
        g.bench_function(name, |b| {
            b.iter(|| {
                p.publish(black_box(frame)).expect("publish");
                while let Some(n) = s.try_recv(&mut buf).expect("recv") {
                    black_box(n);
                }
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
