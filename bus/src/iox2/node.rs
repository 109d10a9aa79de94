//! The process's side of iceoryx2: the service variant, its logging, nodes, and the resources
//! dead nodes left behind.

use std::sync::OnceLock;

use iceoryx2::prelude::*;
use sbw_schemas::Topic;

use crate::config::Iceoryx2Config;
use crate::error::BusError;

/// The iceoryx2 service variant used by sbw: single-threaded ports, each port an island of its
/// own node (see the ports module).
pub type Iox2Service = ipc::Service;

/// The backend's name in errors.
pub(super) const NAME: &str = "iceoryx2";

/// A wait of `d`, at least 1 µs. iceoryx2's own timed wait puts its timeout into `SO_RCVTIMEO`
/// in whole microseconds, and a zero `timeval` there means "no timeout": a wait of less than
/// 1 µs blocked until the next event, for ever if its publisher died (a realtime plant froze
/// that way when its controller was killed). The receivers' `ppoll` takes it as is.
pub(crate) fn listener_timeout(d: std::time::Duration) -> std::time::Duration {
    d.max(std::time::Duration::from_micros(1))
}

/// iceoryx2 logs errors only unless `IOX2_LOG_LEVEL` says otherwise: its warnings (e.g. while a
/// dead node's service is being reopened) dump whole configurations, and what matters is
/// reported through `tracing` and `BusError` here.
pub(crate) fn init_logging() {
    static ONCE: OnceLock<()> = OnceLock::new();
    ONCE.get_or_init(|| set_log_level_from_env_or(LogLevel::Error));
}

/// The service name of a topic (its name as is).
pub(super) fn service_name(topic: &Topic) -> Result<ServiceName, BusError> {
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

/// A node with signal handling disabled (the launcher owns SIGINT/SIGTERM).
pub(super) fn create_node(config: &Iceoryx2Config) -> Result<Node<Iox2Service>, BusError> {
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

/// Removes the resources of dead iceoryx2 nodes of this machine (for supervisors after a child
/// was killed, or tests).
pub fn cleanup_dead_nodes() -> Result<Cleanup, BusError> {
    Ok(cleanup_with(&create_node(&Iceoryx2Config::default())?))
}

/// Removes the resources of dead nodes through `node`.
pub(super) fn cleanup_with(node: &Node<Iox2Service>) -> Cleanup {
    let s = node.try_cleanup_dead_nodes();
    Cleanup {
        cleaned: s.cleanups,
        failed: s.failed_cleanups,
    }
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
