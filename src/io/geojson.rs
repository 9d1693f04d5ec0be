//! A streaming GeoJSON writer for the step and entrance layers.
//!
//! Two variants of one layer:
//! - **WGS84** ([`CoordinateSystem::Wgs84`]): RFC 7946 GeoJSON, positions as
//!   `[longitude, latitude]` degrees (plus the height, when given, as a
//!   third number), rounded to 1e-8° (about 1 mm), no `crs` member. Any GIS,
//!   web map or `serde_json` reads it.
//! - **Source CRS** ([`CoordinateSystem::Source`]): the same features with
//!   the coordinates as measured (easting, northing in the cloud's CRS,
//!   rounded to 1 mm) and a top-level `"crs"` member naming the EPSG code
//!   the way GDAL and QGIS read it
//!   (`{"type":"name","properties":{"name":"urn:ogc:def:crs:EPSG::25829"}}`).
//!   **This variant is not RFC 7946**, which allows WGS84 only and has no
//!   `crs` member; it is the 2008 GeoJSON convention, kept because auditors
//!   overlay the results on cadastral maps in the national CRS without a
//!   round trip through WGS84.
//!
//! Output is byte-stable: one feature per line, in the order written;
//! member order fixed (`type`, `geometry`, `properties`); properties in
//! insertion order (serde_json's `preserve_order`); coordinates printed
//! with a fixed number of decimals, trailing zeros dropped. Polygon rings
//! are written closed and oriented by the right-hand rule (RFC 7946 §3.1.6:
//! exterior counter-clockwise, holes clockwise).
//!
//! Heights are passed through as given (the cloud's vertical datum), not
//! converted to the ellipsoidal heights RFC 7946 has in mind.
//!
//! The file is written through [`AtomicFile`]: it appears complete at
//! [`GeoJsonWriter::finish`] or not at all.

use crate::error::{Error, Result};
use crate::io::atomic::AtomicFile;
use serde_json::{Map, Value};
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::Path;

/// One position: `x`, `y` are longitude, latitude in degrees (WGS84 variant)
/// or easting, northing (source variant); `z` an optional height in metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Position {
    /// Longitude or easting.
    pub x: f64,
    /// Latitude or northing.
    pub y: f64,
    /// Height in metres, written as the third coordinate when present.
    pub z: Option<f64>,
}

impl Position {
    /// A 2D position.
    pub fn xy(x: f64, y: f64) -> Self {
        Position { x, y, z: None }
    }

    /// A 3D position.
    pub fn xyz(x: f64, y: f64, z: f64) -> Self {
        Position { x, y, z: Some(z) }
    }
}

impl From<(f64, f64)> for Position {
    fn from((x, y): (f64, f64)) -> Self {
        Position::xy(x, y)
    }
}

impl From<(f64, f64, f64)> for Position {
    fn from((x, y, z): (f64, f64, f64)) -> Self {
        Position::xyz(x, y, z)
    }
}

/// The geometries umbral writes.
#[derive(Debug, Clone, PartialEq)]
pub enum Geometry {
    /// One position (an entrance).
    Point(Position),
    /// Two or more positions (a step edge along the façade).
    LineString(Vec<Position>),
    /// Rings, the first the exterior, the others holes; each ring of three
    /// or more distinct positions. A ring that is not closed is closed on
    /// writing, and rings are reoriented to the right-hand rule.
    Polygon(Vec<Vec<Position>>),
    /// One or more lines (the risers of a stair).
    MultiLineString(Vec<Vec<Position>>),
}

/// A GeoJSON Feature: a geometry and its properties.
#[derive(Debug, Clone, PartialEq)]
pub struct Feature {
    /// The geometry.
    pub geometry: Geometry,
    /// The properties, written in insertion order.
    pub properties: Map<String, Value>,
}

