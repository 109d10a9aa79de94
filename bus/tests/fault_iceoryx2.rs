//! The fault layer over a real transport: iceoryx2 shared memory, publisher and subscriber in
//! this process (the peer binary of the multi-process tests has no fault layer yet, so the
//! two-process case is left to `sbw faults`). Publisher-side drops and value faults,
//! subscriber-side delays released by the blocking receive path.

mod common;

use std::sync::Arc;
use std::time::{Duration, Instant};

use sbw_bus::{
    ApplySide, Bus, BusConfig, FaultPlan, FaultTransport, TransportKind, build_transport,
};
use sbw_schemas::{SensorSample, Signal, Topic};

#[test]
fn faults_over_iceoryx2() {
    let config = BusConfig {
        transport: TransportKind::Iceoryx2,
        queue_depth: 64,
        ..BusConfig::default()
    };
    let rig = common::unique_rig();
    let topic = Topic::new(&rig, Signal::Sensor).unwrap();
    let reference = Topic::new(&rig, Signal::Reference).unwrap();
    let plan = FaultPlan::from_toml(&format!(
        r#"seed = 5
[[topic]]
match = "{topic}"
fault = [
  {{ kind = "drop", probability = 0.2 }},
  {{ kind = "bias", offset = 0.5 }},
]
[[topic]]
match = "reference"
apply = "subscriber"
fault = [{{ kind = "delay", delay_ms = 30 }}]
"#
    ))
    .unwrap();
    let layer = FaultTransport::new(build_transport(&config).unwrap(), plan).unwrap();
    let handle = layer.handle();
    let bus = Bus::with_transport(Arc::new(layer), &config, 3).unwrap();
    let mut sub = bus.subscriber::<SensorSample>(&topic).unwrap();
    let mut publ = bus.publisher::<SensorSample>(&topic).unwrap();
    assert!(
        publ.wait_for_subscribers(Instant::now() + Duration::from_secs(5))
            .unwrap()
    );
    let n = 400u32;
    let mut got = 0u64;
    for k in 0..n {
        let s = SensorSample {
            steering_angle: f64::from(k),
            ..Default::default()
        };
        publ.publish(&s, 0).unwrap();
        // a dropped frame never comes: a short deadline, then the next one
        if let Some(r) = sub
            .recv_deadline(Instant::now() + Duration::from_millis(20))
            .unwrap()
        {
            assert_eq!(r.message.steering_angle, f64::from(k) + 0.5);
            got += 1;
        }
    }
    let c = handle.counts_for(&topic, ApplySide::Publisher);
    assert_eq!(c.frames_in, u64::from(n));
    assert_eq!(got + c.dropped, u64::from(n));
    assert_eq!(c.value_faulted, got);
    // 20 % of 400 = 80 ± 32 (4σ)
    assert!((48..=112).contains(&c.dropped), "{}", c.dropped);
    // every faulted value passed the E2E check; the drops are seen as counter gaps
    let e2e = sub.counters();
    assert_eq!((e2e.ok, e2e.rejected()), (got, 0));

    // subscriber-side delay: the blocking receive wakes up for the held frame
    let mut rsub = bus
        .subscriber::<sbw_schemas::ReferenceSample>(&reference)
        .unwrap();
    let mut rpub = bus
        .publisher::<sbw_schemas::ReferenceSample>(&reference)
        .unwrap();
    assert!(
        rpub.wait_for_subscribers(Instant::now() + Duration::from_secs(5))
            .unwrap()
    );
    let t0 = sbw_bus::monotonic_ns();
    rpub.publish(&sbw_schemas::ReferenceSample::default(), 0)
        .unwrap();
    let r = rsub
        .recv_deadline(Instant::now() + Duration::from_secs(10))
        .unwrap();
    assert!(r.is_some());
    assert!(sbw_bus::monotonic_ns() >= t0 + 30_000_000, "released early");
    assert_eq!(
        handle.counts_for(&reference, ApplySide::Subscriber).delayed,
        1
    );
}
