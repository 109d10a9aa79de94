//! One module per subcommand: its arguments (clap) and what it runs. The work itself lives in
//! the libraries below (sbw-sim, sbw-studies, sbw-nodes, sbw-launch, sbw-faults, sbw-secure,
//! sbw-bench); these modules parse, call and print.

use std::process::ExitCode;

use anyhow::Result;
use clap::{Parser, Subcommand};

mod bench;
mod certs;
mod control;
mod emulator;
mod faults;
mod identify;
mod node;
mod report;
mod reproduce;
mod router;
mod run;
mod sim;
mod sweep;

/// Steer-by-wire control stack: simulation, paper reproduction and studies.
#[derive(Debug, Parser)]
#[command(
    name = "sbw",
    version,
    about = "Steer-by-wire control stack: observer-based adaptive IT2 fuzzy control (AIT2FLSC) and baselines",
    long_about = "Simulates the steer-by-wire system of \"Observer-based interval type-2 fuzzy friction \
modeling and compensation control for steer-by-wire system\" with its controllers (AIT2FLSC, \
AT1FLSC, NASTSM, PID), reproduces the paper's tables and runs parameter studies.\n\n\
Logging goes to stderr; set RUST_LOG (e.g. RUST_LOG=debug) for more.",
    after_help = "Examples:\n  sbw sim deploy/scenarios/paper-env1.toml\n  sbw sim deploy/scenarios/paper-env2.toml --controller at1fls --out out/env2\n  sbw reproduce --out out/report\n  sbw sweep deploy/scenarios/paper-env1.toml --vary ts=1e-4,2e-4,5e-4\n  sbw sweep --preset fairness --out out/fairness"
)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The commands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run one scenario in-process and print its per-window metrics.
    Sim(sim::Args),
    /// Run the paper's experiments and compare with its Tables 2-6.
    Reproduce(reproduce::Args),
    /// Run many variants of a scenario in parallel: grids, Monte Carlo seeds, presets.
    Sweep(sweep::Args),
    /// Launch the process graph of a manifest: plant, controller, recorder as OS processes.
    Run(run::Args),
    /// Run one node (plant, controller, recorder, bridge, emulator) of a deployment.
    Node(node::Args),
    /// Emulate the Section 6 bench: a Modbus TCP/RTU servo drive and angle sensor around the plant model.
    Emulator(emulator::Args),
    /// Metrics and plots from an MCAP recording.
    Report(report::Args),
    /// Identify the rig of a recording: plant, friction, motor lag and sensor, as a scenario and
    /// an emulator file.
    Identify(identify::Args),
    /// Benchmarks of the closed loop over the bus and of the bus itself.
    #[command(subcommand)]
    Bench(bench::Command),
    /// Run the fault matrix (deploy/faults/matrix.toml) against the multi-process graph.
    Faults(faults::Args),
    /// Issue the CA, certificates, passwords and Zenoh configs of a secured bench (mTLS,
    /// user/password, access control).
    Certs(certs::Args),
    /// Send an operator command (enable, disable, estop, start, stop) to a running rig.
    Control(control::Args),
    /// Run the bench network's Zenoh router (deploy/zenoh/router.json5 rendered by `sbw certs`).
    Router(router::Args),
}

/// Runs the parsed command line.
pub fn execute(cli: Cli) -> Result<ExitCode> {
    match cli.command {
        Command::Sim(a) => sim::run(a),
        Command::Reproduce(a) => reproduce::run(a),
        Command::Sweep(a) => sweep::run(a),
        Command::Run(a) => run::run(a),
        Command::Node(a) => node::run(a),
        Command::Emulator(a) => emulator::run(a),
        Command::Identify(a) => identify::run(a),
        Command::Report(a) => report::run(a),
        Command::Bench(c) => bench::run(c),
        Command::Faults(a) => faults::run(a),
        Command::Certs(a) => certs::run(&a),
        Command::Control(a) => control::run(&a),
        Command::Router(a) => router::run(&a),
    }
}
