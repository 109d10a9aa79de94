//! The controller node on the in-process bus, with this test as its rig side: it answers a
//! restarted rig at once, refuses a foreign publisher's samples (FOREIGN, Degraded), and sends
//! a SafeStop and reports Fault when its law blows up.

use std::path::Path;
use std::time::{Duration, Instant};

use sbw_bus::{Bus, BusConfig, Publisher, Subscriber, TransportKind};
use sbw_nodes::NodeConfig;
use sbw_runtime::StopFlag;
use sbw_schemas::{
    ActuatorCommand, CommandMode, Control, ControlCommand, NodeState, NodeStatus, SensorSample,
    Signal, Topic,
};

const RIG: &str = "c";
const PID: &str = "default = \"pid\"\n[controller.pid]\nkp = 10.0";
const PLANT: u32 = 1;

/// A controller config (`law`: the scenario's `[controller]` lines; Ts = 1 ms) on the in-process domain `domain`, pinned to the plant.
fn config(dir: &Path, domain: &str, law: &str, extra: &str) -> NodeConfig {
    let scenario = dir.join("s.toml");
    std::fs::write(
        &scenario,
        format!(
            "name = \"s\"\nts = 1e-3\nduration = 10.0\n[metrics]\nend_s = 10.0\nwindow_s = 10.0\n\
             [controller]\n{law}\n"
        ),
    )
    .unwrap();
    let path = dir.join("controller.toml");
    std::fs::write(
        &path,
        format!(
            "name = \"controller\"\nrig = \"{RIG}\"\nnode_id = 2\nscenario = \"s.toml\"\n\
             heartbeat_ms = 20\n[bus]\ntransport = \"inproc\"\n[bus.inproc]\ndomain = \"{domain}\"\n\
             [sources]\nsensor = [{PLANT}]\n[controller]\nsafe_after_missed = 0\ntelemetry = false\n{extra}"
        ),
    )
    .unwrap();
    NodeConfig::load(&path).unwrap()
}

/// The rig side of the test: publishes samples as source `source`, reads commands and status.
struct Rig {
    bus: Bus,
    sensor: Publisher<SensorSample>,
    command: Subscriber<ActuatorCommand>,
    status: Subscriber<NodeStatus>,
}

impl Rig {
    fn new(domain: &str, source: u32) -> Rig {
        let mut cfg = BusConfig {
            transport: TransportKind::Inproc,
            ..BusConfig::default()
        };
        cfg.inproc.domain = domain.into();
        let bus = Bus::new(&cfg, source).unwrap();
        let t = |s| Topic::new(RIG, s).unwrap();
        Rig {
            sensor: bus.publisher(&t(Signal::Sensor)).unwrap(),
            command: bus.subscriber(&t(Signal::Command)).unwrap(),
            status: bus
                .subscriber(&Topic::status(RIG, "controller").unwrap())
                .unwrap(),
            bus,
        }
    }

    /// Publishes one sample; the command answering it, if one comes within 2 s.
    fn sample(&mut self, angle: f64) -> Option<ActuatorCommand> {
        let s = SensorSample {
            steering_angle: angle,
            ..SensorSample::default()
        };
        let seq = self.sensor.publish(&s, 0).unwrap();
        let until = Instant::now() + Duration::from_secs(2);
        while let Some(c) = self.command.recv_deadline(until).unwrap() {
            if c.message.answers == seq {
                return Some(c.message);
            }
        }
        None
    }

    /// Waits (5 s at most) until the controller's status satisfies `want`.
    fn wait_status(&mut self, want: impl Fn(&NodeStatus) -> bool) -> NodeStatus {
        let until = Instant::now() + Duration::from_secs(5);
        loop {
            let s = self.status.recv_deadline(until).unwrap();
            match s {
                Some(s) if want(&s.message) => return s.message,
                Some(_) => {}
                None => panic!("the controller's status never showed what was expected"),
            }
        }
    }

    fn stop(&self) {
        let mut c: Publisher<Control> = self
            .bus
            .publisher(&Topic::new(RIG, Signal::Control).unwrap())
            .unwrap();
        let stop = Control {
            command: ControlCommand::Stop,
            target: None,
        };
        c.publish(&stop, 0).unwrap();
    }
}

fn spawn(cfg: NodeConfig) -> std::thread::JoinHandle<()> {
    std::thread::spawn(move || {
        sbw_nodes::controller::run(&cfg, &StopFlag::manual()).expect("controller runs");
    })
}

fn domain(tag: &str) -> String {
    format!("ctrl-{tag}-{}", std::process::id())
}

/// A controller node with `law` and `extra` (see [`config`]) running on a domain of its own
/// (named after `tag`), and the rig side it is pinned to.
struct Running {
    _dir: tempfile::TempDir,
    rig: Rig,
    node: std::thread::JoinHandle<()>,
}

