//! The writer's side: one Foxglove channel (an MCAP channel in the file), CSV file and live
//! channel per topic, and what was written and lost.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::PathBuf;
use std::sync::Arc;

use anyhow::{Context, Result};
use sbw_schemas::{
    ActuatorCommand, Control, ControllerTelemetry, E2eCounters, NodeStatus, ReferenceSample,
    SensorSample, Topic,
};

use super::columns::{BatchBuilder, ColumnBatch, Pushed};
use super::format::{Recordable, RecordingSummary, TopicSummary, csv_header, csv_line};
use super::frames::{Frame, Framed, TOPICS};
use super::live::{Live, LiveChannel};
use super::proto::RecordHeader;

/// How a topic is recorded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Layout {
    /// Samples per recorded message: 1 writes each sample as its own message (the wire
    /// message's schema), more writes [`ColumnBatch`]es of up to that many.
    pub batch: u32,
    /// Record one sample in `every` (by header sequence); the others are counted as thinned.
    pub every: u32,
}

impl Layout {
    /// Every sample, one message each.
    pub(crate) const MESSAGES: Self = Self { batch: 1, every: 1 };
}

/// Where a topic's samples go in the file.
enum Sink<T: Recordable> {
    Messages(foxglove::Channel<T::Recorded>),
    Columns {
        channel: foxglove::Channel<ColumnBatch>,
        batch: Box<BatchBuilder>,
        /// Reception time of the batch's last row (the batch's MCAP log time).
        last_ns: u64,
    },
}

/// One recorded topic: its channel, CSV file and live channel (the subscriber lives in the
/// reader).
pub(crate) struct Channel<T: Recordable> {
    sink: Sink<T>,
    layout: Layout,
    topic: String,
    csv: Option<BufWriter<File>>,
    live: Option<LiveChannel<T::Recorded>>,
    line: String,
    recorded: u64,
    thinned: u64,
}

impl<T: Recordable> std::fmt::Debug for Channel<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Channel")
            .field("topic", &self.topic)
            .field("layout", &self.layout)
            .field("recorded", &self.recorded)
            .finish_non_exhaustive()
    }
}

impl<T: Recordable> Channel<T> {
    pub(crate) fn open(
        ctx: &Arc<foxglove::Context>,
        topic: &Topic,
        csv_path: Option<PathBuf>,
        live: Option<&Live>,
        layout: Layout,
    ) -> Result<Self> {
        let builder = foxglove::ChannelBuilder::new(topic.as_str()).context(ctx);
        let sink = if layout.batch > 1 {
            Sink::Columns {
                channel: builder.build::<ColumnBatch>(),
                batch: Box::default(),
                last_ns: 0,
            }
        } else {
            Sink::Messages(builder.build::<T::Recorded>())
        };
        let csv = match csv_path {
            Some(p) => {
                let mut w = BufWriter::new(
                    File::create(&p).with_context(|| format!("creating {}", p.display()))?,
                );
                writeln!(w, "{}", csv_header::<T>())?;
                Some(w)
            }
            None => None,
        };
        Ok(Self {
            sink,
            layout,
            topic: topic.as_str().to_owned(),
            csv,
            live: live.map(|l| l.channel(topic)),
            line: String::new(),
            recorded: 0,
            thinned: 0,
        })
    }

    /// Logs one frame; the MCAP log time is its reception time (a batch's: its last row's).
    fn write(&mut self, f: &Framed<T>) -> Result<()> {
        let header = RecordHeader::from(&f.header);
        if let Some(live) = &mut self.live {
            live.offer(f.received_ns, || f.message.record(header));
        }
        if self.layout.every > 1 && !f.header.sequence.is_multiple_of(self.layout.every) {
            self.thinned += 1;
            return Ok(());
        }
        match &mut self.sink {
            Sink::Messages(channel) => {
                channel.log_with_time(&f.message.record(header), f.received_ns);
            }
            Sink::Columns {
                channel,
                batch,
                last_ns,
            } => {
                if batch.push(&header, &f.message)? == Pushed::Reshaped {
                    log_batch(channel, batch, *last_ns);
                    batch.push(&header, &f.message)?; // an empty batch takes any row
                }
                *last_ns = f.received_ns;
                if batch.rows() >= self.layout.batch {
                    log_batch(channel, batch, *last_ns);
                }
            }
        }
        if let Some(csv) = &mut self.csv {
            self.line.clear();
            csv_line(&header, &f.message, &mut self.line);
            csv.write_all(self.line.as_bytes())?;
        }
        self.recorded += 1;
        Ok(())
    }

