//! `sbw identify` on a real recording: the identification excitation run by `sbw run` (plant,
//! PID and recorder as processes over iceoryx2) on the HIL stand-in rig, whose parameters are
//! known. The static parameters come back within 2 %, σ0 and σ1 within 10 %, and the
//! identified scenario reproduces the recorded tracking RMSE within 5 %; the emulator file it
//! writes serves.

#[path = "run_support.rs"]
mod support;

use std::time::Duration;

use serde_json::Value;
use support::*;

const LONG: Duration = Duration::from_secs(900);

fn parameter(id: &Value, name: &str) -> f64 {
    id["parameters"]
        .as_array()
        .and_then(|ps| ps.iter().find(|p| p["name"] == name))
        .and_then(|p| p["value"].as_f64())
        .unwrap_or_else(|| panic!("no parameter {name} in {id}"))
}

fn rmse(v: &Value) -> f64 {
    v["overall"]["rmse"].as_f64().expect("overall.rmse")
}

/// The rig of deploy/scenarios/identify-excitation.toml: Section 5 mechanics (J_e = 5.258,
/// B_e = 16.2, η = 950), LuGre F_c 25, F_s 30, v_s 0.03, σ2 30, σ0 39000, σ1 780, 2 mrad noise.
const TRUTH: [(&str, f64, f64); 8] = [
    ("j_e", 5.258, 0.02),
    ("viscous", 46.2, 0.02),
    ("eta", 950.0, 0.02),
    ("fc", 25.0, 0.02),
    ("fs", 30.0, 0.02),
    ("vs", 0.03, 0.1),
    ("sigma0", 39_000.0, 0.10),
    ("sigma1", 780.0, 0.10),
];

#[test]
fn identifies_the_rig_of_a_recorded_excitation() {
    alone("identifies_the_rig_of_a_recorded_excitation", || {
        let dir = tempfile::tempdir().unwrap();
        let rig = unique("id");
        let mut run = sbw();
        run.args([
            "run",
            "deploy/launch/identify.toml",
            "--rig",
            &rig,
            "--json",
        ])
        .arg("--out")
        .arg(dir.path());
        let (st, stdout) = run_to_end(run, "sbw run identify", LONG);
        assert!(st.success(), "sbw run failed: {st}");
        let recorded = metrics_json(&stdout);
        let rec = dir.path().join(format!("{rig}.mcap"));
        let out = dir.path().join("identified");
        let mut id = sbw();
        id.arg("identify")
            .arg(&rec)
            .args([
                "--model",
                "lugre",
                "--emulator",
                "deploy/emulator/bench.toml",
                "--json",
            ])
            .arg("--out")
            .arg(&out);
        let (st, stdout) = run_to_end(id, "sbw identify", LONG);
        assert!(st.success(), "sbw identify failed: {st}");
        let id: Value = serde_json::from_str(stdout.trim()).expect("one JSON object");
        for (name, truth, tol) in TRUTH {
            let got = parameter(&id, name);
            let err = (got / truth - 1.0).abs();
            eprintln!(
                "{name:8} true {truth:10.4} identified {got:12.6} ({:.2} %)",
                100.0 * err
            );
            assert!(err <= tol, "{name}: {got} vs {truth}");
        }
        let noise = id["sensor"]["noise_std"].as_f64().unwrap();
        assert!((noise / 2e-3 - 1.0).abs() < 0.05, "noise {noise}");
        assert_eq!(id["model"], "lugre");
        assert_eq!(id["converged"], true, "{id}");
        for f in [
            "scenario.toml",
            "emulator.toml",
            "identify.png",
            "identify.svg",
            "identified.json",
        ] {
            assert!(out.join(f).is_file(), "{f} not written");
        }
        // The identified scenario closes the loop as the recorded run did.
        let sim = sim_json(&out.join("scenario.toml"));
        let (a, b) = (rmse(&sim), rmse(&recorded));
        assert!(
            (a / b - 1.0).abs() <= 0.05,
            "RMSE on the identified rig {a} vs recorded {b}"
        );
        // The emulator file serves the identified rig.
        let mut emu = sbw();
        emu.arg("emulator")
            .arg("--config")
            .arg(out.join("emulator.toml"))
            .args(["--tcp", "127.0.0.1:0", "--duration", "0.2", "--json"]);
        let (st, _) = run_to_end(emu, "sbw emulator", Duration::from_secs(60));
        assert!(
            st.success(),
            "sbw emulator on the identified rig failed: {st}"
        );
    });
}

#[test]
fn refuses_bad_input_with_a_reason() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("none.mcap");
    let out = sbw()
        .arg("identify")
        .arg(&missing)
        .output()
        .expect("sbw identify");
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("none.mcap"), "{err}");
    let junk = dir.path().join("junk.mcap");
    std::fs::write(&junk, b"not a recording").unwrap();
    let out = sbw()
        .arg("identify")
        .arg(&junk)
        .args(["--from", "5", "--to", "1"])
        .output()
        .expect("sbw identify");
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("junk.mcap"), "{err}");
    let out = sbw()
        .args(["identify", "x.mcap", "--emulator", "e.toml"])
        .output()
        .expect("sbw identify");
    assert!(
        !out.status.success(),
        "--emulator without --out must be refused"
    );
}
