//! iceoryx2 backend (0.10): zero-copy shared memory between processes of one machine.
//!
//! - Service variant `ipc` (single-threaded: no lock on the data path; `ipc_threadsafe`'s
//!   mutexes cost 1.2 µs of a 3 µs raw round trip here). Every port is an island: its own
//!   iceoryx2 node (signal handling *disabled*: sbw's launcher owns SIGINT/SIGTERM), its
//!   services and the port itself, owned together and moved between threads only together
//!   ([`ports`]).
//! - Per topic, a publish-subscribe service of payload `[u8]` (one frame per sample) and an
//!   event service of the same name. Publishers loan a slice, copy the frame, send, then
//!   `notify()`; subscribers whose wait strategy may block own a listener and sleep on it.
//!   A subscriber that only spins opens no listener, so publishers make no syscall for it.
//! - Static allocation: publishers allocate `max_message_len`-byte slices up front
//!   (`AllocationStrategy::Static`); a larger frame is an error, never a reallocation.
//! - Subscriber buffers hold `queue_depth` samples with safe overflow (the oldest is dropped),
//!   except on the topics of `iceoryx2.lossless`: their services do not overflow, and a
//!   publisher facing a full buffer retries (iceoryx2's backpressure, spin → yield → sleep) for
//!   up to `lossless_retry_ms` before it gives that one subscriber up for that frame. A recorder
//!   on a lossless topic thus loses nothing: a slow recorder slows the loop down instead.
//! - At start-up the stale resources of dead nodes (killed or crashed processes) are removed
//!   (`Node::try_cleanup_dead_nodes`), so a restarted process can reopen its services.

pub(crate) mod node;
mod ports;

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use iceoryx2::port::backpressure_strategy::BackpressureStrategy;
use iceoryx2::port::{BackpressureAction, BackpressureInfo};
use iceoryx2::prelude::*;
use iceoryx2::service::builder::event::{EventCreateError, EventOpenError, EventOpenOrCreateError};
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeCreateError, PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
};
use iceoryx2::service::port_factory::{event, publish_subscribe};
use sbw_schemas::Topic;

use crate::config::{BusConfig, Iceoryx2Config};
use crate::config::{OPEN_RETRY, OPEN_TIMEOUT};
use crate::error::BusError;
use crate::transport::{
    PublisherOptions, RawPublisher, RawSubscriber, SubscriberOptions, Transport,
};

pub use node::{Cleanup, Iox2Service, cleanup_dead_nodes, service_exists};

use node::{NAME, cleanup_with, create_node, service_name};
use ports::{IoxPublisher, IoxSubscriber};

/// The iceoryx2 transport: the configuration every port's node, services and port are made
/// with.
#[derive(Debug)]
pub struct Iceoryx2Transport {
    config: Iceoryx2Config,
    queue_depth: usize,
    startup_cleanup: Cleanup,
}

impl Iceoryx2Transport {
    /// Checks that a node can be created and, if configured, removes dead nodes' resources.
    pub fn new(config: &BusConfig) -> Result<Iceoryx2Transport, BusError> {
        let node = create_node(&config.iceoryx2)?;
        let startup_cleanup = if config.iceoryx2.cleanup_dead_nodes {
            let c = cleanup_with(&node);
            if c.cleaned > 0 || c.failed > 0 {
                tracing::info!(
                    cleaned = c.cleaned,
                    failed = c.failed,
                    "iceoryx2: removed resources of dead nodes"
                );
            }
            c
        } else {
            Cleanup::default()
        };
        Ok(Iceoryx2Transport {
            config: config.iceoryx2.clone(),
            queue_depth: config.queue_depth,
            startup_cleanup,
        })
    }

    /// What the start-up cleanup removed.
    pub fn startup_cleanup(&self) -> Cleanup {
        self.startup_cleanup
    }

    /// Whether `topic` is delivered without overflow (`iceoryx2.lossless`).
    fn lossless(&self, topic: &Topic) -> bool {
        let signal = topic.signal().name();
        self.config.lossless.iter().any(|s| s == signal)
    }