    /// Logs the batch in progress and flushes the CSV file.
    fn finish(&mut self) -> Result<()> {
        if let Sink::Columns {
            channel,
            batch,
            last_ns,
        } = &mut self.sink
        {
            log_batch(channel, batch, *last_ns);
        }
        if let Some(csv) = &mut self.csv {
            csv.flush()?;
        }
        Ok(())
    }
}

fn log_batch(channel: &foxglove::Channel<ColumnBatch>, batch: &mut BatchBuilder, time_ns: u64) {
    if let Some(b) = batch.take() {
        channel.log_with_time(&b, time_ns);
    }
}
/// The writer's side: MCAP channels and CSV files.
#[derive(Debug)]
pub(crate) struct Channels {
    pub sensor: Channel<SensorSample>,
    pub command: Channel<ActuatorCommand>,
    pub reference: Channel<ReferenceSample>,
    pub telemetry: Channel<ControllerTelemetry>,
    pub control: Channel<Control>,
    pub statuses: Vec<Channel<NodeStatus>>,
    pub e2e: [E2eCounters; 5],
}

impl Channels {
    /// Writes one frame; returns whether it counts as traffic for the linger (heartbeats and
    /// counters do not: ours never stop).
    pub(crate) fn write(&mut self, f: &Frame) -> Result<bool> {
        match f {
            Frame::Sensor(f) => self.sensor.write(f)?,
            Frame::Command(f) => self.command.write(f)?,
            Frame::Reference(f) => self.reference.write(f)?,
            Frame::Telemetry(f) => self.telemetry.write(f)?,
            Frame::Control(f) => self.control.write(f)?,
            Frame::Status(i, f) => {
                if let Some(c) = self.statuses.get_mut(*i) {
                    c.write(f)?;
                }
                return Ok(false);
            }
            Frame::Counters(c) => {
                self.e2e = **c;
                return Ok(false);
            }
        }
        Ok(true)
    }

    /// The E2E counts of every data and control topic, summed.
    pub(crate) fn e2e_total(&self) -> E2eCounters {
        let mut sum = E2eCounters::default();
        for c in &self.e2e {
            sum.add(c);
        }
        sum
    }

    /// What was written and lost per topic.
    pub(crate) fn summary(&self, file: &std::path::Path, complete: bool) -> RecordingSummary {
        let written = [
            self.sensor.recorded,
            self.command.recorded,
            self.reference.recorded,
            self.telemetry.recorded,
            self.control.recorded,
        ];
        let thinned = [
            self.sensor.thinned,
            self.command.thinned,
            self.reference.thinned,
            self.telemetry.thinned,
            self.control.thinned,
        ];
        let topics = TOPICS
            .iter()
            .zip(written.into_iter().zip(thinned))
            .zip(&self.e2e)
            .map(|((name, (written, thinned)), e)| {
                let t = TopicSummary {
                    written,
                    thinned,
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

    pub(crate) fn recorded(&self) -> u64 {
        self.sensor.recorded
            + self.command.recorded
            + self.telemetry.recorded
            + self.reference.recorded
            + self.control.recorded
    }

    pub(crate) fn finish(&mut self) -> Result<()> {
        self.sensor.finish()?;
        self.command.finish()?;
        self.telemetry.finish()?;
        self.reference.finish()?;
        self.control.finish()?;
        for c in &mut self.statuses {
            c.finish()?;
        }
        Ok(())
    }
}
