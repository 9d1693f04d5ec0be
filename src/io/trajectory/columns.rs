//! Which column of a trajectory file holds which field: the fields
//! ([`TrajField`]) and their header-name aliases, a column given by
//! position or name ([`ColumnRef`]), the explicit map of the CLI's
//! `--traj-columns` ([`ColumnMap`]), and how the reader resolves the
//! columns of one file to positions — from that map, from the header names,
//! or by position when there is no header.

use crate::error::{Error, Result};
use std::fmt;
use std::path::Path;
use std::str::FromStr;

/// A trajectory field a column can hold.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum TrajField {
    /// Time, seconds.
    Time,
    /// Easting.
    X,
    /// Northing.
    Y,
    /// Height.
    Z,
    /// Roll angle.
    Roll,
    /// Pitch angle.
    Pitch,
    /// Heading angle.
    Heading,
}

impl TrajField {
    /// Every field, in the positional order of a file without header.
    pub const ALL: [TrajField; 7] = [
        TrajField::Time,
        TrajField::X,
        TrajField::Y,
        TrajField::Z,
        TrajField::Roll,
        TrajField::Pitch,
        TrajField::Heading,
    ];

    /// The canonical name (`time`, `x`, ..., `heading`).
    pub fn name(self) -> &'static str {
        match self {
            TrajField::Time => "time",
            TrajField::X => "x",
            TrajField::Y => "y",
            TrajField::Z => "z",
            TrajField::Roll => "roll",
            TrajField::Pitch => "pitch",
            TrajField::Heading => "heading",
        }
    }

    /// The field a header name (or column-map key) stands for, by the alias
    /// table in the [module documentation](super); None for other names.
    pub fn from_alias(name: &str) -> Option<TrajField> {
        let n = normalize_name(name);
        Some(match n.as_str() {
            "time" | "gps_time" | "gpstime" | "gps time" | "t" | "timestamp" | "%time"
            | "utc_time" | "utctime" => TrajField::Time,
            "x" | "easting" | "e" | "east" => TrajField::X,
            "y" | "northing" | "n" | "north" => TrajField::Y,
            "z" | "height" | "alt" | "altitude" | "elevation" => TrajField::Z,
            "roll" => TrajField::Roll,
            "pitch" => TrajField::Pitch,
            "heading" | "yaw" | "azimuth" => TrajField::Heading,
            _ => return None,
        })
    }

    /// Index of the field in [`TrajField::ALL`] (and in a [`Resolved`]).
    pub(super) fn slot(self) -> usize {
        self as usize
    }
}

/// Lowercases a header name and strips quotes and a trailing unit in
/// brackets or parentheses (`"Time [s]"` → `time`).
fn normalize_name(name: &str) -> String {
    let mut t = name.trim();
    for (open, close) in [('"', '"'), ('\'', '\'')] {
        if t.len() >= 2 && t.starts_with(open) && t.ends_with(close) {
            t = t[1..t.len() - 1].trim();
        }
    }
    for (open, close) in [('[', ']'), ('(', ')')] {
        if t.ends_with(close) {
            if let Some(i) = t.rfind(open) {
                if i > 0 {
                    t = t[..i].trim();
                }
            }
        }
    }
    t.to_lowercase()
}

/// A column, by 0-based position or by header name.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub enum ColumnRef {
    /// 0-based position in the line.
    Index(usize),
    /// Header name, matched case-insensitively.
    Name(String),
}

impl fmt::Display for ColumnRef {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ColumnRef::Index(i) => write!(f, "{i}"),
            ColumnRef::Name(n) => write!(f, "{n}"),
        }
    }
}

/// Which column holds which trajectory field. `time` None means a path
/// without time; `roll`, `pitch`, `heading` None mean the file has none.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ColumnMap {
    /// Time column.
    pub time: Option<ColumnRef>,
    /// Easting column.
    pub x: ColumnRef,
    /// Northing column.
    pub y: ColumnRef,
    /// Height column.
    pub z: ColumnRef,
    /// Roll column.
    pub roll: Option<ColumnRef>,
    /// Pitch column.
    pub pitch: Option<ColumnRef>,
    /// Heading column.
    pub heading: Option<ColumnRef>,
}

