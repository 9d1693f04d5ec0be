//! The PLY header: the `ply` magic line, the `format` line, and the
//! `element` / `property` declarations up to `end_header`, parsed into
//! [`Header`] and validated as far as the header alone allows (known types,
//! integer list counts, no list property on the vertex element). Also the
//! PLY scalar types and how one value of each is decoded from bytes, which
//! the body reader uses.
//!
//! The header is read through a [`LineReader`] capped at
//! [`MAX_HEADER_LINE`] bytes a line and [`MAX_HEADER_BYTES`] in all, so a
//! binary file without `end_header` cannot make it read without bound.

use super::bad;
use crate::error::Result;
use crate::io::text::{show_field, LineReader};
use std::fs::File;
use std::io::BufReader;
use std::path::Path;

/// The longest PLY header accepted, in bytes.
const MAX_HEADER_BYTES: u64 = 1 << 20;
/// The longest PLY header line accepted, in bytes.
pub(super) const MAX_HEADER_LINE: usize = 64 * 1024;

/// A PLY scalar type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    /// The scalar type a header names (`float`, `float32`, ...).
    fn parse(name: &str) -> Option<Scalar> {
        Some(match name {
            "char" | "int8" => Scalar::I8,
            "uchar" | "uint8" => Scalar::U8,
            "short" | "int16" => Scalar::I16,
            "ushort" | "uint16" => Scalar::U16,
            "int" | "int32" => Scalar::I32,
            "uint" | "uint32" => Scalar::U32,
            "float" | "float32" => Scalar::F32,
            "double" | "float64" => Scalar::F64,
            _ => return None,
        })
    }

    /// Bytes of one value.
    pub(super) fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::F64 => 8,
        }
    }

    /// True for the integer types.
    pub(super) fn is_integer(self) -> bool {
        !matches!(self, Scalar::F32 | Scalar::F64)
    }

    /// Decodes one value from exactly `self.size()` bytes.
    pub(super) fn decode(self, b: &[u8], big: bool) -> f64 {
        macro_rules! get {
            ($t:ty, $n:literal) => {{
                let Some(s) = b.get(..$n) else {
                    return f64::NAN;
                };
                let mut a = [0u8; $n];
                a.copy_from_slice(s);
                if big {
                    <$t>::from_be_bytes(a)
                } else {
                    <$t>::from_le_bytes(a)
                }
            }};
        }
        match self {
            Scalar::I8 => b.first().map_or(f64::NAN, |&v| v as i8 as f64),
            Scalar::U8 => b.first().map_or(f64::NAN, |&v| f64::from(v)),
            Scalar::I16 => get!(i16, 2) as f64,
            Scalar::U16 => get!(u16, 2) as f64,
            Scalar::I32 => get!(i32, 4) as f64,
            Scalar::U32 => get!(u32, 4) as f64,
            Scalar::F32 => get!(f32, 4) as f64,
            Scalar::F64 => get!(f64, 8),
        }
    }

    /// Decodes a list count (an integer type) as a length.
    pub(super) fn decode_count(self, b: &[u8], big: bool) -> Option<u64> {
        let v = self.decode(b, big);
        if v >= 0.0 && v.fract() == 0.0 {
            Some(v as u64)
        } else {
            None
        }
    }
}

/// A property of an element.
#[derive(Debug, Clone)]
pub(super) enum Prop {
    /// A single value.
    Scalar { name: String, ty: Scalar },
    /// A count followed by that many items (faces, edges).
    List { count: Scalar, item: Scalar },
}

/// An element of the header.
#[derive(Debug, Clone)]
pub(super) struct Element {
    /// Element name (`vertex`, `face`, ...).
    pub(super) name: String,
    /// Number of records, as declared.
    pub(super) count: u64,
    /// Properties, in record order.
    pub(super) props: Vec<Prop>,
    /// Header line that declared it.
    pub(super) line: u64,
}

impl Element {
    /// Bytes of one binary record when every property is a scalar.
    pub(super) fn fixed_size(&self) -> Option<u64> {
        let mut n = 0u64;
        for p in &self.props {
            match p {
                Prop::Scalar { ty, .. } => n += ty.size() as u64,
                Prop::List { .. } => return None,
            }
        }
        Some(n)
    }

    /// The fewest bytes one record can take in the file.
    pub(super) fn min_size(&self, ascii: bool) -> u64 {
        if ascii {
            // Each value takes at least one character and one separator.
            return 2 * self.props.len().max(1) as u64;
        }
        self.props
            .iter()
            .map(|p| match p {
                Prop::Scalar { ty, .. } => ty.size() as u64,
                Prop::List { count, .. } => count.size() as u64,
            })
            .sum()
    }
}

/// How the body is encoded, from the `format` line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Encoding {
    Ascii,
    LittleEndian,
    BigEndian,
}

/// The parsed header.
pub(super) struct Header {
    /// Body encoding.
    pub(super) encoding: Encoding,
    /// Elements in file order.
    pub(super) elements: Vec<Element>,
}