impl Running {
    fn start(tag: &str, law: &str, extra: &str) -> Running {
        let dir = tempfile::tempdir().unwrap();
        let d = domain(tag);
        let cfg = config(dir.path(), &d, law, extra);
        let mut rig = Rig::new(&d, PLANT);
        let node = spawn(cfg);
        rig.wait_status(|s| s.state == NodeState::Running);
        Running {
            _dir: dir,
            rig,
            node,
        }
    }

    fn stop(self) {
        self.rig.stop();
        self.node.join().unwrap();
    }
}

#[test]
fn a_restarted_rig_side_is_answered_at_once() {
    let dir = tempfile::tempdir().unwrap();
    let d = domain("restart");
    let cfg = config(dir.path(), &d, PID, "");
    let mut rig = Rig::new(&d, PLANT);
    let node = spawn(cfg);
    rig.wait_status(|s| s.state == NodeState::Running);
    for i in 0..50 {
        assert!(rig.sample(0.001 * f64::from(i)).is_some(), "sample {i}");
    }
    // The rig side restarts: a new process with the same source id counts from 0 again.
    drop(rig);
    std::thread::sleep(Duration::from_millis(5));
    let mut again = Rig::new(&d, PLANT);
    let answered = (0..5).filter(|_| again.sample(0.01).is_some()).count();
    assert_eq!(
        answered, 5,
        "every sample of the restarted rig side is answered"
    );
    again.stop();
    node.join().unwrap();
}

#[test]
fn a_foreign_publisher_is_refused_and_makes_the_controller_degraded() {
    let dir = tempfile::tempdir().unwrap();
    let d = domain("foreign");
    let cfg = config(dir.path(), &d, PID, "");
    let mut rig = Rig::new(&d, PLANT);
    let mut intruder = Rig::new(&d, 99);
    let node = spawn(cfg);
    rig.wait_status(|s| s.state == NodeState::Running);
    for i in 0..20 {
        assert!(rig.sample(0.001 * f64::from(i)).is_some());
        // A well-formed sample with its own source id on the same topic: never answered.
        let s = SensorSample {
            steering_angle: 0.3,
            ..SensorSample::default()
        };
        for _ in 0..1000 {
            intruder.sensor.publish(&s, 0).unwrap();
        }
    }
    rig.wait_status(|s| s.e2e.foreign > 0 && s.state == NodeState::Degraded);
    let st = rig.wait_status(|s| s.e2e.ok == 20);
    assert!(st.e2e.foreign >= 100, "{:?}", st.e2e);
    assert_eq!(st.e2e.ok, 20, "only the pinned rig's samples were used");
    // Every command answers a sample of the pinned rig side.
    assert!(rig.sample(0.0).is_some());
    rig.stop();
    node.join().unwrap();
}

#[test]
fn a_law_that_blows_up_sends_safe_stop_and_reports_fault() {
    // NASTSM's sliding variable overflows to infinity on the largest finite angle.
    let mut r = Running::start("blowup", "default = \"nastsm\"", "");
    let c = r.rig.sample(f64::MAX).expect("an answer");
    assert_eq!((c.mode, c.torque), (CommandMode::SafeStop, 0.0));
    r.rig.wait_status(|s| s.state == NodeState::Fault);
    // Latched: a sane sample afterwards still gets a SafeStop.
    let c = r.rig.sample(0.0).expect("an answer");
    assert_eq!(c.mode, CommandMode::SafeStop);
    r.stop();
}

#[test]
fn an_ait2flsc_that_diverges_is_a_fault_though_its_law_outputs_zero() {
    let mut r = Running::start("diverge", "default = \"ait2fls\"", "");
    let rig = &mut r.rig;
    assert_eq!(rig.sample(0.0).expect("an answer").mode, CommandMode::Run);
    // The law replaces its non-finite torque by 0 (a simulation runs on); the node must not
    // send that 0 as a Run command.
    let modes: Vec<CommandMode> = [1e300, -1e300, 1e300]
        .iter()
        .map(|a| rig.sample(*a).expect("an answer").mode)
        .collect();
    assert!(modes.contains(&CommandMode::SafeStop), "{modes:?}");
    rig.wait_status(|s| s.state == NodeState::Fault);
    assert_eq!(
        rig.sample(0.0).expect("an answer").mode,
        CommandMode::SafeStop
    );
    r.stop();
}

#[test]
fn a_torque_beyond_max_torque_is_a_fault_too() {
    let mut r = Running::start(
        "envelope",
        "default = \"pid\"\n[controller.pid]\nkp = 1000.0",
        "max_torque = 50.0\n",
    );
    let rig = &mut r.rig;
    // A small error: a small torque, sent as it is.
    let c = rig.sample(0.001).expect("an answer");
    assert_eq!(c.mode, CommandMode::Run);
    // An error of 1 rad asks ~1000 N·m: beyond the envelope.
    let c = rig.sample(1.0).expect("an answer");
    assert_eq!(c.mode, CommandMode::SafeStop);
    rig.wait_status(|s| s.state == NodeState::Fault);
    r.stop();
}