impl ColumnMap {
    /// Parses a map such as `"time=0,x=1,y=2,z=3,heading=6"` (0-based
    /// positions) or `"time=GPSTime,x=Easting,y=Northing,z=H"` (header
    /// names), as given to the CLI's `--traj-columns`. Keys are the field
    /// names or their aliases, case-insensitive; `x`, `y` and `z` are
    /// required; leaving out `time` means a path without time. Errors are
    /// [`Error::Usage`].
    #[allow(
        clippy::indexing_slicing,
        reason = "a [_; 7] array indexed by TrajField::slot() (< 7) and its positions in TrajField::ALL"
    )]
    pub fn parse(s: &str) -> Result<ColumnMap> {
        let usage = |what: String| Error::Usage(format!("trajectory column map {s:?}: {what}"));
        let mut slots: [Option<ColumnRef>; 7] = Default::default();
        for item in s.split(',') {
            let item = item.trim();
            if item.is_empty() {
                continue;
            }
            let Some((key, value)) = item.split_once('=') else {
                return Err(usage(format!(
                    "{item:?} is not of the form field=column (e.g. x=1 or x=Easting)"
                )));
            };
            let (key, value) = (key.trim(), value.trim());
            let field = TrajField::from_alias(key).ok_or_else(|| {
                usage(format!(
                    "unknown field {key:?}; the fields are time, x, y, z, roll, pitch, heading"
                ))
            })?;
            if value.is_empty() {
                return Err(usage(format!("no column given for {}", field.name())));
            }
            let col = if value.bytes().all(|b| b.is_ascii_digit()) {
                ColumnRef::Index(
                    value
                        .parse()
                        .map_err(|_| usage(format!("column number {value} is too large")))?,
                )
            } else {
                ColumnRef::Name(value.to_string())
            };
            let slot = &mut slots[field.slot()];
            if slot.is_some() {
                return Err(usage(format!("{} is given twice", field.name())));
            }
            *slot = Some(col);
        }
        for (i, a) in slots.iter().enumerate() {
            for (j, b) in slots.iter().enumerate().skip(i + 1) {
                if let (Some(a), Some(b)) = (a, b) {
                    let same = match (a, b) {
                        (ColumnRef::Name(p), ColumnRef::Name(q)) => p.eq_ignore_ascii_case(q),
                        _ => a == b,
                    };
                    if same {
                        return Err(usage(format!(
                            "{} and {} both use column {a}",
                            TrajField::ALL[i].name(),
                            TrajField::ALL[j].name()
                        )));
                    }
                }
            }
        }
        let [time, x, y, z, roll, pitch, heading] = slots;
        let need = |c: Option<ColumnRef>, n: &str| {
            c.ok_or_else(|| usage(format!("{n} is required (x, y and z must be given)")))
        };
        Ok(ColumnMap {
            time,
            x: need(x, "x")?,
            y: need(y, "y")?,
            z: need(z, "z")?,
            roll,
            pitch,
            heading,
        })
    }

    /// The column of `field`, if any.
    pub fn get(&self, field: TrajField) -> Option<&ColumnRef> {
        match field {
            TrajField::Time => self.time.as_ref(),
            TrajField::X => Some(&self.x),
            TrajField::Y => Some(&self.y),
            TrajField::Z => Some(&self.z),
            TrajField::Roll => self.roll.as_ref(),
            TrajField::Pitch => self.pitch.as_ref(),
            TrajField::Heading => self.heading.as_ref(),
        }
    }
}

impl FromStr for ColumnMap {
    type Err = Error;

    fn from_str(s: &str) -> Result<ColumnMap> {
        ColumnMap::parse(s)
    }
}

impl fmt::Display for ColumnMap {
    /// Writes the map in the form [`ColumnMap::parse`] reads.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut first = true;
        for field in TrajField::ALL {
            if let Some(c) = self.get(field) {
                if !first {
                    f.write_str(",")?;
                }
                first = false;
                write!(f, "{}={c}", field.name())?;
            }
        }
        Ok(())
    }
}

/// The used columns, resolved to positions, by [`TrajField::slot`].
pub(super) type Resolved = [Option<usize>; 7];

/// Resolves an explicit column map against the header and column count.
#[allow(
    clippy::indexing_slicing,
    reason = "a [_; 7] array indexed by TrajField::slot() (< 7)"
)]
pub(super) fn resolve_map(
    path: &Path,
    map: &ColumnMap,
    header: Option<&(u64, Vec<String>)>,
    ncols: usize,
    first_line: u64,
) -> Result<Resolved> {
    let mut out: Resolved = [None; 7];
    for field in TrajField::ALL {
        let Some(col) = map.get(field) else { continue };
        let i = match col {
            ColumnRef::Index(i) => {
                if *i >= ncols {
                    return Err(Error::bad_input(
                        path,
                        format!(
                            "the column map puts {} in column {i} (0-based), but line \
                             {first_line} has only {ncols} columns",
                            field.name()
                        ),
                    ));
                }
                *i
            }
            ColumnRef::Name(n) => {
                let Some((hl, names)) = header else {
                    return Err(Error::bad_input(
                        path,
                        format!(
                            "the column map names the {} column {n:?}, but the file has no \
                             header line; give 0-based column numbers instead",
                            field.name()
                        ),
                    ));
                };
                let want = normalize_name(n);
                names
                    .iter()
                    .position(|h| normalize_name(h) == want || h.eq_ignore_ascii_case(n))
                    .ok_or_else(|| {
                        Error::bad_input(
                            path,
                            format!(
                                "the column map names the {} column {n:?}, but the header \
                                 (line {hl}) has no such column (it has: {})",
                                field.name(),
                                names.join(", ")
                            ),
                        )
                    })?
            }
        };
        out[field.slot()] = Some(i);
    }
    Ok(out)
}

