//! Stanford PLY point clouds, as public MLS datasets ship them
//! (Paris-rue-Madame, Paris-Lille-3D, NPM3D, CloudCompare exports).
//!
//! Supported: `format ascii 1.0`, `binary_little_endian 1.0` and
//! `binary_big_endian 1.0`; a `vertex` element whose properties are scalars
//! of any PLY type (`char uchar short ushort int uint float double` and the
//! sized names `int8 uint8 int16 uint16 int32 uint32 float32 float64`).
//! Elements before the vertices are skipped, elements after them (faces,
//! edges) are ignored.
//!
//! How vertex properties map onto [`PointColumns`]:
//! - `x`, `y`, `z` (required; matched case-insensitively when no exact
//!   lowercase name exists) fill the coordinates. A NaN or infinite
//!   coordinate is an error.
//! - the first property whose name is a GPS time (`GPStime`, `gps_time`,
//!   `time`, `scalar_GPStime`, case-insensitive) fills `gps_time`; without
//!   one `gps_time` is NaN. A PLY carries no time base, so
//!   [`CloudInfo::gps_time_type`] stays None.
//! - every other property becomes an [`crate::model::ExtraColumn`] named as
//!   in the header (e.g. `scalar_label`, `class`, `reflectance`).
//! - in addition, the first property called `intensity`, `reflectance` or
//!   `scalar_intensity` (case-insensitive) fills `intensity` when it has an
//!   *integer* type, clamped to 0..=65535. A floating-point reflectance
//!   (often 0–1 or dB) is not forced into a u16: `intensity` stays 0 and
//!   the values are in the extra column only.
//! - the other standard columns are 0; `index` is the vertex index.
//!
//! Files are read sequentially in bounded chunks; header counts are checked
//! against the file size before anything is read, and never used to size an
//! allocation.
//!
//! The header is parsed in `header.rs`, the vertex properties are mapped
//! onto columns in `layout.rs`; this file opens the file, checks the header
//! against the file size, skips the elements before the vertices and reads
//! the vertices chunk by chunk.

mod header;
mod layout;

use crate::error::{Error, Result};
use crate::io::chunk::{plain_info, push_point, start_chunk};
use crate::io::text::{parse_number, show_field, LineReader};
use crate::io::{CloudFormat, CloudInfo, PointSource};
use crate::model::PointColumns;
use header::{parse_header, Element, Encoding, Prop, MAX_HEADER_LINE};
use layout::{build_layout, Layout};
use std::fs::File;
use std::io::{BufReader, ErrorKind, Read};
use std::path::{Path, PathBuf};

/// The most bytes a binary read block holds.
const BLOCK_BYTES: usize = 1 << 20;

/// The rest of the file after the header, positioned at the vertices.
enum Body {
    /// One vertex a line.
    Ascii(LineReader<BufReader<File>>),
    /// Fixed-size records.
    Binary {
        reader: BufReader<File>,
        big: bool,
        buf: Vec<u8>,
        /// Byte offset of the next vertex record.
        offset: u64,
    },
}

/// Chunked reader of the vertices of a PLY file.
pub struct PlySource {
    info: CloudInfo,
    path: PathBuf,
    layout: Layout,
    body: Body,
    count: u64,
    next: u64,
    vals: Vec<f64>,
}

/// A bad-input error naming the file.
fn bad(path: &Path, what: impl Into<String>) -> Error {
    Error::bad_input(path, what)
}

