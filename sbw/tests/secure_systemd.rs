//! The systemd units of deploy/systemd/: `systemd-analyze verify` accepts them (with
//! the binary path pointed at the `sbw` under test; skipped where systemd-analyze is missing),
//! and each keeps the properties the deployment relies on (restart policy with limits, the
//! iceoryx2 caveats, a dedicated user, configs under /etc/sbw, the command exists in `sbw`).

use std::path::{Path, PathBuf};
use std::process::Command;

fn units() -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/systemd");
    let mut v: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "service"))
        .collect();
    v.sort();
    v
}

/// `Key=value` lines of a unit, in order.
fn settings(text: &str) -> Vec<(String, String)> {
    text.lines()
        .map(str::trim)
        .filter(|l| !l.starts_with('#') && !l.starts_with('['))
        .filter_map(|l| l.split_once('='))
        .map(|(k, v)| (k.trim().to_owned(), v.trim().to_owned()))
        .collect()
}

fn get<'a>(s: &'a [(String, String)], key: &str) -> Option<&'a str> {
    s.iter()
        .rev()
        .find(|(k, _)| k == key)
        .map(|(_, v)| v.as_str())
}

#[test]
fn units_have_the_deployment_properties() {
    let units = units();
    let names: Vec<String> = units
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    for required in ["sbw-bridge.service", "sbw-controller.service"] {
        assert!(names.iter().any(|n| n == required), "{required} missing");
    }
    for u in &units {
        let name = u.display();
        let text = std::fs::read_to_string(u).unwrap();
        let s = settings(&text);
        assert_eq!(get(&s, "Restart"), Some("on-failure"), "{name}");
        let burst: u32 = get(&s, "StartLimitBurst")
            .expect("StartLimitBurst")
            .parse()
            .unwrap();
        assert!((1..=10).contains(&burst), "{name}: StartLimitBurst {burst}");
        assert!(get(&s, "StartLimitIntervalSec").is_some(), "{name}");
        assert_eq!(
            get(&s, "RemoveIPC"),
            Some("no"),
            "{name}: iceoryx2 needs RemoveIPC=no"
        );
        assert_eq!(get(&s, "User"), Some("sbw"), "{name}: dedicated user");
        assert_eq!(get(&s, "NoNewPrivileges"), Some("yes"), "{name}");
        let exec = get(&s, "ExecStart").expect("ExecStart");
        assert!(exec.starts_with("/usr/local/bin/sbw "), "{name}: {exec}");
        let config = exec.split_whitespace().last().unwrap();
        assert!(config.starts_with("/etc/sbw/"), "{name}: config {config}");
        // Units whose processes may share iceoryx2 memory with others keep /dev/shm and /tmp
        // common with them.
        if exec.contains(" node ") {
            assert_eq!(
                get(&s, "PrivateTmp"),
                Some("no"),
                "{name}: /tmp/iceoryx2 shared"
            );
            assert_eq!(
                get(&s, "PrivateDevices"),
                Some("no"),
                "{name}: /dev/shm shared"
            );
            assert!(text.contains("ReadWritePaths=/dev/shm"), "{name}");
        }
        // The command line exists in this sbw: `sbw <args up to --config> --help` succeeds.
        let args: Vec<&str> = exec
            .split_whitespace()
            .skip(1)
            .take_while(|a| *a != "--config")
            .collect();
        let st = Command::new(env!("CARGO_BIN_EXE_sbw"))
            .args(&args)
            .arg("--help")
            .output()
            .unwrap();
        assert!(
            st.status.success(),
            "{name}: `sbw {} --help` failed: {}",
            args.join(" "),
            String::from_utf8_lossy(&st.stderr)
        );
    }
}

#[test]
fn systemd_analyze_verify_accepts_the_units() {
    let Ok(v) = Command::new("systemd-analyze").arg("--version").output() else {
        eprintln!("SKIPPED: systemd-analyze is not installed here");
        return;
    };
    if !v.status.success() {
        eprintln!("SKIPPED: systemd-analyze does not run here");
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let exe = env!("CARGO_BIN_EXE_sbw");
    let mut copies = Vec::new();
    for u in units() {
        let text = std::fs::read_to_string(&u).unwrap();
        let p = tmp.path().join(u.file_name().unwrap());
        std::fs::write(&p, text.replace("/usr/local/bin/sbw", exe)).unwrap();
        copies.push(p);
    }
    let out = Command::new("systemd-analyze")
        .arg("verify")
        .args(&copies)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    eprintln!("systemd-analyze verify: {stderr}");
    assert!(
        out.status.success(),
        "systemd-analyze verify failed: {stderr}"
    );
    // Warnings about our units (unknown keys, bad values) print but do not fail the verify.
    for c in &copies {
        let name = c.file_name().unwrap().to_string_lossy();
        let ours: Vec<&str> = stderr.lines().filter(|l| l.contains(&*name)).collect();
        assert!(
            ours.is_empty(),
            "systemd-analyze complains about {name}: {ours:?}"
        );
    }
}
