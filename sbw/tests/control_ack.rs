//! `sbw control` is acknowledged by the rig side's status: against a real `sbw node bridge`
//! (over iceoryx2, to the emulated bench in this process) an enable and two e-stops in a row are
//! acknowledged, a command nobody acknowledges fails clearly, and a stop ends the bridge.

#[path = "bench_support.rs"]
mod support;

use std::path::Path;
use std::process::Output;
use std::time::{Duration, Instant};

use support::*;

/// `sbw control COMMAND --config CONFIG ARGS...`.
fn control(config: &Path, command: &str, args: &[&str]) -> Output {
    let mut c = sbw();
    c.args(["control", command, "--wait-s", "60", "--config"])
        .arg(config)
        .args(args);
    if !args.contains(&"--timeout-s") {
        c.args(["--timeout-s", "30"]);
    }
    c.output().expect("sbw control runs")
}

fn text(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn operator_commands_are_acknowledged_by_the_bridge() {
    alone("operator_commands_are_acknowledged_by_the_bridge", || {
        let dir = tempfile::tempdir().unwrap();
        let rig = unique("ack");
        let scenario = shipped("deploy/scenarios/hil-sine.toml");
        let emu_cfg = emulator_config(dir.path(), &scenario, &Link::Tcp(0));
        let emu = sbw_nodes::emulator::start(&emu_cfg, None).expect("emulator");
        let port = emu.tcp_addr().unwrap().port();
        // A bench bridge as systemd runs it: at once, the drive disabled until an operator enables.
        let bridge = bridge_config(dir.path(), &Link::Tcp(port), &rig, "");
        let text_cfg = std::fs::read_to_string(&bridge)
            .unwrap()
            .replace("start = \"on_control\"", "start = \"immediately\"")
            .replace("enable_on_start = true", "enable_on_start = false");
        std::fs::write(&bridge, text_cfg).unwrap();
        // The operator's node config: the rig and bus to use.
        let operator = iox2_node_config(dir.path(), "operator", 250, &rig, &scenario, "");
        let _clean = Iox2Cleanup;
        let mut b = sbw();
        b.arg("node").arg("bridge").arg("--config").arg(&bridge);
        let bridge_proc = Guard::spawn(b, "sbw node bridge");

        let o = control(&operator, "enable", &["--node", "bridge"]);
        assert!(o.status.success(), "enable: {}", text(&o));
        assert!(text(&o).contains("acknowledged by bridge"), "{}", text(&o));
        // The drive was enabled (then the watchdog took it down again: no controller runs).
        let deadline = Instant::now() + Duration::from_secs(30);
        while emu.snapshot().enables == 0 {
            assert!(Instant::now() < deadline, "the drive was never enabled");
            std::thread::sleep(Duration::from_millis(5));
        }
        // Two e-stops in a row, from two `sbw control` processes with the same source id.
        for round in 0..2 {
            let o = control(&operator, "estop", &[]);
            assert!(o.status.success(), "estop {round}: {}", text(&o));
        }
        // Nobody answers for a node that does not exist: a clear failure.
        let o = control(
            &operator,
            "enable",
            &["--node", "nosuch", "--timeout-s", "1"],
        );
        assert!(!o.status.success());
        assert!(
            text(&o).contains("not acknowledged within 1 s"),
            "{}",
            text(&o)
        );
        assert!(text(&o).contains("nosuch: no status"), "{}", text(&o));
        // Stop ends the bridge, with the drive at zero torque and disabled.
        let o = control(&operator, "stop", &["--node", "bridge"]);
        assert!(o.status.success(), "stop: {}", text(&o));
        let out = bridge_proc.wait(Duration::from_secs(30));
        assert!(out.status.success(), "bridge exit {:?}", out.status);
        let s = emu.snapshot();
        assert!(!s.enabled && s.applied_torque == 0.0, "{s:?}");
    });
}
