//! The entrance layer: `entrances.geojson` (RFC 7946, WGS84),
//! `entrances-source.geojson` (the same features in the source CRS, not
//! reprojected) and `entrances.csv`. Documented in `docs/outputs.md`.
//!
//! Each entrance is a Point at the centre of its opening on the façade foot
//! (height: the sidewalk there). Properties: the measured entrance (kind,
//! risers, ramp, width, total rise, verdict and its reason, density and the
//! smallest detectable step) and OpenStreetMap-style tags: `entrance=yes`,
//! `wheelchair` (`yes` accessible, `no` inaccessible, `limited` an
//! inaccessible single step no higher than `osm_limited_step_m`, the OSM
//! convention; absent when undetermined), `step_count`, `incline` (ramps,
//! e.g. `8.0%`) and `width` (metres).

use crate::entrance::{Entrance, EntranceKind, Verdict};
use crate::error::Error;
use crate::error::Result;
use crate::io::csv_out::{CsvColumn, CsvWriter, Field};
use crate::io::geo::Georef;
use crate::io::geojson::{Feature, GeoJsonOptions, GeoJsonWriter, Geometry, Position};
use crate::model::Side;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};

/// Name of a kind as written (`single_step`, ...).
pub fn kind_name(k: EntranceKind) -> &'static str {
    match k {
        EntranceKind::Level => "level",
        EntranceKind::SingleStep => "single_step",
        EntranceKind::Stairs => "stairs",
        EntranceKind::Ramp => "ramp",
        EntranceKind::StepAndRamp => "step_and_ramp",
    }
}

/// Name of a verdict as written.
pub fn verdict_name(v: Verdict) -> &'static str {
    match v {
        Verdict::Accessible => "accessible",
        Verdict::Inaccessible => "inaccessible",
        Verdict::Undetermined => "undetermined",
    }
}

fn side_name(s: Side) -> &'static str {
    match s {
        Side::Left => "left",
        Side::Right => "right",
    }
}

/// The OSM `wheelchair` value of an entrance (None when undetermined).
/// `tags` = (`osm_limited_step_m`, the profile's smallest clear width).
pub fn wheelchair(e: &Entrance, tags: (f64, f64)) -> Option<&'static str> {
    match e.verdict {
        Verdict::Accessible => Some("yes"),
        Verdict::Undetermined => None,
        Verdict::Inaccessible => {
            let single = e.risers.len() == 1 && e.ramp.is_none();
            let low = e.total_rise_m <= tags.0;
            Some(if single && low && e.width_m >= tags.1 {
                "limited"
            } else {
                "no"
            })
        }
    }
}

fn r(v: f64, decimals: i32) -> Value {
    if v.is_finite() {
        let f = 10f64.powi(decimals);
        json!((v * f).round() / f)
    } else {
        Value::Null
    }
}

fn properties(e: &Entrance, x: f64, y: f64, tags: (f64, f64)) -> Feature {
    let risers: Vec<Value> = e
        .risers
        .iter()
        .map(|q| json!({"height_m": r(q.height_m, 4), "offset_m": r(q.offset_m, 3), "width_m": r(q.width_m, 3)}))
        .collect();
    let ramp = e.ramp.as_ref().map_or(Value::Null, |q| {
        json!({"slope_pct": r(q.slope_pct, 2), "length_m": r(q.length_m, 3), "rise_m": r(q.rise_m, 4)})
    });
    let mut f = Feature::new(Geometry::Point(Position::xy(0.0, 0.0)))
        .with("id", e.id)
        .with("stretch", e.stretch as u64)
        .with("side", side_name(e.side))
        .with("kind", kind_name(e.kind))
        .with("verdict", verdict_name(e.verdict))
        .with("reason", e.reason.as_str())
        .with("profile", e.profile.as_str())
        .with("width_m", r(e.width_m, 3))
        .with("total_rise_m", r(e.total_rise_m, 4))
        .with("risers", risers)
        .with("ramp", ramp)
        .with("density_pts_m2", r(e.density_pts_m2, 0))
        .with("min_detectable_m", r(e.min_detectable_m, 4))
        .with("x", r(x, 3))
        .with("y", r(y, 3))
        .with("entrance", "yes");
    if let Some(w) = wheelchair(e, tags) {
        f = f.with("wheelchair", w);
    }
    f = f
        .with("step_count", e.risers.len() as u64)
        .with("width", format!("{:.2}", e.width_m));
    if let Some(q) = &e.ramp {
        f = f.with("incline", format!("{:.1}%", q.slope_pct));
    }
    f
}

