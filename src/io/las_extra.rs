//! The LAS Extra Bytes VLR (user "LASF_Spec", record 4): descriptors of the
//! per-point attributes stored after the standard fields of each record.

use crate::io::las_header::{f64_at, las_string, u64_at};

/// Size of one extra bytes descriptor.
const DESCRIPTOR_LEN: usize = 192;

/// Scalar storage types of extra bytes (LAS 1.4 data types 1–10): the
/// writer's type table, which the reader shares.
use crate::io::las_writer::ExtraDataType as Scalar;

/// Reader-side decoding of the scalar types.
impl Scalar {
    /// The value at the start of `b` as f64 (0 when `b` is too short, which
    /// the field layout rules out).
    #[inline]
    pub(crate) fn read(self, b: &[u8]) -> f64 {
        fn arr<const N: usize>(b: &[u8]) -> [u8; N] {
            b.get(..N).and_then(|s| s.try_into().ok()).unwrap_or([0; N])
        }
        match self {
            Scalar::U8 => f64::from(arr::<1>(b)[0]),
            Scalar::I8 => f64::from(arr::<1>(b)[0] as i8),
            Scalar::U16 => f64::from(u16::from_le_bytes(arr(b))),
            Scalar::I16 => f64::from(i16::from_le_bytes(arr(b))),
            Scalar::U32 => f64::from(u32::from_le_bytes(arr(b))),
            Scalar::I32 => f64::from(i32::from_le_bytes(arr(b))),
            Scalar::U64 => u64::from_le_bytes(arr(b)) as f64,
            Scalar::I64 => i64::from_le_bytes(arr(b)) as f64,
            Scalar::F32 => f64::from(f32::from_le_bytes(arr(b))),
            Scalar::F64 => f64::from_le_bytes(arr(b)),
        }
    }

    /// A descriptor's 8-byte no-data/min/max slot as f64 (integers are
    /// stored as u64/i64, floating point values as f64).
    fn slot(self, b: &[u8], off: usize) -> Option<f64> {
        let bits = u64_at(b, off)?;
        Some(match self {
            Scalar::U8 | Scalar::U16 | Scalar::U32 | Scalar::U64 => bits as f64,
            Scalar::I8 | Scalar::I16 | Scalar::I32 | Scalar::I64 => bits as i64 as f64,
            Scalar::F32 | Scalar::F64 => f64::from_bits(bits),
        })
    }
}

/// One decoded extra attribute: where it sits in the record and how to turn
/// the stored value into the f64 the user sees.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct ExtraField {
    /// Column name.
    pub name: String,
    /// Byte offset in the point record.
    pub offset: usize,
    /// Storage type.
    pub scalar: Scalar,
    /// value = stored × scale + offset.
    pub scale: f64,
    /// See `scale`.
    pub add: f64,
    /// Stored value that means "no data" (decoded as NaN).
    pub no_data: Option<f64>,
}

impl ExtraField {
    /// The field's value in the record `rec`.
    #[inline]
    pub fn value(&self, rec: &[u8]) -> f64 {
        let raw = self.scalar.read(rec.get(self.offset..).unwrap_or_default());
        if self.no_data == Some(raw) {
            return f64::NAN;
        }
        raw * self.scale + self.add
    }
}

