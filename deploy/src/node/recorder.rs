//! The recorder node: every topic of a rig into one MCAP file (the `mcap` crate), plus one CSV
//! per topic.
//!
//! **Encoding choice.** Each topic is one MCAP channel with message encoding `json` and one
//! schema (encoding `jsonschema`) per message type. Foxglove (and `mcap cat --json`) decode
//! and plot JSON channels with no plug-in, which is the point of a recording an engineer
//! opens; postcard bytes would need a custom decoder there. The price is size and CPU, so the
//! chunks are zstd-compressed (`recorder.compress`). Numbers are written with serde_json's
//! shortest round-trip formatting, so every finite f64 reads back bit for bit (`sbw report`
//! recomputes the metrics from a recording exactly); non-finite values become `null`.
//!
//! Each JSON message is the wire message's fields plus a `header` object: `source`,
//! `sequence`, `sim_time_ns`, `mono_time_ns` of the sbw frame. The MCAP `log_time` is the
//! recorder's CLOCK_MONOTONIC at reception, `publish_time` the header's `mono_time_ns`, and the
//! MCAP `sequence` the header's sequence counter. A metadata record `sbw` holds the rig, the
//! controller, the transport and the scenario file's text (what `sbw report` needs).
//!
//! Only frames that pass the end-to-end checks are written; the others are counted (NodeStatus
//! and the log at the end).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use sbw_bus::{Bus, Subscriber, monotonic_ns};
use sbw_schemas::{
    ActuatorCommand, Control, ControlCommand, ControllerTelemetry, E2eCounters, Header, Message,
    NodeState, NodeStatus, ReferenceSample, SensorSample, Signal, THETA_CAPACITY, Topic,
};
use serde::{Deserialize, Serialize};

use super::{NodeConfig, StatusReporter, StopFlag};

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
    const PROPERTIES: &'static str = r#""steering_angle":{"type":"number"},"motor_angle":{"type":["number","null"]},"motor_velocity":{"type":["number","null"]},"status":{"enum":["Ok","Degraded","Fault"]}"#;
    const CSV_COLUMNS: &'static str = "steering_angle,motor_angle,motor_velocity,status";
    fn csv_cells(&self, out: &mut String) {
        let opt = |v: Option<f64>| v.map_or(String::new(), |v| v.to_string());
        let _ = write!(
            out,
            ",{},{},{},{:?}",
            self.steering_angle,
            opt(self.motor_angle),
            opt(self.motor_velocity),
            self.status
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
    const PROPERTIES: &'static str = r#""role":{"enum":["Plant","Controller","Recorder","Bridge","Launcher","Other"]},"state":{"enum":["Starting","Ready","Running","Degraded","SafeState","Stopping","Stopped","Fault"]},"heartbeat":{"type":"integer"},"uptime_ms":{"type":"integer"},"published":{"type":"integer"},"e2e":{"type":"object","properties":{"ok":{"type":"integer"},"repeated":{"type":"integer"},"wrong_sequence":{"type":"integer"},"corrupt":{"type":"integer"},"stale":{"type":"integer"},"wrong_version":{"type":"integer"},"lost":{"type":"integer"}}},"deadline_misses":{"type":"integer"},"late":{"type":"integer"}"#;
    const CSV_COLUMNS: &'static str = "role,state,heartbeat,uptime_ms,published,e2e_ok,e2e_rejected,e2e_lost,deadline_misses,late";
    fn csv_cells(&self, out: &mut String) {
        let _ = write!(
            out,
            ",{:?},{:?},{},{},{},{},{},{},{},{}",
            self.role,
            self.state,
            self.heartbeat,
            self.uptime_ms,
            self.published,
            self.e2e.ok,
            self.e2e.rejected(),
            self.e2e.lost,
            self.deadline_misses,
            self.late
        );
    }
}

/// One subscribed topic and where it goes.
#[derive(Debug)]
struct Channel<T: Recordable> {
    sub: Subscriber<T>,
    channel_id: u16,
    csv: Option<BufWriter<File>>,
    recorded: u64,
    last: Option<T>,
}

/// Buffers reused for every message (no allocation once warm).
#[derive(Debug, Default)]
struct Scratch {
    json: Vec<u8>,
    line: String,
}

impl<T: Recordable> Channel<T> {
    fn open(
        bus: &Bus,
        writer: &mut mcap::Writer<BufWriter<File>>,
        topic: &Topic,
        csv_path: Option<PathBuf>,
    ) -> Result<Self> {
        let sub = bus.subscriber::<T>(topic)?;
        let schema =
            writer.add_schema(T::SCHEMA_NAME, "jsonschema", T::json_schema().as_bytes())?;
        let channel_id = writer.add_channel(schema, topic.as_str(), "json", &BTreeMap::new())?;
        let csv = match csv_path {
            Some(p) => {
                let mut w = BufWriter::new(
                    File::create(&p).with_context(|| format!("creating {}", p.display()))?,
                );
                writeln!(
                    w,
                    "sequence,source,sim_time_s,mono_time_ns,{}",
                    T::CSV_COLUMNS
                )?;
                Some(w)
            }
            None => None,
        };
        Ok(Self {
            sub,
            channel_id,
            csv,
            recorded: 0,
            last: None,
        })
    }

    /// Writes every frame available now; returns how many frames were read.
    fn drain(
        &mut self,
        writer: &mut mcap::Writer<BufWriter<File>>,
        s: &mut Scratch,
    ) -> Result<u64> {
        let mut n = 0;
        while let Some(c) = self.sub.try_recv_checked()? {
            n += 1;
            if let Some((header, message)) = c.ok() {
                self.write(writer, s, &header, message)?;
            }
        }
        Ok(n)
    }

    fn write(
        &mut self,
        writer: &mut mcap::Writer<BufWriter<File>>,
        s: &mut Scratch,
        header: &Header,
        message: T,
    ) -> Result<()> {
        let env = Envelope {
            header: HeaderJson::from(header),
            message,
        };
        s.json.clear();
        serde_json::to_writer(&mut s.json, &env)?;
        writer.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: self.channel_id,
                sequence: header.sequence,
                log_time: monotonic_ns(),
                publish_time: header.mono_time_ns,
            },
            &s.json,
        )?;
        if let Some(csv) = &mut self.csv {
            s.line.clear();
            let _ = write!(
                s.line,
                "{},{},{},{}",
                header.sequence,
                header.source,
                header.sim_time_ns as f64 * 1e-9,
                header.mono_time_ns
            );
            env.message.csv_cells(&mut s.line);
            s.line.push('\n');
            csv.write_all(s.line.as_bytes())?;
        }
        self.recorded += 1;
        self.last = Some(env.message);
        Ok(())
    }

    fn finish(&mut self) -> Result<()> {
        if let Some(csv) = &mut self.csv {
            csv.flush()?;
        }
        Ok(())
    }
}

