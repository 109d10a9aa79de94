//! The ports of one topic: a publisher with its notifier, a subscriber with its listener.
//!
//! **Each port is an island.** The `ipc` service variant shares its internals between a node,
//! the services opened through it and their ports with `Rc` (no lock on the data path), so
//! none of them is `Send`. A port here owns its own node, services and iceoryx2 port, hands
//! no clone of them (nor a sample) out, and so the whole moves between threads as one value:
//! every `Rc` of the island moves with it and none is ever touched from two threads.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use iceoryx2::port::listener::{Listener, ListenerWaitError};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{event, publish_subscribe};

use super::node::{Iox2Service, NAME, listener_timeout};
use crate::error::BusError;
use crate::transport::{RawPublisher, RawSubscriber};

// Field order matters: ports drop before their services, services before the node.
/// One publisher: loans a slice, copies the frame, sends, wakes blocking subscribers.
pub(super) struct IoxPublisher {
    pub(super) publisher: Publisher<Iox2Service, [u8], ()>,
    pub(super) notifier: Notifier<Iox2Service>,
    pub(super) service: publish_subscribe::PortFactory<Iox2Service, [u8], ()>,
    pub(super) events: event::PortFactory<Iox2Service>,
    pub(super) _node: Node<Iox2Service>,
    pub(super) topic: String,
    pub(super) max_len: usize,
    /// Lossless topics: frames given up for a subscriber after `lossless_retry_ms`.
    pub(super) gave_up: Arc<AtomicU64>,
    pub(super) gave_up_seen: u64,
    /// When that was last logged: at most once a second, with the running total.
    pub(super) gave_up_logged: Option<Instant>,
}

// SAFETY: see the module docs: the publisher owns every object of its iceoryx2 node (the node,
// both services, the publisher and the notifier) and lends none of them out (a loaned sample
// is sent or dropped inside `publish`), so moving it moves every `Rc` of the island at once.
#[allow(unsafe_code)]
unsafe impl Send for IoxPublisher {}

impl std::fmt::Debug for IoxPublisher {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("IoxPublisher")
            .field("topic", &self.topic)
            .finish_non_exhaustive()
    }
}

impl RawPublisher for IoxPublisher {
    fn publish(&mut self, frame: &[u8]) -> Result<(), BusError> {
        BusError::check_frame_len(&self.topic, frame.len(), self.max_len)?;
        let sample = self
            .publisher
            .loan_slice_uninit(frame.len())
            .map_err(|e| BusError::backend(NAME, &self.topic, "loan", format!("{e:?}")))?;
        let sample = sample.write_from_slice(frame);
        sample
            .send()
            .map_err(|e| BusError::backend(NAME, &self.topic, "send", format!("{e:?}")))?;
        let gave_up = self.gave_up.load(Ordering::Relaxed);
        if gave_up != self.gave_up_seen
            && self
                .gave_up_logged
                .is_none_or(|t| t.elapsed() >= Duration::from_secs(1))
        {
            self.gave_up_seen = gave_up;
            self.gave_up_logged = Some(Instant::now());
            tracing::warn!(
                topic = %self.topic,
                total = gave_up,
                "iceoryx2: a subscriber's buffer stayed full for lossless_retry_ms; frame dropped for it"
            );
        }
        // Only blocking subscribers own listeners; with none, skip the notifier altogether.
        // A listener created concurrently misses nothing: its owner polls before it first waits.
        if self.events.dynamic_config().number_of_listeners() > 0 {
            self.notifier
                .notify()
                .map_err(|e| BusError::backend(NAME, &self.topic, "notify", format!("{e:?}")))?;
        }
        Ok(())
    }

    fn has_subscribers(&self) -> Result<bool, BusError> {
        Ok(self.service.dynamic_config().number_of_subscribers() > 0)
    }
}

/// One subscriber: polls, or sleeps on its listener when its wait strategy may block.
pub(super) struct IoxSubscriber {
    pub(super) subscriber: Subscriber<Iox2Service, [u8], ()>,
    pub(super) listener: Option<Listener<Iox2Service>>,
    pub(super) _service: publish_subscribe::PortFactory<Iox2Service, [u8], ()>,
    pub(super) _events: event::PortFactory<Iox2Service>,
    pub(super) _node: Node<Iox2Service>,
    pub(super) topic: String,
}

