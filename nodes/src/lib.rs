//! `sbw node ROLE --config FILE`: one node of the process graph (plant, controller, recorder).
//!
//! Each node is a thin loop that moves messages between the bus and the pure cores of
//! [`sbw_sim`] (`LoopCore::sample`, `LoopCore::control`, `Scorer::record`,
//! `LoopCore::apply`), called with the same values in the same order as `sbw sim`, so a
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

pub mod bridge;
pub mod config;
pub mod controller;
pub mod echo;
pub mod emulator;
pub mod plant;
pub mod recorder;
pub mod report;
pub mod result;
pub mod watchdog;

use std::path::Path;
use std::process::ExitCode;

use anyhow::Result;
use sbw_runtime::{StopFlag, die_with_launcher};

pub use config::{
    ControllerNodeConfig, NodeConfig, PlantMode, PlantNodeConfig, RecorderNodeConfig,
    ReferenceSource, StartPolicy,
};

/// The roles `sbw node` runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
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

/// `sbw node ROLE --config FILE`.
pub fn run(role: Role, config: &Path) -> Result<ExitCode> {
    die_with_launcher()?;
    // Their own config formats (and signal handling).
    match role {
        Role::Bridge => return bridge::bridge_node(config),
        Role::Emulator => return emulator::command(config, None, None, false),
        _ => {}
    }
    let stop = StopFlag::install()?;
    let cfg = NodeConfig::load(config)?;
    tracing::info!(role = %role, rig = %cfg.rig, name = %cfg.name, transport = %cfg.bus.transport, "node starting");
    match role {
        Role::Plant => plant::run(&cfg, &stop),
        Role::Controller => controller::run(&cfg, &stop),
        Role::Recorder => recorder::run(&cfg, &stop),
        Role::Echo => echo::echo(&cfg, &stop),
        Role::Bridge | Role::Emulator => anyhow::bail!("role {role}: handled above"),
    }
}
