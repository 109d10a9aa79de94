//! What every ping-pong shares: the payload, the pong thread, the timed loop, and names and
//! ports no other run uses.

use std::net::TcpListener;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, mpsc};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use sbw_schemas::{SensorSample, SensorStatus};

use super::report::BenchOptions;
use crate::config::ZenohConfig;
use crate::error::BusError;

/// A name no other exchange of this process (or of another) uses.
pub(super) fn unique() -> String {
    static N: AtomicU64 = AtomicU64::new(0);
    let nanos = crate::transport::monotonic_ns();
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

/// Zenoh configs of two peers on a fresh loopback port: the first listens, the second dials.
pub(super) fn zenoh_pair() -> Result<(ZenohConfig, ZenohConfig), BusError> {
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

/// The sample every exchange sends.
pub(super) fn payload() -> SensorSample {
    SensorSample {
        steering_angle: 0.1,
        motor_angle: Some(1.0),
        motor_velocity: Some(2.0),
        status: SensorStatus::Ok,
        friction_torque: None,
    }
}

/// Frame length of [`payload`]: raw runs send this many bytes.
pub(super) fn frame_len() -> usize {
    let mut buf = [0u8; sbw_schemas::MAX_FRAME_LEN];
    sbw_schemas::encode(&payload(), &Default::default(), &mut buf).unwrap_or(59)
}

pub(super) fn timeout_err(what: &'static str) -> BusError {
    BusError::backend("bench", "-", what, "round trip timed out")
}

/// A running pong thread and its stop flag.
pub(super) type Pong = (JoinHandle<Result<(), BusError>>, Arc<AtomicBool>);

/// Runs a pong on a thread; it signals readiness (or its setup error) through the channel.
pub(super) fn spawn_pong<F>(f: F) -> Result<Pong, BusError>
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

/// Runs the ping side, then stops the pong and joins it; the ping's error comes first.
pub(super) fn with_pong<T>(
    (h, stop): Pong,
    ping: impl FnOnce() -> Result<T, BusError>,
) -> Result<T, BusError> {
    let result = ping();
    stop.store(true, Ordering::Relaxed);
    let joined = h
        .join()
        .map_err(|_| BusError::backend("bench", "-", "pong", "panicked"))
        .and_then(|r| r);
    let value = result?;
    joined?;
    Ok(value)
}

/// Times `warmup + n` round trips of `exchange` (given the index of the round trip and its
/// start) and keeps the last `n`, in ns.
pub(super) fn round_trips(
    n: usize,
    opts: &BenchOptions,
    mut exchange: impl FnMut(usize, Instant) -> Result<(), BusError>,
) -> Result<Vec<u64>, BusError> {
    let mut rtts = Vec::with_capacity(n);
    for i in 0..opts.warmup + n {
        let t0 = Instant::now();
        exchange(i, t0)?;
        let dt = t0.elapsed().as_nanos() as u64;
        if i >= opts.warmup {
            rtts.push(dt);
        }
    }
    Ok(rtts)
}
