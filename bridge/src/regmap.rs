//! The register map: where a drive or an analog I/O module keeps the values the bridge needs,
//! in TOML, so one backend fits servo drives and Modbus I/O modules alike.
//!
//! ```toml
//! unit_id = 1
//! byte_order = "big"     # bytes inside one 16-bit register (Modbus: big)
//! word_order = "big"     # 32-bit values: high word at the lower address ("big") or low word first
//!
//! [drive.enable]           # writable flag: a coil, or a holding register written `mask` / 0
//! kind = "coil"
//! address = 0
//!
//! [drive.torque_setpoint]  # engineering value = raw · scale + offset
//! kind = "holding"
//! address = 0
//! data_type = "i16"
//! scale = 0.1              # N·m per count
//!
//! [drive.fault]            # optional flag: set while the drive has a fault
//! kind = "discrete_input"
//! address = 0
//!
//! [sensor.angle]
//! kind = "input"
//! address = 0
//! data_type = "u16"
//! scale = 1.5e-5
//! offset = -0.5
//! ```
//!
//! Coils and discrete inputs, holding and input registers are four separate address spaces
//! (Modbus data model); fields must not overlap within one space. Every number type is stored in
//! whole registers: u16/i16 in one, u32/i32/f32 in two.

use serde::{Deserialize, Serialize};

use sbw_config::{finite, require};

use crate::error::ConfigError;

/// A Modbus table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RegisterKind {
    /// Read/write bit (function codes 1, 5, 15).
    Coil,
    /// Read-only bit (function code 2).
    DiscreteInput,
    /// Read/write 16-bit register (function codes 3, 6, 16).
    Holding,
    /// Read-only 16-bit register (function code 4).
    Input,
}

impl RegisterKind {
    /// Whether this table holds bits rather than registers.
    pub fn is_bit(self) -> bool {
        matches!(self, RegisterKind::Coil | RegisterKind::DiscreteInput)
    }

    /// Whether a master can write it.
    pub fn is_writable(self) -> bool {
        matches!(self, RegisterKind::Coil | RegisterKind::Holding)
    }

    fn name(self) -> &'static str {
        match self {
            RegisterKind::Coil => "coil",
            RegisterKind::DiscreteInput => "discrete_input",
            RegisterKind::Holding => "holding",
            RegisterKind::Input => "input",
        }
    }
}

/// How a number is stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DataType {
    /// Unsigned 16-bit, one register.
    #[default]
    U16,
    /// Signed 16-bit (two's complement), one register.
    I16,
    /// Unsigned 32-bit, two registers.
    U32,
    /// Signed 32-bit, two registers.
    I32,
    /// IEEE 754 single, two registers.
    F32,
}

impl DataType {
    /// Registers it occupies.
    pub fn words(self) -> u16 {
        match self {
            DataType::U16 | DataType::I16 => 1,
            DataType::U32 | DataType::I32 | DataType::F32 => 2,
        }
    }

    /// Smallest and largest raw value.
    pub fn raw_range(self) -> (f64, f64) {
        match self {
            DataType::U16 => (0.0, u16::MAX as f64),
            DataType::I16 => (i16::MIN as f64, i16::MAX as f64),
            DataType::U32 => (0.0, u32::MAX as f64),
            DataType::I32 => (i32::MIN as f64, i32::MAX as f64),
            DataType::F32 => (f32::MIN as f64, f32::MAX as f64),
        }
    }
}

/// Order of the two bytes inside a register.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ByteOrder {
    /// High byte first (the Modbus standard).
    #[default]
    Big,
    /// Low byte first (bytes swapped).
    Little,
}

/// Order of the two registers of a 32-bit value.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WordOrder {
    /// High word at the lower address.
    #[default]
    Big,
    /// Low word at the lower address ("word swap").
    Little,
}

