//! A stalled subscriber does not stall the control path: a realtime bridge over Zenoh, with
//! the AIT2FLSC controller and a recorder as peers, keeps writing torque to the drive every
//! period while the recorder is stopped (SIGSTOP) for 1 s. The bridge's publishers never wait
//! for a slow subscriber (Zenoh `Drop` congestion control on a realtime node): the frames the
//! recorder could not take are dropped for it and counted in its report, the drive's set-point
//! keeps flowing. Small TCP buffers on the links (`so_sndbuf` / `so_rcvbuf`) make the stopped
//! recorder's link full within a few dozen frames, so a publisher that waited would stall the
//! drive for most of the second. Measured at the drive: the emulator's registers.

#[path = "bench_support.rs"]
mod support;

use std::path::PathBuf;
use std::time::{Duration, Instant};

use rustix::process::{Pid, Signal as Sig, kill_process};
use sbw_bus::{Bus, BusConfig, TransportKind};
use support::*;

/// The longest the drive may go without a torque write while the recorder is stopped (s): a
/// period is 1 ms and a loaded machine adds scheduling delays; a publisher that waits for the
/// stopped recorder holds the drive for most of the second (658 ms measured).
const MAX_GAP_S: f64 = 0.4;

fn signal(pid: u32, sig: Sig) {
    if let Some(p) = Pid::from_raw(pid as i32) {
        let _ = kill_process(p, sig);
    }
}

/// A `[bus]` section over Zenoh: `listen` or `connect` the endpoint, small TCP buffers.
fn zenoh_bus(ep: &str, listen: bool, small: &std::path::Path) -> String {
    let side = if listen { "listen" } else { "connect" };
    format!(
        "[bus]\ntransport = \"zenoh\"\nqueue_depth = 4096\nrealtime = true\n[bus.zenoh]\n{side} = [{ep:?}]\nconfig_file = {:?}\nwait = \"block\"\n",
        small.display().to_string()
    )
}

#[test]
fn a_stopped_recorder_does_not_stall_the_torque_to_the_drive() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let rig = unique("st");
    let scenario = shipped("deploy/scenarios/hil-sine.toml");
    let emu_cfg = emulator_config(d, &scenario, &Link::Tcp(0));
    let emu = sbw_nodes::emulator::start(&emu_cfg, None).expect("emulator");
    let port = emu.tcp_addr().unwrap().port();
    let ep = format!("tcp/127.0.0.1:{}", free_ports(1));
    let (bridge, controller, recorder, report) = configs(d, &rig, &scenario, port, &ep);
    let mut bc = BusConfig {
        transport: TransportKind::Zenoh,
        queue_depth: 4096,
        ..BusConfig::default()
    };
    bc.zenoh.connect = vec![ep.clone()];

    let mut b = sbw();
    b.args(["node", "bridge", "--config"]).arg(&bridge);
    let bridge_proc = Guard::spawn(b, "sbw node bridge");
    let bus = Bus::new(&bc, sbw_runtime::LAUNCHER_SOURCE).unwrap();
    let mut ports = LoopPorts::open(&bus, &rig);
    let mut r = sbw();
    r.args(["node", "recorder", "--config"]).arg(&recorder);
    let rec_proc = Guard::spawn(r, "sbw node recorder");
    let mut c = sbw();
    c.args(["node", "controller", "--config"]).arg(&controller);
    let ctrl_proc = Guard::spawn(c, "sbw node controller");

    ports.start();
    let t_run = emu.elapsed_s();
    until(&emu, "torque flowing for 1 s", |s| {
        s.wall_s > t_run + 1.0 && s.last_torque_command_s.is_some_and(|t| t > t_run + 0.9)
    });

    let max_gap = stop_for_a_second(&emu, rec_proc.pid());
    let after = until(&emu, "torque flowing after the stall", |s| {
        s.last_torque_command_s.is_some_and(|t| t > s.wall_s - 0.05)
    });

    ports.stop();
    let out = bridge_proc.wait(Duration::from_secs(60));
    // The recorder and the controller stop on the same Stop; a second one in case the first
    // reached the bridge only.
    std::thread::sleep(Duration::from_millis(200));
    ports.stop();
    let rec_out = rec_proc.wait(Duration::from_secs(60));
    drop(ctrl_proc);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).expect("recorder report")).unwrap();
    let lost = summary["topics"]["sensor"]["lost"].as_u64().unwrap_or(0);
    eprintln!(
        "recorder stopped 1 s: longest time without a torque write {:.1} ms (bound {:.0} ms); the recorder lost {lost} sensor frames (counted); drive enabled {}",
        max_gap * 1e3,
        MAX_GAP_S * 1e3,
        after.enabled
    );
    assert!(out.status.success(), "bridge: {:?}", out.status);
    assert!(
        rec_out.status.success() || rec_out.status.code() == Some(4),
        "recorder: {:?}",
        rec_out.status
    );
    assert!(
        max_gap < MAX_GAP_S,
        "the drive went {max_gap:.3} s without a torque write while a subscriber stalled"
    );
    assert!(
        lost > 0,
        "the stopped recorder lost nothing: the test did not stall a link ({summary})"
    );
    emu.stop();
}

