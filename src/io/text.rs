//! Line-oriented text helpers shared by the PLY header, XYZ and trajectory
//! readers: a buffered line reader that never holds more than one (bounded)
//! line, delimiter detection, field splitting and number parsing.

use crate::error::{Error, Result};
use std::io::{BufRead, ErrorKind};
use std::path::{Path, PathBuf};

/// The longest line accepted, in bytes. Text point and trajectory files have
/// lines of well under a hundred bytes; anything this long is a binary file
/// or a file without line breaks, and is refused rather than buffered.
pub(crate) const MAX_LINE_BYTES: usize = 1 << 20;

/// Reads a file line by line, tracking the 1-based line number and the byte
/// offset, stripping a UTF-8 byte-order mark on the first line and the `\r`
/// of CRLF endings.
pub(crate) struct LineReader<R> {
    inner: R,
    path: PathBuf,
    buf: Vec<u8>,
    line_no: u64,
    offset: u64,
    max_line: usize,
}

impl<R: BufRead> LineReader<R> {
    /// Wraps `inner`, reading `path` (for messages) from its start.
    pub(crate) fn new(inner: R, path: &Path) -> Self {
        LineReader {
            inner,
            path: path.to_path_buf(),
            buf: Vec::new(),
            line_no: 0,
            offset: 0,
            max_line: MAX_LINE_BYTES,
        }
    }

    /// Lowers the longest accepted line (used for the PLY header).
    pub(crate) fn with_max_line(mut self, max: usize) -> Self {
        self.max_line = max;
        self
    }

    /// The number of the line returned last (1-based; 0 before the first).
    pub(crate) fn line_no(&self) -> u64 {
        self.line_no
    }

    /// Bytes consumed so far (the offset of the next line's first byte).
    pub(crate) fn offset(&self) -> u64 {
        self.offset
    }

    /// The underlying reader, positioned just after the last line returned
    /// (anything it buffered beyond that is kept).
    pub(crate) fn into_inner(self) -> R {
        self.inner
    }

    /// Reads raw bytes up to the next `\n` into `self.buf` (without it).
    /// Returns false at the end of the input.
    fn fill_line(&mut self) -> Result<bool> {
        self.buf.clear();
        let mut any = false;
        loop {
            let avail = match self.inner.fill_buf() {
                Ok(a) => a,
                Err(e) if e.kind() == ErrorKind::Interrupted => continue,
                Err(e) => return Err(Error::io(&self.path, e)),
            };
            if avail.is_empty() {
                return Ok(any);
            }
            any = true;
            let (take, done) = match avail.iter().position(|&b| b == b'\n') {
                Some(pos) => (pos, true),
                None => (avail.len(), false),
            };
            let room = self.max_line.saturating_sub(self.buf.len());
            if take > room {
                return Err(Error::bad_input(
                    &self.path,
                    format!(
                        "line {} is longer than {} bytes; this does not look like a text file \
                         with one record per line",
                        self.line_no + 1,
                        self.max_line
                    ),
                ));
            }
            self.buf
                .extend_from_slice(avail.get(..take).unwrap_or(avail));
            let used = if done { take + 1 } else { take };
            self.inner.consume(used);
            self.offset += used as u64;
            if done {
                return Ok(true);
            }
        }
    }

    /// The next line as text, without its line ending, or None at the end.
    pub(crate) fn next_line(&mut self) -> Result<Option<&str>> {
        if !self.fill_line()? {
            return Ok(None);
        }
        self.line_no += 1;
        let mut bytes: &[u8] = &self.buf;
        if self.line_no == 1 {
            if let Some(rest) = bytes.strip_prefix(b"\xEF\xBB\xBF") {
                bytes = rest;
            }
        }
        if let Some(rest) = bytes.strip_suffix(b"\r") {
            bytes = rest;
        }
        match std::str::from_utf8(bytes) {
            Ok(s) => Ok(Some(s)),
            Err(e) => Err(Error::bad_input(
                &self.path,
                format!(
                    "line {} is not UTF-8 text (bad byte at column {}); is this a binary file?",
                    self.line_no,
                    e.valid_up_to() + 1
                ),
            )),
        }
    }

    /// Reads ahead up to `n` lines that are not [skippable](is_skippable),
    /// with their line numbers (fewer at the end of the input).
    pub(crate) fn read_ahead(&mut self, n: usize) -> Result<Vec<(u64, String)>> {
        let mut ahead: Vec<(u64, String)> = Vec::new();
        while ahead.len() < n {
            let Some(l) = self.next_line()? else { break };
            if !is_skippable(l) {
                let s = l.to_string();
                ahead.push((self.line_no(), s));
            }
        }
        Ok(ahead)
    }
}

/// True for lines a text reader skips: blank, or starting with `#` or `//`.
pub(crate) fn is_skippable(line: &str) -> bool {
    let t = line.trim();
    t.is_empty() || t.starts_with('#') || t.starts_with("//")
}

/// How the fields of a line are separated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Delim {
    /// Runs of spaces and tabs.
    Whitespace,
    /// One character (comma, semicolon, tab, ...); spaces around fields are
    /// trimmed.
    Char(char),
}

