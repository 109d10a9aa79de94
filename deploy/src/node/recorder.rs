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
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{RecvTimeoutError, SyncSender, sync_channel};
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
    const PROPERTIES: &'static str = r#""role":{"enum":["Plant","Controller","Recorder","Bridge","Launcher","Other"]},"state":{"enum":["Starting","Ready","Running","Degraded","SafeState","Stopping","Stopped","Fault"]},"heartbeat":{"type":"integer"},"uptime_ms":{"type":"integer"},"published":{"type":"integer"},"e2e":{"type":"object","properties":{"ok":{"type":"integer"},"repeated":{"type":"integer"},"wrong_sequence":{"type":"integer"},"corrupt":{"type":"integer"},"stale":{"type":"integer"},"wrong_version":{"type":"integer"},"lost":{"type":"integer"}}},"deadline_misses":{"type":"integer"},"late":{"type":"integer"},"timeouts":{"type":"integer"},"interventions":{"type":"object","properties":{"torque_limited":{"type":"integer"},"slew_limited":{"type":"integer"},"soft_limit_blocked":{"type":"integer"},"no_angle":{"type":"integer"},"watchdog_zero":{"type":"integer"},"watchdog_disable":{"type":"integer"},"estops":{"type":"integer"},"drive_faults":{"type":"integer"},"enable_refused":{"type":"integer"},"rejected_non_finite":{"type":"integer"},"rejected_stale":{"type":"integer"},"ignored_not_armed":{"type":"integer"},"controller_safe_requests":{"type":"integer"}}}"#;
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

/// One recorded topic: its MCAP channel and CSV file (the subscriber lives in the reader).
#[derive(Debug)]
struct Channel {
    channel_id: u16,
    csv: Option<BufWriter<File>>,
    recorded: u64,
}

/// Buffers reused for every message (no allocation once warm).
#[derive(Debug, Default)]
struct Scratch {
    json: Vec<u8>,
    line: String,
}

impl Channel {
    fn open<T: Recordable>(
        writer: &mut mcap::Writer<BufWriter<File>>,
        topic: &Topic,
        csv_path: Option<PathBuf>,
    ) -> Result<Self> {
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
            channel_id,
            csv,
            recorded: 0,
        })
    }

    fn write<T: Recordable>(
        &mut self,
        writer: &mut mcap::Writer<BufWriter<File>>,
        s: &mut Scratch,
        f: &Framed<T>,
    ) -> Result<()> {
        let header = &f.header;
        let env = Envelope {
            header: HeaderJson::from(header),
            message: &f.message,
        };
        s.json.clear();
        serde_json::to_writer(&mut s.json, &env)?;
        writer.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: self.channel_id,
                sequence: header.sequence,
                log_time: f.received_ns,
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
            f.message.csv_cells(&mut s.line);
            s.line.push('\n');
            csv.write_all(s.line.as_bytes())?;
        }
        self.recorded += 1;
        Ok(())
    }

    fn finish(&mut self) -> Result<()> {
        if let Some(csv) = &mut self.csv {
            csv.flush()?;
        }
        Ok(())
    }
}

/// A received message with its header and reception time.
#[derive(Debug, Clone)]
struct Framed<T> {
    header: Header,
    message: T,
    /// CLOCK_MONOTONIC at reception (the MCAP log time).
    received_ns: u64,
}

/// What the reader thread hands to the writer.
// Unboxed on purpose: boxing the large variants would allocate once per frame.
#[allow(clippy::large_enum_variant)]
#[derive(Debug)]
enum Frame {
    Sensor(Framed<SensorSample>),
    Command(Framed<ActuatorCommand>),
    Reference(Framed<ReferenceSample>),
    Telemetry(Framed<ControllerTelemetry>),
    Control(Framed<Control>),
    /// Status of node `.0` (index into `recorder.nodes`).
    Status(usize, Framed<NodeStatus>),
    /// E2E counts over the data topics so far.
    Counters(E2eCounters),
}

