//! The MLS trajectory: the path of the scanner as a CSV/TXT file of
//! `time, x, y, z` and optionally `roll, pitch, heading`, in the cloud's CRS.
//!
//! A trajectory is small (about 100 samples per second of driving), so
//! [`read_trajectory`] returns it whole; the file itself is still read line
//! by line.
//!
//! # File layout
//! - Fields are separated by commas, semicolons, tabs or runs of spaces,
//!   detected from the first data lines ([`TrajectoryOptions::delimiter`]
//!   overrides it). Blank lines and lines starting with `#` (or `//`) are
//!   skipped; a UTF-8 byte-order mark and CRLF line endings are accepted.
//! - A first line with a field that is not a number (and fewer numbers than
//!   the line after it) is a header. Header names are matched
//!   case-insensitively, ignoring quotes and a trailing unit such as `[s]` or
//!   `(m)`:
//!   - time: `time`, `gps_time`, `gpstime`, `gps time`, `t`, `timestamp`,
//!     `%time`, `utc_time`, `utctime`
//!   - x: `x`, `easting`, `e`, `east`
//!   - y: `y`, `northing`, `n`, `north`
//!   - z: `z`, `height`, `alt`, `altitude`, `elevation`
//!   - roll: `roll`; pitch: `pitch`; heading: `heading`, `yaw`, `azimuth`
//!
//!   Other header columns are ignored; two columns for one field are an
//!   error.
//! - Without a header the columns are, by position, `time x y z [roll
//!   [pitch [heading]]]` (4 to 7 columns), or `x y z` (3 columns) for a path
//!   without time.
//! - A [`ColumnMap`] (the CLI's `--traj-columns`) names the columns
//!   explicitly, by 0-based position or by header name.
//!
//! # Validation
//! Every line has the column count of the first data line; every used field
//! is a finite number; times strictly increase (a duplicate or an earlier
//! time is an error: the reader never sorts, because an unsorted file means
//! something upstream is wrong); there are at least 2 samples. A time step
//! longer than [`TrajectoryOptions::max_gap_s`] is not an error but is
//! recorded in [`Trajectory::gaps`]. A path without time (no time column) is
//! refused unless [`TrajectoryOptions::allow_no_time`] is set. Errors name
//! the file and the line. Angles are passed through in the file's units.
//!
//! The column fields, aliases and maps live in `columns.rs` (re-exported
//! here); this file holds the reader, the validation and the types it
//! returns.

mod columns;

pub use columns::{ColumnMap, ColumnRef, TrajField};

use crate::error::{Error, Result};
use crate::io::text::{
    bad_number_message, column_count, data_width, detect_delimiter, fields, header_names,
    is_skippable, parse_number, show_field, width_ok, Delim, LineReader,
};
use crate::model::Bounds3;
use columns::{resolve_header, resolve_map, resolve_positional};
use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};

/// How many data lines the delimiter is detected from.
const SNIFF_LINES: usize = 5;

/// One sample of the scanner's path.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct TrajectoryPoint {
    /// Time in the file's time base (seconds); NaN for a path without time.
    pub time: f64,
    /// World x (easting), in the cloud's CRS.
    pub x: f64,
    /// World y (northing), in the cloud's CRS.
    pub y: f64,
    /// World z (height), in the cloud's CRS.
    pub z: f64,
    /// Roll, in the file's units, when the file has it.
    pub roll: Option<f64>,
    /// Pitch, in the file's units, when the file has it.
    pub pitch: Option<f64>,
    /// Heading (yaw, azimuth), in the file's units, when the file has it.
    pub heading: Option<f64>,
}

/// A time step between two consecutive samples longer than
/// [`TrajectoryOptions::max_gap_s`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct TimeGap {
    /// Time of the sample before the gap.
    pub start: f64,
    /// Time of the sample after the gap.
    pub end: f64,
    /// Line (1-based) of the sample after the gap.
    pub line: u64,
}

impl TimeGap {
    /// Length of the gap, seconds.
    pub fn duration_s(&self) -> f64 {
        self.end - self.start
    }
}

