//! The recording's file format: every topic one MCAP channel of protobuf messages (the
//! Foxglove SDK writes them, each channel with its schema; [`super::proto`] has the
//! messages; the loop's topics as column batches, [`super::columns`]), zstd-compressed chunks, and a metadata record `sbw` with the rig, the controller,
//! the transport and the scenario file's text; one CSV per topic beside it when asked for.
//! Read back by `sbw report` and `sbw faults` ([`super::decode`]).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use sbw_schemas::{
    ActuatorCommand, Control, ControllerTelemetry, NodeStatus, ReferenceSample, SensorSample,
    THETA_CAPACITY,
};
use serde::{Deserialize, Serialize};

use super::proto::Record;
pub use super::proto::RecordHeader;

/// One recorded message as read back: `{header, <fields of the message>}`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Envelope<T> {
    /// The frame header.
    pub header: RecordHeader,
    /// The message.
    #[serde(flatten)]
    pub message: T,
}

/// What the recorder needs to know of each message type.
pub trait Recordable: Record {
    /// CSV columns after `sequence,source,sim_time_s,mono_time_ns`.
    const CSV_COLUMNS: &'static str;
    /// Appends the CSV cells after the header columns (each preceded by a comma).
    fn csv_cells(&self, out: &mut String);
}

/// The CSV header line of `T`'s file.
pub fn csv_header<T: Recordable>() -> String {
    format!("sequence,source,sim_time_s,mono_time_ns,{}", T::CSV_COLUMNS)
}

/// One CSV line (with its newline) of `msg` under `header` into `out`, after what is there.
pub fn csv_line<T: Recordable>(header: &RecordHeader, msg: &T, out: &mut String) {
    let _ = write!(
        out,
        "{},{},{},{}",
        header.sequence,
        header.source,
        header.sim_time_ns as f64 * 1e-9,
        header.mono_time_ns
    );
    msg.csv_cells(out);
    out.push('\n');
}

fn cells(out: &mut String, values: &[f64]) {
    for v in values {
        let _ = write!(out, ",{v}");
    }
}

impl Recordable for SensorSample {
    const CSV_COLUMNS: &'static str =
        "steering_angle,motor_angle,motor_velocity,status,friction_torque";
    fn csv_cells(&self, out: &mut String) {
        let opt = |v: Option<f64>| v.map_or(String::new(), |v| v.to_string());
        let _ = write!(
            out,
            ",{},{},{},{:?},{}",
            self.steering_angle,
            opt(self.motor_angle),
            opt(self.motor_velocity),
            self.status,
            opt(self.friction_torque)
        );
    }
}

impl Recordable for ActuatorCommand {
    const CSV_COLUMNS: &'static str = "torque,mode,answers";
    fn csv_cells(&self, out: &mut String) {
        let _ = write!(out, ",{},{:?},{}", self.torque, self.mode, self.answers);
    }
}

impl Recordable for ReferenceSample {
    const CSV_COLUMNS: &'static str = "delta_d,delta_d_dot,delta_d_ddot";
    fn csv_cells(&self, out: &mut String) {
        cells(out, &[self.delta_d, self.delta_d_dot, self.delta_d_ddot]);
    }
}

impl Recordable for ControllerTelemetry {
    const CSV_COLUMNS: &'static str = "answers,e,y_tilde,e_hat1,e_hat2,tau_c,tau_r,tau_sm,zeta,varpi_hat,sigma,compute_time_ns,theta_1,theta_2,theta_3,theta_4,theta_5,theta_6,theta_7,theta_8,theta_9,theta_10,theta_11,theta_12,theta_13,theta_14,theta_15,theta_16";
    fn csv_cells(&self, out: &mut String) {
        let _ = write!(out, ",{}", self.answers);
        cells(
            out,
            &[
                self.e,
                self.y_tilde,
                self.e_hat[0],
                self.e_hat[1],
                self.tau_c,
                self.tau_r,
                self.tau_sm,
                self.zeta,
                self.varpi_hat,
                self.sigma,
            ],
        );
        let _ = write!(out, ",{}", self.compute_time_ns);
        let th = self.theta.as_slice();
        for i in 0..THETA_CAPACITY {
            match th.get(i) {
                Some(v) => {
                    let _ = write!(out, ",{v}");
                }
                None => out.push(','),
            }
        }
    }
}

