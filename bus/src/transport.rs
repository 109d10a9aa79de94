//! The backend interface: a [`Transport`] creates raw byte publishers and subscribers per topic.
//!
//! Backends (in-process, iceoryx2, Zenoh) implement it; decorators (fault injection, counting,
//! tracing) wrap any `Arc<dyn Transport>` and implement it again, so the typed layer and the nodes
//! never know what is underneath.

use std::fmt::Debug;
use std::time::Instant;

use sbw_schemas::Topic;

use crate::config::WaitStrategy;
use crate::error::BusError;

/// Options of a raw publisher.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PublisherOptions {
    /// Largest frame that will be published (iceoryx2 allocates slices of this size).
    pub max_message_len: usize,
    /// Control-path topic: highest priority, no batching (Zenoh `RealTime` + express).
    pub control_path: bool,
    /// Never wait for a slow subscriber: a frame that does not fit is dropped for it (Zenoh
    /// `Drop` congestion control; no iceoryx2 backpressure retry). Set on every publisher of a
    /// realtime node ([`crate::BusConfig::realtime`]).
    pub never_block: bool,
}

/// Options of a raw subscriber.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SubscriberOptions {
    /// Largest frame expected; larger ones are reported with their full length and truncated.
    pub max_message_len: usize,
    /// Frames buffered; the oldest is dropped beyond it.
    pub queue_depth: usize,
    /// How the owner will wait: [`WaitStrategy::Spin`] lets a backend skip its wake-up machinery.
    pub wait: WaitStrategy,
    /// Keep every frame: a full queue holds the delivery instead of dropping the oldest frame
    /// (Zenoh: a FIFO handler; iceoryx2: `iceoryx2.lossless` decides, per service).
    pub lossless: bool,
}

/// A factory of raw ports. One per process and backend, shared as `Arc<dyn Transport>`.
pub trait Transport: Send + Sync + Debug {
    /// Backend name (`inproc`, `iceoryx2`, `zenoh`, or a decorator's name).
    fn name(&self) -> &'static str;
    /// A publisher of frames on `topic`.
    fn publisher(
        &self,
        topic: &Topic,
        options: &PublisherOptions,
    ) -> Result<Box<dyn RawPublisher>, BusError>;
    /// A subscriber of frames on `topic`.
    fn subscriber(
        &self,
        topic: &Topic,
        options: &SubscriberOptions,
    ) -> Result<Box<dyn RawSubscriber>, BusError>;
}

/// Publishes opaque frames on one topic.
pub trait RawPublisher: Send + Debug {
    /// Sends one frame to every current subscriber. Must not allocate in the steady state
    /// (Zenoh excepted: its `put` copies into a buffer of its own).
    fn publish(&mut self, frame: &[u8]) -> Result<(), BusError>;
    /// Whether at least one subscriber is connected (Zenoh: matching subscriber known).
    fn has_subscribers(&self) -> Result<bool, BusError>;
}

/// Receives opaque frames of one topic, in publication order per publisher.
pub trait RawSubscriber: Send + Debug {
    /// Copies the next frame into `buf` and returns its length, or `None` if there is none now.
    /// A frame longer than `buf` is truncated to `buf.len()` and its full length returned.
    fn try_recv(&mut self, buf: &mut [u8]) -> Result<Option<usize>, BusError>;
    /// Like [`RawSubscriber::try_recv`], but sleeps until a frame arrives or `deadline` passes.
    fn recv_deadline(
        &mut self,
        buf: &mut [u8],
        deadline: Instant,
    ) -> Result<Option<usize>, BusError>;
}

/// Polls of a spinning receiver between two looks at the clock.
const POLLS_PER_CLOCK: u32 = 16;

/// Receives the next frame with `wait`, until `deadline`. Used by the typed subscriber and
/// available to raw users (recorders, bridges).
pub fn recv_with(
    sub: &mut dyn RawSubscriber,
    buf: &mut [u8],
    wait: WaitStrategy,
    deadline: Instant,
) -> Result<Option<usize>, BusError> {
    match wait {
        WaitStrategy::Block => sub.recv_deadline(buf, deadline),
        // The clock is read once per `POLLS_PER_CLOCK` polls: a read costs as much as a poll,
        // and the deadline only needs microseconds.
        WaitStrategy::Spin => loop {
            for _ in 0..POLLS_PER_CLOCK {
                if let Some(n) = sub.try_recv(buf)? {
                    return Ok(Some(n));
                }
                std::hint::spin_loop();
            }
            if Instant::now() >= deadline {
                return sub.try_recv(buf);
            }
        },
        WaitStrategy::SpinThenBlock { spins } => {
            for _ in 0..spins {
                if let Some(n) = sub.try_recv(buf)? {
                    return Ok(Some(n));
                }
                std::hint::spin_loop();
            }
            if Instant::now() >= deadline {
                return sub.try_recv(buf);
            }
            sub.recv_deadline(buf, deadline)
        }
    }
}

/// The process's `CLOCK_MONOTONIC` in nanoseconds (the header's `mono_time_ns`), comparable
/// between processes of one machine.
pub fn monotonic_ns() -> u64 {
    let t = rustix::time::clock_gettime(rustix::time::ClockId::Monotonic);
    (t.tv_sec as u64)
        .saturating_mul(1_000_000_000)
        .saturating_add(t.tv_nsec as u64)
}
