//! Parsing of the LAS public header block, VLRs and EVLRs straight from the
//! bytes of the file, with every length and count checked against the file
//! size before anything is allocated or read.

use crate::error::{Error, Result};
use std::ops::Range;
use std::path::Path;

/// Little-endian field readers over a byte slice; `None` when out of range.
pub(crate) fn u16_at(b: &[u8], off: usize) -> Option<u16> {
    let s: [u8; 2] = b.get(off..off.checked_add(2)?)?.try_into().ok()?;
    Some(u16::from_le_bytes(s))
}

/// See [`u16_at`].
pub(crate) fn u32_at(b: &[u8], off: usize) -> Option<u32> {
    let s: [u8; 4] = b.get(off..off.checked_add(4)?)?.try_into().ok()?;
    Some(u32::from_le_bytes(s))
}

/// See [`u16_at`].
pub(crate) fn u64_at(b: &[u8], off: usize) -> Option<u64> {
    let s: [u8; 8] = b.get(off..off.checked_add(8)?)?.try_into().ok()?;
    Some(u64::from_le_bytes(s))
}

/// See [`u16_at`].
pub(crate) fn f64_at(b: &[u8], off: usize) -> Option<f64> {
    u64_at(b, off).map(f64::from_bits)
}

/// A NUL-padded ASCII field as a trimmed string (lossy for non-UTF-8).
pub(crate) fn las_string(b: &[u8]) -> String {
    let end = b.iter().position(|&c| c == 0).unwrap_or(b.len());
    String::from_utf8_lossy(b.get(..end).unwrap_or(b))
        .trim()
        .to_string()
}

/// Size of the LAS 1.0–1.2 header, the smallest one.
const MIN_HEADER: usize = 227;
/// Size of a VLR header.
const VLR_HEADER: u64 = 54;
/// Size of an EVLR header.
const EVLR_HEADER: u64 = 60;

/// Layout facts of a point data record format.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct FormatLayout {
    /// Format number 0–10.
    pub id: u8,
    /// Bytes of the standard fields (extra bytes follow).
    pub base_len: usize,
    /// Byte offset of the GPS time, when the format has one.
    pub gps_time: Option<usize>,
    /// Formats 6–10 (14-bit return fields, byte classification).
    pub extended: bool,
}

impl FormatLayout {
    /// The layout of format `id`, or None for an unknown format.
    pub fn of(id: u8) -> Option<Self> {
        let (base_len, gps_time) = match id {
            0 => (20, None),
            1 => (28, Some(20)),
            2 => (26, None),
            3 => (34, Some(20)),
            4 => (57, Some(20)),
            5 => (63, Some(20)),
            6 => (30, Some(22)),
            7 => (36, Some(22)),
            8 => (38, Some(22)),
            9 => (59, Some(22)),
            10 => (67, Some(22)),
            _ => return None,
        };
        Some(FormatLayout {
            id,
            base_len,
            gps_time,
            extended: id >= 6,
        })
    }
}

/// One VLR or EVLR: its identity and where its payload lies in the file.
#[derive(Debug, Clone)]
pub(crate) struct VlrRef {
    /// User id, NUL-trimmed.
    pub user_id: String,
    /// Record id.
    pub record_id: u16,
    /// Byte range of the payload in the file.
    pub data: Range<usize>,
    /// True for an EVLR (60-byte header after the point data).
    pub extended: bool,
}

impl VlrRef {
    /// The record's description (NUL-trimmed), read from its header in
    /// `bytes` (the whole file).
    pub fn description(&self, bytes: &[u8]) -> String {
        let (header, at) = if self.extended { (60, 28) } else { (54, 22) };
        let start = self.data.start.saturating_sub(header) + at;
        bytes
            .get(start..start + 32)
            .map(las_string)
            .unwrap_or_default()
    }
}

/// The public header block plus the (E)VLR directory of a LAS/LAZ file.
#[derive(Debug, Clone)]
pub(crate) struct LasHeader {
    pub version: (u8, u8),
    pub global_encoding: u16,
    pub system_identifier: String,
    pub generating_software: String,
    pub offset_to_point_data: u64,
    pub format: FormatLayout,
    pub compressed: bool,
    pub record_length: usize,
    pub legacy_point_count: u32,
    pub point_count: u64,
    pub scale: [f64; 3],
    pub offset: [f64; 3],
    pub min: [f64; 3],
    pub max: [f64; 3],
    /// LAS 1.3+: where the waveform data packets start when they are stored
    /// in the file after the points (0: none).
    pub waveform_start: u64,
    /// VLRs, then EVLRs, in file order.
    pub vlrs: Vec<VlrRef>,
}

fn bad(path: &Path, what: impl Into<String>) -> Error {
    Error::bad_input(path, what)
}

