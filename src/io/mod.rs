//! Reading and writing files: point clouds (LAS/LAZ, PLY, XYZ/TXT) and
//! trajectories. Nothing in here knows about stages of the pipeline.
//!
//! Point clouds are read in chunks through [`PointSource`], so no file is ever
//! loaded whole: [`open_cloud`] picks the reader from the file's magic bytes
//! and extension.

#![deny(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing)]

pub mod atomic;
mod chunk;
mod crs;
pub mod csv_out;
pub mod entrances_out;
pub mod geo;
pub mod geojson;
mod guard;
pub mod las;
mod las_decode;
mod las_extra;
mod las_header;
pub mod las_labelled;
pub mod las_writer;
mod laz_chunks;
pub mod ply;
pub mod trajectory;
pub mod xyz;

mod text;

use crate::error::{Error, Result};
use crate::model::{Bounds3, PointColumns};
use std::path::{Path, PathBuf};

/// The container format of a point cloud file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum CloudFormat {
    /// ASPRS LAS, uncompressed.
    Las,
    /// LASzip-compressed LAS (including COPC).
    Laz,
    /// Stanford PLY (ASCII or binary).
    Ply,
    /// Whitespace/comma separated text, `x y z [extra columns]`.
    Xyz,
}

/// How the GPS time of a cloud is counted (LAS global encoding bit 0).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum GpsTimeType {
    /// Seconds since the start of the GPS week (0 ..= 604,800).
    WeekSeconds,
    /// Adjusted standard GPS time: GPS seconds since 1980-01-06 minus 1e9.
    AdjustedStandard,
}

/// Where a cloud's CRS came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CrsSource {
    /// An OGC WKT VLR (LAS 1.4 style).
    Wkt,
    /// GeoTIFF keys (GeoKeyDirectoryTag VLR).
    GeoTiff,
    /// No CRS information in the file.
    None,
}

/// The coordinate reference system of a cloud, as far as the file tells it.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Crs {
    /// EPSG code of the horizontal (projected) CRS, when it could be found.
    pub epsg: Option<u32>,
    /// The WKT text, when the file carries one.
    pub wkt: Option<String>,
    /// Where the information came from.
    pub source: CrsSource,
}

impl Crs {
    /// A CRS that is not known.
    pub fn unknown() -> Self {
        Crs {
            epsg: None,
            wkt: None,
            source: CrsSource::None,
        }
    }
}

/// Header facts about a point cloud file (what `umbral info` prints).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct CloudInfo {
    /// The file.
    pub path: PathBuf,
    /// Size of the file in bytes.
    pub file_size: u64,
    /// Container format.
    pub format: CloudFormat,
    /// LAS version as "major.minor" (LAS/LAZ only).
    pub version: Option<String>,
    /// LAS point data record format 0–10 (LAS/LAZ only).
    pub point_format: Option<u8>,
    /// Number of points the header announces (None for XYZ text, which has
    /// no header).
    pub point_count: Option<u64>,
    /// The legacy 32-bit point count of LAS headers (0 when the LAS 1.4
    /// count is used alone).
    pub legacy_point_count: Option<u32>,
    /// Bounds from the header (None when the format has no header bounds).
    pub bounds: Option<Bounds3>,
    /// Coordinate scale factors (LAS/LAZ only).
    pub scale: Option<[f64; 3]>,
    /// Coordinate offsets (LAS/LAZ only).
    pub offset: Option<[f64; 3]>,
    /// CRS from the VLRs.
    pub crs: Crs,
    /// GPS time base; None when the points carry no GPS time.
    pub gps_time_type: Option<GpsTimeType>,
    /// Names of the per-point extra attributes (LAS extra bytes, PLY
    /// properties beyond x y z, XYZ columns beyond the third).
    pub extra_fields: Vec<String>,
    /// Generating software and system identifier from the header.
    pub generating_software: Option<String>,
    /// System identifier from the header.
    pub system_identifier: Option<String>,
    /// True for a Cloud Optimized Point Cloud.
    pub is_copc: bool,
}

/// A chunked reader of points.
pub trait PointSource: Send {
    /// Header facts.
    fn info(&self) -> &CloudInfo;

    /// Clears `out` and fills it with up to `max` next points, returning how
    /// many were read; 0 means the end of the data. Errors name the file and,
    /// where it applies, the point index or line.
    fn read_chunk(&mut self, max: usize, out: &mut PointColumns) -> Result<usize>;

    /// From now on, parts of the data that fail to decode but after which
    /// decoding can resume (LAZ chunks with a chunk table) are skipped
    /// instead of ending the data; the others keep ending it. Nothing to do
    /// for formats without such parts.
    fn skip_bad_chunks(&mut self) {}

    /// From now on only `x`, `y`, `z`, `gps_time` and `index` are needed:
    /// the other columns of [`PointSource::read_chunk`] may be left empty,
    /// and a source may skip decoding them (a LAS 1.4 LAZ file's other
    /// layers: intensity, classification, flags, scan angle, user data,
    /// point source id, colour, NIR, wave packets and extra bytes). Call it
    /// before the first read. Nothing to do for sources that read every
    /// column anyway.
    fn geometry_only(&mut self) {}

    /// The parts skipped so far ([`PointSource::skip_bad_chunks`]).
    fn lost_chunks(&self) -> Vec<las::LostChunk> {
        Vec::new()
    }
}

/// Opens a point cloud for chunked reading, choosing the reader from the
/// file's first bytes (`LASF`, `ply`) and, for text, its extension.
pub fn open_cloud(path: &Path) -> Result<Box<dyn PointSource>> {
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    if meta.is_dir() {
        return Err(Error::bad_input(
            path,
            "is a directory, expected a point cloud file",
        ));
    }
    if meta.len() == 0 {
        return Err(Error::bad_input(path, "file is empty"));
    }
    let mut magic = [0u8; 4];
    {
        use std::io::Read;
        let mut f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
        let n = f.read(&mut magic).map_err(|e| Error::io(path, e))?;
        if n < 4 {
            magic = [0; 4];
        }
    }
    if &magic == b"LASF" {
        return Ok(Box::new(las::LasSource::open(path)?));
    }
    if &magic[..3] == b"ply" {
        return Ok(Box::new(ply::PlySource::open(path)?));
    }
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase());
    match ext.as_deref() {
        Some("las") | Some("laz") => Err(Error::bad_input(
            path,
            "not a LAS/LAZ file: it does not start with the \"LASF\" signature",
        )),
        Some("ply") => Err(Error::bad_input(
            path,
            "not a PLY file: it does not start with \"ply\"",
        )),
        _ => Ok(Box::new(xyz::XyzSource::open(path)?)),
    }
}
