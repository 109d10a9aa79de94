//! The recording's file format: every topic one MCAP channel with message encoding `json` and
//! one JSON Schema per message type, each message the wire message's fields plus a `header`
//! object; one CSV per topic beside it; a metadata record `sbw` with the rig, the controller,
//! the transport and the scenario file's text. Read back by `sbw report` and `sbw faults`.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use sbw_schemas::{
    ActuatorCommand, Control, ControllerTelemetry, Header, Message, NodeStatus, ReferenceSample,
    SensorSample, THETA_CAPACITY,
};
use serde::{Deserialize, Serialize};

/// The header fields in every recorded JSON message.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct HeaderJson {
    /// Source node id.
    pub source: u32,
    /// Sequence counter.
    pub sequence: u32,
    /// Simulation time (ns).
    pub sim_time_ns: u64,
    /// Publisher's monotonic time (ns).
    pub mono_time_ns: u64,
}

impl From<&Header> for HeaderJson {
    fn from(h: &Header) -> Self {
        Self {
            source: h.source,
            sequence: h.sequence,
            sim_time_ns: h.sim_time_ns,
            mono_time_ns: h.mono_time_ns,
        }
    }
}

/// One recorded message: `{"header": {...}, <fields of the message>}`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Envelope<T> {
    /// The frame header.
    pub header: HeaderJson,
    /// The message.
    #[serde(flatten)]
    pub message: T,
}

const HEADER_SCHEMA: &str = r#""header":{"type":"object","properties":{"source":{"type":"integer"},"sequence":{"type":"integer"},"sim_time_ns":{"type":"integer"},"mono_time_ns":{"type":"integer"}}}"#;

/// What the recorder needs to know of each message type.
pub trait Recordable: Message + Serialize {
    /// Schema name (`sbw.SensorSample`).
    const SCHEMA_NAME: &'static str;
    /// JSON Schema properties of the message's own fields (without braces).
    const PROPERTIES: &'static str;
    /// CSV columns after `sequence,sim_time_s,mono_time_ns`.
    const CSV_COLUMNS: &'static str;
    /// Appends the CSV cells after the header columns (each preceded by a comma).
    fn csv_cells(&self, out: &mut String);

    /// The full JSON Schema.
    fn json_schema() -> String {
        format!(
            r#"{{"$schema":"https://json-schema.org/draft/2020-12/schema","title":"{}","type":"object","properties":{{{HEADER_SCHEMA},{}}}}}"#,
            Self::SCHEMA_NAME,
            Self::PROPERTIES
        )
    }
}

fn cells(out: &mut String, values: &[f64]) {
    for v in values {
        let _ = write!(out, ",{v}");
    }
}

impl Recordable for SensorSample {
    const SCHEMA_NAME: &'static str = "sbw.SensorSample";
    const PROPERTIES: &'static str = r#""steering_angle":{"type":"number"},"motor_angle":{"type":["number","null"]},"motor_velocity":{"type":["number","null"]},"status":{"enum":["Ok","Degraded","Fault"]},"friction_torque":{"type":["number","null"]}"#;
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
    const SCHEMA_NAME: &'static str = "sbw.ActuatorCommand";
    const PROPERTIES: &'static str = r#""torque":{"type":"number"},"mode":{"enum":["Run","SafeStop","Disable"]},"answers":{"type":"integer"}"#;
    const CSV_COLUMNS: &'static str = "torque,mode,answers";
    fn csv_cells(&self, out: &mut String) {
        let _ = write!(out, ",{},{:?},{}", self.torque, self.mode, self.answers);
    }
}

impl Recordable for ReferenceSample {
    const SCHEMA_NAME: &'static str = "sbw.ReferenceSample";
    const PROPERTIES: &'static str = r#""delta_d":{"type":"number"},"delta_d_dot":{"type":"number"},"delta_d_ddot":{"type":"number"}"#;
    const CSV_COLUMNS: &'static str = "delta_d,delta_d_dot,delta_d_ddot";
    fn csv_cells(&self, out: &mut String) {
        cells(out, &[self.delta_d, self.delta_d_dot, self.delta_d_ddot]);
    }
}

