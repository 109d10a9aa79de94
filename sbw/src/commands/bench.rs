//! `sbw bench loop` and `sbw bench bus`.

use std::io::Write as _;
use std::process::ExitCode;

use anyhow::{Context, Result};
use sbw_bench::{LoopOptions, LoopReport};
use sbw_bus::{TransportKind, WaitStrategy};
use sbw_runtime::StopFlag;

/// `sbw bench ...`.
#[derive(Debug, Clone, clap::Subcommand)]
pub enum Command {
    /// Lockstep steps/s and closed-loop round trip per transport, raw transport round trip,
    /// realtime deadline misses and jitter at 1 kHz and 10 kHz.
    #[command(
        after_help = "Examples:\n  sbw bench loop\n  sbw bench loop --transport iceoryx2 --json"
    )]
    Loop(LoopArgs),
    /// Ping-pong round trips (p50, p90, p99, max) of SensorSample frames through our layer,
    /// next to the raw transport's, per transport and wait strategy (sbw_bus::bench).
    #[command(
        after_help = "Examples:\n  sbw bench bus\n  sbw bench bus --transport zenoh --wait block --samples 20000 --json"
    )]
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
    /// Also run the realtime loops with the plant and controller under SCHED_FIFO at this
    /// priority (1-99) with locked memory, next to the normal runs (needs root or
    /// CAP_SYS_NICE and LimitMEMLOCK; without them the nodes warn and run normally)
    #[arg(long, value_parser = clap::value_parser!(u8).range(1..=99))]
    pub rt_priority: Option<u8>,
    /// Wait strategy of every node and of the raw ping-pong (block, spin, spin-then-block[:N]);
    /// default: the default manifest's `[bus] wait`.
    #[arg(long)]
    pub wait: Option<WaitStrategy>,
    /// Also measure the latency cost of TLS against plain TCP: raw Zenoh round trips and the
    /// lockstep loop (--steps) on loopback over tcp and over tls with mutual TLS +
    /// user/password + access control as deployed (certificates made on the fly by
    /// `sbw certs`' library; JSON key "tls").
    #[arg(long)]
    pub tls: bool,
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
    /// Transport (default: inproc, iceoryx2 and zenoh).
    #[arg(long)]
    pub transport: Option<TransportKind>,
    /// Measured round trips per transport and wait strategy (ours and raw each).
    #[arg(long, default_value_t = 10_000)]
    pub samples: usize,
    /// Wait strategy: block, spin, spin-then-block[:N]; repeatable (default: spin and block).
    #[arg(long)]
    pub wait: Vec<WaitStrategy>,
    /// Alternating raw/ours phases the samples are split into (load drift hits both alike).
    #[arg(long, default_value_t = 4)]
    pub rounds: usize,
    /// Print one JSON object: {"transports": [{"name", "wait", "samples", "p50_us", ...}]}.
    #[arg(long)]
    pub json: bool,
}

/// Runs `sbw bench`.
pub fn run(c: Command) -> Result<ExitCode> {
    match c {
        Command::Loop(a) => bench_loop(&a),
        Command::Bus(a) => bench_bus(&a),
    }
}

fn bench_loop(a: &LoopArgs) -> Result<ExitCode> {
    let stop = StopFlag::install()?;
    let options = LoopOptions {
        transport: a.transport,
        steps: a.steps,
        samples: a.samples,
        no_realtime: a.no_realtime,
        rt_priority: a.rt_priority,
        wait: a.wait,
        tls: a.tls,
        zenoh_port: a.zenoh_port,
    };
    let report = sbw_bench::run_loop(&options, &stop)?;
    print_loop(&report, a.json)?;
    Ok(ExitCode::SUCCESS)
}

