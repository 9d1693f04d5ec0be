//! Plain text point clouds: one point per line, `x y z [extra columns]`.
//!
//! - The delimiter is detected from the first data lines: semicolon, comma
//!   or tab when one occurs the same number of times on each, otherwise runs
//!   of spaces and tabs. [`XyzOptions::delimiter`] overrides it.
//! - Lines that are blank or start with `#` or `//` are skipped anywhere; a
//!   UTF-8 byte-order mark and CRLF line endings are accepted.
//! - A first data line with a field that is not a number is a header giving
//!   the column names. When the header names `x`, `y` and `z`
//!   (case-insensitive) those columns are the coordinates; otherwise the
//!   first three columns are. Without a header the extra columns are named
//!   `col4`, `col5`, ... (1-based position), except for files with the
//!   extension `xyz_label_conf` (the Oakland 3-D convention,
//!   `x y z label confidence`), whose columns 4 and 5 are `label` and
//!   `confidence`. [`XyzOptions::columns`] names every column explicitly.
//! - A column named like a GPS time (`gps_time`, `GPStime`, `time`,
//!   `scalar_GPStime`) fills `gps_time` instead of becoming an extra; else
//!   `gps_time` is NaN. Text carries no types, so `intensity` stays 0 and an
//!   intensity column is an extra like any other. The other standard
//!   columns are 0; `index` counts data lines from 0.
//! - Every line must have the column count of the first data line; every
//!   field must be a number; x, y and z must be finite. Errors name the file
//!   and line.

use crate::error::{Error, Result};
use crate::io::chunk::{plain_info, push_point, start_chunk};
use crate::io::text::{
    all_numeric, bad_number_message, column_count, detect_delimiter, fields, header_names,
    is_skippable, parse_number, width_ok, Delim, LineReader,
};
use crate::io::{CloudFormat, CloudInfo, PointSource};
use crate::model::PointColumns;
use std::collections::VecDeque;
use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};

/// How many data lines the delimiter is detected from.
const SNIFF_LINES: usize = 5;

/// Options for [`XyzSource::open_with`].
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct XyzOptions {
    /// The name of every column, in file order. Must name `x`, `y` and `z`
    /// once each (case-insensitive); a GPS time name fills `gps_time`; a
    /// column named `_` or `-` is skipped unread (e.g. a text column); the
    /// other names become extra columns. A header line in the file is then
    /// skipped rather than used. None: from the header, or by position.
    pub columns: Option<Vec<String>>,
    /// The field delimiter; `' '` means runs of spaces and tabs. None:
    /// detected from the first data lines.
    pub delimiter: Option<char>,
}

/// What each column of a data line is.
#[derive(Debug, Clone)]
struct Layout {
    delim: Delim,
    ncols: usize,
    /// Whether each column is read (false for columns named `_` or `-`).
    parsed: Vec<bool>,
    x: usize,
    y: usize,
    z: usize,
    time: Option<usize>,
    /// (column, name)
    extras: Vec<(usize, String)>,
    /// Column names for messages.
    names: Vec<String>,
    /// Line of the first data line (the reference for the column count).
    first_line: u64,
}

/// Chunked reader of a text point file.
pub struct XyzSource {
    info: CloudInfo,
    path: PathBuf,
    lines: LineReader<BufReader<File>>,
    layout: Layout,
    /// Data lines read ahead while detecting the layout: (line number, text).
    pending: VecDeque<(u64, String)>,
    next: u64,
    /// Scratch: the values of one line.
    vals: Vec<f64>,
}

/// True for column names that hold a GPS time.
fn is_time_name(name: &str) -> bool {
    let n = name.to_ascii_lowercase();
    let n = n.strip_prefix("scalar_").unwrap_or(&n).replace('_', "");
    n == "gpstime" || n == "time"
}

/// Strips spaces and surrounding quotes from a header name.
fn clean_name(s: &str) -> String {
    let t = s.trim();
    let t = t
        .strip_prefix('"')
        .and_then(|r| r.strip_suffix('"'))
        .unwrap_or(t);
    t.trim().to_string()
}

impl XyzSource {
    /// Opens a text point file with detected delimiter and columns.
    pub fn open(path: &Path) -> Result<Self> {
        Self::open_with(path, XyzOptions::default())
    }

