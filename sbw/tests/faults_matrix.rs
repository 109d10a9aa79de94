//! `sbw faults`: a few representative matrix cases as two-process (graph) tests, the `--json`
//! shape, a case that must fail, and matrix errors. Each test writes its own small matrix
//! (own Zenoh port range, short runs) that uses the shipped plans of deploy/faults/.

#[path = "alone.rs"]
mod alone;

use alone::alone;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn sbw() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_sbw"));
    c.current_dir(repo());
    c
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn plan(name: &str) -> String {
    let p = repo().join("deploy/faults").join(name);
    p.canonicalize().unwrap().display().to_string()
}

/// A matrix over the shipped realtime manifest, `duration_s` per run.
fn matrix(dir: &Path, port: u16, duration_s: f64, cases: &str) -> PathBuf {
    let manifest = repo()
        .join("deploy/launch/realtime.toml")
        .canonicalize()
        .unwrap();
    let text = format!(
        "[defaults]\nmanifest = \"{}\"\nduration_s = {duration_s}\nts = 5e-4\nzenoh_port = {port}\ntimeout_s = 120.0\n\n[[case]]\nname = \"baseline\"\nbaseline = true\n\n{cases}",
        manifest.display()
    );
    let path = dir.join("matrix.toml");
    std::fs::write(&path, text).unwrap();
    path
}

fn run(args: &[&str]) -> (Output, serde_json::Value) {
    let out = sbw().args(args).output().expect("runs sbw");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let v: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap_or_else(|e| {
        panic!(
            "stdout is not one JSON object ({e}):\n{stdout}\nstderr:\n{}",
            String::from_utf8_lossy(&out.stderr)
        )
    });
    (out, v)
}

fn case<'a>(v: &'a serde_json::Value, name: &str, transport: &str) -> &'a serde_json::Value {
    v["cases"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["name"] == name && c["transport"] == transport)
        .unwrap_or_else(|| panic!("no case {name} over {transport} in {v}"))
}

fn assert_pass(v: &serde_json::Value, name: &str, transport: &str) {
    let c = case(v, name, transport);
    assert_eq!(
        c["pass"],
        true,
        "{name} over {transport} failed: {}",
        serde_json::to_string_pretty(c).unwrap()
    );
}

#[test]
fn json_shape_sensor_loss_and_a_case_that_must_fail() {
    alone("json_shape_sensor_loss_and_a_case_that_must_fail", || {
        let dir = tempfile::tempdir().unwrap();
        let cases = format!(
            "[[case]]\nname = \"sensor-loss-5pct\"\nfaults = {{ plant = \"{}\" }}\npass = {{ mae_ratio_max = 1.5 }}\n\n\
             [[case]]\nname = \"sensor-stuck\"\nfaults = {{ plant = \"{}\" }}\npass = {{ degraded = [\"controller\"] }}\n\n\
             [[case]]\nname = \"impossible\"\nexpect = \"an MAE no controller reaches: must fail\"\npass = {{ mae_max = 1e-12 }}\n",
            plan("sensor-loss-5pct.toml"),
            plan("sensor-stuck.toml")
        );
        let m = matrix(dir.path(), 27610, 3.0, &cases);
        let out_dir = dir.path().join("out");
        let (out, v) = run(&[
            "faults",
            m.to_str().unwrap(),
            "--json",
            "--transport",
            "iceoryx2",
            "--out",
            out_dir.to_str().unwrap(),
        ]);
        let cases = v["cases"].as_array().expect("cases array");
        assert_eq!(cases.len(), 4, "{v}");
        assert_eq!(v.as_object().unwrap().len(), 1, "exactly one key: {v}");
        for c in cases {
            for key in [
                "name",
                "transport",
                "pass",
                "expect",
                "failures",
                "observed",
            ] {
                assert!(c.get(key).is_some(), "{key} missing in {c}");
            }
            assert_eq!(c["transport"], "iceoryx2");
            assert_eq!(c["observed"]["panics"], 0, "{c}");
        }
        assert_pass(&v, "baseline", "iceoryx2");
        assert_pass(&v, "sensor-loss-5pct", "iceoryx2");
        let loss = case(&v, "sensor-loss-5pct", "iceoryx2");
        let dropped = loss["observed"]["injected"]["plant"]["dropped"]
            .as_u64()
            .unwrap();
        assert!(dropped > 0, "{loss}");
        let ratio = loss["observed"]["mae_ratio"].as_f64().unwrap();
        assert!(ratio > 0.0 && ratio <= 1.5, "{ratio}");
        // A frozen angle behind a valid CRC: the controller's plausibility monitor reacts
        // (Degraded, SafeStop) and the run completes instead of diverging.
        assert_pass(&v, "sensor-stuck", "iceoryx2");
        let imp = case(&v, "impossible", "iceoryx2");
        assert_eq!(imp["pass"], false, "{imp}");
        assert!(
            imp["failures"][0].as_str().unwrap().contains("MAE"),
            "{imp}"
        );
        assert_eq!(
            out.status.code(),
            Some(1),
            "a failed case gives exit status 1"
        );
    });
}

