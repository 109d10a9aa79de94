//! A small peer process for the bus's multi-process tests (and for trying a deployment by hand).
//!
//! ```text
//! sbw-bus-peer --config BUS.toml --rig RIG [--node-id N] [--mode echo|hang] [--timeout-s S]
//! ```
//! - `echo` (default): subscribes to `sbw/RIG/sensor` and `sbw/RIG/control`, announces
//!   `NodeStatus{state: Ready}` on `sbw/RIG/status/peer`, answers every OK SensorSample with an
//!   ActuatorCommand (torque = 2 × angle, answers = the sample's sequence counter) until a
//!   `Control{Stop}` arrives, then publishes a final status (state Stopped, its E2E counters of
//!   the sensor topic) and exits 0.
//! - `hang`: subscribes and announces Ready, then sleeps until killed (for crash-cleanup tests).
//!
//! Exit codes: 0 done, 2 usage, 3 bus error, 4 timeout.

use std::time::{Duration, Instant};

use sbw_bus::{Bus, BusConfig, BusError};
use sbw_schemas::{
    ActuatorCommand, CommandMode, Control, ControlCommand, NodeRole, NodeState, NodeStatus,
    SensorSample, Signal, Topic,
};

struct Args {
    config: String,
    rig: String,
    node_id: u32,
    mode: String,
    timeout: Duration,
}

fn usage(msg: &str) -> ! {
    eprintln!("sbw-bus-peer: {msg}");
    eprintln!(
        "usage: sbw-bus-peer --config BUS.toml --rig RIG [--node-id N] [--mode echo|hang] [--timeout-s S]"
    );
    std::process::exit(2)
}

fn parse() -> Args {
    let mut a = Args {
        config: String::new(),
        rig: String::new(),
        node_id: 2,
        mode: "echo".into(),
        timeout: Duration::from_secs(60),
    };
    let mut it = std::env::args().skip(1);
    while let Some(k) = it.next() {
        let v = it
            .next()
            .unwrap_or_else(|| usage(&format!("{k} needs a value")));
        match k.as_str() {
            "--config" => a.config = v,
            "--rig" => a.rig = v,
            "--node-id" => {
                a.node_id = v
                    .parse()
                    .unwrap_or_else(|_| usage(&format!("--node-id {v}: not a u32")))
            }
            "--mode" => a.mode = v,
            "--timeout-s" => {
                a.timeout = Duration::from_secs(
                    v.parse()
                        .unwrap_or_else(|_| usage(&format!("--timeout-s {v}: not a number"))),
                )
            }
            _ => usage(&format!("unknown argument {k}")),
        }
    }
    if a.config.is_empty() || a.rig.is_empty() {
        usage("--config and --rig are required");
    }
    if a.mode != "echo" && a.mode != "hang" {
        usage(&format!("--mode {}: expected echo or hang", a.mode));
    }
    a
}

enum Outcome {
    Done,
    Timeout,
}

fn run(a: &Args) -> Result<Outcome, BusError> {
    let text = std::fs::read_to_string(&a.config)
        .map_err(|e| BusError::ConfigParse(format!("{}: {e}", a.config)))?;
    let config = BusConfig::from_toml(&text)?;
    let bus = Bus::new(&config, a.node_id)?;
    let mut sensor = bus.subscriber::<SensorSample>(&Topic::new(&a.rig, Signal::Sensor)?)?;
    let mut control = bus.subscriber::<Control>(&Topic::new(&a.rig, Signal::Control)?)?;
    let mut command = bus.publisher::<ActuatorCommand>(&Topic::new(&a.rig, Signal::Command)?)?;
    let mut status = bus.publisher::<NodeStatus>(&Topic::status(&a.rig, "peer")?)?;
    let started = Instant::now();
    let deadline = started + a.timeout;
    let mut st = NodeStatus {
        role: NodeRole::Other,
        state: NodeState::Ready,
        ..Default::default()
    };
    // Announce readiness until someone listens to our status (then once more for good measure).
    if !status.wait_for_subscribers(deadline)? {
        return Ok(Outcome::Timeout);
    }
    status.publish(&st, 0)?;
    if a.mode == "hang" {
        loop {
            std::thread::sleep(Duration::from_millis(100));
            if Instant::now() > deadline {
                return Ok(Outcome::Timeout);
            }
        }
    }
    st.state = NodeState::Running;
    loop {
        if Instant::now() > deadline {
            return Ok(Outcome::Timeout);
        }
        if let Some(c) = control.try_recv()?
            && c.message.command == ControlCommand::Stop
        {
            break;
        }
        if let Some(r) = sensor.recv_deadline(Instant::now() + Duration::from_millis(20))? {
            let cmd = ActuatorCommand {
                torque: 2.0 * r.message.steering_angle,
                mode: CommandMode::Run,
                answers: r.header.sequence,
            };
            command.publish(&cmd, r.header.sim_time_ns)?;
        }
    }
    // Drain what is left so that the counters are complete.
    while sensor.try_recv()?.is_some() {}
    st.state = NodeState::Stopped;
    st.heartbeat = 1;
    st.uptime_ms = started.elapsed().as_millis() as u64;
    st.published = command.published();
    st.e2e = *sensor.counters();
    status.publish(&st, 0)?;
    // Give a remote subscriber time to receive the final status before the session closes.
    std::thread::sleep(Duration::from_millis(200));
    Ok(Outcome::Done)
}

fn main() {
    let a = parse();
    match run(&a) {
        Ok(Outcome::Done) => {}
        Ok(Outcome::Timeout) => {
            eprintln!("sbw-bus-peer: timed out after {:?}", a.timeout);
            std::process::exit(4)
        }
        Err(e) => {
            eprintln!("sbw-bus-peer: {e}");
            std::process::exit(3)
        }
    }
}
