//! The recorder node: every topic of a rig into one MCAP file, written by the Foxglove SDK, plus
//! one CSV per topic when asked for.
//!
//! **Encoding choice.** Each topic is one MCAP channel of protobuf messages whose schema (a
//! descriptor set) is in the file, and doubles are stored as they are (bit for bit, non-finite
//! ones included; `sbw report` recomputes the metrics from a recording exactly). Chunks are
//! zstd-compressed (`recorder.compress`).
//!
//! The loop's topics (sensor, reference, command, telemetry) are [`columns::ColumnBatch`]es of
//! `recorder.batch` samples: one message per sample would cost a record and an index entry each
//! and interleave noisy mantissas that zstd cannot shrink (480 MB for the README's 180 s run at
//! 10 kHz; 80 MB in columns). Telemetry, the largest part, comes for one step in the
//! controller's `telemetry_every`; `recorder.telemetry_every` may thin it again (those whose
//! sequence is a multiple of it; the others counted). With
//! `batch = 1` every sample is its own message: the wire message's fields plus a `header`
//! (`source`, `sequence`, `sim_time_ns`, `mono_time_ns` of the sbw frame, [`proto`]), as control
//! and status always are. The MCAP `log_time` is the recorder's CLOCK_MONOTONIC at reception
//! (read once per drain of a topic's queue, so frames taken together share it; a batch's: its
//! last sample's). A metadata record `sbw` holds the rig, the controller, the
//! transport, the scenario file's text (what `sbw report` needs), `batch` and `telemetry_every`.
//!
//! Only frames that pass the end-to-end checks are written; the others are counted (NodeStatus
//! and the log at the end).
//!
//! With `[recorder.live]` the recorder also serves its channels to Foxglove over a WebSocket,
//! thinned to a few tens of messages per second ([`live`]).

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::RecvTimeoutError;
use std::sync::{Arc, OnceLock};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use sbw_bus::{Bus, Subscriber};
use sbw_runtime::{Ctx, Exit, Flow, Node, NodeError, Runtime, Sources, Start, StopFlag};
use sbw_schemas::{ControlCommand, E2eCounters, Message, NodeRole, NodeStatus, Signal, Topic};

mod channels;
pub mod columns;
pub mod decode;
mod export;
pub mod format;
mod frames;
mod live;
pub mod proto;
mod readers;
mod rows;

pub use decode::{DecodeError, Decoder, decode_message, message_descriptor};
pub use export::write_csv;
pub use format::{
    Envelope, METADATA_NAME, MetadataError, RecordHeader, Recordable, RecordingSummary,
    TopicSummary, csv_path, read_metadata,
};

use self::channels::{Channel, Channels, Layout};
use self::frames::{Batches, Frame, batch_queue};
use self::live::Live;
use self::readers::Readers;
use crate::config::NodeConfig;

/// The recorder node: the writer's side (this thread) and the reader thread it feeds on.
pub struct RecorderNode {
    /// Owns the channels' context: they close when it goes.
    _context: Arc<foxglove::Context>,
    writer: Option<foxglove::McapWriterHandle<Latched>>,
    write_error: Arc<OnceLock<String>>,
    channels: Channels,
    /// The live view's server; its channels are in `channels`.
    live: Option<Live>,
    batches: Batches,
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
    /// queue of `recorder.buffer` frames, handed over in batches (cheap: it keeps up with any
    /// loop rate, so subscriber buffers do not overflow while the writer compresses a chunk),
    /// and the **writer** (the node's thread: JSON, MCAP, CSV). When the queue is full the reader waits; on
    /// `iceoryx2.lossless` topics the publishers then wait too (backpressure).
    pub fn open(cfg: &NodeConfig, bus: &Bus) -> Result<Self> {
        let rc = &cfg.recorder;
        let (ctx, writer, write_error) = create_file(cfg)?;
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
        let live = rc
            .live
            .as_ref()
            .map(|l| Live::start(l, &cfg.rig))
            .transpose()?;
        let (w, l) = (&ctx, live.as_ref());
        let data = Layout {
            batch: rc.batch,
            every: 1,
        };
        let thin = Layout {
            every: rc.telemetry_every,
            ..data
        };
        let one = Layout::MESSAGES;
        let channels = Channels {
            sensor: Channel::open(w, &ts, csv("sensor"), l, data)?,
            command: Channel::open(w, &tc, csv("command"), l, data)?,
            reference: Channel::open(w, &tr, csv("reference"), l, data)?,
            telemetry: Channel::open(w, &tt, csv("telemetry"), l, thin)?,
            control: Channel::open(w, &tl, csv("control"), l, one)?,
            statuses: rc
                .nodes
                .iter()
                .zip(&status_topics)
                .map(|(n, t)| Channel::open(w, t, csv(&format!("status-{n}")), l, one))
                .collect::<Result<_>>()?,
            e2e: [E2eCounters::default(); 5],
        };
        let (tx, batches) = batch_queue(rc.buffer);
        let quit = Arc::new(AtomicBool::new(false));
        let q = Arc::clone(&quit);
        let reader = std::thread::Builder::new()
            .name("recorder-reader".into())
            .spawn(move || readers.run(tx, &q))
            .context("starting the reader thread")?;
        tracing::info!(file = %rc.output.display(), "recorder ready");
        Ok(Self {
            _context: ctx,
            writer: Some(writer),
            write_error,
            channels,
            live,
            batches,
            reader: Some(reader),
            quit,
            stopping: None,
            last_frame: Instant::now(),
            linger: Duration::from_millis(rc.linger_ms),
            output: rc.output.clone(),
            report: rc.report.clone(),
        })
    }

