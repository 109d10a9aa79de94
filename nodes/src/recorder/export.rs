//! `sbw report --csv DIR`: any recording as one CSV file per topic, the columns the recorder
//! writes with `recorder.csv`.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use sbw_schemas::{
    ActuatorCommand, Control, ControllerTelemetry, NodeStatus, ReferenceSample, SensorSample,
};
use serde::de::DeserializeOwned;

use super::decode::Decoder;
use super::format::{Envelope, Recordable, csv_header, csv_line, csv_path};

/// The open CSV files by topic signal (`sensor`, `status/plant`, ...).
struct Files {
    dir: PathBuf,
    stem: String,
    open: BTreeMap<String, (PathBuf, BufWriter<File>)>,
    line: String,
}

impl Files {
    /// Appends the message `msg` of `signal` to its file, opening the file with its header.
    fn append<T: Recordable + DeserializeOwned>(
        &mut self,
        signal: &str,
        decoder: &mut Decoder,
        msg: &mcap::Message<'_>,
    ) -> Result<()> {
        let rows: Vec<Envelope<T>> = decoder.rows(msg)?;
        if !self.open.contains_key(signal) {
            let name = signal.replace('/', "-");
            let path = csv_path(&self.dir.join(format!("{}.mcap", self.stem)), &name);
            let file =
                File::create(&path).with_context(|| format!("creating {}", path.display()))?;
            let mut w = BufWriter::new(file);
            writeln!(w, "{}", csv_header::<T>())?;
            self.open.insert(signal.to_owned(), (path, w));
        }
        let Some((path, w)) = self.open.get_mut(signal) else {
            return Ok(());
        };
        for e in rows {
            self.line.clear();
            csv_line(&e.header, &e.message, &mut self.line);
            w.write_all(self.line.as_bytes())
                .with_context(|| format!("writing {}", path.display()))?;
        }
        Ok(())
    }
}

/// Writes `<stem>-<signal>.csv` for every topic of `recording` into `dir`; returns the files.
pub fn write_csv(recording: &Path, dir: &Path) -> Result<Vec<PathBuf>> {
    let bytes =
        std::fs::read(recording).with_context(|| format!("reading {}", recording.display()))?;
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let stem = recording
        .file_stem()
        .map_or_else(|| "recording".into(), |s| s.to_string_lossy().into_owned());
    let mut files = Files {
        dir: dir.to_owned(),
        stem,
        open: BTreeMap::new(),
        line: String::new(),
    };
    let mut decoder = Decoder::new();
    let stream = mcap::MessageStream::new(&bytes)
        .with_context(|| format!("{}: not an MCAP file", recording.display()))?;
    for msg in stream {
        let msg = msg.with_context(|| format!("{}: damaged MCAP record", recording.display()))?;
        // `sbw/<rig>/<signal>`
        let signal = msg
            .channel
            .topic
            .splitn(3, '/')
            .nth(2)
            .unwrap_or_default()
            .to_owned();
        let d = &mut decoder;
        match signal.as_str() {
            "sensor" => files.append::<SensorSample>(&signal, d, &msg)?,
            "command" => files.append::<ActuatorCommand>(&signal, d, &msg)?,
            "reference" => files.append::<ReferenceSample>(&signal, d, &msg)?,
            "telemetry" => files.append::<ControllerTelemetry>(&signal, d, &msg)?,
            "control" => files.append::<Control>(&signal, d, &msg)?,
            s if s.starts_with("status/") => files.append::<NodeStatus>(&signal, d, &msg)?,
            _ => {} // a channel this version does not know: left out
        }
    }
    let mut written = Vec::new();
    for (_, (path, mut w)) in files.open {
        w.flush()
            .with_context(|| format!("writing {}", path.display()))?;
        written.push(path);
    }
    Ok(written)
}
