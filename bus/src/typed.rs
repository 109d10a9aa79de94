//! The typed, sync API of the nodes: [`Bus`], [`Publisher<T>`], [`Subscriber<T>`].

use std::marker::PhantomData;
use std::sync::Arc;
use std::time::Instant;

use sbw_schemas::{
    Checked, E2eChecker, E2eCounters, FrameMeta, Header, Message, SourcePin, Topic, encode,
};

use crate::config::{BusConfig, TransportKind, WaitStrategy};
use crate::error::BusError;
use crate::transport::{
    PublisherOptions, RawPublisher, RawSubscriber, SubscriberOptions, Transport, monotonic_ns,
    recv_with,
};

/// Builds the backend that `config.transport` names, wrapped in the fault layer when
/// `config.faults` names a plan.
pub fn build_transport(config: &BusConfig) -> Result<Arc<dyn Transport>, BusError> {
    config.validate()?;
    let backend: Arc<dyn Transport> = match config.transport {
        TransportKind::Inproc => {
            Arc::new(crate::inproc::InprocTransport::new(&config.inproc.domain))
        }
        TransportKind::Iceoryx2 => Arc::new(crate::iox2::Iceoryx2Transport::new(config)?),
        TransportKind::Zenoh => Arc::new(crate::zenoh_backend::ZenohTransport::new(config)?),
    };
    // `[bus] faults = "plan.toml"`: the fault layer around the backend (bus/FAULTS.md).
    crate::fault::hook::apply_config(backend, config)
}

/// One node's handle on the bus: a transport (possibly decorated), the config and the node's
/// source id. Cheap to clone.
#[derive(Debug, Clone)]
pub struct Bus {
    transport: Arc<dyn Transport>,
    config: BusConfig,
    node_id: u32,
}

impl Bus {
    /// Validates `config` and opens its backend; `node_id` is stamped as `source` on every frame.
    pub fn new(config: &BusConfig, node_id: u32) -> Result<Bus, BusError> {
        let transport = build_transport(config)?;
        Ok(Bus {
            transport,
            config: config.clone(),
            node_id,
        })
    }

    /// A bus over a given transport, e.g. a decorator wrapping [`build_transport`]'s result.
    pub fn with_transport(
        transport: Arc<dyn Transport>,
        config: &BusConfig,
        node_id: u32,
    ) -> Result<Bus, BusError> {
        config.validate()?;
        Ok(Bus {
            transport,
            config: config.clone(),
            node_id,
        })
    }

    /// The transport underneath.
    pub fn transport(&self) -> &Arc<dyn Transport> {
        &self.transport
    }

    /// The configuration.
    pub fn config(&self) -> &BusConfig {
        &self.config
    }

    /// This node's source id.
    pub fn node_id(&self) -> u32 {
        self.node_id
    }

    fn publisher_options(&self, topic: &Topic) -> PublisherOptions {
        let control_path = topic.signal().is_control_path();
        PublisherOptions {
            max_message_len: self.config.max_message_len,
            control_path,
            never_block: self.config.realtime,
        }
    }

    fn subscriber_options(&self, wait: WaitStrategy) -> SubscriberOptions {
        SubscriberOptions {
            max_message_len: self.config.max_message_len,
            queue_depth: self.config.queue_depth,
            wait,
            lossless: false,
        }
    }

    /// A typed publisher on `topic`, whose signal must be `T`'s.
    pub fn publisher<T: Message>(&self, topic: &Topic) -> Result<Publisher<T>, BusError> {
        check_signal::<T>(topic)?;
        let raw = self
            .transport
            .publisher(topic, &self.publisher_options(topic))?;
        Ok(Publisher {
            raw,
            buf: vec![0; self.config.max_message_len],
            source: self.node_id,
            sequence: 0,
            published: 0,
            topic: topic.clone(),
            _t: PhantomData,
        })
    }

    /// A typed subscriber on `topic` with the configured wait strategy ([`BusConfig::effective_wait`]).
    pub fn subscriber<T: Message>(&self, topic: &Topic) -> Result<Subscriber<T>, BusError> {
        self.subscriber_with::<T>(topic, self.config.effective_wait())
    }

