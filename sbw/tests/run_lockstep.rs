//! `sbw run` in lockstep over iceoryx2 and over Zenoh gives the same metrics as `sbw sim`
//! (same scenario and seed), and `sbw report` on the recording gives them again.

#[path = "run_support.rs"]
mod support;

use std::time::Duration;

use support::*;

const LONG: Duration = Duration::from_secs(600);

fn sbw_run(
    scenario: &std::path::Path,
    out: &std::path::Path,
    transport: &str,
) -> serde_json::Value {
    let rig = unique("t");
    let mut c = sbw();
    c.arg("run")
        .arg("deploy/launch/local.toml")
        .arg("--scenario")
        .arg(scenario)
        .arg("--rig")
        .arg(&rig)
        .arg("--transport")
        .arg(transport)
        .arg("--out")
        .arg(out)
        .arg("--json");
    if transport == "zenoh" {
        c.arg("--zenoh-port").arg(free_ports(4).to_string());
    }
    let (st, stdout) = run_to_end(c, &format!("sbw run over {transport}"), LONG);
    assert!(st.success(), "sbw run over {transport} failed: {st}");
    let rec = out.join(format!("{rig}.mcap"));
    assert!(rec.is_file(), "no recording at {}", rec.display());
    // The recording reproduces the metrics (noise-free sensor: measured angle = true angle).
    let mut r = sbw();
    r.arg("report").arg(&rec).arg("--json");
    let (st, report) = run_to_end(r, "sbw report", LONG);
    assert!(st.success(), "sbw report failed: {st}");
    let run = metrics_json(&stdout);
    // The run's recording object: written per topic, nothing lost.
    let recording = recording_json(&stdout);
    assert_eq!(recording["complete"], true, "{recording}");
    for topic in ["sensor", "command", "reference", "telemetry"] {
        let t = &recording["topics"][topic];
        assert_eq!(t["lost"], 0, "{topic}: {recording}");
        assert!(
            t["written"].as_u64().unwrap_or(0) > 0,
            "{topic}: {recording}"
        );
    }
    assert_eq!(
        metrics_json(&report),
        run,
        "report of the {transport} recording differs from the run"
    );
    // An independent reader (the `mcap` crate's, not the Foxglove SDK that wrote the file)
    // counts one row per sample and per answer on their channels.
    let counts = mcap_counts(&rec);
    assert_eq!(
        counts.get(&format!("sbw/{rig}/sensor")),
        Some(&20_001),
        "{counts:?}"
    );
    assert!(
        counts[&format!("sbw/{rig}/command")] >= 20_000,
        "{counts:?}"
    );
    // The reference the run was scored against, one per sample.
    assert_eq!(
        counts.get(&format!("sbw/{rig}/reference")),
        Some(&20_001),
        "{counts:?}"
    );
    // Sequence continuity: the recorder loses nothing that reached the bus. Column 0 of every
    // CSV (`sbw report --csv`) is the header's sequence counter; each topic has one publisher,
    // counting from 0.
    let csv_dir = out.join("csv");
    let mut c = sbw();
    c.arg("report").arg(&rec).arg("--csv").arg(&csv_dir);
    let (st, _) = run_to_end(c, "sbw report --csv", LONG);
    assert!(st.success(), "sbw report --csv failed: {st}");
    let column = |signal: &str, col: usize| -> Vec<f64> {
        let csv = csv_dir.join(format!("{rig}-{signal}.csv"));
        let text =
            std::fs::read_to_string(&csv).unwrap_or_else(|e| panic!("{}: {e}", csv.display()));
        text.lines()
            .skip(1)
            .map(|l| l.split(',').nth(col).unwrap().parse().unwrap())
            .collect()
    };
    let sequences =
        |signal: &str| -> Vec<u64> { column(signal, 0).into_iter().map(|s| s as u64).collect() };
    let continuous = |signal: &str| -> usize {
        let seq = sequences(signal);
        for (i, s) in seq.iter().enumerate() {
            assert_eq!(
                *s, i as u64,
                "{transport}: {signal} frame {i} has sequence {s}: frames missing from the recording"
            );
        }
        seq.len()
    };
    // Samples 0..=N (N = 20 000): nothing that reached the bus is missing from the recording.
    assert_eq!(continuous("sensor"), 20_001);
    // Commands 0..N-1 answered every step; the answer to the final sample N may not be sent
    // (the controller can see the plant's Stop first).
    let commands = continuous("command");
    assert!(commands >= 20_000, "{commands}");
    assert_eq!(continuous("reference"), 20_001);
    // Telemetry, sent for the steps that are multiples of 10 (`controller.telemetry_every`):
    // its own sequence counts what was sent, every one recorded, none thinned by the recorder
    // (as for the commands, the final step N may go unanswered).
    let tel = &recording["topics"]["telemetry"];
    let telemetry = continuous("telemetry");
    assert!(
        (2_000..=2_001).contains(&telemetry),
        "{transport}: steps 0, 10, ..., 20 000: {telemetry}"
    );
    assert_eq!(
        tel["written"].as_u64(),
        Some(telemetry as u64),
        "{recording}"
    );
    assert_eq!(tel["thinned"].as_u64(), Some(0), "{recording}");
    let steps: Vec<f64> = (0..telemetry as u32).map(|i| f64::from(10 * i)).collect();
    assert_eq!(
        column("telemetry", 4),
        steps,
        "{transport}: telemetry answers every 10th sample"
    );
    // The recorded δ_d is the one the controller tracked: e = δ_f − δ_d at every recorded
    // telemetry step (column 4: the sample it answers).
    let (angle, delta_d) = (column("sensor", 4), column("reference", 4));
    let answers = column("telemetry", 4);
    let e = column("telemetry", 5);
    for (k, e) in answers.iter().zip(&e) {
        let k = *k as usize;
        let recorded = angle[k] - delta_d[k];
        assert!(
            (recorded - e).abs() <= 1e-12,
            "{transport}: step {k}: δ_f − δ_d = {recorded} but the controller's e = {e}"
        );
    }
    run
}

#[test]
fn lockstep_over_iceoryx2_and_zenoh_equals_sim() {
    alone("lockstep_over_iceoryx2_and_zenoh_equals_sim", || {
        let dir = tempfile::tempdir().unwrap();
        let scenario = short_scenario(dir.path());
        let sim = sim_json(&scenario);
        assert_eq!(sim["steps"], 20_000);
        let iox = sbw_run(&scenario, &dir.path().join("iox"), "iceoryx2");
        assert_eq!(iox, sim, "lockstep over iceoryx2 differs from sbw sim");
        let zenoh = sbw_run(&scenario, &dir.path().join("zenoh"), "zenoh");
        assert_eq!(zenoh, sim, "lockstep over Zenoh differs from sbw sim");
    });
}
