//! Child processes of a launch: spawn, watch, signal, reap.
//!
//! Children are never orphaned: each child asks the kernel for SIGTERM when the launcher dies
//! (PR_SET_PDEATHSIG, set by `sbw node` itself when [`sbw_runtime::PARENT_PID_ENV`] is set: no
//! `unsafe` `pre_exec` needed), and [`Children`] kills whatever still runs when it is dropped
//! (also on panic or an early `?`).

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use rustix::process::{Pid, Signal, kill_process};

use sbw_nodes::Role;
use sbw_runtime::PARENT_PID_ENV;

/// One child.
#[derive(Debug)]
pub struct Proc {
    /// Node name.
    pub name: String,
    /// Role.
    pub role: Role,
    /// Config file it was started with.
    pub config: PathBuf,
    /// The process while it runs.
    pub child: Option<Child>,
    /// Exit status once reaped.
    pub status: Option<ExitStatus>,
    /// Times it was restarted.
    pub restarts: u32,
    /// The network namespace it runs in.
    pub netns: Option<String>,
}

/// The children of a launch, killed on drop.
#[derive(Debug, Default)]
pub struct Children {
    /// In start order.
    pub procs: Vec<Proc>,
}

/// Starts `sbw node ROLE --config FILE` with the current executable, inside network namespace
/// `netns` when given (`ip netns exec NS`, which execs: the child is still the node itself).
pub fn spawn_node(exe: &Path, role: Role, config: &Path, netns: Option<&str>) -> Result<Child> {
    let mut c = match netns {
        Some(ns) => {
            let mut c = Command::new("ip");
            c.args(["netns", "exec", ns]).arg(exe);
            c
        }
        None => Command::new(exe),
    };
    c.arg("node")
        .arg(role.name())
        .arg("--config")
        .arg(config)
        .env(PARENT_PID_ENV, std::process::id().to_string())
        .stdin(Stdio::null())
        // stdout belongs to the launcher's table / JSON object; node logs go to stderr.
        .stdout(Stdio::null())
        .stderr(Stdio::inherit())
        .spawn()
        .with_context(|| match netns {
            Some(ns) => format!(
                "starting {} node {} in network namespace {ns} (needs root and iproute2's `ip`)",
                exe.display(),
                role.name()
            ),
            None => format!("starting {} node {}", exe.display(), role.name()),
        })
}

/// Sends `sig` to a child (ignoring one that is already gone).
pub fn signal(child: &Child, sig: Signal) {
    if let Some(pid) = Pid::from_raw(child.id() as i32) {
        let _ = kill_process(pid, sig);
    }
}

impl Children {
    /// Starts a node and keeps it.
    pub fn start(&mut self, exe: &Path, name: &str, role: Role, config: &Path) -> Result<()> {
        self.start_in(exe, name, role, config, None)
    }

    /// Starts a node inside network namespace `netns` (None: this process's) and keeps it.
    pub fn start_in(
        &mut self,
        exe: &Path,
        name: &str,
        role: Role,
        config: &Path,
        netns: Option<&str>,
    ) -> Result<()> {
        let child = spawn_node(exe, role, config, netns)?;
        tracing::info!(node = name, pid = child.id(), "started");
        self.procs.push(Proc {
            name: name.to_owned(),
            role,
            config: config.to_owned(),
            child: Some(child),
            status: None,
            restarts: 0,
            netns: netns.map(str::to_owned),
        });
        Ok(())
    }

    /// Reaps children that exited; returns the indices of those that exited in this call.
    pub fn poll(&mut self) -> Vec<usize> {
        let mut exited = Vec::new();
        for (i, p) in self.procs.iter_mut().enumerate() {
            if let Some(c) = &mut p.child
                && let Ok(Some(st)) = c.try_wait()
            {
                tracing::info!(node = %p.name, status = %st, "exited");
                p.status = Some(st);
                p.child = None;
                exited.push(i);
            }
        }
        exited
    }

    /// Whether every child has exited.
    pub fn all_exited(&self) -> bool {
        self.procs.iter().all(|p| p.child.is_none())
    }

    /// Restarts child `i` with the same config.
    pub fn restart(&mut self, exe: &Path, i: usize) -> Result<()> {
        let p = &mut self.procs[i];
        p.child = Some(spawn_node(exe, p.role, &p.config, p.netns.as_deref())?);
        p.status = None;
        p.restarts += 1;
        tracing::warn!(node = %p.name, restarts = p.restarts, "restarted");
        Ok(())
    }

    /// Sends `sig` to every running child.
    pub fn signal_all(&self, sig: Signal) {
        for p in &self.procs {
            if let Some(c) = &p.child {
                signal(c, sig);
            }
        }
    }

    /// SIGTERM to every child still running: each stops as on `systemctl stop`.
    pub fn terminate_all(&self) {
        self.signal_all(Signal::TERM);
    }

    /// Waits until every child exited or `timeout` passed; true if all exited.
    pub fn wait_all(&mut self, timeout: Duration) -> bool {
        let deadline = Instant::now() + timeout;
        loop {
            self.poll();
            if self.all_exited() {
                return true;
            }
            if Instant::now() >= deadline {
                return false;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Escalates: waits `grace`, then SIGTERM and waits `grace`, then SIGKILL.
    pub fn shut_down(&mut self, grace: Duration) {
        if self.wait_all(grace) {
            return;
        }
        tracing::warn!("nodes still running after {grace:?}: SIGTERM");
        self.signal_all(Signal::TERM);
        if self.wait_all(grace) {
            return;
        }
        tracing::warn!("nodes still running: SIGKILL");
        self.kill_all();
    }

    /// SIGKILL to every running child, then reaps it.
    pub fn kill_all(&mut self) {
        for p in &mut self.procs {
            if let Some(mut c) = p.child.take() {
                let _ = c.kill();
                p.status = c.wait().ok();
            }
        }
    }
}

impl Drop for Children {
    fn drop(&mut self) {
        self.kill_all();
    }
}
