//! A streaming LAS/LAZ writer for [`PointColumns`] chunks, with LAS 1.4
//! extra-bytes fields and an OGC WKT CRS.
//!
//! Used by the simulator for its `cloud.laz` and by the pipeline for its
//! labelled output. Points are packed into raw point records by hand and
//! handed to the `las` crate in bulk ([`las::Writer::write_points`]), which
//! avoids building one `las::Point` (with its `Vec` of extra bytes) per point;
//! for LAZ the whole slab goes to the (parallel) compressor at once.
//!
//! The file is written as `NAME.tmp` beside the destination and renamed on
//! [`LasWriter::finish`], so a reader never sees a half-written file under the
//! final name; a writer dropped before `finish` removes its temporary file.
//!
//! The extra-bytes types and their VLR live in `extra_bytes.rs` (re-exported
//! here) and the packing of points into records in `record.rs`; this file
//! holds the writer's configuration, header and file lifecycle.

mod extra_bytes;
mod record;

pub use extra_bytes::{extra_bytes_vlr_data, ExtraDataType, ExtraFieldDef};

use crate::error::{Error, Result};
use crate::io::GpsTimeType;
use crate::model::PointColumns;
use record::RecordLayout;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// Everything that fixes the layout and header of a written LAS/LAZ file.
#[derive(Debug, Clone, PartialEq)]
pub struct LasWriterConfig {
    /// LAS version (major, minor); default 1.4.
    pub version: (u8, u8),
    /// Point data record format 0–10; default 6.
    pub point_format: u8,
    /// Coordinate scale factors; default 0.001 (1 mm).
    pub scale: [f64; 3],
    /// Coordinate offsets; pick them near the data so coordinates fit i32.
    pub offset: [f64; 3],
    /// OGC WKT of the CRS, written as a `LASF_Projection` 2112 VLR with the
    /// global-encoding WKT bit set.
    pub crs_wkt: Option<String>,
    /// GPS time base (global-encoding bit 0).
    pub gps_time_type: GpsTimeType,
    /// Extra-bytes fields appended to every record, in this order.
    pub extra_fields: Vec<ExtraFieldDef>,
    /// Header system identifier (at most 32 bytes).
    pub system_identifier: String,
    /// Header generating software (at most 32 bytes).
    pub generating_software: String,
    /// True to write LAZ (LASzip compressed).
    pub compress: bool,
}

impl Default for LasWriterConfig {
    fn default() -> Self {
        LasWriterConfig {
            version: (1, 4),
            point_format: 6,
            scale: [0.001; 3],
            offset: [0.0; 3],
            crs_wkt: None,
            gps_time_type: GpsTimeType::AdjustedStandard,
            extra_fields: Vec::new(),
            system_identifier: "umbral".to_string(),
            generating_software: concat!("umbral ", env!("CARGO_PKG_VERSION")).to_string(),
            compress: false,
        }
    }
}

/// A streaming, atomic LAS/LAZ writer taking [`PointColumns`] chunks.
pub struct LasWriter {
    writer: Option<las::Writer<BufWriter<File>>>,
    tmp: PathBuf,
    dest: PathBuf,
    cfg: LasWriterConfig,
    layout: RecordLayout,
    format: las::point::Format,
    transforms: las::Vector<las::Transform>,
    record_len: usize,
    written: u64,
}

impl std::fmt::Debug for LasWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LasWriter")
            .field("dest", &self.dest)
            .field("written", &self.written)
            .finish()
    }
}

/// Refuses a header or VLR string longer than LAS allows.
fn check_len(path: &Path, what: &str, s: &str) -> Result<()> {
    if s.len() > 32 {
        return Err(Error::bad_input(
            path,
            format!("{what} {s:?} is longer than the 32 bytes LAS allows"),
        ));
    }
    Ok(())
}

