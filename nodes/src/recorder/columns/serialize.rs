//! The serde serializer that writes a row's leaves into the columns of its batch: every number,
//! bool, unit variant and `None` one leaf; structs, sequences, tuples and `Some` walked through;
//! strings, maps and data-carrying enums refused.

use serde::Serialize;
use serde::ser::{self, Impossible};

use super::{ColumnError, ColumnKind, Fill, unsupported};

impl ser::Serializer for &mut Fill {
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
        self.leaf(Some(ColumnKind::Bool), u64::from(v))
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
        self.leaf(Some(ColumnKind::Int), v as u64)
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
        self.leaf(Some(ColumnKind::Uint), v)
    }
    fn serialize_f32(self, v: f32) -> Result<(), ColumnError> {
        self.serialize_f64(v.into())
    }
    fn serialize_f64(self, v: f64) -> Result<(), ColumnError> {
        self.leaf(Some(ColumnKind::F64), v.to_bits())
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
        self.leaf(None, 0)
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
        let i = self.leaf;
        self.leaf(Some(ColumnKind::Enum), index.into())?;
        // Only where the value went in: a row of another shape names nothing.
        if self.written > i {
            self.columns[i].label(index, variant);
        }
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
        self.start_seq();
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

impl ser::SerializeSeq for &mut Fill {
    type Ok = ();
    type Error = ColumnError;
    fn serialize_element<T: Serialize + ?Sized>(&mut self, v: &T) -> Result<(), ColumnError> {
        self.element(v)
    }
    fn end(self) -> Result<(), ColumnError> {
        self.end_seq();
        Ok(())
    }
}

impl ser::SerializeTuple for &mut Fill {
    type Ok = ();
    type Error = ColumnError;
    fn serialize_element<T: Serialize + ?Sized>(&mut self, v: &T) -> Result<(), ColumnError> {
        self.element(v)
    }
    fn end(self) -> Result<(), ColumnError> {
        self.end_seq();
        Ok(())
    }
}

impl ser::SerializeTupleStruct for &mut Fill {
    type Ok = ();
    type Error = ColumnError;
    fn serialize_field<T: Serialize + ?Sized>(&mut self, v: &T) -> Result<(), ColumnError> {
        self.element(v)
    }
    fn end(self) -> Result<(), ColumnError> {
        self.end_seq();
        Ok(())
    }
}

impl ser::SerializeStruct for &mut Fill {
    type Ok = ();
    type Error = ColumnError;
    fn serialize_field<T: Serialize + ?Sized>(
        &mut self,
        key: &'static str,
        v: &T,
    ) -> Result<(), ColumnError> {
        self.field(key, v)
    }
    fn end(self) -> Result<(), ColumnError> {
        Ok(())
    }
}
