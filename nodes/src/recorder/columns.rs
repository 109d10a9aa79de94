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
use serde::ser::{self, Impossible};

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

/// One value of a row: its kind (none when absent) and 8 bytes.
#[derive(Clone, Copy, Debug)]
struct Cell {
    kind: Option<ColumnKind>,
    bits: u64,
}

/// A column being filled.
#[derive(Debug, Default)]
struct Building {
    name: String,
    kind: Option<ColumnKind>,
    present: Vec<u8>,
    values: Vec<u64>,
    labels: Vec<String>,
}

/// Collects rows of one topic into a [`ColumnBatch`]; no allocation per row once its columns
/// exist.
#[derive(Debug, Default)]
pub struct BatchBuilder {
    columns: Vec<Building>,
    rows: u32,
    /// The sequence lengths of the batch's rows, in field order: a row of another shape (a
    /// longer Θ) starts a new batch.
    shape: Vec<usize>,
    scratch: Row,
}

/// One row as serialized, before it joins the batch.
#[derive(Debug, Default)]
struct Row {
    cells: Vec<Cell>,
    shape: Vec<usize>,
    /// Column names and enum labels, collected for the first row of a batch only.
    names: Option<Vec<String>>,
    labels: Vec<(usize, u32, &'static str)>,
    path: Vec<Segment>,
    /// The open sequences: their entries in `shape`.
    open: Vec<usize>,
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
        let first = self.rows == 0;
        let row = &mut self.scratch;
        row.cells.clear();
        row.shape.clear();
        row.labels.clear();
        row.names = first.then(Vec::new);
        row.open.clear();
        row.path.clear();
        row.path.push(Segment::Field("header"));
        header.serialize(&mut *row)?;
        row.path.clear();
        message.serialize(&mut *row)?;
        if first {
            let names = self.scratch.names.take().unwrap_or_default();
            self.start(names);
        } else if self.scratch.shape != self.shape || self.scratch.cells.len() != self.columns.len()
        {
            return Ok(Pushed::Reshaped);
        }
        self.append()?;
        Ok(Pushed::Added)
    }

    fn start(&mut self, names: Vec<String>) {
        self.columns.resize_with(names.len(), Building::default);
        for (c, name) in self.columns.iter_mut().zip(names) {
            *c = Building {
                name,
                ..Building::default()
            };
        }
        self.shape.clone_from(&self.scratch.shape);
    }

    fn append(&mut self) -> Result<(), ColumnError> {
        let row = &self.scratch;
        for &(col, index, label) in &row.labels {
            let labels = &mut self.columns[col].labels;
            let i = index as usize;
            if labels.len() <= i {
                labels.resize(i + 1, String::new());
            }
            if labels[i].is_empty() {
                labels[i] = label.to_owned();
            }
        }
        for (c, cell) in self.columns.iter_mut().zip(&row.cells) {
            match (c.kind, cell.kind) {
                (_, None) => {}
                (None, k) => c.kind = k,
                (Some(a), Some(b)) if a == b => {}
                (Some(_), Some(_)) => {
                    return Err(ColumnError::Unsupported(format!(
                        "column {} changes its type",
                        c.name
                    )));
                }
            }
            if cell.kind.is_some() {
                c.values.push(cell.bits);
            }
            c.present.push(u8::from(cell.kind.is_some()));
        }
        self.rows += 1;
        Ok(())
    }

    /// The batch so far (none if empty); the builder starts a new one.
    pub fn take(&mut self) -> Option<ColumnBatch> {
        if self.rows == 0 {
            return None;
        }
        let rows = std::mem::take(&mut self.rows);
        let columns = self
            .columns
            .iter_mut()
            .map(|c| {
                let kind = c.kind.unwrap_or(ColumnKind::F64);
                let all = c.values.len() == c.present.len();
                let column = Column {
                    name: std::mem::take(&mut c.name),
                    kind,
                    present: if all {
                        bytes::Bytes::new()
                    } else {
                        bytes::Bytes::copy_from_slice(&c.present)
                    },
                    data: encode_values(&c.values, kind),
                    labels: std::mem::take(&mut c.labels),
                };
                c.values.clear();
                c.present.clear();
                c.kind = None;
                column
            })
            .collect();
        Some(ColumnBatch { rows, columns })
    }
}

