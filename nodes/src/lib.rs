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
pub mod identify;
pub mod plant;
pub mod recorder;
pub mod reference;
pub mod report;
pub mod result;
pub mod role;
pub mod watchdog;

use std::path::Path;
use std::process::ExitCode;

use anyhow::Result;
use sbw_runtime::{StopFlag, die_with_launcher};

pub use config::{
    ControllerNodeConfig, LiveConfig, NodeConfig, PlantMode, PlantNodeConfig, RecorderNodeConfig,
    ReferenceSource, StartPolicy,
};
pub use role::{EXIT_DIVERGED, EXIT_TIMEOUT, Role};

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
