//! A controller and a reader in Python: the `sbw-wire` package (schemas/python) installed with
//! pip into a fresh virtual environment (its PyPI dependencies too: the Zenoh binding, an MCAP
//! reader), then
//! - its example PID controller closes the loop over Zenoh in lockstep against `sbw node plant`,
//!   and the plant's metrics equal `sbw sim --controller pid` to 1e-9 relative;
//! - its example reader reads the recording of an `sbw run`: the same message counts as the
//!   Rust `mcap` reader, and the recorded e = δ_f − δ_d of every step is the controller's.

#[path = "run_support.rs"]
mod support;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

use support::*;

const LONG: Duration = Duration::from_secs(900);

/// A virtual environment in `dir` with `schemas/python[zenoh,mcap]` installed; its python.
fn venv(dir: &Path) -> PathBuf {
    let env = dir.join("venv");
    let st = Command::new("python3")
        .args(["-m", "venv"])
        .arg(&env)
        .status()
        .expect("python3 runs (CI installs it)");
    assert!(
        st.success(),
        "python3 -m venv failed: {st} (needs python3-venv)"
    );
    let python = env.join("bin/python");
    // pip builds a local package in its folder: build a copy, leave the checkout clean.
    let copy = dir.join("sbw-wire");
    let src = repo_root().join("schemas/python");
    let package_files = std::fs::read_dir(src.join("sbw_wire"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file())
        .map(|p| format!("sbw_wire/{}", p.file_name().unwrap().to_string_lossy()));
    for f in ["pyproject.toml".to_owned(), "README.md".to_owned()]
        .into_iter()
        .chain(package_files)
    {
        std::fs::create_dir_all(copy.join(&f).parent().unwrap()).unwrap();
        std::fs::copy(src.join(&f), copy.join(&f)).unwrap_or_else(|e| panic!("{f}: {e}"));
    }
    let package = format!("{}[zenoh,mcap]", copy.display());
    let mut pip = Command::new(&python);
    pip.args([
        "-m",
        "pip",
        "install",
        "--quiet",
        "--disable-pip-version-check",
    ])
    .arg(&package);
    let (st, _) = run_to_end(pip, "pip install schemas/python[zenoh,mcap]", LONG);
    assert!(st.success(), "pip install {package} failed: {st}");
    python
}

fn plant_config(rig: &str, scenario: &Path, endpoint: &str, result: &Path) -> String {
    format!(
        "name = \"plant\"\nrig = \"{rig}\"\nnode_id = 1\nscenario = \"{}\"\ncontroller_kind = \"pid\"\n\
         [sources]\nsensor = [1]\ncommand = [2]\n\
         [bus]\ntransport = \"zenoh\"\n[bus.zenoh]\nmulticast_scouting = false\nlisten = [\"{endpoint}\"]\n\
         [plant]\nmode = \"lockstep\"\nstart = \"ready\"\nwait_for = [\"controller\"]\nresult = \"{}\"\n",
        scenario.display(),
        result.display()
    )
}

/// `sbw sim SCENARIO --controller pid --json` without wall_s.
fn sim_pid(scenario: &Path) -> serde_json::Value {
    let mut c = sbw();
    c.arg("sim")
        .arg(scenario)
        .args(["--controller", "pid", "--json"]);
    let (st, out) = run_to_end(c, "sbw sim --controller pid", LONG);
    assert!(st.success(), "sbw sim failed: {st}");
    let mut v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    v.as_object_mut().unwrap().remove("wall_s");
    v
}

/// Every number in `a` within `rel` of the one at the same place in `b`; the rest equal.
fn assert_close(a: &serde_json::Value, b: &serde_json::Value, rel: f64, at: &str) {
    use serde_json::Value::*;
    match (a, b) {
        (Number(x), Number(y)) => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            assert!(
                (x - y).abs() <= rel * y.abs().max(1e-300),
                "{at}: {x} vs {y} (relative {:.1e})",
                (x - y).abs() / y.abs()
            );
        }
        (Object(x), Object(y)) => {
            assert_eq!(
                x.keys().collect::<Vec<_>>(),
                y.keys().collect::<Vec<_>>(),
                "{at}"
            );
            for (k, v) in x {
                assert_close(v, &y[k], rel, &format!("{at}.{k}"));
            }
        }
        (Array(x), Array(y)) => {
            assert_eq!(x.len(), y.len(), "{at}");
            for (i, (u, v)) in x.iter().zip(y).enumerate() {
                assert_close(u, v, rel, &format!("{at}[{i}]"));
            }
        }
        _ => assert_eq!(a, b, "{at}"),
    }
}