/// `values` as deltas (integers) and byte-stream split.
fn encode_values(values: &[u64], kind: ColumnKind) -> bytes::Bytes {
    let n = values.len();
    let mut out = vec![0u8; 8 * n];
    let mut prev = 0u64;
    for (i, &v) in values.iter().enumerate() {
        let w = if kind == ColumnKind::F64 {
            v
        } else {
            let d = v.wrapping_sub(prev);
            prev = v;
            d
        };
        for (j, b) in w.to_le_bytes().into_iter().enumerate() {
            out[j * n + i] = b;
        }
    }
    out.into()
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

impl Row {
    fn leaf(&mut self, kind: Option<ColumnKind>, bits: u64) {
        if let Some(names) = &mut self.names {
            let mut name = String::new();
            for (i, s) in self.path.iter().enumerate() {
                if i > 0 {
                    name.push('.');
                }
                match s {
                    Segment::Field(f) => name.push_str(f),
                    Segment::Index(k) => name.push_str(&k.to_string()),
                }
            }
            names.push(name);
        }
        self.cells.push(Cell { kind, bits });
    }

    fn element<T: Serialize + ?Sized>(&mut self, v: &T) -> Result<(), ColumnError> {
        let Some(&seq) = self.open.last() else {
            return unsupported("sequence element outside a sequence");
        };
        let n = self.shape[seq];
        self.shape[seq] += 1;
        self.path.push(Segment::Index(n));
        v.serialize(&mut *self)?;
        self.path.pop();
        Ok(())
    }
}

fn unsupported<T>(what: &str) -> Result<T, ColumnError> {
    Err(ColumnError::Unsupported(format!(
        "a {what} cannot be a column"
    )))
}

impl ser::Serializer for &mut Row {
    type Ok = ();
    type Error = ColumnError;
    type SerializeSeq = Self;
    type SerializeTuple = Self;
    type SerializeTupleStruct = Self;
    type SerializeTupleVariant = Impossible<(), ColumnError>;
    type SerializeMap = Impossible<(), ColumnError>;
    type SerializeStruct = Self;
    type SerializeStructVariant = Impossible<(), ColumnError>;

    fn serialize_bool(self, v: bool) -> Result<(), ColumnError> {
        self.leaf(Some(ColumnKind::Bool), u64::from(v));
        Ok(())
    }
    fn serialize_i8(self, v: i8) -> Result<(), ColumnError> {
        self.serialize_i64(v.into())
    }
    fn serialize_i16(self, v: i16) -> Result<(), ColumnError> {
        self.serialize_i64(v.into())
    }
    fn serialize_i32(self, v: i32) -> Result<(), ColumnError> {
        self.serialize_i64(v.into())
    }
    fn serialize_i64(self, v: i64) -> Result<(), ColumnError> {
        self.leaf(Some(ColumnKind::Int), v as u64);
        Ok(())
    }
    fn serialize_u8(self, v: u8) -> Result<(), ColumnError> {
        self.serialize_u64(v.into())
    }
    fn serialize_u16(self, v: u16) -> Result<(), ColumnError> {
        self.serialize_u64(v.into())
    }
    fn serialize_u32(self, v: u32) -> Result<(), ColumnError> {
        self.serialize_u64(v.into())
    }
    fn serialize_u64(self, v: u64) -> Result<(), ColumnError> {
        self.leaf(Some(ColumnKind::Uint), v);
        Ok(())
    }
    fn serialize_f32(self, v: f32) -> Result<(), ColumnError> {
        self.serialize_f64(v.into())
    }
    fn serialize_f64(self, v: f64) -> Result<(), ColumnError> {
        self.leaf(Some(ColumnKind::F64), v.to_bits());
        Ok(())
    }
    fn serialize_char(self, _: char) -> Result<(), ColumnError> {
        unsupported("char")
    }
    fn serialize_str(self, _: &str) -> Result<(), ColumnError> {
        unsupported("string")
    }
    fn serialize_bytes(self, _: &[u8]) -> Result<(), ColumnError> {
        unsupported("byte string")
    }
    fn serialize_none(self) -> Result<(), ColumnError> {
        self.leaf(None, 0);
        Ok(())
    }
    fn serialize_some<T: Serialize + ?Sized>(self, v: &T) -> Result<(), ColumnError> {
        v.serialize(self)
    }
    fn serialize_unit(self) -> Result<(), ColumnError> {
        unsupported("unit")
    }
    fn serialize_unit_struct(self, _: &'static str) -> Result<(), ColumnError> {
        unsupported("unit struct")
    }
    fn serialize_unit_variant(
        self,
        _: &'static str,
        index: u32,
        variant: &'static str,
    ) -> Result<(), ColumnError> {
        self.labels.push((self.cells.len(), index, variant));
        self.leaf(Some(ColumnKind::Enum), index.into());
        Ok(())
    }
    fn serialize_newtype_struct<T: Serialize + ?Sized>(
        self,
        _: &'static str,
        v: &T,
    ) -> Result<(), ColumnError> {
        v.serialize(self)
    }
    fn serialize_newtype_variant<T: Serialize + ?Sized>(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: &T,
    ) -> Result<(), ColumnError> {
        unsupported("data-carrying enum")
    }
    fn serialize_seq(self, _: Option<usize>) -> Result<Self, ColumnError> {
        self.open.push(self.shape.len());
        self.shape.push(0);
        Ok(self)
    }
    fn serialize_tuple(self, _: usize) -> Result<Self, ColumnError> {
        self.serialize_seq(None)
    }
    fn serialize_tuple_struct(self, _: &'static str, _: usize) -> Result<Self, ColumnError> {
        self.serialize_seq(None)
    }
    fn serialize_tuple_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeTupleVariant, ColumnError> {
        unsupported("data-carrying enum")
    }
    fn serialize_map(self, _: Option<usize>) -> Result<Self::SerializeMap, ColumnError> {
        unsupported("map")
    }
    fn serialize_struct(self, _: &'static str, _: usize) -> Result<Self, ColumnError> {
        Ok(self)
    }
    fn serialize_struct_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeStructVariant, ColumnError> {
        unsupported("data-carrying enum")
    }
}

impl ser::SerializeSeq for &mut Row {
    type Ok = ();
    type Error = ColumnError;
    fn serialize_element<T: Serialize + ?Sized>(&mut self, v: &T) -> Result<(), ColumnError> {
        self.element(v)
    }
    fn end(self) -> Result<(), ColumnError> {
        self.open.pop();
        Ok(())
    }
}

impl ser::SerializeTuple for &mut Row {
    type Ok = ();
    type Error = ColumnError;
    fn serialize_element<T: Serialize + ?Sized>(&mut self, v: &T) -> Result<(), ColumnError> {
        self.element(v)
    }
    fn end(self) -> Result<(), ColumnError> {
        self.open.pop();
        Ok(())
    }
}

impl ser::SerializeTupleStruct for &mut Row {
    type Ok = ();
    type Error = ColumnError;
    fn serialize_field<T: Serialize + ?Sized>(&mut self, v: &T) -> Result<(), ColumnError> {
        self.element(v)
    }
    fn end(self) -> Result<(), ColumnError> {
        self.open.pop();
        Ok(())
    }
}

impl ser::SerializeStruct for &mut Row {
    type Ok = ();
    type Error = ColumnError;
    fn serialize_field<T: Serialize + ?Sized>(
        &mut self,
        key: &'static str,
        v: &T,
    ) -> Result<(), ColumnError> {
        self.path.push(Segment::Field(key));
        v.serialize(&mut **self)?;
        self.path.pop();
        Ok(())
    }
    fn end(self) -> Result<(), ColumnError> {
        Ok(())
    }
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

    #[test]
    fn integer_columns_hold_deltas_and_wrap() {
        let v = [u64::MAX, 0, 7, 7, 7, 3];
        let data = encode_values(&v, ColumnKind::Uint);
        assert_eq!(decode_values(&data, ColumnKind::Uint).unwrap(), v);
        let f = [0.1f64.to_bits(), f64::NAN.to_bits()];
        let data = encode_values(&f, ColumnKind::F64);
        // Byte-stream split: byte j of value i at j * n + i.
        assert_eq!(data[1], f64::NAN.to_bits().to_le_bytes()[0]);
        assert_eq!(decode_values(&data, ColumnKind::F64).unwrap(), f);
        assert!(decode_values(&[0u8; 7], ColumnKind::F64).is_none());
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
