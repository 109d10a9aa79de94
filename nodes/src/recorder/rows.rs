//! Reading a [`ColumnBatch`](super::columns::ColumnBatch) back, row by row through serde: row
//! `i` is a map of the columns' field paths (`header.sequence` is the field `sequence` of the
//! map `header`, `theta.3` the fourth element of the sequence `theta`) with the row's values.

use std::collections::BTreeMap;

use serde::Deserialize;
use serde::de::value::{Error as DeError, MapDeserializer, SeqDeserializer};
use serde::de::{Error as _, IntoDeserializer, Visitor};
use serde::forward_to_deserialize_any;

use super::columns::{ColumnKind, decode_values};

/// A batch as decoded from its protobuf message.
#[derive(Debug, Deserialize)]
pub(crate) struct BatchWire {
    rows: u32,
    #[serde(default)]
    columns: Vec<ColumnWire>,
}

#[derive(Debug, Deserialize)]
struct ColumnWire {
    name: String,
    kind: ColumnKind,
    #[serde(default)]
    present: Bytes,
    #[serde(default)]
    data: Bytes,
    #[serde(default)]
    labels: Vec<String>,
}

/// A protobuf `bytes` field.
#[derive(Debug, Default)]
struct Bytes(Vec<u8>);

impl<'de> Deserialize<'de> for Bytes {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl Visitor<'_> for V {
            type Value = Bytes;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("bytes")
            }
            fn visit_bytes<E: serde::de::Error>(self, v: &[u8]) -> Result<Bytes, E> {
                Ok(Bytes(v.to_vec()))
            }
        }
        d.deserialize_bytes(V)
    }
}

/// One column's values by row (none where absent).
#[derive(Debug)]
struct Values {
    kind: ColumnKind,
    labels: Vec<String>,
    cells: Vec<Option<u64>>,
}

/// The field paths of the columns as a tree.
#[derive(Debug)]
enum Node {
    Leaf(usize),
    Struct(Vec<(String, Node)>),
    Seq(Vec<Node>),
}

/// A decoded batch: its rows can be read as any serde type.
#[derive(Debug)]
pub(crate) struct BatchRows {
    rows: usize,
    columns: Vec<Values>,
    tree: Node,
}

impl BatchRows {
    /// Checks the columns against `rows` and builds the tree of their paths.
    pub(crate) fn new(wire: BatchWire) -> Result<Self, String> {
        let rows = wire.rows as usize;
        let mut columns = Vec::with_capacity(wire.columns.len());
        let mut paths = Vec::with_capacity(wire.columns.len());
        for c in wire.columns {
            let values = decode_values(&c.data.0, c.kind)
                .ok_or_else(|| format!("column {}: data is not 8-byte values", c.name))?;
            let present = c.present.0;
            let cells: Vec<Option<u64>> = if present.is_empty() {
                values.into_iter().map(Some).collect()
            } else if present.iter().filter(|&&p| p != 0).count() == values.len() {
                let mut it = values.into_iter();
                present
                    .iter()
                    .map(|&p| if p != 0 { it.next() } else { None })
                    .collect()
            } else {
                return Err(format!(
                    "column {}: presence does not match its values",
                    c.name
                ));
            };
            if cells.len() != rows {
                return Err(format!(
                    "column {}: {} values for {rows} rows",
                    c.name,
                    cells.len()
                ));
            }
            paths.push(c.name);
            columns.push(Values {
                kind: c.kind,
                labels: c.labels,
                cells,
            });
        }
        let tree = tree(&paths)?;
        Ok(Self {
            rows,
            columns,
            tree,
        })
    }

    /// Rows in the batch.
    pub(crate) fn len(&self) -> usize {
        self.rows
    }

    /// Row `row` as a serde deserializer.
    pub(crate) fn row(&self, row: usize) -> RowDe<'_> {
        RowDe {
            batch: self,
            node: &self.tree,
            row,
        }
    }
}

