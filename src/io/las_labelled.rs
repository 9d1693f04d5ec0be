//! A LAS/LAZ writer that copies a source file's raw point records unchanged
//! and appends one `umbral_label` byte to each.
//!
//! [`crate::io::las_writer::LasWriter`] packs records from
//! [`PointColumns`](crate::model::PointColumns), which do not carry every
//! attribute (scan angle, flags, user data, colour, NIR, wave packets, the
//! input's own extra bytes). This sibling takes the records as the reader
//! stored them ([`LasSource::read_raw_chunk`](crate::io::las::LasSource::read_raw_chunk))
//! and writes them byte for byte in the same point format, scale and offset,
//! with the record extended by one byte:
//!
//! - the Extra Bytes VLR is the input's descriptors, then (when they describe
//!   fewer bytes than the input's records carry) "undocumented" descriptors
//!   (data type 0) covering the rest, then the `umbral_label` (u8)
//!   descriptor; an input whose descriptors claim more bytes than its records
//!   have gets its whole extra area described as undocumented;
//! - an input that already has a u8 `umbral_label` field (an umbral output
//!   fed back in) keeps its layout, and the label is written into that byte;
//! - every other VLR and EVLR is copied (CRS, ...), except LASzip and COPC
//!   records, which describe the input's compression and tiling, not ours;
//! - the version written is LAS 1.4 (extra bytes are a 1.4 feature), the GPS
//!   time type and WKT bits of the global encoding are kept; bounds and
//!   counts are recomputed from the points written.
//!
//! Waveform packet offsets (formats 4, 5, 9, 10) are copied as they are, but
//! the waveform data itself is not: they point nowhere in the output.
//!
//! The file is written as `NAME.tmp` and renamed by [`LabelledLasWriter::finish`].

use crate::error::{Error, Result};
use crate::io::las::RawLayout;
use crate::io::las_writer::{extra_bytes_vlr_data, ExtraDataType, ExtraFieldDef, TmpLasFile};
use std::path::Path;

/// Points per chunk of the LAZ files written (the `las` crate's default,
/// the laz crate's `DEFAULT_CHUNK_SIZE`): writers that batch their
/// records for parallel compression cut the batches at multiples of it.
pub const LAZ_CHUNK_POINTS: usize = 50_000;
/// Name of the label field.
pub const LABEL_FIELD: &str = "umbral_label";
/// Size of one Extra Bytes descriptor.
const DESCRIPTOR_LEN: usize = 192;

/// Where the label goes in an output record.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum LabelSlot {
    /// Appended after the input record.
    Append,
    /// Overwrites the input's own `umbral_label` byte at this offset.
    InPlace(usize),
}

/// Copies raw records of one point layout and adds the label byte.
pub struct LabelledLasWriter {
    file: TmpLasFile,
    in_len: usize,
    slot: LabelSlot,
    buf: Vec<u8>,
}

impl std::fmt::Debug for LabelledLasWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LabelledLasWriter")
            .field("dest", &self.file.dest())
            .field("written", &self.file.written())
            .finish()
    }
}

/// Bytes one descriptor documents, or None for a type this writer does not
/// know the size of.
fn descriptor_size(d: &[u8]) -> Option<usize> {
    let code = *d.get(2)?;
    let n = match code {
        0 => return Some(usize::from(*d.get(3)?).max(1)),
        1..=10 => 1,
        11..=20 => 2,
        21..=30 => 3,
        _ => return None,
    };
    let base = (code - 1) % 10 + 1;
    Some(ExtraDataType::from_code(base)?.size() * n)
}

/// A descriptor name as text.
fn descriptor_name(d: &[u8]) -> String {
    let raw = d.get(4..36).unwrap_or_default();
    let end = raw.iter().position(|b| *b == 0).unwrap_or(raw.len());
    String::from_utf8_lossy(raw.get(..end).unwrap_or(raw)).into_owned()
}

/// Descriptors of `n` undocumented bytes (data type 0, size in options).
fn undocumented(mut n: usize) -> Vec<u8> {
    let mut out = Vec::new();
    while n > 0 {
        let k = n.min(255);
        let mut d = [0u8; DESCRIPTOR_LEN];
        d[3] = k as u8;
        out.extend_from_slice(&d);
        n -= k;
    }
    out
}