impl LasWriter {
    /// Creates `path.tmp` and writes the header; the file appears under
    /// `path` only when [`LasWriter::finish`] succeeds.
    pub fn create(path: &Path, cfg: &LasWriterConfig) -> Result<Self> {
        if cfg.point_format > 10 {
            return Err(Error::bad_input(
                path,
                format!("point format {} does not exist (0–10)", cfg.point_format),
            ));
        }
        let mut names = std::collections::HashSet::new();
        for f in &cfg.extra_fields {
            check_len(path, "extra field name", &f.name)?;
            check_len(path, "extra field description", &f.description)?;
            if f.name.is_empty() || !names.insert(f.name.as_str()) {
                return Err(Error::bad_input(
                    path,
                    format!("extra field name {:?} is empty or repeated", f.name),
                ));
            }
        }
        check_len(path, "system identifier", &cfg.system_identifier)?;
        check_len(path, "generating software", &cfg.generating_software)?;
        if cfg.scale.iter().any(|s| !(s.is_finite() && *s > 0.0))
            || cfg.offset.iter().any(|o| !o.is_finite())
        {
            return Err(Error::bad_input(
                path,
                "coordinate scale must be positive and offsets finite",
            ));
        }
        let layout = RecordLayout::for_format(cfg.point_format);
        let mut format = las::point::Format::new(cfg.point_format)
            .map_err(|e| Error::bad_input(path, e.to_string()))?;
        let extra_len: usize = cfg.extra_fields.iter().map(|f| f.data_type.size()).sum();
        format.extra_bytes =
            u16::try_from(extra_len).map_err(|_| Error::bad_input(path, "too many extra bytes"))?;
        format.is_compressed = cfg.compress;

        let mut builder = las::Builder::from(cfg.version);
        builder.point_format = format;
        builder.generating_software = cfg.generating_software.clone();
        builder.system_identifier = cfg.system_identifier.clone();
        builder.gps_time_type = match cfg.gps_time_type {
            GpsTimeType::WeekSeconds => las::GpsTimeType::Week,
            GpsTimeType::AdjustedStandard => las::GpsTimeType::Standard,
        };
        builder.transforms = las::Vector {
            x: las::Transform {
                scale: cfg.scale[0],
                offset: cfg.offset[0],
            },
            y: las::Transform {
                scale: cfg.scale[1],
                offset: cfg.offset[1],
            },
            z: las::Transform {
                scale: cfg.scale[2],
                offset: cfg.offset[2],
            },
        };
        if let Some(wkt) = &cfg.crs_wkt {
            let mut data = wkt.as_bytes().to_vec();
            data.push(0);
            builder.vlrs.push(las::Vlr {
                user_id: "LASF_Projection".to_string(),
                record_id: 2112,
                description: "OGC WKT coordinate system".to_string(),
                data,
            });
            builder.has_wkt_crs = true;
        }
        if !cfg.extra_fields.is_empty() {
            builder.vlrs.push(las::Vlr {
                user_id: "LASF_Spec".to_string(),
                record_id: 4,
                description: "Extra Bytes".to_string(),
                data: extra_bytes_vlr_data(&cfg.extra_fields),
            });
        }
        let header = builder
            .into_header()
            .map_err(|e| Error::bad_input(path, format!("cannot build LAS header: {e}")))?;
        let transforms = *header.transforms();

        let mut tmp_name = path.file_name().unwrap_or_default().to_os_string();
        tmp_name.push(".tmp");
        let tmp = path.with_file_name(tmp_name);
        // Read and write: the header is patched after the las writer closes
        // (see `finish_file`).
        let file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(true)
            .open(&tmp)
            .map_err(|e| Error::io(&tmp, e))?;
        let writer = las::Writer::new(BufWriter::with_capacity(1 << 20, file), header)
            .map_err(|e| las_err(&tmp, e));
        let writer = match writer {
            Ok(w) => w,
            Err(e) => {
                let _ = std::fs::remove_file(&tmp);
                return Err(e);
            }
        };
        let record_len = format.len() as usize;
        Ok(LasWriter {
            writer: Some(writer),
            tmp,
            dest: path.to_path_buf(),
            cfg: cfg.clone(),
            layout,
            format,
            transforms,
            record_len,
            written: 0,
        })
    }

