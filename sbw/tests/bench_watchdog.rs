//! The bridge's command watchdog end to end, measured on the emulator side (the drive's
//! registers): a controller process that stalls (SIGSTOP for 100 ms) or dies (SIGKILL) must
//! bring the drive's torque set-point to zero within the watchdog's zero stage plus one bridge
//! period, and a dead one must get the drive disabled within the second stage plus one period.
//!
//! The processes are real (`sbw node bridge`, `sbw node controller` over iceoryx2); the
//! emulator runs inside the test so that its write log is readable. Event times are on the
//! emulator's monotonic clock. The strict "at most one period late" bound holds in the
//! envelope's own time (property test in sbw-bridge); here a loaded machine adds scheduling and
//! Modbus latency, so the assertion allows `SLACK_S` on top and the measured figures are printed.

#[path = "bench_support.rs"]
mod support;

use std::time::Duration;

use rustix::process::{Pid, Signal, kill_process};
use sbw_schemas::NodeState;
use support::*;

/// Shipped bridge config: watchdog_zero_ms = 20, watchdog_disable_ms = 200, period 1 ms.
const ZERO_S: f64 = 0.020;
const DISABLE_S: f64 = 0.200;
const PERIOD_S: f64 = 0.001;
/// Scheduling allowance on a shared, loaded machine.
const SLACK_S: f64 = 0.080;

fn signal(pid: u32, sig: Signal) {
    if let Some(p) = Pid::from_raw(pid as i32) {
        let _ = kill_process(p, sig);
    }
}

#[test]
fn watchdog_on_a_stalled_and_on_a_killed_controller_measured_at_the_drive() {
    alone(
        "watchdog_on_a_stalled_and_on_a_killed_controller_measured_at_the_drive",
        || {
            let dir = tempfile::tempdir().unwrap();
            let rig = unique("wd");
            let scenario = shipped("deploy/scenarios/hil-sine.toml");
            // The emulator in-process, on a free port.
            let emu_cfg = emulator_config(dir.path(), &scenario, &Link::Tcp(0));
            let emu = sbw_nodes::emulator::start(&emu_cfg, None).expect("emulator");
            let port = emu.tcp_addr().unwrap().port();
            let result = dir.path().join("bridge-result.json");
            let bridge = bridge_config(
                dir.path(),
                &Link::Tcp(port),
                &rig,
                &format!("result = {:?}", result.display().to_string()),
            );
            let controller = bench_controller_config(dir.path(), &rig, &scenario);
            let _clean = Iox2Cleanup;
            let bus = launcher_iox2_bus();
            let mut ports = LoopPorts::open(&bus, &rig);

            let mut b = sbw();
            b.arg("node").arg("bridge").arg("--config").arg(&bridge);
            let bridge_proc = Guard::spawn(b, "sbw node bridge");
            let mut c = sbw();
            c.arg("node")
                .arg("controller")
                .arg("--config")
                .arg(&controller);
            let ctrl_proc = Guard::spawn(c, "sbw node controller");

            // Launcher's part: both Ready, then Start until the bridge runs.
            ports.start();
            let mut last_bridge_status = None;
            // Let the loop run a second with torque flowing.
            let t_run = emu.elapsed_s();
            until(&emu, "torque commanded for 1 s", |s| {
                s.wall_s > t_run + 1.0
                    && s.last_torque_command_s.is_some_and(|t| t > t_run + 0.9)
                    && s.torque_zero_since_s.is_none()
                    && s.enabled
            });

            let zero_stall = stall(&emu, ctrl_proc.pid());
            let (dead, zero_kill, disable_kill) = kill(&emu, ctrl_proc.pid());
            eprintln!(
                "watchdog at the drive: stall → zero torque after {:.1} ms; kill → zero torque after {:.1} ms, drive disabled after {:.1} ms (stages {} / {} ms, period {} ms)",
                zero_stall * 1e3,
                zero_kill * 1e3,
                disable_kill * 1e3,
                ZERO_S * 1e3,
                DISABLE_S * 1e3,
                PERIOD_S * 1e3
            );
            for (what, v, bound) in [
                ("stall: zero torque", zero_stall, ZERO_S),
                ("kill: zero torque", zero_kill, ZERO_S),
                ("kill: disabled", disable_kill, DISABLE_S),
            ] {
                assert!(
                    v > 0.0 && v <= bound + PERIOD_S + SLACK_S,
                    "{what} after {v} s (bound {bound} s + one period + slack)"
                );
            }
            assert!(disable_kill > zero_kill);
            assert!(!dead.enabled && dead.applied_torque == 0.0, "{dead:?}");

            // Stop the bridge; its report and its last NodeStatus carry the interventions.
            ports.stop();
            let out = bridge_proc.wait(Duration::from_secs(60));
            assert!(out.status.success(), "bridge: {:?}", out.status);
            while let Some(s) = ports.bridge.try_recv().unwrap() {
                last_bridge_status = Some(s.message);
            }
            let st = last_bridge_status.expect("bridge status");
            assert_eq!(st.state, NodeState::Stopped);
            assert!(st.interventions.watchdog_zero >= 2, "{st:?}");
            assert_eq!(st.interventions.watchdog_disable, 1, "{st:?}");
            assert!(st.timeouts > 0, "{st:?}");
            let report: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(&result).unwrap()).unwrap();
            assert_eq!(report["final_state"], "WatchdogDisabled", "{report}");
            assert_eq!(
                report["interventions"]["watchdog_zero"].as_u64(),
                Some(st.interventions.watchdog_zero)
            );
            drop(ctrl_proc);
            emu.stop();
        },
    );
}