impl Feature {
    /// A feature with no properties yet.
    pub fn new(geometry: Geometry) -> Self {
        Feature {
            geometry,
            properties: Map::new(),
        }
    }

    /// Adds (or replaces) a property, builder style.
    pub fn with(mut self, key: impl Into<String>, value: impl Into<Value>) -> Self {
        let _ = self.properties.insert(key.into(), value.into());
        self
    }
}

/// Which coordinates a file holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CoordinateSystem {
    /// WGS84 longitude/latitude, RFC 7946.
    Wgs84,
    /// The cloud's own CRS, not reprojected; `epsg` is written as a `"crs"`
    /// member when known (not RFC 7946).
    Source {
        /// EPSG code of the cloud's CRS; `None` writes no `crs` member.
        epsg: Option<u32>,
    },
}

/// How a [`GeoJsonWriter`] writes its file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GeoJsonOptions {
    /// WGS84 (RFC 7946) or the source CRS.
    pub crs: CoordinateSystem,
    /// Layer name, written as a top-level `"name"` member (GDAL uses it as
    /// the layer name; RFC 7946 allows such foreign members).
    pub name: Option<String>,
    /// Decimals of x and y; `None` for 8 (WGS84, ~1 mm) or 3 (source CRS,
    /// 1 mm). Heights always get 3 (1 mm).
    pub decimals: Option<u8>,
}

impl GeoJsonOptions {
    /// RFC 7946 WGS84 output, layer `name`.
    pub fn wgs84(name: impl Into<String>) -> Self {
        GeoJsonOptions {
            crs: CoordinateSystem::Wgs84,
            name: Some(name.into()),
            decimals: None,
        }
    }

    /// Source-CRS output (not RFC 7946), layer `name`.
    pub fn source(name: impl Into<String>, epsg: Option<u32>) -> Self {
        GeoJsonOptions {
            crs: CoordinateSystem::Source { epsg },
            name: Some(name.into()),
            decimals: None,
        }
    }
}

/// Writes a FeatureCollection one feature at a time:
/// [`create`](GeoJsonWriter::create) → [`write_feature`](GeoJsonWriter::write_feature)
/// … → [`finish`](GeoJsonWriter::finish).
///
/// Dropping it before `finish` leaves no file (and no temporary file).
#[derive(Debug)]
pub struct GeoJsonWriter {
    file: AtomicFile,
    wgs84: bool,
    decimals: usize,
    count: u64,
    line: String,
}

impl GeoJsonWriter {
    /// Starts `path` (written as `path.tmp` until [`GeoJsonWriter::finish`]).
    /// Errors name the file.
    pub fn create(path: impl AsRef<Path>, options: &GeoJsonOptions) -> Result<Self> {
        let wgs84 = options.crs == CoordinateSystem::Wgs84;
        let decimals = options
            .decimals
            .map_or(if wgs84 { 8 } else { 3 }, usize::from);
        let mut head = String::from("{\"type\":\"FeatureCollection\"");
        if let Some(name) = &options.name {
            head.push_str(",\"name\":");
            head.push_str(&Value::from(name.as_str()).to_string());
        }
        if let CoordinateSystem::Source { epsg: Some(code) } = options.crs {
            let _ = write!(
                head,
                ",\n\"crs\":{{\"type\":\"name\",\"properties\":{{\"name\":\"urn:ogc:def:crs:EPSG::{code}\"}}}}"
            );
        }
        head.push_str(",\n\"features\":[");
        let mut file = AtomicFile::create(path)?;
        file.write_all(head.as_bytes())
            .map_err(|e| Error::io(file.path(), e))?;
        Ok(GeoJsonWriter {
            file,
            wgs84,
            decimals,
            count: 0,
            line: String::new(),
        })
    }

    /// The file being written (its final name).
    pub fn path(&self) -> &Path {
        self.file.path()
    }

