//! Columnar batches: many samples of one topic as one recorded message, each field of the
//! message a column.
//!
//! A 10 kHz loop records four topics per step; one MCAP message per sample costs a message
//! record and a 16-byte index entry each, and interleaved doubles compress poorly (their low
//! mantissa bytes are noise). A batch holds `rows` samples; each column is one field path of the
//! recorded message (`header.sequence`, `steering_angle`, `theta.3`), its values 8 bytes each,
//! stored **byte-stream split** (the first byte of every value, then the second byte of every
//! value, ... as Parquet's `BYTE_STREAM_SPLIT`), so zstd finds the runs of equal sign, exponent
//! and high mantissa bytes. Integer columns hold the wrapping difference to the previous value
//! (counters and clocks become runs of equal small numbers). Nothing is rounded: a row reads back
//! bit for bit, non-finite values included.
//!
//! Column kinds: `F64` (IEEE-754 bits), `UINT`/`INT` (deltas), `BOOL` (0/1, deltas), `ENUM` (the
//! variant's index, deltas, its names in `labels`). An `Option` field absent in some rows has a
//! `present` byte per row (empty: present in every row); `data` then holds the present values.
//!
//! Rows are written through serde (the wire messages' own `Serialize`), and read back through
//! serde into any type whose fields are named as the columns (`Envelope<SensorSample>`, a
//! header alone, ...).

use foxglove::Encode;
use serde::Serialize;
use serde::ser;

mod serialize;

/// What a column's 8-byte values are.
#[derive(Encode, Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize)]
#[allow(missing_docs)]
pub enum ColumnKind {
    F64,
    Uint,
    Int,
    Bool,
    Enum,
}

/// One column of a [`ColumnBatch`].
#[derive(Encode, Clone, Debug)]
pub struct Column {
    /// The field's path in the message, `.`-separated (a sequence element: its index).
    pub name: String,
    /// How to read `data`.
    pub kind: ColumnKind,
    /// One byte per row, 1 where the value is present; empty when it is present in every row.
    pub present: bytes::Bytes,
    /// The present values, 8 bytes each, byte-stream split (integers as wrapping deltas).
    pub data: bytes::Bytes,
    /// `ENUM`: the variant names by index.
    pub labels: Vec<String>,
}

/// `rows` samples of one topic, column by column (the schema `columnbatch.ColumnBatch`).
#[derive(Encode, Clone, Debug)]
pub struct ColumnBatch {
    /// Samples in the batch.
    pub rows: u32,
    /// The fields of the samples.
    pub columns: Vec<Column>,
}

/// The protobuf schema name of [`ColumnBatch`] in a recording.
pub const BATCH_SCHEMA: &str = "columnbatch.ColumnBatch";

/// Why a row does not fit a batch.
#[derive(Debug, thiserror::Error)]
pub enum ColumnError {
    /// The message has a field a column cannot hold (a string, a map, a data-carrying enum).
    #[error("{0}")]
    Unsupported(String),
}

impl ser::Error for ColumnError {
    fn custom<T: std::fmt::Display>(msg: T) -> Self {
        Self::Unsupported(msg.to_string())
    }
}

/// A column being filled.
#[derive(Debug, Default)]
struct Building {
    name: String,
    kind: Option<ColumnKind>,
    /// Whether some row lacks the value; `present` is kept from the first such row on.
    sparse: bool,
    present: Vec<u8>,
    values: Vec<u64>,
    labels: Vec<String>,
}

impl Building {
    /// Row `row`'s value (`None`: absent); false (and nothing added) if its kind is not the
    /// column's.
    fn add(&mut self, kind: Option<ColumnKind>, bits: u64, row: usize) -> bool {
        let Some(k) = kind else {
            if !self.sparse {
                self.sparse = true;
                self.present.clear();
                self.present.resize(row, 1);
            }
            self.present.push(0);
            return true;
        };
        match self.kind {
            Some(a) if a != k => return false,
            Some(_) => {}
            None => self.kind = Some(k),
        }
        self.values.push(bits);
        if self.sparse {
            self.present.push(1);
        }
        true
    }

    /// Takes back the last row's value.
    fn undo(&mut self) {
        let had_value = !self.sparse || self.present.pop() == Some(1);
        if had_value {
            self.values.pop();
        }
        if self.values.is_empty() {
            self.kind = None;
        }
    }

