//! `sbw emulator`: the Section 6 bench on this machine, as a Modbus server.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;

/// `sbw emulator` arguments.
#[derive(Debug, Clone, clap::Args)]
#[command(
    long_about = "Emulates the paper's Section 6 bench on this machine: a Modbus TCP and/or RTU server (on a \
serial device or a pseudo-terminal pair it creates) that behaves like a servo drive in torque mode and a \
linear potentiometer read by a 16-bit ADC, laid out by the bridge's register map, with the scenario's \
plant model stepping in real time. `sbw node bridge` talks to it as to the real bench. Runs until SIGINT / \
SIGTERM (or --duration); prints `listening tcp=ADDR rtu=PATH` on stdout once it serves.",
    after_help = "Examples:\n  sbw emulator --config deploy/emulator/bench.toml\n  sbw emulator --config deploy/emulator/bench-rtu.toml   # RTU on a pty, linked at /tmp/sbw-bench.pty\n  sbw emulator --config deploy/emulator/bench.toml --tcp 127.0.0.1:0 --duration 10 --json"
)]
pub struct Args {
    /// Emulator config file (TOML; see deploy/emulator/): the scenario whose plant is emulated,
    /// the register map, the Modbus TCP address and/or RTU device, noise and faults.
    #[arg(long)]
    config: PathBuf,
    /// Listen on this Modbus TCP address instead of the file's (e.g. 127.0.0.1:0 for a free port).
    #[arg(long, value_name = "ADDR")]
    tcp: Option<String>,
    /// Stop after this many seconds (default: until SIGINT/SIGTERM).
    #[arg(long, value_name = "S")]
    duration: Option<f64>,
    /// Print the final state as one JSON object.
    #[arg(long)]
    json: bool,
}

/// Runs `sbw emulator`.
pub fn run(a: Args) -> Result<ExitCode> {
    sbw_nodes::emulator::command(&a.config, a.tcp.as_deref(), a.duration, a.json)
}
