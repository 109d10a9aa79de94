//! The latency cost of the secured link (`sbw bench loop --tls`).

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use anyhow::{Context, Result, bail};
use sbw_launch::supervisor::Children;
use sbw_nodes::{NodeConfig, Role};
use sbw_runtime::StopFlag;
use sbw_secure::{CertOptions, generate};
use sbw_stats::Timing;

/// The latency cost of the secured link, both on loopback, over plain TCP and over TLS with
/// mutual TLS, user/password and the access control exactly as deployed (the configs rendered
/// by [`sbw_secure::generate`]):
/// - raw Zenoh round trips of a SensorSample frame through an echo node in another process, in
///   alternating rounds so that load drift hits both alike;
/// - the lockstep closed loop (simulated plant and controller, two processes; the plant with
///   the bridge's identity, the controller with the controller's), as `sbw bench loop` runs
///   it per transport: steps/s and the plant's round trip.
#[derive(Debug, Clone, serde::Serialize)]
pub struct TlsCost {
    /// Measured round trips per link kind.
    pub samples: u64,
    /// Plain TCP p50 (µs).
    pub tcp_rtt_p50_us: f64,
    /// Plain TCP p99 (µs).
    pub tcp_rtt_p99_us: f64,
    /// TLS (mTLS + usrpwd + ACL) p50 (µs).
    pub tls_rtt_p50_us: f64,
    /// TLS p99 (µs).
    pub tls_rtt_p99_us: f64,
    /// tls p50 − tcp p50 (µs).
    pub cost_p50_us: f64,
    /// tls p99 − tcp p99 (µs).
    pub cost_p99_us: f64,
    /// Lockstep steps per link kind.
    pub lockstep_steps: u64,
    /// Lockstep over plain TCP: steps/s.
    pub tcp_steps_per_s: f64,
    /// Lockstep over plain TCP: plant round trip p50 / p99 (µs).
    pub tcp_loop_rtt_p50_us: f64,
    /// See `tcp_loop_rtt_p50_us`.
    pub tcp_loop_rtt_p99_us: f64,
    /// Lockstep over TLS: steps/s.
    pub tls_steps_per_s: f64,
    /// Lockstep over TLS: plant round trip p50 / p99 (µs).
    pub tls_loop_rtt_p50_us: f64,
    /// See `tls_loop_rtt_p50_us`.
    pub tls_loop_rtt_p99_us: f64,
}

/// Measures [`TlsCost`] with `samples` round trips and `steps` lockstep steps (Ts = 0.1 ms) per
/// link kind on loopback ports `port..port + 6`.
pub fn tls_cost(samples: u64, steps: u64, port: u16, stop: &StopFlag) -> Result<TlsCost> {
    let tmp = std::env::temp_dir().join(format!(
        "sbw-tls-bench-{}-{}",
        std::process::id(),
        SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map_or(0, |d| d.subsec_nanos())
    ));
    let result = tls_cost_in(&tmp, samples, steps, port, stop);
    let _ = std::fs::remove_dir_all(&tmp);
    result
}

