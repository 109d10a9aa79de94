//! `sbw node ROLE --config FILE`: one node of the process graph (plant, controller, recorder).
//!
//! Each node is a thin loop that moves messages between the bus and the pure cores of
//! [`crate::sim`] ([`LoopCore::sample`], [`LoopCore::control`], [`Recorder::record`],
//! [`LoopCore::apply`]), called with the same values in the same order as `sbw sim`, so a
//! lockstep run gives the same metrics bit for bit.
//!
//! Life cycle of every node (see ARCHITECTURE.md, "Start and stop"):
//! 1. open the bus, create every publisher and subscriber;
//! 2. publish `NodeStatus { state: Ready }` (repeated every `heartbeat_ms` as the heartbeat);
//! 3. the rig side (plant) starts when it is told to (`Control::Start` from the launcher) or,
//!    in a manual deployment, when the nodes of `plant.wait_for` have announced Ready;
//! 4. a `Control::Stop` (or SIGINT / SIGTERM) ends the loop: the node publishes `Stopped` and
//!    exits with status 0.
//!
//! The config file is TOML ([`NodeConfig`]); paths in it are relative to the file.

pub mod config;
pub mod controller;
pub mod plant;
pub mod recorder;
pub mod report;
mod status;

use std::path::Path;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::{Context, Result};

pub use config::{
    ControllerNodeConfig, NodeConfig, PlantMode, PlantNodeConfig, RecorderNodeConfig,
    ReferenceSource, StartPolicy,
};
pub use status::StatusReporter;

#[allow(unused_imports)] // doc links
use crate::sim::{LoopCore, Recorder};

/// The roles `sbw node` runs.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, Hash, clap::ValueEnum, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "snake_case")]
pub enum Role {
    /// The simulated plant (rig side): publishes SensorSample, applies ActuatorCommand.
    Plant,
    /// The control law: answers every SensorSample with an ActuatorCommand and telemetry.
    Controller,
    /// Writes every topic of the rig into an MCAP file (and CSV).
    Recorder,
    /// Republishes sensor frames on the command topic unchanged (`sbw bench` raw round trip).
    Echo,
    /// The rig side on a servo bench: sensor samples from and torque to the drive over Modbus,
    /// through the safety envelope (config: sbw_bridge::node::BridgeNodeConfig).
    Bridge,
    /// The emulated bench (no bus): Modbus server around the plant model (`sbw emulator`).
    Emulator,
}

impl Role {
    /// Name used in manifests and status topics.
    pub fn name(self) -> &'static str {
        match self {
            Role::Plant => "plant",
            Role::Controller => "controller",
            Role::Recorder => "recorder",
            Role::Echo => "echo",
            Role::Bridge => "bridge",
            Role::Emulator => "emulator",
        }
    }

    /// The wire role.
    pub fn wire(self) -> sbw_schemas::NodeRole {
        match self {
            Role::Plant => sbw_schemas::NodeRole::Plant,
            Role::Controller => sbw_schemas::NodeRole::Controller,
            Role::Recorder => sbw_schemas::NodeRole::Recorder,
            Role::Echo | Role::Emulator => sbw_schemas::NodeRole::Other,
            Role::Bridge => sbw_schemas::NodeRole::Bridge,
        }
    }
}

impl std::fmt::Display for Role {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Exit status of a node that was stopped by a deadline it could not meet (lockstep: the
/// controller did not answer in time).
pub const EXIT_TIMEOUT: u8 = 3;
/// Exit status of a run that diverged (as `sbw sim`).
pub const EXIT_DIVERGED: u8 = 2;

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
fn die_with_launcher() -> Result<()> {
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

/// `sbw node ROLE --config FILE`.
pub fn command(role: Role, config: &Path) -> Result<ExitCode> {
    die_with_launcher()?;
    // Their own config formats (and signal handling).
    match role {
        Role::Bridge => return crate::hil::bridge_node(config),
        Role::Emulator => return crate::emulator::command(config, None, None, false),
        _ => {}
    }
    let stop = StopFlag::install()?;
    let cfg = NodeConfig::load(config)?;
    tracing::info!(role = %role, rig = %cfg.rig, name = %cfg.name, transport = %cfg.bus.transport, "node starting");
    match role {
        Role::Plant => plant::run(&cfg, &stop),
        Role::Controller => controller::run(&cfg, &stop),
        Role::Recorder => recorder::run(&cfg, &stop),
        Role::Echo => crate::bench_loop::echo(&cfg, &stop),
        Role::Bridge | Role::Emulator => anyhow::bail!("role {role}: handled above"),
    }
}

/// Simulation time t (s) as the header's `sim_time_ns`.
#[inline]
pub fn sim_ns(t: f64) -> u64 {
    (t * 1e9).round() as u64
}

/// Extends a wrapping u32 sequence counter to u64 (the sample index k), given the last index.
#[inline]
pub fn extend_sequence(last: Option<u64>, seq: u32) -> u64 {
    match last {
        None => u64::from(seq),
        Some(prev) => {
            let delta = seq.wrapping_sub(prev as u32);
            // Counters only move forward in a run; a "backward" jump is a wrap of a new source.
            prev.wrapping_add(u64::from(delta))
        }
    }
}

/// `sbw node` arguments.
#[derive(Debug, Clone, clap::Args)]
pub struct NodeArgs {
    /// Role of the node.
    #[arg(value_enum)]
    pub role: Role,
    /// Node config file (TOML; see deploy/nodes/).
    #[arg(long)]
    pub config: std::path::PathBuf,
}

/// `sbw report` arguments.
#[derive(Debug, Clone, clap::Args)]
pub struct ReportArgs {
    /// An MCAP file written by `sbw node recorder` (or `sbw run`).
    pub recording: std::path::PathBuf,
    /// Write the CSV time series and the figures into DIR.
    #[arg(long, value_name = "DIR")]
    pub out: Option<std::path::PathBuf>,
    /// Print exactly one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn sequence_extension_wraps() {
        assert_eq!(extend_sequence(None, 5), 5);
        assert_eq!(extend_sequence(Some(5), 6), 6);
        assert_eq!(extend_sequence(Some(u64::from(u32::MAX)), 0), 1 << 32);
        assert_eq!(extend_sequence(Some((1 << 32) + 3), 10), (1 << 32) + 10);
    }

    proptest! {
        #[test]
        fn sequence_extension_follows_increments(start in 0u64..(1 << 40), steps in proptest::collection::vec(1u64..1000, 1..50)) {
            let mut k = start;
            let mut last = Some(start);
            for s in steps {
                k += s;
                let got = extend_sequence(last, k as u32);
                prop_assert_eq!(got, k);
                last = Some(got);
            }
        }
    }

    #[test]
    fn sim_time_in_ns() {
        assert_eq!(sim_ns(0.0), 0);
        assert_eq!(sim_ns(1e-4), 100_000);
        assert_eq!(sim_ns(180.0), 180_000_000_000);
    }
}
