//! Two OS processes over real iceoryx2 and real Zenoh: this test process and `sbw-bus-peer`.
//!
//! Unique rig names per test (pid + counter + random), free loopback ports per Zenoh test,
//! multicast scouting off, every child killed by a guard even when an assertion fails, and the
//! iceoryx2 services of each test checked to be gone at its end.

mod common;

use std::time::{Duration, Instant};

use common::{ChildGuard, free_port, peer, unique_rig, write_config};
use sbw_bus::{Bus, BusConfig, TransportKind, WaitStrategy, ZenohConfig};
use sbw_schemas::{
    ActuatorCommand, Control, ControlCommand, FrameMeta, NodeState, NodeStatus, SensorSample,
    Signal, Topic,
};

const LONG: Duration = Duration::from_secs(30);

fn soon(d: Duration) -> Instant {
    Instant::now() + d
}

fn topics(rig: &str) -> [Topic; 4] {
    [
        Topic::new(rig, Signal::Sensor).unwrap(),
        Topic::new(rig, Signal::Command).unwrap(),
        Topic::new(rig, Signal::Control).unwrap(),
        Topic::status(rig, "peer").unwrap(),
    ]
}

/// Lockstep loop with the echo peer, then faults, then stop; returns the peer's final status.
fn closed_loop(parent: &BusConfig, child: &BusConfig, rig: &str, steps: u32) -> NodeStatus {
    let dir = tempfile::tempdir().unwrap();
    let path = write_config(dir.path(), "peer.toml", child);
    let bus = Bus::new(parent, 1).unwrap();
    let [t_sensor, t_command, t_control, t_status] = topics(rig);
    let mut status = bus.subscriber::<NodeStatus>(&t_status).unwrap();
    let mut commands = bus.subscriber::<ActuatorCommand>(&t_command).unwrap();
    let mut sensor = bus.publisher::<SensorSample>(&t_sensor).unwrap();
    let mut control = bus.publisher::<Control>(&t_control).unwrap();
    let mut garbage = bus.raw_publisher(&t_sensor).unwrap();

    let mut child = ChildGuard::spawn(&mut peer(&path, rig, "echo"));
    let ready = status
        .recv_deadline(soon(LONG))
        .unwrap()
        .expect("peer announces itself");
    assert_eq!(ready.message.state, NodeState::Ready);
    assert_eq!(ready.header.source, 2);
    assert!(sensor.wait_for_subscribers(soon(LONG)).unwrap());
    assert!(control.wait_for_subscribers(soon(LONG)).unwrap());

    let mut last = (SensorSample::default(), FrameMeta::default());
    for k in 0..steps {
        let s = SensorSample {
            steering_angle: f64::from(k) * 1e-3,
            motor_angle: Some(f64::from(k)),
            ..Default::default()
        };
        // Explicit header, so that the last frame can be duplicated byte for byte below.
        let meta = FrameMeta {
            source: 1,
            sequence: sensor.next_sequence(),
            sim_time_ns: u64::from(k) * 100_000,
            mono_time_ns: sbw_bus::monotonic_ns(),
        };
        let seq = sensor.publish_with_meta(&s, &meta).unwrap();
        let c = commands
            .recv_deadline(soon(LONG))
            .unwrap()
            .unwrap_or_else(|| panic!("no command answering sample {seq}"));
        assert_eq!(c.message.answers, seq);
        assert_eq!(c.message.torque, 2.0 * s.steering_angle);
        assert_eq!(c.header.sim_time_ns, u64::from(k) * 100_000);
        last = (s, meta);
    }

    // A duplicate (REPEATED), garbage and a truncated frame (CORRUPT): none may be answered.
    sensor.publish_with_meta(&last.0, &last.1).unwrap();
    garbage.publish(&[0xde, 0xad, 0xbe, 0xef]).unwrap();
    garbage.publish(&[0u8; 40]).unwrap();
    // Then the loop goes on.
    let s = SensorSample {
        steering_angle: 0.5,
        ..Default::default()
    };
    let seq = sensor.publish(&s, 0).unwrap();
    assert_eq!(seq, last.1.sequence.wrapping_add(1));
    let c = commands
        .recv_deadline(soon(LONG))
        .unwrap()
        .expect("answer after faults");
    assert_eq!((c.message.answers, c.message.torque), (seq, 1.0));

    control
        .publish(
            &Control {
                command: ControlCommand::Stop,
                target: None,
            },
            0,
        )
        .unwrap();
    let fin = status
        .recv_deadline(soon(LONG))
        .unwrap()
        .expect("final status");
    assert_eq!(fin.message.state, NodeState::Stopped);
    let exit = child.wait_timeout(LONG).expect("peer exits after Stop");
    assert!(exit.success(), "peer exit status {exit:?}");
    assert!(
        commands.try_recv().unwrap().is_none(),
        "no answer to a rejected frame"
    );
    assert_eq!(commands.counters().ok, u64::from(steps) + 1);
    assert_eq!(commands.counters().rejected(), 0);
    fin.message
}

fn assert_iceoryx2_services_gone(rig: &str) {
    for t in topics(rig) {
        assert!(
            !sbw_bus::service_exists(&t).unwrap(),
            "iceoryx2 service {t} left behind"
        );
    }
}