impl LasHeader {
    /// Parses the header and the (E)VLR directory of the file `bytes`.
    pub fn parse(path: &Path, bytes: &[u8]) -> Result<Self> {
        let file_size = bytes.len();
        if file_size == 0 {
            return Err(bad(path, "file is empty"));
        }
        if bytes.get(0..4) != Some(b"LASF".as_slice()) {
            return Err(bad(
                path,
                "not a LAS/LAZ file: it does not start with the \"LASF\" signature",
            ));
        }
        if file_size < MIN_HEADER {
            return Err(bad(
                path,
                format!(
                    "file has {file_size} bytes, too short for a LAS header ({MIN_HEADER} bytes)"
                ),
            ));
        }
        // The first 227 bytes exist, so these reads cannot fail.
        let rd16 = |o| u16_at(bytes, o).unwrap_or(0);
        let rd32 = |o| u32_at(bytes, o).unwrap_or(0);
        let rdf = |o| f64_at(bytes, o).unwrap_or(f64::NAN);
        let rd8 = |o: usize| bytes.get(o).copied().unwrap_or(0);
        let version = (rd8(24), rd8(25));
        if version.0 != 1 || version.1 > 4 {
            return Err(bad(
                path,
                format!(
                    "unsupported LAS version {}.{} (this reader knows 1.0 to 1.4)",
                    version.0, version.1
                ),
            ));
        }
        let header_size = usize::from(rd16(94));
        if header_size < MIN_HEADER {
            return Err(bad(
                path,
                format!("header size field says {header_size} bytes, less than the {MIN_HEADER} of any LAS header"),
            ));
        }
        if header_size > file_size {
            return Err(bad(
                path,
                format!("header size field says {header_size} bytes but the file has only {file_size} bytes"),
            ));
        }
        let offset_to_point_data = u64::from(rd32(96));
        let vlr_count = rd32(100);
        let format_byte = rd8(104);
        let compressed = format_byte & 0x80 != 0;
        let format_id = format_byte & 0x3f;
        let format = FormatLayout::of(format_id).ok_or_else(|| {
            bad(
                path,
                format!("unknown point data record format {format_id} (byte value {format_byte})"),
            )
        })?;
        let record_length = usize::from(rd16(105));
        if record_length < format.base_len {
            return Err(bad(
                path,
                format!(
                    "point record length {record_length} is shorter than the {} bytes of point format {format_id}",
                    format.base_len
                ),
            ));
        }
        let legacy_point_count = rd32(107);
        let scale = [rdf(131), rdf(139), rdf(147)];
        let offset = [rdf(155), rdf(163), rdf(171)];
        let max = [rdf(179), rdf(195), rdf(211)];
        let min = [rdf(187), rdf(203), rdf(219)];
        for (axis, (s, o)) in ["x", "y", "z"].iter().zip(scale.iter().zip(offset.iter())) {
            if *s == 0.0 || !s.is_finite() {
                return Err(bad(
                    path,
                    format!("the {axis} scale factor is {s}, so no coordinate can be decoded"),
                ));
            }
            if *s < 0.0 {
                return Err(bad(
                    path,
                    format!("the {axis} scale factor is {s}; a scale factor must be positive"),
                ));
            }
            if !o.is_finite() {
                return Err(bad(path, format!("the {axis} offset is {o}")));
            }
            // Coordinates are offset + scale × (32-bit integer): the largest
            // must be finite, and one step of the scale must still change a
            // coordinate near the offset (else every point collapses onto it).
            let reach = o.abs() + s * f64::from(u32::MAX);
            if !reach.is_finite() || o.abs() * f64::EPSILON > *s {
                return Err(bad(
                    path,
                    format!(
                        "the {axis} offset {o:e} is too large for its scale factor {s}: \
                         coordinates overflow or cannot be told apart at that resolution"
                    ),
                ));
            }
        }

        // LAS 1.4 fields, when the header is big enough to hold them.
        let (evlr_start, evlr_count, large_count) = if version.1 >= 4 && header_size >= 375 {
            (
                u64_at(bytes, 235).unwrap_or(0),
                u32_at(bytes, 243).unwrap_or(0),
                u64_at(bytes, 247).unwrap_or(0),
            )
        } else {
            (0, 0, 0)
        };
        let point_count = if large_count > 0 {
            large_count
        } else {
            u64::from(legacy_point_count)
        };

        if offset_to_point_data < header_size as u64 {
            return Err(bad(
                path,
                format!("offset to point data ({offset_to_point_data}) lies inside the {header_size}-byte header"),
            ));
        }
        if offset_to_point_data > file_size as u64 {
            return Err(bad(
                path,
                format!("offset to point data ({offset_to_point_data}) is past the end of the file ({file_size} bytes)"),
            ));
        }

        let mut vlrs = Vec::new();
        let mut pos = header_size as u64;
        for k in 0..vlr_count {
            if pos + VLR_HEADER > offset_to_point_data {
                return Err(bad(
                    path,
                    format!(
                        "header says {vlr_count} VLRs but VLR {k} would start at byte {pos}, \
                         leaving no room before the point data at offset {offset_to_point_data}"
                    ),
                ));
            }
            let p = pos as usize;
            let user_id = las_string(bytes.get(p + 2..p + 18).unwrap_or_default());
            let record_id = u16_at(bytes, p + 18).unwrap_or(0);
            let len = u64::from(u16_at(bytes, p + 20).unwrap_or(0));
            let start = pos + VLR_HEADER;
            let end = start + len;
            if end > file_size as u64 {
                return Err(bad(
                    path,
                    format!(
                        "VLR {k} (user {user_id:?}, record {record_id}) says it has {len} bytes \
                         from byte {start}, which runs past the end of the file ({file_size} bytes)"
                    ),
                ));
            }
            if end > offset_to_point_data {
                return Err(bad(
                    path,
                    format!(
                        "VLR {k} (user {user_id:?}, record {record_id}) says it has {len} bytes \
                         from byte {start}, which runs into the point data at offset {offset_to_point_data}"
                    ),
                ));
            }
            vlrs.push(VlrRef {
                user_id,
                record_id,
                data: start as usize..end as usize,
                extended: false,
            });
            pos = end;
        }

        // EVLRs. A count without a start offset is a writer that never filled
        // them in; there is nothing to read then.
        if evlr_count > 0 && evlr_start > 0 {
            let mut pos = evlr_start;
            for k in 0..evlr_count {
                if pos.saturating_add(EVLR_HEADER) > file_size as u64 {
                    return Err(bad(
                        path,
                        format!(
                            "header says {evlr_count} EVLRs from byte {evlr_start} but EVLR {k} \
                             would start at byte {pos}, past the end of the file ({file_size} bytes)"
                        ),
                    ));
                }
                let p = pos as usize;
                let user_id = las_string(bytes.get(p + 2..p + 18).unwrap_or_default());
                let record_id = u16_at(bytes, p + 18).unwrap_or(0);
                let len = u64_at(bytes, p + 20).unwrap_or(0);
                let start = pos + EVLR_HEADER;
                let end = start.checked_add(len).filter(|e| *e <= file_size as u64);
                let Some(end) = end else {
                    return Err(bad(
                        path,
                        format!(
                            "EVLR {k} (user {user_id:?}, record {record_id}) says it has {len} bytes \
                             from byte {start}, which runs past the end of the file ({file_size} bytes)"
                        ),
                    ));
                };
                vlrs.push(VlrRef {
                    user_id,
                    record_id,
                    data: start as usize..end as usize,
                    extended: true,
                });
                pos = end;
            }
        }

        Ok(LasHeader {
            version,
            global_encoding: rd16(6),
            system_identifier: las_string(bytes.get(26..58).unwrap_or_default()),
            generating_software: las_string(bytes.get(58..90).unwrap_or_default()),
            offset_to_point_data,
            format,
            compressed,
            record_length,
            legacy_point_count,
            point_count,
            scale,
            offset,
            min,
            max,
            waveform_start: if version.1 >= 3 && header_size >= 235 {
                u64_at(bytes, 227).unwrap_or(0)
            } else {
                0
            },
            vlrs,
        })
    }

