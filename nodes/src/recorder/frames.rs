//! What the reader thread hands to the writer: a received message with its header and
//! reception time, or the end-to-end counts so far.

use sbw_schemas::{
    ActuatorCommand, Control, ControllerTelemetry, E2eCounters, Header, NodeStatus,
    ReferenceSample, SensorSample,
};

/// A received message with its header and reception time.
#[derive(Debug, Clone)]
pub(crate) struct Framed<T> {
    pub header: Header,
    pub message: T,
    /// CLOCK_MONOTONIC at reception (the MCAP log time).
    pub received_ns: u64,
}

/// What the reader thread hands to the writer.
// Unboxed on purpose: boxing the large variants would allocate once per frame.
#[allow(clippy::large_enum_variant)]
#[derive(Debug)]
pub(crate) enum Frame {
    Sensor(Framed<SensorSample>),
    Command(Framed<ActuatorCommand>),
    Reference(Framed<ReferenceSample>),
    Telemetry(Framed<ControllerTelemetry>),
    Control(Framed<Control>),
    /// Status of node `.0` (index into `recorder.nodes`).
    Status(usize, Framed<NodeStatus>),
    /// E2E counts of the data and control topics so far, in [`TOPICS`] order.
    Counters([E2eCounters; 5]),
}

/// The data and control topics, in the order of their counters.
pub(crate) const TOPICS: [&str; 5] = ["sensor", "command", "reference", "telemetry", "control"];