    fn pubsub(
        &self,
        node: &Node<Iox2Service>,
        topic: &Topic,
    ) -> Result<publish_subscribe::PortFactory<Iox2Service, [u8], ()>, BusError> {
        let name = service_name(topic)?;
        let safe_overflow = !self.lossless(topic);
        retry(topic, "open publish-subscribe service", || {
            node.service_builder(&name)
                .publish_subscribe::<[u8]>()
                .max_publishers(self.config.max_publishers)
                .max_subscribers(self.config.max_subscribers)
                .max_nodes(self.config.max_nodes)
                .subscriber_max_buffer_size(self.queue_depth)
                .history_size(0)
                .enable_safe_overflow(safe_overflow)
                .open_or_create()
                .map_err(|e| (transient_pubsub(&e), format!("{e:?}")))
        })
    }

    fn event(
        &self,
        node: &Node<Iox2Service>,
        topic: &Topic,
    ) -> Result<event::PortFactory<Iox2Service>, BusError> {
        let name = service_name(topic)?;
        retry(topic, "open event service", || {
            node.service_builder(&name)
                .event()
                .max_notifiers(self.config.max_publishers)
                .max_listeners(self.config.max_subscribers)
                .max_nodes(self.config.max_nodes)
                .open_or_create()
                .map_err(|e| (transient_event(&e), format!("{e:?}")))
        })
    }
}

/// Retries an open-or-create while another process is creating the same service.
fn retry<T>(
    topic: &Topic,
    what: &'static str,
    mut f: impl FnMut() -> Result<T, (bool, String)>,
) -> Result<T, BusError> {
    let start = Instant::now();
    loop {
        match f() {
            Ok(v) => return Ok(v),
            Err((true, _)) if start.elapsed() < OPEN_TIMEOUT => std::thread::sleep(OPEN_RETRY),
            Err((_, detail)) => return Err(BusError::backend(NAME, topic.as_str(), what, detail)),
        }
    }
}

fn transient_pubsub(e: &PublishSubscribeOpenOrCreateError) -> bool {
    use PublishSubscribeCreateError as C;
    use PublishSubscribeOpenError as O;
    use PublishSubscribeOpenOrCreateError as E;
    matches!(
        e,
        E::SystemInFlux
            | E::PublishSubscribeOpenError(
                O::DoesNotExist
                    | O::ServiceInCorruptedState
                    | O::HangsInCreation
                    | O::IsMarkedForDestruction
                    | O::InternalFailure
            )
            | E::PublishSubscribeCreateError(
                C::IsBeingCreatedByAnotherInstance
                    | C::AlreadyExists
                    | C::HangsInCreation
                    | C::ServiceInCorruptedState
            )
    )
}

fn transient_event(e: &EventOpenOrCreateError) -> bool {
    use EventCreateError as C;
    use EventOpenError as O;
    use EventOpenOrCreateError as E;
    matches!(
        e,
        E::SystemInFlux
            | E::EventOpenError(
                O::DoesNotExist
                    | O::ServiceInCorruptedState
                    | O::HangsInCreation
                    | O::IsMarkedForDestruction
                    | O::InternalFailure
            )
            | E::EventCreateError(
                C::IsBeingCreatedByAnotherInstance | C::AlreadyExists | C::ServiceInCorruptedState
            )
    )
}

