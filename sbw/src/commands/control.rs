//! `sbw control`: the operator's command line to a running rig (enable, disable, e-stop, start,
//! stop), for deployments without the launcher (a bridge started by systemd stays disabled until
//! an explicit `Enable`).
//!
//! It publishes `Control` on `sbw/<rig>/control` with the bus and rig of a node config file,
//! after waiting until the topic has a subscriber, and then **waits for the acknowledgement**: the
//! NodeStatus of the rig side (`--node`, default `bridge` or `plant`) must show the effect (e-stop
//! latched, enabled, disabled, started, stopped) within `--timeout-s`, else it exits non-zero
//! saying what it saw. Until then the command is repeated every 50 ms: every receiver treats
//! these commands idempotently (an e-stop latches, a second Enable of an armed envelope changes
//! nothing), and a receiver that still remembers an earlier `sbw control` of the same source id
//! (whose clock it cannot compare, from another machine) adopts the new one after a few frames.
//! It publishes with source id 250, which every node admits on its control topic.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use sbw_bus::{Bus, Publisher, Subscriber};
use sbw_runtime::OPERATOR_SOURCE;
use sbw_schemas::{Control, ControlCommand, NodeState, NodeStatus, Signal, Topic};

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
    after_help = "Uses the rig and [bus] of a node config file (transport, endpoints, TLS), and waits\n\
until the rig side's status shows the effect (exit status 0), or fails after --timeout-s.\n\n\
Examples:\n  sbw control enable --config /etc/sbw/controller.toml   # arm a bridge started by systemd\n  \
sbw control estop --config deploy/nodes/controller.toml\n  \
sbw control stop --config deploy/nodes/controller.toml --node plant"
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
    /// The node whose status acknowledges the command (repeatable; default: bridge, plant: the
    /// first that reports).
    #[arg(long, value_name = "NAME")]
    pub node: Vec<String>,
    /// Source id this tool publishes with. Nodes admit 250 (the operator) on their control
    /// topic; another id must be in their `[sources] control`.
    #[arg(long, default_value_t = OPERATOR_SOURCE)]
    pub source: u32,
    /// How long to wait for a subscriber on the control topic [s].
    #[arg(long, default_value_t = 5.0)]
    pub wait_s: f64,
    /// How long to wait for the acknowledgement once sent [s].
    #[arg(long, default_value_t = 5.0)]
    pub timeout_s: f64,
    /// Send without waiting for an acknowledgement (`--repeat` times, then `--linger-ms`).
    #[arg(long)]
    pub no_wait: bool,
    /// How many times the command is published at least (10 ms apart).
    #[arg(long, default_value_t = 3)]
    pub repeat: u32,
    /// With --no-wait: how long the publisher stays open after the last send [ms] (an iceoryx2
    /// publisher that closes takes its unread samples along).
    #[arg(long, default_value_t = 500)]
    pub linger_ms: u64,
}

/// Longest wait accepted on the command line [s].
const MAX_WAIT_S: f64 = 3600.0;

/// Runs `sbw control`.
pub fn run(a: &Args) -> Result<ExitCode> {
    for (flag, v) in [("--wait-s", a.wait_s), ("--timeout-s", a.timeout_s)] {
        if !(v.is_finite() && (0.0..=MAX_WAIT_S).contains(&v)) {
            bail!("{flag} {v}: must be a number of seconds in 0..={MAX_WAIT_S}");
        }
    }
    if !(1..=1000).contains(&a.repeat) {
        bail!("--repeat {}: must be in 1..=1000", a.repeat);
    }
    let cfg = NodeConfig::load(&a.config)?;
    let bus = Bus::new(&cfg.bus, a.source)
        .with_context(|| format!("{}: cannot open the bus", a.config.display()))?;
    let topic = Topic::new(&cfg.rig, Signal::Control)
        .with_context(|| format!("{}: rig {:?}", a.config.display(), cfg.rig))?;
    let names = if a.node.is_empty() {
        vec!["bridge".to_owned(), "plant".to_owned()]
    } else {
        a.node.clone()
    };
    let mut statuses = Vec::new();
    for n in &names {
        let t = Topic::status(&cfg.rig, n).with_context(|| format!("--node {n:?}"))?;
        statuses.push((n.clone(), bus.subscriber::<NodeStatus>(&t)?));
    }
    let mut publisher = bus.publisher::<Control>(&topic)?;
    wait_for_subscriber(&publisher, &topic, a.wait_s)?;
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
    if a.no_wait {
        std::thread::sleep(Duration::from_millis(a.linger_ms));
        eprintln!(
            "sbw control: {:?} sent {} time(s) on {} (not acknowledged: --no-wait)",
            msg.command,
            a.repeat,
            topic.as_str()
        );
        return Ok(ExitCode::SUCCESS);
    }
    let (node, status) = acknowledge(&mut publisher, &msg, &mut statuses, a.timeout_s)?;
    eprintln!(
        "sbw control: {:?} acknowledged by {node}: state {:?}",
        msg.command, status.state
    );
    Ok(ExitCode::SUCCESS)
}

