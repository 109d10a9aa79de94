//! The typed API over the in-process backend: classification, counting, waiting, determinism.

mod common;

use std::time::{Duration, Instant};

use proptest::prelude::*;
use sbw_bus::{Bus, BusConfig, BusError, InprocTransport, WaitStrategy};
use sbw_schemas::{
    ActuatorCommand, CommandMode, E2eStatus, FrameMeta, HEADER_LEN, NodeStatus, SensorSample,
    Signal, Topic,
};

fn bus(node: u32, domain: &str) -> Bus {
    let mut c = BusConfig::default();
    c.inproc.domain = domain.to_owned();
    Bus::new(&c, node).unwrap()
}

fn sensor(rig: &str) -> Topic {
    Topic::new(rig, Signal::Sensor).unwrap()
}

fn later() -> Instant {
    Instant::now() + Duration::from_secs(5)
}

#[test]
fn typed_ports_refuse_topics_of_another_signal() {
    let b = bus(1, &common::unique_rig());
    let cmd = Topic::new("r", Signal::Command).unwrap();
    assert!(matches!(
        b.publisher::<SensorSample>(&cmd),
        Err(BusError::SignalMismatch { .. })
    ));
    let e = b.subscriber::<NodeStatus>(&cmd).unwrap_err().to_string();
    assert!(e.contains("sbw/r/command") && e.contains("status"), "{e}");
}

#[test]
fn only_ok_messages_come_out_and_the_rest_is_counted() {
    let d = common::unique_rig();
    let (a, b) = (bus(1, &d), bus(2, &d));
    let t = sensor("r");
    let mut sub = b.subscriber::<SensorSample>(&t).unwrap();
    let mut p = a.publisher::<SensorSample>(&t).unwrap();
    let mut raw = a.raw_publisher(&t).unwrap();
    let s = SensorSample {
        steering_angle: 0.25,
        ..Default::default()
    };
    let meta = FrameMeta {
        source: 1,
        sequence: 0,
        sim_time_ns: 7,
        mono_time_ns: 1,
    };
    p.publish_with_meta(&s, &meta).unwrap(); // OK
    p.publish_with_meta(&s, &meta).unwrap(); // REPEATED
    raw.publish(b"garbage that is not a frame at all").unwrap(); // CORRUPT
    let mut buf = [0u8; sbw_schemas::MAX_FRAME_LEN];
    let n = sbw_schemas::encode(
        &s,
        &FrameMeta {
            sequence: 3,
            ..meta
        },
        &mut buf,
    )
    .unwrap();
    buf[HEADER_LEN] ^= 0x01; // bit flip in the body
    raw.publish(&buf[..n]).unwrap(); // CORRUPT
    buf[HEADER_LEN] ^= 0x01;
    buf[0] = 9; // another schema version, CRC fixed up
    let crc = sbw_schemas::frame_crc(&buf[..HEADER_LEN], &buf[HEADER_LEN..n]);
    buf[28..32].copy_from_slice(&crc.to_le_bytes());
    raw.publish(&buf[..n]).unwrap(); // WRONG_VERSION
    let cmd_frame = {
        let mut f = [0u8; 64];
        let k = sbw_schemas::encode(&ActuatorCommand::default(), &meta, &mut f).unwrap();
        f[..k].to_vec()
    };
    raw.publish(&cmd_frame).unwrap(); // CORRUPT (data id of another topic)
    p.publish_with_meta(
        &s,
        &FrameMeta {
            sequence: 5,
            ..meta
        },
    )
    .unwrap(); // OK, 4 lost

    let first = sub.try_recv().unwrap().unwrap();
    assert_eq!(first.message, s);
    assert_eq!((first.header.sequence, first.header.sim_time_ns), (0, 7));
    let second = sub.try_recv().unwrap().unwrap();
    assert_eq!((second.header.sequence, second.lost), (5, 4));
    assert!(sub.try_recv().unwrap().is_none());
    let c = sub.counters();
    assert_eq!(
        (c.ok, c.repeated, c.corrupt, c.wrong_version, c.lost),
        (2, 1, 3, 1, 4)
    );
}

#[test]
fn checked_receive_hands_out_every_verdict() {
    let d = common::unique_rig();
    let b = bus(1, &d);
    let t = sensor("r");
    let mut sub = b.subscriber::<SensorSample>(&t).unwrap();
    let mut p = b.publisher::<SensorSample>(&t).unwrap();
    let meta = FrameMeta::default();
    p.publish_with_meta(&SensorSample::default(), &meta)
        .unwrap();
    p.publish_with_meta(&SensorSample::default(), &meta)
        .unwrap();
    let v: Vec<_> = std::iter::from_fn(|| sub.try_recv_checked().unwrap())
        .map(|c| c.status)
        .collect();
    assert_eq!(v, [E2eStatus::Ok, E2eStatus::Repeated]);
}

#[test]
fn recv_deadline_times_out_for_every_wait_strategy() {
    let d = common::unique_rig();
    let b = bus(1, &d);
    for w in [
        WaitStrategy::Block,
        WaitStrategy::Spin,
        WaitStrategy::SpinThenBlock { spins: 10 },
    ] {
        let mut sub = b.subscriber_with::<SensorSample>(&sensor("r"), w).unwrap();
        let deadline = Instant::now() + Duration::from_millis(10);
        assert!(sub.recv_deadline(deadline).unwrap().is_none());
        assert!(Instant::now() >= deadline);
        assert_eq!(sub.wait_strategy(), w);
    }
}

