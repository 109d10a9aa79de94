//! Reading a recording back: each message is decoded through the protobuf schema its channel
//! carries in the file (prost-reflect), then handed to serde, so a reader asks for
//! `Envelope<SensorSample>` and gets the wire message with its header, non-finite values
//! included. Fields are matched by name: a recording from a version with more fields still
//! reads.

use std::collections::HashMap;

use prost_reflect::{
    DescriptorPool, DynamicMessage, Kind, MessageDescriptor, ReflectMessage, Value,
};
use serde::de::value::{Error as DeError, MapDeserializer, SeqDeserializer};
use serde::de::{DeserializeOwned, Error as _, IntoDeserializer, Visitor};
use serde::forward_to_deserialize_any;

use super::columns::BATCH_SCHEMA;
use super::rows::{BatchRows, BatchWire};

/// Why a recorded message did not decode.
#[derive(Debug, thiserror::Error)]
pub enum DecodeError {
    /// The channel has no schema, or not a protobuf one.
    #[error("channel {topic}: no protobuf schema (encoding {encoding:?})")]
    NoSchema {
        /// The channel's topic.
        topic: String,
        /// The schema's encoding, if any.
        encoding: Option<String>,
    },
    /// The schema is not a valid descriptor set or lacks its message.
    #[error("schema {name}: {reason}")]
    BadSchema {
        /// The schema's name.
        name: String,
        /// What is wrong.
        reason: String,
    },
    /// The bytes are not a message of the schema.
    #[error("message on {topic}: {source}")]
    Protobuf {
        /// The channel's topic.
        topic: String,
        /// The protobuf decoder's error.
        source: prost_reflect::prost::DecodeError,
    },
    /// A column batch whose columns do not fit together.
    #[error("batch on {topic}: {reason}")]
    Batch {
        /// The channel's topic.
        topic: String,
        /// What is wrong.
        reason: String,
    },
    /// The message does not have the fields asked for.
    #[error("message on {topic}: {source}")]
    Fields {
        /// The channel's topic.
        topic: String,
        /// serde's error.
        source: DeError,
    },
}

/// Decodes recorded messages, one descriptor per schema.
#[derive(Debug, Default)]
pub struct Decoder {
    descriptors: HashMap<u16, MessageDescriptor>,
}

impl Decoder {
    /// A decoder with no schema read yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// `msg` as a `T` (usually `Envelope<WireMessage>`).
    pub fn decode<T: DeserializeOwned>(
        &mut self,
        msg: &mcap::Message<'_>,
    ) -> Result<T, DecodeError> {
        let desc = self.descriptor(msg)?;
        decode_message(&desc, &msg.channel.topic, msg.data.as_ref())
    }

    /// The rows of `msg` as `T`s: one for a message of a topic's own schema, `rows` for a
    /// [`ColumnBatch`](super::columns::ColumnBatch).
    pub fn rows<T: DeserializeOwned>(
        &mut self,
        msg: &mcap::Message<'_>,
    ) -> Result<Vec<T>, DecodeError> {
        let desc = self.descriptor(msg)?;
        let topic = &msg.channel.topic;
        if desc.full_name() != BATCH_SCHEMA {
            return Ok(vec![decode_message(&desc, topic, msg.data.as_ref())?]);
        }
        let wire: BatchWire = decode_message(&desc, topic, msg.data.as_ref())?;
        let batch = BatchRows::new(wire).map_err(|reason| DecodeError::Batch {
            topic: topic.clone(),
            reason,
        })?;
        (0..batch.len())
            .map(|i| {
                T::deserialize(batch.row(i)).map_err(|source| DecodeError::Fields {
                    topic: topic.clone(),
                    source,
                })
            })
            .collect()
    }

    fn descriptor(&mut self, msg: &mcap::Message<'_>) -> Result<MessageDescriptor, DecodeError> {
        let Some(schema) = msg
            .channel
            .schema
            .as_ref()
            .filter(|s| s.encoding == "protobuf")
        else {
            return Err(DecodeError::NoSchema {
                topic: msg.channel.topic.clone(),
                encoding: msg.channel.schema.as_ref().map(|s| s.encoding.clone()),
            });
        };
        if let Some(d) = self.descriptors.get(&schema.id) {
            return Ok(d.clone());
        }
        let d = message_descriptor(&schema.name, schema.data.as_ref())?;
        self.descriptors.insert(schema.id, d.clone());
        Ok(d)
    }
}