    /// Appends one feature. A geometry that cannot be written (too few
    /// positions, a non-finite coordinate, or in the WGS84 variant a
    /// position that is not a longitude/latitude) is an internal error
    /// naming the file and the feature's index; nothing of it is written.
    pub fn write_feature(&mut self, feature: &Feature) -> Result<()> {
        let mut line = std::mem::take(&mut self.line);
        line.clear();
        line.push_str(if self.count == 0 { "\n" } else { ",\n" });
        line.push_str("{\"type\":\"Feature\",\"geometry\":");
        let written = self.geometry(&mut line, &feature.geometry);
        let result = written.and_then(|()| {
            line.push_str(",\"properties\":");
            let props = serde_json::to_string(&feature.properties)
                .map_err(|e| self.bad_feature(&e.to_string()))?;
            line.push_str(&props);
            line.push('}');
            self.file
                .write_all(line.as_bytes())
                .map_err(|e| Error::io(self.file.path(), e))
        });
        self.line = line;
        result?;
        self.count += 1;
        Ok(())
    }

    /// Closes the collection and moves the file into place; returns the
    /// number of features written.
    pub fn finish(mut self) -> Result<u64> {
        let tail: &[u8] = if self.count == 0 { b"]}\n" } else { b"\n]}\n" };
        self.file
            .write_all(tail)
            .map_err(|e| Error::io(self.file.path(), e))?;
        let count = self.count;
        self.file.commit()?;
        Ok(count)
    }

    fn geometry(&self, out: &mut String, g: &Geometry) -> Result<()> {
        let (kind, min) = match g {
            Geometry::Point(_) => ("Point", 1),
            Geometry::LineString(_) => ("LineString", 2),
            Geometry::Polygon(_) => ("Polygon", 4),
            Geometry::MultiLineString(_) => ("MultiLineString", 2),
        };
        let _ = write!(out, "{{\"type\":\"{kind}\",\"coordinates\":");
        match g {
            Geometry::Point(p) => self.position(out, p)?,
            Geometry::LineString(line) => self.line(out, line, min, kind)?,
            Geometry::MultiLineString(lines) | Geometry::Polygon(lines) => {
                if lines.is_empty() {
                    return Err(self.bad_feature(&format!("{kind} with no coordinates")));
                }
                out.push('[');
                for (i, part) in lines.iter().enumerate() {
                    if i > 0 {
                        out.push(',');
                    }
                    if let Geometry::Polygon(_) = g {
                        self.ring(out, part, i == 0)?;
                    } else {
                        self.line(out, part, min, kind)?;
                    }
                }
                out.push(']');
            }
        }
        out.push('}');
        Ok(())
    }

    fn line(&self, out: &mut String, pts: &[Position], min: usize, kind: &str) -> Result<()> {
        if pts.len() < min {
            return Err(self.bad_feature(&format!(
                "{kind} line of {} position(s), needs {min}",
                pts.len()
            )));
        }
        out.push('[');
        for (i, p) in pts.iter().enumerate() {
            if i > 0 {
                out.push(',');
            }
            self.position(out, p)?;
        }
        out.push(']');
        Ok(())
    }

    /// A polygon ring: closed, exterior counter-clockwise, holes clockwise.
    fn ring(&self, out: &mut String, pts: &[Position], exterior: bool) -> Result<()> {
        let mut ring: Vec<Position> = pts.to_vec();
        if let Some(first) = ring.first().copied() {
            if ring.last().map(|p| (p.x, p.y)) != Some((first.x, first.y)) {
                ring.push(first);
            }
        }
        if ring.len() < 4 {
            return Err(self.bad_feature(&format!(
                "Polygon ring of {} position(s), needs 3 distinct ones",
                pts.len()
            )));
        }
        // Twice the signed area (shoelace), relative to the first vertex so
        // large projected coordinates do not cancel digits.
        let (x0, y0) = ring.first().map_or((0.0, 0.0), |p| (p.x, p.y));
        let area2: f64 = ring
            .iter()
            .zip(ring.iter().skip(1))
            .map(|(a, b)| (a.x - x0) * (b.y - y0) - (b.x - x0) * (a.y - y0))
            .sum();
        if (area2 > 0.0) != exterior {
            ring.reverse();
        }
        self.line(out, &ring, 4, "Polygon")
    }