    /// A typed subscriber with its own wait strategy.
    pub fn subscriber_with<T: Message>(
        &self,
        topic: &Topic,
        wait: WaitStrategy,
    ) -> Result<Subscriber<T>, BusError> {
        self.typed_subscriber(topic, self.subscriber_options(wait))
    }

    /// A typed subscriber that keeps every frame: a full queue holds the delivery (and, with
    /// blocking publishers, the publishers) instead of dropping the oldest frame. For
    /// recorders; the control path uses [`Bus::subscriber`].
    pub fn lossless_subscriber<T: Message>(
        &self,
        topic: &Topic,
        wait: WaitStrategy,
    ) -> Result<Subscriber<T>, BusError> {
        let options = SubscriberOptions {
            lossless: true,
            ..self.subscriber_options(wait)
        };
        self.typed_subscriber(topic, options)
    }

    fn typed_subscriber<T: Message>(
        &self,
        topic: &Topic,
        options: SubscriberOptions,
    ) -> Result<Subscriber<T>, BusError> {
        check_signal::<T>(topic)?;
        let wait = options.wait;
        let raw = self.transport.subscriber(topic, &options)?;
        Ok(Subscriber {
            raw,
            buf: vec![0; self.config.max_message_len],
            checker: E2eChecker::new(T::SIGNAL, self.config.e2e),
            stale_check: self.config.e2e.max_age_ns.is_some(),
            wait,
            topic: topic.clone(),
            _t: PhantomData,
        })
    }

    /// A raw publisher (any bytes) on `topic`: recorders replaying, fault tools, garbage tests.
    pub fn raw_publisher(&self, topic: &Topic) -> Result<Box<dyn RawPublisher>, BusError> {
        self.transport
            .publisher(topic, &self.publisher_options(topic))
    }

    /// A raw subscriber on `topic` (pair it with [`crate::recv_with`]).
    pub fn raw_subscriber(&self, topic: &Topic) -> Result<Box<dyn RawSubscriber>, BusError> {
        self.transport.subscriber(
            topic,
            &self.subscriber_options(self.config.effective_wait()),
        )
    }
}

fn check_signal<T: Message>(topic: &Topic) -> Result<(), BusError> {
    if topic.signal() != T::SIGNAL {
        return Err(BusError::SignalMismatch {
            topic: topic.as_str().to_owned(),
            topic_signal: topic.signal(),
            message_signal: T::SIGNAL,
        });
    }
    Ok(())
}

/// Publishes messages of type `T` on one topic: stamps the header (source, sequence counter,
/// times, CRC) and encodes into a buffer allocated at construction.
#[derive(Debug)]
pub struct Publisher<T: Message> {
    raw: Box<dyn RawPublisher>,
    buf: Vec<u8>,
    source: u32,
    sequence: u32,
    published: u64,
    topic: Topic,
    _t: PhantomData<fn(T)>,
}

impl<T: Message> Publisher<T> {
    /// Encodes and sends `msg` with simulation time `sim_time_ns`; returns the sequence counter
    /// it carried. The counter advances only when the backend accepted the frame.
    pub fn publish(&mut self, msg: &T, sim_time_ns: u64) -> Result<u32, BusError> {
        let meta = FrameMeta {
            source: self.source,
            sequence: self.sequence,
            sim_time_ns,
            mono_time_ns: monotonic_ns(),
        };
        self.publish_with_meta(msg, &meta)
    }

    /// Sends `msg` with a caller-made header (source and sequence included): for replaying
    /// recordings and for tests of the receiver checks. The internal counter continues after
    /// `meta.sequence`.
    pub fn publish_with_meta(&mut self, msg: &T, meta: &FrameMeta) -> Result<u32, BusError> {
        let n = encode(msg, meta, &mut self.buf)?;
        self.raw.publish(&self.buf[..n])?;
        self.sequence = meta.sequence.wrapping_add(1);
        self.published += 1;
        Ok(meta.sequence)
    }

    /// The counter the next frame will carry.
    pub fn next_sequence(&self) -> u32 {
        self.sequence
    }

    /// Frames published.
    pub fn published(&self) -> u64 {
        self.published
    }

    /// Whether a subscriber is connected.
    pub fn has_subscribers(&self) -> Result<bool, BusError> {
        self.raw.has_subscribers()
    }

