//! Helpers of the emulated-bench tests (included with `#[path]` by `bench_loop` and
//! `bench_watchdog`; as a test target of its own it checks the files it writes load).
#![allow(dead_code)]

#[path = "run_support.rs"]
mod run_support;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use sbw_schemas::{Control, ControlCommand, NodeState, NodeStatus};

pub use run_support::*;

/// A shipped file, absolute.
pub fn shipped(rel: &str) -> PathBuf {
    std::fs::canonicalize(repo_root().join(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"))
}

/// `hil-sine` cut to `seconds` (same name, so the Table 5 comparison applies).
pub fn short_hil_sine(dir: &Path, seconds: f64) -> PathBuf {
    let text = std::fs::read_to_string(shipped("deploy/scenarios/hil-sine.toml")).unwrap();
    let cut = text
        .replace("duration = 180.0", &format!("duration = {seconds:?}"))
        .replace("end_s = 180.0", &format!("end_s = {seconds:?}"))
        .replace("window_s = 180.0", &format!("window_s = {seconds:?}"));
    assert_ne!(
        cut, text,
        "hil-sine.toml changed: the cut no longer applies"
    );
    let p = dir.join("hil-sine-short.toml");
    std::fs::write(&p, cut).unwrap();
    p
}

/// How the emulator serves.
#[derive(Debug, Clone)]
pub enum Link {
    /// Modbus TCP on 127.0.0.1:port.
    Tcp(u16),
    /// Modbus RTU on a pseudo-terminal linked at this path.
    Rtu(PathBuf),
}

/// An emulator config in `dir` for `scenario`.
pub fn emulator_config(dir: &Path, scenario: &Path, link: &Link) -> PathBuf {
    let serve = match link {
        Link::Tcp(port) => format!("tcp = \"127.0.0.1:{port}\"\n"),
        Link::Rtu(p) => format!("[emulator.rtu]\npty_link = {:?}\n", p.display().to_string()),
    };
    let text = format!(
        "scenario = {:?}\nregister_map = {:?}\n[emulator]\nperiod_s = 1e-3\n{serve}",
        scenario.display().to_string(),
        shipped("deploy/bridge/bench-map.toml")
            .display()
            .to_string(),
    );
    let p = dir.join("emulator.toml");
    std::fs::write(&p, text).unwrap();
    p
}

/// The shipped bridge config pointed at `link`, with `extra` lines appended at top level.
pub fn bridge_config(dir: &Path, link: &Link, rig: &str, extra: &str) -> PathBuf {
    let text = std::fs::read_to_string(shipped("deploy/bridge/bench-emulated.toml")).unwrap();
    let endpoint = match link {
        Link::Tcp(port) => {
            format!("endpoint = {{ kind = \"tcp\", address = \"127.0.0.1:{port}\" }}")
        }
        Link::Rtu(p) => format!(
            "endpoint = {{ kind = \"rtu\", path = {:?} }}",
            p.display().to_string()
        ),
    };
    let map = shipped("deploy/bridge/bench-map.toml");
    let text = text
        .replace(
            "endpoint = { kind = \"tcp\", address = \"127.0.0.1:1502\" }",
            &endpoint,
        )
        .replace(
            "register_map = \"bench-map.toml\"",
            &format!("register_map = {:?}\n{extra}", map.display().to_string()),
        )
        .replace("rig = \"bench\"", &format!("rig = {rig:?}"));
    let p = dir.join("bridge.toml");
    std::fs::write(&p, text).unwrap();
    p
}

/// A launch manifest in `dir`: emulator, bridge, the shipped realtime controller.
pub fn manifest(dir: &Path, rig: &str, scenario: &Path, emulator: &Path, bridge: &Path) -> PathBuf {
    let text = format!(
        "name = \"bench-test\"\nrig = {rig:?}\nscenario = {:?}\ncontroller = \"ait2fls\"\nmode = \"realtime\"\ntransport = \"iceoryx2\"\nstart_timeout_s = 120.0\n\
[bus]\nwait = {{ spin_then_block = {{ spins = 2000 }} }}\nqueue_depth = 4096\n\
[[node]]\nrole = \"emulator\"\nconfig = {:?}\n\
[[node]]\nrole = \"bridge\"\nconfig = {:?}\n\
[[node]]\nrole = \"controller\"\nconfig = {:?}\n",
        scenario.display().to_string(),
        emulator.display().to_string(),
        bridge.display().to_string(),
        shipped("deploy/nodes/controller-realtime.toml")
            .display()
            .to_string(),
    );
    let p = dir.join("manifest.toml");
    std::fs::write(&p, text).unwrap();
    p
}

/// Removes iceoryx2 resources of dead processes when dropped (also when a test fails).
#[derive(Debug)]
pub struct Iox2Cleanup;

impl Drop for Iox2Cleanup {
    fn drop(&mut self) {
        let _ = sbw_bus::cleanup_dead_nodes();
    }
}

#[test]
fn written_configs_load() {
    let dir = tempfile::tempdir().unwrap();
    let s = short_hil_sine(dir.path(), 2.0);
    let e = emulator_config(dir.path(), &s, &Link::Tcp(1));
    sbw_nodes::emulator::load(&e).unwrap();
    let b = bridge_config(dir.path(), &Link::Rtu(dir.path().join("x.pty")), "r", "");
    let (cfg, _) = sbw_nodes::bridge::BridgeNodeConfig::load(&b).unwrap();
    assert_eq!(cfg.rig, "r");
    let m = manifest(dir.path(), "r", &s, &e, &b);
    sbw_launch::Manifest::load(&m).unwrap();
}

/// Polls `f` on the emulator's snapshot until it is true (generous deadline).
pub fn until(
    emu: &sbw_bridge::emulator::EmulatorHandle,
    what: &str,
    f: impl Fn(&sbw_bridge::emulator::EmulatorSnapshot) -> bool,
) -> sbw_bridge::emulator::EmulatorSnapshot {
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        let s = emu.snapshot();
        if f(&s) {
            return s;
        }
        assert!(
            Instant::now() < deadline,
            "timed out waiting for {what}: {s:?}"
        );
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// The launcher's part: both nodes Ready, then Start until the bridge runs.
pub fn start_loop(
    st_bridge: &mut sbw_bus::Subscriber<NodeStatus>,
    st_ctrl: &mut sbw_bus::Subscriber<NodeStatus>,
    control: &mut sbw_bus::Publisher<Control>,
) {
    let deadline = Instant::now() + Duration::from_secs(120);
    let (mut b_ready, mut c_ready, mut running) = (false, false, false);
    let mut last_start = Instant::now() - Duration::from_secs(1);
    while !running {
        assert!(
            Instant::now() < deadline,
            "not running: bridge ready {b_ready}, controller ready {c_ready}"
        );
        while let Some(s) = st_bridge.try_recv().unwrap() {
            b_ready |= matches!(s.message.state, NodeState::Ready | NodeState::Running);
            running |= s.message.state == NodeState::Running;
        }
        while let Some(s) = st_ctrl.try_recv().unwrap() {
            c_ready |= matches!(s.message.state, NodeState::Ready | NodeState::Running);
        }
        if b_ready && c_ready && last_start.elapsed() >= Duration::from_millis(100) {
            control
                .publish(
                    &Control {
                        command: ControlCommand::Start,
                        target: None,
                    },
                    0,
                )
                .unwrap();
            last_start = Instant::now();
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// This process as the launcher of a bench loop: the bridge's and the controller's status, and
/// the control topic (the bridge admits the launcher's source there).
#[derive(Debug)]
pub struct LoopPorts {
    pub bridge: sbw_bus::Subscriber<NodeStatus>,
    pub controller: sbw_bus::Subscriber<NodeStatus>,
    pub control: sbw_bus::Publisher<Control>,
}

impl LoopPorts {
    pub fn open(bus: &sbw_bus::Bus, rig: &str) -> LoopPorts {
        use sbw_schemas::{Signal, Topic};
        LoopPorts {
            bridge: bus
                .subscriber(&Topic::status(rig, "bridge").unwrap())
                .unwrap(),
            controller: bus
                .subscriber(&Topic::status(rig, "controller").unwrap())
                .unwrap(),
            control: bus
                .publisher(&Topic::new(rig, Signal::Control).unwrap())
                .unwrap(),
        }
    }

    /// Both nodes Ready, then Start until the bridge runs.
    pub fn start(&mut self) {
        start_loop(&mut self.bridge, &mut self.controller, &mut self.control);
    }

    /// `Control::Stop` to every node.
    pub fn stop(&mut self) {
        let stop = Control {
            command: ControlCommand::Stop,
            target: None,
        };
        self.control.publish(&stop, 0).unwrap();
    }
}

/// `<dir>/<name>.toml`: the config of node `name` (source `node_id`) of `rig` over iceoryx2,
/// on `scenario`, with `extra` TOML lines after its `[bus]` table.
pub fn iox2_node_config(
    dir: &Path,
    name: &str,
    node_id: u32,
    rig: &str,
    scenario: &Path,
    extra: &str,
) -> PathBuf {
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(
        &p,
        format!(
            "name = {name:?}\nrig = {rig:?}\nnode_id = {node_id}\nscenario = {:?}\nheartbeat_ms = 100\n[bus]\ntransport = \"iceoryx2\"\n{extra}",
            scenario.display().to_string()
        ),
    )
    .unwrap();
    p
}

/// The AIT2FLSC controller's node config in `dir` for a bench test over iceoryx2: SafeStop
/// after 50 missed samples, no telemetry.
pub fn bench_controller_config(dir: &Path, rig: &str, scenario: &Path) -> PathBuf {
    let extra = "[controller]\nsafe_after_missed = 50\ntelemetry = false\n";
    iox2_node_config(dir, "controller", 2, rig, scenario, extra)
}

/// This process's iceoryx2 bus as the launcher (the bridge admits its source on `control`).
pub fn launcher_iox2_bus() -> sbw_bus::Bus {
    let bc = sbw_bus::BusConfig {
        transport: sbw_bus::TransportKind::Iceoryx2,
        ..Default::default()
    };
    sbw_bus::Bus::new(&bc, sbw_runtime::LAUNCHER_SOURCE).unwrap()
}