    /// Names the variant `index` of an enum column.
    fn label(&mut self, index: u32, variant: &'static str) {
        let i = index as usize;
        if self.labels.get(i).is_some_and(|l| !l.is_empty()) {
            return;
        }
        if self.labels.len() <= i {
            self.labels.resize(i + 1, String::new());
        }
        self.labels[i] = variant.to_owned();
    }

    /// The column so far; the builder's column starts empty again (its buffers kept).
    fn take(&mut self) -> Column {
        let kind = self.kind.take().unwrap_or(ColumnKind::F64);
        let all = !self.sparse || self.present.iter().all(|&p| p == 1);
        let column = Column {
            name: std::mem::take(&mut self.name),
            kind,
            present: if all {
                bytes::Bytes::new()
            } else {
                bytes::Bytes::copy_from_slice(&self.present)
            },
            data: encode_values(&mut self.values, kind),
            labels: std::mem::take(&mut self.labels),
        };
        self.values.clear();
        self.present.clear();
        self.sparse = false;
        column
    }
}

/// Collects rows of one topic into a [`ColumnBatch`]; no allocation per row once its columns
/// exist.
#[derive(Debug, Default)]
pub struct BatchBuilder {
    rows: u32,
    fill: Fill,
}

/// The columns of a batch and where the row being serialized is in them. The first row of a
/// batch makes the columns (named by their paths) and the batch's shape; every later row
/// writes its values straight into the columns and must match that shape.
#[derive(Debug, Default)]
struct Fill {
    columns: Vec<Building>,
    /// The sequence lengths of the batch's rows, in field order: a row of another shape (a
    /// longer Θ) starts a new batch.
    shape: Vec<usize>,
    /// The row's index in the batch.
    row: usize,
    /// The row's next leaf (its column).
    leaf: usize,
    /// Columns that hold a value of the row (the first ones; none is written after a mismatch).
    written: usize,
    /// The row's next sequence (its entry in `shape`).
    seq: usize,
    /// The open sequences: their entries in `shape` and their elements so far.
    open: Vec<(usize, usize)>,
    /// The field path of the leaf, kept in the first row only (the columns' names).
    path: Vec<Segment>,
    /// The row does not have the batch's shape.
    mismatch: bool,
    /// A column whose kind the row's value does not have.
    changed: Option<usize>,
}

#[derive(Clone, Copy, Debug)]
enum Segment {
    Field(&'static str),
    Index(usize),
}

/// What [`BatchBuilder::push`] did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Pushed {
    /// The row is in the batch.
    Added,
    /// The row has another shape than the batch's rows: take the batch, then push it again.
    Reshaped,
}

impl BatchBuilder {
    /// Rows in the batch so far.
    pub fn rows(&self) -> u32 {
        self.rows
    }

    /// Adds one row: the `header` fields under `header.` and the fields of `message`.
    pub fn push<H: Serialize, M: Serialize>(
        &mut self,
        header: &H,
        message: &M,
    ) -> Result<Pushed, ColumnError> {
        let f = &mut self.fill;
        f.begin(self.rows as usize);
        if let Err(e) = f.row(header, message) {
            f.rollback();
            return Err(e);
        }
        if f.mismatch {
            f.rollback();
            return Ok(Pushed::Reshaped);
        }
        if let Some(i) = f.changed {
            f.rollback();
            return Err(ColumnError::Unsupported(format!(
                "column {} changes its type",
                f.columns[i].name
            )));
        }
        if f.first() {
            f.columns.truncate(f.leaf);
        }
        self.rows += 1;
        Ok(Pushed::Added)
    }

    /// The batch so far (none if empty); the builder starts a new one.
    pub fn take(&mut self) -> Option<ColumnBatch> {
        if self.rows == 0 {
            return None;
        }
        let rows = std::mem::take(&mut self.rows);
        let columns = self.fill.columns.iter_mut().map(Building::take).collect();
        Some(ColumnBatch { rows, columns })
    }
}

impl Fill {
    fn first(&self) -> bool {
        self.row == 0
    }

    fn begin(&mut self, row: usize) {
        self.row = row;
        self.leaf = 0;
        self.written = 0;
        self.seq = 0;
        self.open.clear();
        self.path.clear();
        self.mismatch = false;
        self.changed = None;
        if row == 0 {
            self.shape.clear();
        }
    }

