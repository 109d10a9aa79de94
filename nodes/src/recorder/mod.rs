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
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender, sync_channel};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use sbw_bus::{Bus, Subscriber, monotonic_ns};
use sbw_runtime::{Ctx, Exit, Flow, Node, NodeError, Runtime, Sources, Start, StopFlag};
use sbw_schemas::{
    ActuatorCommand, Control, ControlCommand, ControllerTelemetry, E2eCounters, Header, Message,
    NodeRole, NodeStatus, ReferenceSample, SensorSample, Signal, Topic,
};

pub mod format;

pub use format::{
    Envelope, HeaderJson, METADATA_NAME, Recordable, RecordingSummary, TopicSummary, csv_path,
};

use crate::NodeConfig;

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
    /// E2E counts of the data and control topics so far, in [`TOPICS`] order.
    Counters([E2eCounters; 5]),
}

/// The data and control topics, in the order of their counters.
const TOPICS: [&str; 5] = ["sensor", "command", "reference", "telemetry", "control"];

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
    fn counters(&self) -> [E2eCounters; 5] {
        [
            *self.sensor.counters(),
            *self.command.counters(),
            *self.reference.counters(),
            *self.telemetry.counters(),
            *self.control.counters(),
        ]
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
        let mut last = [E2eCounters::default(); 5];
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
    e2e: [E2eCounters; 5],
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
            Frame::Control(f) => self.control.write(w, s, f)?,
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

    /// The E2E counts of every data and control topic, summed.
    fn e2e_total(&self) -> E2eCounters {
        let mut sum = E2eCounters::default();
        for c in &self.e2e {
            sum.add(c);
        }
        sum
    }

    /// What was written and lost per topic.
    fn summary(&self, file: &std::path::Path, complete: bool) -> RecordingSummary {
        let written = [
            self.sensor.recorded,
            self.command.recorded,
            self.reference.recorded,
            self.telemetry.recorded,
            self.control.recorded,
        ];
        let topics = TOPICS
            .iter()
            .zip(written)
            .zip(&self.e2e)
            .map(|((name, written), e)| {
                let t = TopicSummary {
                    written,
                    lost: e.lost,
                    rejected: e.rejected() - e.foreign,
                    foreign: e.foreign,
                };
                ((*name).to_owned(), t)
            })
            .collect();
        RecordingSummary {
            file: file.to_owned(),
            complete,
            topics,
        }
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

/// The recorder node: the writer's side (this thread) and the reader thread it feeds on.
pub struct RecorderNode {
    writer: Option<mcap::Writer<BufWriter<File>>>,
    channels: Channels,
    scratch: Scratch,
    rx: Receiver<Frame>,
    reader: Option<JoinHandle<Result<()>>>,
    quit: Arc<AtomicBool>,
    stopping: Option<Instant>,
    last_frame: Instant,
    linger: Duration,
    output: PathBuf,
    report: Option<PathBuf>,
}

impl std::fmt::Debug for RecorderNode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RecorderNode")
            .field("output", &self.output)
            .field("recorded", &self.channels.recorded())
            .finish_non_exhaustive()
    }
}

