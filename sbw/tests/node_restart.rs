//! Supervisor restart policy: SIGKILL of the realtime controller is detected by
//! `sbw run`, the dead node's iceoryx2 resources are removed, the controller is started again
//! (`restart = "on_failure"` in deploy/launch/realtime.toml) and the loop resumes: commands
//! answer samples up to the end of the run. Meanwhile the plant's command-timeout policy
//! zeroed the torque (NodeStatus.timeouts > 0).

#[path = "run_support.rs"]
mod support;

use std::process::Stdio;
use std::time::{Duration, Instant};

use support::*;

fn cmdline(pid: u32) -> String {
    std::fs::read(format!("/proc/{pid}/cmdline"))
        .map(|b| String::from_utf8_lossy(&b).replace('\0', " "))
        .unwrap_or_default()
}

/// Column `name` of a recorder CSV, as strings.
fn column(path: &std::path::Path, name: &str) -> Vec<String> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let i = header
        .iter()
        .position(|h| *h == name)
        .unwrap_or_else(|| panic!("{}: no column {name}", path.display()));
    lines
        .map(|l| l.split(',').nth(i).unwrap_or("").to_owned())
        .collect()
}

#[test]
fn a_killed_realtime_controller_is_restarted_and_the_loop_resumes() {
    alone(
        "a_killed_realtime_controller_is_restarted_and_the_loop_resumes",
        || {
            let dir = tempfile::tempdir().unwrap();
            // 1 kHz for 8 s of wall time.
            let steps = 8_000u64;
            let scenario = sbw_bench::short_scenario(dir.path(), 1e-3, steps).unwrap();
            let rig = unique("rs");
            let mut c = sbw();
            c.arg("run")
                .arg("deploy/launch/realtime.toml")
                .arg("--scenario")
                .arg(&scenario)
                .arg("--rig")
                .arg(&rig)
                .arg("--out")
                .arg(dir.path())
                .arg("--csv")
                .stdout(Stdio::piped())
                .stdin(Stdio::null());
            let g = Guard::spawn(c, "sbw run (realtime)");
            let pid = g.pid();
            let deadline = Instant::now() + Duration::from_secs(120);
            let controller = loop {
                let found = children_of_launcher(pid)
                    .into_iter()
                    .find(|p| cmdline(*p).contains(" node controller "));
                if let Some(p) = found {
                    break p;
                }
                assert!(Instant::now() < deadline, "the controller did not start");
                std::thread::sleep(Duration::from_millis(20));
            };
            // Let the loop run (start handshake, then a bit), then kill the controller.
            std::thread::sleep(Duration::from_millis(2500));
            assert!(
                std::path::Path::new(&format!("/proc/{controller}")).exists(),
                "the controller exited by itself"
            );
            let _ = std::process::Command::new("kill")
                .arg("-KILL")
                .arg(controller.to_string())
                .status();
            // A new controller process appears.
            let deadline = Instant::now() + Duration::from_secs(60);
            let restarted = loop {
                let found = children_of_launcher(pid)
                    .into_iter()
                    .find(|p| *p != controller && cmdline(*p).contains(" node controller "));
                if let Some(p) = found {
                    break p;
                }
                assert!(
                    Instant::now() < deadline,
                    "the killed controller was not restarted"
                );
                std::thread::sleep(Duration::from_millis(20));
            };
            assert_ne!(restarted, controller);
            let out = g.wait(Duration::from_secs(300));
            assert!(out.status.success(), "sbw run failed: {:?}", out.status);
            let table = String::from_utf8_lossy(&out.stdout);
            assert!(table.contains("realtime"), "{table}");

            // The loop resumed: the last commands answer samples near the end of the run.
            let answers: Vec<u64> =
                column(&dir.path().join(format!("{rig}-command.csv")), "answers")
                    .iter()
                    .map(|a| a.parse().unwrap())
                    .collect();
            let last = *answers.iter().max().expect("commands were recorded");
            assert!(
                last + 100 >= steps,
                "the last command answers sample {last} of {steps}: the loop did not resume"
            );
            // Two incarnations: the command sequence counter started again from 0.
            let seq: Vec<u64> = column(&dir.path().join(format!("{rig}-command.csv")), "sequence")
                .iter()
                .map(|a| a.parse().unwrap())
                .collect();
            assert!(
                seq.windows(2).any(|w| w[1] < w[0]),
                "no second controller incarnation in the recording"
            );
            // The plant's command-timeout policy acted while no controller answered.
            let timeouts: Vec<u64> = column(
                &dir.path().join(format!("{rig}-status-plant.csv")),
                "timeouts",
            )
            .iter()
            .map(|a| a.parse().unwrap())
            .collect();
            assert!(
                timeouts.last().copied().unwrap_or(0) > 0,
                "the plant never zeroed the torque of the dead controller: {timeouts:?}"
            );
        },
    );
}