/// A numeric value in one or two registers: engineering = raw · scale + offset.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NumberField {
    /// Table (`holding` or `input`).
    pub kind: RegisterKind,
    /// Address of the first register (0-based protocol address).
    pub address: u16,
    /// Storage type. Default u16.
    #[serde(default)]
    pub data_type: DataType,
    /// Engineering units per count. Default 1; must not be 0.
    #[serde(default = "one")]
    pub scale: f64,
    /// Engineering value at raw 0. Default 0.
    #[serde(default)]
    pub offset: f64,
    /// Overrides the map's byte order for this field.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub byte_order: Option<ByteOrder>,
    /// Overrides the map's word order for this field.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub word_order: Option<WordOrder>,
}

fn one() -> f64 {
    1.0
}

fn one_u16() -> u16 {
    1
}

/// A boolean: a coil or discrete input, or bits of a register (`raw & mask != 0`; written as
/// `mask` for true and 0 for false).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlagField {
    /// Table.
    pub kind: RegisterKind,
    /// Address.
    pub address: u16,
    /// Bits of a register that make the flag (registers only). Default 1.
    #[serde(default = "one_u16")]
    pub mask: u16,
    /// The flag is true when the bits are clear (registers) or the bit is 0. Default false.
    #[serde(default)]
    pub active_low: bool,
}

impl FlagField {
    /// The flag from a bit or a register value.
    pub fn decode(&self, raw: u16) -> bool {
        let set = if self.kind.is_bit() {
            raw != 0
        } else {
            raw & self.mask != 0
        };
        set != self.active_low
    }

    /// The bit (0/1) or register value that writes `on`.
    pub fn encode(&self, on: bool) -> u16 {
        let set = on != self.active_low;
        match (self.kind.is_bit(), set) {
            (true, s) => s as u16,
            (false, true) => self.mask,
            (false, false) => 0,
        }
    }

    fn validate(&self, field: &str, writable: bool) -> Result<(), ConfigError> {
        if writable && !self.kind.is_writable() {
            return Err(ConfigError::invalid(
                &format!("{field}.kind"),
                self.kind.name(),
                "must be writable: coil or holding",
            ));
        }
        if !self.kind.is_bit() && self.mask == 0 {
            return Err(ConfigError::invalid(
                &format!("{field}.mask"),
                0,
                "must have at least one bit set",
            ));
        }
        Ok(())
    }
}

/// Value too large or small for a field's raw type.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("value {value} is outside the raw range [{min}, {max}] of the field (raw {raw})")]
pub struct OutOfRange {
    /// Engineering value.
    pub value: f64,
    /// Raw value it maps to.
    pub raw: f64,
    /// Raw minimum.
    pub min: f64,
    /// Raw maximum.
    pub max: f64,
}

impl NumberField {
    fn orders(&self, map: (ByteOrder, WordOrder)) -> (ByteOrder, WordOrder) {
        (
            self.byte_order.unwrap_or(map.0),
            self.word_order.unwrap_or(map.1),
        )
    }

    /// Registers it occupies.
    pub fn words(&self) -> u16 {
        self.data_type.words()
    }

    /// Engineering value → registers (only the first `words()` are meaningful). Integer types
    /// round to the nearest count.
    pub fn encode(
        &self,
        value: f64,
        orders: (ByteOrder, WordOrder),
    ) -> Result<[u16; 2], OutOfRange> {
        let (bo, wo) = self.orders(orders);
        let raw = (value - self.offset) / self.scale;
        let raw_i = if self.data_type == DataType::F32 {
            raw
        } else {
            raw.round()
        };
        let (min, max) = self.data_type.raw_range();
        if !(raw_i >= min && raw_i <= max) {
            return Err(OutOfRange {
                value,
                raw,
                min,
                max,
            });
        }
        let bits: u32 = match self.data_type {
            DataType::U16 => raw_i as u16 as u32,
            DataType::I16 => raw_i as i16 as u16 as u32,
            DataType::U32 => raw_i as u32,
            DataType::I32 => raw_i as i32 as u32,
            DataType::F32 => (raw_i as f32).to_bits(),
        };
        let swap = |w: u16| {
            if bo == ByteOrder::Little {
                w.swap_bytes()
            } else {
                w
            }
        };
        Ok(if self.words() == 1 {
            [swap(bits as u16), 0]
        } else {
            let (hi, lo) = (swap((bits >> 16) as u16), swap(bits as u16));
            match wo {
                WordOrder::Big => [hi, lo],
                WordOrder::Little => [lo, hi],
            }
        })
    }

