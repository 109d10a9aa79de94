//! `sbw bench loop` and `sbw bench bus`: the closed loop over the bus, next to the raw
//! transport round trip measured in the same run.
//!
//! - **raw round trip**: this process publishes a SensorSample-sized frame on
//!   `sbw/<rig>/sensor`; an echo node (`sbw node echo`, a separate process) republishes the
//!   bytes unchanged on `sbw/<rig>/command`; the time until they are back is one round trip.
//! - **lockstep loop**: `sbw run`'s graph without recorder (plant + AIT2FLSC controller,
//!   paper-env1 cut to `--steps` steps): steps per second of wall time, and the plant's
//!   per-step round trip (sample published → its command received). One closed-loop step
//!   is one round trip plus the control law and the plant integration, so the target is
//!   ≥ 0.8 × 1 / (raw round-trip p50) steps per second.
//! - **realtime**: the same graph paced by the clock at 1 kHz (Ts = 1 ms) and 10 kHz
//!   (Ts = 0.1 ms): deadline misses (a command not there before the next sample, or the plant
//!   waking more than one period late) and the p99 of the wake-up jitter.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Result, bail};
use sbw_bus::{Bus, BusConfig, TransportKind, WaitStrategy, recv_with};
use sbw_schemas::{FrameMeta, NodeState, NodeStatus, SensorSample, Signal, Topic};
use serde::Serialize;

pub mod tls;

use sbw_launch::supervisor::Children;
use sbw_launch::{LaunchOptions, Manifest};
use sbw_nodes::{NodeConfig, PlantMode, Role};
use sbw_runtime::StopFlag;
use sbw_sim::Scenario;
use sbw_stats::Timing;

/// What `sbw bench loop` measures.
#[derive(Debug, Clone)]
pub struct LoopOptions {
    /// Only this transport (none: iceoryx2 and zenoh).
    pub transport: Option<TransportKind>,
    /// Lockstep steps per transport.
    pub steps: u64,
    /// Raw round trips per transport.
    pub samples: u64,
    /// Skip the realtime runs.
    pub no_realtime: bool,
    /// Wait strategy of every node and of the raw ping-pong (none: the default manifest's).
    pub wait: Option<WaitStrategy>,
    /// Also measure the latency cost of TLS against plain TCP ([`tls::TlsCost`]).
    pub tls: bool,
    /// First Zenoh port.
    pub zenoh_port: u16,
}

/// Lockstep figures of one transport.
#[derive(Clone, Debug, Serialize)]
pub struct LockstepFigures {
    /// Transport.
    pub transport: String,
    /// Closed-loop steps per second.
    pub steps_per_s: f64,
    /// Plant-side round trip p50 (µs).
    pub rtt_p50_us: f64,
    /// Plant-side round trip p99 (µs).
    pub rtt_p99_us: f64,
    /// Raw transport round trip p50 (µs), same run.
    pub raw_rtt_p50_us: f64,
    /// Raw transport round trip p99 (µs).
    pub raw_rtt_p99_us: f64,
    /// 0.8 / raw p50.
    pub target_steps_per_s: f64,
    /// steps_per_s ≥ target.
    pub meets_target: bool,
    /// Steps run.
    pub steps: u64,
    /// Realtime runs at 1 kHz and 10 kHz (empty with `--no-realtime`).
    pub realtime: Vec<RealtimeFigures>,
}

/// Realtime figures of one transport and rate.
#[derive(Clone, Debug, Serialize)]
pub struct RealtimeFigures {
    /// Rate (Hz).
    pub rate_hz: f64,
    /// Steps run.
    pub steps: u64,
    /// Missed deadlines.
    pub deadline_misses: u64,
    /// Of which the plant overran.
    pub overruns: u64,
    /// Late commands.
    pub late: u64,
    /// Wake-up jitter p99 (µs).
    pub jitter_p99_us: f64,
    /// Wake-up jitter max (µs).
    pub jitter_max_us: f64,
    /// Round trip p99 (µs).
    pub rtt_p99_us: f64,
}

/// The `sbw bench loop --json` object: per transport `steps_per_s`, `rtt_p50_us`,
/// `rtt_p99_us`, `raw_rtt_p50_us` (and a few more), and per realtime rate `rate_hz`,
/// `deadline_misses`, `jitter_p99_us` (and a few more):
/// `{"transports": [{"transport": "iceoryx2", "steps_per_s": …, "realtime": [{"rate_hz": …}]}]}`.
#[derive(Clone, Debug, Serialize)]
pub struct LoopReport {
    /// Per transport.
    pub transports: Vec<LockstepFigures>,
    /// `--tls`: Zenoh over TLS against plain TCP.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tls: Option<tls::TlsCost>,
}

fn transports(t: Option<TransportKind>) -> Vec<TransportKind> {
    t.map_or_else(
        || vec![TransportKind::Iceoryx2, TransportKind::Zenoh],
        |t| vec![t],
    )
}

/// A file of the repository: relative to the working directory, else to the source tree.
pub fn repo_file(rel: &str) -> PathBuf {
    let p = PathBuf::from(rel);
    if p.exists() {
        return p;
    }
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(rel)
}