fn python_pid_closes_the_loop(python: &Path, dir: &Path, scenario: &Path) {
    let rig = unique("py");
    let endpoint = format!("tcp/127.0.0.1:{}", free_ports(1));
    let result = dir.join("plant-result.json");
    let cfg = dir.join("plant.toml");
    std::fs::write(&cfg, plant_config(&rig, scenario, &endpoint, &result)).unwrap();
    let mut p = sbw();
    p.args(["node", "plant", "--config"])
        .arg(&cfg)
        .stdin(Stdio::null())
        .stdout(Stdio::null());
    let plant = Guard::spawn(p, "sbw node plant");
    let mut c = Command::new(python);
    c.arg(repo_root().join("schemas/python/examples/pid_controller.py"))
        .args(["--connect", &endpoint, "--rig", &rig, "--source", "2"])
        .stdin(Stdio::null())
        .stdout(Stdio::null());
    let controller = Guard::spawn(c, "pid_controller.py");
    let out = plant.wait(LONG);
    assert!(out.status.success(), "plant failed: {:?}", out.status);
    let out = controller.wait(Duration::from_secs(120));
    assert!(
        out.status.success(),
        "pid_controller.py failed: {:?}",
        out.status
    );

    let text = std::fs::read_to_string(&result).expect("plant result");
    let r: sbw_nodes::result::PlantResult = serde_json::from_str(&text).unwrap();
    let mut got = serde_json::to_value(sbw_sim::output::SimJson::of(&r.to_run_result())).unwrap();
    got.as_object_mut().unwrap().remove("wall_s");
    let sim = sim_pid(scenario);
    assert_eq!(got["steps"], 20_000, "{got}");
    assert_close(&got, &sim, 1e-9, "metrics");
}

fn python_reads_a_recording(python: &Path, dir: &Path, scenario: &Path) {
    let rig = unique("pr");
    let out = dir.join("out");
    let mut c = sbw();
    c.arg("run")
        .arg("deploy/launch/local.toml")
        .arg("--scenario")
        .arg(scenario)
        .args(["--rig", &rig, "--transport", "iceoryx2", "--json", "--out"])
        .arg(&out);
    let (st, _) = run_to_end(c, "sbw run", LONG);
    assert!(st.success(), "sbw run failed: {st}");
    let rec = out.join(format!("{rig}.mcap"));
    let mut r = Command::new(python);
    r.arg(repo_root().join("schemas/python/examples/read_recording.py"))
        .arg(&rec)
        .arg("--json");
    let (st, stdout) = run_to_end(r, "read_recording.py", LONG);
    assert!(st.success(), "read_recording.py failed: {st}");
    let v: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    let counts = mcap_counts(&rec);
    let topics = v["topics"].as_object().unwrap();
    for (topic, &n) in &counts {
        if n > 0 {
            assert_eq!(
                topics.get(topic).and_then(|t| t.as_u64()),
                Some(n),
                "{topic}: {v}"
            );
        }
    }
    let t = &v["tracking"];
    assert_eq!(t["samples"], 20_001, "{v}");
    // Telemetry thinned to one in 10 (recorder.telemetry_every).
    assert!(t["telemetry_checked"].as_u64().unwrap() >= 2_000, "{v}");
    assert!(
        t["telemetry_max_mismatch"].as_f64().unwrap() <= 1e-12,
        "{v}"
    );
}

#[test]
fn python_controller_and_reader_against_the_real_nodes() {
    alone(
        "python_controller_and_reader_against_the_real_nodes",
        || {
            let dir = tempfile::tempdir().unwrap();
            let scenario = short_scenario(dir.path());
            let python = venv(dir.path());
            python_pid_closes_the_loop(&python, dir.path(), &scenario);
            python_reads_a_recording(&python, dir.path(), &scenario);
        },
    );
}
