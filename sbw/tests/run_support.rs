//! Helpers of the multi-process tests (included with `#[path]` by the `run_*` and `node_*`
//! tests; as a test target of its own it has just one self-test).
#![allow(dead_code)]

#[path = "alone.rs"]
mod alone_impl;
pub use alone_impl::alone;

use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Output, Stdio};
use std::time::{Duration, Instant};

/// The `sbw` binary under test.
pub fn sbw() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_sbw"));
    c.current_dir(repo_root());
    c
}

/// The repository root.
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// A name no other test (or test run) uses: rig names, iceoryx2 services.
pub fn unique(prefix: &str) -> String {
    use std::sync::atomic::{AtomicU32, Ordering};
    static N: AtomicU32 = AtomicU32::new(0);
    let t = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    format!(
        "{prefix}{}x{}x{:x}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed),
        t % 0xFFFF
    )
}

/// A base port such that `base..base + n` are free on 127.0.0.1 right now. Calls from tests on
/// parallel threads of one process (`cargo test`) start their search at different places.
pub fn free_ports(n: u16) -> u16 {
    use std::sync::atomic::{AtomicU16, Ordering};
    static CALLS: AtomicU16 = AtomicU16::new(0);
    let seed = std::process::id() as u16
        ^ (std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.subsec_nanos()) as u16)
        ^ CALLS.fetch_add(1, Ordering::Relaxed).wrapping_mul(4_099);
    for attempt in 0..2000u16 {
        let base = 20_000 + (seed.wrapping_add(attempt.wrapping_mul(37)) % 40_000);
        let all_free = (0..n).all(|i| TcpListener::bind(("127.0.0.1", base + i)).is_ok());
        if all_free {
            return base;
        }
    }
    panic!("no {n} consecutive free loopback ports found");
}

/// A child process killed (SIGKILL) when dropped, also when the test fails.
#[derive(Debug)]
pub struct Guard {
    pub child: Option<Child>,
    pub what: String,
}

impl Guard {
    pub fn spawn(mut cmd: Command, what: &str) -> Guard {
        let child = cmd
            .spawn()
            .unwrap_or_else(|e| panic!("spawning {what}: {e}"));
        Guard {
            child: Some(child),
            what: what.to_owned(),
        }
    }

    pub fn pid(&self) -> u32 {
        self.child.as_ref().map_or(0, Child::id)
    }

    /// Waits for the exit (generous `timeout`), collecting stdout; panics after it.
    pub fn wait(mut self, timeout: Duration) -> Output {
        let child = self.child.as_mut().expect("child");
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(_st) = child.try_wait().expect("try_wait") {
                let child = self.child.take().expect("child");
                return child.wait_with_output().expect("output");
            }
            if Instant::now() >= deadline {
                panic!("{} did not finish within {timeout:?}", self.what);
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Sends a signal.
    pub fn signal(&self, sig: &str) {
        let _ = Command::new("kill")
            .arg(format!("-{sig}"))
            .arg(self.pid().to_string())
            .status();
    }
}

impl Drop for Guard {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// Runs a command to the end (timeout), returns (status, stdout).
pub fn run_to_end(mut cmd: Command, what: &str, timeout: Duration) -> (ExitStatus, String) {
    cmd.stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .stdin(Stdio::null());
    let out = Guard::spawn(cmd, what).wait(timeout);
    (
        out.status,
        String::from_utf8_lossy(&out.stdout).into_owned(),
    )
}

/// A 2 s (20 000 steps) cut of paper-env1 in `dir`.
pub fn short_scenario(dir: &Path) -> PathBuf {
    sbw_bench::short_scenario(dir, 1e-4, 20_000).expect("short scenario")
}

/// Samples per channel topic of an MCAP file: one per message, `rows` per column batch (the
/// `mcap` crate's reader and prost-reflect on the file's own schemas, independent of the
/// Foxglove SDK that writes the recordings and of sbw's decoder).
pub fn mcap_counts(path: &std::path::Path) -> std::collections::BTreeMap<String, u64> {
    use prost_reflect::{DescriptorPool, DynamicMessage, Value};
    let bytes = std::fs::read(path).unwrap();
    let mut counts = std::collections::BTreeMap::new();
    let mut pools: std::collections::HashMap<u16, DescriptorPool> = Default::default();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let schema = m
            .channel
            .schema
            .as_ref()
            .expect("every channel has a schema");
        let rows = if schema.name == "columnbatch.ColumnBatch" {
            // A column batch: its `rows` field, read through the schema in the file.
            let pool = pools
                .entry(schema.id)
                .or_insert_with(|| DescriptorPool::decode(schema.data.as_ref()).unwrap());
            let desc = pool.get_message_by_name(&schema.name).unwrap();
            let batch = DynamicMessage::decode(desc, m.data.as_ref()).unwrap();
            match batch.get_field_by_name("rows").as_deref() {
                Some(Value::U32(n)) => u64::from(*n),
                other => panic!("{}: rows = {other:?}", m.channel.topic),
            }
        } else {
            1
        };
        *counts.entry(m.channel.topic.clone()).or_default() += rows;
    }
    counts
}

/// The `--json` object without `wall_s` (and without `sbw run`'s `recording`).
pub fn metrics_json(stdout: &str) -> serde_json::Value {
    let mut v: serde_json::Value = serde_json::from_str(stdout.trim())
        .unwrap_or_else(|e| panic!("not one JSON object ({e}): {stdout:?}"));
    let o = v.as_object_mut().expect("object");
    o.remove("wall_s");
    o.remove("recording");
    v
}

/// The `recording` object of `sbw run --json`.
pub fn recording_json(stdout: &str) -> serde_json::Value {
    let v: serde_json::Value = serde_json::from_str(stdout.trim())
        .unwrap_or_else(|e| panic!("not one JSON object ({e}): {stdout:?}"));
    v["recording"].clone()
}

/// `sbw sim SCENARIO --json` without wall_s.
pub fn sim_json(scenario: &Path) -> serde_json::Value {
    let mut c = sbw();
    c.arg("sim").arg(scenario).arg("--json");
    let (st, out) = run_to_end(c, "sbw sim", Duration::from_secs(300));
    assert!(st.success(), "sbw sim failed: {st}");
    metrics_json(&out)
}

/// Processes whose environment says they were started by launcher `pid`.
pub fn children_of_launcher(pid: u32) -> Vec<u32> {
    let needle = format!("SBW_LAUNCHER_PID={pid}");
    let mut found = Vec::new();
    let Ok(dir) = std::fs::read_dir("/proc") else {
        return found;
    };
    for e in dir.flatten() {
        let Ok(p) = e.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(env) = std::fs::read(format!("/proc/{p}/environ")) else {
            continue;
        };
        if env.split(|b| *b == 0).any(|kv| kv == needle.as_bytes()) {
            // A zombie has no environ left to read; this one is alive.
            found.push(p);
        }
    }
    found
}

#[test]
fn free_ports_are_free() {
    // Alone: a graph of processes started by another test meanwhile takes ports of its own.
    alone("free_ports_are_free", || {
        let base = free_ports(3);
        for i in 0..3 {
            assert!(TcpListener::bind(("127.0.0.1", base + i)).is_ok());
        }
        assert_ne!(unique("a"), unique("a"));
    });
}
