//! The command line of `sbw` (clap) and what each command does.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};

use crate::output::{SimJson, metrics_table, write_trace_csv};
use crate::progress::Progress;
use crate::scenario::{ControllerKind, Scenario};
use crate::sim::{RunOptions, RunResult, run};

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
    #[command(
        after_help = "Examples:\n  sbw sim deploy/scenarios/paper-env1.toml\n  sbw sim deploy/scenarios/nastsm-case2.toml --controller nastsm --json\n  sbw sim deploy/scenarios/hil-step.toml --out out/hil-step"
    )]
    Sim {
        /// Scenario file (TOML; see deploy/scenarios/).
        scenario: PathBuf,
        /// Controller to run instead of the scenario's `controller.default`.
        #[arg(long, value_enum)]
        controller: Option<ControllerKind>,
        /// Write the time series (CSV) and the Figs. 7-10 style plots (PNG, SVG) into DIR.
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
        /// Print exactly one JSON object on stdout (and nothing else there).
        #[arg(long)]
        json: bool,
    },
    /// Run the paper's experiments and compare with its Tables 2-6.
    #[command(
        after_help = "Examples:\n  sbw reproduce\n  sbw reproduce --out out/report   # report.md with the plots\n  sbw reproduce --json"
    )]
    Reproduce {
        /// Write report.md, CSV time series and plots into DIR.
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
        /// Print one JSON object with every comparison.
        #[arg(long)]
        json: bool,
        /// Directory with the scenario files (default: the shipped deploy/scenarios).
        #[arg(long, value_name = "DIR")]
        scenarios: Option<PathBuf>,
    },
    /// Run many variants of a scenario in parallel: grids, Monte Carlo seeds, presets.
    #[command(
        after_help = "PARAM is a dotted path into the scenario TOML (e.g. ts, plant.params.eta,\n\
controller.ait2fls.gamma1, plant.friction.segments[0].fc); values are TOML values separated\n\
by commas (strings may be bare: controller.default=ait2fls,at1fls; `controller` is short for\n\
controller.default). Several --vary make a grid (cartesian product).\n\n\
Examples:\n  sbw sweep deploy/scenarios/paper-env1.toml --vary ts=1e-4,2e-4,5e-4,1e-3\n  sbw sweep deploy/scenarios/clean-road.toml --vary plant.params.eta=500,950,1500 --vary controller=ait2fls,at1fls\n  sbw sweep deploy/scenarios/worst-case.toml --seeds 8 --json\n  sbw sweep --preset fairness\n  sbw sweep --preset sampling-period --out out/ts"
    )]
    Sweep {
        /// Scenario file (not needed with --preset).
        scenario: Option<PathBuf>,
        /// PARAM=V1,V2,... (repeatable).
        #[arg(long, value_name = "PARAM=V1,V2,...")]
        vary: Vec<String>,
        /// Monte Carlo: run every variant with seeds seed, seed+1, …, seed+N-1.
        #[arg(long, value_name = "N", default_value_t = 1)]
        seeds: u64,
        /// A ready-made study: fairness, sampling-period (or a file in deploy/sweeps/).
        #[arg(long)]
        preset: Option<String>,
        /// Write the table (CSV, JSON) and the plots into DIR.
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
        /// Print one JSON object with every variant.
        #[arg(long)]
        json: bool,
    },
    /// Launch the process graph of a manifest: plant, controller, recorder as OS processes.
    #[command(
        after_help = "Examples:\n  sbw run\n  sbw run deploy/launch/zenoh.toml --json\n  sbw run --transport zenoh --scenario deploy/scenarios/paper-env2.toml\n  sbw run deploy/launch/bench-emulated.toml   # controller - bus - bridge - Modbus TCP - emulated bench, vs Table 5"
    )]
    Run(crate::launch::RunArgs),
    /// Run one node (plant, controller, recorder, bridge, emulator) of a deployment.
    #[command(
        after_help = "Examples:\n  sbw node plant --config deploy/nodes/plant.toml\n  sbw node controller --config deploy/nodes/controller.toml\n  sbw node bridge --config deploy/bridge/bench-emulated.toml   # to a servo bench over Modbus\n  sbw node emulator --config deploy/emulator/bench.toml       # same as `sbw emulator`"
    )]
    Node(crate::node::NodeArgs),
    /// Emulate the Section 6 bench: a Modbus TCP/RTU servo drive and angle sensor around the plant model.
    #[command(
        long_about = "Emulates the paper's Section 6 bench on this machine: a Modbus TCP and/or RTU server (on a \
serial device or a pseudo-terminal pair it creates) that behaves like a servo drive in torque mode and a \
linear potentiometer read by a 16-bit ADC, laid out by the bridge's register map, with the scenario's \
plant model stepping in real time. `sbw node bridge` talks to it as to the real bench. Runs until SIGINT / \
SIGTERM (or --duration); prints `listening tcp=ADDR rtu=PATH` on stdout once it serves.",
        after_help = "Examples:\n  sbw emulator --config deploy/emulator/bench.toml\n  sbw emulator --config deploy/emulator/bench-rtu.toml   # RTU on a pty, linked at /tmp/sbw-bench.pty\n  sbw emulator --config deploy/emulator/bench.toml --tcp 127.0.0.1:0 --duration 10 --json"
    )]
    Emulator(crate::emulator::EmulatorArgs),
    /// Metrics and plots from an MCAP recording.
    #[command(
        after_help = "Examples:\n  sbw report out/local/local.mcap\n  sbw report out/local/local.mcap --out out/report --json"
    )]
    Report(crate::node::ReportArgs),
    /// Benchmarks of the closed loop over the bus and of the bus itself.
    #[command(subcommand)]
    Bench(crate::bench_loop::BenchCommand),
    /// Run the fault matrix (deploy/faults/matrix.toml) against the multi-process graph.
    #[command(
        after_help = "Every case runs as a short realtime `sbw run` per transport, with fault plans on the\n\
nodes' transports, kills and garbage frames; prints expected vs observed and pass/fail, and exits\n\
non-zero if a case failed.\n\n\
Examples:\n  sbw faults\n  sbw faults --transport zenoh --filter sensor-loss\n  sbw faults deploy/faults/matrix.toml --json"
    )]
    Faults(crate::faults::FaultsArgs),
    /// Issue the CA, certificates, passwords and Zenoh configs of a secured bench (mTLS,
    /// user/password, access control).
    Certs(crate::certs::CertsArgs),
    /// Send an operator command (enable, disable, estop, start, stop) to a running rig.
    #[command(
        after_help = "Uses the rig and [bus] of a node config file (transport, endpoints, TLS).\n\n\
Examples:\n  sbw control enable --config /etc/sbw/controller.toml   # arm a bridge started by systemd\n  \
sbw control estop --config deploy/nodes/controller.toml"
    )]
    Control(crate::control::ControlArgs),
    /// Run the bench network's Zenoh router (deploy/zenoh/router.json5 rendered by `sbw certs`).
    Router(crate::certs::RouterArgs),
}

