//! NASTSM over the bus: the plant node puts its true friction torque into
//! `SensorSample.friction_torque` and the controller node hands it to the law, so `sbw run`
//! (iceoryx2, lockstep) of NASTSM with `friction = { kind = "input" }` equals `sbw sim`. With
//! τ_fric missing on the wire (0 instead of the 10 N·m Coulomb friction) the runs would differ.

#[path = "run_support.rs"]
mod support;

use std::time::Duration;

use support::*;

/// deploy/scenarios/nastsm-case1.toml cut to 0.5 s (5 000 steps), NASTSM fed the true friction.
fn nastsm_input_scenario(dir: &std::path::Path) -> std::path::PathBuf {
    let text = std::fs::read_to_string(repo_root().join("deploy/scenarios/nastsm-case1.toml"))
        .expect("nastsm-case1.toml");
    let friction = "friction = { kind = \"coulomb\", fc = 10.0, velocity_scale = 1e-3 }";
    assert!(
        text.contains(friction),
        "the scenario changed: update this test"
    );
    let text = text
        .replace(friction, "friction = { kind = \"input\" }")
        .replace("duration = 200.0", "duration = 0.5")
        .replace("end_s = 200.0", "end_s = 0.5")
        .replace("window_s = 100.0", "window_s = 0.5");
    let path = dir.join("nastsm-input-short.toml");
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn nastsm_with_friction_input_over_iceoryx2_equals_sim() {
    alone(
        "nastsm_with_friction_input_over_iceoryx2_equals_sim",
        || {
            let dir = tempfile::tempdir().unwrap();
            let scenario = nastsm_input_scenario(dir.path());
            let sim = sim_json(&scenario);
            assert_eq!(sim["steps"], 5_000, "{sim}");
            assert_eq!(sim["controller"], "nastsm", "{sim}");
            let mut c = sbw();
            c.arg("run")
                .arg("deploy/launch/local.toml")
                .arg("--scenario")
                .arg(&scenario)
                .arg("--controller")
                .arg("nastsm")
                .arg("--rig")
                .arg(unique("na"))
                .arg("--transport")
                .arg("iceoryx2")
                .arg("--no-recorder")
                .arg("--json");
            let (st, stdout) = run_to_end(c, "sbw run (NASTSM)", Duration::from_secs(600));
            assert!(st.success(), "sbw run failed: {st}");
            assert_eq!(
                metrics_json(&stdout),
                sim,
                "NASTSM over iceoryx2 differs from sbw sim"
            );
        },
    );
}
