//! iceoryx2 backend (0.10): zero-copy shared memory between processes of one machine.
//!
//! - One iceoryx2 node per transport, created with signal handling *disabled* (sbw's launcher
//!   owns SIGINT/SIGTERM), service variant `ipc_threadsafe` so that ports are `Send`.
//! - Per topic, a publish-subscribe service of payload `[u8]` (one frame per sample) and an
//!   event service of the same name. Publishers loan a slice, copy the frame, send, then
//!   `notify()`; subscribers whose wait strategy may block own a listener and sleep on it.
//!   A subscriber that only spins opens no listener, so publishers make no syscall for it.
//! - Static allocation: publishers allocate `max_message_len`-byte slices up front
//!   (`AllocationStrategy::Static`); a larger frame is an error, never a reallocation.
//! - Subscriber buffers hold `queue_depth` samples with safe overflow (the oldest is dropped).
//! - At start-up the stale resources of dead nodes (killed or crashed processes) are removed
//!   (`Node::try_cleanup_dead_nodes`), so a restarted process can reopen its services.

use std::sync::{Arc, Mutex, OnceLock};
use std::time::{Duration, Instant};

use iceoryx2::port::listener::{Listener, ListenerWaitError};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::builder::event::{EventCreateError, EventOpenError, EventOpenOrCreateError};
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeCreateError, PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
};
use iceoryx2::service::port_factory::{event, publish_subscribe};
use sbw_schemas::Topic;

use crate::config::{OPEN_RETRY, OPEN_TIMEOUT};
use crate::transport::{
    PublisherOptions, RawPublisher, RawSubscriber, SubscriberOptions, Transport,
};
use crate::{BusConfig, BusError, Iceoryx2Config};

/// The iceoryx2 service variant used by sbw.
pub type Iox2Service = ipc_threadsafe::Service;

const NAME: &str = "iceoryx2";

/// iceoryx2 logs errors only unless `IOX2_LOG_LEVEL` says otherwise: its warnings (e.g. while a
/// dead node's service is being reopened) dump whole configurations, and what matters is
/// reported through `tracing` and `BusError` here.
pub(crate) fn init_logging() {
    static ONCE: OnceLock<()> = OnceLock::new();
    ONCE.get_or_init(|| set_log_level_from_env_or(LogLevel::Error));
}

fn service_name(topic: &Topic) -> Result<ServiceName, BusError> {
    ServiceName::new(topic.as_str())
        .map_err(|e| BusError::backend(NAME, topic.as_str(), "service name", format!("{e:?}")))
}

/// Result of a dead-node cleanup.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Cleanup {
    /// Dead nodes whose resources were removed.
    pub cleaned: u64,
    /// Dead nodes that could not be removed (permissions, or another process was at it).
    pub failed: u64,
}

/// The iceoryx2 transport.
#[derive(Debug)]
pub struct Iceoryx2Transport {
    node: Arc<Mutex<Node<Iox2Service>>>,
    config: Iceoryx2Config,
    queue_depth: usize,
    startup_cleanup: Cleanup,
}

fn create_node(config: &Iceoryx2Config) -> Result<Node<Iox2Service>, BusError> {
    init_logging();
    let mut b = NodeBuilder::new().signal_handling_mode(SignalHandlingMode::Disabled);
    if let Some(name) = &config.node_name {
        let n = NodeName::new(name)
            .map_err(|e| BusError::config("iceoryx2.node_name", name, format!("{e:?}")))?;
        b = b.name(&n);
    }
    b.create::<Iox2Service>()
        .map_err(|e| BusError::backend(NAME, "-", "create node", format!("{e:?}")))
}