#[test]
fn publisher_counts_and_sequences() {
    let d = common::unique_rig();
    let b = bus(7, &d);
    let t = sensor("r");
    let mut sub = b.subscriber::<SensorSample>(&t).unwrap();
    let mut p = b.publisher::<SensorSample>(&t).unwrap();
    assert!(p.wait_for_subscribers(later()).unwrap());
    for i in 0..5u32 {
        assert_eq!(p.publish(&SensorSample::default(), 0).unwrap(), i);
    }
    assert_eq!((p.published(), p.next_sequence()), (5, 5));
    let r = sub.recv_deadline(later()).unwrap().unwrap();
    assert_eq!(r.header.source, 7);
    assert!(r.header.mono_time_ns > 0);
}

#[test]
fn overflow_drops_the_oldest_and_the_gap_is_counted() {
    let d = common::unique_rig();
    let mut c = BusConfig {
        queue_depth: 4,
        ..BusConfig::default()
    };
    c.inproc.domain = d;
    let b = Bus::new(&c, 1).unwrap();
    let t = sensor("r");
    let mut sub = b.subscriber::<SensorSample>(&t).unwrap();
    let mut p = b.publisher::<SensorSample>(&t).unwrap();
    p.publish(&SensorSample::default(), 0).unwrap();
    assert!(sub.try_recv().unwrap().is_some());
    for _ in 0..10 {
        p.publish(&SensorSample::default(), 0).unwrap();
    }
    let got: Vec<_> = std::iter::from_fn(|| sub.try_recv().unwrap()).collect();
    assert_eq!(got.len(), 4);
    assert_eq!(got[0].header.sequence, 7);
    assert_eq!(got[0].lost, 6);
    assert_eq!(sub.counters().lost, 6);
}

/// Lockstep over the in-process bus is deterministic: two runs give bit-identical commands.
#[test]
fn lockstep_over_inproc_is_deterministic() {
    fn run() -> Vec<u64> {
        let d = common::unique_rig();
        let (plant, ctl) = (bus(1, &d), bus(2, &d));
        let (ts, tc) = (sensor("r"), Topic::new("r", Signal::Command).unwrap());
        let mut s_pub = plant.publisher::<SensorSample>(&ts).unwrap();
        let mut c_sub = plant.subscriber::<ActuatorCommand>(&tc).unwrap();
        let mut s_sub = ctl.subscriber::<SensorSample>(&ts).unwrap();
        let mut c_pub = ctl.publisher::<ActuatorCommand>(&tc).unwrap();
        let (mut x, mut v, mut out) = (0.1f64, 0.0f64, Vec::new());
        for k in 0..1000u64 {
            let seq = s_pub
                .publish(
                    &SensorSample {
                        steering_angle: x,
                        ..Default::default()
                    },
                    k * 100_000,
                )
                .unwrap();
            let s = s_sub.try_recv().unwrap().unwrap();
            let u = -40.0 * s.message.steering_angle - 5.0 * v;
            c_pub
                .publish(
                    &ActuatorCommand {
                        torque: u,
                        mode: CommandMode::Run,
                        answers: s.header.sequence,
                    },
                    s.header.sim_time_ns,
                )
                .unwrap();
            let c = c_sub.try_recv().unwrap().unwrap();
            assert_eq!(c.message.answers, seq);
            v += 1e-3 * c.message.torque;
            x += 1e-3 * v;
            out.push(c.message.torque.to_bits());
        }
        out
    }
    assert_eq!(run(), run());
}

#[test]
fn inproc_transport_can_be_handed_in() {
    let t = std::sync::Arc::new(InprocTransport::isolated());
    let b = Bus::with_transport(t.clone(), &BusConfig::default(), 1).unwrap();
    let other = Bus::with_transport(t, &BusConfig::default(), 2).unwrap();
    let mut sub = other.subscriber::<SensorSample>(&sensor("x")).unwrap();
    b.publisher::<SensorSample>(&sensor("x"))
        .unwrap()
        .publish(&SensorSample::default(), 0)
        .unwrap();
    assert_eq!(sub.try_recv().unwrap().unwrap().header.source, 1);
    assert_eq!(b.transport().name(), "inproc");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 128, ..ProptestConfig::default() })]

    /// Garbage published on every topic never panics a subscriber, never comes out of
    /// `try_recv`, and is counted as rejected; good frames around it still come through.
    #[test]
    fn garbage_on_every_topic_is_rejected(junk in prop::collection::vec(prop::collection::vec(any::<u8>(), 0..256), 1..20)) {
        let d = common::unique_rig();
        let b = bus(1, &d);
        let rig = "g";
        macro_rules! check {
            ($t:ty, $topic:expr) => {{
                let topic = $topic;
                let mut sub = b.subscriber::<$t>(&topic).unwrap();
                let mut raw = b.raw_publisher(&topic).unwrap();
                let mut good = b.publisher::<$t>(&topic).unwrap();
                for j in &junk {
                    raw.publish(j).unwrap();
                }
                good.publish(&<$t>::default(), 0).unwrap();
                let mut n = 0;
                while let Some(r) = sub.try_recv().unwrap() {
                    prop_assert_eq!(r.header.source, 1);
                    n += 1;
                }
                prop_assert_eq!(n, 1);
                prop_assert_eq!(sub.counters().rejected(), junk.len() as u64);
            }};
        }
        check!(SensorSample, Topic::new(rig, Signal::Sensor).unwrap());
        check!(ActuatorCommand, Topic::new(rig, Signal::Command).unwrap());
        check!(sbw_schemas::ReferenceSample, Topic::new(rig, Signal::Reference).unwrap());
        check!(sbw_schemas::ControllerTelemetry, Topic::new(rig, Signal::Telemetry).unwrap());
        check!(sbw_schemas::Control, Topic::new(rig, Signal::Control).unwrap());
        check!(NodeStatus, Topic::status(rig, "n").unwrap());
    }
}