impl Recordable for ControllerTelemetry {
    const SCHEMA_NAME: &'static str = "sbw.ControllerTelemetry";
    const PROPERTIES: &'static str = r#""answers":{"type":"integer"},"e":{"type":["number","null"]},"y_tilde":{"type":["number","null"]},"e_hat":{"type":"array","items":{"type":["number","null"]}},"tau_c":{"type":["number","null"]},"tau_r":{"type":["number","null"]},"tau_sm":{"type":["number","null"]},"theta":{"type":"array","items":{"type":["number","null"]}},"zeta":{"type":["number","null"]},"varpi_hat":{"type":["number","null"]},"sigma":{"type":["number","null"]},"compute_time_ns":{"type":"integer"}"#;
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
    const SCHEMA_NAME: &'static str = "sbw.Control";
    const PROPERTIES: &'static str = r#""command":{"enum":["Start","Stop","Enable","Disable","EStop"]},"target":{"type":["integer","null"]}"#;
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
    const SCHEMA_NAME: &'static str = "sbw.NodeStatus";
    const PROPERTIES: &'static str = r#""role":{"enum":["Plant","Controller","Recorder","Bridge","Launcher","Other"]},"state":{"enum":["Starting","Ready","Running","Degraded","SafeState","Stopping","Stopped","Fault"]},"heartbeat":{"type":"integer"},"uptime_ms":{"type":"integer"},"published":{"type":"integer"},"e2e":{"type":"object","properties":{"ok":{"type":"integer"},"repeated":{"type":"integer"},"wrong_sequence":{"type":"integer"},"corrupt":{"type":"integer"},"stale":{"type":"integer"},"wrong_version":{"type":"integer"},"lost":{"type":"integer"},"foreign":{"type":"integer"}}},"deadline_misses":{"type":"integer"},"late":{"type":"integer"},"timeouts":{"type":"integer"},"interventions":{"type":"object","properties":{"torque_limited":{"type":"integer"},"slew_limited":{"type":"integer"},"soft_limit_blocked":{"type":"integer"},"no_angle":{"type":"integer"},"watchdog_zero":{"type":"integer"},"watchdog_disable":{"type":"integer"},"estops":{"type":"integer"},"drive_faults":{"type":"integer"},"enable_refused":{"type":"integer"},"rejected_non_finite":{"type":"integer"},"rejected_stale":{"type":"integer"},"ignored_not_armed":{"type":"integer"},"controller_safe_requests":{"type":"integer"}}}"#;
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

/// Runs the recorder until Control::Stop (then drains for `linger_ms`) or a signal.
///
/// Two threads: a **reader** that only moves frames from the bus into a bounded in-memory queue
/// of `recorder.buffer` frames (cheap: it keeps up with any loop rate, so subscriber buffers
/// do not overflow while the writer compresses a chunk), and the **writer** (this thread:
/// JSON, MCAP, CSV). When the queue is full the reader waits; on `iceoryx2.lossless` topics
#[cfg(test)]
mod tests {
    use super::*;
    use sbw_schemas::Theta;

    fn check<T: Recordable + for<'de> Deserialize<'de> + PartialEq>(msg: T) {
        let schema: serde_json::Value =
            serde_json::from_str(&T::json_schema()).expect("schema is JSON");
        let props = schema["properties"].as_object().expect("properties");
        let env = Envelope {
            header: HeaderJson {
                source: 1,
                sequence: 7,
                sim_time_ns: 100,
                mono_time_ns: 5,
            },
            message: msg.clone(),
        };
        let text = serde_json::to_string(&env).unwrap();
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        // Every field written is described by the schema, and the message reads back exactly.
        for k in v.as_object().unwrap().keys() {
            assert!(
                props.contains_key(k),
                "{}: field {k} not in the schema",
                T::SCHEMA_NAME
            );
        }
        let back: Envelope<T> = serde_json::from_str(&text).unwrap();
        assert_eq!(back.message, msg);
        assert_eq!(back.header.sequence, 7);
        let mut line = String::new();
        msg.csv_cells(&mut line);
        assert_eq!(
            line.matches(',').count(),
            T::CSV_COLUMNS.split(',').count(),
            "{}",
            T::SCHEMA_NAME
        );
    }

    #[test]
    fn schemas_describe_the_json_and_values_round_trip() {
        check(SensorSample {
            steering_angle: 0.1 + 0.2,
            motor_angle: Some(1.0 / 3.0),
            ..SensorSample::default()
        });
        check(ActuatorCommand {
            torque: -123.456_789_012_345_67,
            answers: 42,
            ..ActuatorCommand::default()
        });
        check(ReferenceSample {
            delta_d: 0.3,
            delta_d_dot: 1e-300,
            delta_d_ddot: -5e300,
        });
        check(ControllerTelemetry {
            theta: Theta::from_slice(&[-420.0, -280.0, 0.0, 280.0, 420.0]).unwrap(),
            e: f64::MIN_POSITIVE,
            ..ControllerTelemetry::default()
        });
        check(Control::default());
        check(NodeStatus::default());
    }

    #[test]
    fn csv_names_follow_the_recording() {
        assert_eq!(
            csv_path(Path::new("/x/run.mcap"), "sensor"),
            PathBuf::from("/x/run-sensor.csv")
        );
    }
}
