//! Round trips over raw Zenoh: one session per side on a loopback port, plain `put` and a
//! ring-channel subscriber; no frame, no checks.

use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use zenoh::Wait;

use super::exchange::{
    frame_len, round_trips, spawn_pong, timeout_err, unique, with_pong, zenoh_pair,
};
use super::report::BenchOptions;
use crate::config::{WaitStrategy, ZenohConfig};
use crate::error::BusError;

fn zerr<T: std::fmt::Display>(what: &'static str) -> impl FnOnce(T) -> BusError {
    move |err| BusError::backend("zenoh", "-", what, err)
}

type ZSub = zenoh::pubsub::Subscriber<zenoh::handlers::RingChannelHandler<zenoh::sample::Sample>>;

fn zenoh_side(
    cfg: &ZenohConfig,
    out: &str,
    inp: &str,
) -> Result<(zenoh::Session, zenoh::pubsub::Publisher<'static>, ZSub), BusError> {
    let s = zenoh::open(crate::zenoh_backend::zenoh_config(cfg)?)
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

/// Round trips over raw Zenoh: `put` and a ring-channel subscriber, frames of our length.
pub(super) fn raw_zenoh(
    wait: WaitStrategy,
    n: usize,
    opts: &BenchOptions,
) -> Result<Vec<u64>, BusError> {
    let id = unique();
    let (ping, pong) = (format!("sbwbench/{id}/ping"), format!("sbwbench/{id}/pong"));
    let (ca, cb) = zenoh_pair()?;
    let (_s, publ, sub) = zenoh_side(&ca, &ping, &pong)?;
    let (p2, q2) = (ping.clone(), pong.clone());
    let pong_side = spawn_pong(move |stop, ready| {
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
    with_pong(pong_side, || {
        let deadline = Instant::now() + Duration::from_secs(10);
        while !zmatched(&publ) && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(1));
        }
        let data = vec![0x5au8; frame_len()];
        round_trips(n, opts, |_, t0| {
            publ.put(data.as_slice()).wait().map_err(zerr("put"))?;
            if !zrecv(&sub, wait, t0 + opts.timeout)? {
                return Err(timeout_err("raw zenoh"));
            }
            Ok(())
        })
    })
}