    /// The first (E)VLR with this user id and record id.
    pub fn find_vlr(&self, user_id: &str, record_id: u16) -> Option<&VlrRef> {
        self.vlrs
            .iter()
            .find(|v| v.user_id == user_id && v.record_id == record_id)
    }

    /// Checks that the uncompressed point records fit in the file, and that
    /// the file does not hold more whole records than the header counts
    /// (points that would be silently left out).
    pub fn check_uncompressed_size(&self, path: &Path, file_size: u64) -> Result<()> {
        let n = self.point_count;
        let m = self.record_length as u64;
        let o = self.offset_to_point_data;
        let needs = u128::from(n) * u128::from(m);
        // The point data ends where the EVLRs or the waveform packets start,
        // when there are any after it.
        let data_end = self
            .vlrs
            .iter()
            .filter(|v| v.extended)
            .map(|v| (v.data.start as u64).saturating_sub(EVLR_HEADER))
            .chain(Some(self.waveform_start).filter(|w| *w > o))
            .fold(file_size, u64::min)
            .max(o);
        let in_data = u128::from(data_end.saturating_sub(o)) / u128::from(m.max(1));
        if in_data > u128::from(n) {
            return Err(bad(
                path,
                format!(
                    "header says {n} points but the point data holds {in_data} whole records of \
                     {m} bytes, {} more: its header is wrong (the extra points would be left out)",
                    in_data - u128::from(n)
                ),
            ));
        }
        let available = u128::from(file_size.saturating_sub(o));
        if needs > available {
            let whole = available / u128::from(m.max(1));
            return Err(bad(
                path,
                format!(
                    "header says {n} points of {m} bytes (needs {needs} bytes after offset {o}) \
                     but the file has {file_size} bytes, room for {whole} whole points: \
                     the file is truncated or its header is wrong"
                ),
            ));
        }
        Ok(())
    }
}
