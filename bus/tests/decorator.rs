//! A decorator wraps any backend: here a pass-through that counts frames, and one that flips a
//! bit in every n-th frame (the shape the fault-injection layer of issue 8 takes).

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use sbw_bus::{
    Bus, BusConfig, BusError, PublisherOptions, RawPublisher, RawSubscriber, SubscriberOptions,
    Transport, TransportKind, build_transport,
};
use sbw_schemas::{SensorSample, Signal, Topic};

#[derive(Debug, Default)]
struct Counts {
    published: AtomicU64,
    received: AtomicU64,
}

/// Pass-through decorator: counts every frame in and out, optionally corrupts every n-th
/// published frame.
#[derive(Debug)]
struct Counting {
    inner: Arc<dyn Transport>,
    counts: Arc<Counts>,
    corrupt_every: u64,
}

#[derive(Debug)]
struct CountingPublisher {
    inner: Box<dyn RawPublisher>,
    counts: Arc<Counts>,
    corrupt_every: u64,
    scratch: Vec<u8>,
}

#[derive(Debug)]
struct CountingSubscriber {
    inner: Box<dyn RawSubscriber>,
    counts: Arc<Counts>,
}

impl Transport for Counting {
    fn name(&self) -> &'static str {
        "counting"
    }
    fn publisher(
        &self,
        topic: &Topic,
        options: &PublisherOptions,
    ) -> Result<Box<dyn RawPublisher>, BusError> {
        Ok(Box::new(CountingPublisher {
            inner: self.inner.publisher(topic, options)?,
            counts: self.counts.clone(),
            corrupt_every: self.corrupt_every,
            scratch: Vec::with_capacity(options.max_message_len),
        }))
    }
    fn subscriber(
        &self,
        topic: &Topic,
        options: &SubscriberOptions,
    ) -> Result<Box<dyn RawSubscriber>, BusError> {
        Ok(Box::new(CountingSubscriber {
            inner: self.inner.subscriber(topic, options)?,
            counts: self.counts.clone(),
        }))
    }
}

impl RawPublisher for CountingPublisher {
    fn publish(&mut self, frame: &[u8]) -> Result<(), BusError> {
        let n = self.counts.published.fetch_add(1, Ordering::Relaxed) + 1;
        if self.corrupt_every > 0 && n.is_multiple_of(self.corrupt_every) {
            self.scratch.clear();
            self.scratch.extend_from_slice(frame);
            let last = self.scratch.len() - 1;
            self.scratch[last] ^= 0x80;
            return self.inner.publish(&self.scratch);
        }
        self.inner.publish(frame)
    }
    fn has_subscribers(&self) -> Result<bool, BusError> {
        self.inner.has_subscribers()
    }
}

impl RawSubscriber for CountingSubscriber {
    fn try_recv(&mut self, buf: &mut [u8]) -> Result<Option<usize>, BusError> {
        let r = self.inner.try_recv(buf)?;
        if r.is_some() {
            self.counts.received.fetch_add(1, Ordering::Relaxed);
        }
        Ok(r)
    }
    fn recv_deadline(
        &mut self,
        buf: &mut [u8],
        deadline: Instant,
    ) -> Result<Option<usize>, BusError> {
        let r = self.inner.recv_deadline(buf, deadline)?;
        if r.is_some() {
            self.counts.received.fetch_add(1, Ordering::Relaxed);
        }
        Ok(r)
    }
}

fn exercise(kind: TransportKind, corrupt_every: u64) -> (Arc<Counts>, sbw_schemas::E2eCounters) {
    let mut config = BusConfig {
        transport: kind,
        ..BusConfig::default()
    };
    config.inproc.domain = format!("deco{}", std::process::id());
    let counts = Arc::new(Counts::default());
    let t: Arc<dyn Transport> = Arc::new(Counting {
        inner: build_transport(&config).unwrap(),
        counts: counts.clone(),
        corrupt_every,
    });
    let bus = Bus::with_transport(t, &config, 1).unwrap();
    assert_eq!(bus.transport().name(), "counting");
    let rig = format!("deco{}x{:08x}", std::process::id(), rand::random::<u32>());
    let topic = Topic::new(&rig, Signal::Sensor).unwrap();
    let mut sub = bus.subscriber::<SensorSample>(&topic).unwrap();
    let mut p = bus.publisher::<SensorSample>(&topic).unwrap();
    assert!(
        p.wait_for_subscribers(Instant::now() + Duration::from_secs(5))
            .unwrap()
    );
    let mut ok = 0;
    for k in 0..30 {
        let s = SensorSample {
            steering_angle: f64::from(k),
            ..Default::default()
        };
        p.publish(&s, 0).unwrap();
        if let Some(r) = sub
            .recv_deadline(Instant::now() + Duration::from_millis(100))
            .unwrap()
        {
            assert_eq!(r.message, s);
            ok += 1;
        }
    }
    assert_eq!(ok, 30 - 30u64.checked_div(corrupt_every).unwrap_or(0));
    (counts, *sub.counters())
}

#[test]
fn pass_through_decorator_over_inproc_and_iceoryx2() {
    for kind in [TransportKind::Inproc, TransportKind::Iceoryx2] {
        let (counts, e2e) = exercise(kind, 0);
        assert_eq!(counts.published.load(Ordering::Relaxed), 30);
        assert_eq!(counts.received.load(Ordering::Relaxed), 30);
        assert_eq!((e2e.ok, e2e.rejected()), (30, 0));
    }
}

#[test]
fn corrupting_decorator_is_caught_by_the_e2e_checks() {
    let (counts, e2e) = exercise(TransportKind::Inproc, 3);
    assert_eq!(counts.received.load(Ordering::Relaxed), 30);
    assert_eq!((e2e.ok, e2e.corrupt), (20, 10));
    // each corrupted frame leaves a one-frame gap before the next good one
    assert_eq!(e2e.lost, 9);
}
