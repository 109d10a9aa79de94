//! `sbw control`: the operator's command line to a running rig (enable, disable, e-stop, start,
//! stop), for deployments without the launcher (e.g. a bridge started by systemd stays disabled
//! until an explicit `Enable`, issue 7).
//!
//! It publishes `Control` on `sbw/<rig>/control` with the bus and rig of a node config file, after
//! waiting until the topic has a subscriber (so the command is not published into the void), and
//! repeats it a few times: every receiver treats these commands idempotently (an e-stop latches,
//! a second Enable of an armed envelope changes nothing).

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use sbw_bus::Bus;
use sbw_schemas::{Control, ControlCommand, Signal, Topic};

use sbw_nodes::NodeConfig;

/// The command to send.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum OperatorCommand {
    /// Arm the actuator (the bridge leaves its initial disabled state).
    Enable,
    /// Power stage off.
    Disable,
    /// Emergency stop: safe state now, latched until the next Enable.
    Estop,
    /// Start the loop (nodes started with `start = "control"`).
    Start,
    /// Stop the loop and let the nodes exit.
    Stop,
}

impl From<OperatorCommand> for ControlCommand {
    fn from(c: OperatorCommand) -> Self {
        match c {
            OperatorCommand::Enable => ControlCommand::Enable,
            OperatorCommand::Disable => ControlCommand::Disable,
            OperatorCommand::Estop => ControlCommand::EStop,
            OperatorCommand::Start => ControlCommand::Start,
            OperatorCommand::Stop => ControlCommand::Stop,
        }
    }
}

/// Arguments of `sbw control`.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Uses the rig and [bus] of a node config file (transport, endpoints, TLS).\n\n\
Examples:\n  sbw control enable --config /etc/sbw/controller.toml   # arm a bridge started by systemd\n  \
sbw control estop --config deploy/nodes/controller.toml"
)]
pub struct Args {
    /// What to send.
    #[arg(value_enum)]
    pub command: OperatorCommand,
    /// A node config file whose `rig` and `[bus]` (transport, Zenoh endpoints, TLS config) are used,
    /// e.g. the controller's.
    #[arg(long, value_name = "FILE")]
    pub config: PathBuf,
    /// Source node id of the node the command is meant for (default: every node).
    #[arg(long)]
    pub target: Option<u32>,
    /// Source id this tool publishes with (must differ from every node's on the control topic).
    #[arg(long, default_value_t = 250)]
    pub source: u32,
    /// How long to wait for a subscriber on the control topic [s].
    #[arg(long, default_value_t = 5.0)]
    pub wait_s: f64,
    /// How many times the command is published (10 ms apart).
    #[arg(long, default_value_t = 3)]
    pub repeat: u32,
    /// How long the publisher stays open after the last send [ms]: an iceoryx2 publisher that
    /// closes takes its unread samples along, so the receivers get this long to read them.
    #[arg(long, default_value_t = 500)]
    pub linger_ms: u64,
}

/// Runs `sbw control`.
pub fn run(a: &Args) -> Result<std::process::ExitCode> {
    if !(a.wait_s.is_finite() && a.wait_s >= 0.0) {
        bail!("--wait-s {}: must be a finite number >= 0", a.wait_s);
    }
    if a.repeat == 0 {
        bail!("--repeat 0: must be at least 1");
    }
    let cfg = NodeConfig::load(&a.config)?;
    let bus = Bus::new(&cfg.bus, a.source)
        .with_context(|| format!("{}: cannot open the bus", a.config.display()))?;
    let topic = Topic::new(&cfg.rig, Signal::Control)
        .with_context(|| format!("{}: rig {:?}", a.config.display(), cfg.rig))?;
    let mut publisher = bus.publisher::<Control>(&topic)?;
    let deadline = Instant::now() + Duration::from_secs_f64(a.wait_s);
    while !publisher.has_subscribers()? {
        if Instant::now() >= deadline {
            bail!(
                "no node subscribes to {} within {} s (is the rig running, same transport and endpoints?)",
                topic.as_str(),
                a.wait_s
            );
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let msg = Control {
        command: a.command.into(),
        target: a.target,
    };
    for i in 0..a.repeat {
        if i > 0 {
            std::thread::sleep(Duration::from_millis(10));
        }
        publisher.publish(&msg, 0)?;
    }
    std::thread::sleep(Duration::from_millis(a.linger_ms));
    eprintln!(
        "sbw control: {:?} sent {} time(s) on {}",
        msg.command,
        a.repeat,
        topic.as_str()
    );
    Ok(std::process::ExitCode::SUCCESS)
}
