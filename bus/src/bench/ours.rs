//! Round trips through our layer: frame, CRC, end-to-end checks, trait objects.

use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use sbw_schemas::{SensorSample, Signal, Topic};

use super::exchange::{
    payload, round_trips, spawn_pong, timeout_err, unique, with_pong, zenoh_pair,
};
use super::report::BenchOptions;
use crate::config::{BusConfig, TransportKind, WaitStrategy};
use crate::error::BusError;
use crate::typed::Bus;

/// Round trips over our layer (`Bus`, typed publisher and subscriber) on `kind`.
pub(super) fn measure_ours(
    kind: TransportKind,
    wait: WaitStrategy,
    n: usize,
    opts: &BenchOptions,
) -> Result<Vec<u64>, BusError> {
    let id = unique();
    let ping = Topic::new(&format!("{id}a"), Signal::Sensor)?;
    let back = Topic::new(&format!("{id}b"), Signal::Sensor)?;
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
    let mut sub = bus.subscriber::<SensorSample>(&back)?;
    let (ping_t, back_t) = (ping.clone(), back.clone());
    let pong = spawn_pong(move |stop, ready| {
        let bus = Bus::new(&b, 2)?;
        let mut sub = bus.subscriber::<SensorSample>(&ping_t)?;
        let mut publ = bus.publisher::<SensorSample>(&back_t)?;
        if !publ.wait_for_subscribers(Instant::now() + Duration::from_secs(10))? {
            return Err(BusError::backend(
                "bench",
                back_t.as_str(),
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
    with_pong(pong, || {
        if !publ.wait_for_subscribers(Instant::now() + Duration::from_secs(10))? {
            return Err(BusError::backend(
                "bench",
                ping.as_str(),
                "connect",
                "no subscriber",
            ));
        }
        let msg = payload();
        round_trips(n, opts, |i, t0| {
            publ.publish(&msg, i as u64)?;
            sub.recv_deadline(t0 + opts.timeout)?
                .ok_or_else(|| timeout_err("ours"))?;
            Ok(())
        })
    })
}