    /// Opens a text point file with explicit options.
    pub fn open_with(path: &Path, opts: XyzOptions) -> Result<Self> {
        let file = File::open(path).map_err(|e| Error::io(path, e))?;
        let file_size = file.metadata().map_err(|e| Error::io(path, e))?.len();
        let mut lines = LineReader::new(BufReader::new(file), path);

        // Read ahead: the first non-skipped line and a few data lines after.
        let mut ahead = lines.read_ahead(SNIFF_LINES + 1)?;
        if ahead.is_empty() {
            return Err(Error::bad_input(
                path,
                "holds no data lines (only blank or comment lines)",
            ));
        }

        let first_text = ahead.first().map(|(_, s)| s.clone()).unwrap_or_default();
        let first_delim = opts
            .delimiter
            .map(Delim::from_option)
            .unwrap_or_else(|| detect_delimiter(&[&first_text]));
        let mut first_fields: Vec<&str> = fields(&first_text, first_delim).collect();
        if let Some(cols) = &opts.columns {
            // Skipped columns may hold text on any line.
            let mut i = 0;
            first_fields.retain(|_| {
                i += 1;
                cols.get(i - 1)
                    .is_none_or(|c| !matches!(c.trim(), "_" | "-"))
            });
        }
        let header = if all_numeric(&first_fields) {
            None
        } else {
            Some(ahead.remove(0))
        };
        if ahead.is_empty() {
            let n = header.as_ref().map_or(0, |h| h.0);
            return Err(Error::bad_input(
                path,
                format!("has a header line (line {n}) but no data lines"),
            ));
        }
        let delim = match opts.delimiter {
            Some(c) => Delim::from_option(c),
            None => {
                let sample: Vec<&str> = ahead.iter().map(|(_, s)| s.as_str()).collect();
                detect_delimiter(&sample)
            }
        };
        let Some((first_line, first_data)) = ahead.first() else {
            return Err(Error::Internal("the data lines vanished".into()));
        };
        let first_line = *first_line;
        let ncols = column_count(first_data, header.as_ref().map(|h| h.1.as_str()), delim);
        if ncols < 3 {
            return Err(Error::bad_input(
                path,
                format!(
                    "line {first_line} has {ncols} column(s) ({} delimited); a point needs at \
                     least x, y and z",
                    delim.describe()
                ),
            ));
        }

        let names: Vec<String> = if let Some(cols) = &opts.columns {
            if cols.len() != ncols {
                return Err(Error::bad_input(
                    path,
                    format!(
                        "the column list names {} columns but line {first_line} has {ncols}",
                        cols.len()
                    ),
                ));
            }
            cols.iter().map(|c| clean_name(c)).collect()
        } else if let Some((hl, htext)) = &header {
            let mut h = header_names(htext, delim, ncols);
            if h.len() != ncols && opts.delimiter.is_none() {
                // A header may be delimited differently from the data.
                let alt = header_names(htext, first_delim, ncols);
                if alt.len() == ncols {
                    h = alt;
                }
            }
            if h.len() != ncols {
                return Err(Error::bad_input(
                    path,
                    format!(
                        "the header (line {hl}) names {} columns but line {first_line} has \
                         {ncols} ({} delimited)",
                        h.len(),
                        delim.describe()
                    ),
                ));
            }
            h.iter().map(|s| clean_name(s)).collect()
        } else {
            let oakland = path
                .extension()
                .and_then(|e| e.to_str())
                .is_some_and(|e| e.eq_ignore_ascii_case("xyz_label_conf"));
            (0..ncols)
                .map(|i| match i {
                    0 => "x".to_string(),
                    1 => "y".to_string(),
                    2 => "z".to_string(),
                    3 if oakland => "label".to_string(),
                    4 if oakland => "confidence".to_string(),
                    _ => format!("col{}", i + 1),
                })
                .collect()
        };
        let layout = Self::layout(
            path,
            delim,
            names,
            ncols,
            first_line,
            opts.columns.is_some(),
        )?;

        let info = plain_info(path, file_size, CloudFormat::Xyz, None, &layout.extras);
        Ok(XyzSource {
            info,
            path: path.to_path_buf(),
            lines,
            layout,
            pending: ahead.into(),
            next: 0,
            vals: vec![0.0; ncols],
        })
    }

