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
//! here), the packing of points into records in `record.rs` and the
//! temporary-file lifecycle it shares with the labelled writer in
//! `common.rs`; this file holds the writer's configuration and header.

mod common;
mod extra_bytes;
mod record;

pub(crate) use common::TmpLasFile;

pub use extra_bytes::{extra_bytes_vlr_data, ExtraDataType, ExtraFieldDef};

use crate::error::{Error, Result};
use crate::io::GpsTimeType;
use crate::model::PointColumns;
use record::RecordLayout;
use std::path::Path;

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
    file: TmpLasFile,
    cfg: LasWriterConfig,
    layout: RecordLayout,
    transforms: las::Vector<las::Transform>,
    record_len: usize,
}

impl std::fmt::Debug for LasWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LasWriter")
            .field("dest", &self.file.dest())
            .field("written", &self.file.written())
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
        let file = TmpLasFile::create(path, header, format)?;
        let record_len = format.len() as usize;
        Ok(LasWriter {
            file,
            cfg: cfg.clone(),
            layout,
            transforms,
            record_len,
        })
    }

    /// Number of points written so far.
    pub fn points_written(&self) -> u64 {
        self.file.written()
    }

    /// Writes a chunk. Standard columns other than x, y, z may be empty
    /// (written as 0); every extra field must be present by name. Errors
    /// name the destination and the offending point of the chunk.
    pub fn write(&mut self, pts: &PointColumns) -> Result<()> {
        let n = pts.len();
        if n == 0 {
            return Ok(());
        }
        let path = self.file.dest().to_path_buf();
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
        self.file.write_records(bytes, n)
    }

    /// Completes the header (counts, bounds), flushes and renames the
    /// temporary file to its final name. Returns the number of points.
    pub fn finish(self) -> Result<u64> {
        self.file.finish()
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
