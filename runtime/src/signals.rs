//! Stopping a node: SIGINT / SIGTERM, and dying with the launcher.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::{Context, Result};

/// Environment variable through which the launcher gives its pid to a child: the child then
/// asks the kernel for SIGTERM when the launcher dies (PR_SET_PDEATHSIG), and exits at once
/// if the launcher is already gone.
pub const PARENT_PID_ENV: &str = "SBW_LAUNCHER_PID";

/// Set by SIGINT / SIGTERM.
#[derive(Clone, Debug)]
pub struct StopFlag(Arc<AtomicBool>);

impl StopFlag {
    /// Registers SIGINT and SIGTERM handlers that set the flag.
    pub fn install() -> Result<Self> {
        let flag = Arc::new(AtomicBool::new(false));
        for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
            signal_hook::flag::register(sig, Arc::clone(&flag))
                .context("installing a signal handler")?;
        }
        Ok(Self(flag))
    }

    /// A flag no signal sets (tests, in-process use).
    pub fn manual() -> Self {
        Self(Arc::new(AtomicBool::new(false)))
    }

    /// Whether a signal arrived.
    #[inline]
    pub fn is_set(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }

    /// Sets it.
    pub fn set(&self) {
        self.0.store(true, Ordering::Relaxed);
    }
}

/// Dies with the launcher: PR_SET_PDEATHSIG(SIGTERM) when started by `sbw run`.
pub fn die_with_launcher() -> Result<()> {
    let Ok(pid) = std::env::var(PARENT_PID_ENV) else {
        return Ok(());
    };
    let Ok(pid) = pid.parse::<i32>() else {
        anyhow::bail!("{PARENT_PID_ENV} = {pid:?} is not a process id");
    };
    rustix::process::set_parent_process_death_signal(Some(rustix::process::Signal::TERM))
        .context("prctl(PR_SET_PDEATHSIG)")?;
    // The launcher may have died before the call: then we were re-parented already.
    let parent = rustix::process::getppid().map_or(0, |p| p.as_raw_nonzero().get());
    if parent != pid {
        anyhow::bail!("the launcher (pid {pid}) is gone; exiting");
    }
    Ok(())
}
