//! `sbw control`: the operator command reaches a subscriber of the rig's control topic (over
//! iceoryx2, as a separate process), and fails clearly when nobody listens.

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use sbw_bus::{Bus, BusConfig, TransportKind};
use sbw_schemas::{Control, ControlCommand, Signal, Topic};

fn node_config(dir: &Path, rig: &str) -> std::path::PathBuf {
    let scenario =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/scenarios/paper-env1.toml");
    let path = dir.join("controller.toml");
    std::fs::write(
        &path,
        format!(
            "name = \"controller\"\nrig = {rig:?}\nnode_id = 2\nscenario = {:?}\n[bus]\ntransport = \"iceoryx2\"\n",
            scenario.display().to_string()
        ),
    )
    .unwrap();
    path
}

/// Kills the child however the test ends.
struct KillOnDrop(std::process::Child);

impl Drop for KillOnDrop {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

trait StderrText {
    fn wait_with_output_ref(&mut self) -> String;
}

impl StderrText for std::process::Child {
    fn wait_with_output_ref(&mut self) -> String {
        use std::io::Read;
        let _ = self.wait();
        let mut s = String::new();
        if let Some(e) = self.stderr.as_mut() {
            let _ = e.read_to_string(&mut s);
        }
        s
    }
}

fn unique_rig(tag: &str) -> String {
    format!("ctl{tag}{}", std::process::id())
}

#[test]
fn estop_reaches_the_rig() {
    let dir = tempfile::tempdir().unwrap();
    let rig = unique_rig("a");
    let cfg = node_config(dir.path(), &rig);
    let bus = Bus::new(
        &BusConfig {
            transport: TransportKind::Iceoryx2,
            ..Default::default()
        },
        7,
    )
    .unwrap();
    let mut sub = bus
        .subscriber::<Control>(&Topic::new(&rig, Signal::Control).unwrap())
        .unwrap();
    // The receiver reads while `sbw control` lingers (as a rig node polls its control topic).
    let child = Command::new(env!("CARGO_BIN_EXE_sbw"))
        .args(["control", "estop", "--target", "3", "--wait-s", "30"])
        .args(["--linger-ms", "20000", "--config"])
        .arg(&cfg)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut child = KillOnDrop(child);
    let deadline = Instant::now() + Duration::from_secs(30);
    let got = sub.recv_deadline(deadline).unwrap();
    let _ = child.0.kill();
    let out = child.0.wait_with_output_ref();
    let got = got.unwrap_or_else(|| panic!("no Control message arrived; stderr: {out}"));
    assert_eq!(got.message.command, ControlCommand::EStop);
    assert_eq!(got.message.target, Some(3));
}

#[test]
fn nobody_listening_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let rig = unique_rig("b");
    let cfg = node_config(dir.path(), &rig);
    let out = Command::new(env!("CARGO_BIN_EXE_sbw"))
        .args(["control", "enable", "--wait-s", "0.2", "--config"])
        .arg(&cfg)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no node subscribes to sbw/"), "{err}");
}

#[test]
fn bad_config_is_named() {
    let out = Command::new(env!("CARGO_BIN_EXE_sbw"))
        .args(["control", "stop", "--config", "/nonexistent/sbw-node.toml"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("/nonexistent/sbw-node.toml"), "{err}");
}