/// Reads into `buf` until it is full or the input ends; returns the bytes read.
fn read_full(r: &mut impl Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut got = 0;
    while got < buf.len() {
        let Some(rest) = buf.get_mut(got..) else {
            break;
        };
        match r.read(rest) {
            Ok(0) => break,
            Ok(n) => got += n,
            Err(e) if e.kind() == ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(got)
}

impl PlySource {
    /// Opens a PLY file and reads its header; the vertices are read by
    /// [`PointSource::read_chunk`].
    pub fn open(path: &Path) -> Result<Self> {
        let file = File::open(path).map_err(|e| Error::io(path, e))?;
        let file_size = file.metadata().map_err(|e| Error::io(path, e))?.len();
        let mut lines = LineReader::new(BufReader::new(file), path).with_max_line(MAX_HEADER_LINE);
        let header = parse_header(&mut lines, path)?;
        let data_offset = lines.offset();
        let ascii = header.encoding == Encoding::Ascii;

        let Some(vi) = header.elements.iter().position(|e| e.name == "vertex") else {
            let found: Vec<&str> = header.elements.iter().map(|e| e.name.as_str()).collect();
            return Err(bad(
                path,
                format!(
                    "the PLY header has no \"vertex\" element (elements: {})",
                    if found.is_empty() {
                        "none".to_string()
                    } else {
                        found.join(", ")
                    }
                ),
            ));
        };
        let (Some(vertex), Some(upto)) = (header.elements.get(vi), header.elements.get(..=vi))
        else {
            return Err(Error::Internal(format!("PLY element {vi} vanished")));
        };
        let before_vertex = upto.get(..vi).unwrap_or_default();
        let layout = build_layout(path, vertex)?;

        // The file must be able to hold what the header announces up to and
        // including the vertices.
        let remaining = file_size.saturating_sub(data_offset) as u128;
        let mut needed: u128 = 0;
        for el in upto {
            needed += el.count as u128 * el.min_size(ascii) as u128;
        }
        if ascii {
            // The last line may lack its line break.
            needed = needed.saturating_sub(1);
        }
        if needed > remaining {
            let before: Option<u128> = before_vertex
                .iter()
                .map(|e| e.fixed_size().map(|s| s as u128 * e.count as u128))
                .sum();
            let what = match before {
                Some(before) if !ascii => {
                    let avail = remaining.saturating_sub(before);
                    format!(
                        "the file is truncated: the header (line {}) announces {} vertices of \
                         {} bytes, but the data ends inside vertex {} ({} bytes of vertex data \
                         instead of {})",
                        vertex.line,
                        vertex.count,
                        layout.record,
                        avail / layout.record as u128,
                        avail,
                        vertex.count as u128 * layout.record as u128
                    )
                }
                _ if ascii => format!(
                    "the header (line {}) announces {} vertices, but only {} bytes follow the \
                     header, too few for that many ASCII lines; the file is truncated or the \
                     count is wrong",
                    vertex.line, vertex.count, remaining
                ),
                _ => format!(
                    "the header (line {}) announces {} vertices of {} bytes, which needs at \
                     least {} bytes after the header, but only {} follow; the file is truncated \
                     or the count is wrong",
                    vertex.line, vertex.count, layout.record, needed, remaining
                ),
            };
            return Err(bad(path, what));
        }

        let body = if ascii {
            for el in before_vertex {
                skip_ascii_element(&mut lines, path, el)?;
            }
            Body::Ascii(lines)
        } else {
            let big = header.encoding == Encoding::BigEndian;
            let mut offset = data_offset;
            // The buffered reader keeps what it read ahead of the header.
            let mut reader = lines.into_inner();
            for el in before_vertex {
                skip_binary_element(&mut reader, path, el, big, &mut offset)?;
            }
            Body::Binary {
                reader,
                big,
                buf: Vec::new(),
                offset,
            }
        };

        let info = plain_info(
            path,
            file_size,
            CloudFormat::Ply,
            Some(vertex.count),
            &layout.extras,
        );
        Ok(PlySource {
            info,
            path: path.to_path_buf(),
            count: vertex.count,
            next: 0,
            vals: vec![0.0; layout.types.len()],
            layout,
            body,
        })
    }
}

/// Stores the decoded values `v` of vertex `*next` into `out`.
fn push_vertex(
    path: &Path,
    l: &Layout,
    v: &[f64],
    next: &mut u64,
    out: &mut PointColumns,
    line: Option<u64>,
) -> Result<()> {
    let value = |i: usize| v.get(i).copied().unwrap_or(f64::NAN);
    let (x, y, z) = (value(l.x), value(l.y), value(l.z));
    if !(x.is_finite() && y.is_finite() && z.is_finite()) {
        let at = match line {
            Some(n) => format!("line {n} (vertex {next})"),
            None => format!("vertex {next}"),
        };
        return Err(bad(
            path,
            format!("{at} has a non-finite coordinate (x = {x}, y = {y}, z = {z})"),
        ));
    }
    push_point(
        out,
        [x, y, z],
        l.time.map_or(f64::NAN, value),
        l.intensity
            .map_or(0, |i| value(i).clamp(0.0, 65535.0) as u16),
        *next,
        &l.extras,
        v,
    );
    *next += 1;
    Ok(())
}

fn skip_ascii_element(
    lines: &mut LineReader<BufReader<File>>,
    path: &Path,
    el: &Element,
) -> Result<()> {
    let mut left = el.count;
    while left > 0 {
        match lines.next_line()? {
            Some(l) if l.trim().is_empty() => {}
            Some(_) => left -= 1,
            None => {
                return Err(bad(
                    path,
                    format!(
                        "the file ends inside element \"{}\" (item {} of {}), before the \
                         vertices",
                        el.name,
                        el.count - left,
                        el.count
                    ),
                ))
            }
        }
    }
    Ok(())
}

fn skip_binary_element(
    r: &mut BufReader<File>,
    path: &Path,
    el: &Element,
    big: bool,
    offset: &mut u64,
) -> Result<()> {
    let truncated = |item: u64, at: u64| {
        bad(
            path,
            format!(
                "the file ends inside element \"{}\" (item {item} of {}, byte offset {at}), \
                 before the vertices",
                el.name, el.count
            ),
        )
    };
    if let Some(size) = el.fixed_size() {
        let n = el.count.saturating_mul(size);
        let got = std::io::copy(&mut r.by_ref().take(n), &mut std::io::sink())
            .map_err(|e| Error::io(path, e))?;
        *offset += got;
        if got < n {
            return Err(truncated(got / size.max(1), *offset));
        }
        return Ok(());
    }
    let mut small = [0u8; 8];
    for item in 0..el.count {
        for p in &el.props {
            let (ty, count) = match p {
                Prop::Scalar { ty, .. } => (*ty, 1),
                Prop::List { count, item: it } => {
                    let s = count.size();
                    let small = small.get_mut(..s).unwrap_or_default();
                    if read_full(r, small).map_err(|e| Error::io(path, e))? < s {
                        return Err(truncated(item, *offset));
                    }
                    let c = count.decode_count(small, big).ok_or_else(|| {
                        bad(
                            path,
                            format!(
                                "element \"{}\" item {item} has a negative list length (byte \
                                 offset {})",
                                el.name, *offset
                            ),
                        )
                    })?;
                    *offset += s as u64;
                    (*it, c)
                }
            };
            let n = count.saturating_mul(ty.size() as u64);
            let got = std::io::copy(&mut r.by_ref().take(n), &mut std::io::sink())
                .map_err(|e| Error::io(path, e))?;
            *offset += got;
            if got < n {
                return Err(truncated(item, *offset));
            }
        }
    }
    Ok(())
}

impl PointSource for PlySource {
    fn info(&self) -> &CloudInfo {
        &self.info
    }

    fn read_chunk(&mut self, max: usize, out: &mut PointColumns) -> Result<usize> {
        let n = (self.count - self.next).min(max as u64) as usize;
        start_chunk(out, &self.layout.extras, n);
        if n == 0 {
            return Ok(0);
        }
        let PlySource {
            path,
            layout,
            body,
            count,
            next,
            vals,
            ..
        } = self;
        let end = *next + n as u64;
        match body {
            Body::Binary {
                reader,
                big,
                buf,
                offset,
            } => {
                let record = layout.record;
                let per_block = (BLOCK_BYTES / record).max(1);
                while *next < end {
                    let k = ((end - *next) as usize).min(per_block);
                    buf.resize(k * record, 0);
                    let got = read_full(reader, buf).map_err(|e| Error::io(&*path, e))?;
                    let start_offset = *offset;
                    *offset += got as u64;
                    for rec in buf.get(..got).unwrap_or_default().chunks_exact(record) {
                        for ((v, t), o) in vals.iter_mut().zip(&layout.types).zip(&layout.offsets) {
                            *v = rec
                                .get(*o..*o + t.size())
                                .map_or(f64::NAN, |b| t.decode(b, *big));
                        }
                        push_vertex(path, layout, vals, next, out, None)?;
                    }
                    if got < k * record {
                        return Err(bad(
                            path,
                            format!(
                                "the file is truncated: the header announces {count} vertices \
                                 but the data ends inside vertex {next} (byte offset {})",
                                start_offset + got as u64
                            ),
                        ));
                    }
                }
            }
            Body::Ascii(lines) => {
                let want = layout.types.len();
                while *next < end {
                    let line_no = lines.line_no() + 1;
                    let Some(line) = lines.next_line()? else {
                        return Err(bad(
                            path,
                            format!(
                                "the file is truncated: the header announces {count} vertices \
                                 but the data ends at line {}, before vertex {next}",
                                line_no - 1
                            ),
                        ));
                    };
                    if line.trim().is_empty() {
                        continue;
                    }
                    let mut fields = line.split_ascii_whitespace();
                    for (i, slot) in vals.iter_mut().enumerate() {
                        let Some(f) = fields.next() else {
                            return Err(bad(
                                path,
                                format!(
                                    "line {line_no} (vertex {next}) has {i} values, the vertex \
                                     element declares {want} properties"
                                ),
                            ));
                        };
                        *slot = parse_number(f).ok_or_else(|| {
                            bad(
                                path,
                                format!(
                                    "line {line_no} (vertex {next}): the value {} of property \
                                     {} is not a number",
                                    show_field(f),
                                    i + 1
                                ),
                            )
                        })?;
                    }
                    let rest = fields.count();
                    if rest > 0 {
                        return Err(bad(
                            path,
                            format!(
                                "line {line_no} (vertex {next}) has {} values, the vertex \
                                 element declares {want} properties",
                                want + rest
                            ),
                        ));
                    }
                    push_vertex(path, layout, vals, next, out, Some(line_no))?;
                }
            }
        }
        Ok(n)
    }
}