impl Delim {
    /// The delimiter a user option names: a space means runs of whitespace.
    pub(crate) fn from_option(c: char) -> Delim {
        if c == ' ' {
            Delim::Whitespace
        } else {
            Delim::Char(c)
        }
    }

    /// A short human name for messages.
    pub(crate) fn describe(self) -> String {
        match self {
            Delim::Whitespace => "whitespace".into(),
            Delim::Char(',') => "comma".into(),
            Delim::Char(';') => "semicolon".into(),
            Delim::Char('\t') => "tab".into(),
            Delim::Char(c) => format!("{c:?}"),
        }
    }

    /// The delimiter as a character (a space for whitespace runs).
    pub(crate) fn as_char(self) -> char {
        match self {
            Delim::Whitespace => ' ',
            Delim::Char(c) => c,
        }
    }
}

/// Picks the delimiter of `lines` (data lines, not a header; the first one
/// decides when they disagree): the first of semicolon, comma and tab that
/// splits every line into the same number (at least two) of fields; else the
/// first of them that splits the first line; otherwise runs of whitespace.
/// Semicolon comes first because a file written with decimal commas
/// separates its fields with semicolons.
pub(crate) fn detect_delimiter<S: AsRef<str>>(lines: &[S]) -> Delim {
    let count = |l: &str, c: char| {
        if l.contains(c) {
            data_width(l, Delim::Char(c))
        } else {
            0
        }
    };
    let Some(first) = lines.first().map(|l| l.as_ref()) else {
        return Delim::Whitespace;
    };
    let candidates: Vec<char> = [';', ',', '\t']
        .into_iter()
        .filter(|&c| count(first, c) > 1)
        .collect();
    for &c in &candidates {
        let n = count(first, c);
        if lines.iter().all(|l| count(l.as_ref(), c) == n) {
            return Delim::Char(c);
        }
    }
    candidates
        .first()
        .map_or(Delim::Whitespace, |&c| Delim::Char(c))
}

/// The fields of a line; with a character delimiter each field is trimmed.
pub(crate) enum Fields<'a> {
    /// Runs of whitespace.
    Ws(std::str::SplitAsciiWhitespace<'a>),
    /// One character.
    Ch(std::str::Split<'a, char>),
}

impl<'a> Iterator for Fields<'a> {
    type Item = &'a str;

    fn next(&mut self) -> Option<&'a str> {
        match self {
            Fields::Ws(it) => it.next(),
            Fields::Ch(it) => it.next().map(str::trim),
        }
    }
}

/// Iterates over the fields of `line`.
pub(crate) fn fields(line: &str, delim: Delim) -> Fields<'_> {
    match delim {
        Delim::Whitespace => Fields::Ws(line.split_ascii_whitespace()),
        Delim::Char(c) => Fields::Ch(line.split(c)),
    }
}

/// Splits `line` into `out` (cleared first), as [`fields`] does.
#[cfg(test)]
pub(crate) fn split_fields<'a>(line: &'a str, delim: Delim, out: &mut Vec<&'a str>) {
    out.clear();
    out.extend(fields(line, delim));
}

/// The number of data fields of `line`, not counting one empty field after
/// a delimiter at the end of the line (`1,2,3,` has 3).
pub(crate) fn data_width(line: &str, delim: Delim) -> usize {
    let mut n = 0;
    let mut last_empty = false;
    for f in fields(line, delim) {
        n += 1;
        last_empty = f.is_empty();
    }
    if n > 1 && last_empty && delim != Delim::Whitespace {
        n - 1
    } else {
        n
    }
}

/// The column count of a file from its first data line and header (if
/// any): a delimiter at the end of the first data line is a trailing
/// delimiter, unless the header gives that last, empty field a name.
pub(crate) fn column_count(first: &str, header: Option<&str>, delim: Delim) -> usize {
    let strict = fields(first, delim).count();
    match header {
        Some(h) if fields(h, delim).count() == strict && data_width(h, delim) == strict => strict,
        _ => data_width(first, delim),
    }
}

/// The names of a header line for a file of `ncols` columns: a trailing
/// delimiter's empty name is dropped.
pub(crate) fn header_names(header: &str, delim: Delim, ncols: usize) -> Vec<String> {
    let mut names: Vec<String> = fields(header, delim).map(str::to_string).collect();
    if names.len() == ncols + 1 && names.last().is_some_and(|n| n.is_empty()) {
        names.pop();
    }
    names
}

/// True when a line of `count` fields (the last one empty or not) fits a
/// file of `ncols` columns: exactly, or with a trailing delimiter.
pub(crate) fn width_ok(count: usize, last_empty: bool, ncols: usize) -> bool {
    count == ncols || (count == ncols + 1 && last_empty)
}

/// Parses a decimal number (`1`, `-2.5`, `3e4`, `nan`, `inf`); None when the
/// field is not a number.
pub(crate) fn parse_number(field: &str) -> Option<f64> {
    field.parse::<f64>().ok()
}

