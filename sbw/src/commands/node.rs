//! `sbw node ROLE --config FILE`: one node of a deployment.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use sbw_nodes::Role;

/// `sbw node` arguments.
#[derive(Debug, Clone, clap::Args)]
#[command(
    after_help = "Examples:\n  sbw node plant --config deploy/nodes/plant.toml\n  sbw node controller --config deploy/nodes/controller.toml\n  sbw node bridge --config deploy/bridge/bench-emulated.toml   # to a servo bench over Modbus\n  sbw node emulator --config deploy/emulator/bench.toml       # same as `sbw emulator`"
)]
pub struct Args {
    /// Role of the node.
    #[arg(value_enum)]
    role: Role,
    /// Node config file (TOML; see deploy/nodes/).
    #[arg(long)]
    config: PathBuf,
}

/// Runs `sbw node`.
pub fn run(a: Args) -> Result<ExitCode> {
    sbw_nodes::run(a.role, &a.config)
}
