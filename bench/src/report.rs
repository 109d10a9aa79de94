//! What `sbw bench loop` is asked to measure and the `--json` object it prints.

use sbw_bus::{TransportKind, WaitStrategy};
use serde::Serialize;

use crate::tls::TlsCost;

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
    /// Also measure the latency cost of TLS against plain TCP ([`TlsCost`]).
    pub tls: bool,
    /// First Zenoh port.
    pub zenoh_port: u16,
    /// Also run the realtime loops with the plant and controller under SCHED_FIFO at this
    /// priority with locked memory (`[realtime]`), next to the normal runs.
    pub rt_priority: Option<u8>,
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
    /// The lockstep loop and the raw round trip under each wait strategy (block, spin,
    /// spin-then-block), every node of the loop with the same one (empty with `--wait`).
    pub waits: Vec<WaitFigures>,
}

/// The lockstep loop of one transport under one wait strategy.
#[derive(Clone, Debug, Serialize)]
pub struct WaitFigures {
    /// `block`, `spin`, `spin_then_block(N)`.
    pub wait: String,
    /// Closed-loop steps per second.
    pub steps_per_s: f64,
    /// Plant-side round trip p50 (µs).
    pub rtt_p50_us: f64,
    /// Raw transport round trip p50 (µs) with the same wait strategy.
    pub raw_rtt_p50_us: f64,
    /// 1 / raw p50: the steps per second of a loop that did nothing but hand over.
    pub raw_steps_per_s: f64,
}

/// Realtime figures of one transport and rate.
#[derive(Clone, Debug, Serialize)]
pub struct RealtimeFigures {
    /// Rate (Hz).
    pub rate_hz: f64,
    /// SCHED_FIFO priority of the plant and controller loops (none: normal scheduling).
    pub priority: Option<u8>,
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
    pub tls: Option<TlsCost>,
}