impl RecorderNode {
    /// Creates the MCAP file, its channels and CSV files, subscribes to every topic of the rig
    /// on `bus` and starts the reader thread.
    ///
    /// Two threads: a **reader** that only moves frames from the bus into a bounded in-memory
    /// queue of `recorder.buffer` frames (cheap: it keeps up with any loop rate, so subscriber
    /// buffers do not overflow while the writer compresses a chunk), and the **writer** (the
    /// node's thread: JSON, MCAP, CSV). When the queue is full the reader waits; on
    /// `iceoryx2.lossless` topics the publishers then wait too (backpressure).
    pub fn open(cfg: &NodeConfig, bus: &Bus) -> Result<Self> {
        let rc = &cfg.recorder;
        let mut writer = create_file(cfg)?;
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
        // Every topic keeps every frame (a full queue holds the delivery rather than dropping
        // the oldest frame: in lockstep nothing is lost, whatever else is on the bus), and the
        // loop's topics are pinned to its nodes, as every control-path subscriber is: the
        // recording holds the loop, not what a second publisher put beside it (counted).
        let s = &cfg.sources;
        let readers = Readers {
            sensor: witness(bus, &ts, s)?,
            command: witness(bus, &tc, s)?,
            reference: witness(bus, &tr, s)?,
            telemetry: witness(bus, &tt, s)?,
            control: witness(bus, &tl, s)?,
            statuses: status_topics
                .iter()
                .map(|t| witness(bus, t, s))
                .collect::<Result<_>>()?,
        };
        let w = &mut writer;
        let channels = Channels {
            sensor: Channel::open::<SensorSample>(w, &ts, csv("sensor"))?,
            command: Channel::open::<ActuatorCommand>(w, &tc, csv("command"))?,
            reference: Channel::open::<ReferenceSample>(w, &tr, csv("reference"))?,
            telemetry: Channel::open::<ControllerTelemetry>(w, &tt, csv("telemetry"))?,
            control: Channel::open::<Control>(w, &tl, csv("control"))?,
            statuses: rc
                .nodes
                .iter()
                .zip(&status_topics)
                .map(|(n, t)| Channel::open::<NodeStatus>(w, t, csv(&format!("status-{n}"))))
                .collect::<Result<_>>()?,
            e2e: [E2eCounters::default(); 5],
        };
        let (tx, rx) = sync_channel::<Frame>(rc.buffer);
        let quit = Arc::new(AtomicBool::new(false));
        let q = Arc::clone(&quit);
        let reader = std::thread::Builder::new()
            .name("recorder-reader".into())
            .spawn(move || readers.run(tx, &q))
            .context("starting the reader thread")?;
        tracing::info!(file = %rc.output.display(), "recorder ready");
        Ok(Self {
            writer: Some(writer),
            channels,
            scratch: Scratch::default(),
            rx,
            reader: Some(reader),
            quit,
            stopping: None,
            last_frame: Instant::now(),
            linger: Duration::from_millis(rc.linger_ms),
            output: rc.output.clone(),
            report: rc.report.clone(),
        })
    }

    /// Writes one frame; a write error ends the node.
    fn write(&mut self, f: &Frame) -> Result<(), NodeError> {
        let Some(w) = self.writer.as_mut() else {
            return Ok(());
        };
        let traffic = self
            .channels
            .write(w, &mut self.scratch, f)
            .map_err(|e| NodeError::node(format!("writing {}: {e:#}", self.output.display())))?;
        if traffic {
            self.last_frame = Instant::now();
        }
        Ok(())
    }

    /// Writes what the reader queued, waiting for frames until `until`; false once the reader
    /// is gone.
    fn drain_until(&mut self, until: Instant) -> Result<bool, NodeError> {
        let wait = until
            .saturating_duration_since(Instant::now())
            .min(Duration::from_millis(5));
        match self.rx.recv_timeout(wait) {
            Ok(f) => self.write(&f)?,
            Err(RecvTimeoutError::Timeout) => return Ok(true),
            Err(RecvTimeoutError::Disconnected) => return Ok(false),
        }
        // Whatever else is queued, without waiting.
        while let Ok(f) = self.rx.try_recv() {
            self.write(&f)?;
        }
        Ok(true)
    }

    /// After a Stop: done once no frame came for `linger` (bounded: a publisher that never
    /// stops cannot keep us open for ever).
    fn lingered(&self, now: Instant) -> bool {
        self.stopping.is_some_and(|since| {
            now.saturating_duration_since(self.last_frame) >= self.linger
                || now.saturating_duration_since(since) >= 20 * self.linger
        })
    }

    /// Ends the reader, writes what it queued, closes the files.
    fn close(&mut self) -> Result<(), NodeError> {
        self.quit.store(true, Ordering::Relaxed);
        let mut error = None;
        // Until the reader is gone (else it could block on a full queue).
        while let Ok(f) = self.rx.recv() {
            if error.is_none() {
                error = self.write(&f).err();
            }
        }
        let joined = match self.reader.take().map(JoinHandle::join) {
            Some(Ok(r)) => r.map_err(|e| NodeError::node(format!("recorder reader: {e:#}"))),
            Some(Err(_)) => Err(NodeError::node("the recorder's reader thread panicked")),
            None => Ok(()),
        };
        if let Some(e) = error {
            return Err(e);
        }
        joined?;
        let fail =
            |e: anyhow::Error| NodeError::node(format!("closing {}: {e:#}", self.output.display()));
        self.channels.finish().map_err(fail)?;
        if let Some(mut w) = self.writer.take() {
            w.finish().map_err(|e| fail(e.into()))?;
        }
        Ok(())
    }
}

