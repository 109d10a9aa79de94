//! Helpers of the multi-process tests: unique names, free ports, child processes that are
//! always killed.

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

use sbw_bus::BusConfig;

/// A rig name unique to this process, call and run: pid + counter + random.
pub fn unique_rig() -> String {
    static N: AtomicU32 = AtomicU32::new(0);
    format!(
        "t{}x{}x{:08x}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed),
        rand::random::<u32>()
    )
}

/// A loopback port that was free a moment ago (bound to port 0, read back, released).
pub fn free_port() -> u16 {
    let l = std::net::TcpListener::bind("127.0.0.1:0").expect("bind 127.0.0.1:0");
    l.local_addr().expect("local addr").port()
}

/// A spawned process, killed and reaped when dropped (also when the test panics).
pub struct ChildGuard {
    child: Option<Child>,
}

impl ChildGuard {
    pub fn spawn(cmd: &mut Command) -> ChildGuard {
        let child = cmd
            .stdin(Stdio::null())
            .spawn()
            .expect("spawn peer process");
        ChildGuard { child: Some(child) }
    }

    pub fn pid(&self) -> u32 {
        self.child.as_ref().map(|c| c.id()).unwrap_or(0)
    }

    /// Waits for exit up to `timeout`; `None` if still running.
    pub fn wait_timeout(&mut self, timeout: Duration) -> Option<ExitStatus> {
        let deadline = Instant::now() + timeout;
        let c = self.child.as_mut()?;
        loop {
            if let Ok(Some(s)) = c.try_wait() {
                return Some(s);
            }
            if Instant::now() >= deadline {
                return None;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// SIGKILL and reap.
    pub fn kill(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

impl Drop for ChildGuard {
    fn drop(&mut self) {
        self.kill();
    }
}

/// Writes `config` as TOML into `dir` and returns the path.
pub fn write_config(dir: &Path, name: &str, config: &BusConfig) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, config.to_toml().expect("config to toml")).expect("write config");
    p
}

/// The peer binary of this crate.
pub fn peer(config: &Path, rig: &str, mode: &str) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_sbw-bus-peer"));
    c.arg("--config")
        .arg(config)
        .arg("--rig")
        .arg(rig)
        .arg("--mode")
        .arg(mode)
        .arg("--timeout-s")
        .arg("60");
    c
}