// SAFETY: as for `IoxPublisher`: the subscriber owns its node, services, subscriber and
// listener, and every received sample is copied out and dropped inside `take`.
#[allow(unsafe_code)]
unsafe impl Send for IoxSubscriber {}

impl std::fmt::Debug for IoxSubscriber {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("IoxSubscriber")
            .field("topic", &self.topic)
            .field("listener", &self.listener.is_some())
            .finish_non_exhaustive()
    }
}

impl RawSubscriber for IoxSubscriber {
    fn try_recv(&mut self, buf: &mut [u8]) -> Result<Option<usize>, BusError> {
        self.take(buf)
    }

    fn recv_deadline(
        &mut self,
        buf: &mut [u8],
        deadline: Instant,
    ) -> Result<Option<usize>, BusError> {
        loop {
            if let Some(n) = self.try_recv(buf)? {
                return Ok(Some(n));
            }
            let now = Instant::now();
            if now >= deadline {
                return Ok(None);
            }
            let left = deadline - now;
            match &self.listener {
                Some(l) => {
                    self.settle_listener(l)?;
                    if let Some(n) = self.take(buf)? {
                        return Ok(Some(n));
                    }
                    wait_readable(l, listener_timeout(left)).map_err(|e| {
                        BusError::backend(NAME, &self.topic, "wait", format!("poll: {e}"))
                    })?;
                }
                // Created for spinning only: poll gently.
                None => std::thread::sleep(left.min(Duration::from_micros(50))),
            }
        }
    }
}

impl IoxSubscriber {
    /// The next sample, copied into `buf` (its whole length returned even when `buf` is shorter).
    fn take(&self, buf: &mut [u8]) -> Result<Option<usize>, BusError> {
        match self.subscriber.receive() {
            Ok(Some(sample)) => {
                let p = sample.payload();
                let n = p.len().min(buf.len());
                buf[..n].copy_from_slice(&p[..n]);
                Ok(Some(p.len()))
            }
            Ok(None) => Ok(None),
            Err(e) => Err(BusError::backend(
                NAME,
                &self.topic,
                "receive",
                format!("{e:?}"),
            )),
        }
    }

    /// Takes the listener's pending notifications, so that its socket becomes readable again at
    /// the next one. iceoryx2 sends a notification's datagram only when none is marked pending:
    /// a wait on the bare socket after a drain that crossed a notify (marked, its datagram taken
    /// with the older ones) would sleep through every later sample. The sample of such a notify
    /// is already in the queue: the caller polls once more before it waits.
    fn settle_listener(&self, l: &Listener<Iox2Service>) -> Result<(), BusError> {
        match l.try_wait(|_| {}) {
            // A signal for the process (the launcher's SIGINT/SIGTERM handlers) is not a bus
            // failure: the caller polls again and sees its deadline or its flag.
            Ok(_) | Err(ListenerWaitError::InterruptSignal) => Ok(()),
            Err(e) => Err(BusError::backend(
                NAME,
                &self.topic,
                "wait",
                format!("drain: {e:?}"),
            )),
        }
    }
}

/// Waits until the listener's socket is readable or `timeout` has passed, with `ppoll`'s
/// precision (high-resolution timers). iceoryx2's own timed wait sets `SO_RCVTIMEO`, which the
/// kernel rounds up to whole jiffies (4-10 ms): a realtime loop waiting for a command that did
/// not come overstayed every 1 ms period by milliseconds, and a watchdog acted that much late.
#[allow(unsafe_code)]
fn wait_readable(l: &Listener<Iox2Service>, timeout: Duration) -> std::io::Result<()> {
    use rustix::event::{PollFd, PollFlags, Timespec, poll};
    // SAFETY: the descriptor is the listener's own and stays open while `l` is borrowed here.
    let fd = unsafe { std::os::fd::BorrowedFd::borrow_raw(l.file_descriptor().native_handle()) };
    let mut fds = [PollFd::from_borrowed_fd(fd, PollFlags::IN)];
    let t = Timespec {
        tv_sec: i64::try_from(timeout.as_secs()).unwrap_or(i64::MAX),
        tv_nsec: i64::from(timeout.subsec_nanos()),
    };
    match poll(&mut fds, Some(&t)) {
        Ok(_) | Err(rustix::io::Errno::INTR) => Ok(()),
        Err(e) => Err(e.into()),
    }
}
