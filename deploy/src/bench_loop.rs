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

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use sbw_bus::{Bus, BusConfig, TransportKind, recv_with};
use sbw_schemas::{FrameMeta, NodeState, NodeStatus, SensorSample, Signal, Topic};
use serde::Serialize;

use crate::launch::{LaunchOptions, Manifest};
use crate::node::plant::Timing;
use crate::node::{NodeConfig, PlantMode, Role, StopFlag};
use crate::scenario::Scenario;

/// `sbw bench ...`.
#[derive(Debug, Clone, clap::Subcommand)]
pub enum BenchCommand {
    /// Lockstep steps/s and closed-loop round trip per transport, raw transport round trip,
    /// realtime deadline misses and jitter at 1 kHz and 10 kHz.
    #[command(
        after_help = "Examples:\n  sbw bench loop\n  sbw bench loop --transport iceoryx2 --json"
    )]
    Loop(LoopArgs),
    /// Ping-pong round trips (p50, p90, p99, max) of SensorSample-sized frames between two
    /// processes.
    #[command(after_help = "Examples:\n  sbw bench bus --transport zenoh --samples 20000 --json")]
    Bus(BusArgs),
}

/// `sbw bench loop` arguments.
#[derive(Debug, Clone, clap::Args)]
pub struct LoopArgs {
    /// Only this transport (default: iceoryx2 and zenoh).
    #[arg(long)]
    pub transport: Option<TransportKind>,
    /// Lockstep steps per transport.
    #[arg(long, default_value_t = 20_000)]
    pub steps: u64,
    /// Raw round trips per transport.
    #[arg(long, default_value_t = 10_000)]
    pub samples: u64,
    /// Skip the realtime runs.
    #[arg(long)]
    pub no_realtime: bool,
    /// First Zenoh port.
    #[arg(long, default_value_t = 17_447)]
    pub zenoh_port: u16,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// `sbw bench bus` arguments.
#[derive(Debug, Clone, clap::Args)]
pub struct BusArgs {
    /// Transport (default: iceoryx2 and zenoh).
    #[arg(long)]
    pub transport: Option<TransportKind>,
    /// Round trips.
    #[arg(long, default_value_t = 10_000)]
    pub samples: u64,
    /// First Zenoh port.
    #[arg(long, default_value_t = 17_547)]
    pub zenoh_port: u16,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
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
}

/// Realtime figures of one transport and rate.
#[derive(Clone, Debug, Serialize)]
pub struct RealtimeFigures {
    /// Transport.
    pub transport: String,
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

/// The `sbw bench loop --json` object.
#[derive(Clone, Debug, Serialize)]
pub struct LoopReport {
    /// Per transport.
    pub lockstep: Vec<LockstepFigures>,
    /// Per transport and rate.
    pub realtime: Vec<RealtimeFigures>,
}

/// `sbw bench bus --json`: per transport.
#[derive(Clone, Debug, Serialize)]
pub struct BusFigures {
    /// Transport.
    pub transport: String,
    /// Round trips.
    pub samples: u64,
    /// Percentiles.
    pub p50_us: f64,
    /// p90.
    pub p90_us: f64,
    /// p99.
    pub p99_us: f64,
    /// Max.
    pub max_us: f64,
}

/// Dispatches `sbw bench`.
pub fn cli(c: BenchCommand) -> Result<ExitCode> {
    match c {
        BenchCommand::Loop(a) => bench_loop(&a),
        BenchCommand::Bus(a) => bench_bus(&a),
    }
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
        .map_err(|e| anyhow::anyhow!("bench scenario: field `{}`: {}", e.field, e.message))?;
    let path = dir.join(format!("bench-{}-{steps}.toml", (1.0 / ts).round()));
    std::fs::write(&path, toml::to_string(&s)?)?;
    Ok(path)
}

fn bench_loop(a: &LoopArgs) -> Result<ExitCode> {
    let stop = StopFlag::install()?;
    let dir = tempdir()?;
    let manifest = Manifest::load(&repo_file(crate::launch::DEFAULT_MANIFEST))?;
    let mut report = LoopReport {
        lockstep: Vec::new(),
        realtime: Vec::new(),
    };
    let lock_scn = short_scenario(&dir, 1e-4, a.steps)?;
    for (i, t) in transports(a.transport).into_iter().enumerate() {
        let port = a.zenoh_port + 20 * i as u16;
        eprintln!("bench loop: {t}: raw round trip ({} samples)", a.samples);
        let raw = raw_rtt(t, a.samples, port, &dir, &stop)?;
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
        let out = crate::launch::run_graph(&manifest, &o, &stop)?;
        let _ = std::fs::remove_dir_all(&out.run_dir);
        let p = &out.plant;
        let target = if raw.p50_us > 0.0 {
            0.8e6 / raw.p50_us
        } else {
            0.0
        };
        report.lockstep.push(LockstepFigures {
            transport: t.to_string(),
            steps_per_s: p.steps_per_s(),
            rtt_p50_us: p.rtt.p50_us,
            rtt_p99_us: p.rtt.p99_us,
            raw_rtt_p50_us: raw.p50_us,
            raw_rtt_p99_us: raw.p99_us,
            target_steps_per_s: target,
            meets_target: p.steps_per_s() >= target,
            steps: p.steps,
        });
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
                let out = crate::launch::run_graph(&manifest, &o, &stop)?;
                let _ = std::fs::remove_dir_all(&out.run_dir);
                let p = &out.plant;
                let rt = p.realtime.unwrap_or_default();
                report.realtime.push(RealtimeFigures {
                    transport: t.to_string(),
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
    }
    let _ = std::fs::remove_dir_all(&dir);
    let mut stdout = std::io::stdout().lock();
    if a.json {
        serde_json::to_writer(&mut stdout, &report)?;
        writeln!(stdout)?;
    } else {
        writeln!(
            stdout,
            "{:>9}  {:>11}  {:>10}  {:>10}  {:>12}  {:>12}  {:>6}",
            "transport", "steps/s", "rtt p50 µs", "rtt p99 µs", "raw p50 µs", "target/s", "meets"
        )?;
        for l in &report.lockstep {
            writeln!(
                stdout,
                "{:>9}  {:>11.0}  {:>10.1}  {:>10.1}  {:>12.1}  {:>12.0}  {:>6}",
                l.transport,
                l.steps_per_s,
                l.rtt_p50_us,
                l.rtt_p99_us,
                l.raw_rtt_p50_us,
                l.target_steps_per_s,
                l.meets_target
            )?;
        }
        if !report.realtime.is_empty() {
            writeln!(
                stdout,
                "\n{:>9}  {:>8}  {:>7}  {:>15}  {:>8}  {:>14}  {:>14}",
                "transport",
                "rate Hz",
                "steps",
                "deadline misses",
                "overruns",
                "jitter p99 µs",
                "jitter max µs"
            )?;
            for r in &report.realtime {
                writeln!(
                    stdout,
                    "{:>9}  {:>8.0}  {:>7}  {:>15}  {:>8}  {:>14.1}  {:>14.1}",
                    r.transport,
                    r.rate_hz,
                    r.steps,
                    r.deadline_misses,
                    r.overruns,
                    r.jitter_p99_us,
                    r.jitter_max_us
                )?;
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn bench_bus(a: &BusArgs) -> Result<ExitCode> {
    let stop = StopFlag::install()?;
    let dir = tempdir()?;
    let mut all = Vec::new();
    for (i, t) in transports(a.transport).into_iter().enumerate() {
        if t == TransportKind::Inproc {
            bail!("sbw bench bus measures between two processes: use iceoryx2 or zenoh");
        }
        let r = raw_rtt(t, a.samples, a.zenoh_port + 10 * i as u16, &dir, &stop)?;
        all.push(BusFigures {
            transport: t.to_string(),
            samples: r.count,
            p50_us: r.p50_us,
            p90_us: r.p90_us,
            p99_us: r.p99_us,
            max_us: r.max_us,
        });
    }
    let _ = std::fs::remove_dir_all(&dir);
    let mut stdout = std::io::stdout().lock();
    if a.json {
        serde_json::to_writer(&mut stdout, &serde_json::json!({ "transports": all }))?;
        writeln!(stdout)?;
    } else {
        writeln!(
            stdout,
            "{:>9}  {:>8}  {:>9}  {:>9}  {:>9}  {:>9}",
            "transport", "samples", "p50 µs", "p90 µs", "p99 µs", "max µs"
        )?;
        for f in &all {
            writeln!(
                stdout,
                "{:>9}  {:>8}  {:>9.1}  {:>9.1}  {:>9.1}  {:>9.1}",
                f.transport, f.samples, f.p50_us, f.p90_us, f.p99_us, f.max_us
            )?;
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn tempdir() -> Result<PathBuf> {
    let d = std::env::temp_dir().join(unique("sbw-bench-"));
    std::fs::create_dir_all(&d)?;
    Ok(d)
}

/// Raw ping-pong against an echo node in another process.
pub fn raw_rtt(
    t: TransportKind,
    samples: u64,
    port: u16,
    dir: &Path,
    stop: &StopFlag,
) -> Result<Timing> {
    let rig = unique("bb");
    let ep = format!("tcp/127.0.0.1:{port}");
    let mut echo_bus = BusConfig {
        transport: t,
        ..BusConfig::default()
    };
    echo_bus.zenoh.listen = vec![ep.clone()];
    let mut echo_cfg: NodeConfig = toml::from_str(&format!(
        "name = \"echo\"\nrig = \"{rig}\"\nnode_id = 7\nscenario = \"{}\"\n",
        repo_file("deploy/scenarios/paper-env1.toml").display()
    ))?;
    echo_cfg.bus = echo_bus;
    let cfg_path = dir.join(format!("{rig}-echo.toml"));
    std::fs::write(&cfg_path, toml::to_string(&echo_cfg)?)?;
    let mut ping_bus = BusConfig {
        transport: t,
        ..BusConfig::default()
    };
    ping_bus.zenoh.connect = vec![ep];
    let bus = Bus::new(&ping_bus, 8)?;
    let mut status = bus.subscriber::<NodeStatus>(&Topic::status(&rig, "echo")?)?;
    let mut back = bus.raw_subscriber(&Topic::new(&rig, Signal::Command)?)?;
    let mut out = bus.raw_publisher(&Topic::new(&rig, Signal::Sensor)?)?;
    let mut control = bus.publisher::<sbw_schemas::Control>(&Topic::new(&rig, Signal::Control)?)?;
    let exe = std::env::current_exe()?;
    let mut children = crate::launch::supervisor::Children::default();
    children.start(&exe, "echo", Role::Echo, &cfg_path)?;
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        if let Some(s) = status.try_recv()? {
            if s.message.state == NodeState::Ready {
                break;
            }
        }
        if !children.poll().is_empty() {
            bail!("the echo node exited before it was ready");
        }
        if Instant::now() >= deadline || stop.is_set() {
            bail!("the echo node was not ready within 30 s");
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    while !out.has_subscribers()? {
        if Instant::now() >= deadline {
            bail!("the echo node did not subscribe within 30 s");
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    std::thread::sleep(Duration::from_millis(100));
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
    let wait = bus.config().wait;
    for i in 0..warmup + samples {
        if stop.is_set() {
            break;
        }
        let t0 = Instant::now();
        out.publish(&frame[..n])?;
        match recv_with(back.as_mut(), &mut buf, wait, t0 + Duration::from_secs(2))? {
            Some(_) => {
                if i >= warmup {
                    rtt.push(t0.elapsed().as_nanos().min(u128::from(u32::MAX)) as u32);
                }
            }
            None => bail!("{t}: no echo within 2 s (round trip {i})"),
        }
    }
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

/// The echo node: every frame of `sbw/<rig>/sensor` republished unchanged on
/// `sbw/<rig>/command` (raw bytes, no decoding), until Control::Stop.
pub fn echo(cfg: &NodeConfig, stop: &StopFlag) -> Result<ExitCode> {
    let bus = Bus::new(&cfg.bus, cfg.node_id).context("opening the bus")?;
    let mut input = bus.raw_subscriber(&Topic::new(&cfg.rig, Signal::Sensor)?)?;
    let mut output = bus.raw_publisher(&Topic::new(&cfg.rig, Signal::Command)?)?;
    let mut control =
        bus.subscriber::<sbw_schemas::Control>(&Topic::new(&cfg.rig, Signal::Control)?)?;
    let mut status = crate::node::StatusReporter::new(
        &bus,
        &cfg.rig,
        &cfg.name,
        sbw_schemas::NodeRole::Other,
        cfg.heartbeat_ms,
    )?;
    status.set_state(NodeState::Ready, 0)?;
    let mut buf = vec![0u8; cfg.bus.max_message_len];
    let wait = cfg.bus.wait;
    loop {
        match recv_with(
            input.as_mut(),
            &mut buf,
            wait,
            Instant::now() + Duration::from_millis(20),
        )? {
            Some(n) => output.publish(&buf[..n.min(buf.len())])?,
            None => {
                if stop.is_set() {
                    break;
                }
                if control
                    .try_recv()?
                    .is_some_and(|c| c.message.command == sbw_schemas::ControlCommand::Stop)
                {
                    break;
                }
                status.tick(Instant::now(), 0)?;
            }
        }
    }
    status.set_state(NodeState::Stopped, 0)?;
    Ok(ExitCode::SUCCESS)
}
