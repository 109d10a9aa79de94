//! Ports outlive the Bus they were made from, on every backend (a node may drop its Bus and keep
//! its ports; Zenoh would otherwise close the session with its last handle).

mod common;

use std::time::{Duration, Instant};

use sbw_bus::{Bus, BusConfig, TransportKind, ZenohConfig};
use sbw_schemas::{SensorSample, Signal, Topic};

fn pair(kind: TransportKind) -> (BusConfig, BusConfig) {
    let mut a = BusConfig {
        transport: kind,
        ..BusConfig::default()
    };
    a.inproc.domain = common::unique_rig();
    let mut b = a.clone();
    if kind == TransportKind::Zenoh {
        let ep = format!("tcp/127.0.0.1:{}", common::free_port());
        a.zenoh = ZenohConfig {
            listen: vec![ep.clone()],
            ..ZenohConfig::default()
        };
        b.zenoh = ZenohConfig {
            connect: vec![ep],
            ..ZenohConfig::default()
        };
    }
    (a, b)
}

#[test]
fn ports_outlive_their_bus() {
    for kind in TransportKind::ALL {
        let (ca, cb) = pair(kind);
        let topic = Topic::new(&common::unique_rig(), Signal::Sensor).unwrap();
        let (mut publ, mut sub) = {
            let a = Bus::new(&ca, 1).unwrap();
            let b = Bus::new(&cb, 2).unwrap();
            (
                a.publisher::<SensorSample>(&topic).unwrap(),
                b.subscriber::<SensorSample>(&topic).unwrap(),
            )
        }; // both buses dropped here
        let deadline = Instant::now() + Duration::from_secs(20);
        assert!(
            publ.wait_for_subscribers(deadline).unwrap(),
            "{kind}: no subscriber"
        );
        let mut got = None;
        while got.is_none() && Instant::now() < deadline {
            publ.publish(&SensorSample::default(), 0).unwrap();
            got = sub
                .recv_deadline(Instant::now() + Duration::from_millis(100))
                .unwrap();
        }
        assert_eq!(got.map(|r| r.header.source), Some(1), "{kind}");
    }
}