/// Finds the fields in header names by the alias table.
#[allow(
    clippy::indexing_slicing,
    reason = "a [_; 7] array indexed by TrajField::slot() (< 7)"
)]
pub(super) fn resolve_header(path: &Path, line: u64, names: &[String]) -> Result<Resolved> {
    let mut out: Resolved = [None; 7];
    for (i, n) in names.iter().enumerate() {
        if let Some(f) = TrajField::from_alias(n) {
            if let Some(prev) = out[f.slot()] {
                return Err(Error::bad_input(
                    path,
                    format!(
                        "the header (line {line}) has two {} columns, {:?} (column {prev}) and \
                         {n:?} (column {i}); choose one with --traj-columns",
                        f.name(),
                        names.get(prev).map_or("?", String::as_str)
                    ),
                ));
            }
            out[f.slot()] = Some(i);
        }
    }
    let missing: Vec<&str> = [TrajField::X, TrajField::Y, TrajField::Z]
        .iter()
        .filter(|f| out[f.slot()].is_none())
        .map(|f| f.name())
        .collect();
    if !missing.is_empty() {
        return Err(Error::bad_input(
            path,
            format!(
                "the header (line {line}) has no {} column (it has: {}); name the columns with \
                 --traj-columns, e.g. \"time=GPSTime,x=Easting,y=Northing,z=Height\"",
                missing.join("/"),
                names.join(", ")
            ),
        ));
    }
    Ok(out)
}

/// Columns by position for a file without header.
#[allow(
    clippy::indexing_slicing,
    reason = "a [_; 7] array indexed by TrajField::slot() (< 7)"
)]
pub(super) fn resolve_positional(path: &Path, ncols: usize, first_line: u64) -> Result<Resolved> {
    let mut out: Resolved = [None; 7];
    match ncols {
        3 => {
            out[TrajField::X.slot()] = Some(0);
            out[TrajField::Y.slot()] = Some(1);
            out[TrajField::Z.slot()] = Some(2);
        }
        4..=7 => {
            for (i, slot) in out.iter_mut().enumerate().take(ncols) {
                *slot = Some(i);
            }
        }
        _ => {
            return Err(Error::bad_input(
                path,
                format!(
                    "line {first_line} has {ncols} columns and the file has no header, so the \
                     columns are unknown (without a header 3 columns are x y z and 4 to 7 are \
                     time x y z [roll pitch heading]); name them with --traj-columns, e.g. \
                     \"time=0,x=1,y=2,z=3\""
                ),
            ))
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn column_map_round_trip() {
        let m = ColumnMap::parse("time=0, x=1,y=2,z=3,heading=6").unwrap();
        assert_eq!(m.time, Some(ColumnRef::Index(0)));
        assert_eq!(m.heading, Some(ColumnRef::Index(6)));
        assert_eq!(m.roll, None);
        assert_eq!(m.to_string(), "time=0,x=1,y=2,z=3,heading=6");
        assert_eq!(ColumnMap::parse(&m.to_string()).unwrap(), m);
        let m: ColumnMap = "gps_time=GPSTime,Easting=E,northing=N,z=H,yaw=Yaw"
            .parse()
            .unwrap();
        assert_eq!(m.time, Some(ColumnRef::Name("GPSTime".into())));
        assert_eq!(m.x, ColumnRef::Name("E".into()));
        assert_eq!(m.heading, Some(ColumnRef::Name("Yaw".into())));
    }

    #[test]
    fn column_map_errors() {
        for (s, want) in [
            ("x=1,y=2", "z is required"),
            ("x=1,y=2,z=3,x=4", "x is given twice"),
            ("x=1,y=2,z=3,speed=4", "unknown field \"speed\""),
            ("x=1,y=2,z", "not of the form field=column"),
            ("x=1,y=2,z=", "no column given for z"),
            ("x=1,y=1,z=2", "x and y both use column 1"),
            ("x=E,y=e,z=2", "x and y both use column"),
            ("x=1,y=2,z=99999999999999999999999", "too large"),
        ] {
            let e = ColumnMap::parse(s).unwrap_err();
            assert!(matches!(e, Error::Usage(_)));
            let e = e.to_string();
            assert!(e.contains(want) && e.contains(s), "{s}: {e}");
        }
    }

    #[test]
    fn names() {
        assert_eq!(normalize_name(" \"Time [s]\" "), "time");
        assert_eq!(normalize_name("Easting (m)"), "easting");
        assert_eq!(normalize_name("(x)"), "(x)");
        assert_eq!(TrajField::from_alias("%time"), Some(TrajField::Time));
        assert_eq!(
            TrajField::from_alias("Azimuth[deg]"),
            Some(TrajField::Heading)
        );
        assert_eq!(TrajField::from_alias("speed"), None);
    }
}