fn tls_cost_in(
    tmp: &Path,
    samples: u64,
    steps: u64,
    port: u16,
    stop: &StopFlag,
) -> Result<TlsCost> {
    let rig = format!("tlsb{}", std::process::id());
    let certs = tmp.join("certs");
    let mut o = CertOptions::new(&rig, &certs);
    o.days = 1;
    o.identities = vec!["bridge".into(), "controller".into()];
    let b = generate(&certs, &o)?;
    let plain = tmp.join("plain.json5");
    std::fs::write(
        &plain,
        "{ scouting: { multicast: { enabled: false }, gossip: { enabled: false } },\n  \
         transport: { link: { protocols: [\"tcp\"] } } }\n",
    )
    .with_context(|| format!("writing {}", plain.display()))?;
    let (mut tcp, mut tls) = (Vec::new(), Vec::new());
    let rounds = 2u64;
    let per_round = samples.div_ceil(rounds);
    for r in 0..rounds {
        for secure in [false, true] {
            let p = port + (2 * r + u64::from(secure)) as u16;
            eprintln!(
                "bench loop: zenoh {}: round {}/{rounds}, {per_round} round trips",
                if secure { "tls" } else { "tcp" },
                r + 1
            );
            let (scheme, ping_file, echo_file) = if secure {
                (
                    "tls",
                    Some(b.identity("bridge").map(|i| i.zenoh_peer.clone())),
                    Some(b.identity("controller").map(|i| i.zenoh_peer.clone())),
                )
            } else {
                // Same Zenoh settings but plain TCP, no authentication, no access control:
                // the difference is what the secured link adds.
                ("tcp", Some(Some(plain.clone())), Some(Some(plain.clone())))
            };
            let ep = format!("{scheme}/127.0.0.1:{p}");
            let v = ping_pong(
                tmp,
                &rig,
                &ep,
                ping_file.flatten(),
                echo_file.flatten(),
                per_round,
                stop,
            )?;
            if secure { &mut tls } else { &mut tcp }.extend(v);
        }
    }
    let t = Timing::of(&mut tcp);
    let s = Timing::of(&mut tls);
    let scenario = crate::files::short_scenario(tmp, 1e-4, steps)?;
    let mut lockstep = Vec::new();
    for (i, secure) in [false, true].into_iter().enumerate() {
        eprintln!(
            "bench loop: zenoh {}: lockstep, {steps} steps",
            if secure { "tls" } else { "tcp" }
        );
        let (ep, plant_file, ctrl_file) = if secure {
            (
                format!("tls/127.0.0.1:{}", port + 4 + i as u16),
                b.identity("bridge").map(|i| i.zenoh_peer.clone()),
                b.identity("controller").map(|i| i.zenoh_peer.clone()),
            )
        } else {
            (
                format!("tcp/127.0.0.1:{}", port + 4 + i as u16),
                Some(plain.clone()),
                Some(plain.clone()),
            )
        };
        lockstep.push(lockstep_over(
            tmp, &rig, &ep, plant_file, ctrl_file, &scenario, stop,
        )?);
    }
    Ok(TlsCost {
        samples: t.count.min(s.count),
        tcp_rtt_p50_us: t.p50_us,
        tcp_rtt_p99_us: t.p99_us,
        tls_rtt_p50_us: s.p50_us,
        tls_rtt_p99_us: s.p99_us,
        cost_p50_us: s.p50_us - t.p50_us,
        cost_p99_us: s.p99_us - t.p99_us,
        lockstep_steps: lockstep[0].steps.min(lockstep[1].steps),
        tcp_steps_per_s: lockstep[0].steps_per_s(),
        tcp_loop_rtt_p50_us: lockstep[0].rtt.p50_us,
        tcp_loop_rtt_p99_us: lockstep[0].rtt.p99_us,
        tls_steps_per_s: lockstep[1].steps_per_s(),
        tls_loop_rtt_p50_us: lockstep[1].rtt.p50_us,
        tls_loop_rtt_p99_us: lockstep[1].rtt.p99_us,
    })
}

/// A Zenoh bus on `ep` with `file` applied first: the listener, or the side that dials.
fn zenoh_bus(file: Option<PathBuf>, ep: &str, connect: bool) -> sbw_bus::BusConfig {
    let mut c = sbw_bus::BusConfig {
        transport: sbw_bus::TransportKind::Zenoh,
        ..sbw_bus::BusConfig::default()
    };
    c.zenoh.config_file = file;
    if connect {
        c.zenoh.connect = vec![ep.to_owned()];
    } else {
        c.zenoh.listen = vec![ep.to_owned()];
    }
    c
}

