//! The Modbus backends against the bench emulator on loopback: register access, exceptions,
//! silence (timeouts), drive faults, the watchdog through the drive, and closed loops over TCP
//! and over RTU on a pseudo-terminal pair. No wall-clock asserts: loops run on emulated time,
//! with generous wall-clock caps only to fail instead of hanging.

use std::time::{Duration, Instant};

use sbw_bridge::emulator::{
    BenchModel, EmulatorHandle, EmulatorSettings, FaultInjection, RtuServerConfig,
};
use sbw_bridge::hw::{AngleSensor, Drive, HwError, SharedDevice};
use sbw_bridge::modbus::{Endpoint, ModbusConfig, ModbusDevice};
use sbw_bridge::regmap::RegisterMap;
use sbw_bridge::rig::{Rig, RigConfig};
use sbw_bridge::{EnvelopeState, KalmanConfig, SafetyConfig};
use sbw_schemas::{ActuatorCommand, CommandMode, ControlCommand};

thread_local! {
    /// One monotonic clock per test thread, shared by every phase of a test.
    static EPOCH: Instant = Instant::now();
}

const MAP: &str = include_str!("../../deploy/bridge/bench-map.toml");

/// J θ̈ + B θ̇ = τ, J = 1, B = 20 (semi-implicit Euler, 10 substeps).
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

fn map() -> RegisterMap {
    RegisterMap::from_toml(MAP).expect("shipped map is valid")
}

fn tcp_emulator(faults: FaultInjection, noise: f64) -> EmulatorHandle {
    let mut s = EmulatorSettings {
        tcp: Some("127.0.0.1:0".into()),
        faults,
        ..EmulatorSettings::default()
    };
    s.sensor.noise_std = noise;
    EmulatorHandle::start(s, map(), Mass::default()).expect("emulator starts")
}

fn tcp_device(emu: &EmulatorHandle, timeout_ms: u64) -> ModbusDevice {
    let cfg = ModbusConfig {
        endpoint: Endpoint::Tcp {
            address: emu.tcp_addr().expect("tcp").to_string(),
        },
        timeout_ms,
        stats_capacity: 4096,
    };
    ModbusDevice::new(cfg, map()).expect("device config valid")
}

fn wait_emulated(emu: &EmulatorHandle, t: f64) {
    let cap = Instant::now() + Duration::from_secs(60);
    while emu.snapshot().t < t {
        assert!(Instant::now() < cap, "emulator did not reach t = {t}");
        std::thread::sleep(Duration::from_millis(2));
    }
}

#[test]
fn tcp_enable_torque_status_and_angle() {
    let emu = tcp_emulator(FaultInjection::default(), 0.0);
    let mut dev = tcp_device(&emu, 1000);
    let a = dev.read_angle().unwrap();
    assert!(a.abs() < 1e-4, "{a}");
    assert!(!dev.read_status().unwrap().fault);
    dev.write_torque(5.0).unwrap();
    dev.set_enabled(true).unwrap();
    wait_emulated(&emu, emu.snapshot().t + 0.05);
    let snap = emu.snapshot();
    assert!(
        snap.enabled && (snap.applied_torque - 5.0).abs() < 1e-9,
        "{snap:?}"
    );
    assert_eq!(dev.read_status().unwrap().enabled, Some(true));
    // Torque pushes the angle up; the reading is quantised to one ADC count.
    wait_emulated(&emu, emu.snapshot().t + 0.2);
    let a = dev.read_angle().unwrap();
    assert!(a > 0.01, "{a}");
    dev.write_torque(-1234.567).unwrap(); // beyond the drive's 1000 N·m: the drive clamps
    wait_emulated(&emu, emu.snapshot().t + 0.01);
    assert_eq!(emu.snapshot().applied_torque, -1000.0);
    dev.set_enabled(false).unwrap();
    wait_emulated(&emu, emu.snapshot().t + 0.01);
    assert_eq!(emu.snapshot().applied_torque, 0.0);
    let st = dev.stats();
    assert!(
        st.read_angle.count >= 2 && st.write_torque.count == 2 && st.connects == 1,
        "{st:?}"
    );
    assert!(st.read_angle.max_us > 0.0);
    emu.stop();
}