    fn row<H: Serialize, M: Serialize>(
        &mut self,
        header: &H,
        message: &M,
    ) -> Result<(), ColumnError> {
        self.field("header", header)?;
        message.serialize(&mut *self)?;
        let complete = self.leaf == self.columns.len() && self.seq == self.shape.len();
        self.mismatch |= !self.first() && !complete;
        Ok(())
    }

    /// Takes the row's values back out of the columns (a row of another shape, a failure).
    fn rollback(&mut self) {
        if self.first() {
            self.columns.truncate(0);
            self.shape.clear();
            return;
        }
        for c in &mut self.columns[..self.written] {
            c.undo();
        }
    }

    fn field<T: Serialize + ?Sized>(
        &mut self,
        key: &'static str,
        v: &T,
    ) -> Result<(), ColumnError> {
        self.nested(Segment::Field(key), v)
    }

    /// Serializes `v` one segment deeper in the path (kept for the first row's names only).
    fn nested<T: Serialize + ?Sized>(&mut self, at: Segment, v: &T) -> Result<(), ColumnError> {
        if self.first() {
            self.path.push(at);
        }
        v.serialize(&mut *self)?;
        if self.first() {
            self.path.pop();
        }
        Ok(())
    }

    #[inline]
    fn leaf(&mut self, kind: Option<ColumnKind>, bits: u64) -> Result<(), ColumnError> {
        let i = self.leaf;
        self.leaf += 1;
        if self.first() {
            self.open_column(i);
        }
        if self.mismatch || self.changed.is_some() {
            return Ok(());
        }
        let row = self.row;
        match self.columns.get_mut(i).map(|c| c.add(kind, bits, row)) {
            Some(true) => self.written += 1,
            Some(false) => self.changed = Some(i),
            None => self.mismatch = true,
        }
        Ok(())
    }

    /// Column `i` of a new batch, named by the leaf's path (its buffers kept from the last).
    #[cold]
    #[inline(never)]
    fn open_column(&mut self, i: usize) {
        let mut name = String::new();
        for (k, s) in self.path.iter().enumerate() {
            if k > 0 {
                name.push('.');
            }
            match s {
                Segment::Field(f) => name.push_str(f),
                Segment::Index(n) => name.push_str(&n.to_string()),
            }
        }
        if i == self.columns.len() {
            self.columns.push(Building::default());
        }
        let c = &mut self.columns[i];
        c.name = name;
        c.kind = None;
        c.sparse = false;
        c.present.clear();
        c.values.clear();
        c.labels.clear();
    }

    fn start_seq(&mut self) {
        let s = self.seq;
        self.seq += 1;
        if self.first() {
            self.shape.push(0);
        } else if s >= self.shape.len() {
            self.mismatch = true;
        }
        self.open.push((s, 0));
    }

    fn end_seq(&mut self) {
        let Some((s, n)) = self.open.pop() else {
            return;
        };
        if self.first() {
            self.shape[s] = n;
        } else if self.shape.get(s) != Some(&n) {
            self.mismatch = true;
        }
    }

    fn element<T: Serialize + ?Sized>(&mut self, v: &T) -> Result<(), ColumnError> {
        let Some(open) = self.open.last_mut() else {
            return unsupported("sequence element outside a sequence");
        };
        let (s, n) = *open;
        open.1 += 1;
        // A longer sequence than the batch's: its extra elements must not fill the next columns.
        if !self.first() && self.shape.get(s).is_none_or(|&len| n >= len) {
            self.mismatch = true;
        }
        self.nested(Segment::Index(n), v)
    }
}

/// `values` as deltas (integers, in place) and byte-stream split: byte `j` of value `i` at
/// `j * n + i`, one byte plane after the other.
fn encode_values(values: &mut [u64], kind: ColumnKind) -> bytes::Bytes {
    if kind != ColumnKind::F64 {
        let mut prev = 0u64;
        for v in values.iter_mut() {
            let d = v.wrapping_sub(prev);
            prev = *v;
            *v = d;
        }
    }
    let n = values.len();
    let mut out = vec![0u8; 8 * n];
    let mut blocks = values.chunks_exact(8);
    let mut i = 0;
    for block in &mut blocks {
        let mut rows = [0u64; 8];
        rows.copy_from_slice(block);
        transpose_bytes(&mut rows);
        for (j, w) in rows.iter().enumerate() {
            out[j * n + i..j * n + i + 8].copy_from_slice(&w.to_le_bytes());
        }
        i += 8;
    }
    for (k, &w) in blocks.remainder().iter().enumerate() {
        for (j, b) in w.to_le_bytes().into_iter().enumerate() {
            out[j * n + i + k] = b;
        }
    }
    out.into()
}

