//! TDMS data types, property values and timestamps.

use std::fmt;

/// A TDMS data type (`tdsDataType` code), as used for channel raw data and
/// for property values.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DataType {
    /// `0x00`: no data.
    Void,
    /// `0x01`.
    I8,
    /// `0x02`.
    I16,
    /// `0x03`.
    I32,
    /// `0x04`.
    I64,
    /// `0x05`.
    U8,
    /// `0x06`.
    U16,
    /// `0x07`.
    U32,
    /// `0x08`.
    U64,
    /// `0x09` (also `0x19`, single float with unit).
    F32,
    /// `0x0A` (also `0x1A`, double float with unit).
    F64,
    /// `0x0B`/`0x1B`: 80-bit extended float (not readable).
    Extended,
    /// `0x20`: UTF-8 string.
    String,
    /// `0x21`: one byte, 0 = false.
    Bool,
    /// `0x44`: seconds since 1904-01-01 UTC plus 2^-64 fractions.
    Timestamp,
    /// `0x08000C`: complex single float (not readable as numbers).
    ComplexF32,
    /// `0x10000D`: complex double float (not readable as numbers).
    ComplexF64,
    /// `0xFFFFFFFF`: DAQmx raw data, decoded through the channel's scalers.
    DaqmxRaw,
}

impl DataType {
    /// The type for a `tdsDataType` code, `None` if the code is unknown.
    pub fn from_code(code: u32) -> Option<DataType> {
        Some(match code {
            0x00 => DataType::Void,
            0x01 => DataType::I8,
            0x02 => DataType::I16,
            0x03 => DataType::I32,
            0x04 => DataType::I64,
            0x05 => DataType::U8,
            0x06 => DataType::U16,
            0x07 => DataType::U32,
            0x08 => DataType::U64,
            0x09 | 0x19 => DataType::F32,
            0x0A | 0x1A => DataType::F64,
            0x0B | 0x1B => DataType::Extended,
            0x20 => DataType::String,
            0x21 => DataType::Bool,
            0x44 => DataType::Timestamp,
            0x08000C => DataType::ComplexF32,
            0x10000D => DataType::ComplexF64,
            0xFFFF_FFFF => DataType::DaqmxRaw,
            _ => return None,
        })
    }

    /// The type for a DAQmx scaler data-type code (these differ from the
    /// `tdsDataType` codes).
    pub fn from_daqmx_code(code: u32) -> Option<DataType> {
        Some(match code {
            0 => DataType::U8,
            1 => DataType::I8,
            2 => DataType::U16,
            3 => DataType::I16,
            4 => DataType::U32,
            5 => DataType::I32,
            6 => DataType::U64,
            7 => DataType::I64,
            8 => DataType::F32,
            9 => DataType::F64,
            0xFFFF_FFFF => DataType::Timestamp,
            _ => return None,
        })
    }

    /// Bytes per value, `None` for strings, DAQmx raw data and void.
    pub fn size(self) -> Option<usize> {
        Some(match self {
            DataType::I8 | DataType::U8 | DataType::Bool => 1,
            DataType::I16 | DataType::U16 => 2,
            DataType::I32 | DataType::U32 | DataType::F32 => 4,
            DataType::I64 | DataType::U64 | DataType::F64 | DataType::ComplexF32 => 8,
            DataType::Extended | DataType::Timestamp | DataType::ComplexF64 => 16,
            DataType::Void | DataType::String | DataType::DaqmxRaw => return None,
        })
    }

    /// Whether values of this type convert to `f64` (integers, floats,
    /// booleans).
    pub fn is_numeric(self) -> bool {
        matches!(
            self,
            DataType::I8
                | DataType::I16
                | DataType::I32
                | DataType::I64
                | DataType::U8
                | DataType::U16
                | DataType::U32
                | DataType::U64
                | DataType::F32
                | DataType::F64
                | DataType::Bool
        )
    }
}

impl fmt::Display for DataType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = match self {
            DataType::Void => "void",
            DataType::I8 => "i8",
            DataType::I16 => "i16",
            DataType::I32 => "i32",
            DataType::I64 => "i64",
            DataType::U8 => "u8",
            DataType::U16 => "u16",
            DataType::U32 => "u32",
            DataType::U64 => "u64",
            DataType::F32 => "f32",
            DataType::F64 => "f64",
            DataType::Extended => "extended float",
            DataType::String => "string",
            DataType::Bool => "boolean",
            DataType::Timestamp => "timestamp",
            DataType::ComplexF32 => "complex f32",
            DataType::ComplexF64 => "complex f64",
            DataType::DaqmxRaw => "DAQmx raw data",
        };
        f.write_str(s)
    }
}

/// A TDMS timestamp: whole seconds since 1904-01-01 00:00:00 UTC (leap
/// seconds ignored) plus a non-negative fraction in units of 2^-64 s.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct Timestamp {
    /// Seconds since the TDMS epoch 1904-01-01 00:00:00 UTC.
    pub seconds: i64,
    /// Fraction of a second in units of 2^-64 s.
    pub fractions: u64,
}