#[test]
fn exceptions_are_reported_with_their_code() {
    let emu = tcp_emulator(
        FaultInjection {
            exception_every: 2,
            exception_code: 6,
            ..FaultInjection::default()
        },
        0.0,
    );
    let mut dev = tcp_device(&emu, 1000);
    let results: Vec<_> = (0..4).map(|_| dev.read_angle()).collect();
    let exc: Vec<_> = results.iter().filter_map(|r| r.as_ref().err()).collect();
    assert_eq!(exc.len(), 2, "{results:?}");
    for e in exc {
        match e {
            HwError::Exception { op, code, .. } => assert_eq!((*op, *code), ("read_angle", 6)),
            other => panic!("expected an exception, got {other:?}"),
        }
    }
    assert_eq!(dev.stats().exceptions, 2);
    // The connection survives exceptions.
    assert_eq!(dev.stats().connects, 1);
    assert_eq!(emu.stop().exceptions, 2);
}

#[test]
fn a_silent_device_times_out_and_the_rig_goes_safe() {
    let emu = tcp_emulator(
        FaultInjection {
            silent_after_s: Some(0.0),
            ..FaultInjection::default()
        },
        0.0,
    );
    let mut dev = tcp_device(&emu, 30);
    match dev.read_angle() {
        Err(HwError::Timeout { op, timeout_ms }) => {
            assert_eq!((op, timeout_ms), ("read_angle", 30))
        }
        other => panic!("expected a timeout, got {other:?}"),
    }
    assert_eq!(dev.stats().timeouts, 1);
    // Over a rig: every drive transaction times out → drive fault after drive_error_limit.
    let cfg = RigConfig {
        status_poll_every: 1,
        ..RigConfig::default()
    };
    let sensor = tcp_device(&emu, 30);
    let mut rig = Rig::new(cfg, dev, sensor).unwrap();
    rig.on_control(ControlCommand::Enable, 0);
    let mut now = 0;
    for _ in 0..3 {
        now += 1_000_000;
        rig.sample(|| now);
        rig.apply(now);
    }
    assert_eq!(rig.envelope().state(), EnvelopeState::DriveFault);
    assert!(rig.hw_counters().timeouts >= 3 && rig.hw_counters().drive_link_faults == 1);
    assert!(emu.stop().unanswered >= 4);
}

fn rig_over(
    dev_drive: ModbusDevice,
    dev_sensor: ModbusDevice,
    kalman: bool,
) -> Rig<ModbusDevice, ModbusDevice> {
    let cfg = RigConfig {
        safety: SafetyConfig {
            period_s: 2e-3,
            max_torque: 50.0,
            ..SafetyConfig::default()
        },
        kalman: KalmanConfig {
            enabled: kalman,
            ..KalmanConfig::default()
        },
        status_poll_every: 5,
        drive_error_limit: 3,
    };
    Rig::new(cfg, dev_drive, dev_sensor).unwrap()
}

/// Runs a P controller τ = 100 (r − δ) through the rig until the emulated time passes `t_end`;
/// returns the final emulated tracking error and the rig.
fn closed_loop(
    emu: &EmulatorHandle,
    rig: Rig<ModbusDevice, ModbusDevice>,
    r: f64,
    t_end: f64,
) -> (f64, Rig<ModbusDevice, ModbusDevice>) {
    closed_loop_generic(emu, rig, r, t_end)
}

fn closed_loop_generic<D: Drive, S: AngleSensor>(
    emu: &EmulatorHandle,
    mut rig: Rig<D, S>,
    r: f64,
    t_end: f64,
) -> (f64, Rig<D, S>) {
    let clock = move || EPOCH.with(|e| e.elapsed().as_nanos() as u64);
    rig.on_control(ControlCommand::Enable, clock());
    let cap = Instant::now() + Duration::from_secs(120);
    let mut seq = 0u32;
    while emu.snapshot().t < t_end {
        assert!(
            Instant::now() < cap,
            "closed loop did not reach t = {t_end}"
        );
        let s = rig.sample(clock);
        let cmd = ActuatorCommand {
            torque: 100.0 * (r - s.angle),
            mode: CommandMode::Run,
            answers: seq,
        };
        let now = clock();
        rig.envelope_mut().on_command(&cmd, seq, now).unwrap();
        rig.apply(now);
        seq = seq.wrapping_add(1);
        std::thread::sleep(Duration::from_millis(1));
    }
    (emu.snapshot().angle - r, rig)
}

