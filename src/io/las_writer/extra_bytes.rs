//! LAS 1.4 extra-bytes fields: their numeric types (with the LAS type
//! codes, value ranges and little-endian encoding), the field definitions
//! a writer is configured with, and the Extra Bytes VLR payload that
//! describes them in the file header.

/// The numeric type of an extra-bytes field (LAS 1.4 R15 table 24 codes).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ExtraDataType {
    /// unsigned char (code 1).
    U8,
    /// char (code 2).
    I8,
    /// unsigned short (code 3).
    U16,
    /// short (code 4).
    I16,
    /// unsigned long (code 5).
    U32,
    /// long (code 6).
    I32,
    /// unsigned long long (code 7).
    U64,
    /// long long (code 8).
    I64,
    /// float (code 9).
    F32,
    /// double (code 10).
    F64,
}

impl ExtraDataType {
    /// The LAS data type code.
    pub fn code(self) -> u8 {
        match self {
            ExtraDataType::U8 => 1,
            ExtraDataType::I8 => 2,
            ExtraDataType::U16 => 3,
            ExtraDataType::I16 => 4,
            ExtraDataType::U32 => 5,
            ExtraDataType::I32 => 6,
            ExtraDataType::U64 => 7,
            ExtraDataType::I64 => 8,
            ExtraDataType::F32 => 9,
            ExtraDataType::F64 => 10,
        }
    }

    /// Size of one value in bytes.
    pub fn size(self) -> usize {
        match self {
            ExtraDataType::U8 | ExtraDataType::I8 => 1,
            ExtraDataType::U16 | ExtraDataType::I16 => 2,
            ExtraDataType::U32 | ExtraDataType::I32 | ExtraDataType::F32 => 4,
            ExtraDataType::U64 | ExtraDataType::I64 | ExtraDataType::F64 => 8,
        }
    }

    /// The type for a LAS data type code (1–10), if it is a plain scalar.
    pub fn from_code(code: u8) -> Option<Self> {
        Some(match code {
            1 => ExtraDataType::U8,
            2 => ExtraDataType::I8,
            3 => ExtraDataType::U16,
            4 => ExtraDataType::I16,
            5 => ExtraDataType::U32,
            6 => ExtraDataType::I32,
            7 => ExtraDataType::U64,
            8 => ExtraDataType::I64,
            9 => ExtraDataType::F32,
            10 => ExtraDataType::F64,
            _ => return None,
        })
    }

    /// The inclusive range of values an integer type holds (None for floats).
    pub(super) fn int_range(self) -> Option<(f64, f64)> {
        Some(match self {
            ExtraDataType::U8 => (0.0, u8::MAX as f64),
            ExtraDataType::I8 => (i8::MIN as f64, i8::MAX as f64),
            ExtraDataType::U16 => (0.0, u16::MAX as f64),
            ExtraDataType::I16 => (i16::MIN as f64, i16::MAX as f64),
            ExtraDataType::U32 => (0.0, u32::MAX as f64),
            ExtraDataType::I32 => (i32::MIN as f64, i32::MAX as f64),
            // f64 cannot hold every 64-bit integer; the usable range is ±2^53.
            ExtraDataType::U64 => (0.0, 9_007_199_254_740_992.0),
            ExtraDataType::I64 => (-9_007_199_254_740_992.0, 9_007_199_254_740_992.0),
            ExtraDataType::F32 | ExtraDataType::F64 => return None,
        })
    }

    /// Appends `v` in little-endian order; integer values are rounded.
    pub(super) fn push(self, v: f64, out: &mut Vec<u8>) {
        let r = v.round();
        match self {
            ExtraDataType::U8 => out.push(r as u8),
            ExtraDataType::I8 => out.push(r as i8 as u8),
            ExtraDataType::U16 => out.extend_from_slice(&(r as u16).to_le_bytes()),
            ExtraDataType::I16 => out.extend_from_slice(&(r as i16).to_le_bytes()),
            ExtraDataType::U32 => out.extend_from_slice(&(r as u32).to_le_bytes()),
            ExtraDataType::I32 => out.extend_from_slice(&(r as i32).to_le_bytes()),
            ExtraDataType::U64 => out.extend_from_slice(&(r as u64).to_le_bytes()),
            ExtraDataType::I64 => out.extend_from_slice(&(r as i64).to_le_bytes()),
            ExtraDataType::F32 => out.extend_from_slice(&(v as f32).to_le_bytes()),
            ExtraDataType::F64 => out.extend_from_slice(&v.to_le_bytes()),
        }
    }
}

/// One extra-bytes field of the point records.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ExtraFieldDef {
    /// Field name (at most 32 bytes), matched against [`crate::model::ExtraColumn::name`].
    pub name: String,
    /// Numeric type stored.
    pub data_type: ExtraDataType,
    /// Human description (at most 32 bytes).
    pub description: String,
}

impl ExtraFieldDef {
    /// A field definition.
    pub fn new(name: &str, data_type: ExtraDataType, description: &str) -> Self {
        ExtraFieldDef {
            name: name.to_string(),
            data_type,
            description: description.to_string(),
        }
    }
}

/// Builds the LAS 1.4 Extra Bytes VLR payload: one 192-byte descriptor per
/// field (LAS 1.4 R15, section 2.5.2.4).
pub fn extra_bytes_vlr_data(fields: &[ExtraFieldDef]) -> Vec<u8> {
    let mut data = Vec::with_capacity(192 * fields.len());
    for f in fields {
        let mut d = [0u8; 192];
        // [0..2] reserved, [2] data type, [3] options (no no_data/min/max/scale/offset).
        d[2] = f.data_type.code();
        let name = f.name.as_bytes();
        for (dst, src) in d.iter_mut().skip(4).take(32).zip(name) {
            *dst = *src;
        }
        // [36..40] unused, then no_data, min, max, scale, offset with their
        // deprecated padding (all zero), then the description at 160.
        let desc = f.description.as_bytes();
        for (dst, src) in d.iter_mut().skip(160).take(32).zip(desc) {
            *dst = *src;
        }
        data.extend_from_slice(&d);
    }
    data
}