/// Transposes an 8 × 8 byte matrix held as 8 little-endian rows: byte `i` of row `j` becomes
/// byte `j` of row `i` (2 × 2 blocks of bytes, then of pairs, then of quads swapped in place:
/// 8 stores per 8 values instead of 64).
fn transpose_bytes(r: &mut [u64; 8]) {
    const STAGES: [(usize, u32, u64); 3] = [
        (1, 8, 0x00FF_00FF_00FF_00FF),
        (2, 16, 0x0000_FFFF_0000_FFFF),
        (4, 32, 0x0000_0000_FFFF_FFFF),
    ];
    for (d, shift, mask) in STAGES {
        for i in (0..8).filter(|i| i & d == 0) {
            let t = ((r[i] >> shift) ^ r[i + d]) & mask;
            r[i + d] ^= t;
            r[i] ^= t << shift;
        }
    }
}

/// The values of a column's `data` (`n` of them), undoing the split and the deltas.
pub(crate) fn decode_values(data: &[u8], kind: ColumnKind) -> Option<Vec<u64>> {
    if !data.len().is_multiple_of(8) {
        return None;
    }
    let n = data.len() / 8;
    let mut prev = 0u64;
    let values = (0..n)
        .map(|i| {
            let mut b = [0u8; 8];
            for (j, byte) in b.iter_mut().enumerate() {
                *byte = data[j * n + i];
            }
            let w = u64::from_le_bytes(b);
            if kind == ColumnKind::F64 {
                w
            } else {
                prev = prev.wrapping_add(w);
                prev
            }
        })
        .collect();
    Some(values)
}

fn unsupported<T>(what: &str) -> Result<T, ColumnError> {
    Err(ColumnError::Unsupported(format!(
        "a {what} cannot be a column"
    )))
}

#[cfg(test)]
mod tests {
    use std::io::Cursor;

    use proptest::prelude::*;
    use sbw_schemas::{ControllerTelemetry, SensorSample, SensorStatus, Theta};

    use super::*;
    use crate::recorder::decode::Decoder;
    use crate::recorder::format::{Envelope, RecordHeader};

    fn header(k: u32) -> RecordHeader {
        RecordHeader {
            source: 1,
            sequence: k,
            sim_time_ns: u64::from(k) * 100_000,
            mono_time_ns: 5_000_000_000 + u64::from(k) * 99_731,
        }
    }

    /// The batches of `builder` written by the Foxglove SDK into an MCAP file, read back row by
    /// row.
    fn write_and_read<T>(batches: Vec<ColumnBatch>) -> Vec<Envelope<T>>
    where
        T: serde::de::DeserializeOwned,
    {
        let ctx = foxglove::Context::new();
        let file = foxglove::McapWriter::new()
            .context(&ctx)
            .create(Cursor::new(Vec::new()))
            .unwrap();
        let channel = foxglove::ChannelBuilder::new("sbw/t/x")
            .context(&ctx)
            .build::<ColumnBatch>();
        for b in &batches {
            channel.log(b);
        }
        let bytes = file.close().unwrap().into_inner();
        let mut decoder = Decoder::new();
        let mut rows = Vec::new();
        for m in mcap::MessageStream::new(&bytes).unwrap() {
            let m = m.unwrap();
            assert_eq!(m.channel.schema.as_ref().unwrap().name, BATCH_SCHEMA);
            rows.extend(decoder.rows::<Envelope<T>>(&m).unwrap());
        }
        rows
    }

    fn sensor(angle: f64, opt: Option<f64>, k: u32) -> SensorSample {
        SensorSample {
            steering_angle: angle,
            motor_angle: opt,
            motor_velocity: None,
            status: if k.is_multiple_of(3) {
                SensorStatus::Degraded
            } else {
                SensorStatus::Ok
            },
            friction_torque: opt.map(|v| -v),
        }
    }

