//! The bridge's exit paths leave the drive safe, measured at the drive (the emulator's
//! registers): the bus dies under a running bridge (a `fail` fault window on every port of its
//! bus: each publish and receive returns `Disconnected`, as from a transport that is gone), the
//! bridge leaves its loop with an error, and before the process ends the drive holds zero
//! torque and is disabled. Nothing else could disable it: the bridge's own watchdog runs only
//! while the bridge runs, and the emulated drive keeps its last set-point for ever.

#[path = "bench_support.rs"]
mod support;

use std::time::Duration;

use support::*;

/// When the bus dies, from the bridge's start (ms): well after the loop runs with torque on a
/// loaded machine.
const FAIL_AT_MS: u64 = 8_000;

#[test]
fn a_bus_lost_under_a_running_bridge_leaves_the_drive_disabled_at_zero_torque() {
    let dir = tempfile::tempdir().unwrap();
    let rig = unique("fs");
    let scenario = shipped("deploy/scenarios/hil-sine.toml");
    let emu_cfg = emulator_config(dir.path(), &scenario, &Link::Tcp(0));
    let emu = sbw_nodes::emulator::start(&emu_cfg, None).expect("emulator");
    let port = emu.tcp_addr().unwrap().port();
    let plan = dir.path().join("bus-dies.toml");
    std::fs::write(
        &plan,
        format!(
            "[[topic]]\nmatch = \"*\"\nfault = [{{ kind = \"fail\", start_ms = {FAIL_AT_MS} }}]\n"
        ),
    )
    .unwrap();
    let bridge = bridge_config(dir.path(), &Link::Tcp(port), &rig, "");
    let text = std::fs::read_to_string(&bridge).unwrap();
    let with_plan = text.replace(
        "[bus]\ntransport = \"iceoryx2\"\n",
        &format!(
            "[bus]\ntransport = \"iceoryx2\"\nfaults = {:?}\n",
            plan.display().to_string()
        ),
    );
    assert_ne!(text, with_plan, "bench-emulated.toml's [bus] changed");
    std::fs::write(&bridge, with_plan).unwrap();
    let controller = bench_controller_config(dir.path(), &rig, &scenario);
    let _clean = Iox2Cleanup;
    let bus = launcher_iox2_bus();
    let mut ports = LoopPorts::open(&bus, &rig);
    let mut b = sbw();
    b.args(["node", "bridge", "--config"]).arg(&bridge);
    let log_path = dir.path().join("bridge.log");
    b.stderr(std::fs::File::create(&log_path).unwrap());
    let bridge_proc = Guard::spawn(b, "sbw node bridge");
    let mut c = sbw();
    c.args(["node", "controller", "--config"]).arg(&controller);
    let _ctrl_proc = Guard::spawn(c, "sbw node controller");

    ports.start();
    let t_run = emu.elapsed_s();
    let running = until(&emu, "torque commanded with the drive enabled", |s| {
        s.wall_s > t_run + 0.5
            && s.last_torque_command_s.is_some_and(|t| t > t_run + 0.4)
            && s.torque_zero_since_s.is_none()
            && s.enabled
    });
    let out = bridge_proc.wait(Duration::from_secs(120));
    let after = emu.snapshot();
    let log = std::fs::read_to_string(&log_path).unwrap_or_default();
    eprintln!(
        "bridge exited {:?} after the bus died; drive: enabled {} → {}, torque {:.3} → {:.3} N·m",
        out.status.code(),
        running.enabled,
        after.enabled,
        running.applied_torque,
        after.applied_torque
    );
    assert!(
        !out.status.success(),
        "a bridge that lost its bus must fail:\n{log}"
    );
    assert!(log.contains("disconnected"), "the reason is logged:\n{log}");
    assert!(
        !after.enabled && after.applied_torque == 0.0,
        "the drive was left powered: {after:?}"
    );
    emu.stop();
}
