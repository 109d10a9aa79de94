//! Real-time scheduling of a node process: the `[realtime]` table of its config.
//!
//! ```toml
//! [realtime]
//! priority = 80        # SCHED_FIFO priority (1..=99) of the loop thread; absent: normal
//! lock_memory = true   # mlockall(current and future pages); stack and heap pre-faulted
//! cpus = [1]           # CPU affinity of the process, set before any thread starts
//! nice = 10            # nice value of the process (-20..=19): > 0 for a background node
//! required = false     # true: refuse to run where not permitted; false: warn, run without
//! ```
//!
//! `nice` is for the nodes off the loop: a recorder at `nice = 10` still gets the cores the loop
//! leaves free (and, with lossless topics, slows the loop down rather than losing a frame), but
//! no longer takes a core from a spinning plant or controller in the middle of a hand-over.
//! A negative value needs CAP_SYS_NICE.
//!
//! The runtime applies the process-wide parts (affinity, nice value, locked memory) when it
//! opens the node, before the bus starts its threads (they inherit affinity and nice value),
//! and the priority on the loop thread just before Start. A spinning receiver under SCHED_FIFO can starve a core (and on two
//! cores the machine): with a priority the bus must block (`block` or `spin_then_block`). The
//! kernel's RT throttling stays on. Not permitted (no CAP_SYS_NICE / RLIMIT_RTPRIO, or
//! RLIMIT_MEMLOCK too small): a warning that says which limit, or an error with `required`.

use serde::{Deserialize, Serialize};

use sbw_bus::WaitStrategy;

use crate::error::NodeError;

/// Highest CPU index accepted (the kernel's default CPU set size).
pub const MAX_CPU: usize = 1023;
/// Stack pre-faulted before Start (bytes).
const PREFAULT_STACK: usize = 256 * 1024;

/// The `[realtime]` table: scheduling of the node's loop.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RealtimeConfig {
    /// SCHED_FIFO priority of the loop thread (1..=99); none: the normal scheduler.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub priority: Option<u8>,
    /// Lock every current and future page in memory and pre-fault the stack before Start.
    #[serde(default)]
    pub lock_memory: bool,
    /// CPUs the process may run on; empty: any.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub cpus: Vec<usize>,
    /// Nice value of the process (-20..=19, set before any thread starts); none: inherited.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub nice: Option<i8>,
    /// Fail where a setting is not permitted, instead of warning and running without it.
    #[serde(default)]
    pub required: bool,
}

/// What was actually applied (for the node's log and reports).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Applied {
    /// SCHED_FIFO priority in force on the loop thread.
    pub priority: Option<u8>,
    /// Memory locked.
    pub locked: bool,
    /// Affinity in force.
    pub cpus: Vec<usize>,
    /// Nice value in force.
    pub nice: Option<i8>,
}

impl RealtimeConfig {
    /// Whether anything is asked for.
    pub fn is_set(&self) -> bool {
        self.priority.is_some() || self.lock_memory || !self.cpus.is_empty() || self.nice.is_some()
    }

    /// Nothing asked for (the table is left out when written).
    pub fn is_unset(&self) -> bool {
        !self.is_set()
    }

    /// Rejects a priority outside 1..=99, CPUs beyond [`MAX_CPU`] or listed twice, and a
    /// priority together with a receiver that only spins (`wait`: the bus's effective one).
    pub fn validate(&self, wait: WaitStrategy) -> Result<(), NodeError> {
        if let Some(p) = self.priority {
            if !(1..=99).contains(&p) {
                return Err(NodeError::config(
                    "realtime.priority",
                    p,
                    "must be in 1..=99 (SCHED_FIFO)",
                ));
            }
            if wait == WaitStrategy::Spin {
                return Err(NodeError::config(
                    "realtime.priority",
                    p,
                    "with bus wait = \"spin\" a SCHED_FIFO thread never yields its core; use \"block\" or spin_then_block",
                ));
            }
        }
        if let Some(n) = self.nice
            && !(-20..=19).contains(&n)
        {
            return Err(NodeError::config("realtime.nice", n, "must be in -20..=19"));
        }
        let mut seen = std::collections::BTreeSet::new();
        for &c in &self.cpus {
            if c > MAX_CPU || !seen.insert(c) {
                return Err(NodeError::config(
                    "realtime.cpus",
                    format!("{:?}", self.cpus),
                    format!("CPU indices in 0..={MAX_CPU}, each once"),
                ));
            }
        }
        Ok(())
    }

    /// Affinity, nice value and locked memory, for the whole process: call before any thread is
    /// started (threads inherit both from the thread that starts them).
    /// What is in force afterwards (no priority yet: see [`Self::apply_thread`]).
    pub(crate) fn apply_process(&self) -> Result<Applied, NodeError> {
        let mut applied = Applied::default();
        if !self.cpus.is_empty() {
            let mut set = rustix::thread::CpuSet::new();
            for &c in &self.cpus {
                set.set(c);
            }
            match rustix::thread::sched_setaffinity(None, &set) {
                Ok(()) => applied.cpus.clone_from(&self.cpus),
                Err(e) => self.refused("realtime.cpus", &format!("{:?}", self.cpus), e)?,
            }
        }
        if let Some(n) = self.nice {
            match rustix::process::setpriority_process(None, i32::from(n)) {
                Ok(()) => applied.nice = Some(n),
                Err(e) => self.refused("realtime.nice", &n.to_string(), e)?,
            }
        }
        if self.lock_memory {
            let flags = rustix::mm::MlockAllFlags::CURRENT | rustix::mm::MlockAllFlags::FUTURE;
            match rustix::mm::mlockall(flags) {
                Ok(()) => {
                    prefault_stack();
                    applied.locked = true;
                }
                Err(e) => self.refused("realtime.lock_memory", "true", e)?,
            }
        }
        Ok(applied)
    }