    proptest! {
        #[test]
        fn sensor_rows_read_back_bit_for_bit(
            values in prop::collection::vec((any::<f64>(), prop::option::of(-1e6f64..1e6)), 1..300),
            per_batch in 1usize..64,
        ) {
            let mut b = BatchBuilder::default();
            let mut batches = Vec::new();
            let mut sent = Vec::new();
            for (k, (angle, opt)) in values.iter().enumerate() {
                let k = k as u32;
                let s = sensor(*angle, *opt, k);
                prop_assert_eq!(b.push(&header(k), &s).unwrap(), Pushed::Added);
                sent.push((header(k), s));
                if b.rows() as usize >= per_batch {
                    batches.extend(b.take());
                }
            }
            batches.extend(b.take());
            let back = write_and_read::<SensorSample>(batches);
            prop_assert_eq!(back.len(), sent.len());
            for (e, (h, s)) in back.iter().zip(&sent) {
                prop_assert_eq!(e.header, *h);
                prop_assert_eq!(e.message.steering_angle.to_bits(), s.steering_angle.to_bits());
                prop_assert_eq!(e.message.motor_angle, s.motor_angle);
                prop_assert_eq!(e.message.motor_velocity, None);
                prop_assert_eq!(e.message.status, s.status);
                prop_assert_eq!(e.message.friction_torque, s.friction_torque);
            }
        }
    }

    #[test]
    fn a_longer_theta_starts_a_new_batch() {
        let t = |n: usize, k: u32| ControllerTelemetry {
            answers: k,
            e: f64::NAN,
            e_hat: [1.5, f64::NEG_INFINITY],
            theta: Theta::from_slice(&vec![f64::from(k); n]).unwrap(),
            ..ControllerTelemetry::default()
        };
        let mut b = BatchBuilder::default();
        assert_eq!(b.push(&header(0), &t(5, 0)).unwrap(), Pushed::Added);
        assert_eq!(b.push(&header(1), &t(5, 1)).unwrap(), Pushed::Added);
        assert_eq!(b.push(&header(2), &t(7, 2)).unwrap(), Pushed::Reshaped);
        let first = b.take().unwrap();
        assert_eq!(first.rows, 2);
        assert_eq!(b.push(&header(2), &t(7, 2)).unwrap(), Pushed::Added);
        let names: Vec<&str> = first.columns.iter().map(|c| c.name.as_str()).collect();
        assert!(names.contains(&"header.sequence"), "{names:?}");
        assert!(names.contains(&"e_hat.1"), "{names:?}");
        assert!(names.contains(&"theta.4"), "{names:?}");
        let back = write_and_read::<ControllerTelemetry>(vec![first, b.take().unwrap()]);
        assert_eq!(back.len(), 3);
        assert_eq!(back[2].message.theta.len(), 7);
        assert_eq!(back[1].message.theta.as_slice(), &[1.0; 5]);
        assert!(back[0].message.e.is_nan());
        assert_eq!(back[2].message.e_hat, [1.5, f64::NEG_INFINITY]);
        assert_eq!(back[2].message.answers, 2);
    }

    /// PID and NASTSM publish no Θ: the batch has no `theta.*` column, and its rows read back
    /// with an empty Θ.
    #[test]
    fn an_empty_theta_reads_back_empty() {
        let t = |k: u32| ControllerTelemetry {
            answers: k,
            tau_c: f64::from(k),
            ..ControllerTelemetry::default()
        };
        let mut b = BatchBuilder::default();
        for k in 0..3 {
            assert_eq!(b.push(&header(k), &t(k)).unwrap(), Pushed::Added);
        }
        let batch = b.take().unwrap();
        assert!(batch.columns.iter().all(|c| !c.name.starts_with("theta")));
        let back = write_and_read::<ControllerTelemetry>(vec![batch]);
        assert_eq!(back.len(), 3);
        assert!(back.iter().all(|e| e.message.theta.is_empty()));
        assert_eq!(back[2].message.tau_c, 2.0);
    }

    proptest! {
        /// Byte `j` of value `i` at `j * n + i`, for every length (whole blocks of 8 and the
        /// rest).
        #[test]
        fn values_are_split_into_byte_planes(values in prop::collection::vec(any::<u64>(), 0..40)) {
            let n = values.len();
            let data = encode_values(&mut values.clone(), ColumnKind::F64);
            prop_assert_eq!(data.len(), 8 * n);
            for (i, v) in values.iter().enumerate() {
                for (j, b) in v.to_le_bytes().into_iter().enumerate() {
                    prop_assert_eq!(data[j * n + i], b);
                }
            }
            prop_assert_eq!(decode_values(&data, ColumnKind::F64).unwrap(), values);
        }
    }

