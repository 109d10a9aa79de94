//! SIGINT to `sbw run` stops the graph: the nodes exit, none is left behind, the recording is
//! closed properly (readable by `sbw report`), and the exit status says "interrupted".

#[path = "run_support.rs"]
mod support;

use std::process::Stdio;
use std::time::{Duration, Instant};

use support::*;

#[test]
fn sigint_stops_every_node_and_closes_the_recording() {
    alone("sigint_stops_every_node_and_closes_the_recording", || {
        let dir = tempfile::tempdir().unwrap();
        let rig = unique("s");
        let mut c = sbw();
        // The full 180 s scenario: it is interrupted long before its end.
        c.arg("run")
            .arg("--rig")
            .arg(&rig)
            .arg("--out")
            .arg(dir.path())
            .arg("--csv")
            .arg("--json")
            .stdout(Stdio::piped())
            .stdin(Stdio::null());
        let g = Guard::spawn(c, "sbw run");
        let pid = g.pid();
        // Wait until the three nodes run, then a bit of the loop.
        let deadline = Instant::now() + Duration::from_secs(120);
        while children_of_launcher(pid).len() < 3 {
            assert!(Instant::now() < deadline, "the nodes did not start");
            std::thread::sleep(Duration::from_millis(50));
        }
        // The loop runs once the recorder writes samples (its CSV is buffered: > 8 KiB on disk
        // means about a hundred rows). On a loaded machine the start handshake can take seconds;
        // a SIGINT before the start is a different case (no metrics to print).
        let csv = dir.path().join(format!("{rig}-sensor.csv"));
        while std::fs::metadata(&csv).map_or(0, |m| m.len()) < 16 * 1024 {
            assert!(Instant::now() < deadline, "the loop did not start");
            std::thread::sleep(Duration::from_millis(50));
        }
        std::thread::sleep(Duration::from_millis(500));
        let nodes = children_of_launcher(pid);
        assert_eq!(nodes.len(), 3, "{nodes:?}");
        g.signal("INT");
        let out = g.wait(Duration::from_secs(120));
        assert_eq!(out.status.code(), Some(130), "{:?}", out.status);
        // Interrupted runs still print their (partial) metrics object.
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
        assert!(v["steps"].as_u64().unwrap() > 0);
        assert!(v["steps"].as_u64().unwrap() < 1_800_000);
        for p in &nodes {
            assert!(
                !std::path::Path::new(&format!("/proc/{p}")).exists() || is_zombie(*p),
                "node {p} still runs"
            );
        }
        let rec = dir.path().join(format!("{rig}.mcap"));
        let mut r = sbw();
        r.arg("report").arg(&rec).arg("--json");
        let (st, report) = run_to_end(r, "sbw report", Duration::from_secs(300));
        assert!(
            st.success(),
            "the interrupted recording is not readable: {st}"
        );
        let rv = metrics_json(&report);
        assert!(rv["steps"].as_u64().unwrap() > 0);
    });
}

fn is_zombie(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .map(|s| s.split_whitespace().nth(2) == Some("Z"))
        .unwrap_or(true)
}

#[test]
fn killing_the_launcher_takes_the_nodes_with_it() {
    alone("killing_the_launcher_takes_the_nodes_with_it", || {
        let dir = tempfile::tempdir().unwrap();
        let rig = unique("k");
        let mut c = sbw();
        c.arg("run")
            .arg("--rig")
            .arg(&rig)
            .arg("--out")
            .arg(dir.path())
            .arg("--no-recorder")
            .stdout(Stdio::null())
            .stdin(Stdio::null());
        let g = Guard::spawn(c, "sbw run");
        let pid = g.pid();
        let deadline = Instant::now() + Duration::from_secs(120);
        while children_of_launcher(pid).len() < 2 {
            assert!(Instant::now() < deadline, "the nodes did not start");
            std::thread::sleep(Duration::from_millis(50));
        }
        let nodes = children_of_launcher(pid);
        g.signal("KILL");
        drop(g.wait(Duration::from_secs(30)));
        // PR_SET_PDEATHSIG: each node gets SIGTERM when the launcher dies, and exits.
        let deadline = Instant::now() + Duration::from_secs(60);
        loop {
            let alive: Vec<u32> = nodes
                .iter()
                .copied()
                .filter(|p| std::path::Path::new(&format!("/proc/{p}")).exists() && !is_zombie(*p))
                .collect();
            if alive.is_empty() {
                break;
            }
            assert!(
                Instant::now() < deadline,
                "orphaned nodes still running: {alive:?}"
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    });
}