impl Recordable for Control {
    const CSV_COLUMNS: &'static str = "command,target";
    fn csv_cells(&self, out: &mut String) {
        let _ = write!(
            out,
            ",{:?},{}",
            self.command,
            self.target.map_or(String::new(), |t| t.to_string())
        );
    }
}

impl Recordable for NodeStatus {
    const CSV_COLUMNS: &'static str = "role,state,heartbeat,uptime_ms,published,e2e_ok,e2e_rejected,e2e_lost,deadline_misses,late,timeouts,interventions";
    fn csv_cells(&self, out: &mut String) {
        let _ = write!(
            out,
            ",{:?},{:?},{},{},{},{},{},{},{},{},{},{}",
            self.role,
            self.state,
            self.heartbeat,
            self.uptime_ms,
            self.published,
            self.e2e.ok,
            self.e2e.rejected(),
            self.e2e.lost,
            self.deadline_misses,
            self.late,
            self.timeouts,
            self.interventions.total()
        );
    }
}

/// The CSV file of `signal` next to `mcap`: `<stem>-<signal>.csv`.
pub fn csv_path(mcap: &Path, signal: &str) -> PathBuf {
    let stem = mcap
        .file_stem()
        .map_or_else(|| "recording".into(), |s| s.to_string_lossy().into_owned());
    mcap.with_file_name(format!("{stem}-{signal}.csv"))
}

/// What a recording holds and what it lost, per topic (the recorder's `report` file, the
/// `recording` object of `sbw run --json`).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct RecordingSummary {
    /// The MCAP file.
    pub file: PathBuf,
    /// The recorder closed the file normally (it did not fail).
    pub complete: bool,
    /// Per topic (sensor, command, reference, telemetry, control).
    pub topics: std::collections::BTreeMap<String, TopicSummary>,
}

/// One topic of a [`RecordingSummary`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct TopicSummary {
    /// Frames written.
    pub written: u64,
    /// Frames received and left out on purpose (`recorder.telemetry_every`): not a loss.
    #[serde(default)]
    pub thinned: u64,
    /// Frames missing between written ones (sequence gaps): lost on the way. In the `recording`
    /// object of `sbw run --json` the sensor topic's count also holds the samples the rig side
    /// published that never arrived at all (a tail still queued when the publisher ended).
    pub lost: u64,
    /// Frames refused by the end-to-end checks (damaged, repeated, out of order, stale).
    pub rejected: u64,
    /// Frames of a source the loop's nodes do not admit (a second publisher), not recorded.
    pub foreign: u64,
}

impl RecordingSummary {
    /// Frames lost on every topic together.
    pub fn lost(&self) -> u64 {
        self.topics.values().map(|t| t.lost).sum()
    }

    /// "N frames lost (sensor a, command b)": one line for a person.
    pub fn loss_line(&self) -> String {
        let parts: Vec<String> = self
            .topics
            .iter()
            .filter(|(_, t)| t.lost > 0)
            .map(|(n, t)| format!("{n} {}", t.lost))
            .collect();
        format!(
            "{} frames lost on the bus before they reached the recorder ({}): a full queue of a \
             realtime publisher or a subscriber buffer overflow",
            self.lost(),
            parts.join(", ")
        )
    }
}

/// Key of the metadata record.
pub const METADATA_NAME: &str = "sbw";

/// Why a recording's `sbw` metadata record could not be read.
#[derive(Debug, thiserror::Error)]
pub enum MetadataError {
    /// The bytes are not an MCAP file, or its summary is damaged.
    #[error("not an MCAP file: {0}")]
    NotMcap(#[from] mcap::McapError),
    /// The file has no summary section.
    #[error("no summary section (was the recording finished?)")]
    NoSummary,
    /// The summary indexes no `sbw` record.
    #[error("no `{METADATA_NAME}` metadata record: not written by `sbw node recorder`")]
    NoRecord,
}

/// The `sbw` metadata record of a recording: rig, controller, transport, scenario_name,
/// scenario_toml, batch, telemetry_every.
pub fn read_metadata(
    bytes: &[u8],
) -> Result<std::collections::BTreeMap<String, String>, MetadataError> {
    let summary = mcap::Summary::read(bytes)?.ok_or(MetadataError::NoSummary)?;
    for idx in &summary.metadata_indexes {
        let m = mcap::read::metadata(bytes, idx)?;
        if m.name == METADATA_NAME {
            return Ok(m.metadata);
        }
    }
    Err(MetadataError::NoRecord)
}

#[cfg(test)]
mod tests {
    use std::io::Cursor;