/// Seconds from the TDMS epoch (1904-01-01) to the Unix epoch (1970-01-01).
const TDMS_TO_UNIX_S: i64 = 2_082_844_800;

impl Timestamp {
    /// Seconds since the Unix epoch as `f64` (loses sub-microsecond
    /// precision for present-day dates).
    pub fn unix_seconds(self) -> f64 {
        (self.seconds - TDMS_TO_UNIX_S) as f64 + self.fractions as f64 * 2f64.powi(-64)
    }
}

impl fmt::Display for Timestamp {
    /// ISO 8601 in UTC with the fraction rounded to the nearest nanosecond,
    /// e.g. `2024-03-05T12:34:56.123456000Z`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let nanos = ((self.fractions as u128 * 1_000_000_000 + (1u128 << 63)) >> 64) as i128;
        let total = (self.seconds as i128 - TDMS_TO_UNIX_S as i128) * 1_000_000_000 + nanos;
        let (unix, nanos) = (
            total.div_euclid(1_000_000_000),
            total.rem_euclid(1_000_000_000),
        );
        let days = unix.div_euclid(86_400);
        let secs = unix.rem_euclid(86_400);
        let (y, m, d) = civil_from_days(days);
        write!(
            f,
            "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}.{nanos:09}Z",
            secs / 3600,
            secs / 60 % 60,
            secs % 60
        )
    }
}

/// Proleptic Gregorian date from days since 1970-01-01 (H. Hinnant's
/// `civil_from_days`).
fn civil_from_days(z: i128) -> (i128, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let y = yoe + era * 400;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    (if m <= 2 { y + 1 } else { y }, m, d)
}

/// A typed property value.
#[derive(Clone, Debug, PartialEq)]
pub enum PropertyValue {
    /// Any signed integer type (i8..i64).
    Int(i64),
    /// Any unsigned integer type (u8..u64).
    UInt(u64),
    /// f32 (widened exactly) or f64.
    Float(f64),
    /// UTF-8 string (invalid sequences replaced by U+FFFD).
    String(String),
    /// Boolean.
    Bool(bool),
    /// Timestamp.
    Timestamp(Timestamp),
}

impl PropertyValue {
    /// The value as `f64` if it is numeric (integers, floats, booleans).
    pub fn as_f64(&self) -> Option<f64> {
        match *self {
            PropertyValue::Int(v) => Some(v as f64),
            PropertyValue::UInt(v) => Some(v as f64),
            PropertyValue::Float(v) => Some(v),
            PropertyValue::Bool(b) => Some(if b { 1.0 } else { 0.0 }),
            _ => None,
        }
    }

    /// The value as an integer if it is an integer (or an integral float).
    pub fn as_i64(&self) -> Option<i64> {
        match *self {
            PropertyValue::Int(v) => Some(v),
            PropertyValue::UInt(v) => i64::try_from(v).ok(),
            PropertyValue::Float(v) if v.fract() == 0.0 && v.abs() < 9.2e18 => Some(v as i64),
            _ => None,
        }
    }

    /// The string, if the value is one.
    pub fn as_str(&self) -> Option<&str> {
        match self {
            PropertyValue::String(s) => Some(s),
            _ => None,
        }
    }
}

impl fmt::Display for PropertyValue {
    /// Integers in decimal, floats in Rust's shortest round-trip form,
    /// booleans as `true`/`false`, timestamps in ISO 8601 UTC.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PropertyValue::Int(v) => write!(f, "{v}"),
            PropertyValue::UInt(v) => write!(f, "{v}"),
            PropertyValue::Float(v) => write!(f, "{v}"),
            PropertyValue::String(s) => f.write_str(s),
            PropertyValue::Bool(b) => write!(f, "{b}"),
            PropertyValue::Timestamp(t) => write!(f, "{t}"),
        }
    }
}

/// Properties of one object, in the order first written; a property written
/// again in a later segment replaces the value in place.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Properties(Vec<(String, PropertyValue)>);

impl Properties {
    /// The value of property `name`.
    pub fn get(&self, name: &str) -> Option<&PropertyValue> {
        self.0.iter().find(|(n, _)| n == name).map(|(_, v)| v)
    }

    /// All properties in order.
    pub fn iter(&self) -> impl Iterator<Item = (&str, &PropertyValue)> {
        self.0.iter().map(|(n, v)| (n.as_str(), v))
    }

    /// Number of properties.
    pub fn len(&self) -> usize {
        self.0.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    pub(crate) fn set(&mut self, name: String, value: PropertyValue) {
        match self.0.iter_mut().find(|(n, _)| *n == name) {
            Some(slot) => slot.1 = value,
            None => self.0.push((name, value)),
        }
    }
}
