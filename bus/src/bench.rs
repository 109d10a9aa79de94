//! Ping-pong round trips over our layer and over the raw transports, in one run.
//!
//! For each transport and wait strategy a *ping* (the calling thread) publishes a
//! [`SensorSample`] and waits for the echo of a *pong* thread; the round trip is timed with
//! `Instant`. The same exchange is then done with the raw backend, without our layer (no frame,
//! no CRC, no checks, no trait objects; iceoryx2 with its default single-threaded `ipc`
//! service, Zenoh with plain `put` and a ring-channel subscriber), with payloads of the same
//! length and the same wait strategy. Raw and ours alternate in `rounds` phases so that load
//! drift hits both alike; only their ratio is meaningful (absolute figures move 2× with load).
//!
//! `sbw bench bus` calls [`run`] and prints [`BenchReport`] as JSON or [`BenchReport::table`].

use std::net::TcpListener;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, mpsc};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use sbw_schemas::{SensorSample, SensorStatus, Signal, Topic};
use serde::Serialize;
use zenoh::Wait;

use crate::{Bus, BusConfig, BusError, TransportKind, WaitStrategy, ZenohConfig};

/// What to measure.
#[derive(Debug, Clone, PartialEq)]
pub struct BenchOptions {
    /// Transports to measure (default: all three).
    pub transports: Vec<TransportKind>,
    /// Wait strategies (default: spin and block).
    pub waits: Vec<WaitStrategy>,
    /// Measured round trips per transport and wait strategy, for ours and for raw each.
    pub samples: usize,
    /// Unmeasured round trips at the start of every phase.
    pub warmup: usize,
    /// Alternating raw/ours phases the samples are split into.
    pub rounds: usize,
    /// A round trip that takes longer than this aborts the run.
    pub timeout: Duration,
}

impl Default for BenchOptions {
    fn default() -> Self {
        BenchOptions {
            transports: TransportKind::ALL.to_vec(),
            waits: vec![WaitStrategy::Spin, WaitStrategy::Block],
            samples: 10_000,
            warmup: 500,
            rounds: 4,
            timeout: Duration::from_secs(5),
        }
    }
}

/// One line of the report: round-trip percentiles in µs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TransportResult {
    /// `inproc`, `iceoryx2` or `zenoh`.
    pub name: String,
    /// Wait strategy label (`spin`, `block`, `spin_then_block(N)`).
    pub wait: String,
    /// Measured round trips (each of ours and raw).
    pub samples: usize,
    /// Our layer: median round trip [µs].
    pub p50_us: f64,
    /// Our layer: 90th percentile [µs].
    pub p90_us: f64,
    /// Our layer: 99th percentile [µs].
    pub p99_us: f64,
    /// Our layer: maximum [µs].
    pub max_us: f64,
    /// Raw transport: median [µs]; `null` for inproc (nothing underneath).
    pub raw_p50_us: Option<f64>,
    /// Raw transport: 99th percentile [µs]; `null` for inproc.
    pub raw_p99_us: Option<f64>,
}

impl TransportResult {
    /// p50 of ours over p50 of raw (target ≤ 1.2).
    pub fn ratio_p50(&self) -> Option<f64> {
        self.raw_p50_us.map(|r| self.p50_us / r)
    }
}

/// The report: `{"transports": [...]}`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BenchReport {
    /// One entry per transport and wait strategy.
    pub transports: Vec<TransportResult>,
}

impl BenchReport {
    /// A human-readable table with the p50 ratio.
    pub fn table(&self) -> String {
        let mut s = format!(
            "{:<9} {:<20} {:>8} {:>9} {:>9} {:>9} {:>10} {:>10} {:>10} {:>7}\n",
            "transport",
            "wait",
            "samples",
            "p50 µs",
            "p90 µs",
            "p99 µs",
            "max µs",
            "raw p50",
            "raw p99",
            "ratio"
        );
        let opt = |v: Option<f64>| v.map_or("-".to_owned(), |v| format!("{v:.2}"));
        for t in &self.transports {
            s += &format!(
                "{:<9} {:<20} {:>8} {:>9.2} {:>9.2} {:>9.2} {:>10.2} {:>10} {:>10} {:>7}\n",
                t.name,
                t.wait,
                t.samples,
                t.p50_us,
                t.p90_us,
                t.p99_us,
                t.max_us,
                opt(t.raw_p50_us),
                opt(t.raw_p99_us),
                opt(t.ratio_p50())
            );
        }
        s
    }
}