/// Runs the parsed command line.
pub fn execute(cli: Cli) -> Result<ExitCode> {
    match cli.command {
        Command::Sim {
            scenario,
            controller,
            out,
            json,
        } => cmd_sim(&scenario, controller, out.as_deref(), json),
        Command::Reproduce {
            out,
            json,
            scenarios,
        } => crate::reproduce::command(out.as_deref(), json, scenarios.as_deref()),
        Command::Sweep {
            scenario,
            vary,
            seeds,
            preset,
            out,
            json,
        } => crate::sweep::command(
            scenario.as_deref(),
            &vary,
            seeds,
            preset.as_deref(),
            out.as_deref(),
            json,
        ),
        Command::Run(a) => crate::launch::cli(a),
        Command::Node(a) => crate::node::command(a.role, &a.config),
        Command::Emulator(a) => crate::emulator::cli(a),
        Command::Report(a) => crate::node::report::command(&a.recording, a.out.as_deref(), a.json),
        Command::Bench(b) => crate::bench_loop::cli(b),
        Command::Faults(a) => crate::faults::cli(a),
        Command::Certs(a) => crate::certs::command(&a),
        Command::Router(a) => crate::certs::router(&a),
        Command::Control(a) => crate::control::command(&a),
    }
}

/// Loads a scenario with the file named in the error.
pub fn load_scenario(path: &Path) -> Result<Scenario> {
    Scenario::load(path).map_err(anyhow::Error::new)
}

fn cmd_sim(
    path: &Path,
    controller: Option<ControllerKind>,
    out: Option<&Path>,
    json: bool,
) -> Result<ExitCode> {
    let scenario = load_scenario(path)?;
    let kind = scenario.controller_kind(controller);
    tracing::info!(scenario = %scenario.name, controller = %kind, steps = scenario.steps(), "sim");
    let progress = Progress::new(
        scenario.steps(),
        &format!("{} {}", scenario.name, kind),
        !json,
    );
    let result = run(
        &scenario,
        kind,
        RunOptions {
            trace: out.is_some(),
        },
        &mut progress.run_callback(),
    )
    .map_err(|e| anyhow::anyhow!("{}: field `{}`: {}", path.display(), e.field, e.message))?;
    progress.finish();
    if let Some(dir) = out {
        write_run_outputs(&result, dir, &format!("{}-{}", scenario.name, kind))?;
    }
    let mut stdout = std::io::stdout().lock();
    if json {
        serde_json::to_writer(&mut stdout, &SimJson::of(&result))?;
        writeln!(stdout)?;
    } else {
        write!(stdout, "{}", metrics_table(&result))?;
    }
    if let Some(d) = &result.diverged {
        tracing::error!(t = d.t, "run diverged: {}", d.reason);
        return Ok(ExitCode::from(2));
    }
    Ok(ExitCode::SUCCESS)
}

/// CSV + figure of one run into `dir`.
pub fn write_run_outputs(result: &RunResult, dir: &Path, stem: &str) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut files = Vec::new();
    if let Some(csv) = write_trace_csv(result, dir, stem)
        .with_context(|| format!("writing the CSV into {}", dir.display()))?
    {
        files.push(csv);
    }
    if let Some(trace) = &result.trace {
        warn_if_no_font();
        let panels = crate::plot::paper_panels(&[(result.controller.paper_name(), trace)]);
        let figs = crate::plot::write_figure(&dir.join(stem), &panels, 2)
            .map_err(|e| anyhow::anyhow!("plotting {stem}: {e}"))?;
        files.extend(figs);
    }
    for f in &files {
        tracing::info!(file = %f.display(), "wrote");
    }
    Ok(files)
}

/// Warns once that PNG figures will have no text.
pub fn warn_if_no_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        if crate::plot::fonts_available().is_none() {
            tracing::warn!(
                "no TrueType font found (looked at SBW_FONT and {:?}): PNG figures are written without labels; the SVG figures have them",
                crate::plot::FONT_PATHS
            );
        }
    });
}

/// Fails with a clear message when a path is needed but missing.
pub fn require<'a>(p: Option<&'a Path>, what: &str) -> Result<&'a Path> {
    match p {
        Some(p) => Ok(p),
        None => bail!("{what} is required"),
    }
}