fn iceoryx2_config(wait: WaitStrategy) -> BusConfig {
    BusConfig {
        transport: TransportKind::Iceoryx2,
        wait,
        ..BusConfig::default()
    }
}

#[test]
fn iceoryx2_closed_loop_between_two_processes() {
    let rig = unique_rig();
    let c = iceoryx2_config(WaitStrategy::Block);
    let fin = closed_loop(&c, &c, &rig, 300);
    assert_eq!(fin.e2e.ok, 301);
    assert_eq!(fin.e2e.repeated, 1);
    assert_eq!(fin.e2e.corrupt, 2);
    assert_eq!(fin.e2e.lost, 0);
    assert_eq!(fin.published, 301);
    assert_iceoryx2_services_gone(&rig);
}

#[test]
fn iceoryx2_closed_loop_spinning_child() {
    // The child spins (no event listener), the parent blocks: publishers must still wake the
    // parent, and the spinning child must still see every sample.
    let rig = unique_rig();
    let fin = closed_loop(
        &iceoryx2_config(WaitStrategy::Block),
        &iceoryx2_config(WaitStrategy::SpinThenBlock { spins: 100 }),
        &rig,
        100,
    );
    assert_eq!((fin.e2e.ok, fin.e2e.repeated, fin.e2e.corrupt), (101, 1, 2));
    assert_iceoryx2_services_gone(&rig);
}

fn zenoh_pair() -> (BusConfig, BusConfig) {
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let parent = BusConfig {
        transport: TransportKind::Zenoh,
        zenoh: ZenohConfig {
            listen: vec![ep.clone()],
            multicast_scouting: false,
            ..ZenohConfig::default()
        },
        ..BusConfig::default()
    };
    let child = BusConfig {
        zenoh: ZenohConfig {
            connect: vec![ep],
            multicast_scouting: false,
            ..ZenohConfig::default()
        },
        ..parent.clone()
    };
    (parent, child)
}

#[test]
fn zenoh_closed_loop_between_two_processes() {
    let rig = unique_rig();
    let (parent, child) = zenoh_pair();
    let fin = closed_loop(&parent, &child, &rig, 300);
    assert_eq!(fin.e2e.ok, 301);
    assert_eq!(fin.e2e.repeated, 1);
    assert_eq!(fin.e2e.corrupt, 2);
    assert_eq!(fin.e2e.lost, 0);
}

#[test]
fn iceoryx2_killed_peer_is_cleaned_up_and_a_restart_works() {
    let rig = unique_rig();
    let c = iceoryx2_config(WaitStrategy::Block);
    let dir = tempfile::tempdir().unwrap();
    let path = write_config(dir.path(), "peer.toml", &c);
    let [t_sensor, t_command, t_control, t_status] = topics(&rig);
    {
        let bus = Bus::new(&c, 1).unwrap();
        let mut status = bus.subscriber::<NodeStatus>(&t_status).unwrap();
        let mut hung = ChildGuard::spawn(&mut peer(&path, &rig, "hang"));
        let ready = status.recv_deadline(soon(LONG)).unwrap().expect("ready");
        assert_eq!(ready.message.state, NodeState::Ready);
        hung.kill(); // SIGKILL: the child's iceoryx2 node is now dead, its resources stale.

        // A restarted peer cleans the dead node at start-up and serves the same services.
        let mut commands = bus.subscriber::<ActuatorCommand>(&t_command).unwrap();
        let mut sensor = bus.publisher::<SensorSample>(&t_sensor).unwrap();
        let mut control = bus.publisher::<Control>(&t_control).unwrap();
        let mut again = ChildGuard::spawn(&mut peer(&path, &rig, "echo"));
        let ready = status
            .recv_deadline(soon(LONG))
            .unwrap()
            .expect("ready again");
        assert_eq!(ready.message.state, NodeState::Ready);
        assert!(sensor.wait_for_subscribers(soon(LONG)).unwrap());
        for k in 0..20 {
            let seq = sensor
                .publish(
                    &SensorSample {
                        steering_angle: f64::from(k),
                        ..Default::default()
                    },
                    0,
                )
                .unwrap();
            let c = commands.recv_deadline(soon(LONG)).unwrap().expect("answer");
            assert_eq!(c.message.answers, seq);
        }
        control
            .publish(
                &Control {
                    command: ControlCommand::Stop,
                    target: None,
                },
                0,
            )
            .unwrap();
        assert!(again.wait_timeout(LONG).expect("exits").success());
    }
    // Whatever a dead process left is removed by the cleanup API (the restarted peer may
    // already have done it).
    let _ = sbw_bus::cleanup_dead_nodes().unwrap();
    assert_iceoryx2_services_gone(&rig);
}

#[test]
fn zenoh_client_mode_closed_loop() {
    // The child runs in client mode against the parent's listening peer (no router binary is
    // needed for the test; against a router the configuration is the same).
    let rig = unique_rig();
    let (parent, mut child) = zenoh_pair();
    child.zenoh.mode = sbw_bus::ZenohMode::Client;
    let fin = closed_loop(&parent, &child, &rig, 50);
    assert_eq!((fin.e2e.ok, fin.e2e.repeated, fin.e2e.corrupt), (51, 1, 2));
}
