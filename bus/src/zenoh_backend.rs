//! Zenoh backend (1.x, TCP transport only): processes on one or several machines.
//!
//! - One session per transport, peer mode with explicit endpoints or client mode to a router;
//!   multicast scouting off unless configured. An optional JSON5 file is applied first (TLS,
//!   access control, ...), then the fields of [`crate::ZenohConfig`].
//! - Control-path topics (sensor, command, control) are published with `Priority::RealTime`
//!   and express (no batching); the others with `Priority::Data`.
//! - Subscribers use a ring channel of `queue_depth` samples (oldest dropped when full), so a
//!   slow subscriber never blocks Zenoh's receive task.
//! - Zenoh runs its own tokio runtime internally; the API here is synchronous (`Wait`).

use std::time::Instant;

use sbw_schemas::Topic;
use zenoh::handlers::{FifoChannel, FifoChannelHandler, RingChannel, RingChannelHandler};
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::qos::Priority;
use zenoh::sample::Sample;
use zenoh::{Session, Wait};

use crate::config::{BusConfig, CongestionControl, ZenohConfig, ZenohMode};
use crate::error::BusError;
use crate::transport::{
    PublisherOptions, RawPublisher, RawSubscriber, SubscriberOptions, Transport,
};

const NAME: &str = "zenoh";

/// Builds the Zenoh configuration of a session from ours.
pub fn zenoh_config(c: &ZenohConfig) -> Result<zenoh::Config, BusError> {
    let mut z = match &c.config_file {
        Some(path) => zenoh::Config::from_file(path)
            .map_err(|e| BusError::config("zenoh.config_file", path.display(), e.to_string()))?,
        None => zenoh::Config::default(),
    };
    let mode = match c.mode {
        ZenohMode::Peer => "peer",
        ZenohMode::Client => "client",
    };
    let set = |z: &mut zenoh::Config, key: &'static str, v: serde_json::Value| {
        z.insert_json5(key, &v.to_string())
            .map_err(|e| BusError::config(key_field(key), &v, e.to_string()))
    };
    set(&mut z, "mode", serde_json::json!(mode))?;
    if !c.connect.is_empty() {
        set(&mut z, "connect/endpoints", serde_json::json!(c.connect))?;
    }
    if !c.listen.is_empty() {
        set(&mut z, "listen/endpoints", serde_json::json!(c.listen))?;
    }
    set(
        &mut z,
        "scouting/multicast/enabled",
        serde_json::json!(c.multicast_scouting),
    )?;
    // The transmission queue of a link holds 2 batches per priority by default; the control
    // path is express (a batch per frame), so a tx task that a loaded machine holds up for a
    // moment fills it at once. 16 (Zenoh's largest) absorbs such a moment; a realtime
    // publisher (`Drop`) then waits at most 100 µs for room instead of Zenoh's 1 ms.
    set(
        &mut z,
        "transport/link/tx/queue/size/real_time",
        serde_json::json!(16),
    )?;
    set(
        &mut z,
        "transport/link/tx/queue/size/data",
        serde_json::json!(16),
    )?;
    set(
        &mut z,
        "transport/link/tx/queue/congestion_control/drop/wait_before_drop",
        serde_json::json!(100),
    )?;
    Ok(z)
}

fn key_field(key: &str) -> &'static str {
    match key {
        "mode" => "zenoh.mode",
        "connect/endpoints" => "zenoh.connect",
        "listen/endpoints" => "zenoh.listen",
        "scouting/multicast/enabled" => "zenoh.multicast_scouting",
        _ => "zenoh.config_file",
    }
}

/// The Zenoh transport.
#[derive(Debug)]
pub struct ZenohTransport {
    session: Session,
    congestion: zenoh::qos::CongestionControl,
}

impl ZenohTransport {
    /// Opens the session.
    pub fn new(config: &BusConfig) -> Result<ZenohTransport, BusError> {
        let z = zenoh_config(&config.zenoh)?;
        let session = zenoh::open(z)
            .wait()
            .map_err(|e| BusError::backend(NAME, "-", "open session", e))?;
        Ok(ZenohTransport {
            session,
            congestion: zenoh_congestion(config.zenoh.congestion_control),
        })
    }

    /// The session (for liveliness, admin queries, ...).
    pub fn session(&self) -> &Session {
        &self.session
    }
}

pub(crate) fn zenoh_congestion(c: CongestionControl) -> zenoh::qos::CongestionControl {
    match c {
        CongestionControl::Block => zenoh::qos::CongestionControl::Block,
        CongestionControl::Drop => zenoh::qos::CongestionControl::Drop,
    }
}