/// A recorder's subscriber: lossless, and pinned on the control path.
fn witness<T: Message>(bus: &Bus, topic: &Topic, sources: &Sources) -> Result<Subscriber<T>> {
    let mut s = bus.lossless_subscriber::<T>(topic, sbw_bus::WaitStrategy::Block)?;
    s.pin(sources.pin(topic.signal()));
    Ok(s)
}

/// The MCAP file of `cfg` with its metadata record.
fn create_file(cfg: &NodeConfig) -> Result<mcap::Writer<BufWriter<File>>> {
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
    Ok(writer)
}

impl Node for RecorderNode {
    type Report = RecordingSummary;

    fn step(&mut self, ctx: &mut Ctx<'_>) -> Result<Flow, NodeError> {
        if !self.drain_until(ctx.until())? {
            return Ok(Flow::Finish); // the reader failed: `close` says why
        }
        Ok(if self.lingered(Instant::now()) {
            Flow::Finish
        } else {
            Flow::Continue
        })
    }

    /// A Stop (the end of the run, or one addressed to the recorder) starts the linger; an
    /// e-stop is recorded like any other frame and changes nothing.
    fn on_control(
        &mut self,
        command: ControlCommand,
        _ctx: &mut Ctx<'_>,
    ) -> Result<Flow, NodeError> {
        if command == ControlCommand::Stop && self.stopping.is_none() {
            self.stopping = Some(Instant::now());
        }
        Ok(Flow::Continue)
    }

    fn status(&self, status: &mut NodeStatus) {
        status.published = self.channels.recorded();
        status.e2e = self.channels.e2e_total();
    }

    fn finish(&mut self, _ctx: &mut Ctx<'_>, exit: Exit) -> Result<RecordingSummary, NodeError> {
        if exit == Exit::Stopped {
            // A signal: frames of other topics may still be in flight; linger for them.
            self.stopping.get_or_insert_with(Instant::now);
            while !self.lingered(Instant::now())
                && self.drain_until(Instant::now() + self.linger)?
            {}
        }
        self.close()?;
        let summary = self.channels.summary(&self.output, exit != Exit::Failed);
        let e2e = self.channels.e2e_total();
        tracing::info!(
            file = %self.output.display(),
            recorded = self.channels.recorded(),
            rejected = e2e.rejected(),
            lost = e2e.lost,
            "recording finished"
        );
        if e2e.lost > 0 {
            eprintln!("recorder: {}", summary.loss_line());
        }
        if let Some(path) = &self.report {
            crate::plant::write_result(path, &summary)
                .map_err(|e| NodeError::node(format!("{e:#}")))?;
        }
        Ok(summary)
    }
}

impl Drop for RecorderNode {
    fn drop(&mut self) {
        self.quit.store(true, Ordering::Relaxed);
    }
}

/// Runs the recorder until the end of the run (then drains for `linger_ms`) or a signal.
pub fn run(cfg: &NodeConfig, stop: &StopFlag) -> Result<ExitCode> {
    // The recorder never spins, whatever `[bus] wait` says: it is not on the control path, and
    // a third spinning process on a 2-core machine starves the plant and the controller (seen:
    // millisecond stalls of a 4 kHz loop). Blocking waits wake on the publisher's event.
    let mut header = cfg.header();
    header.bus.wait = sbw_bus::WaitStrategy::Block;
    header.bus.zenoh.wait = None;
    // The recorder is a witness, not a gate: a forward jump of the counter beyond
    // `max_delta_counter` (a stall or partition longer than the bound) is recorded with its gap
    // counted as lost, instead of being rejected as WRONG_SEQUENCE as a control law's input is.
    header.bus.e2e.max_delta_counter = (1 << 31) - 1;
    let mut runtime = Runtime::open(&header, NodeRole::Recorder, stop.clone())?;
    let mut node = RecorderNode::open(cfg, runtime.bus())?;
    runtime.run(&mut node, &Start::immediately())?;
    Ok(ExitCode::SUCCESS)
}
