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

use super::format::{Recordable, RecordingSummary, TopicSummary, csv_header, csv_line};
use super::frames::{Frame, Framed, TOPICS};
use super::live::{Live, LiveChannel};
use super::proto::RecordHeader;

/// One recorded topic: its channel, CSV file and live channel (the subscriber lives in the
/// reader).
pub(crate) struct Channel<T: Recordable> {
    channel: foxglove::Channel<T::Recorded>,
    csv: Option<BufWriter<File>>,
    live: Option<LiveChannel<T::Recorded>>,
    line: String,
    recorded: u64,
}

impl<T: Recordable> std::fmt::Debug for Channel<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Channel")
            .field("topic", &self.channel.topic())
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
    ) -> Result<Self> {
        let channel = foxglove::ChannelBuilder::new(topic.as_str())
            .context(ctx)
            .build::<T::Recorded>();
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
            channel,
            csv,
            live: live.map(|l| l.channel(topic)),
            line: String::new(),
            recorded: 0,
        })
    }

    /// Logs one frame; the MCAP log time is its reception time.
    fn write(&mut self, f: &Framed<T>) -> Result<()> {
        let header = RecordHeader::from(&f.header);
        let recorded = f.message.record(header);
        self.channel.log_with_time(&recorded, f.received_ns);
        if let Some(live) = &mut self.live {
            live.offer(&recorded, f.received_ns);
        }
        if let Some(csv) = &mut self.csv {
            self.line.clear();
            csv_line(&header, &f.message, &mut self.line);
            csv.write_all(self.line.as_bytes())?;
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
                self.e2e = *c;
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