    /// Registers (at least `words()`) → engineering value. None when too few words are given.
    pub fn decode(&self, words: &[u16], orders: (ByteOrder, WordOrder)) -> Option<f64> {
        let (bo, wo) = self.orders(orders);
        let swap = |w: u16| {
            if bo == ByteOrder::Little {
                w.swap_bytes()
            } else {
                w
            }
        };
        let bits: u32 = if self.words() == 1 {
            swap(*words.first()?) as u32
        } else {
            let (a, b) = (swap(*words.first()?), swap(*words.get(1)?));
            let (hi, lo) = match wo {
                WordOrder::Big => (a, b),
                WordOrder::Little => (b, a),
            };
            ((hi as u32) << 16) | lo as u32
        };
        let raw = match self.data_type {
            DataType::U16 => bits as u16 as f64,
            DataType::I16 => bits as u16 as i16 as f64,
            DataType::U32 => bits as f64,
            DataType::I32 => bits as i32 as f64,
            DataType::F32 => f32::from_bits(bits) as f64,
        };
        Some(raw * self.scale + self.offset)
    }

    /// Smallest and largest engineering value it can hold.
    pub fn range(&self) -> (f64, f64) {
        let (lo, hi) = self.data_type.raw_range();
        let (a, b) = (lo * self.scale + self.offset, hi * self.scale + self.offset);
        (a.min(b), a.max(b))
    }

    fn validate(&self, field: &str, writable: bool) -> Result<(), ConfigError> {
        if self.kind.is_bit() {
            return Err(ConfigError::invalid(
                &format!("{field}.kind"),
                self.kind.name(),
                "a number needs a register table: holding or input",
            ));
        }
        if writable && !self.kind.is_writable() {
            return Err(ConfigError::invalid(
                &format!("{field}.kind"),
                self.kind.name(),
                "must be writable: holding",
            ));
        }
        finite(&format!("{field}.scale"), self.scale)?;
        require(
            self.scale != 0.0,
            &format!("{field}.scale"),
            self.scale,
            "must not be 0",
        )?;
        finite(&format!("{field}.offset"), self.offset)?;
        if self.address as u32 + self.words() as u32 - 1 > u16::MAX as u32 {
            return Err(ConfigError::invalid(
                &format!("{field}.address"),
                self.address,
                format!(
                    "a {:?} needs {} registers: past 65535",
                    self.data_type,
                    self.words()
                ),
            ));
        }
        Ok(())
    }
}

/// Registers of the servo drive.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DriveMap {
    /// Power-stage enable (writable flag).
    pub enable: FlagField,
    /// Torque set-point τ_sm [N·m] (writable number).
    pub torque_setpoint: NumberField,
    /// Set while the drive reports a fault.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fault: Option<FlagField>,
    /// Set while the power stage is enabled (feedback).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub enabled: Option<FlagField>,
    /// Numeric fault code, reported as is.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fault_code: Option<NumberField>,
    /// Writing true resets a latched drive fault (written before an enable).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fault_reset: Option<FlagField>,
}

/// Registers of the angle sensor (or the analog input module it is wired to).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorMap {
    /// Steering angle δ_f [rad].
    pub angle: NumberField,
}

/// The whole map.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RegisterMap {
    /// Modbus unit (slave) id. Default 1.
    #[serde(default = "one_u8")]
    pub unit_id: u8,
    /// Default byte order of every register.
    #[serde(default)]
    pub byte_order: ByteOrder,
    /// Default word order of every 32-bit value.
    #[serde(default)]
    pub word_order: WordOrder,
    /// The drive.
    pub drive: DriveMap,
    /// The sensor.
    pub sensor: SensorMap,
}

fn one_u8() -> u8 {
    1
}

/// One field's footprint, for the overlap check.
struct Span {
    name: &'static str,
    kind: RegisterKind,
    start: u32,
    len: u32,
}

impl RegisterMap {
    /// Parses and validates a map.
    pub fn from_toml(text: &str) -> Result<Self, ConfigError> {
        let map: RegisterMap =
            toml::from_str(text).map_err(|e| ConfigError::Toml(e.to_string()))?;
        map.validate("register_map")?;
        Ok(map)
    }