/// The CSV file of `signal` next to `mcap`: `<stem>-<signal>.csv`.
pub fn csv_path(mcap: &Path, signal: &str) -> PathBuf {
    let stem = mcap
        .file_stem()
        .map_or_else(|| "recording".into(), |s| s.to_string_lossy().into_owned());
    mcap.with_file_name(format!("{stem}-{signal}.csv"))
}

/// Key of the metadata record.
pub const METADATA_NAME: &str = "sbw";

/// Runs the recorder until Control::Stop (then drains for `linger_ms`) or a signal.
pub fn run(cfg: &NodeConfig, stop: &StopFlag) -> Result<ExitCode> {
    let rc = &cfg.recorder;
    let scenario_text = std::fs::read_to_string(&cfg.scenario)
        .with_context(|| format!("reading {}", cfg.scenario.display()))?;
    let scenario = cfg.load_scenario()?;
    let kind = cfg.kind(&scenario);
    if let Some(dir) = rc.output.parent() {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let file =
        File::create(&rc.output).with_context(|| format!("creating {}", rc.output.display()))?;
    let options = mcap::WriteOptions::new()
        .profile("")
        .compression(rc.compress.then_some(mcap::Compression::Zstd));
    let mut writer = options.create(BufWriter::new(file))?;
    let mut meta = BTreeMap::new();
    meta.insert("rig".to_owned(), cfg.rig.clone());
    meta.insert("controller".to_owned(), kind.name().to_owned());
    meta.insert("transport".to_owned(), cfg.bus.transport.to_string());
    meta.insert("scenario_name".to_owned(), scenario.name.clone());
    meta.insert("scenario_toml".to_owned(), scenario_text);
    writer.write_metadata(&mcap::records::Metadata {
        name: METADATA_NAME.to_owned(),
        metadata: meta,
    })?;

    let bus = Bus::new(&cfg.bus, cfg.node_id).context("opening the bus")?;
    let t = |s| Topic::new(&cfg.rig, s);
    let csv = |s: &str| rc.csv.then(|| csv_path(&rc.output, s));
    let mut sensor =
        Channel::<SensorSample>::open(&bus, &mut writer, &t(Signal::Sensor)?, csv("sensor"))?;
    let mut command =
        Channel::<ActuatorCommand>::open(&bus, &mut writer, &t(Signal::Command)?, csv("command"))?;
    let mut reference = Channel::<ReferenceSample>::open(
        &bus,
        &mut writer,
        &t(Signal::Reference)?,
        csv("reference"),
    )?;
    let mut telemetry = Channel::<ControllerTelemetry>::open(
        &bus,
        &mut writer,
        &t(Signal::Telemetry)?,
        csv("telemetry"),
    )?;
    let mut control =
        Channel::<Control>::open(&bus, &mut writer, &t(Signal::Control)?, csv("control"))?;
    let mut statuses = Vec::new();
    for n in &rc.nodes {
        statuses.push(Channel::<NodeStatus>::open(
            &bus,
            &mut writer,
            &Topic::status(&cfg.rig, n)?,
            csv(&format!("status-{n}")),
        )?);
    }
    let mut status = StatusReporter::new(
        &bus,
        &cfg.rig,
        &cfg.name,
        sbw_schemas::NodeRole::Recorder,
        cfg.heartbeat_ms,
    )?;
    status.set_state(NodeState::Ready, 0)?;
    tracing::info!(file = %rc.output.display(), "recorder ready");

    let mut s = Scratch::default();
    let linger = Duration::from_millis(rc.linger_ms);
    let mut stopping: Option<Instant> = None;
    let mut last_frame = Instant::now();
    loop {
        let before_control = control.recorded;
        let mut n = sensor.drain(&mut writer, &mut s)?;
        n += command.drain(&mut writer, &mut s)?;
        n += telemetry.drain(&mut writer, &mut s)?;
        n += reference.drain(&mut writer, &mut s)?;
        n += control.drain(&mut writer, &mut s)?;
        let now = Instant::now();
        if n > 0 {
            last_frame = now;
        }
        // Heartbeats (our own included) never stop: they do not count as traffic for the linger.
        for st in &mut statuses {
            n += st.drain(&mut writer, &mut s)?;
        }
        if stopping.is_none() && control.recorded > before_control && saw_stop(&control) {
            stopping = Some(now);
        }
        if stop.is_set() && stopping.is_none() {
            stopping = Some(now);
        }
        if let Some(since) = stopping {
            // Bounded: a publisher that never stops cannot keep the recorder open for ever.
            if now.saturating_duration_since(last_frame) >= linger
                || now.saturating_duration_since(since) >= 20 * linger
            {
                break;
            }
        }
        if n == 0 {
            // Sleep on the busiest topic; the others are drained on the next pass.
            if let Some(c) = sensor
                .sub
                .recv_checked_deadline(now + Duration::from_millis(2))?
            {
                last_frame = Instant::now();
                if let Some((h, m)) = c.ok() {
                    sensor.write(&mut writer, &mut s, &h, m)?;
                }
            }
        }
        let mut e2e = E2eCounters::default();
        e2e.add(sensor.sub.counters());
        e2e.add(command.sub.counters());
        e2e.add(telemetry.sub.counters());
        e2e.add(reference.sub.counters());
        e2e.add(control.sub.counters());
        let recorded = sensor.recorded
            + command.recorded
            + telemetry.recorded
            + reference.recorded
            + control.recorded;
        status.update(recorded, e2e, 0, 0);
        status.tick(now, 0)?;
    }
    for w in [
        &mut sensor.csv,
        &mut command.csv,
        &mut telemetry.csv,
        &mut reference.csv,
        &mut control.csv,
    ]
    .into_iter()
    .flatten()
    {
        w.flush()?;
    }
    for st in &mut statuses {
        st.finish()?;
    }
    writer.finish()?;
    let mut e2e = E2eCounters::default();
    for c in [
        sensor.sub.counters(),
        command.sub.counters(),
        telemetry.sub.counters(),
    ] {
        e2e.add(c);
    }
    tracing::info!(
        file = %rc.output.display(),
        sensor = sensor.recorded,
        command = command.recorded,
        telemetry = telemetry.recorded,
        rejected = e2e.rejected(),
        lost = e2e.lost,
        "recording finished"
    );
    status.set_state(NodeState::Stopped, 0)?;
    Ok(ExitCode::SUCCESS)
}

/// Whether the control channel's last recorded message was a Stop or an EStop.
fn saw_stop(control: &Channel<Control>) -> bool {
    control
        .last
        .is_some_and(|c| matches!(c.command, ControlCommand::Stop | ControlCommand::EStop))
}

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