#[test]
fn closed_loop_over_tcp() {
    let emu = tcp_emulator(FaultInjection::default(), 0.002);
    let rig = rig_over(tcp_device(&emu, 200), tcp_device(&emu, 200), true);
    let (e, mut rig) = closed_loop(&emu, rig, 0.2, 3.0);
    assert!(e.abs() < 0.03, "final error {e}");
    let snap = emu.snapshot();
    assert!(snap.enabled && snap.requests > 100, "{snap:?}");
    eprintln!("TCP transaction times: {:?}", rig.drive().stats());
    // Commands stop: the watchdog zeroes the torque, then disables the drive.
    let clock = move || EPOCH.with(|e| e.elapsed().as_nanos() as u64);
    let cap = Instant::now() + Duration::from_secs(60);
    while rig.envelope().state() != EnvelopeState::WatchdogDisabled {
        assert!(Instant::now() < cap);
        rig.sample(clock);
        rig.apply(clock());
        std::thread::sleep(Duration::from_millis(1));
    }
    wait_emulated(&emu, emu.snapshot().t + 0.01);
    let snap = emu.stop();
    assert!(!snap.enabled && snap.applied_torque == 0.0, "{snap:?}");
    assert_eq!(rig.envelope().counters().watchdog_zero, 1);
}

#[test]
fn drive_fault_from_the_drive_goes_safe_and_reset_by_enable() {
    let emu = tcp_emulator(
        FaultInjection {
            drive_fault_at_s: Some(0.3),
            ..FaultInjection::default()
        },
        0.0,
    );
    let rig = rig_over(tcp_device(&emu, 200), tcp_device(&emu, 200), false);
    let (_, mut rig) = closed_loop(&emu, rig, 0.1, 0.2);
    let clock = move || EPOCH.with(|e| e.elapsed().as_nanos() as u64);
    let cap = Instant::now() + Duration::from_secs(60);
    let mut seq = 1_000_000u32;
    while rig.envelope().state() != EnvelopeState::DriveFault {
        assert!(Instant::now() < cap, "no drive fault seen");
        rig.sample(clock);
        let cmd = ActuatorCommand {
            torque: 1.0,
            mode: CommandMode::Run,
            answers: seq,
        };
        let _ = rig.envelope_mut().on_command(&cmd, seq, clock());
        rig.apply(clock());
        seq += 1;
    }
    assert_eq!(rig.envelope().counters().drive_faults, 1);
    wait_emulated(&emu, emu.snapshot().t + 0.01);
    assert!(!emu.snapshot().enabled);
    // Enable: the rig writes fault_reset, re-reads the status (cleared) and re-arms.
    rig.on_control(ControlCommand::Enable, clock());
    assert_eq!(rig.envelope().state(), EnvelopeState::Running);
    rig.sample(clock);
    rig.apply(clock());
    wait_emulated(&emu, emu.snapshot().t + 0.01);
    assert!(emu.snapshot().enabled && !emu.snapshot().fault);
    emu.stop();
}

#[test]
fn closed_loop_over_rtu_on_a_pseudo_terminal() {
    let settings = EmulatorSettings {
        tcp: None,
        rtu: Some(RtuServerConfig::default()),
        ..EmulatorSettings::default()
    };
    let emu = EmulatorHandle::start(settings, map(), Mass::default()).expect("emulator starts");
    let path = emu.rtu_path().expect("pty").to_string();
    let cfg = ModbusConfig {
        endpoint: Endpoint::Rtu {
            path,
            baud: 115_200,
            parity: Default::default(),
            stop_bits: 1,
        },
        timeout_ms: 500,
        stats_capacity: 4096,
    };
    // One serial line, one master: drive and sensor share the device.
    let (drive, sensor) = SharedDevice::pair(ModbusDevice::new(cfg, map()).unwrap());
    let rig = Rig::new(
        RigConfig {
            safety: SafetyConfig {
                period_s: 2e-3,
                max_torque: 50.0,
                ..SafetyConfig::default()
            },
            ..RigConfig::default()
        },
        drive,
        sensor,
    )
    .unwrap();
    let (e, rig) = closed_loop_generic(&emu, rig, -0.15, 2.5);
    assert!(e.abs() < 0.03, "final error {e}");
    let st = rig.drive().with(|d| d.stats());
    assert!(st.read_angle.count > 50 && st.timeouts == 0, "{st:?}");
    eprintln!("RTU (pty) transaction times: {st:?}");
    emu.stop();
}