/// SIGSTOP of the controller for 100 ms (beyond the zero stage, short of the disable stage):
/// the time to zero torque; commands resume afterwards and the drive stayed enabled.
fn stall(emu: &sbw_bridge::emulator::EmulatorHandle, pid: u32) -> f64 {
    let t_stop = emu.elapsed_s();
    signal(pid, Signal::STOP);
    std::thread::sleep(Duration::from_millis(100));
    let at_cont = emu.snapshot();
    signal(pid, Signal::CONT);
    let t_cont = emu.elapsed_s();
    let zero_stall = at_cont
        .torque_zero_since_s
        .unwrap_or_else(|| panic!("torque not zero 100 ms into the stall: {at_cont:?}"))
        - t_stop;
    if at_cont.wall_s - t_stop < DISABLE_S - 0.01 {
        assert!(
            at_cont.disabled_since_s.is_none(),
            "disabled before the second stage: {at_cont:?}"
        );
    }
    // Commands resume: torque flows again, the drive stayed enabled.
    let resumed = until(emu, "torque after the stall", |s| {
        s.last_torque_command_s.is_some_and(|t| t > t_cont) && s.torque_zero_since_s.is_none()
    });
    assert!(
        resumed.enabled && resumed.disabled_since_s.is_none(),
        "{resumed:?}"
    );

    zero_stall
}

/// SIGKILL of the controller: the drive disabled; the times to zero torque and to disabled.
fn kill(
    emu: &sbw_bridge::emulator::EmulatorHandle,
    pid: u32,
) -> (sbw_bridge::emulator::EmulatorSnapshot, f64, f64) {
    let t_before = emu.elapsed_s();
    until(emu, "torque flowing before the kill", |s| {
        s.wall_s > t_before + 0.5
            && s.last_torque_command_s.is_some_and(|t| t > t_before + 0.4)
            && s.torque_zero_since_s.is_none()
    });
    let t_kill = emu.elapsed_s();
    signal(pid, Signal::KILL);
    // The write log stamps the disable when the register is written; the drive model takes it
    // over at its next step: wait for both.
    let dead = until(emu, "drive disabled after the kill", |s| {
        s.disabled_since_s.is_some_and(|t| t > t_kill) && !s.enabled
    });
    let zero_kill = dead.torque_zero_since_s.expect("torque zero") - t_kill;
    let disable_kill = dead.disabled_since_s.unwrap() - t_kill;
    (dead, zero_kill, disable_kill)
}
