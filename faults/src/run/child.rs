//! The `sbw run` child: started in its own process group (so a run that overstays is killed with
//! every node), stdout read on a thread, stderr into the case's `stderr.log`.

use std::io::Read as _;
use std::path::Path;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::thread::JoinHandle;
use std::time::Instant;

use anyhow::{Context, Result};

use super::observed::RunCtx;

/// Kills the run's process group on drop (early `?`, panic).
#[derive(Debug)]
struct RunGuard {
    child: Option<Child>,
}

impl RunGuard {
    fn pid(&self) -> u32 {
        self.child.as_ref().map_or(0, Child::id)
    }

    fn kill_group(&mut self) {
        if let Some(pid) = self
            .child
            .as_ref()
            .and_then(|c| rustix::process::Pid::from_raw(c.id() as i32))
        {
            let _ = rustix::process::kill_process_group(pid, rustix::process::Signal::KILL);
        }
    }
}

impl Drop for RunGuard {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take()
            && c.try_wait().ok().flatten().is_none()
        {
            if let Some(pid) = rustix::process::Pid::from_raw(c.id() as i32) {
                let _ = rustix::process::kill_process_group(pid, rustix::process::Signal::KILL);
            }
            let _ = c.wait();
        }
    }
}

/// A running `sbw run`.
#[derive(Debug)]
pub(super) struct RunChild {
    guard: RunGuard,
    reader: JoinHandle<String>,
    /// When it was started.
    pub started: Instant,
    /// Its pid (and process group).
    pub pid: u32,
}

impl RunChild {
    /// Starts `sbw run MANIFEST --json --out DIR --transport T`, its stderr into `log`.
    pub(super) fn spawn(
        ctx: &RunCtx<'_>,
        manifest_path: &Path,
        dir: &Path,
        log: &Path,
    ) -> Result<RunChild> {
        let exe = std::env::current_exe().context("finding the sbw executable")?;
        let stderr = std::fs::File::create(log)?;
        let mut cmd = Command::new(&exe);
        cmd.arg("run")
            .arg(manifest_path)
            .arg("--json")
            .arg("--out")
            .arg(dir)
            .arg("--transport")
            .arg(ctx.transport.as_str())
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::from(stderr));
        std::os::unix::process::CommandExt::process_group(&mut cmd, 0);
        let started = Instant::now();
        let mut guard = RunGuard {
            child: Some(cmd.spawn().context("starting sbw run")?),
        };
        let pid = guard.pid();
        let mut stdout = guard
            .child
            .as_mut()
            .and_then(|c| c.stdout.take())
            .context("no stdout")?;
        let reader = std::thread::spawn(move || {
            let mut s = String::new();
            let _ = stdout.read_to_string(&mut s);
            s
        });
        Ok(RunChild {
            guard,
            reader,
            started,
            pid,
        })
    }

    /// Its exit status, once it has ended.
    pub(super) fn try_wait(&mut self) -> Option<ExitStatus> {
        self.guard
            .child
            .as_mut()
            .and_then(|c| c.try_wait().ok().flatten())
    }

    /// Kills its process group and waits for it.
    pub(super) fn kill_and_wait(&mut self) -> Option<ExitStatus> {
        self.guard.kill_group();
        self.guard.child.as_mut().and_then(|c| c.wait().ok())
    }

    /// Kills whatever of its process group is left and returns what it printed on stdout.
    pub(super) fn finish(mut self) -> String {
        self.guard.kill_group();
        drop(self.guard);
        self.reader.join().unwrap_or_default()
    }
}