impl Transport for ZenohTransport {
    fn name(&self) -> &'static str {
        NAME
    }

    fn publisher(
        &self,
        topic: &Topic,
        options: &PublisherOptions,
    ) -> Result<Box<dyn RawPublisher>, BusError> {
        let (priority, express) = if options.control_path {
            (Priority::RealTime, true)
        } else {
            (Priority::Data, false)
        };
        let publisher = self
            .session
            .declare_publisher(topic.as_str().to_owned())
            .congestion_control(if options.never_block {
                zenoh::qos::CongestionControl::Drop
            } else {
                self.congestion
            })
            .priority(priority)
            .express(express)
            .wait()
            .map_err(|e| BusError::backend(NAME, topic.as_str(), "declare publisher", e))?;
        Ok(Box::new(ZPublisher {
            publisher,
            _session: self.session.clone(),
            topic: topic.as_str().to_owned(),
            max_len: options.max_message_len,
        }))
    }

    fn subscriber(
        &self,
        topic: &Topic,
        options: &SubscriberOptions,
    ) -> Result<Box<dyn RawSubscriber>, BusError> {
        let declare = self.session.declare_subscriber(topic.as_str().to_owned());
        let depth = options.queue_depth.max(1);
        let fail = |e| BusError::backend(NAME, topic.as_str(), "declare subscriber", e);
        if options.lossless {
            // A full queue holds Zenoh's receive path (and, with `Block` congestion control,
            // the publishers) instead of dropping the oldest frame.
            let subscriber = declare.with(FifoChannel::new(depth)).wait().map_err(fail)?;
            return Ok(Box::new(ZSubscriber {
                subscriber: Handler::Fifo(subscriber),
                _session: self.session.clone(),
                topic: topic.as_str().to_owned(),
            }));
        }
        let subscriber = declare.with(RingChannel::new(depth)).wait().map_err(fail)?;
        Ok(Box::new(ZSubscriber {
            subscriber: Handler::Ring(subscriber),
            _session: self.session.clone(),
            topic: topic.as_str().to_owned(),
        }))
    }
}

#[derive(Debug)]
struct ZPublisher {
    publisher: Publisher<'static>,
    // Ports keep the session open: Zenoh closes it with its last handle, and a node may drop
    // its Bus while keeping ports (as the iceoryx2 and inproc ports keep their backends alive).
    _session: Session,
    topic: String,
    max_len: usize,
}

impl RawPublisher for ZPublisher {
    fn publish(&mut self, frame: &[u8]) -> Result<(), BusError> {
        BusError::check_frame_len(&self.topic, frame.len(), self.max_len)?;
        self.publisher
            .put(frame)
            .wait()
            .map_err(|e| BusError::backend(NAME, &self.topic, "put", e))
    }

    fn has_subscribers(&self) -> Result<bool, BusError> {
        self.publisher
            .matching_status()
            .wait()
            .map(|m| m.matching())
            .map_err(|e| BusError::backend(NAME, &self.topic, "matching status", e))
    }
}

/// A subscriber's queue: the newest frames (drop oldest) or every frame (lossless).
#[derive(Debug)]
enum Handler {
    Ring(Subscriber<RingChannelHandler<Sample>>),
    Fifo(Subscriber<FifoChannelHandler<Sample>>),
}

impl Handler {
    fn try_recv(&self) -> zenoh::Result<Option<Sample>> {
        match self {
            Handler::Ring(s) => s.try_recv(),
            Handler::Fifo(s) => s.try_recv(),
        }
    }

    fn recv_deadline(&self, deadline: Instant) -> zenoh::Result<Option<Sample>> {
        match self {
            Handler::Ring(s) => s.recv_deadline(deadline),
            Handler::Fifo(s) => s.recv_deadline(deadline),
        }
    }
}

#[derive(Debug)]
struct ZSubscriber {
    subscriber: Handler,
    _session: Session,
    topic: String,
}

fn copy_out(sample: &Sample, buf: &mut [u8]) -> usize {
    let bytes = sample.payload().to_bytes();
    let n = bytes.len().min(buf.len());
    buf[..n].copy_from_slice(&bytes[..n]);
    bytes.len()
}

impl RawSubscriber for ZSubscriber {
    fn try_recv(&mut self, buf: &mut [u8]) -> Result<Option<usize>, BusError> {
        match self.subscriber.try_recv() {
            Ok(Some(s)) => Ok(Some(copy_out(&s, buf))),
            Ok(None) => Ok(None),
            Err(e) => Err(BusError::backend(NAME, &self.topic, "receive", e)),
        }
    }

    fn recv_deadline(
        &mut self,
        buf: &mut [u8],
        deadline: Instant,
    ) -> Result<Option<usize>, BusError> {
        match self.subscriber.recv_deadline(deadline) {
            Ok(Some(s)) => Ok(Some(copy_out(&s, buf))),
            Ok(None) => Ok(None),
            Err(e) => Err(BusError::backend(NAME, &self.topic, "receive", e)),
        }
    }
}
