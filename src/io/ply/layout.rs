//! Vertex layout: which vertex property fills which column of
//! [`PointColumns`](crate::model::PointColumns) — coordinates, GPS time,
//! intensity, extra columns — and where each property sits in a binary
//! record. The mapping rules are documented on the `ply` module.

use super::bad;
use super::header::{Element, Prop, Scalar};
use crate::error::{Error, Result};
use std::path::Path;

/// Where each vertex property goes.
pub(super) struct Layout {
    /// Type of every property, in record order.
    pub(super) types: Vec<Scalar>,
    /// Byte offset of every property in a binary record.
    pub(super) offsets: Vec<usize>,
    /// Bytes per binary record.
    pub(super) record: usize,
    /// Property index of `x`.
    pub(super) x: usize,
    /// Property index of `y`.
    pub(super) y: usize,
    /// Property index of `z`.
    pub(super) z: usize,
    /// Property index of the GPS time, if any.
    pub(super) time: Option<usize>,
    /// Property index of an integer intensity, if any.
    pub(super) intensity: Option<usize>,
    /// (property index, extra column name)
    pub(super) extras: Vec<(usize, String)>,
}

/// True for property names that hold a GPS time.
fn is_time_name(name: &str) -> bool {
    let n = name.to_ascii_lowercase();
    let n = n.strip_prefix("scalar_").unwrap_or(&n).replace('_', "");
    n == "gpstime" || n == "time"
}

/// True for property names that may hold a pulse intensity.
fn is_intensity_name(name: &str) -> bool {
    let n = name.to_ascii_lowercase();
    n == "intensity" || n == "reflectance" || n == "scalar_intensity"
}

/// Maps the vertex properties onto columns; fails on a duplicate
/// property name or a missing coordinate.
pub(super) fn build_layout(path: &Path, vertex: &Element) -> Result<Layout> {
    let mut names = Vec::new();
    let mut types = Vec::new();
    for p in &vertex.props {
        match p {
            Prop::Scalar { name, ty } => {
                names.push(name.as_str());
                types.push(*ty);
            }
            // Refused while parsing the header.
            Prop::List { .. } => {
                return Err(Error::Internal(
                    "list property in the PLY vertex layout".into(),
                ))
            }
        }
    }
    for (i, n) in names.iter().enumerate() {
        if names.iter().take(i).any(|m| m == n) {
            return Err(bad(
                path,
                format!("the vertex element declares the property \"{n}\" twice"),
            ));
        }
    }
    let find = |axis: &str| -> Result<usize> {
        if let Some(i) = names.iter().position(|n| *n == axis) {
            return Ok(i);
        }
        let ci: Vec<usize> = (0..names.len())
            .filter(|&i| names.get(i).is_some_and(|n| n.eq_ignore_ascii_case(axis)))
            .collect();
        match ci.as_slice() {
            [i] => Ok(*i),
            _ => Err(bad(
                path,
                format!(
                    "the vertex element has no \"{axis}\" property (it has: {})",
                    if names.is_empty() {
                        "none".to_string()
                    } else {
                        names.join(", ")
                    }
                ),
            )),
        }
    };
    let (x, y, z) = (find("x")?, find("y")?, find("z")?);
    let others = || {
        names
            .iter()
            .zip(types.iter())
            .enumerate()
            .filter(move |(i, _)| ![x, y, z].contains(i))
    };
    let time = others().find(|(_, (n, _))| is_time_name(n)).map(|(i, _)| i);
    let intensity = others()
        .find(|(i, (n, t))| Some(*i) != time && is_intensity_name(n) && t.is_integer())
        .map(|(i, _)| i);
    let extras = others()
        .filter(|(i, _)| Some(*i) != time)
        .map(|(i, (n, _))| (i, n.to_string()))
        .collect();
    let mut offsets = Vec::with_capacity(types.len());
    let mut record = 0usize;
    for t in &types {
        offsets.push(record);
        record += t.size();
    }
    Ok(Layout {
        types,
        offsets,
        record,
        x,
        y,
        z,
        time,
        intensity,
        extras,
    })
}