/// The output Extra Bytes VLR payload and label slot for `layout`.
fn plan_extra_bytes(layout: &RawLayout) -> (Vec<u8>, LabelSlot) {
    let extra_len = layout.record_len - layout.base_len;
    let old = layout.extra_bytes_vlr().unwrap_or_default();
    let old = old
        .get(..old.len() - old.len() % DESCRIPTOR_LEN)
        .unwrap_or_default();
    let mut documented = Some(0usize);
    for d in old.chunks_exact(DESCRIPTOR_LEN) {
        let at = documented;
        documented = documented.zip(descriptor_size(d)).map(|(a, b)| a + b);
        if let (Some(at), Some(_)) = (at, documented) {
            if d.get(2) == Some(&ExtraDataType::U8.code())
                && descriptor_name(d) == LABEL_FIELD
                && at < extra_len
            {
                return (old.to_vec(), LabelSlot::InPlace(layout.base_len + at));
            }
        }
    }
    let mut data = match documented {
        Some(n) if n <= extra_len => {
            let mut v = old.to_vec();
            v.extend(undocumented(extra_len - n));
            v
        }
        _ => undocumented(extra_len),
    };
    data.extend(extra_bytes_vlr_data(&[ExtraFieldDef::new(
        LABEL_FIELD,
        ExtraDataType::U8,
        "umbral label (docs/outputs.md)",
    )]));
    (data, LabelSlot::Append)
}

impl LabelledLasWriter {
    /// Creates `path.tmp` for records of `layout`; LAZ when `compress`.
    pub fn create(path: &Path, layout: &RawLayout, compress: bool) -> Result<Self> {
        let (eb, slot) = plan_extra_bytes(layout);
        let out_len = match slot {
            LabelSlot::Append => layout.record_len + 1,
            LabelSlot::InPlace(_) => layout.record_len,
        };
        let mut format = las::point::Format::new(layout.point_format)
            .map_err(|e| Error::bad_input(path, e.to_string()))?;
        format.extra_bytes = u16::try_from(out_len - layout.base_len)
            .map_err(|_| Error::bad_input(path, "too many extra bytes"))?;
        format.is_compressed = compress;
        let mut builder = las::Builder::from((1, 4));
        builder.point_format = format;
        builder.generating_software = concat!("umbral ", env!("CARGO_PKG_VERSION")).to_string();
        builder.system_identifier = "umbral".to_string();
        builder.gps_time_type = if layout.global_encoding & 1 == 1 {
            las::GpsTimeType::Standard
        } else {
            las::GpsTimeType::Week
        };
        builder.has_wkt_crs = layout.global_encoding & 0x10 != 0;
        let [sx, sy, sz] = layout.scale;
        let [ox, oy, oz] = layout.offset;
        let t = |scale: f64, offset: f64| las::Transform { scale, offset };
        builder.transforms = las::Vector {
            x: t(sx, ox),
            y: t(sy, oy),
            z: t(sz, oz),
        };
        for v in &layout.vlrs {
            if v.user_id == "LASF_Spec" && v.record_id == 4 {
                continue;
            }
            let vlr = las::Vlr {
                user_id: v.user_id.clone(),
                record_id: v.record_id,
                description: v.description.clone(),
                data: v.data.clone(),
            };
            if v.extended {
                builder.evlrs.push(vlr);
            } else {
                builder.vlrs.push(vlr);
            }
        }
        builder.vlrs.push(las::Vlr {
            user_id: "LASF_Spec".to_string(),
            record_id: 4,
            description: "Extra Bytes".to_string(),
            data: eb,
        });
        let header = builder
            .into_header()
            .map_err(|e| Error::bad_input(path, format!("cannot build LAS header: {e}")))?;
        Ok(LabelledLasWriter {
            file: TmpLasFile::create(path, header, format)?,
            in_len: layout.record_len,
            slot,
            buf: Vec::new(),
        })
    }

    /// Number of points written so far.
    pub fn points_written(&self) -> u64 {
        self.file.written()
    }

    /// Writes records (`labels.len()` of them, concatenated in `records`)
    /// with their labels.
    pub fn write(&mut self, records: &[u8], labels: &[u8]) -> Result<()> {
        let n = labels.len();
        if records.len() != n * self.in_len {
            return Err(Error::Internal(format!(
                "{}: {} record bytes for {n} labels of {}-byte records",
                self.file.dest().display(),
                records.len(),
                self.in_len
            )));
        }
        if n == 0 {
            return Ok(());
        }
        let mut bytes = std::mem::take(&mut self.buf);
        bytes.clear();
        match self.slot {
            LabelSlot::Append => {
                bytes.reserve(n * (self.in_len + 1));
                for (rec, l) in records.chunks_exact(self.in_len).zip(labels) {
                    bytes.extend_from_slice(rec);
                    bytes.push(*l);
                }
            }
            LabelSlot::InPlace(at) => {
                bytes.extend_from_slice(records);
                for (rec, l) in bytes.chunks_exact_mut(self.in_len).zip(labels) {
                    if let Some(b) = rec.get_mut(at) {
                        *b = *l;
                    }
                }
            }
        }
        self.file.write_records(bytes, n)
    }