/// The message `name` of a protobuf schema: a serialized descriptor set, as an MCAP schema
/// record or a Foxglove WebSocket `advertise` (base64-decoded) carries it.
pub fn message_descriptor(
    name: &str,
    descriptor_set: &[u8],
) -> Result<MessageDescriptor, DecodeError> {
    let bad = |reason: String| DecodeError::BadSchema {
        name: name.to_owned(),
        reason,
    };
    let pool = DescriptorPool::decode(descriptor_set).map_err(|e| bad(e.to_string()))?;
    pool.get_message_by_name(name)
        .ok_or_else(|| bad("the descriptor set does not define it".into()))
}

/// One message of `topic` encoded with `desc`, as a `T` (fields matched by name).
pub fn decode_message<T: DeserializeOwned>(
    desc: &MessageDescriptor,
    topic: &str,
    data: &[u8],
) -> Result<T, DecodeError> {
    let dynamic =
        DynamicMessage::decode(desc.clone(), data).map_err(|source| DecodeError::Protobuf {
            topic: topic.to_owned(),
            source,
        })?;
    T::deserialize(MessageDe(dynamic)).map_err(|source| DecodeError::Fields {
        topic: topic.to_owned(),
        source,
    })
}

/// A decoded message as a serde map of its fields; a proto3 `optional` field that is absent is
/// left out (serde reads it as `None`).
struct MessageDe(DynamicMessage);

impl<'de> serde::Deserializer<'de> for MessageDe {
    type Error = DeError;

    fn deserialize_any<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        let m = self.0;
        let fields: Vec<(String, ValueDe)> = m
            .descriptor()
            .fields()
            .filter(|f| !f.field_descriptor_proto().proto3_optional() || m.has_field(f))
            .map(|f| {
                let value = m.get_field(&f).into_owned();
                (
                    f.name().to_owned(),
                    ValueDe {
                        value,
                        kind: f.kind(),
                    },
                )
            })
            .collect();
        visitor.visit_map(MapDeserializer::new(fields.into_iter()))
    }

    forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string bytes byte_buf
        option unit unit_struct newtype_struct seq tuple tuple_struct map struct enum
        identifier ignored_any
    }
}

/// One field's value with its type (an enum number is read by its name).
struct ValueDe {
    value: Value,
    kind: Kind,
}

impl ValueDe {
    fn enum_name(&self, n: i32) -> Option<String> {
        match &self.kind {
            Kind::Enum(e) => e.get_value(n).map(|v| v.name().to_owned()),
            _ => None,
        }
    }
}

impl<'de> IntoDeserializer<'de, DeError> for ValueDe {
    type Deserializer = Self;
    fn into_deserializer(self) -> Self {
        self
    }
}

impl<'de> serde::Deserializer<'de> for ValueDe {
    type Error = DeError;

    fn deserialize_any<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        match self.value {
            Value::Bool(b) => visitor.visit_bool(b),
            Value::I32(v) => visitor.visit_i32(v),
            Value::I64(v) => visitor.visit_i64(v),
            Value::U32(v) => visitor.visit_u32(v),
            Value::U64(v) => visitor.visit_u64(v),
            Value::F32(v) => visitor.visit_f32(v),
            Value::F64(v) => visitor.visit_f64(v),
            Value::String(ref s) => visitor.visit_str(s),
            Value::Bytes(ref b) => visitor.visit_bytes(b),
            Value::EnumNumber(n) => match self.enum_name(n) {
                Some(name) => visitor.visit_string(name),
                None => visitor.visit_i32(n),
            },
            Value::Message(m) => MessageDe(m).deserialize_any(visitor),
            Value::List(items) => {
                let kind = self.kind;
                let items = items.into_iter().map(move |value| ValueDe {
                    value,
                    kind: kind.clone(),
                });
                visitor.visit_seq(SeqDeserializer::new(items))
            }
            Value::Map(_) => Err(DeError::custom("map fields are not recorded")),
        }
    }

    fn deserialize_option<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        visitor.visit_some(self)
    }

    fn deserialize_enum<V: Visitor<'de>>(
        self,
        _name: &'static str,
        _variants: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value, DeError> {
        match self.value {
            Value::EnumNumber(n) => {
                let name = self
                    .enum_name(n)
                    .ok_or_else(|| DeError::custom(format!("enum number {n} has no name")))?;
                visitor.visit_enum(name.into_deserializer())
            }
            _ => self.deserialize_any(visitor),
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