    /// Polls [`Publisher::has_subscribers`] every millisecond until it holds or `deadline`.
    pub fn wait_for_subscribers(&self, deadline: Instant) -> Result<bool, BusError> {
        loop {
            if self.raw.has_subscribers()? {
                return Ok(true);
            }
            if Instant::now() >= deadline {
                return Ok(false);
            }
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
    }

    /// The topic.
    pub fn topic(&self) -> &Topic {
        &self.topic
    }
}

/// A message that passed every end-to-end check.
#[derive(Debug, Clone, PartialEq)]
pub struct Received<T> {
    /// Its header.
    pub header: Header,
    /// The message.
    pub message: T,
    /// Frames of this source lost just before it.
    pub lost: u32,
}

/// Receives messages of type `T` on one topic and classifies every frame (OK, REPEATED,
/// WRONG_SEQUENCE, CORRUPT, STALE, WRONG_VERSION). `try_recv` / `recv_deadline` hand out OK
/// messages only and count the rest; the `*_checked` variants hand out every verdict.
#[derive(Debug)]
pub struct Subscriber<T: Message> {
    raw: Box<dyn RawSubscriber>,
    buf: Vec<u8>,
    checker: E2eChecker,
    stale_check: bool,
    wait: WaitStrategy,
    topic: Topic,
    _t: PhantomData<fn() -> T>,
}

impl<T: Message> Subscriber<T> {
    fn classify(&mut self, n: usize) -> Checked<T> {
        // A frame longer than the buffer arrives truncated and fails the length check: CORRUPT.
        let n = n.min(self.buf.len());
        let now = if self.stale_check { monotonic_ns() } else { 0 };
        self.checker.check::<T>(&self.buf[..n], now)
    }

    /// The next frame with its verdict, if one is there now.
    pub fn try_recv_checked(&mut self) -> Result<Option<Checked<T>>, BusError> {
        match self.raw.try_recv(&mut self.buf)? {
            Some(n) => Ok(Some(self.classify(n))),
            None => Ok(None),
        }
    }

    /// The next frame with its verdict, waiting until `deadline`.
    pub fn recv_checked_deadline(
        &mut self,
        deadline: Instant,
    ) -> Result<Option<Checked<T>>, BusError> {
        match recv_with(self.raw.as_mut(), &mut self.buf, self.wait, deadline)? {
            Some(n) => Ok(Some(self.classify(n))),
            None => Ok(None),
        }
    }

    /// The next OK message available now; rejected frames on the way are counted and skipped.
    pub fn try_recv(&mut self) -> Result<Option<Received<T>>, BusError> {
        while let Some(c) = self.try_recv_checked()? {
            let lost = c.lost;
            if let Some((header, message)) = c.ok() {
                return Ok(Some(Received {
                    header,
                    message,
                    lost,
                }));
            }
        }
        Ok(None)
    }

    /// The next OK message, waiting with the subscriber's strategy until `deadline`; rejected
    /// frames are counted and skipped. `None`: the deadline passed.
    pub fn recv_deadline(&mut self, deadline: Instant) -> Result<Option<Received<T>>, BusError> {
        loop {
            match self.recv_checked_deadline(deadline)? {
                None => return Ok(None),
                Some(c) => {
                    let lost = c.lost;
                    if let Some((header, message)) = c.ok() {
                        return Ok(Some(Received {
                            header,
                            message,
                            lost,
                        }));
                    }
                }
            }
        }
    }

    /// Admits the frames of `pin`'s sources only; the others are counted FOREIGN and never
    /// handed out as messages.
    pub fn pin(&mut self, pin: SourcePin) {
        self.checker.pin(pin);
    }

    /// The sources admitted.
    pub fn pinned(&self) -> &SourcePin {
        self.checker.pinned()
    }

    /// Classification counts so far (for NodeStatus).
    pub fn counters(&self) -> &E2eCounters {
        self.checker.counters()
    }

    /// The wait strategy.
    pub fn wait_strategy(&self) -> WaitStrategy {
        self.wait
    }

    /// The topic.
    pub fn topic(&self) -> &Topic {
        &self.topic
    }
}