/// The subscribers, owned by the reader thread.
#[derive(Debug)]
struct Readers {
    sensor: Subscriber<SensorSample>,
    command: Subscriber<ActuatorCommand>,
    reference: Subscriber<ReferenceSample>,
    telemetry: Subscriber<ControllerTelemetry>,
    control: Subscriber<Control>,
    statuses: Vec<Subscriber<NodeStatus>>,
}

/// Moves every OK frame of `sub` available now into `tx`; returns how many frames were read.
/// Blocks while the writer's queue is full: with lossless topics that backpressure reaches
/// the publishers instead of dropping frames.
fn pump<T: Message>(
    sub: &mut Subscriber<T>,
    tx: &SyncSender<Frame>,
    wrap: impl Fn(Framed<T>) -> Frame,
) -> Result<u64> {
    let mut n = 0;
    while let Some(c) = sub.try_recv_checked()? {
        n += 1;
        if let Some((header, message)) = c.ok() {
            let f = Framed {
                header,
                message,
                received_ns: monotonic_ns(),
            };
            if tx.send(wrap(f)).is_err() {
                break; // the writer is gone (it failed): nothing left to do
            }
        }
    }
    Ok(n)
}

impl Readers {
    fn counters(&self) -> E2eCounters {
        let mut e2e = E2eCounters::default();
        e2e.add(self.sensor.counters());
        e2e.add(self.command.counters());
        e2e.add(self.telemetry.counters());
        e2e.add(self.reference.counters());
        e2e.add(self.control.counters());
        e2e
    }

    fn pass(&mut self, tx: &SyncSender<Frame>) -> Result<u64> {
        let mut n = pump(&mut self.sensor, tx, Frame::Sensor)?;
        n += pump(&mut self.command, tx, Frame::Command)?;
        n += pump(&mut self.telemetry, tx, Frame::Telemetry)?;
        n += pump(&mut self.reference, tx, Frame::Reference)?;
        n += pump(&mut self.control, tx, Frame::Control)?;
        for (i, st) in self.statuses.iter_mut().enumerate() {
            n += pump(st, tx, |f| Frame::Status(i, f))?;
        }
        Ok(n)
    }

    /// The reader loop: drain every topic, sleep on the busiest (sensor) when all are empty,
    /// until `quit`; then one last pass.
    fn run(mut self, tx: SyncSender<Frame>, quit: &AtomicBool) -> Result<()> {
        let mut reported = Instant::now();
        let mut last = E2eCounters::default();
        while !quit.load(Ordering::Relaxed) {
            let n = self.pass(&tx)?;
            if n == 0 {
                let deadline = Instant::now() + Duration::from_millis(1);
                if let Some(c) = self.sensor.recv_checked_deadline(deadline)? {
                    if let Some((header, message)) = c.ok() {
                        let f = Framed {
                            header,
                            message,
                            received_ns: monotonic_ns(),
                        };
                        if tx.send(Frame::Sensor(f)).is_err() {
                            return Ok(());
                        }
                    }
                }
            }
            if reported.elapsed() >= Duration::from_millis(50) {
                reported = Instant::now();
                let c = self.counters();
                if c != last {
                    last = c;
                    let _ = tx.send(Frame::Counters(c));
                }
            }
        }
        self.pass(&tx)?;
        let _ = tx.send(Frame::Counters(self.counters()));
        Ok(())
    }
}

/// The writer's side: MCAP channels and CSV files.
#[derive(Debug)]
struct Channels {
    sensor: Channel,
    command: Channel,
    reference: Channel,
    telemetry: Channel,
    control: Channel,
    statuses: Vec<Channel>,
    e2e: E2eCounters,
    /// The last control message was a Stop or an EStop.
    saw_stop: bool,
}