/// Options of [`read_trajectory`].
#[derive(Debug, Clone, PartialEq)]
pub struct TrajectoryOptions {
    /// The field delimiter; `' '` means runs of spaces and tabs. None:
    /// detected from the first data lines.
    pub delimiter: Option<char>,
    /// Explicit columns. None: from the header, or by position.
    pub columns: Option<ColumnMap>,
    /// A time step longer than this (seconds) is recorded as a gap.
    pub max_gap_s: f64,
    /// Accept a path without time (e.g. a street centreline from a GIS).
    pub allow_no_time: bool,
}

impl Default for TrajectoryOptions {
    fn default() -> Self {
        TrajectoryOptions {
            delimiter: None,
            columns: None,
            max_gap_s: 1.0,
            allow_no_time: false,
        }
    }
}

/// A validated trajectory.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// The file it was read from.
    pub path: PathBuf,
    /// The samples, in file order (strictly increasing time when
    /// `has_time`).
    pub points: Vec<TrajectoryPoint>,
    /// False for a path without time (every `time` is then NaN).
    pub has_time: bool,
    /// Time steps longer than [`TrajectoryOptions::max_gap_s`], in order.
    pub gaps: Vec<TimeGap>,
    /// The columns used, as 0-based positions.
    pub columns: ColumnMap,
    /// True when the file has a header line.
    pub has_header: bool,
    /// The field delimiter used (`' '` for runs of whitespace).
    pub delimiter: char,
}

impl Trajectory {
    /// First and last time, or None for a path without time (or no points).
    pub fn time_range(&self) -> Option<(f64, f64)> {
        if !self.has_time {
            return None;
        }
        Some((self.points.first()?.time, self.points.last()?.time))
    }

    /// Horizontal (x, y) arc length of the path, metres.
    pub fn length_m(&self) -> f64 {
        self.points
            .iter()
            .zip(self.points.iter().skip(1))
            .map(|(a, b)| (b.x - a.x).hypot(b.y - a.y))
            .sum()
    }