impl Iceoryx2Transport {
    /// Creates the node and, if configured, removes dead nodes' resources.
    pub fn new(config: &BusConfig) -> Result<Iceoryx2Transport, BusError> {
        let node = create_node(&config.iceoryx2)?;
        let startup_cleanup = if config.iceoryx2.cleanup_dead_nodes {
            let s = node.try_cleanup_dead_nodes();
            let c = Cleanup {
                cleaned: s.cleanups,
                failed: s.failed_cleanups,
            };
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
            node: Arc::new(Mutex::new(node)),
            config: config.iceoryx2.clone(),
            queue_depth: config.queue_depth,
            startup_cleanup,
        })
    }

    /// What the start-up cleanup removed.
    pub fn startup_cleanup(&self) -> Cleanup {
        self.startup_cleanup
    }

    /// Removes the resources of dead nodes now (e.g. after a supervised child was killed).
    pub fn cleanup_dead_nodes(&self) -> Cleanup {
        let s = self.lock_node().try_cleanup_dead_nodes();
        Cleanup {
            cleaned: s.cleanups,
            failed: s.failed_cleanups,
        }
    }

    fn lock_node(&self) -> std::sync::MutexGuard<'_, Node<Iox2Service>> {
        self.node.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn pubsub(
        &self,
        topic: &Topic,
    ) -> Result<publish_subscribe::PortFactory<Iox2Service, [u8], ()>, BusError> {
        let name = service_name(topic)?;
        let node = self.lock_node();
        retry(topic, "open publish-subscribe service", || {
            node.service_builder(&name)
                .publish_subscribe::<[u8]>()
                .max_publishers(self.config.max_publishers)
                .max_subscribers(self.config.max_subscribers)
                .max_nodes(self.config.max_nodes)
                .subscriber_max_buffer_size(self.queue_depth)
                .history_size(0)
                .enable_safe_overflow(true)
                .open_or_create()
                .map_err(|e| (transient_pubsub(&e), format!("{e:?}")))
        })
    }

    fn event(&self, topic: &Topic) -> Result<event::PortFactory<Iox2Service>, BusError> {
        let name = service_name(topic)?;
        let node = self.lock_node();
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
        let service = self.pubsub(topic)?;
        let events = self.event(topic)?;
        let publisher = service
            .publisher_builder()
            .initial_max_slice_len(options.max_message_len)
            .allocation_strategy(AllocationStrategy::Static)
            .create()
            .map_err(|e| {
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
            _node: self.node.clone(),
            topic: topic.as_str().to_owned(),
            max_len: options.max_message_len,
        }))
    }

    fn subscriber(
        &self,
        topic: &Topic,
        options: &SubscriberOptions,
    ) -> Result<Box<dyn RawSubscriber>, BusError> {
        let service = self.pubsub(topic)?;
        let events = self.event(topic)?;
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
            _node: self.node.clone(),
            topic: topic.as_str().to_owned(),
        }))
    }
}

// Field order matters: ports drop before their services, services before the node.
struct IoxPublisher {
    publisher: Publisher<Iox2Service, [u8], ()>,
    notifier: Notifier<Iox2Service>,
    service: publish_subscribe::PortFactory<Iox2Service, [u8], ()>,
    events: event::PortFactory<Iox2Service>,
    _node: Arc<Mutex<Node<Iox2Service>>>,
    topic: String,
    max_len: usize,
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
        if frame.len() > self.max_len {
            return Err(BusError::MessageTooLarge {
                topic: self.topic.clone(),
                len: frame.len(),
                max: self.max_len,
            });
        }
        let sample = self
            .publisher
            .loan_slice_uninit(frame.len())
            .map_err(|e| BusError::backend(NAME, &self.topic, "loan", format!("{e:?}")))?;
        let sample = sample.write_from_slice(frame);
        sample
            .send()
            .map_err(|e| BusError::backend(NAME, &self.topic, "send", format!("{e:?}")))?;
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

struct IoxSubscriber {
    subscriber: Subscriber<Iox2Service, [u8], ()>,
    listener: Option<Listener<Iox2Service>>,
    _service: publish_subscribe::PortFactory<Iox2Service, [u8], ()>,
    _events: event::PortFactory<Iox2Service>,
    _node: Arc<Mutex<Node<Iox2Service>>>,
    topic: String,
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
                Some(l) => match l.timed_wait(|_| {}, left) {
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

/// Removes the resources of dead iceoryx2 nodes of this machine (for supervisors after a child
/// was killed, or tests).
pub fn cleanup_dead_nodes() -> Result<Cleanup, BusError> {
    let node = create_node(&Iceoryx2Config::default())?;
    let s = node.try_cleanup_dead_nodes();
    Ok(Cleanup {
        cleaned: s.cleanups,
        failed: s.failed_cleanups,
    })
}

/// Whether the publish-subscribe service of `topic` exists (any process holds it open, or a
/// dead one left it behind).
pub fn service_exists(topic: &Topic) -> Result<bool, BusError> {
    let name = service_name(topic)?;
    Iox2Service::does_exist(
        &name,
        iceoryx2::config::Config::global_config(),
        MessagingPattern::PublishSubscribe,
    )
    .map_err(|e| BusError::backend(NAME, topic.as_str(), "service details", format!("{e:?}")))
}