/// True when every field parses as a number (a data line rather than a
/// header line).
pub(crate) fn all_numeric(fields: &[&str]) -> bool {
    !fields.is_empty() && fields.iter().all(|f| parse_number(f).is_some())
}

/// Shortens a field for an error message.
pub(crate) fn show_field(field: &str) -> String {
    const MAX: usize = 40;
    if field.chars().count() <= MAX {
        format!("{field:?}")
    } else {
        let head: String = field.chars().take(MAX).collect();
        format!("{head:?}...")
    }
}

/// The message for a field that is not a number, with a hint for decimal
/// commas.
pub(crate) fn bad_number_message(line: u64, column: &str, field: &str) -> String {
    let hint = if field.contains(',') && field.replace(',', ".").parse::<f64>().is_ok() {
        " (decimal commas are not supported; use a point)"
    } else {
        ""
    };
    format!(
        "line {line}: the {column} value {} is not a number{hint}",
        show_field(field)
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reader_strips_bom_and_crlf() {
        let data = b"\xEF\xBB\xBFa b\r\nc\n\nd";
        let mut r = LineReader::new(&data[..], Path::new("t.txt"));
        assert_eq!(r.next_line().unwrap(), Some("a b"));
        assert_eq!(r.next_line().unwrap(), Some("c"));
        assert_eq!(r.next_line().unwrap(), Some(""));
        assert_eq!(r.next_line().unwrap(), Some("d"));
        assert_eq!(r.line_no(), 4);
        assert_eq!(r.next_line().unwrap(), None);
        assert_eq!(r.offset(), data.len() as u64);
    }

    #[test]
    fn reader_refuses_long_lines_and_binary() {
        let data = [b'x'; 100];
        let mut r = LineReader::new(&data[..], Path::new("t.txt")).with_max_line(10);
        let e = r.next_line().unwrap_err().to_string();
        assert!(e.contains("line 1 is longer"), "{e}");
        let data = b"\xff\xfe\n";
        let mut r = LineReader::new(&data[..], Path::new("t.txt"));
        let e = r.next_line().unwrap_err().to_string();
        assert!(e.contains("not UTF-8"), "{e}");
    }

    #[test]
    fn delimiters() {
        assert_eq!(detect_delimiter(&["1 2 3", "4 5 6"]), Delim::Whitespace);
        assert_eq!(detect_delimiter(&["1,2,3", "4,5,6"]), Delim::Char(','));
        assert_eq!(detect_delimiter(&["1;2;3"]), Delim::Char(';'));
        assert_eq!(detect_delimiter(&["1\t2\t3"]), Delim::Char('\t'));
        assert_eq!(detect_delimiter(&["1,5;2,5;3,5"]), Delim::Char(';'));
        assert_eq!(detect_delimiter(&["1,2,3", "4,5,6,"]), Delim::Char(','));
        assert_eq!(detect_delimiter(&["1,2,3", "4 5 6"]), Delim::Char(','));
        assert_eq!(detect_delimiter(&["1 2 3", "4,5,6"]), Delim::Whitespace);
        let mut v = Vec::new();
        split_fields(" 1.5 ,2, 3,", Delim::Char(','), &mut v);
        assert_eq!(v, ["1.5", "2", "3", ""]);
        split_fields("  1\t 2   3 ", Delim::Whitespace, &mut v);
        assert_eq!(v, ["1", "2", "3"]);
        split_fields("1,,3", Delim::Char(','), &mut v);
        assert_eq!(v, ["1", "", "3"]);
        split_fields("", Delim::Char(','), &mut v);
        assert_eq!(v, [""]);
        let c = Delim::Char(',');
        assert_eq!(data_width("1,2,3,", c), 3);
        assert_eq!(data_width("1,2,3, ", c), 3);
        assert_eq!(data_width(",", c), 1);
        assert_eq!(data_width("1 2 3 ", Delim::Whitespace), 3);
        assert_eq!(column_count("1,2,3,", None, c), 3);
        assert_eq!(column_count("1,2,3,", Some("a,b,c"), c), 3);
        assert_eq!(column_count("1,2,3,", Some("a,b,c,"), c), 3);
        assert_eq!(column_count("1,2,3,", Some("a,b,c,d"), c), 4);
        assert_eq!(header_names("a,b,c,", c, 3), ["a", "b", "c"]);
        assert_eq!(header_names("a,b,,", c, 4), ["a", "b", "", ""]);
        assert!(width_ok(4, true, 3) && width_ok(3, false, 3) && !width_ok(4, false, 3));
    }

    #[test]
    fn numbers() {
        assert_eq!(parse_number("+1.5"), Some(1.5));
        assert_eq!(parse_number("-2e3"), Some(-2000.0));
        assert!(parse_number("nan").unwrap().is_nan());
        assert_eq!(parse_number("+-1"), None);
        assert_eq!(parse_number(""), None);
        assert_eq!(parse_number("1,5"), None);
        assert!(bad_number_message(3, "x", "1,5").contains("decimal commas"));
    }
}
