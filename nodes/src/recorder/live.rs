//! The live view: a Foxglove WebSocket server (protocol `foxglove.sdk.v1`, formerly
//! `foxglove.websocket.v1`) with the recording's channels, each thinned to a rate a browser can
//! draw.
//!
//! It has a Foxglove context of its own, so the recording's channels (every message, into the
//! file) and the live ones (one message per interval, to the viewers) never share a sink. The
//! SDK sends to each viewer through a bounded queue that drops its oldest message when the
//! viewer is slow: a viewer costs the recorder a message copy at most, the loop nothing.

use std::net::SocketAddr;
use std::sync::Arc;
use std::time::{SystemTime, UNIX_EPOCH};

use anyhow::{Context, Result};
use foxglove::Encode;
use sbw_schemas::Topic;

use crate::config::LiveConfig;

/// The server and the context its channels log into.
pub(crate) struct Live {
    context: Arc<foxglove::Context>,
    server: Option<foxglove::WebSocketServerHandle>,
    period_ns: u64,
    addr: SocketAddr,
}

impl std::fmt::Debug for Live {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Live").field("addr", &self.addr).finish()
    }
}

impl Live {
    /// Starts the server of `cfg` for `rig`; says where it listens.
    pub(crate) fn start(cfg: &LiveConfig, rig: &str) -> Result<Self> {
        let context = foxglove::Context::new();
        let server = foxglove::WebSocketServer::new()
            .name(format!("sbw rig {rig}"))
            .context(&context)
            .bind(cfg.addr.ip().to_string(), cfg.addr.port())
            .start_blocking()
            .with_context(|| format!("recorder.live: listening on {}", cfg.addr))?;
        let addr = SocketAddr::new(cfg.addr.ip(), server.port());
        tracing::info!(%addr, rate_hz = cfg.rate_hz, "live view");
        eprintln!(
            "live view: ws://{addr} (Foxglove: Open connection → Foxglove WebSocket; layout deploy/foxglove/sbw.json)"
        );
        Ok(Self {
            context,
            server: Some(server),
            period_ns: cfg.period_ns(),
            addr,
        })
    }

    /// The live channel of `topic`.
    pub(crate) fn channel<T: Encode>(&self, topic: &Topic) -> LiveChannel<T> {
        LiveChannel {
            channel: foxglove::ChannelBuilder::new(topic.as_str())
                .context(&self.context)
                .build::<T>(),
            thin: Thinning::new(self.period_ns),
        }
    }

    /// Closes every viewer's connection and stops the server.
    pub(crate) fn stop(&mut self) {
        if let Some(s) = self.server.take() {
            s.stop().wait_blocking();
        }
    }
}

impl Drop for Live {
    fn drop(&mut self) {
        self.stop();
    }
}

/// One message per `period_ns` of reception time: the first of each interval.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Thinning {
    period_ns: u64,
    next_ns: u64,
}

impl Thinning {
    pub(crate) fn new(period_ns: u64) -> Self {
        Self {
            period_ns,
            next_ns: 0,
        }
    }

    /// Whether a message received at `received_ns` goes out.
    pub(crate) fn admit(&mut self, received_ns: u64) -> bool {
        if received_ns < self.next_ns {
            return false;
        }
        self.next_ns = received_ns.saturating_add(self.period_ns);
        true
    }
}

/// A channel of the live view.
pub(crate) struct LiveChannel<T: Encode> {
    channel: foxglove::Channel<T>,
    thin: Thinning,
}

impl<T: Encode> LiveChannel<T> {
    /// Sends `msg` (received at `received_ns`, CLOCK_MONOTONIC) if its interval has had none
    /// yet, stamped with the wall clock (a viewer's timeline shows the time of day).
    pub(crate) fn offer(&mut self, received_ns: u64, msg: impl FnOnce() -> T) {
        if self.thin.admit(received_ns) && self.channel.has_sinks() {
            let now = SystemTime::now()
                .duration_since(UNIX_EPOCH)
                .map_or(0, |d| d.as_nanos() as u64);
            self.channel.log_with_time(&msg(), now);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thinning_admits_the_first_message_of_each_interval() {
        let mut t = Thinning::new(100);
        let admitted: Vec<u64> = [0, 10, 99, 100, 150, 199, 200, 450, 451]
            .into_iter()
            .filter(|&ns| t.admit(ns))
            .collect();
        assert_eq!(admitted, [0, 100, 200, 450]);
    }

    /// The schema of the recorded form of the message on `signal`.
    fn schema_of(signal: &str) -> foxglove::Schema {
        use super::super::proto;
        let s = match signal {
            "sensor" => proto::SensorSample::get_schema(),
            "command" => proto::ActuatorCommand::get_schema(),
            "reference" => proto::ReferenceSample::get_schema(),
            "telemetry" => proto::ControllerTelemetry::get_schema(),
            "control" => proto::Control::get_schema(),
            s if s.starts_with("status/") => proto::NodeStatus::get_schema(),
            other => panic!("no topic {other}"),
        };
        s.expect("a protobuf schema")
    }

    #[test]
    fn the_shipped_layout_plots_fields_the_recording_has() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../deploy/foxglove/sbw.json");
        let text = std::fs::read_to_string(path).expect("deploy/foxglove/sbw.json");
        let layout: serde_json::Value = serde_json::from_str(&text).expect("valid JSON");
        let mut checked = 0;
        for (panel, cfg) in layout["configById"].as_object().expect("configById") {
            for p in cfg["paths"].as_array().into_iter().flatten() {
                let value = p["value"].as_str().expect("a message path");
                // "sbw/local/<signal>".<field>[<index>]
                let (topic, field) = value[1..].split_once("\".").expect("a quoted topic");
                let signal = topic.strip_prefix("sbw/local/").expect("rig local");
                let field = field.split('[').next().unwrap_or(field);
                let schema = schema_of(signal);
                let desc = super::super::message_descriptor(&schema.name, &schema.data)
                    .expect("the schema decodes");
                assert!(
                    desc.get_field_by_name(field).is_some(),
                    "{panel}: {value}: {} has no field {field}",
                    schema.name
                );
                checked += 1;
            }
        }
        assert!(checked >= 15, "{checked} paths");
    }

    #[test]
    fn thinning_bounds_the_rate_of_a_fast_stream() {
        // 10 kHz for one second at 30 Hz: at most 30 go out.
        let mut t = Thinning::new(LiveConfig::default().period_ns());
        let n = (0..10_000u64).filter(|k| t.admit(k * 100_000)).count();
        assert_eq!(n, 30);
    }
}