/// Runs the benchmark.
pub fn run(opts: &BenchOptions) -> Result<BenchReport, BusError> {
    if opts.samples == 0 || opts.rounds == 0 {
        return Err(BusError::config(
            "bench.samples",
            opts.samples,
            "samples and rounds must be positive",
        ));
    }
    let mut out = Vec::new();
    for &kind in &opts.transports {
        for &wait in &opts.waits {
            let mut ours = Vec::with_capacity(opts.samples);
            let mut raw = Vec::with_capacity(opts.samples);
            for round in 0..opts.rounds {
                let n = phase_len(opts.samples, opts.rounds, round);
                if kind != TransportKind::Inproc {
                    raw.extend(match kind {
                        TransportKind::Iceoryx2 => raw_iceoryx2(wait, n, opts)?,
                        _ => raw_zenoh(wait, n, opts)?,
                    });
                }
                ours.extend(measure_ours(kind, wait, n, opts)?);
            }
            let q = Quantiles::of(&mut ours);
            let rq = (!raw.is_empty()).then(|| Quantiles::of(&mut raw));
            out.push(TransportResult {
                name: kind.as_str().to_owned(),
                wait: wait.label(),
                samples: ours.len(),
                p50_us: q.p50,
                p90_us: q.p90,
                p99_us: q.p99,
                max_us: q.max,
                raw_p50_us: rq.as_ref().map(|r| r.p50),
                raw_p99_us: rq.as_ref().map(|r| r.p99),
            });
        }
    }
    Ok(BenchReport { transports: out })
}

fn phase_len(samples: usize, rounds: usize, round: usize) -> usize {
    samples / rounds + usize::from(round < samples % rounds)
}

struct Quantiles {
    p50: f64,
    p90: f64,
    p99: f64,
    max: f64,
}

impl Quantiles {
    /// Nearest-rank percentiles of round trips in ns, returned in µs.
    fn of(ns: &mut [u64]) -> Quantiles {
        ns.sort_unstable();
        let at = |q: f64| {
            let rank = ((q * ns.len() as f64).ceil() as usize).clamp(1, ns.len());
            ns[rank - 1] as f64 / 1000.0
        };
        Quantiles {
            p50: at(0.50),
            p90: at(0.90),
            p99: at(0.99),
            max: at(1.0),
        }
    }
}

fn unique() -> String {
    static N: AtomicU64 = AtomicU64::new(0);
    let nanos = crate::monotonic_ns();
    format!(
        "b{}x{}x{:x}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed),
        nanos & 0xffff_ffff
    )
}

/// A loopback TCP port that was free a moment ago.
pub fn free_port() -> Result<u16, BusError> {
    let l = TcpListener::bind("127.0.0.1:0")
        .map_err(|e| BusError::backend("zenoh", "-", "find a free port", e))?;
    l.local_addr()
        .map(|a| a.port())
        .map_err(|e| BusError::backend("zenoh", "-", "find a free port", e))
}

fn zenoh_pair() -> Result<(ZenohConfig, ZenohConfig), BusError> {
    let ep = format!("tcp/127.0.0.1:{}", free_port()?);
    let a = ZenohConfig {
        listen: vec![ep.clone()],
        ..ZenohConfig::default()
    };
    let b = ZenohConfig {
        connect: vec![ep],
        ..ZenohConfig::default()
    };
    Ok((a, b))
}

fn payload() -> SensorSample {
    SensorSample {
        steering_angle: 0.1,
        motor_angle: Some(1.0),
        motor_velocity: Some(2.0),
        status: SensorStatus::Ok,
        friction_torque: None,
    }
}

/// Frame length of [`payload`]: raw runs send this many bytes.
fn frame_len() -> usize {
    let mut buf = [0u8; sbw_schemas::MAX_FRAME_LEN];
    sbw_schemas::encode(&payload(), &Default::default(), &mut buf).unwrap_or(59)
}

fn timeout_err(what: &'static str) -> BusError {
    BusError::backend("bench", "-", what, "round trip timed out")
}