    /// The box holding every sample (empty when there are none).
    pub fn bounds(&self) -> Bounds3 {
        let mut b = Bounds3::empty();
        for p in &self.points {
            b.grow([p.x, p.y, p.z]);
        }
        b
    }
}
/// Reads and validates a trajectory file.
#[allow(
    clippy::indexing_slicing,
    reason = "cols is a [_; 7] array indexed by TrajField::slot() (< 7)"
)]
pub fn read_trajectory(path: &Path, opts: &TrajectoryOptions) -> Result<Trajectory> {
    if opts.max_gap_s.is_nan() || opts.max_gap_s <= 0.0 {
        return Err(Error::Usage(format!(
            "the largest trajectory time step (max_gap_s) must be a positive number of \
             seconds, not {}",
            opts.max_gap_s
        )));
    }
    let file = File::open(path).map_err(|e| Error::io(path, e))?;
    if file.metadata().map_err(|e| Error::io(path, e))?.is_dir() {
        return Err(Error::bad_input(
            path,
            "is a directory, expected a trajectory file",
        ));
    }
    let mut lines = LineReader::new(BufReader::new(file), path);

    // Read ahead: the first non-skipped line and a few more.
    let mut ahead = lines.read_ahead(SNIFF_LINES + 1)?;
    if ahead.is_empty() {
        return Err(Error::bad_input(
            path,
            "holds no trajectory samples (the file is empty or has only blank and comment \
             lines)",
        ));
    }

    // Header: a first line with a non-number field and fewer numbers than
    // the next line (so a data line with a text status column is data).
    let numbers = |line: &str| {
        let d = opts
            .delimiter
            .map(Delim::from_option)
            .unwrap_or_else(|| detect_delimiter(&[line]));
        let all = data_width(line, d);
        let n = fields(line, d)
            .take(all)
            .filter(|f| parse_number(f).is_some())
            .count();
        (n, all)
    };
    let (n0, all0) = numbers(ahead.first().map_or("", |(_, l)| l.as_str()));
    let is_header = n0 < all0 && ahead.get(1).is_none_or(|(_, l)| numbers(l).0 > n0);
    let header_line = if is_header {
        Some(ahead.remove(0))
    } else {
        None
    };
    let delim = match opts.delimiter {
        Some(c) => Delim::from_option(c),
        None if ahead.is_empty() => Delim::Whitespace,
        None => {
            let sample: Vec<&str> = ahead.iter().map(|(_, s)| s.as_str()).collect();
            detect_delimiter(&sample)
        }
    };
    if ahead.is_empty() {
        let n = header_line.as_ref().map_or(0, |h| h.0);
        return Err(Error::bad_input(
            path,
            format!("has a header (line {n}) but no trajectory samples"),
        ));
    }
    let (first_line, first_text) = match ahead.first() {
        Some((n, l)) => (*n, l.clone()),
        None => return Err(Error::Internal("the trajectory lines vanished".into())),
    };
    let ncols = column_count(
        &first_text,
        header_line.as_ref().map(|h| h.1.as_str()),
        delim,
    );
    let header: Option<(u64, Vec<String>)> = header_line.map(|(n, text)| {
        // A header may use another delimiter than the data (rare); when it
        // does not split into the data's column count, sniff it alone.
        let mut names = header_names(&text, delim, ncols);
        if names.len() != ncols {
            let alt = header_names(&text, detect_delimiter(&[&text]), ncols);
            if alt.len() == ncols {
                names = alt;
            }
        }
        (n, names)
    });
    if let Some((hl, names)) = &header {
        if names.len() != ncols {
            return Err(Error::bad_input(
                path,
                format!(
                    "the header (line {hl}) has {} columns but line {first_line} has {ncols} \
                     ({} delimited)",
                    names.len(),
                    delim.describe()
                ),
            ));
        }
    }
    let cols = match (&opts.columns, &header) {
        (Some(map), h) => resolve_map(path, map, h.as_ref(), ncols, first_line)?,
        (None, Some((hl, names))) => resolve_header(path, *hl, names)?,
        (None, None) => resolve_positional(path, ncols, first_line)?,
    };
    let has_time = cols[TrajField::Time.slot()].is_some();
    if !has_time && !opts.allow_no_time {
        let how = match (&opts.columns, &header) {
            (Some(_), _) => "the column map gives no time column".to_string(),
            (None, Some((hl, names))) => format!(
                "the header (line {hl}: {}) has no time column",
                names.join(", ")
            ),
            (None, None) => format!("line {first_line} has 3 columns, read as x y z"),
        };
        return Err(Error::bad_input(
            path,
            format!(
                "{how}, so this is a path without time; a trajectory needs a time column (name \
                 it with --traj-columns, e.g. \"time=0,x=1,y=2,z=3\"), or allow a path without \
                 time such as a street centreline explicitly (--traj-no-time)"
            ),
        ));
    }
    let used: Vec<(TrajField, usize)> = TrajField::ALL
        .iter()
        .filter_map(|f| cols[f.slot()].map(|c| (*f, c)))
        .collect();
    // How a column is named in messages: `y (column 2, "Northing")`.
    let labels: Vec<String> = used
        .iter()
        .map(|(f, c)| match &header {
            Some((_, names)) => format!(
                "{} (column {c}, {:?})",
                f.name(),
                names.get(*c).map_or("?", String::as_str)
            ),
            None => format!("{} (column {c})", f.name()),
        })
        .collect();

    let mut parser = Parser {
        path,
        delim,
        ncols,
        first_line,
        used: &used,
        labels: &labels,
        has_time,
        max_gap_s: opts.max_gap_s,
        points: Vec::new(),
        gaps: Vec::new(),
        prev_line: 0,
    };
    for (n, text) in &ahead {
        parser.line(*n, text)?;
    }
    loop {
        let n = lines.line_no() + 1;
        let Some(l) = lines.next_line()? else { break };
        if !is_skippable(l) {
            parser.line(n, l)?;
        }
    }
    if parser.points.len() < 2 {
        return Err(Error::bad_input(
            path,
            format!(
                "holds only one trajectory sample (line {}); at least 2 are needed",
                parser.prev_line
            ),
        ));
    }
    let columns = ColumnMap {
        time: cols[TrajField::Time.slot()].map(ColumnRef::Index),
        x: ColumnRef::Index(cols[TrajField::X.slot()].unwrap_or(0)),
        y: ColumnRef::Index(cols[TrajField::Y.slot()].unwrap_or(1)),
        z: ColumnRef::Index(cols[TrajField::Z.slot()].unwrap_or(2)),
        roll: cols[TrajField::Roll.slot()].map(ColumnRef::Index),
        pitch: cols[TrajField::Pitch.slot()].map(ColumnRef::Index),
        heading: cols[TrajField::Heading.slot()].map(ColumnRef::Index),
    };
    Ok(Trajectory {
        path: path.to_path_buf(),
        points: parser.points,
        has_time,
        gaps: parser.gaps,
        columns,
        has_header: header.is_some(),
        delimiter: delim.as_char(),
    })
}

