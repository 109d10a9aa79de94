//! The ports of one topic: a publisher with its notifier, a subscriber with its listener.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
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
    pub(super) _node: Arc<Mutex<Node<Iox2Service>>>,
    pub(super) topic: String,
    pub(super) max_len: usize,
    /// Lossless topics: frames given up for a subscriber after `lossless_retry_ms`.
    pub(super) gave_up: Arc<AtomicU64>,
    pub(super) gave_up_seen: u64,
}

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
        if gave_up != self.gave_up_seen {
            self.gave_up_seen = gave_up;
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
    pub(super) _node: Arc<Mutex<Node<Iox2Service>>>,
    pub(super) topic: String,
}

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
                // Events are counted, so a sample sent between receive() and here still wakes us.
                Some(l) => match l.timed_wait(|_| {}, listener_timeout(left)) {
                    // A signal for the process (the launcher's SIGINT/SIGTERM handlers) is not a
                    // bus failure: poll again and let the caller see its deadline or its flag.
                    Ok(_) | Err(ListenerWaitError::InterruptSignal) => {}
                    Err(e) => {
                        return Err(BusError::backend(
                            NAME,
                            &self.topic,
                            "wait",
                            format!("{e:?}"),
                        ));
                    }
                },
                // Created for spinning only: poll gently.
                None => std::thread::sleep(left.min(Duration::from_micros(50))),
            }
        }
    }
}