/// Writes the entrance files into `out`; returns their paths. `tags`
/// = (`entrances.osm_limited_step_m`, the profile's smallest clear width).
/// With `--crs local` (no WGS84 transform) `entrances.geojson` is not
/// written (one left by an earlier run is removed) and the CSV's lon/lat
/// are empty: a position is never guessed.
pub fn write_entrances(
    entrances: &[Entrance],
    georef: &Georef,
    tags: (f64, f64),
    out: &Path,
) -> Result<Vec<PathBuf>> {
    let wgs = out.join("entrances.geojson");
    let src = out.join("entrances-source.geojson");
    let csvp = out.join("entrances.csv");
    let geo = georef.wgs84();
    let mut gw = geo
        .map(|_| GeoJsonWriter::create(&wgs, &GeoJsonOptions::wgs84("entrances")))
        .transpose()?;
    if geo.is_none() {
        match std::fs::remove_file(&wgs) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(Error::io(&wgs, e)),
            _ => {}
        }
    }
    let mut gs = GeoJsonWriter::create(&src, &GeoJsonOptions::source("entrances", georef.epsg()))?;
    let cols = [
        CsvColumn::new("id"),
        CsvColumn::new("stretch"),
        CsvColumn::new("side"),
        CsvColumn::new("kind"),
        CsvColumn::new("verdict"),
        CsvColumn::fixed("x", 3),
        CsvColumn::fixed("y", 3),
        CsvColumn::fixed("z", 3),
        CsvColumn::fixed("lon", 8),
        CsvColumn::fixed("lat", 8),
        CsvColumn::fixed("x0", 3),
        CsvColumn::fixed("y0", 3),
        CsvColumn::fixed("x1", 3),
        CsvColumn::fixed("y1", 3),
        CsvColumn::fixed("width_m", 3),
        CsvColumn::new("step_count"),
        CsvColumn::new("riser_heights_m"),
        CsvColumn::fixed("total_rise_m", 4),
        CsvColumn::fixed("ramp_slope_pct", 2),
        CsvColumn::fixed("ramp_length_m", 3),
        CsvColumn::fixed("density_pts_m2", 0),
        CsvColumn::fixed("min_detectable_m", 4),
        CsvColumn::new("wheelchair"),
        CsvColumn::new("profile"),
        CsvColumn::new("reason"),
    ];
    let mut csv = CsvWriter::create(&csvp, &cols)?;
    let fin = |v: f64| {
        if v.is_finite() {
            Field::Float(v)
        } else {
            Field::Empty
        }
    };
    for e in entrances {
        let [x, y, z] = e.centre;
        let lonlat = geo.map(|g| g.lonlat(x, y)).transpose()?;
        let mut f = properties(e, x, y, tags);
        if let (Some((lon, lat)), Some(gw)) = (lonlat, gw.as_mut()) {
            f.geometry = Geometry::Point(Position::xyz(lon, lat, z));
            gw.write_feature(&f)?;
        }
        f.geometry = Geometry::Point(Position::xyz(x, y, z));
        gs.write_feature(&f)?;
        let hs: Vec<String> = e
            .risers
            .iter()
            .map(|q| format!("{:.4}", q.height_m))
            .collect();
        let hs = hs.join(";");
        csv.write_row(&[
            Field::from(e.id),
            Field::from(e.stretch),
            Field::from(side_name(e.side)),
            Field::from(kind_name(e.kind)),
            Field::from(verdict_name(e.verdict)),
            Field::from(x),
            Field::from(y),
            Field::from(z),
            lonlat.map_or(Field::Empty, |(lon, _)| Field::from(lon)),
            lonlat.map_or(Field::Empty, |(_, lat)| Field::from(lat)),
            Field::from(e.span[0][0]),
            Field::from(e.span[0][1]),
            Field::from(e.span[1][0]),
            Field::from(e.span[1][1]),
            fin(e.width_m),
            Field::from(e.risers.len()),
            Field::from(hs.as_str()),
            fin(e.total_rise_m),
            e.ramp.as_ref().map_or(Field::Empty, |q| fin(q.slope_pct)),
            e.ramp.as_ref().map_or(Field::Empty, |q| fin(q.length_m)),
            fin(e.density_pts_m2),
            fin(e.min_detectable_m),
            Field::from(wheelchair(e, tags).unwrap_or("")),
            Field::from(e.profile.as_str()),
            Field::from(e.reason.as_str()),
        ])?;
    }
    let mut files = Vec::new();
    if let Some(gw) = gw {
        let _ = gw.finish()?;
        files.push(wgs);
    }
    let _ = gs.finish()?;
    let _ = csv.finish()?;
    files.extend([src, csvp]);
    Ok(files)
}