fn print_loop(report: &LoopReport, json: bool) -> Result<()> {
    let mut stdout = std::io::stdout().lock();
    if json {
        serde_json::to_writer(&mut stdout, &report)?;
        writeln!(stdout)?;
    } else {
        writeln!(
            stdout,
            "{:>9}  {:>11}  {:>10}  {:>10}  {:>12}  {:>12}  {:>6}",
            "transport", "steps/s", "rtt p50 µs", "rtt p99 µs", "raw p50 µs", "target/s", "meets"
        )?;
        for l in &report.transports {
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
        if report.transports.iter().any(|l| !l.waits.is_empty()) {
            writeln!(
                stdout,
                "\n{:>9}  {:<20}  {:>11}  {:>10}  {:>10}  {:>12}",
                "transport", "lockstep wait", "steps/s", "rtt p50 µs", "raw p50 µs", "1/raw p50"
            )?;
            for l in &report.transports {
                for w in &l.waits {
                    writeln!(
                        stdout,
                        "{:>9}  {:<20}  {:>11.0}  {:>10.1}  {:>10.1}  {:>12.0}",
                        l.transport,
                        w.wait,
                        w.steps_per_s,
                        w.rtt_p50_us,
                        w.raw_rtt_p50_us,
                        w.raw_steps_per_s
                    )?;
                }
            }
        }
        if report.transports.iter().any(|l| !l.realtime.is_empty()) {
            writeln!(
                stdout,
                "\n{:>9}  {:>8}  {:>10}  {:>7}  {:>15}  {:>8}  {:>14}  {:>14}",
                "transport",
                "rate Hz",
                "scheduling",
                "steps",
                "deadline misses",
                "overruns",
                "jitter p99 µs",
                "jitter max µs"
            )?;
            for l in &report.transports {
                for r in &l.realtime {
                    writeln!(
                        stdout,
                        "{:>9}  {:>8.0}  {:>10}  {:>7}  {:>15}  {:>8}  {:>14.1}  {:>14.1}",
                        l.transport,
                        r.rate_hz,
                        r.priority.map_or("normal".into(), |p| format!("fifo {p}")),
                        r.steps,
                        r.deadline_misses,
                        r.overruns,
                        r.jitter_p99_us,
                        r.jitter_max_us
                    )?;
                }
            }
        }
        if let Some(t) = &report.tls {
            writeln!(
                stdout,
                "\nzenoh raw round trip on loopback, {} samples each: tcp p50 {:.1} µs p99 {:.1} µs; \
                 tls (mTLS + usrpwd + ACL) p50 {:.1} µs p99 {:.1} µs; TLS costs {:+.1} µs (p50), {:+.1} µs (p99)",
                t.samples,
                t.tcp_rtt_p50_us,
                t.tcp_rtt_p99_us,
                t.tls_rtt_p50_us,
                t.tls_rtt_p99_us,
                t.cost_p50_us,
                t.cost_p99_us
            )?;
            writeln!(
                stdout,
                "zenoh lockstep on loopback, {} steps each: tcp {:.0} steps/s (round trip p50 {:.1} µs p99 {:.1} µs); \
                 tls {:.0} steps/s (round trip p50 {:.1} µs p99 {:.1} µs)",
                t.lockstep_steps,
                t.tcp_steps_per_s,
                t.tcp_loop_rtt_p50_us,
                t.tcp_loop_rtt_p99_us,
                t.tls_steps_per_s,
                t.tls_loop_rtt_p50_us,
                t.tls_loop_rtt_p99_us
            )?;
        }
    }
    Ok(())
}

/// `sbw bench bus`: [`sbw_bus::bench::run`] (the bus benchmark: our layer next to the raw
/// transport, ping and pong on two threads of this process).
fn bench_bus(a: &BusArgs) -> Result<ExitCode> {
    let mut opts = sbw_bus::bench::BenchOptions {
        samples: a.samples,
        rounds: a.rounds,
        ..sbw_bus::bench::BenchOptions::default()
    };
    if let Some(t) = a.transport {
        opts.transports = vec![t];
    }
    if !a.wait.is_empty() {
        opts.waits = a.wait.clone();
    }
    opts.warmup = opts.warmup.min(a.samples.max(1));
    eprintln!(
        "bench bus: {} round trips per transport and wait strategy, ours and raw ...",
        opts.samples
    );
    let report = sbw_bus::bench::run(&opts).context("sbw bench bus")?;
    let mut stdout = std::io::stdout().lock();
    if a.json {
        serde_json::to_writer(&mut stdout, &report)?;
        writeln!(stdout)?;
    } else {
        write!(stdout, "{}", report.table())?;
    }
    Ok(ExitCode::SUCCESS)
}
