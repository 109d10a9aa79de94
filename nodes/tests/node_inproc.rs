//! The bridge node end to end on the in-process bus: Start (with enable_on_start), a controller
//! answering every sample, the envelope between it and the emulated drive over Modbus TCP,
//! e-stop, Stop; and the watchdog when the controller falls silent.

use std::time::{Duration, Instant};

use sbw_bridge::emulator::{BenchModel, EmulatorHandle, EmulatorSettings};
use sbw_bridge::modbus::{Endpoint, ModbusConfig};
use sbw_bridge::regmap::RegisterMap;
use sbw_bridge::rig::RigConfig;
use sbw_bridge::{KalmanConfig, SafetyConfig};
use sbw_bus::{Bus, BusConfig};
use sbw_nodes::bridge::{BridgeNodeConfig, BridgeReport, run};
use sbw_runtime::{Sources, StartPolicy, StopFlag};
use sbw_schemas::{
    ActuatorCommand, CommandMode, Control, ControlCommand, NodeState, NodeStatus, SensorSample,
    Signal, Topic,
};

const MAP: &str = include_str!("../../deploy/bridge/bench-map.toml");

#[derive(Debug, Default)]
struct Mass {
    x: f64,
    v: f64,
}

impl BenchModel for Mass {
    fn step(&mut self, torque: f64, dt: f64) {
        let h = dt / 10.0;
        for _ in 0..10 {
            self.v += h * (torque - 20.0 * self.v);
            self.x += h * self.v;
        }
    }
    fn angle(&self) -> f64 {
        self.x
    }
}

fn setup(domain: &str) -> (EmulatorHandle, BridgeNodeConfig, RegisterMap, BusConfig) {
    let map = RegisterMap::from_toml(MAP).unwrap();
    let emu = EmulatorHandle::start(
        EmulatorSettings {
            tcp: Some("127.0.0.1:0".into()),
            ..EmulatorSettings::default()
        },
        map,
        Mass::default(),
    )
    .unwrap();
    let mut bus = BusConfig::default();
    bus.inproc.domain = domain.into();
    let cfg = BridgeNodeConfig {
        name: "bridge".into(),
        rig: "t".into(),
        node_id: 10,
        heartbeat_ms: 50,
        start: StartPolicy::Control,
        // The test's controller (source 1) is the operator too.
        sources: Sources {
            command: vec![1],
            control: vec![1],
            ..Sources::default()
        },
        realtime: Default::default(),
        enable_on_start: true,
        start_timeout_s: 30.0,
        max_steps: None,
        register_map: "unused".into(),
        drive: ModbusConfig {
            endpoint: Endpoint::Tcp {
                address: emu.tcp_addr().unwrap().to_string(),
            },
            timeout_ms: 200,
            stats_capacity: 4096,
        },
        sensor: None,
        bench: RigConfig {
            safety: SafetyConfig {
                period_s: 2e-3,
                max_torque: 50.0,
                ..SafetyConfig::default()
            },
            kalman: KalmanConfig::default(),
            ..RigConfig::default()
        },
        bus: bus.clone(),
        result: None,
        scenario: None,
        controller: None,
    };
    (emu, cfg, map, bus)
}

/// What the test controller does with sample n.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Act {
    Answer,
    Silent,
    Send(ControlCommand),
}

/// Controller body: answers samples with τ = 100 (r − δ) as `plan` says, until it sends Stop.
fn control(bus: &BusConfig, r: f64, mut plan: impl FnMut(u32) -> Act) {
    let b = Bus::new(bus, 1).unwrap();
    let mut sensor = b
        .subscriber::<SensorSample>(&Topic::new("t", Signal::Sensor).unwrap())
        .unwrap();
    let mut cmd = b
        .publisher::<ActuatorCommand>(&Topic::new("t", Signal::Command).unwrap())
        .unwrap();
    let mut ctl = b
        .publisher::<Control>(&Topic::new("t", Signal::Control).unwrap())
        .unwrap();
    let cap = Instant::now() + Duration::from_secs(90);
    let mut n = 0u32;
    loop {
        assert!(
            Instant::now() < cap,
            "bridge loop did not start or did not finish"
        );
        // Start until the first sample shows the loop runs (the node may subscribe after us).
        if n == 0 {
            ctl.publish(
                &Control {
                    command: ControlCommand::Start,
                    target: None,
                },
                0,
            )
            .unwrap();
        }
        let Some(s) = sensor
            .recv_deadline(Instant::now() + Duration::from_millis(50))
            .unwrap()
        else {
            continue;
        };
        n += 1;
        match plan(n) {
            Act::Silent => continue,
            Act::Send(c) => {
                ctl.publish(
                    &Control {
                        command: c,
                        target: None,
                    },
                    0,
                )
                .unwrap();
                if c == ControlCommand::Stop {
                    return;
                }
            }
            Act::Answer => {}
        }
        let torque = 100.0 * (r - s.message.steering_angle);
        cmd.publish(
            &ActuatorCommand {
                torque,
                mode: CommandMode::Run,
                answers: s.header.sequence,
            },
            0,
        )
        .unwrap();
    }
}