    /// The map's default (byte, word) order.
    pub fn orders(&self) -> (ByteOrder, WordOrder) {
        (self.byte_order, self.word_order)
    }

    fn spans(&self) -> Vec<Span> {
        let flag = |name, f: &FlagField| Span {
            name,
            kind: f.kind,
            start: f.address as u32,
            len: 1,
        };
        let num = |name, f: &NumberField| Span {
            name,
            kind: f.kind,
            start: f.address as u32,
            len: f.words() as u32,
        };
        let d = &self.drive;
        let mut v = vec![
            flag("drive.enable", &d.enable),
            num("drive.torque_setpoint", &d.torque_setpoint),
        ];
        if let Some(f) = &d.fault {
            v.push(flag("drive.fault", f));
        }
        if let Some(f) = &d.enabled {
            v.push(flag("drive.enabled", f));
        }
        if let Some(f) = &d.fault_code {
            v.push(num("drive.fault_code", f));
        }
        if let Some(f) = &d.fault_reset {
            v.push(flag("drive.fault_reset", f));
        }
        v.push(num("sensor.angle", &self.sensor.angle));
        v
    }

    /// Checks every field and that no two fields overlap in one table. Flags in the same
    /// register are allowed when their masks are disjoint (status words pack bits).
    pub fn validate(&self, field: &str) -> Result<(), ConfigError> {
        let d = &self.drive;
        d.enable.validate(&format!("{field}.drive.enable"), true)?;
        d.torque_setpoint
            .validate(&format!("{field}.drive.torque_setpoint"), true)?;
        if let Some(f) = &d.fault {
            f.validate(&format!("{field}.drive.fault"), false)?;
        }
        if let Some(f) = &d.enabled {
            f.validate(&format!("{field}.drive.enabled"), false)?;
        }
        if let Some(f) = &d.fault_code {
            f.validate(&format!("{field}.drive.fault_code"), false)?;
        }
        if let Some(f) = &d.fault_reset {
            f.validate(&format!("{field}.drive.fault_reset"), true)?;
        }
        self.sensor
            .angle
            .validate(&format!("{field}.sensor.angle"), false)?;
        let spans = self.spans();
        let masks = self.flag_masks();
        for (i, a) in spans.iter().enumerate() {
            for b in &spans[i + 1..] {
                // Coils/discrete inputs and holding/input registers: four separate tables.
                if a.kind != b.kind || a.start >= b.start + b.len || b.start >= a.start + a.len {
                    continue;
                }
                let (ma, mb) = (masks(a.name), masks(b.name));
                if let (Some(ma), Some(mb)) = (ma, mb)
                    && !a.kind.is_bit()
                    && ma & mb == 0
                {
                    continue;
                }
                return Err(ConfigError::invalid(
                    &format!("{field}.{}.address", b.name),
                    b.start,
                    format!(
                        "overlaps `{}` ({} {}..{})",
                        a.name,
                        a.kind.name(),
                        a.start,
                        a.start + a.len - 1
                    ),
                ));
            }
        }
        Ok(())
    }

