//! Per-message cost of our layer without thread wake-ups: publish + receive in one thread.
//! `typed/*` goes through Bus/Publisher/Subscriber (encode, CRC, trait objects, E2E checks);
//! `raw/iceoryx2` is iceoryx2 alone (ipc service, same payload length).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use iceoryx2::prelude::*;
use sbw_bus::{Bus, BusConfig, TransportKind, WaitStrategy};
use sbw_schemas::{SensorSample, Signal, Topic};

fn sample() -> SensorSample {
    SensorSample {
        steering_angle: 0.1,
        motor_angle: Some(1.0),
        motor_velocity: Some(2.0),
        ..Default::default()
    }
}

fn typed(c: &mut Criterion, kind: TransportKind) {
    let mut config = BusConfig {
        transport: kind,
        wait: WaitStrategy::Spin,
        ..BusConfig::default()
    };
    let rig = format!("cb{}x{}", std::process::id(), kind.as_str());
    config.inproc.domain = rig.clone();
    let bus = Bus::new(&config, 1).expect("bus");
    let topic = Topic::new(&rig, Signal::Sensor).expect("topic");
    let mut sub = bus.subscriber::<SensorSample>(&topic).expect("subscriber");
    let mut publ = bus.publisher::<SensorSample>(&topic).expect("publisher");
    let s = sample();
    c.bench_function(&format!("typed/{}/publish+try_recv", kind.as_str()), |b| {
        b.iter(|| {
            publ.publish(black_box(&s), 0).expect("publish");
            black_box(sub.try_recv().expect("receive").expect("a sample"))
        })
    });
}

fn raw_iceoryx2<S: iceoryx2::service::Service>(c: &mut Criterion, label: &str) {
    let node = NodeBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<S>()
        .expect("node");
    let name = ServiceName::new(&format!("sbwcb/{}/{label}", std::process::id())).expect("name");
    let service = node
        .service_builder(&name)
        .publish_subscribe::<[u8]>()
        .open_or_create()
        .expect("service");
    let publisher = service
        .publisher_builder()
        .initial_max_slice_len(59)
        .create()
        .expect("publisher");
    let subscriber = service.subscriber_builder().create().expect("subscriber");
    let events = node
        .service_builder(&name)
        .event()
        .open_or_create()
        .expect("event service");
    let notifier = events.notifier_builder().create().expect("notifier");
    let data = [0x5au8; 59];
    let mut buf = [0u8; 256];
    c.bench_function(&format!("raw/{label}/send+receive"), |b| {
        b.iter(|| {
            let s = publisher.loan_slice_uninit(data.len()).expect("loan");
            s.write_from_slice(black_box(&data)).send().expect("send");
            let r = subscriber.receive().expect("receive").expect("a sample");
            buf[..r.payload().len()].copy_from_slice(r.payload());
            black_box(buf[0])
        })
    });
    c.bench_function(&format!("raw/{label}/notify_without_listener"), |b| {
        b.iter(|| black_box(notifier.notify().expect("notify")))
    });
}

fn benches(c: &mut Criterion) {
    typed(c, TransportKind::Inproc);
    typed(c, TransportKind::Iceoryx2);
    raw_iceoryx2::<ipc::Service>(c, "iceoryx2");
    raw_iceoryx2::<ipc_threadsafe::Service>(c, "iceoryx2_threadsafe");
}

criterion_group!(group, benches);
criterion_main!(group);