    /// Number of points written so far.
    pub fn points_written(&self) -> u64 {
        self.written
    }

    /// Writes a chunk. Standard columns other than x, y, z may be empty
    /// (written as 0); every extra field must be present by name. Errors
    /// name the destination and the offending point of the chunk.
    pub fn write(&mut self, pts: &PointColumns) -> Result<()> {
        let n = pts.len();
        if n == 0 {
            return Ok(());
        }
        let path = self.dest.clone();
        let col_ok = |len: usize| len == 0 || len == n;
        if pts.y.len() != n
            || pts.z.len() != n
            || !col_ok(pts.gps_time.len())
            || !col_ok(pts.intensity.len())
            || !col_ok(pts.classification.len())
            || !col_ok(pts.return_number.len())
            || !col_ok(pts.number_of_returns.len())
            || !col_ok(pts.point_source_id.len())
        {
            return Err(Error::Internal(format!(
                "{}: point columns of unequal length",
                path.display()
            )));
        }
        let mut extras: Vec<(&[f64], ExtraDataType)> =
            Vec::with_capacity(self.cfg.extra_fields.len());
        for f in &self.cfg.extra_fields {
            let col = pts.extra(&f.name).ok_or_else(|| {
                Error::Internal(format!(
                    "{}: extra field {:?} missing from the points",
                    path.display(),
                    f.name
                ))
            })?;
            if col.len() != n {
                return Err(Error::Internal(format!(
                    "{}: extra field {:?} has {} values for {n} points",
                    path.display(),
                    f.name,
                    col.len()
                )));
            }
            extras.push((col, f.data_type));
        }
        let mut bytes = Vec::with_capacity(n * self.record_len);
        record::pack(
            &path,
            pts,
            &extras,
            self.layout,
            self.transforms,
            self.cfg.point_format,
            &mut bytes,
        )?;
        debug_assert_eq!(bytes.len(), n * self.record_len);
        let data = las::PointDataBuilder::new()
            .with_format(self.format)
            .with_transforms(self.transforms)
            .build_from_bytes(bytes)
            .map_err(|e| las_err(&self.tmp, e))?;
        let w = self
            .writer
            .as_mut()
            .ok_or_else(|| Error::Internal("write after finish".into()))?;
        w.write_points(&data).map_err(|e| las_err(&self.tmp, e))?;
        self.written += n as u64;
        Ok(())
    }

    /// Completes the header (counts, bounds), flushes and renames the
    /// temporary file to its final name. Returns the number of points.
    pub fn finish(mut self) -> Result<u64> {
        let w = self
            .writer
            .take()
            .ok_or_else(|| Error::Internal("finish called twice".into()))?;
        finish_file(w, &self.tmp, &self.dest)?;
        Ok(self.written)
    }
}

/// Closes a `las::Writer` over a temporary file, makes its header conform
/// to LAS 1.4 R15, syncs it and renames it to `dest`.
///
/// The `las` crate fills the legacy 32-bit point counts whenever the count
/// fits, but R15 requires them to be zero for point formats 6–10 (which
/// cannot be read by legacy readers anyway); strict readers and validators
/// (lasinfo, PDAL's writers.las conformance) flag a non-zero value.
pub(crate) fn finish_file(w: las::Writer<BufWriter<File>>, tmp: &Path, dest: &Path) -> Result<()> {
    use std::io::{Read, Seek, SeekFrom, Write};
    let buf = w.into_inner().map_err(|e| las_err(tmp, e))?;
    let mut file = buf
        .into_inner()
        .map_err(|e| Error::io(tmp, e.into_error()))?;
    let mut head = [0u8; 105];
    file.seek(SeekFrom::Start(0))
        .and_then(|_| file.read_exact(&mut head))
        .map_err(|e| Error::io(tmp, e))?;
    let (major, minor, format) = (head[24], head[25], head[104] & 0x3f);
    if major == 1 && minor >= 4 && format >= 6 {
        // Legacy point count (offset 107) and the five legacy counts by
        // return (111..131).
        file.seek(SeekFrom::Start(107))
            .and_then(|_| file.write_all(&[0u8; 24]))
            .map_err(|e| Error::io(tmp, e))?;
    }
    file.sync_all().map_err(|e| Error::io(tmp, e))?;
    drop(file);
    std::fs::rename(tmp, dest).map_err(|e| Error::io(dest, e))
}