#[test]
fn corrupt_bits_and_garbage_over_zenoh_reach_no_control_law() {
    alone(
        "corrupt_bits_and_garbage_over_zenoh_reach_no_control_law",
        || {
            let dir = tempfile::tempdir().unwrap();
            // exit = "any": realtime AIT2FLSC over Zenoh on a loaded machine can miss enough periods to
            // trip the divergence guard (a finding the full matrix reports); what this test pins down
            // is the E2E path: nothing damaged or foreign reaches the law or the recording.
            let cases = format!(
                "[[case]]\nname = \"corrupt-bits\"\nfaults = {{ plant = \"{p}\", controller = \"{p}\" }}\npass = {{ exit = \"any\" }}\n\n\
             [[case]]\nname = \"garbage\"\ngarbage = {{ at_s = 0.5, frames = 100, seed = 3 }}\npass = {{ exit = \"any\" }}\n",
                p = plan("corrupt-bits.toml")
            );
            let m = matrix(dir.path(), 27650, 3.0, &cases);
            let out_dir = dir.path().join("out");
            let (out, v) = run(&[
                "faults",
                m.to_str().unwrap(),
                "--json",
                "--transport",
                "zenoh",
                "--filter",
                "r",
                "--out",
                out_dir.to_str().unwrap(),
            ]);
            assert_pass(&v, "corrupt-bits", "zenoh");
            assert_pass(&v, "garbage", "zenoh");
            let c = case(&v, "corrupt-bits", "zenoh");
            assert!(
                c["observed"]["injected"]["plant"]["corrupted"]
                    .as_u64()
                    .unwrap()
                    > 0
            );
            assert_eq!(c["observed"]["answers_to_rejected"], 0);
            let g = case(&v, "garbage", "zenoh");
            assert_eq!(g["observed"]["garbage"]["sensor"], 100, "{g}");
            assert!(out.status.success());
        },
    );
}

#[test]
fn kill_of_the_controller_is_survived_and_kill_of_the_plant_stops_cleanly() {
    alone(
        "kill_of_the_controller_is_survived_and_kill_of_the_plant_stops_cleanly",
        || {
            let dir = tempfile::tempdir().unwrap();
            let cases = "[[case]]\nname = \"kill-controller\"\nkill = { node = \"controller\", at_s = 1.0 }\npass = { restarted = [\"controller\"], timeouts = [\"plant\"] }\n\n\
                     [[case]]\nname = \"kill-plant\"\nkill = { node = \"plant\", at_s = 1.0 }\npass = { exit = \"failure\" }\n";
            let m = matrix(dir.path(), 27690, 3.0, cases);
            let out_dir = dir.path().join("out");
            let (_, v) = run(&[
                "faults",
                m.to_str().unwrap(),
                "--json",
                "--transport",
                "iceoryx2",
                "--filter",
                "kill",
                "--out",
                out_dir.to_str().unwrap(),
            ]);
            assert_pass(&v, "kill-controller", "iceoryx2");
            assert_pass(&v, "kill-plant", "iceoryx2");
            for name in ["kill-controller", "kill-plant"] {
                let c = case(&v, name, "iceoryx2");
                assert!(c["observed"]["killed"].is_string(), "{c}");
                assert_eq!(
                    c["observed"]["leftover"].as_array().unwrap().len(),
                    0,
                    "{c}"
                );
            }
        },
    );
}

#[test]
fn bad_matrices_are_rejected_naming_file_and_field() {
    alone("bad_matrices_are_rejected_naming_file_and_field", || {
        let out = sbw()
            .args(["faults", "/nonexistent/matrix.toml"])
            .output()
            .unwrap();
        assert!(!out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("/nonexistent/matrix.toml"), "{err}");
        let dir = tempfile::tempdir().unwrap();
        let bad = dir.path().join("bad.toml");
        std::fs::write(
            &bad,
            "[[case]]\nname = \"x\"\nkill = { node = \"controller\", at_s = nan }\n",
        )
        .unwrap();
        let out = sbw()
            .args(["faults", bad.to_str().unwrap()])
            .output()
            .unwrap();
        assert!(!out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains("kill.at_s = NaN") && err.contains("bad.toml"),
            "{err}"
        );
        let out = sbw()
            .args(["faults", "--filter", "no-such-case"])
            .output()
            .unwrap();
        assert!(!out.status.success());
        assert!(String::from_utf8_lossy(&out.stderr).contains("no case matches"));
    });
}