/// A running pong thread and its stop flag.
type Pong = (JoinHandle<Result<(), BusError>>, Arc<AtomicBool>);

/// Runs a pong on a thread; it signals readiness (or its setup error) through the channel.
fn spawn_pong<F>(f: F) -> Result<Pong, BusError>
where
    F: FnOnce(Arc<AtomicBool>, mpsc::Sender<Result<(), BusError>>) -> Result<(), BusError>
        + Send
        + 'static,
{
    let stop = Arc::new(AtomicBool::new(false));
    let (tx, rx) = mpsc::channel();
    let s = stop.clone();
    let h = std::thread::spawn(move || {
        let tx2 = tx.clone();
        let r = f(s, tx);
        if let Err(e) = &r {
            let _ = tx2.send(Err(BusError::backend("bench", "-", "pong", e)));
        }
        r
    });
    match rx.recv_timeout(Duration::from_secs(20)) {
        Ok(Ok(())) => Ok((h, stop)),
        Ok(Err(e)) => Err(e),
        Err(_) => {
            stop.store(true, Ordering::Relaxed);
            Err(BusError::backend("bench", "-", "pong", "did not get ready"))
        }
    }
}

fn finish(h: JoinHandle<Result<(), BusError>>, stop: &AtomicBool) -> Result<(), BusError> {
    stop.store(true, Ordering::Relaxed);
    h.join()
        .map_err(|_| BusError::backend("bench", "-", "pong", "panicked"))?
}

fn measure_ours(
    kind: TransportKind,
    wait: WaitStrategy,
    n: usize,
    opts: &BenchOptions,
) -> Result<Vec<u64>, BusError> {
    let id = unique();
    let ping = Topic::new(&format!("{id}a"), Signal::Sensor)?;
    let pong = Topic::new(&format!("{id}b"), Signal::Sensor)?;
    let mut a = BusConfig {
        transport: kind,
        wait,
        ..BusConfig::default()
    };
    a.inproc.domain = id.clone();
    let mut b = a.clone();
    if kind == TransportKind::Zenoh {
        (a.zenoh, b.zenoh) = zenoh_pair()?;
    }
    // The listening side first, so that the connecting side finds it at once.
    let bus = Bus::new(&a, 1)?;
    let mut publ = bus.publisher::<SensorSample>(&ping)?;
    let mut sub = bus.subscriber::<SensorSample>(&pong)?;
    let (ping_t, pong_t) = (ping.clone(), pong.clone());
    let (h, stop) = spawn_pong(move |stop, ready| {
        let bus = Bus::new(&b, 2)?;
        let mut sub = bus.subscriber::<SensorSample>(&ping_t)?;
        let mut publ = bus.publisher::<SensorSample>(&pong_t)?;
        if !publ.wait_for_subscribers(Instant::now() + Duration::from_secs(10))? {
            return Err(BusError::backend(
                "bench",
                pong_t.as_str(),
                "connect",
                "no subscriber",
            ));
        }
        let _ = ready.send(Ok(()));
        while !stop.load(Ordering::Relaxed) {
            if let Some(r) = sub.recv_deadline(Instant::now() + Duration::from_millis(20))? {
                publ.publish(&r.message, r.header.sim_time_ns)?;
            }
        }
        Ok(())
    })?;
    let result = (|| {
        if !publ.wait_for_subscribers(Instant::now() + Duration::from_secs(10))? {
            return Err(BusError::backend(
                "bench",
                ping.as_str(),
                "connect",
                "no subscriber",
            ));
        }
        let msg = payload();
        let mut rtts = Vec::with_capacity(n);
        for i in 0..opts.warmup + n {
            let t0 = Instant::now();
            publ.publish(&msg, i as u64)?;
            sub.recv_deadline(t0 + opts.timeout)?
                .ok_or_else(|| timeout_err("ours"))?;
            let dt = t0.elapsed().as_nanos() as u64;
            if i >= opts.warmup {
                rtts.push(dt);
            }
        }
        Ok(rtts)
    })();
    let joined = finish(h, &stop);
    let rtts = result?;
    joined?;
    Ok(rtts)
}

fn iox_node() -> Result<Node<ipc::Service>, BusError> {
    crate::iox2::init_logging();
    NodeBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|e| BusError::backend("iceoryx2", "-", "raw node", format!("{e:?}")))
}

