//! The raw round trip: this process publishes a SensorSample-sized frame, an echo node in
//! another process (`sbw node echo`) sends the bytes back unchanged.

use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::{Result, bail};
use sbw_bus::{Bus, BusConfig, TransportKind, WaitStrategy, recv_with};
use sbw_launch::supervisor::Children;
use sbw_nodes::{NodeConfig, Role};
use sbw_runtime::StopFlag;
use sbw_schemas::{FrameMeta, NodeState, NodeStatus, SensorSample, Signal, Topic};
use sbw_stats::Timing;

use crate::files::{repo_file, unique};

/// Waits (30 s at most) until the echo node started in `children` reports Ready and subscribes to
/// `out`, then lets Zenoh declarations settle for 100 ms. `what` names the link in errors.
pub fn wait_for_echo(
    status: &mut sbw_bus::Subscriber<NodeStatus>,
    out: &dyn sbw_bus::RawPublisher,
    children: &mut Children,
    stop: &StopFlag,
    what: &str,
) -> Result<()> {
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        // Ready, or already Running: a subscriber whose link came up late (Zenoh retries its
        // connect once a second) misses the Ready heartbeats of an echo that starts at once.
        if let Some(s) = status.try_recv()?
            && matches!(s.message.state, NodeState::Ready | NodeState::Running)
        {
            break;
        }
        if !children.poll().is_empty() {
            bail!("the echo node exited before it was ready{what}");
        }
        if Instant::now() >= deadline || stop.is_set() {
            bail!("the echo node was not ready within 30 s{what}");
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    while !out.has_subscribers()? {
        if Instant::now() >= deadline {
            bail!("the echo node did not subscribe within 30 s{what}");
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    std::thread::sleep(Duration::from_millis(100));
    Ok(())
}

/// Raw ping-pong against an echo node in another process.
pub fn raw_rtt(
    t: TransportKind,
    wait: WaitStrategy,
    samples: u64,
    port: u16,
    dir: &Path,
    stop: &StopFlag,
) -> Result<Timing> {
    let rig = unique("bb");
    let ep = format!("tcp/127.0.0.1:{port}");
    let mut echo_bus = BusConfig {
        transport: t,
        wait,
        ..BusConfig::default()
    };
    echo_bus.zenoh.listen = vec![ep.clone()];
    let mut echo_cfg: NodeConfig = toml::from_str(&format!(
        "name = \"echo\"\nrig = \"{rig}\"\nnode_id = 7\nscenario = \"{}\"\n",
        repo_file("deploy/scenarios/paper-env1.toml").display()
    ))?;
    echo_cfg.bus = echo_bus;
    // This process (source 8) is its rig side: its samples are echoed, its Stop ends the echo.
    echo_cfg.sources.sensor = vec![8];
    let cfg_path = dir.join(format!("{rig}-echo.toml"));
    std::fs::write(&cfg_path, toml::to_string(&echo_cfg)?)?;
    let mut ping_bus = BusConfig {
        transport: t,
        wait,
        ..BusConfig::default()
    };
    ping_bus.zenoh.connect = vec![ep];
    let bus = Bus::new(&ping_bus, 8)?;
    let mut status = bus.subscriber::<NodeStatus>(&Topic::status(&rig, "echo")?)?;
    let mut back = bus.raw_subscriber(&Topic::new(&rig, Signal::Command)?)?;
    let mut out = bus.raw_publisher(&Topic::new(&rig, Signal::Sensor)?)?;
    let mut control = bus.publisher::<sbw_schemas::Control>(&Topic::new(&rig, Signal::Control)?)?;
    let exe = std::env::current_exe()?;
    let mut children = Children::default();
    children.start(&exe, "echo", Role::Echo, &cfg_path)?;
    wait_for_echo(&mut status, &*out, &mut children, stop, "")?;
    let mut rtt = time_round_trips(
        out.as_mut(),
        back.as_mut(),
        bus.config().effective_wait(),
        samples,
        stop,
        &t.to_string(),
    )?;
    control.publish(
        &sbw_schemas::Control {
            command: sbw_schemas::ControlCommand::Stop,
            target: None,
        },
        0,
    )?;
    children.shut_down(Duration::from_secs(5));
    Ok(Timing::of(&mut rtt))
}

/// `samples` round trips of a SensorSample frame through an echo (after `samples / 10`, at
/// least 100, for warm-up): out → echo → back, each waited for up to 2 s. Round trips in ns.
pub(crate) fn time_round_trips(
    out: &mut dyn sbw_bus::RawPublisher,
    back: &mut dyn sbw_bus::RawSubscriber,
    wait: WaitStrategy,
    samples: u64,
    stop: &StopFlag,
    what: &str,
) -> Result<Vec<u32>> {
    let mut frame = vec![0u8; sbw_schemas::MAX_FRAME_LEN];
    let n = sbw_schemas::encode(
        &SensorSample {
            steering_angle: 0.1,
            ..SensorSample::default()
        },
        &FrameMeta::default(),
        &mut frame,
    )?;
    let mut buf = vec![0u8; 512];
    let warmup = (samples / 10).max(100);
    let mut rtt = Vec::with_capacity(samples as usize);
    for i in 0..warmup + samples {
        if stop.is_set() {
            break;
        }
        let t0 = Instant::now();
        out.publish(&frame[..n])?;
        match recv_with(back, &mut buf, wait, t0 + Duration::from_secs(2))? {
            Some(_) if i >= warmup => {
                rtt.push(t0.elapsed().as_nanos().min(u128::from(u32::MAX)) as u32);
            }
            Some(_) => {}
            None => bail!("{what}: no echo within 2 s (round trip {i})"),
        }
    }
    Ok(rtt)
}