    use super::*;
    use crate::recorder::decode::Decoder;
    use sbw_schemas::{
        CommandMode, ControlCommand, E2eCounters, NodeRole, NodeState, SensorStatus, Theta,
    };
    use serde::de::DeserializeOwned;

    const HEADER: RecordHeader = RecordHeader {
        source: 1,
        sequence: 7,
        sim_time_ns: 100,
        mono_time_ns: 5,
    };

    /// `msg` written by the Foxglove SDK into an in-memory MCAP file and read back.
    fn round_trip<T: Recordable + DeserializeOwned>(msg: &T) -> Envelope<T> {
        let ctx = foxglove::Context::new();
        let file = foxglove::McapWriter::new()
            .context(&ctx)
            .create(Cursor::new(Vec::new()))
            .unwrap();
        let channel = foxglove::ChannelBuilder::new("/sbw/t")
            .context(&ctx)
            .build::<T::Recorded>();
        channel.log(&msg.record(HEADER));
        let bytes = file.close().unwrap().into_inner();
        let m = mcap::MessageStream::new(&bytes)
            .unwrap()
            .next()
            .unwrap()
            .unwrap();
        Decoder::new().decode(&m).unwrap()
    }

    fn check<T: Recordable + DeserializeOwned + PartialEq>(msg: T) {
        let back = round_trip(&msg);
        assert_eq!(back.header, HEADER);
        assert_eq!(back.message, msg);
        let mut line = String::new();
        msg.csv_cells(&mut line);
        assert_eq!(
            line.matches(',').count(),
            T::CSV_COLUMNS.split(',').count(),
            "{msg:?}"
        );
    }

    #[test]
    fn every_message_reads_back_exactly_through_its_schema() {
        check(SensorSample {
            steering_angle: 0.1 + 0.2,
            motor_angle: Some(1.0 / 3.0),
            motor_velocity: None,
            status: SensorStatus::Degraded,
            friction_torque: Some(-2.5),
        });
        check(SensorSample::default());
        check(ActuatorCommand {
            torque: -123.456_789_012_345_67,
            mode: CommandMode::SafeStop,
            answers: 42,
        });
        check(ReferenceSample {
            delta_d: 0.3,
            delta_d_dot: 1e-300,
            delta_d_ddot: -5e300,
        });
        check(ControllerTelemetry {
            answers: 9,
            theta: Theta::from_slice(&[-420.0, -280.0, 0.0, 280.0, 420.0]).unwrap(),
            e: f64::MIN_POSITIVE,
            e_hat: [1.5, -2.5],
            compute_time_ns: 77,
            ..ControllerTelemetry::default()
        });
        check(Control {
            command: ControlCommand::EStop,
            target: Some(3),
        });
        check(Control::default());
        check(NodeStatus {
            role: NodeRole::Bridge,
            state: NodeState::SafeState,
            uptime_ms: u64::MAX,
            e2e: E2eCounters {
                foreign: 4,
                lost: 2,
                ..E2eCounters::default()
            },
            ..NodeStatus::default()
        });
    }

    #[test]
    fn non_finite_values_are_recorded_as_they_are() {
        let t = ControllerTelemetry {
            e: f64::NAN,
            tau_c: f64::NEG_INFINITY,
            ..ControllerTelemetry::default()
        };
        let back = round_trip(&t).message;
        assert!(back.e.is_nan());
        assert_eq!(back.tau_c, f64::NEG_INFINITY);
    }

    #[test]
    fn csv_names_follow_the_recording() {
        assert_eq!(
            csv_path(Path::new("/x/run.mcap"), "sensor"),
            PathBuf::from("/x/run-sensor.csv")
        );
    }
}
