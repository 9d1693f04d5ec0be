//! Packing points into raw LAS point records: the byte layout of each
//! point data record format (0–10) and the packing of one chunk of
//! [`PointColumns`] into records, extra bytes included, checking on the way
//! that every value fits its field.

use super::ExtraDataType;
use crate::error::{Error, Result};
use crate::model::PointColumns;
use std::path::Path;

/// Byte layout of one standard record (without extra bytes).
#[derive(Debug, Clone, Copy)]
pub(super) struct RecordLayout {
    /// Formats 6–10: 4-bit return numbers and an 8-bit classification.
    extended: bool,
    /// Has a GPS time.
    gps: bool,
    /// Has RGB.
    color: bool,
    /// Has near infrared.
    nir: bool,
    /// Has wave packet fields.
    waveform: bool,
}

impl RecordLayout {
    /// The layout of point data record format `n` (0–10).
    pub(super) fn for_format(n: u8) -> Self {
        let (extended, gps, color, nir, waveform) = match n {
            0 => (false, false, false, false, false),
            1 => (false, true, false, false, false),
            2 => (false, false, true, false, false),
            3 => (false, true, true, false, false),
            4 => (false, true, false, false, true),
            5 => (false, true, true, false, true),
            6 => (true, true, false, false, false),
            7 => (true, true, true, false, false),
            8 => (true, true, true, true, false),
            9 => (true, true, false, false, true),
            _ => (true, true, true, true, true),
        };
        RecordLayout {
            extended,
            gps,
            color,
            nir,
            waveform,
        }
    }
}

/// Appends the records of every point of `pts` to `bytes`, in layout `l`
/// with coordinate transforms `t`; `extras` are the extra-bytes columns in
/// record order. A value that does not fit its field is an error naming
/// `path` and the point's index in the chunk.
pub(super) fn pack(
    path: &Path,
    pts: &PointColumns,
    extras: &[(&[f64], ExtraDataType)],
    l: RecordLayout,
    t: las::Vector<las::Transform>,
    point_format: u8,
    bytes: &mut Vec<u8>,
) -> Result<()> {
    let n = pts.len();
    let max_ret = if l.extended { 15 } else { 7 };
    for i in 0..n {
        let bad = |what: String| Error::bad_input(path, format!("point {i} of the chunk: {what}"));
        for (v, tr, axis) in [
            (pts.x.get(i).copied().unwrap_or(f64::NAN), t.x, "x"),
            (pts.y.get(i).copied().unwrap_or(f64::NAN), t.y, "y"),
            (pts.z.get(i).copied().unwrap_or(f64::NAN), t.z, "z"),
        ] {
            let raw = ((v - tr.offset) / tr.scale).round();
            if !(raw >= i32::MIN as f64 && raw <= i32::MAX as f64) {
                return Err(bad(format!(
                    "{axis} = {v} does not fit the scale/offset of the file"
                )));
            }
            bytes.extend_from_slice(&(raw as i32).to_le_bytes());
        }
        // An empty column means the default value for every point.
        let get = |c: &[u8], d: u8| c.get(i).copied().unwrap_or(d);
        let intensity = pts.intensity.get(i).copied().unwrap_or(0);
        bytes.extend_from_slice(&intensity.to_le_bytes());
        let rn = get(&pts.return_number, 0);
        let nr = get(&pts.number_of_returns, 0);
        if rn > max_ret || nr > max_ret {
            return Err(bad(format!(
                "return number {rn} / number of returns {nr} exceed {max_ret}"
            )));
        }
        let class = get(&pts.classification, 0);
        let psid = pts.point_source_id.get(i).copied().unwrap_or(0);
        if l.extended {
            bytes.push(rn | (nr << 4));
            bytes.push(0); // classification flags, channel, scan direction, edge
            bytes.push(class);
            bytes.push(0); // user data
            bytes.extend_from_slice(&0i16.to_le_bytes()); // scan angle
        } else {
            if class > 31 {
                return Err(bad(format!(
                    "classification {class} does not fit the 5 bits of point format {}",
                    point_format
                )));
            }
            bytes.push(rn | (nr << 3));
            bytes.push(class);
            bytes.push(0); // scan angle rank
            bytes.push(0); // user data
        }
        bytes.extend_from_slice(&psid.to_le_bytes());
        if l.gps {
            let g = pts.gps_time.get(i).copied().unwrap_or(0.0);
            let g = if g.is_nan() { 0.0 } else { g };
            bytes.extend_from_slice(&g.to_le_bytes());
        }
        if l.color {
            bytes.extend_from_slice(&[0u8; 6]);
        }
        if l.nir {
            bytes.extend_from_slice(&[0u8; 2]);
        }
        if l.waveform {
            bytes.extend_from_slice(&[0u8; 29]);
        }
        for (col, ty) in extras {
            let v = col.get(i).copied().unwrap_or(f64::NAN);
            if let Some((lo, hi)) = ty.int_range() {
                if !(v.round() >= lo && v.round() <= hi) {
                    return Err(bad(format!("extra value {v} does not fit {ty:?}")));
                }
            }
            ty.push(v, bytes);
        }
    }
    Ok(())
}