impl Channels {
    /// Writes one frame; returns whether it counts as traffic for the linger (heartbeats and
    /// counters do not: ours never stop).
    fn write(
        &mut self,
        w: &mut mcap::Writer<BufWriter<File>>,
        s: &mut Scratch,
        f: &Frame,
    ) -> Result<bool> {
        match f {
            Frame::Sensor(f) => self.sensor.write(w, s, f)?,
            Frame::Command(f) => self.command.write(w, s, f)?,
            Frame::Reference(f) => self.reference.write(w, s, f)?,
            Frame::Telemetry(f) => self.telemetry.write(w, s, f)?,
            Frame::Control(f) => {
                self.saw_stop = matches!(
                    f.message.command,
                    ControlCommand::Stop | ControlCommand::EStop
                );
                self.control.write(w, s, f)?;
            }
            Frame::Status(i, f) => {
                if let Some(c) = self.statuses.get_mut(*i) {
                    c.write(w, s, f)?;
                }
                return Ok(false);
            }
            Frame::Counters(c) => {
                self.e2e = *c;
                return Ok(false);
            }
        }
        Ok(true)
    }

    fn recorded(&self) -> u64 {
        self.sensor.recorded
            + self.command.recorded
            + self.telemetry.recorded
            + self.reference.recorded
            + self.control.recorded
    }