/// Raw iceoryx2 ports of one side: publisher + notifier on `out`, subscriber (+ listener) on `inp`.
struct RawIox {
    publisher: iceoryx2::port::publisher::Publisher<ipc::Service, [u8], ()>,
    notifier: Option<iceoryx2::port::notifier::Notifier<ipc::Service>>,
    subscriber: iceoryx2::port::subscriber::Subscriber<ipc::Service, [u8], ()>,
    listener: Option<iceoryx2::port::listener::Listener<ipc::Service>>,
    out_service:
        iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, [u8], ()>,
    _keep: Vec<iceoryx2::service::port_factory::event::PortFactory<ipc::Service>>,
    _in_service:
        iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, [u8], ()>,
    _node: Node<ipc::Service>,
}

fn e<T: std::fmt::Debug>(what: &'static str) -> impl FnOnce(T) -> BusError {
    move |err| BusError::backend("iceoryx2", "-", what, format!("{err:?}"))
}

impl RawIox {
    fn new(out: &str, inp: &str, len: usize, wait: WaitStrategy) -> Result<RawIox, BusError> {
        let node = iox_node()?;
        let svc = |name: &str| -> Result<_, BusError> {
            let name = ServiceName::new(name).map_err(e("name"))?;
            node.service_builder(&name)
                .publish_subscribe::<[u8]>()
                .subscriber_max_buffer_size(64)
                .history_size(0)
                .enable_safe_overflow(true)
                .open_or_create()
                .map_err(e("service"))
        };
        let evt = |name: &str| -> Result<_, BusError> {
            let name = ServiceName::new(name).map_err(e("name"))?;
            node.service_builder(&name)
                .event()
                .open_or_create()
                .map_err(e("event service"))
        };
        let out_service = svc(out)?;
        let in_service = svc(inp)?;
        let publisher = out_service
            .publisher_builder()
            .initial_max_slice_len(len)
            .allocation_strategy(AllocationStrategy::Static)
            .create()
            .map_err(e("publisher"))?;
        let subscriber = in_service
            .subscriber_builder()
            .buffer_size(64)
            .create()
            .map_err(e("subscriber"))?;
        let mut keep = Vec::new();
        let (notifier, listener) = if wait.may_block() {
            let out_evt = evt(out)?;
            let in_evt = evt(inp)?;
            let n = out_evt.notifier_builder().create().map_err(e("notifier"))?;
            let l = in_evt.listener_builder().create().map_err(e("listener"))?;
            keep.push(out_evt);
            keep.push(in_evt);
            (Some(n), Some(l))
        } else {
            (None, None)
        };
        Ok(RawIox {
            publisher,
            notifier,
            subscriber,
            listener,
            out_service,
            _keep: keep,
            _in_service: in_service,
            _node: node,
        })
    }

    fn send(&self, data: &[u8]) -> Result<(), BusError> {
        let s = self
            .publisher
            .loan_slice_uninit(data.len())
            .map_err(e("loan"))?;
        s.write_from_slice(data).send().map_err(e("send"))?;
        if let Some(n) = &self.notifier {
            n.notify().map_err(e("notify"))?;
        }
        Ok(())
    }

    /// Waits for one sample with `wait`; copies it into `buf`.
    fn recv(
        &self,
        buf: &mut [u8],
        wait: WaitStrategy,
        deadline: Instant,
    ) -> Result<bool, BusError> {
        let mut spins = match wait {
            WaitStrategy::SpinThenBlock { spins } => spins,
            _ => 0,
        };
        loop {
            if let Some(s) = self.subscriber.receive().map_err(e("receive"))? {
                let p = s.payload();
                let k = p.len().min(buf.len());
                buf[..k].copy_from_slice(&p[..k]);
                return Ok(true);
            }
            let now = Instant::now();
            if now >= deadline {
                return Ok(false);
            }
            match (&self.listener, wait) {
                (_, WaitStrategy::Spin) => std::hint::spin_loop(),
                (Some(_), WaitStrategy::SpinThenBlock { .. }) if spins > 0 => {
                    spins -= 1;
                    std::hint::spin_loop();
                }
                (Some(l), _) => {
                    l.timed_wait(|_| {}, deadline - now).map_err(e("wait"))?;
                }
                (None, _) => std::hint::spin_loop(),
            }
        }
    }

