//! The emulated HIL closed loop through `sbw run`: AIT2FLSC controller – iceoryx2 – bridge –
//! Modbus (TCP, and RTU on a pseudo-terminal pair) – `sbw emulator`, realtime at 1 kHz, on a
//! 4 s cut of hil-sine. The tracking error on the measured angle must stay bounded: an open
//! loop leaves MAE 0.3 rad and RMSE 0.21 rad over these 4 s (the sine itself); the closed loop
//! measured 0.071 / 0.051 rad over TCP and 0.072 / 0.051 over RTU (the adaptive law is still
//! converging in its first seconds), so the bounds 0.15 / 0.10 rad separate the two by 2x.

#[path = "bench_support.rs"]
mod support;

use std::time::Duration;

use support::*;

const SECONDS: f64 = 4.0;
/// Bounds on the measured-angle error over the 4 s (open loop: 0.3 / 0.21 rad).
const MAE_BOUND: f64 = 0.15;
const RMSE_BOUND: f64 = 0.10;

/// The two realtime loops must not share the machine's two cores with each other.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn run(link: Link, json: bool) -> (std::process::ExitStatus, String) {
    let _one_at_a_time = SERIAL.lock().unwrap_or_else(|p| p.into_inner());
    let dir = tempfile::tempdir().unwrap();
    let rig = unique("hil");
    let scenario = short_hil_sine(dir.path(), SECONDS);
    let emulator = emulator_config(dir.path(), &scenario, &link);
    let bridge = bridge_config(dir.path(), &link, &rig, "");
    let m = manifest(dir.path(), &rig, &scenario, &emulator, &bridge);
    let _clean = Iox2Cleanup;
    let mut c = sbw();
    c.arg("run").arg(&m).arg("--no-recorder");
    if json {
        c.arg("--json");
    }
    run_to_end(c, "sbw run (emulated bench)", Duration::from_secs(240))
}

#[test]
fn closed_loop_over_modbus_tcp_json() {
    alone("closed_loop_over_modbus_tcp_json", || {
        let (st, out) = run(Link::Tcp(free_ports(1)), true);
        assert!(st.success(), "sbw run failed: {st}\n{out}");
        let v: serde_json::Value = serde_json::from_str(out.trim())
            .unwrap_or_else(|e| panic!("not one JSON object ({e}): {out:?}"));
        // The same keys as `sbw sim --json`.
        for k in [
            "scenario",
            "controller",
            "windows",
            "overall",
            "steps",
            "wall_s",
        ] {
            assert!(v.get(k).is_some(), "key {k} missing: {v}");
        }
        assert_eq!(v["scenario"], "hil-sine");
        assert_eq!(v["controller"], "ait2fls");
        assert_eq!(v["steps"].as_u64(), Some((SECONDS * 1e3) as u64));
        let mae = v["overall"]["mae"].as_f64().unwrap();
        let rmse = v["overall"]["rmse"].as_f64().unwrap();
        eprintln!(
            "emulated bench over TCP, {SECONDS} s of hil-sine: MAE {mae:.4e} rad, RMSE {rmse:.4e} rad (measured angle)"
        );
        assert!(mae < MAE_BOUND, "MAE {mae} rad: {v}");
        assert!(rmse < RMSE_BOUND, "RMSE {rmse} rad: {v}");
        assert!(rmse > 0.0 && rmse <= mae);
    });
}

#[test]
fn closed_loop_over_modbus_rtu_on_a_pty_table() {
    alone("closed_loop_over_modbus_rtu_on_a_pty_table", || {
        let dir = tempfile::tempdir().unwrap();
        let link = Link::Rtu(dir.path().join(format!("{}.pty", unique("rtu"))));
        let (st, out) = run(link, false);
        assert!(st.success(), "sbw run failed: {st}\n{out}");
        eprintln!("{out}");
        let overall = out
            .lines()
            .find(|l| l.trim_start().starts_with("overall"))
            .unwrap_or_else(|| panic!("no overall row: {out}"));
        let cols: Vec<f64> = overall
            .split_whitespace()
            .skip(1)
            .map(|x| x.parse().unwrap())
            .collect();
        let (mae, rmse) = (cols[0], cols[1]);
        assert!(
            mae < MAE_BOUND && rmse < RMSE_BOUND,
            "MAE {mae}, RMSE {rmse}: {out}"
        );
        // The bridge's figures and the Table 5 comparison follow the table.
        assert!(out.contains("Modbus read_angle"), "{out}");
        assert!(out.contains("Table 5"), "{out}");
        // A 4 s cut is said not to be comparable with the 180 s of Table 5.
        assert!(out.contains("not comparable"), "{out}");
        assert!(out.contains("realtime 1000 Hz"), "{out}");
    });
}
