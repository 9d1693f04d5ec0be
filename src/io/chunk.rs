//! Filling a [`PointColumns`] chunk from decoded values, and the
//! [`CloudInfo`] of a file without a LAS header, shared by the PLY and XYZ
//! readers: both decode one point into a slice of f64 values and map them to
//! columns through a layout with extra fields `(value index, name)`.

use crate::io::{CloudFormat, CloudInfo, Crs};
use crate::model::{ExtraColumn, PointColumns};
use std::path::Path;

/// The most points reserved up front per chunk (columns grow beyond it).
const MAX_RESERVE: usize = 1 << 16;

/// The info of a PLY or XYZ file: no version, point format, bounds, scale,
/// offset, CRS, GPS time type or software fields.
pub(crate) fn plain_info(
    path: &Path,
    file_size: u64,
    format: CloudFormat,
    point_count: Option<u64>,
    extras: &[(usize, String)],
) -> CloudInfo {
    CloudInfo {
        path: path.to_path_buf(),
        file_size,
        format,
        version: None,
        point_format: None,
        point_count,
        legacy_point_count: None,
        bounds: None,
        scale: None,
        offset: None,
        crs: Crs::unknown(),
        gps_time_type: None,
        extra_fields: extras.iter().map(|(_, n)| n.clone()).collect(),
        generating_software: None,
        system_identifier: None,
        is_copc: false,
    }
}

/// Clears `out`, gives it one (empty) extra column per entry of `extras`
/// (keeping its columns when the names already match) and reserves room for
/// `n` points (at most [`MAX_RESERVE`]).
pub(crate) fn start_chunk(out: &mut PointColumns, extras: &[(usize, String)], n: usize) {
    out.clear();
    let names_match = out.extra.len() == extras.len()
        && out.extra.iter().zip(extras).all(|(c, (_, n))| &c.name == n);
    if !names_match {
        out.extra = extras
            .iter()
            .map(|(_, n)| ExtraColumn {
                name: n.clone(),
                values: Vec::new(),
            })
            .collect();
    }
    let reserve = n.min(MAX_RESERVE);
    out.reserve(reserve);
    for c in &mut out.extra {
        c.values.reserve(reserve);
    }
}

/// Appends one point: the checked coordinates `xyz`, GPS time, intensity,
/// source index and the extra fields taken from `vals` (zero for the other
/// standard columns).
pub(crate) fn push_point(
    out: &mut PointColumns,
    xyz: [f64; 3],
    gps_time: f64,
    intensity: u16,
    index: u64,
    extras: &[(usize, String)],
    vals: &[f64],
) {
    out.x.push(xyz[0]);
    out.y.push(xyz[1]);
    out.z.push(xyz[2]);
    out.gps_time.push(gps_time);
    out.intensity.push(intensity);
    out.classification.push(0);
    out.return_number.push(0);
    out.number_of_returns.push(0);
    out.point_source_id.push(0);
    out.index.push(index);
    for (col, (c, _)) in out.extra.iter_mut().zip(extras) {
        col.values.push(vals.get(*c).copied().unwrap_or(f64::NAN));
    }
}