    /// Writes a batch of frames and gives it back to the reader; a write error ends the node.
    fn write(&mut self, batch: Vec<Frame>) -> Result<(), NodeError> {
        if self.writer.is_none() {
            return Ok(());
        }
        let failed = |e: &dyn std::fmt::Display| {
            NodeError::node(format!("writing {}: {e:#}", self.output.display()))
        };
        let mut traffic = false;
        for f in &batch {
            traffic |= self.channels.write(f).map_err(|e| failed(&e))?;
        }
        self.batches.recycle(batch);
        if let Some(e) = self.write_error.get() {
            return Err(failed(e));
        }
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
        match self.batches.rx.recv_timeout(wait) {
            Ok(b) => self.write(b)?,
            Err(RecvTimeoutError::Timeout) => return Ok(true),
            Err(RecvTimeoutError::Disconnected) => return Ok(false),
        }
        // Whatever else is queued, without waiting.
        while let Ok(b) = self.batches.rx.try_recv() {
            self.write(b)?;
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
        while let Ok(b) = self.batches.rx.recv() {
            if error.is_none() {
                error = self.write(b).err();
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
        if let Some(l) = &mut self.live {
            l.stop();
        }
        let fail =
            |e: anyhow::Error| NodeError::node(format!("closing {}: {e:#}", self.output.display()));
        self.channels.finish().map_err(fail)?;
        if let Some(w) = self.writer.take() {
            let mut file = w.close().map_err(|e| fail(e.into()))?;
            file.flush().map_err(|e| fail(e.into()))?;
        }
        match self.write_error.get() {
            Some(e) => Err(fail(anyhow::anyhow!("{e}"))),
            None => Ok(()),
        }
    }
}

/// A recorder's subscriber: lossless, and pinned on the control path.
fn witness<T: Message>(bus: &Bus, topic: &Topic, sources: &Sources) -> Result<Subscriber<T>> {
    let mut s = bus.lossless_subscriber::<T>(topic, sbw_bus::WaitStrategy::Block)?;
    s.pin(sources.pin(topic.signal()));
    Ok(s)
}

/// The file under the MCAP writer. The SDK logs a failed write and goes on; this remembers the
/// first error, so the recorder fails instead of losing the rest of the run silently.
struct Latched {
    file: BufWriter<File>,
    error: Arc<OnceLock<String>>,
}

impl Latched {
    fn latch<T>(&self, r: std::io::Result<T>) -> std::io::Result<T> {
        if let Err(e) = &r {
            let _ = self.error.set(e.to_string());
        }
        r
    }
}

impl Write for Latched {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let r = self.file.write(buf);
        self.latch(r)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        let r = self.file.flush();
        self.latch(r)
    }
}

impl Seek for Latched {
    fn seek(&mut self, pos: SeekFrom) -> std::io::Result<u64> {
        let r = self.file.seek(pos);
        self.latch(r)
    }
}

type FileParts = (
    Arc<foxglove::Context>,
    foxglove::McapWriterHandle<Latched>,
    Arc<OnceLock<String>>,
);

/// The MCAP file of `cfg` with its metadata record, and the context its channels log into.
fn create_file(cfg: &NodeConfig) -> Result<FileParts> {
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
    let error = Arc::new(OnceLock::new());
    let latched = Latched {
        file: BufWriter::new(file),
        error: Arc::clone(&error),
    };
    // zstd level 1: half the compression time of the default level 3 on the README's run
    // (0.4 s of CPU instead of 0.8 s, on the cores the loop needs) for a file 4 % larger.
    let options = foxglove::McapWriteOptions::new()
        .compression(rc.compress.then_some(foxglove::McapCompression::Zstd))
        .compression_level(1);
    let ctx = foxglove::Context::new();
    let writer = foxglove::McapWriter::with_options(options)
        .context(&ctx)
        .create(latched)?;
    let mut meta = BTreeMap::new();
    meta.insert("rig".to_owned(), cfg.rig.clone());
    meta.insert("controller".to_owned(), kind.name().to_owned());
    meta.insert("transport".to_owned(), cfg.bus.transport.to_string());
    meta.insert("scenario_name".to_owned(), scenario.name.clone());
    meta.insert("scenario_toml".to_owned(), scenario_text);
    meta.insert("batch".to_owned(), rc.batch.to_string());
    meta.insert("telemetry_every".to_owned(), rc.telemetry_every.to_string());
    writer.write_metadata(METADATA_NAME, meta)?;
    Ok((ctx, writer, error))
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
            crate::result::write_result(path, &summary)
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