fn unique(prefix: &str) -> String {
    let n = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    format!("{prefix}{}x{n:x}", std::process::id())
}

/// paper-env1 with period `ts` cut to `steps` steps, written into `dir`.
pub fn short_scenario(dir: &Path, ts: f64, steps: u64) -> Result<PathBuf> {
    let mut s = Scenario::load(&repo_file("deploy/scenarios/paper-env1.toml"))?;
    s.ts = ts;
    s.duration = steps as f64 * ts;
    s.metrics.end_s = s.duration;
    s.metrics.window_s = s.duration;
    s.validate()
        .map_err(|e| anyhow::anyhow!("bench scenario: field `{}`: {}", e.field, e.message()))?;
    let path = dir.join(format!("bench-{}-{steps}.toml", (1.0 / ts).round()));
    std::fs::write(&path, toml::to_string(&s)?)?;
    Ok(path)
}

/// Runs `sbw bench loop`: per transport the raw round trip, the lockstep loop and (unless
/// `no_realtime`) the realtime loop at 1 kHz and 10 kHz; with `tls`, the cost of TLS.
pub fn run_loop(a: &LoopOptions, stop: &StopFlag) -> Result<LoopReport> {
    let dir = tempdir()?;
    let mut manifest = Manifest::load(&repo_file(sbw_launch::DEFAULT_MANIFEST))?;
    // One wait strategy for the loop and the raw round trip it is compared with.
    if let Some(w) = a.wait {
        manifest.bus.wait = w;
        manifest.bus.zenoh.wait = None;
    }
    let wait = manifest.bus.wait;
    let mut report = LoopReport {
        transports: Vec::new(),
        tls: None,
    };
    let lock_scn = short_scenario(&dir, 1e-4, a.steps)?;
    for (i, t) in transports(a.transport).into_iter().enumerate() {
        let port = a.zenoh_port + 20 * i as u16;
        eprintln!("bench loop: {t}: raw round trip ({} samples)", a.samples);
        let raw = raw_rtt(t, wait, a.samples, port, &dir, stop)?;
        eprintln!("bench loop: {t}: lockstep, {} steps", a.steps);
        let o = LaunchOptions {
            transport: Some(t),
            rig: Some(unique("bl")),
            scenario: Some(lock_scn.clone()),
            mode: Some(PlantMode::Lockstep),
            zenoh_port: Some(port + 5),
            no_recorder: true,
            ..LaunchOptions::default()
        };
        let out = sbw_launch::run_graph(&manifest, &o, stop)?;
        let _ = std::fs::remove_dir_all(&out.run_dir);
        let p = &out.plant;
        let target = if raw.p50_us > 0.0 {
            0.8e6 / raw.p50_us
        } else {
            0.0
        };
        let mut figures = LockstepFigures {
            transport: t.to_string(),
            steps_per_s: p.steps_per_s(),
            rtt_p50_us: p.rtt.p50_us,
            rtt_p99_us: p.rtt.p99_us,
            raw_rtt_p50_us: raw.p50_us,
            raw_rtt_p99_us: raw.p99_us,
            target_steps_per_s: target,
            meets_target: p.steps_per_s() >= target,
            steps: p.steps,
            realtime: Vec::new(),
        };
        if !a.no_realtime {
            for (j, (ts, steps)) in [(1e-3, 2_000u64), (1e-4, 10_000u64)]
                .into_iter()
                .enumerate()
            {
                eprintln!(
                    "bench loop: {t}: realtime {:.0} Hz, {steps} steps",
                    1.0 / ts
                );
                let scn = short_scenario(&dir, ts, steps)?;
                let o = LaunchOptions {
                    transport: Some(t),
                    rig: Some(unique("br")),
                    scenario: Some(scn),
                    mode: Some(PlantMode::Realtime),
                    zenoh_port: Some(port + 10 + 5 * j as u16),
                    no_recorder: true,
                    ..LaunchOptions::default()
                };
                let out = sbw_launch::run_graph(&manifest, &o, stop)?;
                let _ = std::fs::remove_dir_all(&out.run_dir);
                let p = &out.plant;
                let rt = p.realtime.unwrap_or_default();
                figures.realtime.push(RealtimeFigures {
                    rate_hz: rt.rate_hz,
                    steps: p.steps,
                    deadline_misses: rt.deadline_misses,
                    overruns: rt.overruns,
                    late: rt.late,
                    jitter_p99_us: rt.jitter.p99_us,
                    jitter_max_us: rt.jitter.max_us,
                    rtt_p99_us: p.rtt.p99_us,
                });
            }
        }
        report.transports.push(figures);
    }
    if a.tls {
        report.tls = Some(tls::tls_cost(a.samples, a.steps, a.zenoh_port + 90, stop)?);
    }
    let _ = std::fs::remove_dir_all(&dir);
    Ok(report)
}

fn tempdir() -> Result<PathBuf> {
    let d = std::env::temp_dir().join(unique("sbw-bench-"));
    std::fs::create_dir_all(&d)?;
    Ok(d)
}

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
        if let Some(s) = status.try_recv()? {
            if s.message.state == NodeState::Ready {
                break;
            }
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