fn wait_for_subscriber(p: &Publisher<Control>, topic: &Topic, wait_s: f64) -> Result<()> {
    let deadline = Instant::now() + Duration::from_secs_f64(wait_s);
    while !p.has_subscribers()? {
        if Instant::now() >= deadline {
            bail!(
                "no node subscribes to {} within {wait_s} s (is the rig running, same transport and endpoints?)",
                topic.as_str()
            );
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    Ok(())
}

/// What a status says of a command.
#[derive(Debug, PartialEq, Eq)]
enum Verdict {
    /// Not yet.
    Pending,
    /// The effect is there.
    Done,
    /// The node refused it (why).
    Refused(&'static str),
}

/// Whether `now` (after `before`, the first status seen) shows the effect of `command`.
fn verdict(command: ControlCommand, before: &NodeStatus, now: &NodeStatus) -> Verdict {
    use NodeState as S;
    let done = match command {
        ControlCommand::EStop => {
            now.interventions.estops > before.interventions.estops
                || matches!(now.state, S::SafeState | S::Stopped)
        }
        ControlCommand::Enable => {
            if now.interventions.enable_refused > before.interventions.enable_refused {
                return Verdict::Refused("enable refused: the drive reports a fault");
            }
            matches!(now.state, S::Running | S::Degraded)
        }
        ControlCommand::Disable => matches!(now.state, S::Ready | S::Stopped),
        ControlCommand::Start => matches!(now.state, S::Running | S::Degraded | S::Stopped),
        ControlCommand::Stop => now.state == S::Stopped,
    };
    if done {
        Verdict::Done
    } else if now.state == S::Fault {
        Verdict::Refused("the node reports Fault")
    } else {
        Verdict::Pending
    }
}

/// Repeats `msg` every 50 ms until one of the nodes' status shows its effect.
fn acknowledge(
    publisher: &mut Publisher<Control>,
    msg: &Control,
    statuses: &mut [(String, Subscriber<NodeStatus>)],
    timeout_s: f64,
) -> Result<(String, NodeStatus)> {
    let deadline = Instant::now() + Duration::from_secs_f64(timeout_s);
    let mut first: Vec<Option<NodeStatus>> = vec![None; statuses.len()];
    let mut last: Vec<Option<NodeStatus>> = vec![None; statuses.len()];
    let mut next_send = Instant::now() + Duration::from_millis(50);
    while Instant::now() < deadline {
        for (i, (name, sub)) in statuses.iter_mut().enumerate() {
            while let Some(s) = sub.try_recv()? {
                let before = *first[i].get_or_insert(s.message);
                last[i] = Some(s.message);
                match verdict(msg.command, &before, &s.message) {
                    Verdict::Done => return Ok((name.clone(), s.message)),
                    Verdict::Refused(why) => bail!("{:?}: {name}: {why}", msg.command),
                    Verdict::Pending => {}
                }
            }
        }
        if Instant::now() >= next_send {
            publisher.publish(msg, 0)?;
            next_send = Instant::now() + Duration::from_millis(50);
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let seen: Vec<String> = statuses
        .iter()
        .zip(&last)
        .map(|((n, _), s)| match s {
            Some(s) => format!("{n}: {:?}", s.state),
            None => format!("{n}: no status"),
        })
        .collect();
    bail!(
        "{:?} not acknowledged within {timeout_s} s ({}); is --node right?",
        msg.command,
        seen.join(", ")
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn st(state: NodeState) -> NodeStatus {
        NodeStatus {
            state,
            ..NodeStatus::default()
        }
    }

    #[test]
    fn verdicts_follow_the_effect_of_each_command() {
        use NodeState as S;
        let ready = st(S::Ready);
        assert_eq!(
            verdict(ControlCommand::Enable, &ready, &ready),
            Verdict::Pending
        );
        assert_eq!(
            verdict(ControlCommand::Enable, &ready, &st(S::Running)),
            Verdict::Done
        );
        let mut refused = ready;
        refused.interventions.enable_refused = 1;
        assert!(matches!(
            verdict(ControlCommand::Enable, &ready, &refused),
            Verdict::Refused(_)
        ));
        let mut estopped = st(S::Running);
        estopped.interventions.estops = 1;
        assert_eq!(
            verdict(ControlCommand::EStop, &st(S::Running), &estopped),
            Verdict::Done
        );
        assert_eq!(
            verdict(ControlCommand::Stop, &ready, &st(S::Running)),
            Verdict::Pending
        );
        assert_eq!(
            verdict(ControlCommand::Stop, &ready, &st(S::Stopped)),
            Verdict::Done
        );
        assert!(matches!(
            verdict(ControlCommand::Disable, &ready, &st(S::Fault)),
            Verdict::Refused(_)
        ));
    }
}