    /// Completes the header, flushes and renames the file into place;
    /// returns the number of points.
    pub fn finish(self) -> Result<u64> {
        self.file.finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::las::LasSource;
    use crate::io::las_writer::{LasWriter, LasWriterConfig};
    use crate::model::{ExtraColumn, PointColumns};

    fn input(path: &Path, n: usize) {
        let mut p = PointColumns::default();
        for i in 0..n {
            p.x.push(520_000.0 + i as f64 * 0.01);
            p.y.push(4_670_000.0);
            p.z.push(10.0 + i as f64 * 0.001);
            p.gps_time.push(4.5e8 + i as f64);
            p.intensity.push(i as u16);
            p.classification.push(2);
            p.return_number.push(1);
            p.number_of_returns.push(1);
            p.point_source_id.push(7);
        }
        p.extra = vec![ExtraColumn {
            name: "mine".into(),
            values: (0..n).map(|i| (i % 200) as f64).collect(),
        }];
        let cfg = LasWriterConfig {
            point_format: 7,
            offset: [520_000.0, 4_670_000.0, 0.0],
            crs_wkt: Some("PROJCS[\"t\"]".into()),
            extra_fields: vec![ExtraFieldDef::new("mine", ExtraDataType::U8, "")],
            compress: true,
            ..LasWriterConfig::default()
        };
        let mut w = LasWriter::create(path, &cfg).unwrap();
        w.write(&p).unwrap();
        let _ = w.finish().unwrap();
    }

    fn copy(src: &Path, dst: &Path, label: impl Fn(usize) -> u8) {
        let mut s = LasSource::open(src).unwrap();
        let layout = s.raw_layout();
        let mut w = LabelledLasWriter::create(dst, &layout, true).unwrap();
        let mut buf = Vec::new();
        let mut at = 0;
        loop {
            let n = s.read_raw_chunk(300, &mut buf).unwrap();
            if n == 0 {
                break;
            }
            let labels: Vec<u8> = (at..at + n).map(&label).collect();
            w.write(&buf, &labels).unwrap();
            at += n;
        }
        assert_eq!(w.finish().unwrap() as usize, at);
    }

    #[test]
    fn records_are_copied_and_labelled() {
        let dir = tempfile::tempdir().unwrap();
        let (a, b, c) = (
            dir.path().join("a.laz"),
            dir.path().join("b.laz"),
            dir.path().join("c.laz"),
        );
        input(&a, 1000);
        copy(&a, &b, |i| (i % 6) as u8);
        let read = |p: &Path| {
            let mut s = crate::io::open_cloud(p).unwrap();
            let mut cols = PointColumns::default();
            let _ = s.read_chunk(10_000, &mut cols).unwrap();
            (s.info().clone(), cols)
        };
        let (ia, pa) = read(&a);
        let (ib, pb) = read(&b);
        assert_eq!(ib.point_format, Some(7));
        assert_eq!(ib.crs, ia.crs);
        assert_eq!(ib.gps_time_type, ia.gps_time_type);
        assert_eq!(ib.extra_fields, vec!["mine", LABEL_FIELD]);
        assert_eq!(pa.x, pb.x);
        assert_eq!(pa.gps_time, pb.gps_time);
        assert_eq!(pa.intensity, pb.intensity);
        assert_eq!(pa.extra("mine"), pb.extra("mine"));
        let l = pb.extra(LABEL_FIELD).unwrap();
        assert!(l.iter().enumerate().all(|(i, v)| *v == (i % 6) as f64));
        // Fed back in: the label byte is reused, not added again.
        copy(&b, &c, |_| 5);
        let (ic, pc) = read(&c);
        assert_eq!(ic.extra_fields, vec!["mine", LABEL_FIELD]);
        assert!(pc.extra(LABEL_FIELD).unwrap().iter().all(|v| *v == 5.0));
    }
}