/// Parses the header lines up to `end_header`.
pub(super) fn parse_header(lines: &mut LineReader<BufReader<File>>, path: &Path) -> Result<Header> {
    let first = lines.next_line()?;
    if first.map(str::trim) != Some("ply") {
        return Err(bad(path, "not a PLY file: the first line is not \"ply\""));
    }
    let mut encoding = None;
    let mut elements: Vec<Element> = Vec::new();
    loop {
        if lines.offset() > MAX_HEADER_BYTES {
            return Err(bad(
                path,
                format!(
                    "the PLY header is longer than {MAX_HEADER_BYTES} bytes without an \
                     \"end_header\" line"
                ),
            ));
        }
        let line_no = lines.line_no() + 1;
        let line = match lines.next_line()? {
            Some(l) => l,
            None => {
                return Err(bad(
                    path,
                    format!(
                        "the PLY header ends at line {} without an \"end_header\" line",
                        line_no - 1
                    ),
                ))
            }
        };
        let mut words = line.split_ascii_whitespace();
        let Some(keyword) = words.next() else {
            continue;
        };
        let words: Vec<&str> = words.collect();
        match keyword {
            "comment" | "obj_info" => {}
            "format" => {
                if encoding.is_some() {
                    return Err(bad(
                        path,
                        format!("line {line_no}: a second \"format\" line"),
                    ));
                }
                let (enc, ver) = match words.as_slice() {
                    [e, v] => (*e, *v),
                    _ => {
                        return Err(bad(
                            path,
                            format!(
                                "line {line_no}: expected \"format <ascii|binary_little_endian|\
                                 binary_big_endian> 1.0\", found {}",
                                show_field(line)
                            ),
                        ))
                    }
                };
                encoding = Some(match enc {
                    "ascii" => Encoding::Ascii,
                    "binary_little_endian" => Encoding::LittleEndian,
                    "binary_big_endian" => Encoding::BigEndian,
                    other => {
                        return Err(bad(
                            path,
                            format!("line {line_no}: unknown PLY format {}", show_field(other)),
                        ))
                    }
                });
                if ver != "1.0" && ver != "1" {
                    return Err(bad(
                        path,
                        format!(
                            "line {line_no}: unsupported PLY version {}, only 1.0 is known",
                            show_field(ver)
                        ),
                    ));
                }
            }
            "element" => {
                if encoding.is_none() {
                    return Err(bad(
                        path,
                        format!("line {line_no}: \"element\" comes before the \"format\" line"),
                    ));
                }
                let (name, count) = match words.as_slice() {
                    [n, c] => (*n, *c),
                    _ => {
                        return Err(bad(
                            path,
                            format!(
                                "line {line_no}: expected \"element <name> <count>\", found {}",
                                show_field(line)
                            ),
                        ))
                    }
                };
                let count: u64 = count.parse().map_err(|_| {
                    bad(
                        path,
                        format!(
                            "line {line_no}: the count of element \"{name}\" is {}, not a \
                             non-negative integer",
                            show_field(count)
                        ),
                    )
                })?;
                elements.push(Element {
                    name: name.to_string(),
                    count,
                    props: Vec::new(),
                    line: line_no,
                });
            }
            "property" => {
                let Some(el) = elements.last_mut() else {
                    return Err(bad(
                        path,
                        format!("line {line_no}: \"property\" comes before any \"element\""),
                    ));
                };
                let unknown_type = |t: &str| {
                    bad(
                        path,
                        format!(
                            "line {line_no}: unknown PLY property type {}",
                            show_field(t)
                        ),
                    )
                };
                let prop = match words.as_slice() {
                    ["list", c, i, _name] => {
                        let count = Scalar::parse(c).ok_or_else(|| unknown_type(c))?;
                        let item = Scalar::parse(i).ok_or_else(|| unknown_type(i))?;
                        if !count.is_integer() {
                            return Err(bad(
                                path,
                                format!(
                                    "line {line_no}: a list count must have an integer type, \
                                     not {c}"
                                ),
                            ));
                        }
                        Prop::List { count, item }
                    }
                    [t, name] if *t != "list" => Prop::Scalar {
                        name: name.to_string(),
                        ty: Scalar::parse(t).ok_or_else(|| unknown_type(t))?,
                    },
                    _ => {
                        return Err(bad(
                            path,
                            format!(
                                "line {line_no}: expected \"property <type> <name>\" or \
                                 \"property list <count type> <item type> <name>\", found {}",
                                show_field(line)
                            ),
                        ))
                    }
                };
                if el.name == "vertex" {
                    if let Prop::List { .. } = prop {
                        return Err(bad(
                            path,
                            format!(
                                "line {line_no}: the vertex element has a list property ({}); \
                                 only scalar vertex properties are supported",
                                words.last().copied().unwrap_or("")
                            ),
                        ));
                    }
                }
                el.props.push(prop);
            }
            "end_header" => break,
            other => {
                return Err(bad(
                    path,
                    format!(
                        "line {line_no}: unknown PLY header keyword {}",
                        show_field(other)
                    ),
                ))
            }
        }
    }
    let encoding = encoding.ok_or_else(|| bad(path, "the PLY header has no \"format\" line"))?;
    Ok(Header { encoding, elements })
}