impl Drop for LasWriter {
    fn drop(&mut self) {
        if let Some(mut w) = self.writer.take() {
            // `las::Writer` closes itself on drop and panics if that fails;
            // close it here and, if that fails, leak it rather than panic
            // inside a drop.
            if w.close().is_ok() {
                drop(w);
            } else {
                std::mem::forget(w);
            }
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// An error of the `las` crate, naming the file.
fn las_err(path: &Path, e: las::Error) -> Error {
    match e {
        las::Error::Io(io) => Error::io(path, io),
        other => Error::bad_input(path, format!("LAS writer: {other}")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::ExtraColumn;

    fn sample(n: usize) -> PointColumns {
        let mut p = PointColumns::default();
        for i in 0..n {
            p.x.push(520_000.0 + i as f64 * 0.123);
            p.y.push(4_670_000.0 - i as f64 * 0.071);
            p.z.push(20.0 + (i % 17) as f64 * 0.011);
            p.gps_time.push(457_690_418.0 + i as f64 * 1e-5);
            p.intensity.push((i * 37 % 65536) as u16);
            p.classification.push((i % 20) as u8);
            p.return_number.push(1);
            p.number_of_returns.push(1);
            p.point_source_id.push((i % 3) as u16 + 1);
        }
        p.extra = vec![
            ExtraColumn {
                name: "a".into(),
                values: (0..n).map(|i| (i % 14) as f64).collect(),
            },
            ExtraColumn {
                name: "b".into(),
                values: (0..n).map(|i| (i * 7 % 60_000) as f64).collect(),
            },
            ExtraColumn {
                name: "c".into(),
                values: (0..n).map(|i| i as f64 * 0.25 - 3.0).collect(),
            },
        ];
        p
    }

    fn cfg(format: u8, compress: bool) -> LasWriterConfig {
        LasWriterConfig {
            point_format: format,
            offset: [520_000.0, 4_670_000.0, 0.0],
            crs_wkt: Some("PROJCS[\"test\"]".into()),
            extra_fields: vec![
                ExtraFieldDef::new("a", ExtraDataType::U8, "class"),
                ExtraFieldDef::new("b", ExtraDataType::U16, "id"),
                ExtraFieldDef::new("c", ExtraDataType::F64, "value"),
            ],
            compress,
            ..LasWriterConfig::default()
        }
    }

    fn round_trip(format: u8, compress: bool) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(if compress { "t.laz" } else { "t.las" });
        let pts = sample(1000);
        let mut w = LasWriter::create(&path, &cfg(format, compress)).unwrap();
        let mut half = pts.clone();
        // Two chunks.
        let second = PointColumns {
            x: half.x.split_off(600),
            y: half.y.split_off(600),
            z: half.z.split_off(600),
            gps_time: half.gps_time.split_off(600),
            intensity: half.intensity.split_off(600),
            classification: half.classification.split_off(600),
            return_number: half.return_number.split_off(600),
            number_of_returns: half.number_of_returns.split_off(600),
            point_source_id: half.point_source_id.split_off(600),
            index: Vec::new(),
            extra: half
                .extra
                .iter_mut()
                .map(|e| ExtraColumn {
                    name: e.name.clone(),
                    values: e.values.split_off(600),
                })
                .collect(),
        };
        w.write(&half).unwrap();
        w.write(&second).unwrap();
        assert!(!path.exists(), "visible before finish");
        assert_eq!(w.finish().unwrap(), 1000);
        assert!(path.exists());
        assert!(!dir
            .path()
            .join(if compress { "t.laz.tmp" } else { "t.las.tmp" })
            .exists());

        let mut r = las::Reader::from_path(&path).unwrap();
        let h = r.header().clone();
        assert_eq!(h.number_of_points(), 1000);
        assert_eq!(h.point_format().to_u8().unwrap(), format);
        assert_eq!(h.point_format().extra_bytes, 11);
        assert!((h.bounds().min.x - 520_000.0).abs() < 1e-6);
        assert!((h.bounds().max.x - (520_000.0 + 999.0 * 0.123)).abs() < 1e-3);
        let eb = h
            .vlrs()
            .iter()
            .find(|v| v.user_id == "LASF_Spec" && v.record_id == 4)
            .unwrap();
        assert_eq!(eb.data.len(), 3 * 192);
        assert_eq!(&eb.data[4..5], b"a");
        assert_eq!(eb.data[2], 1);
        assert_eq!(eb.data[192 + 2], 3);
        assert_eq!(eb.data[384 + 2], 10);
        let wkt = h
            .vlrs()
            .iter()
            .find(|v| v.user_id == "LASF_Projection" && v.record_id == 2112)
            .unwrap();
        assert!(wkt.data.starts_with(b"PROJCS"));
        assert!(h.has_wkt_crs());
        let data = r.read_all().unwrap();
        // Raw class codes (las maps legacy code 12 to the overlap flag).
        let classes: Vec<u8> = data.classification().collect();
        assert_eq!(classes, pts.classification);
        for (i, p) in data.points().enumerate() {
            let p = p.unwrap();
            assert!((p.x - pts.x[i]).abs() < 6e-4);
            assert!((p.y - pts.y[i]).abs() < 6e-4);
            assert!((p.z - pts.z[i]).abs() < 6e-4);
            assert_eq!(p.intensity, pts.intensity[i]);
            assert_eq!(p.point_source_id, pts.point_source_id[i]);
            assert_eq!(p.return_number, 1);
            if let Some(t) = p.gps_time {
                assert_eq!(t, pts.gps_time[i]);
            }
            assert_eq!(p.extra_bytes[0] as f64, pts.extra[0].values[i]);
            assert_eq!(
                u16::from_le_bytes([p.extra_bytes[1], p.extra_bytes[2]]) as f64,
                pts.extra[1].values[i]
            );
            let c = f64::from_le_bytes(p.extra_bytes[3..11].try_into().unwrap());
            assert_eq!(c, pts.extra[2].values[i]);
        }
    }

    #[test]
    fn round_trip_every_las_format() {
        for f in 0..=10 {
            round_trip(f, false);
        }
    }

    #[test]
    fn round_trip_laz() {
        for f in [0, 1, 2, 3, 6, 7, 8] {
            round_trip(f, true);
        }
    }

    #[test]
    fn dropped_writer_removes_temp_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x.laz");
        {
            let mut w = LasWriter::create(&path, &cfg(6, true)).unwrap();
            w.write(&sample(10)).unwrap();
            assert!(dir.path().join("x.laz.tmp").exists());
        }
        assert!(!dir.path().join("x.laz.tmp").exists());
        assert!(!path.exists());
    }

    #[test]
    fn bad_values_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x.las");
        let mut w = LasWriter::create(&path, &cfg(1, false)).unwrap();
        let mut p = sample(3);
        p.extra[0].values[1] = 300.0;
        let e = w.write(&p).unwrap_err().to_string();
        assert!(e.contains("point 1") && e.contains("x.las"), "{e}");
        let mut p = sample(3);
        p.extra.pop();
        assert!(w.write(&p).is_err());
        let mut p = sample(3);
        p.classification[2] = 40;
        assert!(w.write(&p).is_err());
        let e = LasWriter::create(
            &path,
            &LasWriterConfig {
                point_format: 6,
                version: (1, 2),
                ..cfg(6, false)
            },
        );
        assert!(e.is_err());
    }
}