    /// Assigns the columns from their names.
    fn layout(
        path: &Path,
        delim: Delim,
        names: Vec<String>,
        ncols: usize,
        first_line: u64,
        explicit: bool,
    ) -> Result<Layout> {
        let ignored = |n: &str| n == "_" || n == "-";
        for (i, n) in names.iter().enumerate() {
            if ignored(n) {
                continue;
            }
            if n.is_empty() {
                return Err(Error::bad_input(
                    path,
                    format!("column {} has an empty name", i + 1),
                ));
            }
            if names.iter().take(i).any(|m| m.eq_ignore_ascii_case(n)) {
                return Err(Error::bad_input(
                    path,
                    format!("the column name \"{n}\" occurs twice"),
                ));
            }
        }
        let find = |axis: &str| names.iter().position(|n| n.eq_ignore_ascii_case(axis));
        let (x, y, z) = match (find("x"), find("y"), find("z")) {
            (Some(x), Some(y), Some(z)) => (x, y, z),
            _ if explicit => {
                return Err(Error::bad_input(
                    path,
                    format!(
                        "the column list ({}) must name x, y and z",
                        names.join(", ")
                    ),
                ))
            }
            _ => (0, 1, 2),
        };
        let xyz = [x, y, z];
        let others = || {
            names
                .iter()
                .enumerate()
                .take(ncols)
                .filter(|(i, _)| !xyz.contains(i))
        };
        let time = others().find(|(_, n)| is_time_name(n)).map(|(i, _)| i);
        let extras: Vec<(usize, String)> = others()
            .filter(|(i, n)| Some(*i) != time && !ignored(n))
            .map(|(i, n)| (i, n.clone()))
            .collect();
        let mut parsed = vec![false; ncols];
        for i in xyz
            .into_iter()
            .chain(time)
            .chain(extras.iter().map(|e| e.0))
        {
            if let Some(p) = parsed.get_mut(i) {
                *p = true;
            }
        }
        Ok(Layout {
            delim,
            ncols,
            parsed,
            x,
            y,
            z,
            time,
            extras,
            names,
            first_line,
        })
    }
}

/// Parses one data line into `out`, using `vals` (one per column) as
/// scratch space.
fn parse_line(
    path: &Path,
    layout: &Layout,
    line_no: u64,
    line: &str,
    vals: &mut [f64],
    index: u64,
    out: &mut PointColumns,
) -> Result<()> {
    let delim = layout.delim;
    let mut count = 0;
    let mut last_empty = false;
    for f in fields(line, delim) {
        if layout.parsed.get(count).copied().unwrap_or(false) {
            let v = parse_number(f).ok_or_else(|| {
                let name = layout.names.get(count).map_or("?", String::as_str);
                Error::bad_input(path, bad_number_message(line_no, name, f))
            })?;
            if let Some(slot) = vals.get_mut(count) {
                *slot = v;
            }
        }
        last_empty = f.is_empty();
        count += 1;
    }
    if !width_ok(count, last_empty, layout.ncols) {
        return Err(Error::bad_input(
            path,
            format!(
                "line {line_no} has {count} columns, expected {} as on line {} ({} delimited)",
                layout.ncols,
                layout.first_line,
                delim.describe()
            ),
        ));
    }
    let value = |i: usize| vals.get(i).copied().unwrap_or(f64::NAN);
    let xyz = [value(layout.x), value(layout.y), value(layout.z)];
    for (axis, v) in ["x", "y", "z"].iter().zip(xyz) {
        if !v.is_finite() {
            return Err(Error::bad_input(
                path,
                format!("line {line_no}: the {axis} coordinate is {v}; coordinates must be finite"),
            ));
        }
    }
    push_point(
        out,
        xyz,
        layout.time.map_or(f64::NAN, value),
        0,
        index,
        &layout.extras,
        vals,
    );
    Ok(())
}

impl PointSource for XyzSource {
    fn info(&self) -> &CloudInfo {
        &self.info
    }

    fn read_chunk(&mut self, max: usize, out: &mut PointColumns) -> Result<usize> {
        start_chunk(out, &self.layout.extras, max);
        let XyzSource {
            path,
            lines,
            layout,
            pending,
            next,
            vals,
            ..
        } = self;
        let mut n = 0;
        while n < max {
            if let Some((line_no, text)) = pending.pop_front() {
                parse_line(path, layout, line_no, &text, vals, *next, out)?;
            } else {
                let line_no = lines.line_no() + 1;
                let Some(line) = lines.next_line()? else {
                    break;
                };
                if is_skippable(line) {
                    continue;
                }
                parse_line(path, layout, line_no, line, vals, *next, out)?;
            }
            *next += 1;
            n += 1;
        }
        Ok(n)
    }
}
