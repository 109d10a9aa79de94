//! The `sbw` binary: `sim --json` shape and determinism, error messages for bad scenario files,
//! sweep path errors and divergence reporting.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn sbw(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_sbw"))
        .args(args)
        .env("RUST_LOG", "error")
        .output()
        .expect("the sbw binary runs")
}

fn scenarios() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/scenarios")
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A scenario file in a temporary directory.
fn temp_scenario(dir: &tempfile::TempDir, name: &str, text: &str) -> String {
    let p = dir.path().join(name);
    std::fs::write(&p, text).expect("write scenario");
    p.display().to_string()
}

fn without_wall(mut v: serde_json::Value) -> serde_json::Value {
    v.as_object_mut().expect("object").remove("wall_s");
    v
}

#[test]
fn sim_json_is_one_object_with_the_documented_keys() {
    let f = scenarios().join("clean-road.toml");
    let o = sbw(&["sim", f.to_str().unwrap(), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert_eq!(text.trim().lines().count(), 1, "exactly one line: {text}");
    let v: serde_json::Value = serde_json::from_str(text.trim()).expect("valid JSON");
    let keys: Vec<&str> = v.as_object().unwrap().keys().map(String::as_str).collect();
    let mut sorted = keys.clone();
    sorted.sort_unstable();
    assert_eq!(
        sorted,
        [
            "controller",
            "overall",
            "scenario",
            "steps",
            "wall_s",
            "windows"
        ]
    );
    assert_eq!(v["scenario"], "clean-road");
    assert_eq!(v["controller"], "ait2fls");
    assert_eq!(v["steps"], 600_000);
    let windows = v["windows"].as_array().unwrap();
    assert_eq!(windows.len(), 2);
    for w in windows {
        let mut k: Vec<&str> = w.as_object().unwrap().keys().map(String::as_str).collect();
        k.sort_unstable();
        assert_eq!(k, ["end_s", "mae", "rmse", "sd", "start_s", "variance"]);
        assert!(w["mae"].as_f64().unwrap() > 0.0);
    }
    assert!(v["overall"]["rmse"].as_f64().unwrap() > 0.0);
}

/// A shipped scenario cut from `from` to `to` seconds, its metric windows with it.
fn cut(base: &str, from: &str, to: &str) -> String {
    let text = base
        .replace(&format!("duration = {from}"), &format!("duration = {to}"))
        .replace(&format!("end_s = {from}"), &format!("end_s = {to}"));
    assert!(
        text.contains(&format!("end_s = {to}")),
        "the scenario changed: update the cut"
    );
    text
}

#[test]
fn same_seed_same_json_other_seed_other_json() {
    let dir = tempfile::tempdir().unwrap();
    let base = std::fs::read_to_string(scenarios().join("worst-case.toml")).unwrap();
    let short = cut(&base, "60.0", "5.0");
    let a = temp_scenario(&dir, "a.toml", &short);
    let b = temp_scenario(&dir, "b.toml", &short.replacen("seed = 0 ", "seed = 7 ", 1));
    let run = |f: &str| {
        let o = sbw(&["sim", f, "--json"]);
        assert!(o.status.success(), "{}", stderr(&o));
        serde_json::from_slice::<serde_json::Value>(&o.stdout).expect("JSON")
    };
    let first = without_wall(run(&a));
    let second = without_wall(run(&a));
    assert_eq!(
        serde_json::to_string(&first).unwrap(),
        serde_json::to_string(&second).unwrap(),
        "same seed must give byte-identical JSON apart from wall_s"
    );
    let other = without_wall(run(&b));
    assert_ne!(first, other, "another noise seed must change the metrics");
}

#[test]
fn table_output_and_controller_override() {
    let f = scenarios().join("nastsm-case1.toml");
    let o = sbw(&["sim", f.to_str().unwrap(), "--controller", "pid"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let t = stdout(&o);
    assert!(t.contains("controller pid (PID)"), "{t}");
    assert!(
        t.contains("[0, 100]") && t.contains("(100, 200]") && t.contains("overall"),
        "{t}"
    );
    let o = sbw(&["sim", f.to_str().unwrap(), "--controller", "lqr"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("lqr"), "{}", stderr(&o));
}

#[test]
fn out_writes_csv_and_figures() {
    let dir = tempfile::tempdir().unwrap();
    let base = std::fs::read_to_string(scenarios().join("paper-env1.toml")).unwrap();
    let f = temp_scenario(&dir, "s.toml", &cut(&base, "180.0", "2.0"));
    let out = dir.path().join("out");
    let o = sbw(&["sim", &f, "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = std::fs::read_to_string(out.join("paper-env1-ait2fls.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    for col in [
        "t",
        "delta",
        "delta_d",
        "e",
        "e_hat1",
        "e_hat2",
        "tau_sm",
        "tau_c",
        "tau_r",
        "theta_1",
        "theta_5",
        "zeta",
        "varpi_hat",
        "sigma",
        "tau_fric",
    ] {
        assert!(
            header.split(',').any(|c| c == col),
            "column {col} in {header}"
        );
    }
    // 2 s at 1 ms, plus t = 0.
    assert_eq!(csv.lines().count(), 1 + 2001);
    for ext in ["png", "svg"] {
        let p = out.join(format!("paper-env1-ait2fls.{ext}"));
        assert!(
            std::fs::metadata(&p)
                .map(|m| m.len() > 1000)
                .unwrap_or(false),
            "{}",
            p.display()
        );
    }
}

/// Runs `sim` on a bad file and returns stderr, asserting failure without a panic.
fn bad(text: &str) -> String {
    let dir = tempfile::tempdir().unwrap();
    let f = temp_scenario(&dir, "bad.toml", text);
    let o = sbw(&["sim", &f]);
    assert!(!o.status.success(), "must fail: {text}");
    let e = stderr(&o);
    assert!(!e.contains("panicked"), "{e}");
    assert!(e.contains("bad.toml"), "names the file: {e}");
    e
}

const HEAD: &str = "name = \"t\"\nts = 1e-4\nduration = 0.1\n";

#[test]
fn bad_scenarios_name_file_line_and_field() {
    let e = bad("name = \"t\"\nduration = 0.1\n");
    assert!(
        e.contains("field `ts`") && e.contains("missing field"),
        "{e}"
    );

    let e = bad("name = \"t\"\nts = \"fast\"\nduration = 0.1\n");
    assert!(
        e.contains("bad.toml:2:") && e.contains("field `ts`") && e.contains("invalid type"),
        "{e}"
    );

    let e = bad(&format!("{HEAD}[controller]\ndefault = \"lqr\"\n"));
    assert!(
        e.contains("bad.toml:5:") && e.contains("field `controller.default`") && e.contains("lqr"),
        "{e}"
    );

    let e = bad(&format!("{HEAD}[plant.params]\neta = nan\n"));
    assert!(
        e.contains("bad.toml:5:") && e.contains("field `plant.params.eta`") && e.contains("finite"),
        "{e}"
    );

    let e = bad(&format!("{HEAD}[plant.params]\neta = 950.0\nkk = 18.0\n"));
    assert!(
        e.contains("bad.toml:6:") && e.contains("unknown field `kk`"),
        "{e}"
    );

    let e = bad(&format!("{HEAD}[controller.ait2fls]\ngamma1 = -1.0\n"));
    assert!(
        e.contains("field `controller.ait2fls.gamma1`") && e.contains("-1"),
        "{e}"
    );

    let e = bad(&format!(
        "{HEAD}[[plant.friction.segments]]\nstart = 0.0\nmodel = \"lugre\"\nfc = 30.0\nfs = 20.0\n"
    ));
    assert!(
        e.contains("plant.friction.segments[0].fs") && e.contains("bad.toml:"),
        "{e}"
    );

    let o = sbw(&["sim", "/nonexistent/s.toml"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("/nonexistent/s.toml"), "{}", stderr(&o));
}

#[test]
fn sweep_reports_bad_paths_and_divergence() {
    let f = scenarios().join("clean-road.toml");
    let f = f.to_str().unwrap();
    let o = sbw(&["sweep", f, "--vary", "plant.friction.segments[4].sigma2=1"]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("index [4] is out of range"),
        "{}",
        stderr(&o)
    );
    let o = sbw(&["sweep", f, "--vary", "ts.x=1"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("not a table"), "{}", stderr(&o));
    let o = sbw(&["sweep", f, "--vary", "eta"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("PARAM=V1,V2"), "{}", stderr(&o));
    // A misspelt field: every variant invalid, named.
    let o = sbw(&["sweep", f, "--vary", "plant.params.etaa=1,2", "--json"]);
    assert!(!o.status.success());
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
    for r in v["runs"].as_array().unwrap() {
        assert_eq!(r["status"], "invalid");
        assert!(r["error"].as_str().unwrap().contains("etaa"), "{r}");
    }
    // A run that leaves the divergence bound is stopped and reported as diverged, not as numbers.
    let dir = tempfile::tempdir().unwrap();
    let base = std::fs::read_to_string(scenarios().join("paper-env1.toml")).unwrap();
    let s = temp_scenario(&dir, "s.toml", &cut(&base, "180.0", "5.0"));
    let o = sbw(&[
        "sweep",
        &s,
        "--vary",
        "divergence.max_angle=10.0,0.1",
        "--vary",
        "controller=ait2fls,at1fls",
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
    let runs = v["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 4);
    for r in runs {
        let bound = r["params"]["divergence.max_angle"].as_str().unwrap();
        if bound == "10.0" {
            assert_eq!(r["status"], "ok", "{r}");
            assert!(r["overall"]["rmse"].as_f64().unwrap() < 1e-2);
        } else {
            assert_eq!(r["status"], "diverged", "{r}");
            assert!(r.get("overall").is_none());
            assert!(
                r["diverged"]["reason"]
                    .as_str()
                    .unwrap()
                    .contains("max_angle"),
                "{r}"
            );
            assert!(r["diverged"]["t"].as_f64().unwrap() < 5.0);
        }
    }
}

#[test]
fn help_explains_every_command() {
    let o = sbw(&["--help"]);
    let h = stdout(&o);
    for cmd in ["sim", "reproduce", "sweep", "Examples"] {
        assert!(h.contains(cmd), "{h}");
    }
    let o = sbw(&["sweep", "--help"]);
    let h = stdout(&o);
    for opt in [
        "--vary",
        "--seeds",
        "--preset",
        "--out",
        "--json",
        "plant.params.eta",
    ] {
        assert!(h.contains(opt), "{h}");
    }
}