    fn position(&self, out: &mut String, p: &Position) -> Result<()> {
        if !p.x.is_finite() || !p.y.is_finite() || p.z.is_some_and(|z| !z.is_finite()) {
            return Err(self.bad_feature(&format!("non-finite coordinate {p:?}")));
        }
        if self.wgs84 && (p.x.abs() > 180.0 || p.y.abs() > 90.0) {
            return Err(self.bad_feature(&format!(
                "position ({}, {}) is not a longitude/latitude: source-CRS coordinates \
                 written to a WGS84 file?",
                p.x, p.y
            )));
        }
        out.push('[');
        push_fixed(out, p.x, self.decimals);
        out.push(',');
        push_fixed(out, p.y, self.decimals);
        if let Some(z) = p.z {
            out.push(',');
            push_fixed(out, z, 3);
        }
        out.push(']');
        Ok(())
    }

    fn bad_feature(&self, what: &str) -> Error {
        Error::Internal(format!(
            "{}: feature {}: {what}",
            self.file.path().display(),
            self.count
        ))
    }
}

/// Appends `v` with `decimals` decimals, trailing zeros (and a bare point)
/// dropped, and no negative zero: `-8.5400000` → `-8.54`, `-0.000` → `0`.
pub(crate) fn push_fixed(out: &mut String, v: f64, decimals: usize) {
    let start = out.len();
    let _ = write!(out, "{v:.decimals$}");
    if out[start..].contains('.') {
        let trimmed = out.trim_end_matches('0').trim_end_matches('.').len();
        out.truncate(trimmed);
    }
    if &out[start..] == "-0" {
        out.truncate(start);
        out.push('0');
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fixed(v: f64, d: usize) -> String {
        let mut s = String::new();
        push_fixed(&mut s, v, d);
        s
    }

    #[test]
    fn numbers() {
        assert_eq!(fixed(-8.54, 8), "-8.54");
        assert_eq!(fixed(42.123456789, 8), "42.12345679");
        assert_eq!(fixed(-0.000000001, 8), "0");
        assert_eq!(fixed(537000.0, 3), "537000");
        assert_eq!(fixed(100.0, 0), "100");
        assert_eq!(fixed(1.0005, 3), "1"); // 1.0005 is 1.000499999… in binary
        assert_eq!(fixed(0.1 + 0.2, 8), "0.3");
    }

    fn read(path: &Path) -> Value {
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
    }

    #[test]
    fn exact_bytes() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("s.geojson");
        let mut w =
            GeoJsonWriter::create(&path, &GeoJsonOptions::source("steps", Some(25829))).unwrap();
        let line = Geometry::LineString(vec![
            Position::xy(537120.4121, 4747305.0),
            Position::xyz(537121.5, 4747305.9, 261.0456),
        ]);
        w.write_feature(&Feature::new(line).with("b", 1).with("a", "x\"y"))
            .unwrap();
        w.write_feature(&Feature::new(Geometry::Point(Position::xy(-0.0, 1.0))))
            .unwrap();
        w.finish().unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        let want = concat!(
            "{\"type\":\"FeatureCollection\",\"name\":\"steps\",\n",
            "\"crs\":{\"type\":\"name\",\"properties\":{\"name\":\"urn:ogc:def:crs:EPSG::25829\"}},\n",
            "\"features\":[\n",
            "{\"type\":\"Feature\",\"geometry\":{\"type\":\"LineString\",\"coordinates\":",
            "[[537120.412,4747305],[537121.5,4747305.9,261.046]]},",
            "\"properties\":{\"b\":1,\"a\":\"x\\\"y\"}},\n",
            "{\"type\":\"Feature\",\"geometry\":{\"type\":\"Point\",\"coordinates\":[0,1]},",
            "\"properties\":{}}\n",
            "]}\n"
        );
        assert_eq!(text, want);
    }

    #[test]
    fn empty_collection_is_valid() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("e.geojson");
        let w = GeoJsonWriter::create(&path, &GeoJsonOptions::wgs84("steps")).unwrap();
        assert_eq!(w.finish().unwrap(), 0);
        let v = read(&path);
        assert_eq!(v["type"], "FeatureCollection");
        assert_eq!(v["features"].as_array().unwrap().len(), 0);
        assert!(v.get("crs").is_none());
    }

    #[test]
    fn polygon_rings_closed_and_oriented() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.geojson");
        let mut w =
            GeoJsonWriter::create(&path, &GeoJsonOptions::source("doors", Some(25829))).unwrap();
        // Exterior given clockwise and open; hole given counter-clockwise.
        let ext = vec![
            Position::xy(537000.0, 4747000.0),
            Position::xy(537000.0, 4747010.0),
            Position::xy(537010.0, 4747010.0),
            Position::xy(537010.0, 4747000.0),
        ];
        let hole = vec![
            Position::xy(537002.0, 4747002.0),
            Position::xy(537004.0, 4747002.0),
            Position::xy(537004.0, 4747004.0),
            Position::xy(537002.0, 4747002.0),
        ];
        w.write_feature(&Feature::new(Geometry::Polygon(vec![ext, hole])))
            .unwrap();
        w.finish().unwrap();
        let v = read(&path);
        assert_eq!(
            v["crs"]["properties"]["name"],
            "urn:ogc:def:crs:EPSG::25829"
        );
        let rings = &v["features"][0]["geometry"]["coordinates"];
        let area = |r: &Value| {
            let p: Vec<(f64, f64)> = r
                .as_array()
                .unwrap()
                .iter()
                .map(|c| (c[0].as_f64().unwrap(), c[1].as_f64().unwrap()))
                .collect();
            assert_eq!(p.first(), p.last(), "ring closed");
            p.windows(2)
                .map(|w| w[0].0 * w[1].1 - w[1].0 * w[0].1)
                .sum::<f64>()
        };
        assert_eq!(rings[0].as_array().unwrap().len(), 5);
        assert!(area(&rings[0]) > 0.0, "exterior counter-clockwise");
        assert!(area(&rings[1]) < 0.0, "hole clockwise");
    }

    #[test]
    fn bad_geometry_is_named_and_writes_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bad.geojson");
        let mut w = GeoJsonWriter::create(&path, &GeoJsonOptions::wgs84("x")).unwrap();
        let cases = [
            Geometry::LineString(vec![Position::xy(1.0, 2.0)]),
            Geometry::Point(Position::xy(f64::NAN, 2.0)),
            Geometry::Point(Position::xy(537000.0, 4747000.0)),
            Geometry::Polygon(vec![]),
            Geometry::Polygon(vec![vec![Position::xy(0.0, 0.0), Position::xy(1.0, 0.0)]]),
            Geometry::MultiLineString(vec![vec![]]),
        ];
        for g in cases {
            let e = w.write_feature(&Feature::new(g)).unwrap_err().to_string();
            assert!(e.contains("bad.geojson: feature 0"), "{e}");
        }
        w.write_feature(&Feature::new(Geometry::Point(Position::xyz(1.0, 2.0, 3.0))))
            .unwrap();
        assert_eq!(w.finish().unwrap(), 1);
        let v = read(&path);
        assert_eq!(v["features"].as_array().unwrap().len(), 1);
        assert_eq!(
            v["features"][0]["geometry"]["coordinates"],
            serde_json::json!([1, 2, 3])
        );
    }
}
