//! The writer's side: one MCAP channel and CSV file per topic, and what was written and lost.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::PathBuf;

use anyhow::{Context, Result};
use sbw_schemas::{E2eCounters, Topic};

use super::format::{Envelope, HeaderJson, Recordable, RecordingSummary, TopicSummary};
use super::frames::{Frame, Framed, TOPICS};

/// One recorded topic: its MCAP channel and CSV file (the subscriber lives in the reader).
#[derive(Debug)]
pub(crate) struct Channel {
    channel_id: u16,
    csv: Option<BufWriter<File>>,
    recorded: u64,
}

/// Buffers reused for every message (no allocation once warm).
#[derive(Debug, Default)]
pub(crate) struct Scratch {
    json: Vec<u8>,
    line: String,
}

impl Channel {
    pub(crate) fn open<T: Recordable>(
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

/// The writer's side: MCAP channels and CSV files.
#[derive(Debug)]
pub(crate) struct Channels {
    pub sensor: Channel,
    pub command: Channel,
    pub reference: Channel,
    pub telemetry: Channel,
    pub control: Channel,
    pub statuses: Vec<Channel>,
    pub e2e: [E2eCounters; 5],
}

impl Channels {
    /// Writes one frame; returns whether it counts as traffic for the linger (heartbeats and
    /// counters do not: ours never stop).
    pub(crate) fn write(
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