    /// SCHED_FIFO for the calling thread (the loop's): the priority in force afterwards.
    pub(crate) fn apply_thread(&self) -> Result<Option<u8>, NodeError> {
        let Some(p) = self.priority else {
            return Ok(None);
        };
        match set_fifo(p) {
            Ok(()) => Ok(Some(p)),
            Err(e) => self
                .refused("realtime.priority", &p.to_string(), e)
                .map(|()| None),
        }
    }

    /// A setting the system refused: an error with `required`, else a warning.
    fn refused(&self, field: &str, value: &str, e: rustix::io::Errno) -> Result<(), NodeError> {
        let why = match e {
            rustix::io::Errno::PERM => {
                "not permitted: run as root, or grant CAP_SYS_NICE / LimitRTPRIO (priority, negative nice) and LimitMEMLOCK (locked memory)"
            }
            rustix::io::Errno::NOMEM | rustix::io::Errno::AGAIN => {
                "RLIMIT_MEMLOCK is too small (LimitMEMLOCK=infinity in the unit)"
            }
            rustix::io::Errno::INVAL => "not available on this machine",
            _ => "refused by the system",
        };
        if self.required {
            return Err(NodeError::config(
                field,
                value,
                format!("{why} ({e}); realtime.required = true"),
            ));
        }
        tracing::warn!(field, value, error = %e, "{why}: running without it");
        Ok(())
    }
}

/// Touches a stack region so that its pages are resident (and locked) before the loop runs.
fn prefault_stack() {
    let mut buf = [0u8; PREFAULT_STACK];
    for i in (0..PREFAULT_STACK).step_by(4096) {
        buf[i] = 1;
    }
    std::hint::black_box(&buf);
}

/// sched_setscheduler(0, SCHED_FIFO, priority): the calling thread.
#[allow(unsafe_code)]
fn set_fifo(priority: u8) -> Result<(), rustix::io::Errno> {
    let param = libc::sched_param {
        sched_priority: i32::from(priority),
    };
    // SAFETY: `param` is a valid sched_param that lives across the call; pid 0 is this thread.
    let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
    if rc == 0 {
        Ok(())
    } else {
        Err(
            rustix::io::Errno::from_io_error(&std::io::Error::last_os_error())
                .unwrap_or(rustix::io::Errno::INVAL),
        )
    }
}

/// The calling thread's scheduling policy and priority (`SCHED_*`, priority).
#[allow(unsafe_code)]
pub fn thread_policy() -> (i32, i32) {
    let mut param = libc::sched_param { sched_priority: 0 };
    // SAFETY: pid 0 is this thread; `param` is written by the call.
    let policy = unsafe { libc::sched_getscheduler(0) };
    // SAFETY: as above.
    unsafe { libc::sched_getparam(0, &mut param) };
    (policy, param.sched_priority)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_settings_name_the_field() {
        let c = |priority, cpus: &[usize]| RealtimeConfig {
            priority,
            cpus: cpus.to_vec(),
            ..RealtimeConfig::default()
        };
        for (cfg, wait, field) in [
            (c(Some(0), &[]), WaitStrategy::Block, "realtime.priority"),
            (c(Some(100), &[]), WaitStrategy::Block, "realtime.priority"),
            (c(Some(80), &[]), WaitStrategy::Spin, "realtime.priority"),
            (c(None, &[1, 1]), WaitStrategy::Block, "realtime.cpus"),
            (c(None, &[4096]), WaitStrategy::Block, "realtime.cpus"),
            (
                RealtimeConfig {
                    nice: Some(20),
                    ..RealtimeConfig::default()
                },
                WaitStrategy::Block,
                "realtime.nice",
            ),
            (
                RealtimeConfig {
                    nice: Some(-21),
                    ..RealtimeConfig::default()
                },
                WaitStrategy::Block,
                "realtime.nice",
            ),
        ] {
            let e = cfg.validate(wait).unwrap_err().to_string();
            assert!(e.starts_with(field), "{e}");
        }
        c(Some(80), &[0])
            .validate(WaitStrategy::SpinThenBlock { spins: 100 })
            .unwrap();
        assert!(!RealtimeConfig::default().is_set());
    }

    #[test]
    fn toml_table() {
        let c: RealtimeConfig =
            toml::from_str("priority = 80\nlock_memory = true\ncpus = [0]\n").unwrap();
        assert_eq!(
            (c.priority, c.lock_memory, c.cpus),
            (Some(80), true, vec![0])
        );
        assert!(toml::from_str::<RealtimeConfig>("prio = 1\n").is_err());
        let n: RealtimeConfig = toml::from_str("nice = 10\n").unwrap();
        assert_eq!(n.nice, Some(10));
        assert!(n.is_set());
    }

    /// A positive nice value is always permitted; it holds for the thread that applied it and
    /// for the threads that thread starts afterwards (a node's reader and bus threads).
    #[test]
    fn nice_is_applied_and_inherited() {
        std::thread::spawn(|| {
            let cfg = RealtimeConfig {
                nice: Some(7),
                required: true,
                ..RealtimeConfig::default()
            };
            let applied = cfg.apply_process().unwrap();
            assert_eq!(applied.nice, Some(7));
            assert_eq!(rustix::process::getpriority_process(None).unwrap(), 7);
            let child = std::thread::spawn(|| rustix::process::getpriority_process(None).unwrap());
            assert_eq!(child.join().unwrap(), 7);
        })
        .join()
        .unwrap();
    }
}