impl Transport for Iceoryx2Transport {
    fn name(&self) -> &'static str {
        NAME
    }

    fn publisher(
        &self,
        topic: &Topic,
        options: &PublisherOptions,
    ) -> Result<Box<dyn RawPublisher>, BusError> {
        let node = create_node(&self.config)?;
        let service = self.pubsub(&node, topic)?;
        let events = self.event(&node, topic)?;
        let gave_up = Arc::new(AtomicU64::new(0));
        let mut builder = service
            .publisher_builder()
            .initial_max_slice_len(options.max_message_len)
            .allocation_strategy(AllocationStrategy::Static);
        if self.lossless(topic) {
            // Retry into a full buffer, but not for ever: a killed subscriber's buffer stays
            // full until its resources are cleaned, and the publisher must not hang on it. A
            // realtime control path does not wait at all: the frame is dropped for that
            // subscriber and counted.
            let limit = match options.never_block {
                true => Duration::ZERO,
                false => Duration::from_millis(self.config.lossless_retry_ms),
            };
            let count = gave_up.clone();
            builder = builder
                .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
                .set_backpressure_handler(move |info: &BackpressureInfo| {
                    if info.elapsed_time < limit {
                        BackpressureAction::Retry
                    } else {
                        count.fetch_add(1, Ordering::Relaxed);
                        BackpressureAction::DiscardData
                    }
                });
        }
        let publisher = builder.create().map_err(|e| {
            BusError::backend(NAME, topic.as_str(), "create publisher", format!("{e:?}"))
        })?;
        let notifier = events.notifier_builder().create().map_err(|e| {
            BusError::backend(NAME, topic.as_str(), "create notifier", format!("{e:?}"))
        })?;
        Ok(Box::new(IoxPublisher {
            publisher,
            notifier,
            service,
            events,
            _node: node,
            topic: topic.as_str().to_owned(),
            max_len: options.max_message_len,
            gave_up,
            gave_up_seen: 0,
            gave_up_logged: None,
        }))
    }

    fn subscriber(
        &self,
        topic: &Topic,
        options: &SubscriberOptions,
    ) -> Result<Box<dyn RawSubscriber>, BusError> {
        let node = create_node(&self.config)?;
        let service = self.pubsub(&node, topic)?;
        let events = self.event(&node, topic)?;
        let subscriber = service
            .subscriber_builder()
            .buffer_size(options.queue_depth.min(self.queue_depth).max(1))
            .create()
            .map_err(|e| {
                BusError::backend(NAME, topic.as_str(), "create subscriber", format!("{e:?}"))
            })?;
        let listener = if options.wait.may_block() {
            Some(events.listener_builder().create().map_err(|e| {
                BusError::backend(NAME, topic.as_str(), "create listener", format!("{e:?}"))
            })?)
        } else {
            None
        };
        Ok(Box::new(IoxSubscriber {
            subscriber,
            listener,
            _service: service,
            _events: events,
            _node: node,
            topic: topic.as_str().to_owned(),
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Bus, TransportKind};
    use sbw_schemas::{SensorSample, Signal};

    fn config(lossless: &[&str], queue_depth: usize) -> BusConfig {
        let mut c = BusConfig {
            transport: TransportKind::Iceoryx2,
            queue_depth,
            ..BusConfig::default()
        };
        c.iceoryx2.lossless = lossless.iter().map(|s| (*s).to_owned()).collect();
        c.iceoryx2.lossless_retry_ms = 20_000;
        c
    }

    fn rig() -> String {
        format!(
            "ll{}x{:x}",
            std::process::id(),
            crate::monotonic_ns() & 0xffff_ffff
        )
    }

    fn sample(i: u32) -> SensorSample {
        SensorSample {
            steering_angle: f64::from(i),
            ..SensorSample::default()
        }
    }

    /// A deadline less than 1 µs away is a short wait, not an endless one (iceoryx2 turns a
    /// sub-microsecond timeout into "no timeout"); nothing is ever published here.
    #[test]
    fn a_deadline_a_few_hundred_nanoseconds_away_returns() {
        let c = config(&[], 4);
        let topic = Topic::new(&rig(), Signal::Sensor).unwrap();
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let bus = Bus::new(&c, 1).unwrap();
            let mut sub = bus.subscriber::<SensorSample>(&topic).unwrap();
            let _p = bus.publisher::<SensorSample>(&topic).unwrap();
            for i in 0..2_000u64 {
                let deadline = Instant::now() + Duration::from_nanos(100 + i % 900);
                assert!(sub.recv_deadline(deadline).unwrap().is_none());
            }
            tx.send(()).unwrap();
        });
        match rx.recv_timeout(Duration::from_secs(60)) {
            Ok(()) => {}
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {
                panic!("a wait with a sub-microsecond deadline never returned")
            }
            Err(e) => panic!("the waiting thread failed: {e}"),
        }
    }

    #[test]
    fn lossless_same_thread_smoke() {
        let c = config(&["sensor"], 4);
        let bus = Bus::new(&c, 1).unwrap();
        let topic = Topic::new(&rig(), Signal::Sensor).unwrap();
        let mut sub = bus.subscriber::<SensorSample>(&topic).unwrap();
        let mut p = bus.publisher::<SensorSample>(&topic).unwrap();
        for i in 0..3 {
            p.publish(&sample(i), 0).unwrap();
        }
        let mut got = Vec::new();
        while let Some(r) = sub.try_recv().unwrap() {
            got.push(r.message.steering_angle as u32);
        }
        assert_eq!(got, vec![0, 1, 2]);
    }

    /// A lossless topic delivers every frame to a subscriber far slower than the publisher,
    /// through a buffer of 4: the publisher waits instead of overwriting.
    #[test]
    fn lossless_topic_delivers_every_frame_to_a_slow_subscriber() {
        let c = config(&["sensor"], 4);
        let bus = Bus::new(&c, 1).unwrap();
        let topic = Topic::new(&rig(), Signal::Sensor).unwrap();
        let mut sub = bus.subscriber::<SensorSample>(&topic).unwrap();
        let mut p = bus.publisher::<SensorSample>(&topic).unwrap();
        // Backpressure needs the connection attached on both sides: a subscriber attaches to
        // a new publisher when it next receives (the nodes poll long before the first sample).
        assert!(sub.try_recv().unwrap().is_none());
        const N: u32 = 200;
        // The publisher outlives the reading: a dropped publisher takes its samples along.
        let producer = std::thread::spawn(move || {
            for i in 0..N {
                p.publish(&sample(i), 0).unwrap();
            }
            p
        });
        let mut got = Vec::new();
        let deadline = Instant::now() + Duration::from_secs(60);
        while got.len() < N as usize && Instant::now() < deadline {
            if let Some(r) = sub
                .recv_deadline(Instant::now() + Duration::from_millis(100))
                .unwrap()
            {
                got.push(r.message.steering_angle as u32);
                assert_eq!(r.lost, 0, "a frame was lost before {}", got.len());
                if got.len() % 16 == 0 {
                    std::thread::sleep(Duration::from_millis(2)); // slow consumer
                }
            }
        }
        let p = producer.join().unwrap();
        assert_eq!(got, (0..N).collect::<Vec<_>>());
        drop(p);
        assert_eq!(sub.counters().lost, 0);
    }

    /// The default (safe overflow) drops the oldest frames of a subscriber that does not read;
    /// the receiver counts the gap.
    #[test]
    fn default_topic_overflows_and_the_gap_is_counted() {
        let c = config(&[], 4);
        let bus = Bus::new(&c, 1).unwrap();
        let topic = Topic::new(&rig(), Signal::Sensor).unwrap();
        let mut sub = bus.subscriber::<SensorSample>(&topic).unwrap();
        let mut p = bus.publisher::<SensorSample>(&topic).unwrap();
        p.publish(&sample(0), 0).unwrap();
        assert_eq!(sub.try_recv().unwrap().unwrap().message.steering_angle, 0.0);
        for i in 1..=20 {
            p.publish(&sample(i), 0).unwrap();
        }
        let mut got = Vec::new();
        while let Some(r) = sub.try_recv().unwrap() {
            got.push(r.message.steering_angle as u32);
        }
        assert_eq!(got, vec![17, 18, 19, 20]);
        assert_eq!(sub.counters().lost, 16);
    }

    /// A subscriber that never reads (e.g. a killed process) stalls a lossless publisher at
    /// most `lossless_retry_ms` per frame: the publisher goes on and the frame is dropped for
    /// that subscriber only.
    #[test]
    fn a_stuck_subscriber_stalls_the_publisher_only_for_the_retry_limit() {
        let mut c = config(&["sensor"], 2);
        c.iceoryx2.lossless_retry_ms = 5;
        let bus = Bus::new(&c, 1).unwrap();
        let topic = Topic::new(&rig(), Signal::Sensor).unwrap();
        let mut stuck = bus.subscriber::<SensorSample>(&topic).unwrap();
        let mut p = bus.publisher::<SensorSample>(&topic).unwrap();
        for i in 0..6 {
            p.publish(&sample(i), 0).unwrap();
        }
        // The two frames that fit are the first two; the rest were given up.
        let first = stuck.try_recv().unwrap().unwrap();
        assert_eq!(first.message.steering_angle, 0.0);
        assert_eq!(
            stuck.try_recv().unwrap().unwrap().message.steering_angle,
            1.0
        );
        assert!(stuck.try_recv().unwrap().is_none());
    }

    #[test]
    fn mismatched_overflow_settings_are_reported() {
        let topic = Topic::new(&rig(), Signal::Sensor).unwrap();
        let a = Bus::new(&config(&["sensor"], 4), 1).unwrap();
        let _sub = a.subscriber::<SensorSample>(&topic).unwrap();
        let b = Bus::new(&config(&[], 4), 2).unwrap();
        let e = b.publisher::<SensorSample>(&topic).unwrap_err().to_string();
        assert!(e.contains("IncompatibleOverflowBehavior"), "{e}");
    }
}
