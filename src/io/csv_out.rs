//! A CSV writer for the step and entrance tables.
//!
//! Comma-separated, one header row, `\n` line ends (RFC 4180 says CRLF;
//! spreadsheets, pandas, R and GDAL read both, and LF keeps the files
//! friendly to `grep` and `diff`). A field is quoted, with inner quotes
//! doubled, exactly when RFC 4180 requires it: when it holds a comma, a
//! double quote, a CR or an LF.
//!
//! Numbers are deterministic: a column declared with
//! [`CsvColumn::fixed`] prints floats with that many decimals (no negative
//! zero); other columns print the shortest representation that reads back
//! to the same `f64`. A non-finite float is refused (an internal error):
//! a missing value is written as an empty field with [`Field::Empty`] or
//! `Option::None`.
//!
//! The file is written through [`AtomicFile`]: it appears complete at
//! [`CsvWriter::finish`] or not at all.

use crate::error::{Error, Result};
use crate::io::atomic::AtomicFile;
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::Path;

/// A column: its header name and, for floats, a fixed number of decimals.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CsvColumn {
    /// Header text.
    pub name: String,
    /// Decimals for floats in this column; `None` for the shortest
    /// round-trip representation.
    pub decimals: Option<u8>,
}

impl CsvColumn {
    /// A column whose floats print in shortest round-trip form.
    pub fn new(name: impl Into<String>) -> Self {
        CsvColumn {
            name: name.into(),
            decimals: None,
        }
    }

    /// A column whose floats print with `decimals` decimals (e.g. 3 for
    /// metres to the millimetre, 8 for degrees).
    pub fn fixed(name: impl Into<String>, decimals: u8) -> Self {
        CsvColumn {
            name: name.into(),
            decimals: Some(decimals),
        }
    }
}

/// One cell of a row.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Field<'a> {
    /// Text, quoted when it needs to be.
    Str(&'a str),
    /// A signed integer.
    Int(i64),
    /// An unsigned integer.
    UInt(u64),
    /// A float, formatted per its column.
    Float(f64),
    /// `true` / `false`.
    Bool(bool),
    /// An empty field (a missing value).
    Empty,
}

impl<'a> From<&'a str> for Field<'a> {
    fn from(v: &'a str) -> Self {
        Field::Str(v)
    }
}

impl<'a> From<&'a String> for Field<'a> {
    fn from(v: &'a String) -> Self {
        Field::Str(v)
    }
}

impl From<f64> for Field<'_> {
    fn from(v: f64) -> Self {
        Field::Float(v)
    }
}

impl From<f32> for Field<'_> {
    fn from(v: f32) -> Self {
        Field::Float(f64::from(v))
    }
}

impl From<i64> for Field<'_> {
    fn from(v: i64) -> Self {
        Field::Int(v)
    }
}

impl From<i32> for Field<'_> {
    fn from(v: i32) -> Self {
        Field::Int(i64::from(v))
    }
}

impl From<u64> for Field<'_> {
    fn from(v: u64) -> Self {
        Field::UInt(v)
    }
}

impl From<u32> for Field<'_> {
    fn from(v: u32) -> Self {
        Field::UInt(u64::from(v))
    }
}

impl From<usize> for Field<'_> {
    fn from(v: usize) -> Self {
        Field::UInt(v as u64)
    }
}

impl From<bool> for Field<'_> {
    fn from(v: bool) -> Self {
        Field::Bool(v)
    }
}

impl<'a, T: Into<Field<'a>>> From<Option<T>> for Field<'a> {
    fn from(v: Option<T>) -> Self {
        v.map_or(Field::Empty, Into::into)
    }
}

/// Writes a CSV file row by row: [`create`](CsvWriter::create) (writes the
/// header) → [`write_row`](CsvWriter::write_row) … → [`finish`](CsvWriter::finish).
///
/// Dropping it before `finish` leaves no file (and no temporary file).
#[derive(Debug)]
pub struct CsvWriter {
    file: AtomicFile,
    columns: Vec<CsvColumn>,
    rows: u64,
    line: String,
}

impl CsvWriter {
    /// Starts `path` (written as `path.tmp` until [`CsvWriter::finish`]) and
    /// writes the header row. Errors name the file.
    pub fn create(path: impl AsRef<Path>, columns: &[CsvColumn]) -> Result<Self> {
        let path = path.as_ref();
        if columns.is_empty() {
            return Err(Error::Internal(format!(
                "{}: a CSV file needs at least one column",
                path.display()
            )));
        }
        let mut line = String::new();
        for (i, c) in columns.iter().enumerate() {
            if i > 0 {
                line.push(',');
            }
            push_text(&mut line, &c.name);
        }
        line.push('\n');
        let mut file = AtomicFile::create(path)?;
        file.write_all(line.as_bytes())
            .map_err(|e| Error::io(file.path(), e))?;
        Ok(CsvWriter {
            file,
            columns: columns.to_vec(),
            rows: 0,
            line,
        })
    }

    /// The file being written (its final name).
    pub fn path(&self) -> &Path {
        self.file.path()
    }