/// SIGSTOP of `pid` for 1 s while the drive is watched; SIGCONT. The longest time the drive
/// went without a torque write meanwhile (s).
fn stop_for_a_second(emu: &sbw_bridge::emulator::EmulatorHandle, pid: u32) -> f64 {
    signal(pid, Sig::STOP);
    let end = Instant::now() + Duration::from_secs(1);
    let mut max_gap: f64 = 0.0;
    while Instant::now() < end {
        let s = emu.snapshot();
        let last = s.last_torque_command_s.unwrap_or(0.0);
        max_gap = max_gap.max(s.wall_s - last);
        std::thread::sleep(Duration::from_millis(2));
    }
    signal(pid, Sig::CONT);
    max_gap
}

/// The bridge (listening on `ep`), controller and recorder configs in `d`, and the recorder's
/// report path.
fn configs(
    d: &std::path::Path,
    rig: &str,
    scenario: &std::path::Path,
    port: u16,
    ep: &str,
) -> (PathBuf, PathBuf, PathBuf, PathBuf) {
    let small = d.join("small-buffers.json5");
    std::fs::write(
        &small,
        "{ transport: { link: { tcp: { so_sndbuf: 4096, so_rcvbuf: 4096 } } } }\n",
    )
    .unwrap();
    let bridge = bridge_config(d, &Link::Tcp(port), rig, "");
    let text = std::fs::read_to_string(&bridge).unwrap();
    let zenoh = text.replace(
        "[bus]\ntransport = \"iceoryx2\"\n",
        &zenoh_bus(ep, true, &small),
    );
    assert_ne!(text, zenoh, "bench-emulated.toml's [bus] changed");
    std::fs::write(&bridge, zenoh).unwrap();
    let node = |name: &str, id: u32, extra: &str| {
        let p = d.join(format!("{name}.toml"));
        std::fs::write(
            &p,
            format!(
                "name = {name:?}\nrig = {rig:?}\nnode_id = {id}\nscenario = {:?}\nheartbeat_ms = 100\n{}{extra}",
                scenario.display().to_string(),
                zenoh_bus(ep, false, &small)
            ),
        )
        .unwrap();
        p
    };
    let controller = node(
        "controller",
        2,
        "[controller]\nsafe_after_missed = 50\ntelemetry = false\n",
    );
    let report = d.join("recording-report.json");
    let recorder = node(
        "recorder",
        3,
        &format!(
            "[recorder]\noutput = {:?}\nreport = {:?}\nnodes = [\"bridge\", \"controller\", \"recorder\"]\n",
            d.join("rec.mcap").display().to_string(),
            report.display().to_string()
        ),
    );
    (bridge, controller, recorder, report)
}