    #[test]
    fn integer_columns_hold_deltas_and_wrap() {
        let v = [u64::MAX, 0, 7, 7, 7, 3];
        let data = encode_values(&mut v.clone(), ColumnKind::Uint);
        assert_eq!(decode_values(&data, ColumnKind::Uint).unwrap(), v);
        let f = [0.1f64.to_bits(), f64::NAN.to_bits()];
        let data = encode_values(&mut f.clone(), ColumnKind::F64);
        // Byte-stream split: byte j of value i at j * n + i.
        assert_eq!(data[1], f64::NAN.to_bits().to_le_bytes()[0]);
        assert_eq!(decode_values(&data, ColumnKind::F64).unwrap(), f);
        assert!(decode_values(&[0u8; 7], ColumnKind::F64).is_none());
    }

    /// A row of another shape or with a value of another kind leaves the batch as it was.
    #[test]
    fn a_refused_row_leaves_the_batch_as_it_was() {
        #[derive(Serialize)]
        #[serde(untagged)]
        enum Value {
            F(f64),
            U(u64),
        }
        #[derive(Serialize)]
        enum Mode {
            On,
        }
        #[derive(Serialize)]
        struct Row {
            a: Option<f64>,
            v: Value,
            s: Vec<f64>,
            b: f64,
            m: Mode,
        }
        let row = |a, v, s: &[f64], b| Row {
            a,
            v,
            s: s.to_vec(),
            b,
            m: Mode::On,
        };
        let mut b = BatchBuilder::default();
        let ok = |b: &mut BatchBuilder, r: &Row| b.push(&header(0), r).unwrap();
        assert_eq!(
            ok(&mut b, &row(Some(1.0), Value::F(2.0), &[3.0, 4.0], 5.0)),
            Pushed::Added
        );
        assert_eq!(
            ok(&mut b, &row(None, Value::F(6.0), &[7.0, 8.0], 9.0)),
            Pushed::Added
        );
        let shorter = row(None, Value::F(0.0), &[1.0], 2.0);
        assert_eq!(ok(&mut b, &shorter), Pushed::Reshaped);
        let longer = row(Some(0.0), Value::F(0.0), &[1.0, 2.0, 3.0], 4.0);
        assert_eq!(ok(&mut b, &longer), Pushed::Reshaped);
        let err = b
            .push(&header(0), &row(None, Value::U(1), &[1.0, 2.0], 3.0))
            .unwrap_err();
        assert!(
            err.to_string().contains("column v changes its type"),
            "{err}"
        );
        assert_eq!(b.rows(), 2);
        assert_eq!(
            ok(
                &mut b,
                &row(Some(10.0), Value::F(11.0), &[12.0, 13.0], 14.0)
            ),
            Pushed::Added
        );
        let batch = b.take().unwrap();
        let column = |name: &str| {
            let c = batch.columns.iter().find(|c| c.name == name).unwrap();
            let values = decode_values(&c.data, c.kind).unwrap();
            (
                values.into_iter().map(f64::from_bits).collect::<Vec<_>>(),
                c.present.to_vec(),
            )
        };
        assert_eq!(batch.rows, 3);
        assert_eq!(
            batch.columns.len(),
            10,
            "4 header fields, a, v, s.0, s.1, b, m"
        );
        assert_eq!(column("a"), (vec![1.0, 10.0], vec![1, 0, 1]));
        assert_eq!(column("v"), (vec![2.0, 6.0, 11.0], vec![]));
        assert_eq!(column("s.1"), (vec![4.0, 8.0, 13.0], vec![]));
        assert_eq!(column("b"), (vec![5.0, 9.0, 14.0], vec![]));
        // The shorter row's enum fell on b's place before it was refused: no label there.
        let labels = |name: &str| {
            &batch
                .columns
                .iter()
                .find(|c| c.name == name)
                .unwrap()
                .labels
        };
        assert!(labels("b").is_empty(), "{:?}", labels("b"));
        assert_eq!(labels("m"), &["On".to_owned()]);
        // The next batch starts with the shape of its first row.
        assert_eq!(ok(&mut b, &longer), Pushed::Added);
        assert_eq!(b.take().unwrap().columns.len(), 11);
    }

    #[test]
    fn a_string_field_is_refused() {
        #[derive(Serialize)]
        struct S {
            name: String,
        }
        let mut b = BatchBuilder::default();
        let err = b.push(&header(0), &S { name: "x".into() }).unwrap_err();
        assert!(err.to_string().contains("string"), "{err}");
    }
}