fn run_node(cfg: BridgeNodeConfig, map: RegisterMap) -> std::thread::JoinHandle<BridgeReport> {
    std::thread::spawn(move || {
        let stop = StopFlag::manual();
        run(&cfg, map, &stop).expect("bridge node runs")
    })
}

#[test]
fn node_closes_the_loop_then_estop_latches_then_stop() {
    let (emu, cfg, map, bus) = setup("bridge-node-loop");
    let node = run_node(cfg, map);
    let emu_ref = &emu;
    let mut estop_at = None;
    control(&bus, 0.2, |n| match estop_at {
        None if emu_ref.snapshot().t >= 2.5 && n > 100 => {
            estop_at = Some(n);
            Act::Send(ControlCommand::EStop)
        }
        Some(k) if n >= k + 50 => Act::Send(ControlCommand::Stop),
        _ => Act::Answer,
    });
    let report = node.join().unwrap();
    let snap = emu.stop();
    assert_eq!(report.final_state, "EStop", "{report:?}");
    assert_eq!(report.interventions.estops, 1);
    assert!(!snap.enabled && snap.applied_torque == 0.0, "{snap:?}");
    assert_eq!(snap.enables, 1, "{snap:?}");
    // It tracked before the e-stop (after it the mass only coasts a little: viscous damping).
    assert!((snap.angle - 0.2).abs() < 0.05, "{snap:?}");
    assert!(report.steps > 100 && report.commands > 100, "{report:?}");
    // Commands after the e-stop were ignored, not applied.
    assert!(report.interventions.ignored_not_armed > 0, "{report:?}");
    assert!(report.drive_modbus.read_angle.count > 100);
}

#[test]
fn node_watchdog_when_the_controller_falls_silent() {
    let (emu, cfg, map, bus) = setup("bridge-node-watchdog");
    let status_bus = Bus::new(&bus, 77).unwrap();
    let mut status = status_bus
        .subscriber::<NodeStatus>(&Topic::status("t", "bridge").unwrap())
        .unwrap();
    let node = run_node(cfg, map);
    let emu_ref = &emu;
    let mut silent_since = None;
    // Answer 100 samples, then stay silent for 0.5 s of emulated time (watchdog 20 / 200 ms).
    control(&bus, 0.1, |n| {
        if n <= 100 {
            return Act::Answer;
        }
        let t = emu_ref.snapshot().t;
        let t0 = *silent_since.get_or_insert(t);
        if t - t0 < 0.5 {
            Act::Silent
        } else {
            Act::Send(ControlCommand::Stop)
        }
    });
    let report = node.join().unwrap();
    let snap = emu.stop();
    assert_eq!(report.final_state, "WatchdogDisabled", "{report:?}");
    assert_eq!(
        (
            report.interventions.watchdog_zero,
            report.interventions.watchdog_disable
        ),
        (1, 1)
    );
    assert!(!snap.enabled && snap.applied_torque == 0.0, "{snap:?}");
    assert!(report.late_commands > 0);
    // The published status carries the envelope's counters and the watchdog periods.
    let mut last = None;
    while let Some(m) = status.try_recv().unwrap() {
        last = Some(m.message);
    }
    let last = last.expect("status published");
    assert_eq!(last.state, NodeState::Stopped);
    assert_eq!(last.interventions, report.interventions);
    assert_eq!(last.timeouts, report.watchdog_periods);
    assert!(report.watchdog_periods > 0, "{report:?}");
    // The drive saw the zero stage first, then the disable.
    let zero = snap.torque_zero_since_s.expect("torque went to zero");
    let last_cmd = snap.last_torque_command_s.expect("torque was commanded");
    assert!(
        zero > last_cmd && snap.disabled_since_s.unwrap() >= zero,
        "{snap:?}"
    );
}

#[test]
fn shipped_bridge_config_loads_and_errors_name_fields() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../deploy/bridge/bench-emulated.toml");
    let (cfg, map) = BridgeNodeConfig::load(&path).expect("shipped config is valid");
    assert_eq!(
        (cfg.rig.as_str(), cfg.node_id, map.unit_id),
        ("bench", 10, 1)
    );
    assert!(!cfg.bench.kalman.enabled && cfg.enable_on_start);
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(
        path.with_file_name("bench-map.toml"),
        dir.path().join("bench-map.toml"),
    )
    .unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    let write = |t: &str| {
        let p = dir.path().join("b.toml");
        std::fs::write(&p, t).unwrap();
        BridgeNodeConfig::load(&p).unwrap_err().to_string()
    };
    let e = write(&text.replace("watchdog_disable_ms = 200", "watchdog_disable_ms = 10"));
    assert!(
        e.contains("bench.safety.watchdog_disable_ms") && e.contains("10"),
        "{e}"
    );
    let e = write(&text.replace("127.0.0.1:1502", "localhost"));
    assert!(
        e.contains("drive.endpoint.address") && e.contains("localhost"),
        "{e}"
    );
    let e = write(&text.replace("timeout_ms = 20", "timeout_ms = 20\ncolour = 1"));
    assert!(e.contains("colour"), "{e}");
    let e = write(&text.replace("max_torque = 400.0", "max_torque = nan"));
    assert!(
        e.contains("bench.safety.max_torque") && e.contains("NaN"),
        "{e}"
    );
}