/// Parses and validates data lines one by one.
struct Parser<'a> {
    path: &'a Path,
    delim: Delim,
    ncols: usize,
    first_line: u64,
    used: &'a [(TrajField, usize)],
    labels: &'a [String],
    has_time: bool,
    max_gap_s: f64,
    points: Vec<TrajectoryPoint>,
    gaps: Vec<TimeGap>,
    /// Line of the last sample.
    prev_line: u64,
}

impl Parser<'_> {
    fn line(&mut self, line_no: u64, text: &str) -> Result<()> {
        let path = self.path;
        let mut count = 0;
        let mut last_empty = false;
        let mut texts: [&str; 7] = [""; 7];
        for f in fields(text, self.delim) {
            for (t, (_, c)) in texts.iter_mut().zip(self.used) {
                if *c == count {
                    *t = f;
                }
            }
            last_empty = f.is_empty();
            count += 1;
        }
        if !width_ok(count, last_empty, self.ncols) {
            return Err(Error::bad_input(
                path,
                format!(
                    "line {line_no} has {count} columns, expected {} as on line {} ({} \
                     delimited)",
                    self.ncols,
                    self.first_line,
                    self.delim.describe()
                ),
            ));
        }
        let mut vals = [None::<f64>; 7];
        for ((f, (field, _)), label) in texts.iter().zip(self.used).zip(self.labels) {
            let f = *f;
            let v = parse_number(f)
                .ok_or_else(|| Error::bad_input(path, bad_number_message(line_no, label, f)))?;
            if !v.is_finite() {
                return Err(Error::bad_input(
                    path,
                    format!(
                        "line {line_no}: the {label} value {} is not finite",
                        show_field(f)
                    ),
                ));
            }
            if let Some(slot) = vals.get_mut(field.slot()) {
                *slot = Some(v);
            }
        }
        let get = |f: TrajField| vals.get(f.slot()).copied().flatten();
        let time = get(TrajField::Time).unwrap_or(f64::NAN);
        if self.has_time {
            if let Some(prev) = self.points.last() {
                if time <= prev.time {
                    let what = if time == prev.time {
                        "repeats"
                    } else {
                        "is earlier than"
                    };
                    return Err(Error::bad_input(
                        path,
                        format!(
                            "line {line_no}: time {time} {what} time {} on line {}; trajectory \
                             times must strictly increase (the file may hold duplicate or \
                             out-of-order samples; it is not sorted for you)",
                            prev.time, self.prev_line
                        ),
                    ));
                }
                if time - prev.time > self.max_gap_s {
                    self.gaps.push(TimeGap {
                        start: prev.time,
                        end: time,
                        line: line_no,
                    });
                }
            }
        }
        self.points.push(TrajectoryPoint {
            time,
            x: get(TrajField::X).unwrap_or(f64::NAN),
            y: get(TrajField::Y).unwrap_or(f64::NAN),
            z: get(TrajField::Z).unwrap_or(f64::NAN),
            roll: get(TrajField::Roll),
            pitch: get(TrajField::Pitch),
            heading: get(TrajField::Heading),
        });
        self.prev_line = line_no;
        Ok(())
    }
}