/// Decodes the descriptors in `vlr` for records whose extra bytes start at
/// `base_len` and run `extra_len` bytes.
///
/// Undocumented bytes (data type 0, whose size is in the options byte) are
/// skipped. Fields that do not fit in the extra bytes of the record are
/// dropped, as are all fields after one of an unknown data type (its size is
/// unknown, so the offsets of the following fields are too). Deprecated
/// array types 11–30 become one column per element, `name[i]`.
pub(crate) fn parse_descriptors(vlr: &[u8], base_len: usize, extra_len: usize) -> Vec<ExtraField> {
    let mut fields: Vec<ExtraField> = Vec::new();
    let mut pos = 0usize; // offset within the extra bytes
    for (k, d) in vlr.chunks_exact(DESCRIPTOR_LEN).enumerate() {
        let code = d.get(2).copied().unwrap_or(0);
        let options = d.get(3).copied().unwrap_or(0);
        if code == 0 {
            pos += usize::from(options).max(1);
            continue;
        }
        let (scalar, n) = match code {
            1..=10 => (Scalar::from_code(code), 1),
            11..=20 => (Scalar::from_code(code - 10), 2),
            21..=30 => (Scalar::from_code(code - 20), 3),
            _ => (None, 0),
        };
        let Some(scalar) = scalar else { break };
        if pos + scalar.size() * n > extra_len {
            break;
        }
        let mut base = las_string(d.get(4..36).unwrap_or_default());
        if base.is_empty() {
            base = format!("extra_{k}");
        }
        for i in 0..n {
            let mut name = if n == 1 {
                base.clone()
            } else {
                format!("{base}[{i}]")
            };
            if fields.iter().any(|f| f.name == name) {
                let mut j = 2;
                while fields.iter().any(|f| f.name == format!("{name}_{j}")) {
                    j += 1;
                }
                name = format!("{name}_{j}");
            }
            let scale = if options & 8 != 0 {
                f64_at(d, 112 + 8 * i).filter(|s| s.is_finite() && *s != 0.0)
            } else {
                None
            };
            let add = if options & 16 != 0 {
                f64_at(d, 136 + 8 * i).filter(|s| s.is_finite())
            } else {
                None
            };
            let no_data = if options & 1 != 0 {
                scalar.slot(d, 40 + 8 * i)
            } else {
                None
            };
            fields.push(ExtraField {
                name,
                offset: base_len + pos + scalar.size() * i,
                scalar,
                scale: scale.unwrap_or(1.0),
                add: add.unwrap_or(0.0),
                no_data,
            });
        }
        pos += scalar.size() * n;
    }
    fields
}

#[cfg(test)]
mod tests {
    use super::*;

    fn descriptor(code: u8, options: u8, name: &str, scale: f64, offset: f64) -> Vec<u8> {
        let mut d = vec![0u8; DESCRIPTOR_LEN];
        d[2] = code;
        d[3] = options;
        d[4..4 + name.len()].copy_from_slice(name.as_bytes());
        d[112..120].copy_from_slice(&scale.to_le_bytes());
        d[136..144].copy_from_slice(&offset.to_le_bytes());
        d
    }

    #[test]
    fn scalars_scale_offset_and_skips() {
        let mut vlr = descriptor(3, 8 | 16, "height", 0.01, 100.0);
        vlr.extend(descriptor(0, 3, "", 0.0, 0.0)); // 3 undocumented bytes
        vlr.extend(descriptor(9, 0, "f", 0.0, 0.0));
        vlr.extend(descriptor(14, 0, "pair", 0.0, 0.0)); // 2 × i16
        let fields = parse_descriptors(&vlr, 20, 2 + 3 + 4 + 4);
        let names: Vec<_> = fields.iter().map(|f| f.name.as_str()).collect();
        assert_eq!(names, ["height", "f", "pair[0]", "pair[1]"]);
        assert_eq!(fields[0].offset, 20);
        assert_eq!(fields[1].offset, 25);
        assert_eq!(fields[2].offset, 29);
        assert_eq!(fields[3].offset, 31);
        let mut rec = vec![0u8; 33];
        rec[20..22].copy_from_slice(&1234u16.to_le_bytes());
        rec[25..29].copy_from_slice(&1.5f32.to_le_bytes());
        rec[31..33].copy_from_slice(&(-7i16).to_le_bytes());
        assert!((fields[0].value(&rec) - 112.34).abs() < 1e-9);
        assert_eq!(fields[1].value(&rec), 1.5);
        assert_eq!(fields[3].value(&rec), -7.0);
    }

    #[test]
    fn fields_that_do_not_fit_are_dropped() {
        let vlr = descriptor(3, 0, "a", 0.0, 0.0);
        assert!(parse_descriptors(&vlr, 20, 1).is_empty());
        let mut vlr = descriptor(1, 0, "a", 0.0, 0.0);
        vlr.extend(descriptor(99, 0, "unknown", 0.0, 0.0));
        vlr.extend(descriptor(1, 0, "b", 0.0, 0.0));
        let fields = parse_descriptors(&vlr, 20, 8);
        assert_eq!(fields.len(), 1);
    }

    #[test]
    fn no_data_and_duplicate_names() {
        let mut d = descriptor(6, 1, "v", 0.0, 0.0);
        d[40..48].copy_from_slice(&(-1i64).to_le_bytes());
        let mut vlr = d;
        vlr.extend(descriptor(1, 0, "v", 0.0, 0.0));
        let fields = parse_descriptors(&vlr, 0, 5);
        assert_eq!(fields[1].name, "v_2");
        assert!(fields[0].value(&(-1i32).to_le_bytes()).is_nan());
        assert_eq!(fields[0].value(&5i32.to_le_bytes()), 5.0);
    }
}