    /// Appends one row, one field per column. A row of the wrong length or
    /// with a non-finite float is an internal error naming the file, the
    /// row and the column; nothing of it is written.
    pub fn write_row(&mut self, row: &[Field]) -> Result<()> {
        if row.len() != self.columns.len() {
            return Err(self.bad_row(format!(
                "{} fields for {} columns",
                row.len(),
                self.columns.len()
            )));
        }
        let mut line = std::mem::take(&mut self.line);
        line.clear();
        let mut bad = None;
        for (i, (field, col)) in row.iter().zip(&self.columns).enumerate() {
            if i > 0 {
                line.push(',');
            }
            match *field {
                Field::Str(s) => push_text(&mut line, s),
                Field::Int(v) => {
                    let _ = write!(line, "{v}");
                }
                Field::UInt(v) => {
                    let _ = write!(line, "{v}");
                }
                Field::Bool(v) => line.push_str(if v { "true" } else { "false" }),
                Field::Empty => {}
                Field::Float(v) if !v.is_finite() => {
                    bad = Some(format!("column \"{}\": non-finite value {v}", col.name));
                    break;
                }
                Field::Float(v) => match col.decimals {
                    Some(d) => push_fixed(&mut line, v, usize::from(d)),
                    // Display for f64 is the shortest string that parses back
                    // to the same value, never in exponent form.
                    None => {
                        let _ = write!(line, "{}", if v == 0.0 { 0.0 } else { v });
                    }
                },
            }
        }
        line.push('\n');
        let result = match bad {
            Some(why) => Err(self.bad_row(why)),
            None => self
                .file
                .write_all(line.as_bytes())
                .map_err(|e| Error::io(self.file.path(), e)),
        };
        self.line = line;
        result?;
        self.rows += 1;
        Ok(())
    }

    /// Moves the file into place; returns the number of data rows written.
    pub fn finish(self) -> Result<u64> {
        let rows = self.rows;
        self.file.commit()?;
        Ok(rows)
    }

    fn bad_row(&self, why: String) -> Error {
        Error::Internal(format!(
            "{}: row {}: {why}",
            self.file.path().display(),
            self.rows + 1
        ))
    }
}

/// Appends `v` with exactly `decimals` decimals; a value that rounds to
/// zero is written without a sign (`-0.001` at 2 decimals → `0.00`).
fn push_fixed(out: &mut String, v: f64, decimals: usize) {
    let start = out.len();
    let _ = write!(out, "{v:.decimals$}");
    if out[start..].starts_with('-') && out[start + 1..].bytes().all(|b| b == b'0' || b == b'.') {
        let _ = out.remove(start);
    }
}

/// Appends `s`, quoted (RFC 4180) when it holds a comma, quote, CR or LF.
fn push_text(out: &mut String, s: &str) {
    if s.contains([',', '"', '\r', '\n']) {
        out.push('"');
        for c in s.chars() {
            if c == '"' {
                out.push('"');
            }
            out.push(c);
        }
        out.push('"');
    } else {
        out.push_str(s);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn one_row(columns: &[CsvColumn], row: &[Field]) -> String {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.csv");
        let mut w = CsvWriter::create(&path, columns).unwrap();
        w.write_row(row).unwrap();
        assert_eq!(w.finish().unwrap(), 1);
        std::fs::read_to_string(&path).unwrap()
    }

    #[test]
    fn quoting() {
        let cols = [
            CsvColumn::new("plain"),
            CsvColumn::new("comma"),
            CsvColumn::new("quote"),
            CsvColumn::new("newline"),
            CsvColumn::new("cr"),
            CsvColumn::new("space"),
        ];
        let out = one_row(
            &cols,
            &[
                "door 3".into(),
                "a,b".into(),
                "single 45 mm \"step\"".into(),
                "two\nlines".into(),
                "x\ry".into(),
                " lead".into(),
            ],
        );
        assert_eq!(
            out,
            "plain,comma,quote,newline,cr,space\n\
             door 3,\"a,b\",\"single 45 mm \"\"step\"\"\",\"two\nlines\",\"x\ry\", lead\n"
        );
        // Headers are quoted by the same rule.
        let out = one_row(&[CsvColumn::new("h, mm")], &[Field::Empty]);
        assert_eq!(out, "\"h, mm\"\n\n");
    }

    #[test]
    fn numbers() {
        let cols = [
            CsvColumn::fixed("height_m", 3),
            CsvColumn::new("shortest"),
            CsvColumn::fixed("lon", 8),
            CsvColumn::new("n"),
            CsvColumn::new("i"),
            CsvColumn::new("ok"),
            CsvColumn::new("missing"),
            CsvColumn::fixed("neg0", 2),
        ];
        let out = one_row(
            &cols,
            &[
                0.045.into(),
                (0.1 + 0.2).into(),
                (-8.5).into(),
                7usize.into(),
                (-3i64).into(),
                true.into(),
                Option::<f64>::None.into(),
                (-0.001).into(),
            ],
        );
        let row = out.lines().nth(1).unwrap();
        assert_eq!(row, "0.045,0.30000000000000004,-8.50000000,7,-3,true,,0.00");
        let shortest = one_row(&[CsvColumn::new("x")], &[1e-7.into()]);
        assert_eq!(shortest, "x\n0.0000001\n");
        let zero = one_row(&[CsvColumn::new("x")], &[(-0.0).into()]);
        assert_eq!(zero, "x\n0\n");
    }

    #[test]
    fn bad_rows_are_named_and_skipped() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bad.csv");
        let mut w = CsvWriter::create(&path, &[CsvColumn::new("a"), CsvColumn::new("b")]).unwrap();
        let e = w.write_row(&[1i64.into()]).unwrap_err().to_string();
        assert!(e.contains("bad.csv: row 1: 1 fields for 2 columns"), "{e}");
        let e = w
            .write_row(&[1i64.into(), f64::NAN.into()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("column \"b\": non-finite"), "{e}");
        w.write_row(&[1i64.into(), 2i64.into()]).unwrap();
        w.finish().unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "a,b\n1,2\n");
        assert!(CsvWriter::create(dir.path().join("n.csv"), &[]).is_err());
    }
}