/// The tree of `paths` (`a.b`, `a.c`, `t.0`, `t.1`): a struct whose keys are all indices
/// 0..n is a sequence.
fn tree(paths: &[String]) -> Result<Node, String> {
    #[derive(Default)]
    struct Build {
        leaf: Option<usize>,
        children: BTreeMap<String, Build>,
        order: Vec<String>,
    }
    fn insert(b: &mut Build, mut parts: std::str::Split<'_, char>, col: usize) {
        match parts.next() {
            None => b.leaf = Some(col),
            Some(p) => {
                if !b.children.contains_key(p) {
                    b.order.push(p.to_owned());
                }
                insert(b.children.entry(p.to_owned()).or_default(), parts, col);
            }
        }
    }
    fn finish(mut b: Build, path: &str) -> Result<Node, String> {
        if let Some(col) = b.leaf {
            return if b.children.is_empty() {
                Ok(Node::Leaf(col))
            } else {
                Err(format!("column {path} is also a parent"))
            };
        }
        let indices: Option<Vec<usize>> = b.order.iter().map(|k| k.parse().ok()).collect();
        if let Some(indices) = indices.filter(|i| !i.is_empty()) {
            let mut items = Vec::with_capacity(indices.len());
            for (want, key) in indices.iter().zip(&b.order) {
                if *want != items.len() {
                    return Err(format!("{path}: element {want} out of order"));
                }
                let child = b.children.remove(key).unwrap_or_default();
                items.push(finish(child, &format!("{path}.{key}"))?);
            }
            return Ok(Node::Seq(items));
        }
        let mut fields = Vec::with_capacity(b.order.len());
        for key in b.order {
            let child = b.children.remove(&key).unwrap_or_default();
            let node = finish(child, &format!("{path}.{key}"))?;
            fields.push((key, node));
        }
        Ok(Node::Struct(fields))
    }
    let mut root = Build::default();
    for (i, p) in paths.iter().enumerate() {
        insert(&mut root, p.split('.'), i);
    }
    finish(root, "")
}

/// One row below one node of the tree.
#[derive(Clone, Copy)]
pub(crate) struct RowDe<'a> {
    batch: &'a BatchRows,
    node: &'a Node,
    row: usize,
}

impl<'a> RowDe<'a> {
    fn at(self, node: &'a Node) -> Self {
        Self { node, ..self }
    }

    /// The leaf's column and value.
    fn leaf(&self) -> Option<(&'a Values, Option<u64>)> {
        match self.node {
            Node::Leaf(c) => {
                let v = &self.batch.columns[*c];
                Some((v, v.cells[self.row]))
            }
            _ => None,
        }
    }
}

impl<'de> IntoDeserializer<'de, DeError> for RowDe<'_> {
    type Deserializer = Self;
    fn into_deserializer(self) -> Self {
        self
    }
}

impl<'de> serde::Deserializer<'de> for RowDe<'_> {
    type Error = DeError;

    fn deserialize_any<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        match self.node {
            Node::Struct(fields) => visitor.visit_map(MapDeserializer::new(
                fields.iter().map(|(k, n)| (k.as_str(), self.at(n))),
            )),
            Node::Seq(items) => {
                visitor.visit_seq(SeqDeserializer::new(items.iter().map(|n| self.at(n))))
            }
            Node::Leaf(_) => {
                let Some((col, cell)) = self.leaf() else {
                    return Err(DeError::custom("not a value"));
                };
                let Some(bits) = cell else {
                    return visitor.visit_none();
                };
                match col.kind {
                    ColumnKind::F64 => visitor.visit_f64(f64::from_bits(bits)),
                    ColumnKind::Uint => visitor.visit_u64(bits),
                    ColumnKind::Int => visitor.visit_i64(bits as i64),
                    ColumnKind::Bool => visitor.visit_bool(bits != 0),
                    ColumnKind::Enum => match usize::try_from(bits)
                        .ok()
                        .and_then(|i| col.labels.get(i))
                        .filter(|l| !l.is_empty())
                    {
                        Some(label) => visitor.visit_str(label),
                        None => visitor.visit_u64(bits),
                    },
                }
            }
        }
    }

    fn deserialize_option<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        match self.leaf() {
            Some((_, None)) => visitor.visit_none(),
            _ => visitor.visit_some(self),
        }
    }

    fn deserialize_enum<V: Visitor<'de>>(
        self,
        _name: &'static str,
        _variants: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value, DeError> {
        let label = self.leaf().and_then(|(col, cell)| {
            let i = usize::try_from(cell?).ok()?;
            col.labels.get(i).filter(|l| !l.is_empty())
        });
        match label {
            Some(l) => visitor.visit_enum(l.as_str().into_deserializer()),
            None => Err(DeError::custom("an enum value without its name")),
        }
    }

    fn deserialize_newtype_struct<V: Visitor<'de>>(
        self,
        _name: &'static str,
        visitor: V,
    ) -> Result<V::Value, DeError> {
        visitor.visit_newtype_struct(self)
    }

    forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string bytes byte_buf
        unit unit_struct seq tuple tuple_struct map struct identifier ignored_any
    }
}