/// One lockstep run of `scenario`: `sbw node plant` listening on `ep` (the rig side, with
/// `plant_file`), `sbw node controller` dialling it (with `ctrl_file`); the plant's result.
fn lockstep_over(
    tmp: &Path,
    rig: &str,
    ep: &str,
    plant_file: Option<PathBuf>,
    ctrl_file: Option<PathBuf>,
    scenario: &Path,
    stop: &StopFlag,
) -> Result<sbw_nodes::result::PlantResult> {
    use sbw_nodes::{NodeConfig, PlantMode, Role, StartPolicy};
    let tag = ep.replace(['/', ':', '.'], "_");
    let result = tmp.join(format!("lockstep-{tag}.json"));
    let node = |name: &str, id: u32| -> Result<NodeConfig> {
        Ok(toml::from_str(&format!(
            "name = {name:?}\nrig = {rig:?}\nnode_id = {id}\nscenario = {:?}\n",
            scenario.display().to_string()
        ))?)
    };
    let mut plant = node("plant", 1)?;
    plant.bus = zenoh_bus(plant_file, ep, false);
    plant.plant.mode = PlantMode::Lockstep;
    plant.plant.start = StartPolicy::Ready;
    plant.plant.wait_for = vec!["controller".into()];
    // Zenoh propagates subscriptions after the Ready status: time for them to arrive.
    plant.plant.settle_ms = 500;
    plant.plant.result = Some(result.clone());
    plant.plant.stop_rig_at_end = true;
    let mut ctrl = node("controller", 2)?;
    ctrl.bus = zenoh_bus(ctrl_file, ep, true);
    // Lockstep: a paused plant is no fault (no SafeStop, which would answer no sample).
    ctrl.controller.safe_after_missed = 0;
    (plant.sources.command, ctrl.sources.sensor) = (vec![2], vec![1]);
    let plant_path = tmp.join(format!("plant-{tag}.toml"));
    let ctrl_path = tmp.join(format!("controller-{tag}.toml"));
    std::fs::write(&plant_path, toml::to_string(&plant)?)
        .with_context(|| format!("writing {}", plant_path.display()))?;
    std::fs::write(&ctrl_path, toml::to_string(&ctrl)?)
        .with_context(|| format!("writing {}", ctrl_path.display()))?;
    let exe = std::env::current_exe()?;
    let mut children = Children::default();
    children.start(&exe, "plant", Role::Plant, &plant_path)?;
    children.start(&exe, "controller", Role::Controller, &ctrl_path)?;
    // The plant ends at the scenario's end; the controller then gets SIGTERM (the access
    // control admits `control` from the operator only, so the plant's Stop does not reach it
    // over TLS). Both are bounded.
    let deadline = Instant::now() + Duration::from_secs(600);
    let mut terminated = false;
    while !children.all_exited() {
        children.poll();
        if !terminated && children.procs[0].status.is_some() {
            children.terminate_all();
            terminated = true;
        }
        if stop.is_set() {
            children.shut_down(Duration::from_secs(2));
            bail!("{ep}: interrupted");
        }
        if Instant::now() >= deadline {
            children.kill_all();
            bail!("{ep}: the lockstep run did not end within 600 s");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    for p in &children.procs {
        if !p.status.is_some_and(|s| s.success()) {
            bail!(
                "{ep}: lockstep {} exited with {:?} (its log is above)",
                p.name,
                p.status
            );
        }
    }
    let text = std::fs::read_to_string(&result)
        .with_context(|| format!("{ep}: reading the plant's result {}", result.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{ep}: {}", result.display()))
}

/// One ping-pong run: this process is the rig side (listens, publishes sensor frames), an
/// `sbw node echo` named "controller" (the identity the ACL lets publish commands) dials in
/// and returns every frame on the command topic. Round trips in ns.
fn ping_pong(
    tmp: &Path,
    rig: &str,
    ep: &str,
    ping_file: Option<PathBuf>,
    echo_file: Option<PathBuf>,
    samples: u64,
    stop: &StopFlag,
) -> Result<Vec<u32>> {
    use sbw_bus::Bus;
    use sbw_schemas::{NodeStatus, Signal, Topic};
    let zbus = |file: Option<PathBuf>, connect: bool| zenoh_bus(file, ep, connect);
    let mut echo_cfg: NodeConfig = toml::from_str(&format!(
        "name = \"controller\"\nrig = \"{rig}\"\nnode_id = 7\nscenario = \"{}\"\n",
        crate::files::repo_file("deploy/scenarios/paper-env1.toml").display()
    ))?;
    echo_cfg.bus = zbus(echo_file, true);
    // This process (source 8) is its rig side: its samples are echoed, its Stop ends the echo.
    echo_cfg.sources.sensor = vec![8];
    let cfg_path = tmp.join(format!("echo-{}.toml", ep.replace(['/', ':', '.'], "_")));
    std::fs::write(&cfg_path, toml::to_string(&echo_cfg)?)?;
    let bus = Bus::new(&zbus(ping_file, false), 8)?;
    let mut status = bus.subscriber::<NodeStatus>(&Topic::status(rig, "controller")?)?;
    let mut back = bus.raw_subscriber(&Topic::new(rig, Signal::Command)?)?;
    let mut out = bus.raw_publisher(&Topic::new(rig, Signal::Sensor)?)?;
    let mut control = bus.publisher::<sbw_schemas::Control>(&Topic::new(rig, Signal::Control)?)?;
    let exe = std::env::current_exe()?;
    let mut children = Children::default();
    children.start(&exe, "echo", Role::Echo, &cfg_path)?;
    let result = ping_loop(
        &bus,
        &mut status,
        back.as_mut(),
        out.as_mut(),
        &mut children,
        ep,
        samples,
        stop,
    );
    let _ = control.publish(
        &sbw_schemas::Control {
            command: sbw_schemas::ControlCommand::Stop,
            target: None,
        },
        0,
    );
    children.shut_down(Duration::from_secs(5));
    result
}

/// The measured part of [`ping_pong`]: waits for the echo, then times the round trips.
#[allow(clippy::too_many_arguments)]
fn ping_loop(
    bus: &sbw_bus::Bus,
    status: &mut sbw_bus::Subscriber<sbw_schemas::NodeStatus>,
    back: &mut dyn sbw_bus::RawSubscriber,
    out: &mut dyn sbw_bus::RawPublisher,
    children: &mut Children,
    ep: &str,
    samples: u64,
    stop: &StopFlag,
) -> Result<Vec<u32>> {
    crate::echo::wait_for_echo(status, &*out, children, stop, &format!(" ({ep})"))?;
    crate::echo::time_round_trips(out, back, bus.config().effective_wait(), samples, stop, ep)
}