    fn connected(&self) -> bool {
        self.out_service.dynamic_config().number_of_subscribers() > 0
    }
}

fn raw_iceoryx2(wait: WaitStrategy, n: usize, opts: &BenchOptions) -> Result<Vec<u64>, BusError> {
    let id = unique();
    let (ping, pong) = (format!("sbwbench/{id}/ping"), format!("sbwbench/{id}/pong"));
    let len = frame_len();
    let me = RawIox::new(&ping, &pong, len, wait)?;
    let (p2, q2) = (ping.clone(), pong.clone());
    let (h, stop) = spawn_pong(move |stop, ready| {
        let side = RawIox::new(&q2, &p2, len, wait)?;
        let deadline = Instant::now() + Duration::from_secs(10);
        while !side.connected() && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(1));
        }
        let _ = ready.send(Ok(()));
        let mut buf = vec![0u8; len];
        while !stop.load(Ordering::Relaxed) {
            if side.recv(&mut buf, wait, Instant::now() + Duration::from_millis(20))? {
                side.send(&buf)?;
            }
        }
        Ok(())
    })?;
    let result = (|| {
        let deadline = Instant::now() + Duration::from_secs(10);
        while !me.connected() && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(1));
        }
        let data = vec![0x5au8; len];
        let mut buf = vec![0u8; len];
        let mut rtts = Vec::with_capacity(n);
        for i in 0..opts.warmup + n {
            let t0 = Instant::now();
            me.send(&data)?;
            if !me.recv(&mut buf, wait, t0 + opts.timeout)? {
                return Err(timeout_err("raw iceoryx2"));
            }
            if i >= opts.warmup {
                rtts.push(t0.elapsed().as_nanos() as u64);
            }
        }
        Ok(rtts)
    })();
    let joined = finish(h, &stop);
    let rtts = result?;
    joined?;
    Ok(rtts)
}

fn zerr<T: std::fmt::Display>(what: &'static str) -> impl FnOnce(T) -> BusError {
    move |err| BusError::backend("zenoh", "-", what, err)
}

type ZSub = zenoh::pubsub::Subscriber<zenoh::handlers::RingChannelHandler<zenoh::sample::Sample>>;

fn zenoh_side(
    cfg: &ZenohConfig,
    out: &str,
    inp: &str,
) -> Result<(zenoh::Session, zenoh::pubsub::Publisher<'static>, ZSub), BusError> {
    let s = zenoh::open(crate::zenoh_config(cfg)?)
        .wait()
        .map_err(zerr("open"))?;
    let p = s
        .declare_publisher(out.to_owned())
        .congestion_control(zenoh::qos::CongestionControl::Block)
        .priority(zenoh::qos::Priority::RealTime)
        .express(true)
        .wait()
        .map_err(zerr("publisher"))?;
    let sub = s
        .declare_subscriber(inp.to_owned())
        .with(zenoh::handlers::RingChannel::new(64))
        .wait()
        .map_err(zerr("subscriber"))?;
    Ok((s, p, sub))
}

fn zrecv(sub: &ZSub, wait: WaitStrategy, deadline: Instant) -> Result<bool, BusError> {
    let spins = match wait {
        WaitStrategy::Spin => u32::MAX,
        WaitStrategy::SpinThenBlock { spins } => spins,
        WaitStrategy::Block => 0,
    };
    let mut i = 0u32;
    while i < spins {
        if sub.try_recv().map_err(zerr("receive"))?.is_some() {
            return Ok(true);
        }
        if wait == WaitStrategy::Spin && Instant::now() >= deadline {
            return Ok(false);
        }
        std::hint::spin_loop();
        i = i.saturating_add(1);
    }
    Ok(sub
        .recv_deadline(deadline)
        .map_err(zerr("receive"))?
        .is_some())
}

fn zmatched(p: &zenoh::pubsub::Publisher<'static>) -> bool {
    p.matching_status()
        .wait()
        .map(|m| m.matching())
        .unwrap_or(false)
}