    fn flag_masks(&self) -> impl Fn(&str) -> Option<u16> + '_ {
        move |name| {
            let d = &self.drive;
            match name {
                "drive.enable" => Some(d.enable.mask),
                "drive.fault" => d.fault.map(|f| f.mask),
                "drive.enabled" => d.enabled.map(|f| f.mask),
                "drive.fault_reset" => d.fault_reset.map(|f| f.mask),
                _ => None,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    pub(crate) const EXAMPLE: &str = r#"
unit_id = 3
[drive.enable]
kind = "coil"
address = 0
[drive.torque_setpoint]
kind = "holding"
address = 0
data_type = "i16"
scale = 0.1
[drive.fault]
kind = "discrete_input"
address = 0
[sensor.angle]
kind = "input"
address = 0
data_type = "u16"
scale = 1.5e-5
offset = -0.5
"#;

    fn err(text: &str) -> String {
        RegisterMap::from_toml(text).unwrap_err().to_string()
    }

    #[test]
    fn example_parses() {
        let m = RegisterMap::from_toml(EXAMPLE).unwrap();
        assert_eq!(m.unit_id, 3);
        assert_eq!(m.drive.torque_setpoint.data_type, DataType::I16);
        assert_eq!(m.orders(), (ByteOrder::Big, WordOrder::Big));
        let back = RegisterMap::from_toml(&toml::to_string(&m).unwrap()).unwrap();
        assert_eq!(back, m);
    }

    #[test]
    fn errors_name_field_and_value() {
        let e = err(&EXAMPLE.replace("scale = 0.1", "scale = 0.0"));
        assert!(
            e.contains("register_map.drive.torque_setpoint.scale") && e.contains("= 0"),
            "{e}"
        );
        let e = err(&EXAMPLE.replace("data_type = \"i16\"", "data_type = \"i8\""));
        assert!(e.contains("i8") && e.contains("data_type"), "{e}");
        let e = err(&EXAMPLE.replace("kind = \"coil\"", "kind = \"register\""));
        assert!(e.contains("register") && e.contains("kind"), "{e}");
        // Overlap: a 32-bit set-point at 0..1 and a fault code at 1.
        let text = EXAMPLE.replace("data_type = \"i16\"", "data_type = \"i32\"")
            + "[drive.fault_code]\nkind = \"holding\"\naddress = 1\n";
        let e = err(&text);
        assert!(
            e.contains("drive.fault_code.address")
                && e.contains("= 1")
                && e.contains("drive.torque_setpoint"),
            "{e}"
        );
        // Same address in another table is fine.
        let text = EXAMPLE.to_string() + "[drive.fault_code]\nkind = \"input\"\naddress = 5\n";
        RegisterMap::from_toml(&text).unwrap();
        // Read-only table for a written value.
        let e = err(&EXAMPLE.replace("kind = \"holding\"", "kind = \"input\""));
        assert!(
            e.contains("drive.torque_setpoint.kind")
                && e.contains("input")
                && e.contains("writable"),
            "{e}"
        );
        let e = err(&EXAMPLE.replacen("kind = \"coil\"", "kind = \"discrete_input\"", 1));
        assert!(e.contains("drive.enable.kind"), "{e}");
        // A number in a bit table.
        let e = err(&EXAMPLE
            .replace(
                "kind = \"input\"",
                "kind = \"discrete_input\"\naddress_ = 0",
            )
            .replace("address_ = 0\n", ""));
        assert!(e.contains("sensor.angle.kind"), "{e}");
        let e = err(&EXAMPLE.replace("offset = -0.5", "offset = nan"));
        assert!(
            e.contains("sensor.angle.offset") && e.contains("NaN"),
            "{e}"
        );
        let e = err(&EXAMPLE.replace("scale = 1.5e-5", "scale = inf"));
        assert!(e.contains("sensor.angle.scale") && e.contains("inf"), "{e}");
        let e = err(&EXAMPLE.replace(
            "address = 0\ndata_type = \"u16\"",
            "address = 65535\ndata_type = \"f32\"",
        ));
        assert!(
            e.contains("sensor.angle.address") && e.contains("65535"),
            "{e}"
        );
        let e = err(&(EXAMPLE.to_string() + "colour = 1\n"));
        assert!(e.contains("colour"), "{e}");
        let e = err(&EXAMPLE.replace(
            "[drive.fault]\nkind = \"discrete_input\"",
            "[drive.fault]\nkind = \"input\"\nmask = 0",
        ));
        assert!(e.contains("drive.fault.mask"), "{e}");
        assert!(err("unit_id = 1").contains("drive"));
    }

    #[test]
    fn packed_status_bits_are_not_an_overlap_but_equal_masks_are() {
        let base = EXAMPLE.replace(
            "[drive.fault]\nkind = \"discrete_input\"\naddress = 0\n",
            "",
        );
        let ok = base.clone()
            + "[drive.fault]\nkind = \"input\"\naddress = 9\nmask = 4\n[drive.enabled]\nkind = \"input\"\naddress = 9\nmask = 2\n";
        RegisterMap::from_toml(&ok).unwrap();
        let bad = base
            + "[drive.fault]\nkind = \"input\"\naddress = 9\nmask = 6\n[drive.enabled]\nkind = \"input\"\naddress = 9\nmask = 2\n";
        assert!(err(&bad).contains("drive.enabled.address"));
    }

    #[test]
    fn known_encodings() {
        let o = (ByteOrder::Big, WordOrder::Big);
        let f = NumberField {
            kind: RegisterKind::Holding,
            address: 0,
            data_type: DataType::I16,
            scale: 0.1,
            offset: 0.0,
            byte_order: None,
            word_order: None,
        };
        assert_eq!(f.encode(-1.0, o).unwrap()[0], 0xFFF6);
        assert_eq!(f.decode(&[0xFFF6], o), Some(-1.0));
        assert!(f.encode(3276.8, o).is_err());
        assert!(f.encode(f64::NAN, o).is_err());
        let f32f = NumberField {
            data_type: DataType::F32,
            scale: 1.0,
            ..f
        };
        assert_eq!(f32f.encode(1.0, o).unwrap(), [0x3F80, 0x0000]);
        assert_eq!(
            f32f.encode(1.0, (ByteOrder::Big, WordOrder::Little))
                .unwrap(),
            [0x0000, 0x3F80]
        );
        assert_eq!(
            f32f.encode(1.0, (ByteOrder::Little, WordOrder::Big))
                .unwrap(),
            [0x803F, 0x0000]
        );
        let u32f = NumberField {
            data_type: DataType::U32,
            scale: 1.0,
            ..f
        };
        assert_eq!(
            u32f.encode(0x1234_5678 as f64, o).unwrap(),
            [0x1234, 0x5678]
        );
        assert_eq!(u32f.decode(&[0x1234], o), None);
        let flag = FlagField {
            kind: RegisterKind::Holding,
            address: 0,
            mask: 0x0004,
            active_low: false,
        };
        assert!(flag.decode(0x0005) && !flag.decode(0x0003));
        assert_eq!((flag.encode(true), flag.encode(false)), (4, 0));
        let low = FlagField {
            kind: RegisterKind::Coil,
            active_low: true,
            ..flag
        };
        assert!(low.decode(0) && !low.decode(1));
        assert_eq!(low.encode(true), 0);
    }

    fn dtype() -> impl Strategy<Value = DataType> {
        prop_oneof![
            Just(DataType::U16),
            Just(DataType::I16),
            Just(DataType::U32),
            Just(DataType::I32),
            Just(DataType::F32)
        ]
    }

    proptest! {
        /// decode(encode(v)) = v to within half a count (integers) or f32 precision, for every
        /// type, scale, offset and order.
        #[test]
        fn encode_decode_round_trip(dt in dtype(), scale in prop_oneof![1e-6..1e3f64, -1e3..-1e-6f64],
                                    offset in -100.0..100.0f64, u in 0.0..1.0f64,
                                    bo in prop_oneof![Just(ByteOrder::Big), Just(ByteOrder::Little)],
                                    wo in prop_oneof![Just(WordOrder::Big), Just(WordOrder::Little)]) {
            let f = NumberField { kind: RegisterKind::Holding, address: 0, data_type: dt, scale, offset,
                                  byte_order: None, word_order: None };
            let (lo, hi) = f.range();
            let (lo, hi) = if dt == DataType::F32 { (offset - 1e3 * scale.abs(), offset + 1e3 * scale.abs()) } else { (lo, hi) };
            let v = lo + u * (hi - lo);
            let words = f.encode(v, (bo, wo)).unwrap();
            let back = f.decode(&words, (bo, wo)).unwrap();
            let tol = if dt == DataType::F32 { 1e-6 * (v - offset).abs() + 1e-9 } else { 0.5 * scale.abs() * (1.0 + 1e-9) + 1e-9 * v.abs() };
            prop_assert!((back - v).abs() <= tol, "{v} -> {words:?} -> {back}");
        }

        /// Parsing never panics on arbitrary text.
        #[test]
        fn from_toml_never_panics(s in ".{0,200}") {
            let _ = RegisterMap::from_toml(&s);
        }
    }
}