    fn finish(&mut self) -> Result<()> {
        for c in [
            &mut self.sensor,
            &mut self.command,
            &mut self.telemetry,
            &mut self.reference,
            &mut self.control,
        ] {
            c.finish()?;
        }
        for c in &mut self.statuses {
            c.finish()?;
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
///
/// Two threads: a **reader** that only moves frames from the bus into a bounded in-memory queue
/// of `recorder.buffer` frames (cheap: it keeps up with any loop rate, so subscriber buffers
/// do not overflow while the writer compresses a chunk), and the **writer** (this thread:
/// JSON, MCAP, CSV). When the queue is full the reader waits; on `iceoryx2.lossless` topics
/// the publishers then wait too (backpressure) — nothing that reached the bus is dropped.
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

    // The recorder never spins, whatever `[bus] wait` says: it is not on the control path, and
    // a third spinning process on a 2-core machine starves the plant and the controller (seen:
    // millisecond stalls of a 4 kHz loop). Blocking waits wake on the publisher's event.
    let mut bus_cfg = cfg.bus.clone();
    bus_cfg.wait = sbw_bus::WaitStrategy::Block;
    bus_cfg.zenoh.wait = None;
    // The recorder is a witness, not a gate: a forward jump of the counter beyond
    // `max_delta_counter` (a stall or partition longer than the bound) is recorded with its gap
    // counted as lost, instead of being rejected as WRONG_SEQUENCE as a control law's input is.
    bus_cfg.e2e.max_delta_counter = (1 << 31) - 1;
    let bus = Bus::new(&bus_cfg, cfg.node_id).context("opening the bus")?;
    let t = |s| Topic::new(&cfg.rig, s);
    let csv = |s: &str| rc.csv.then(|| csv_path(&rc.output, s));
    let (ts, tc, tr, tt, tl) = (
        t(Signal::Sensor)?,
        t(Signal::Command)?,
        t(Signal::Reference)?,
        t(Signal::Telemetry)?,
        t(Signal::Control)?,
    );
    let mut status_topics = Vec::new();
    for n in &rc.nodes {
        status_topics.push(Topic::status(&cfg.rig, n)?);
    }
    let readers = Readers {
        sensor: bus.subscriber(&ts)?,
        command: bus.subscriber(&tc)?,
        reference: bus.subscriber(&tr)?,
        telemetry: bus.subscriber(&tt)?,
        control: bus.subscriber(&tl)?,
        statuses: status_topics
            .iter()
            .map(|t| bus.subscriber::<NodeStatus>(t))
            .collect::<Result<_, _>>()?,
    };
    let mut ch = Channels {
        sensor: Channel::open::<SensorSample>(&mut writer, &ts, csv("sensor"))?,
        command: Channel::open::<ActuatorCommand>(&mut writer, &tc, csv("command"))?,
        reference: Channel::open::<ReferenceSample>(&mut writer, &tr, csv("reference"))?,
        telemetry: Channel::open::<ControllerTelemetry>(&mut writer, &tt, csv("telemetry"))?,
        control: Channel::open::<Control>(&mut writer, &tl, csv("control"))?,
        statuses: rc
            .nodes
            .iter()
            .zip(&status_topics)
            .map(|(n, t)| Channel::open::<NodeStatus>(&mut writer, t, csv(&format!("status-{n}"))))
            .collect::<Result<_>>()?,
        e2e: E2eCounters::default(),
        saw_stop: false,
    };
    let mut status = StatusReporter::new(
        &bus,
        &cfg.rig,
        &cfg.name,
        sbw_schemas::NodeRole::Recorder,
        cfg.heartbeat_ms,
    )?;

    let (tx, rx) = sync_channel::<Frame>(rc.buffer);
    let quit = AtomicBool::new(false);
    let mut s = Scratch::default();
    let linger = Duration::from_millis(rc.linger_ms);
    let written: Result<()> = std::thread::scope(|scope| {
        let reader = std::thread::Builder::new()
            .name("recorder-reader".into())
            .spawn_scoped(scope, || readers.run(tx, &quit))
            .context("starting the reader thread")?;
        let mut stopping: Option<Instant> = None;
        let mut last_frame = Instant::now();
        let result = (|| -> Result<()> {
            // Subscribed (the readers exist): announce.
            status.set_state(NodeState::Ready, 0)?;
            tracing::info!(file = %rc.output.display(), "recorder ready");
            loop {
                match rx.recv_timeout(Duration::from_millis(5)) {
                    Ok(f) => {
                        if ch.write(&mut writer, &mut s, &f)? {
                            last_frame = Instant::now();
                        }
                        // Whatever else is queued, without waiting.
                        while let Ok(f) = rx.try_recv() {
                            if ch.write(&mut writer, &mut s, &f)? {
                                last_frame = Instant::now();
                            }
                        }
                    }
                    Err(RecvTimeoutError::Timeout) => {}
                    Err(RecvTimeoutError::Disconnected) => return Ok(()), // reader failed
                }
                let now = Instant::now();
                if stopping.is_none() && (ch.saw_stop || stop.is_set()) {
                    stopping = Some(now);
                }
                if let Some(since) = stopping {
                    // Bounded: a publisher that never stops cannot keep us open for ever.
                    if now.saturating_duration_since(last_frame) >= linger
                        || now.saturating_duration_since(since) >= 20 * linger
                    {
                        return Ok(());
                    }
                }
                status.update(ch.recorded(), ch.e2e, 0, 0);
                status.tick(now, 0)?;
            }
        })();
        // Every path ends the reader (else the scope would wait for it for ever) and drains
        // the queue until it is gone (else it could block on a full queue).
        quit.store(true, Ordering::Relaxed);
        let mut error = result.err();
        while let Ok(f) = rx.recv() {
            if error.is_none() {
                if let Err(e) = ch.write(&mut writer, &mut s, &f) {
                    error = Some(e);
                }
            }
        }
        let joined = match reader.join() {
            Ok(r) => r.context("recorder reader"),
            Err(_) => Err(anyhow::anyhow!("the recorder's reader thread panicked")),
        };
        match error {
            Some(e) => Err(e),
            None => joined,
        }
    });
    written?;
    ch.finish()?;
    writer.finish()?;
    tracing::info!(
        file = %rc.output.display(),
        sensor = ch.sensor.recorded,
        command = ch.command.recorded,
        telemetry = ch.telemetry.recorded,
        rejected = ch.e2e.rejected(),
        lost = ch.e2e.lost,
        "recording finished"
    );
    if ch.e2e.lost > 0 {
        eprintln!(
            "recorder: {} frames lost on the bus before they reached the recorder (subscriber buffer overflow or publisher gave up); see iceoryx2.lossless",
            ch.e2e.lost
        );
    }
    status.update(ch.recorded(), ch.e2e, 0, 0);
    status.set_state(NodeState::Stopped, 0)?;
    Ok(ExitCode::SUCCESS)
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