fn raw_zenoh(wait: WaitStrategy, n: usize, opts: &BenchOptions) -> Result<Vec<u64>, BusError> {
    let id = unique();
    let (ping, pong) = (format!("sbwbench/{id}/ping"), format!("sbwbench/{id}/pong"));
    let (ca, cb) = zenoh_pair()?;
    let (_s, publ, sub) = zenoh_side(&ca, &ping, &pong)?;
    let (p2, q2) = (ping.clone(), pong.clone());
    let (h, stop) = spawn_pong(move |stop, ready| {
        let (_s, publ, sub) = zenoh_side(&cb, &q2, &p2)?;
        let deadline = Instant::now() + Duration::from_secs(10);
        while !zmatched(&publ) && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(1));
        }
        let _ = ready.send(Ok(()));
        while !stop.load(Ordering::Relaxed) {
            let deadline = Instant::now() + Duration::from_millis(20);
            let spins = match wait {
                WaitStrategy::Spin => u32::MAX,
                WaitStrategy::SpinThenBlock { spins } => spins,
                WaitStrategy::Block => 0,
            };
            let mut got = None;
            let mut i = 0;
            while i < spins && got.is_none() {
                got = sub.try_recv().map_err(zerr("receive"))?;
                if got.is_none() && Instant::now() >= deadline {
                    break;
                }
                i += 1;
            }
            if got.is_none() && wait != WaitStrategy::Spin {
                got = sub.recv_deadline(deadline).map_err(zerr("receive"))?;
            }
            if let Some(sample) = got {
                publ.put(sample.payload().clone())
                    .wait()
                    .map_err(zerr("put"))?;
            }
        }
        Ok(())
    })?;
    let result = (|| {
        let deadline = Instant::now() + Duration::from_secs(10);
        while !zmatched(&publ) && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(1));
        }
        let data = vec![0x5au8; frame_len()];
        let mut rtts = Vec::with_capacity(n);
        for i in 0..opts.warmup + n {
            let t0 = Instant::now();
            publ.put(data.as_slice()).wait().map_err(zerr("put"))?;
            if !zrecv(&sub, wait, t0 + opts.timeout)? {
                return Err(timeout_err("raw zenoh"));
            }
            if i >= opts.warmup {
                rtts.push(t0.elapsed().as_nanos() as u64);
            }
        }
        Ok(rtts)
    })();
    let joined = finish(h, &stop);
    let rtts = result?;
    joined?;
    Ok(rtts)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_nearest_rank() {
        let mut v: Vec<u64> = (1..=100).map(|i| i * 1000).collect();
        v.reverse();
        let q = Quantiles::of(&mut v);
        assert_eq!((q.p50, q.p90, q.p99, q.max), (50.0, 90.0, 99.0, 100.0));
        let mut one = vec![7000];
        let q = Quantiles::of(&mut one);
        assert_eq!((q.p50, q.max), (7.0, 7.0));
    }

    #[test]
    fn phases_add_up() {
        for (s, r) in [(10, 4), (3, 4), (10_000, 3)] {
            assert_eq!((0..r).map(|i| phase_len(s, r, i)).sum::<usize>(), s);
        }
    }

    #[test]
    fn inproc_report_has_the_json_shape() {
        let opts = BenchOptions {
            transports: vec![TransportKind::Inproc],
            waits: vec![WaitStrategy::Block],
            samples: 200,
            warmup: 10,
            rounds: 2,
            ..BenchOptions::default()
        };
        let r = run(&opts).unwrap();
        let v = serde_json::to_value(&r).unwrap();
        let t = &v["transports"][0];
        let mut keys: Vec<_> = t.as_object().unwrap().keys().cloned().collect();
        keys.sort();
        assert_eq!(
            keys,
            [
                "max_us",
                "name",
                "p50_us",
                "p90_us",
                "p99_us",
                "raw_p50_us",
                "raw_p99_us",
                "samples",
                "wait"
            ]
        );
        assert_eq!(t["name"], "inproc");
        assert_eq!(t["samples"], 200);
        assert!(t["raw_p50_us"].is_null());
        let (p50, p90, p99, max) = (
            r.transports[0].p50_us,
            r.transports[0].p90_us,
            r.transports[0].p99_us,
            r.transports[0].max_us,
        );
        assert!(p50 > 0.0 && p50 <= p90 && p90 <= p99 && p99 <= max);
        assert!(r.table().contains("inproc"));
    }
}
