//! Chunked reader of ASPRS LAS and LASzip LAZ files (LAS 1.0–1.4, point
//! formats 0–10, COPC files read as plain LAZ, in file order).
//!
//! The file is memory-mapped, never loaded whole. The header, VLRs and EVLRs
//! are parsed here with every count and length checked against the file
//! size (module `las_header`); uncompressed records are
//! decoded straight from the map; compressed ones go through the `laz`
//! crate's parallel chunk decompressor (the decompressor the `las` crate
//! uses; `las::Reader` itself is not `Send`, which [`PointSource`] needs).
//!
//! Broken input gives an [`Error::BadInput`] naming the file and what is
//! wrong, never a panic: the chunk table of a LAZ file is checked before the
//! `laz` crate sees it (so that no corrupt count makes it allocate), and all
//! decoding runs under a panic guard (module `guard`). A LAZ file whose
//! chunk table is missing or unusable is still read, point by point, when
//! its chunks can be decoded without the table (fixed-size or layered
//! chunks); otherwise that is an error.
//!
//! A header announcing more points than the file holds is an error, reported
//! when the file is opened for LAS, and for LAZ at open when the chunk table
//! shows it or else at the point where decoding breaks.
//!
//! The pages of the map behind the read position are given back as reading
//! advances (`madvise(MADV_DONTNEED)` on Unix, see [`SharedMap::release`]),
//! so the resident size of the map stays bounded however large the file:
//! with a chunk table, LAZ chunks are decoded straight from the map and the
//! release stops at the first chunk still to be decoded; without one, the
//! sequential decompressor has read every byte before its position; LAS
//! records are decoded before the next read. So nothing ahead of the
//! released prefix is still being read.
//!
//! Memory-mapping means that a file truncated by another process while it is
//! being read can still crash the process (SIGBUS); files being written must
//! not be read.

use crate::error::{Error, Result};
use crate::io::crs::crs_from_vlrs;
use crate::io::guard::guarded;
use crate::io::las_decode::RecordDecoder;
use crate::io::las_extra::parse_descriptors;
use crate::io::las_header::{u32_at, u64_at, LasHeader};
use crate::io::laz_chunks::{jobs_of, ChunkFailure, ChunkPipeline};
use crate::io::{CloudFormat, CloudInfo, GpsTimeType, PointSource};
use crate::model::{Bounds3, PointColumns};
use memmap2::Mmap;
use std::io::{Cursor, Read, Seek, SeekFrom};
use std::path::Path;
use std::sync::Arc;

/// Largest decoded size of one LAZ chunk accepted (real files use chunks of
/// 50,000 points, a few MiB; COPC nodes are of the same order).
const MAX_CHUNK_BYTES: u64 = 256 << 20;
/// Decoded bytes a LAZ read-ahead aims at, at most: the sequential batch, and
/// the chunks decoding ahead of the reader (beyond the first).
const MAX_BATCH_BYTES: usize = 64 << 20;
/// Fewest compressed bytes of a non-empty LAZ chunk (its first point is
/// stored raw, and the smallest point item has 20 bytes).
const MIN_CHUNK_BYTES: u64 = 20;

/// Bytes of the map released at once, at least (a multiple of every page
/// size in use, 4 KiB to 64 KiB, so that released ranges are page-aligned).
const RELEASE_STEP: usize = 1 << 20;

/// The memory map, shareable with the LAZ decompressor's cursor.
#[derive(Clone)]
struct SharedMap(Arc<Mmap>);

impl SharedMap {
    /// Gives the resident pages of bytes `released .. upto` of the map back
    /// to the kernel, in whole steps of [`RELEASE_STEP`], and moves
    /// `released` to the end of what was given back. Pages touched again
    /// later (a VLR payload, say) are simply read again from the file.
    fn release(&self, released: &mut usize, upto: usize) {
        let end = upto.min(self.0.len()) / RELEASE_STEP * RELEASE_STEP;
        if end <= *released {
            return;
        }
        #[cfg(unix)]
        {
            // SAFETY: the map is read-only and never written through, so
            // dropping its pages loses nothing: a later access faults them
            // in again from the file with the same bytes (the file does not
            // change while mapped, as the module docs require). The range
            // is page-aligned and inside the map. Failure only means the
            // pages stay resident.
            let _ = unsafe {
                self.0.unchecked_advise_range(
                    memmap2::UncheckedAdvice::DontNeed,
                    *released,
                    end - *released,
                )
            };
        }
        *released = end;
    }

    /// Gives every resident page of the map back to the kernel. Opening a
    /// LAZ file reads a little at the start of every chunk (the layer
    /// checks) and at its end (the chunk table); each of those reads faults
    /// in a window of pages around it (the kernel's fault-around, 64 KiB
    /// by default), which stayed resident until the sequential release
    /// reached them: tens of MB for a large file, growing with its size.
    /// Pages needed again are read again from the file.
    fn release_all(&self) {
        #[cfg(unix)]
        {
            // SAFETY: as in `release`; the range is the whole map, which
            // starts on a page boundary (the kernel rounds the length up to
            // whole pages).
            let _ = unsafe {
                self.0
                    .unchecked_advise_range(memmap2::UncheckedAdvice::DontNeed, 0, self.0.len())
            };
        }
    }
}

impl AsRef<[u8]> for SharedMap {
    fn as_ref(&self) -> &[u8] {
        &self.0
    }
}

/// A reader that refuses to seek: it makes the sequential LAZ decompressor
/// skip its chunk table lookup (used when the table is missing) and start
/// decoding right after the 8-byte table offset.
struct Unseekable(Cursor<SharedMap>);

impl Read for Unseekable {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        self.0.read(buf)
    }
}

impl Seek for Unseekable {
    fn seek(&mut self, _: SeekFrom) -> std::io::Result<u64> {
        Err(std::io::Error::new(
            std::io::ErrorKind::Unsupported,
            "no seeking without a chunk table",
        ))
    }
}

/// A LAZ chunk that could not be decoded and was skipped
/// ([`LasSource::skip_bad_chunks`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LostChunk {
    /// Index of its first point.
    pub first: u64,
    /// Its points.
    pub points: u64,
    /// Why it could not be decoded.
    pub reason: String,
}

/// Why a refill failed, and the points of the chunk that failed when it
/// can be skipped (a chunk of the chunk table: the next one decodes on
/// its own).
type RefillError = (String, Option<u64>);

enum Decompressor {
    /// Chunk table present and checked: chunks are decoded in parallel,
    /// each a task of its own, ahead of the reader.
    Pipelined(ChunkPipeline<SharedMap>),
    /// No usable chunk table (fixed-size chunks): decoded point by point.
    Sequential(laz::LasZipDecompressor<'static, Unseekable>),
}

/// LAZ state: the decompressor and a read-ahead buffer of decoded records.
struct LazReader {
    decompressor: Decompressor,
    buf: Vec<u8>,
    /// Bytes of `buf` already handed out.
    pos: usize,
    /// Points decoded per refill by the sequential decompressor (the
    /// pipelined one hands out one whole chunk per refill; 0 there).
    batch: usize,
    /// Why the chunk table is not used, when it is not (for messages).
    no_table: Option<String>,
    /// A break in the data found by the last refill, after the records
    /// left in `buf`: the error of the next refill.
    broken: Option<String>,
    /// Chunks that fail to decode are skipped, not the end of the data
    /// ([`LasSource::skip_bad_chunks`]; with a chunk table only).
    skip_bad: bool,
    /// The chunks skipped so far.
    lost: Vec<LostChunk>,
    /// Points of a chunk skipped after the records handed out by the last
    /// read: the next read starts after them.
    pending_skip: u64,
    /// Points skipped by the last read before its first record.
    skipped: u64,
    /// The map, and how much of its start has been released.
    map: SharedMap,
    released: usize,
}

enum Backend {
    /// Uncompressed records from `data_start` in the map.
    Las {
        map: SharedMap,
        data_start: usize,
        /// How much of the start of the map has been released.
        released: usize,
    },
    Laz(Box<LazReader>),
    /// No points.
    Empty,
}

/// Chunked reader of a LAS or LAZ file.
pub struct LasSource {
    info: CloudInfo,
    decoder: RecordDecoder,
    /// Points to read (the header's count).
    count: u64,
    /// Index of the next point.
    next: u64,
    backend: Backend,
    /// Set after a decoding error: the reader cannot go on.
    failure: Option<String>,
    /// Index of the first point of the last read (past any chunk skipped
    /// before it).
    last_start: u64,
    /// The whole file (for the raw layout: VLR payloads).
    map: SharedMap,
    /// The parsed header.
    header: LasHeader,
    /// Only `x`, `y`, `z`, `gps_time` and `index` are decoded
    /// ([`PointSource::geometry_only`]).
    geometry_only: bool,
}

/// One VLR or EVLR of a LAS/LAZ file, copied out of it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawVlr {
    /// User id.
    pub user_id: String,
    /// Record id.
    pub record_id: u16,
    /// Description.
    pub description: String,
    /// Payload.
    pub data: Vec<u8>,
    /// True for an EVLR.
    pub extended: bool,
}

/// What a writer needs to write a file's raw point records unchanged:
/// record layout, coordinate transform, header flags and VLRs.
#[derive(Debug, Clone, PartialEq)]
pub struct RawLayout {
    /// LAS version (major, minor).
    pub version: (u8, u8),
    /// Point data record format 0–10.
    pub point_format: u8,
    /// Bytes per record (standard fields plus extra bytes).
    pub record_len: usize,
    /// Bytes of the standard fields of the format.
    pub base_len: usize,
    /// Coordinate scale factors.
    pub scale: [f64; 3],
    /// Coordinate offsets.
    pub offset: [f64; 3],
    /// Header global encoding bits.
    pub global_encoding: u16,
    /// Every VLR and EVLR except the LASzip and COPC records, in file order
    /// (the Extra Bytes VLR included).
    pub vlrs: Vec<RawVlr>,
}

impl RawLayout {
    /// The Extra Bytes VLR payload (`LASF_Spec` 4), if the file has one.
    pub fn extra_bytes_vlr(&self) -> Option<&[u8]> {
        self.vlrs
            .iter()
            .find(|v| v.user_id == "LASF_Spec" && v.record_id == 4)
            .map(|v| v.data.as_slice())
    }
}

fn bad(path: &Path, what: impl Into<String>) -> Error {
    Error::bad_input(path, what)
}

impl LasSource {
    /// Opens a LAS/LAZ file: maps it, parses and checks its header and
    /// VLRs, and for LAZ checks the chunk table. Points are read later with
    /// [`PointSource::read_chunk`].
    pub fn open(path: &Path) -> Result<Self> {
        let meta = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
        if meta.is_dir() {
            return Err(bad(path, "is a directory, expected a LAS/LAZ file"));
        }
        if meta.len() == 0 {
            return Err(bad(path, "file is empty"));
        }
        let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
        // SAFETY: the map is only read. Undefined behaviour would need the
        // file to change while mapped, which the module docs rule out.
        let map = unsafe { Mmap::map(&file) }.map_err(|e| Error::io(path, e))?;
        #[cfg(unix)]
        {
            // Only a hint for the kernel's read-ahead; failure is harmless.
            let _ = map.advise(memmap2::Advice::Sequential);
        }
        let map = SharedMap(Arc::new(map));
        let bytes: &[u8] = map.as_ref();
        let file_size = bytes.len() as u64;
        let header = LasHeader::parse(path, bytes)?;

        let payload = |user: &str, record: u16| {
            header
                .find_vlr(user, record)
                .and_then(|v| bytes.get(v.data.clone()))
        };
        let crs = crs_from_vlrs(
            payload("LASF_Projection", 2112),
            payload("LASF_Projection", 34735),
        );
        let base_len = header.format.base_len;
        let extras = payload("LASF_Spec", 4)
            .map(|d| parse_descriptors(d, base_len, header.record_length - base_len))
            .unwrap_or_default();
        let is_copc = header
            .vlrs
            .iter()
            .any(|v| v.user_id == "copc" && v.record_id == 1);
        let gps_time_type = header.format.gps_time.map(|_| {
            if header.global_encoding & 1 == 1 {
                GpsTimeType::AdjustedStandard
            } else {
                GpsTimeType::WeekSeconds
            }
        });
        let info = CloudInfo {
            path: path.to_path_buf(),
            file_size,
            format: if header.compressed {
                CloudFormat::Laz
            } else {
                CloudFormat::Las
            },
            version: Some(format!("{}.{}", header.version.0, header.version.1)),
            point_format: Some(header.format.id),
            point_count: Some(header.point_count),
            legacy_point_count: Some(header.legacy_point_count),
            bounds: Some(Bounds3 {
                min: header.min,
                max: header.max,
            }),
            scale: Some(header.scale),
            offset: Some(header.offset),
            crs,
            gps_time_type,
            extra_fields: extras.iter().map(|f| f.name.clone()).collect(),
            generating_software: Some(header.generating_software.clone()).filter(|s| !s.is_empty()),
            system_identifier: Some(header.system_identifier.clone()).filter(|s| !s.is_empty()),
            is_copc,
        };
        let decoder = RecordDecoder {
            layout: header.format,
            record_len: header.record_length,
            scale: header.scale,
            offset: header.offset,
            extras,
        };

        let backend = if header.point_count == 0 {
            Backend::Empty
        } else if header.compressed {
            Backend::Laz(Box::new(LazReader::open(path, &map, &header)?))
        } else {
            header.check_uncompressed_size(path, file_size)?;
            Backend::Las {
                map: map.clone(),
                data_start: header.offset_to_point_data as usize,
                released: 0,
            }
        };
        map.release_all();
        Ok(LasSource {
            info,
            decoder,
            count: header.point_count,
            next: 0,
            backend,
            failure: None,
            geometry_only: false,
            last_start: 0,
            map,
            header,
        })
    }

    fn path(&self) -> &Path {
        &self.info.path
    }

    /// The raw record layout, header flags and VLRs of the file, for a
    /// writer that copies its records (see [`LasSource::read_raw_chunk`]).
    pub fn raw_layout(&self) -> RawLayout {
        let bytes: &[u8] = self.map.as_ref();
        let vlrs = self
            .header
            .vlrs
            .iter()
            .filter(|v| {
                !(v.user_id == "laszip encoded" && v.record_id == 22204) && v.user_id != "copc"
            })
            .map(|v| RawVlr {
                user_id: v.user_id.clone(),
                record_id: v.record_id,
                description: v.description(bytes),
                data: bytes.get(v.data.clone()).unwrap_or_default().to_vec(),
                extended: v.extended,
            })
            .collect();
        RawLayout {
            version: self.header.version,
            point_format: self.header.format.id,
            record_len: self.header.record_length,
            base_len: self.header.format.base_len,
            scale: self.header.scale,
            offset: self.header.offset,
            global_encoding: self.header.global_encoding,
            vlrs,
        }
    }

    /// From now on a LAZ chunk that fails to decode is skipped (and listed
    /// in [`LasSource::lost_chunks`]) instead of ending the data: the next
    /// chunk of the chunk table decodes on its own. A read never spans a
    /// skipped chunk: its records are consecutive points from
    /// [`LasSource::last_start`]. Without a chunk table (the chunks found
    /// one after the other) a failure still ends the data, as it does for
    /// LAS.
    pub fn skip_bad_chunks(&mut self) {
        if let Backend::Laz(laz) = &mut self.backend {
            laz.skip_bad = true;
        }
    }

    /// The chunks skipped so far ([`LasSource::skip_bad_chunks`]).
    pub fn lost_chunks(&self) -> &[LostChunk] {
        match &self.backend {
            Backend::Laz(laz) => &laz.lost,
            _ => &[],
        }
    }

    /// Index of the first point of the last read: the points it returned
    /// are this one and those after it.
    pub fn last_start(&self) -> u64 {
        self.last_start
    }

    /// Clears `out` and appends the raw bytes of up to `max` next point
    /// records (`raw_layout().record_len` bytes each, exactly as stored,
    /// decompressed for LAZ); returns how many. 0 means the end of the data.
    /// Shares its position with [`PointSource::read_chunk`].
    pub fn read_raw_chunk(&mut self, max: usize, out: &mut Vec<u8>) -> Result<usize> {
        out.clear();
        self.check_whole_records()?;
        self.read_sticky(max, |s, want| {
            let len = s.decoder.record_len;
            read_records(&mut s.backend, len, s.next, s.count, want, |rec, _| {
                out.extend_from_slice(rec);
                Ok(())
            })
            .inspect_err(|_| out.clear())
        })
    }

    /// [`PointSource::read_chunk`] that also leaves in `raw` the raw bytes
    /// of the same records (as [`LasSource::read_raw_chunk`] gives them), in
    /// one pass over the decoded data: for a caller that writes some of the
    /// records out again without decoding the file a second time.
    pub fn read_chunk_raw(
        &mut self,
        max: usize,
        out: &mut PointColumns,
        raw: &mut Vec<u8>,
    ) -> Result<usize> {
        self.read_raw_with(max, out, raw, false)
    }

    /// [`LasSource::read_chunk_raw`] that decodes only `x`, `y`, `z`,
    /// `gps_time` and `index` (the other columns stay empty): for a caller
    /// that routes the points by position and time and keeps their raw
    /// records for everything else.
    pub fn read_geometry_raw(
        &mut self,
        max: usize,
        out: &mut PointColumns,
        raw: &mut Vec<u8>,
    ) -> Result<usize> {
        self.read_raw_with(max, out, raw, true)
    }

    fn read_raw_with(
        &mut self,
        max: usize,
        out: &mut PointColumns,
        raw: &mut Vec<u8>,
        geometry_only: bool,
    ) -> Result<usize> {
        out.clear();
        raw.clear();
        self.check_whole_records()?;
        self.decoder.prepare(out);
        self.read_sticky(max, |s, want| {
            let decoder = &s.decoder;
            read_records(
                &mut s.backend,
                decoder.record_len,
                s.next,
                s.count,
                want,
                |records, at| {
                    raw.extend_from_slice(records);
                    guarded(|| {
                        if geometry_only {
                            decoder.decode_geometry(records, at, out)
                        } else {
                            decoder.decode(records, at, out)
                        }
                    })
                    .map_err(|p| format!("decoding points from {at} failed unexpectedly ({p})"))
                },
            )
            .inspect_err(|_| {
                out.clear();
                raw.clear();
            })
        })
    }

    /// Raw records hold every field: none can be read once only the
    /// geometry is decoded.
    fn check_whole_records(&self) -> Result<()> {
        if self.geometry_only {
            return Err(Error::Internal(format!(
                "{}: raw records asked for after geometry_only",
                self.path().display()
            )));
        }
        Ok(())
    }

    /// Bytes per point record of the file.
    pub fn record_len(&self) -> usize {
        self.decoder.record_len
    }

    /// Reads up to `min(max, points left)` points with `read` (which
    /// returns how many it read, fewer only when the data breaks after them,
    /// and leaves its output empty when it fails) and advances past them;
    /// returns how many. A failure is sticky: it is returned again by every
    /// later read.
    fn read_sticky(
        &mut self,
        max: usize,
        read: impl FnOnce(&mut Self, usize) -> Result<usize, String>,
    ) -> Result<usize> {
        if let Some(f) = &self.failure {
            return Err(bad(self.path(), f.clone()));
        }
        let want = (max as u64).min(self.count - self.next) as usize;
        if want == 0 {
            return Ok(0);
        }
        match read(self, want) {
            Ok(got) => {
                let skipped = match &mut self.backend {
                    Backend::Laz(laz) => std::mem::take(&mut laz.skipped),
                    _ => 0,
                };
                self.last_start = self.next + skipped;
                self.next += skipped + got as u64;
                Ok(got)
            }
            Err(what) => {
                self.failure = Some(what.clone());
                Err(bad(self.path(), what))
            }
        }
    }

    /// Reads the next `want` points (all of which exist per the header), or
    /// those before a break in the data; returns how many.
    fn read_points(&mut self, want: usize, out: &mut PointColumns) -> Result<usize, String> {
        let decoder = &self.decoder;
        read_records(
            &mut self.backend,
            decoder.record_len,
            self.next,
            self.count,
            want,
            |records, at| {
                guarded(|| {
                    if self.geometry_only {
                        decoder.decode_geometry(records, at, out)
                    } else {
                        decoder.decode(records, at, out)
                    }
                })
                .map_err(|p| format!("decoding points from {at} failed unexpectedly ({p})"))
            },
        )
    }
}

/// Hands the raw records of points `first .. first + want` (all of which
/// exist per the header) to `emit`, in one or more runs, each with the index
/// of its first point; returns how many. Fewer than `want` means that the
/// LAZ data breaks after them: the next call returns the error.
fn read_records(
    backend: &mut Backend,
    len: usize,
    first: u64,
    count: u64,
    want: usize,
    mut emit: impl FnMut(&[u8], u64) -> Result<(), String>,
) -> Result<usize, String> {
    match backend {
        Backend::Empty => Ok(0),
        Backend::Las {
            map,
            data_start,
            released,
        } => {
            let start = usize::try_from(first)
                .ok()
                .and_then(|f| f.checked_mul(len))
                .and_then(|b| b.checked_add(*data_start));
            let records = start
                .and_then(|s| Some(s..s.checked_add(want.checked_mul(len)?)?))
                .and_then(|r| map.as_ref().get(r));
            let records = records.ok_or_else(|| {
                format!("points {first} and on lie outside the file, which was checked when it was opened; was it changed since?")
            })?;
            emit(records, first)?;
            // The records are decoded (or copied): their pages can go.
            let end = start.unwrap_or(0) + records.len();
            map.release(released, end);
            Ok(want)
        }
        Backend::Laz(laz) => {
            // Points skipped in this call before its first record: a chunk
            // skipped at the end of the last call, then any skipped here.
            let mut skipped = std::mem::take(&mut laz.pending_skip);
            let mut done = 0usize;
            while done < want {
                // Points of the file still to come after those handed out.
                let left = count.saturating_sub(first + skipped + done as u64);
                if left == 0 {
                    break;
                }
                if laz.pos >= laz.buf.len() {
                    if let Some(broke) = laz.broken.take() {
                        // The points before the break have been handed out.
                        if done > 0 {
                            laz.broken = Some(broke);
                            break;
                        }
                        return Err(broke);
                    }
                    // The buffer never grows beyond one batch (one chunk
                    // with a chunk table), however many points are asked for.
                    let n = (laz.batch as u64).min(left) as usize;
                    let at = first + skipped + done as u64;
                    if let Err((e, chunk)) = laz.refill(n, len, at, count) {
                        // Nothing of the failed refill is handed out.
                        laz.buf.clear();
                        laz.pos = 0;
                        match chunk {
                            Some(points) if laz.skip_bad => {
                                laz.lost.push(LostChunk {
                                    first: at,
                                    points,
                                    reason: e,
                                });
                                // A call's records are consecutive points:
                                // the skip starts the next call.
                                if done > 0 {
                                    laz.pending_skip = points;
                                    break;
                                }
                                skipped += points;
                                continue;
                            }
                            // A chunk that fails to decode: the points
                            // handed out before it in this call are good
                            // (whole chunks), so they are kept and the
                            // error is the next call's, as for a break
                            // found mid-batch.
                            _ if done > 0 => {
                                laz.broken = Some(e);
                                break;
                            }
                            _ => return Err(e),
                        }
                    }
                }
                let avail = (laz.buf.len() - laz.pos) / len.max(1);
                let take = avail.min(want - done);
                let end = laz.pos + take * len;
                let records = laz.buf.get(laz.pos..end).unwrap_or_default();
                emit(records, first + skipped + done as u64)?;
                laz.pos = end;
                done += take;
            }
            laz.skipped = skipped;
            Ok(done)
        }
    }
}

impl LazReader {
    /// Sets up decompression after checking the LASzip VLR and chunk table.
    fn open(path: &Path, map: &SharedMap, header: &LasHeader) -> Result<Self> {
        let bytes: &[u8] = map.as_ref();
        let vlr = header.find_vlr("laszip encoded", 22204).ok_or_else(|| {
            bad(
                path,
                "the point format is marked compressed (LAZ) but the file has no LASzip VLR",
            )
        })?;
        let vlr_bytes = bytes.get(vlr.data.clone()).unwrap_or_default();
        let laz_vlr = guarded(|| laz::LazVlr::from_buffer(vlr_bytes))
            .map_err(|p| {
                bad(
                    path,
                    format!("its LASzip VLR could not be read (laz crate panic: {p})"),
                )
            })?
            .map_err(|e| bad(path, format!("its LASzip VLR could not be read: {e}")))?;
        let coder = u32::from(vlr_bytes.get(2).copied().unwrap_or(0))
            | u32::from(vlr_bytes.get(3).copied().unwrap_or(0)) << 8;
        if coder != 0 {
            return Err(bad(
                path,
                format!("its LASzip VLR names coder {coder}, but the only LAZ coder is the arithmetic coder (0)"),
            ));
        }
        let items_size: u64 = laz_vlr.items().iter().map(|i| u64::from(i.size())).sum();
        let record_len = header.record_length as u64;
        if items_size != record_len {
            return Err(bad(
                path,
                format!("its LASzip VLR describes {items_size}-byte points but the header says {record_len} bytes"),
            ));
        }
        let compressor = u32::from(vlr_bytes.first().copied().unwrap_or(0))
            | u32::from(vlr_bytes.get(1).copied().unwrap_or(0)) << 8;
        match compressor {
            2 | 3 => {}
            1 => {
                return Err(bad(
                    path,
                    "it uses the old LASzip \"pointwise\" compressor without chunks, which this reader \
                     does not support; re-compress it with a current laszip or las2las",
                ))
            }
            c => {
                return Err(bad(
                    path,
                    format!("its LASzip VLR names compressor type {c}, which is not a chunked LAZ compressor"),
                ))
            }
        }
        let variable = laz_vlr.uses_variable_size_chunks();
        let count = header.point_count;
        let data_start = header.offset_to_point_data;
        if !variable && u64::from(laz_vlr.chunk_size()) * record_len > MAX_CHUNK_BYTES {
            return Err(bad(
                path,
                format!(
                    "its LASzip VLR says chunks of {} points, more than this reader accepts ({} MiB decoded per chunk)",
                    laz_vlr.chunk_size(),
                    MAX_CHUNK_BYTES >> 20
                ),
            ));
        }

        let threads = rayon::current_num_threads().max(1);

        match check_chunk_table(
            bytes,
            data_start,
            variable,
            laz_vlr.chunk_size(),
            record_len,
        ) {
            Ok(table) => {
                let total: u64 = table.iter().map(|e| e.point_count).sum();
                if total < count {
                    let how = if variable {
                        format!("its chunk table holds {total} points")
                    } else {
                        format!(
                            "its chunk table lists {} chunks of {} points, at most {total} points",
                            table.len(),
                            laz_vlr.chunk_size()
                        )
                    };
                    return Err(bad(
                        path,
                        format!("header says {count} points but {how}: the file is truncated or its header is wrong"),
                    ));
                }
                // Chunks beyond those the header's count needs hold points
                // it does not count (a fixed-size table lists whole chunks).
                let needed = if variable {
                    total
                } else {
                    let per = u64::from(laz_vlr.chunk_size()).max(1);
                    (table.len() as u64).saturating_sub(1).saturating_mul(per)
                };
                if (variable && total > count) || (!variable && needed >= count) {
                    let how = if variable {
                        format!("its chunk table holds {total} points")
                    } else {
                        format!(
                            "its chunk table lists {} chunks of {} points, at least {} points",
                            table.len(),
                            laz_vlr.chunk_size(),
                            needed + 1
                        )
                    };
                    return Err(bad(
                        path,
                        format!("header says {count} points but {how}, more than the header counts: its header is wrong (the extra points would be left out)"),
                    ));
                }
                let mut start = data_start.saturating_add(8);
                let chunks = table.iter().map(|e| {
                    let at = start;
                    start = start.saturating_add(e.byte_count);
                    (at, Some(e.byte_count))
                });
                let mut released = 0;
                check_layer_sizes(bytes, laz_vlr.items(), record_len, count, chunks, |at| {
                    map.release(&mut released, usize::try_from(at).unwrap_or(usize::MAX))
                })
                .map_err(|what| bad(path, what))?;
                let jobs = jobs_of(&table, data_start.saturating_add(8), count);
                let pipeline = ChunkPipeline::new(
                    map.clone(),
                    laz_vlr,
                    header.record_length,
                    jobs,
                    2 * threads + 2,
                    MAX_BATCH_BYTES,
                );
                Ok(LazReader {
                    decompressor: Decompressor::Pipelined(pipeline),
                    buf: Vec::new(),
                    pos: 0,
                    batch: 0,
                    no_table: None,
                    broken: None,
                    skip_bad: false,
                    lost: Vec::new(),
                    pending_skip: 0,
                    skipped: 0,
                    map: map.clone(),
                    released: 0,
                })
            }
            Err(why) => {
                // Fixed-size chunks (and layered chunks, which store their
                // point counts) can be decoded without the table.
                if variable && compressor != 3 {
                    return Err(bad(
                        path,
                        format!("{why}, and its variable-size chunks cannot be decoded without it (is the file truncated?)"),
                    ));
                }
                // Without a table the chunks are found one after the other.
                let walk = std::iter::repeat((0u64, None));
                let mut released = 0;
                check_layer_sizes(
                    bytes,
                    laz_vlr.items(),
                    record_len,
                    count,
                    std::iter::once((data_start.saturating_add(8), None)).chain(walk),
                    |at| map.release(&mut released, usize::try_from(at).unwrap_or(usize::MAX)),
                )
                .map_err(|what| bad(path, format!("{why}, and {what}")))?;
                let mut cursor = Cursor::new(map.clone());
                cursor.set_position(data_start);
                let src = Unseekable(cursor);
                let vlr_copy = laz_vlr.clone();
                let dec = guarded(move || laz::LasZipDecompressor::new(src, vlr_copy))
                    .map_err(|p| bad(path, format!("{why}, and the LAZ decompressor could not start without it (laz crate panic: {p})")))?
                    .map_err(|e| bad(path, format!("{why}, and the LAZ decompressor could not start without it: {e}")))?;
                Ok(LazReader {
                    decompressor: Decompressor::Sequential(dec),
                    buf: Vec::new(),
                    pos: 0,
                    batch: (MAX_BATCH_BYTES / header.record_length.max(1)).clamp(1, 65_536),
                    no_table: Some(why),
                    broken: None,
                    skip_bad: false,
                    lost: Vec::new(),
                    pending_skip: 0,
                    skipped: 0,
                    map: map.clone(),
                    released: 0,
                })
            }
        }
    }

    /// Decodes the next points (starting at point `first`) into `buf`: the
    /// next chunk with a chunk table, else the next `n` points.
    fn refill(
        &mut self,
        n: usize,
        record_len: usize,
        first: u64,
        count: u64,
    ) -> Result<(), RefillError> {
        self.pos = 0;
        let result = match &mut self.decompressor {
            Decompressor::Pipelined(p) => {
                // The records of the chunk before are all handed out.
                p.recycle(std::mem::take(&mut self.buf));
                match p.take() {
                    None => Err((
                        format!(
                            "the LAZ chunks end before point {first} of the {count} the header announces"
                        ),
                        None,
                    )),
                    Some((job, (buf, Ok(())))) => {
                        self.buf = buf;
                        debug_assert_eq!(self.buf.len() as u64, job.points * record_len as u64);
                        Ok(())
                    }
                    Some((job, (buf, Err(fail)))) => {
                        p.recycle(buf);
                        let last = first + job.points.max(1) - 1;
                        let msg = match fail {
                            ChunkFailure::Failed(e) => format!(
                                "LAZ decoding failed in points {first} to {last} (of {count} the header announces): \
                                 the compressed data is truncated or corrupt ({e})"
                            ),
                            ChunkFailure::Crashed(p) => format!(
                                "the LAZ decoder crashed in points {first} to {last} (of {count} the header announces): \
                                 the compressed data is corrupt (laz crate panic: {p})"
                            ),
                        };
                        Err((msg, Some(job.points)))
                    }
                }
            }
            Decompressor::Sequential(dec) => {
                let bytes = n
                    .checked_mul(record_len)
                    .ok_or(("read request too large".to_string(), None))?;
                // Not cleared first: the decompression below writes every
                // byte of every record it returns (whole records, no field
                // selection), so zeroing the batch again each time was
                // wasted; only a longer buffer gets new (zeroed) bytes.
                self.buf.resize(bytes, 0);
                let buf = &mut self.buf;
                let step = record_len.max(1);
                let mut at = first;
                let result = guarded(|| -> std::io::Result<()> {
                    for rec in buf.chunks_exact_mut(step) {
                        dec.decompress_one(rec)?;
                        at += 1;
                    }
                    Ok(())
                });
                let why = self.no_table.as_deref().unwrap_or("no chunk table");
                match result {
                    Ok(Ok(())) => Ok(()),
                    Ok(Err(e)) => {
                        let msg = format!(
                            "LAZ decoding stopped at point {at} of the {count} the header announces: \
                             the file is truncated or corrupt ({e}; decoded without the chunk table because {why})"
                        );
                        // The records decoded before the break are good
                        // (each is decoded whole or not at all): keep them
                        // and report the break on the next refill.
                        let good = usize::try_from(at - first).unwrap_or(0);
                        if good > 0 {
                            self.buf.truncate(good * step);
                            self.broken = Some(msg);
                            Ok(())
                        } else {
                            Err((msg, None))
                        }
                    }
                    Err(p) => Err((
                        format!(
                            "the LAZ decoder crashed at point {at} of the {count} the header announces: \
                             the compressed data is corrupt (laz crate panic: {p}; decoded without the chunk table because {why})"
                        ),
                        None,
                    )),
                }
            }
        };
        // No decoding still reads the bytes before this: the pipeline's first
        // chunk not yet taken, or the sequential decompressor's position.
        // Those pages can go.
        let read_to = match &mut self.decompressor {
            Decompressor::Pipelined(p) => p.read_to(),
            Decompressor::Sequential(dec) => {
                usize::try_from(dec.get_mut().0.position()).unwrap_or(usize::MAX)
            }
        };
        self.map.release(&mut self.released, read_to);
        result
    }
}

/// Finds, bounds-checks and reads the chunk table of LAZ data starting at
/// `data_start`, so that the decompressor never sees counts that would make
/// it allocate beyond the file. For fixed-size chunks the point counts are
/// the chunk size. Errors say why the table cannot be used.
fn check_chunk_table(
    bytes: &[u8],
    data_start: u64,
    variable: bool,
    chunk_size: u32,
    record_len: u64,
) -> Result<Vec<laz::laszip::ChunkTableEntry>, String> {
    let file_size = bytes.len() as u64;
    let at = |o: u64| usize::try_from(o).ok();
    let first = at(data_start)
        .and_then(|o| u64_at(bytes, o))
        .ok_or("the file ends before its LAZ point data starts")? as i64;
    let table = if first > data_start as i64 {
        first as u64
    } else {
        // Writers that could not seek back store the offset at the end.
        let last = u64_at(bytes, bytes.len().saturating_sub(8)).unwrap_or(0) as i64;
        if last <= data_start as i64 {
            return Err("its LAZ chunk table offset is not set".to_string());
        }
        last as u64
    };
    if table.saturating_add(8) > file_size {
        return Err(format!(
            "its LAZ chunk table should be at byte {table} but the file has only {file_size} bytes"
        ));
    }
    let chunks = at(table + 4).and_then(|o| u32_at(bytes, o)).unwrap_or(0);
    let data_bytes = table.saturating_sub(data_start + 8);
    if u64::from(chunks) > data_bytes / MIN_CHUNK_BYTES + 1 {
        return Err(format!(
            "its LAZ chunk table claims {chunks} chunks in {data_bytes} bytes of compressed data, which cannot be"
        ));
    }
    let tail = at(table).and_then(|o| bytes.get(o..)).unwrap_or_default();
    let mut cursor = Cursor::new(tail);
    let mut entries = guarded(|| laz::laszip::ChunkTable::read(&mut cursor, variable))
        .map_err(|p| format!("its LAZ chunk table is corrupt (laz crate panic: {p})"))?
        .map_err(|e| format!("its LAZ chunk table could not be read ({e})"))?
        .as_ref()
        .to_vec();
    let mut sum_bytes = 0u64;
    for (k, e) in entries.iter_mut().enumerate() {
        sum_bytes = sum_bytes.saturating_add(e.byte_count);
        if e.byte_count == 0 && (!variable || e.point_count > 0) {
            return Err(format!("its LAZ chunk table gives chunk {k} no bytes"));
        }
        if !variable {
            e.point_count = u64::from(chunk_size);
        } else if e.point_count.saturating_mul(record_len) > MAX_CHUNK_BYTES {
            return Err(format!(
                "its LAZ chunk {k} claims {} points, more than this reader accepts ({} MiB decoded per chunk)",
                e.point_count,
                MAX_CHUNK_BYTES >> 20
            ));
        }
    }
    if sum_bytes > data_bytes {
        return Err(format!(
            "its LAZ chunk table lists {sum_bytes} bytes of chunks but only {data_bytes} bytes lie before the table"
        ));
    }
    Ok(entries)
}

/// Layers of an item in a layered LAZ chunk (LAS 1.4 point formats 6–10,
/// item versions 3 and 4), None for items the layered decoder refuses.
fn layer_count(item: &laz::LazItem) -> Option<u64> {
    use laz::LazItemType as T;
    match item.item_type() {
        // x/y and returns, z, classification, flags, intensity, scan
        // angle, user data, point source, GPS time.
        T::Point14 => Some(9),
        T::RGB14 | T::WavePacket14 => Some(1),
        T::RGBNIR14 => Some(2),
        T::Byte14(n) => Some(u64::from(n)),
        _ => None,
    }
}

/// Checks the layer sizes stored at the start of layered LAZ chunks
/// against the bytes the chunks hold, before the decoder sees them: the
/// `laz` crate reserves a layer's stated size (up to 4 GiB each) before
/// reading it, so a corrupt size made a 4 KiB file allocate 3 GB (found by
/// fuzzing). `chunks` gives each chunk's start and byte count; a start of
/// 0 means "right after the previous chunk" and a count of None "up to the
/// end of the file" (no chunk table). Without a table, chunks are checked
/// until `count` points are covered or the data runs out (the decoder
/// reports that).
/// Pointwise (pre-1.4) chunks have no layers and pass.
///
/// `passed(start)` is called before each chunk is looked at, with its
/// first byte: the pages before it may be given back. Each look faults in
/// the kernel's fault-around window (64 KiB) around the chunk's start; kept
/// until the end of the walk, those windows made the resident size of a
/// large file's opening its whole chunk count times 64 KiB (650 MB for the
/// 10,000 chunks of a 3 GB file), higher than the whole diagnosis after it.
fn check_layer_sizes(
    bytes: &[u8],
    items: &[laz::LazItem],
    record_len: u64,
    count: u64,
    chunks: impl Iterator<Item = (u64, Option<u64>)>,
    mut passed: impl FnMut(u64),
) -> Result<(), String> {
    if !items.first().is_some_and(|i| matches!(i.version(), 3 | 4)) {
        return Ok(());
    }
    let Some(layers) = items.iter().map(layer_count).sum::<Option<u64>>() else {
        return Ok(());
    };
    let file_size = bytes.len() as u64;
    // The first point (stored raw), the chunk's point count, the sizes.
    let head = record_len + 4 + 4 * layers;
    let mut covered = 0u64;
    let mut next = 0u64;
    for (k, (start, len)) in chunks.enumerate() {
        let start = if start == 0 { next } else { start };
        passed(start);
        let walking = len.is_none();
        if (walking && covered >= count) || start.saturating_add(head) > file_size {
            break;
        }
        let at = |o: u64| usize::try_from(o).ok();
        let points = at(start + record_len)
            .and_then(|o| u32_at(bytes, o))
            .unwrap_or(0);
        let mut sum = 0u64;
        for l in 0..layers {
            let size = at(start + record_len + 4 + 4 * l)
                .and_then(|o| u32_at(bytes, o))
                .unwrap_or(0);
            sum += u64::from(size);
        }
        let room = len.unwrap_or(file_size - start).saturating_sub(head);
        if sum > room
            && walking
            && sum <= truncated_chunk_bound(points, count - covered, record_len)
        {
            // The file ends inside this chunk, whose sizes are those of a
            // real chunk: a truncated file, not a corrupt one. The decoder
            // reads up to the break and reports it (so `--keep-going` can
            // use the points before it).
            break;
        }
        if sum > room {
            return Err(format!(
                "its LAZ chunk {k} (from byte {start}) gives its layers {sum} bytes but holds only {room} bytes after its layer table: the compressed data is corrupt"
            ));
        }
        if walking && points == 0 {
            break;
        }
        covered = covered.saturating_add(u64::from(points));
        next = start + head + sum;
    }
    Ok(())
}

/// The most bytes the layers of a real chunk of `points` points (at most
/// `left`, what the header still counts) of `record_len`-byte records can
/// take: LAZ never compresses to more than twice the raw records, plus a
/// little for the coder; never above 256 MiB, so that the decoder's
/// reservations stay bounded whatever the header says.
fn truncated_chunk_bound(points: u32, left: u64, record_len: u64) -> u64 {
    let raw = u64::from(points).min(left).saturating_mul(record_len);
    raw.saturating_mul(2).saturating_add(1 << 16).min(256 << 20)
}

impl PointSource for LasSource {
    fn info(&self) -> &CloudInfo {
        &self.info
    }

    fn read_chunk(&mut self, max: usize, out: &mut PointColumns) -> Result<usize> {
        out.clear();
        self.decoder.prepare(out);
        self.read_sticky(max, |s, want| {
            s.read_points(want, out).inspect_err(|_| out.clear())
        })
    }

    fn skip_bad_chunks(&mut self) {
        LasSource::skip_bad_chunks(self);
    }

    fn geometry_only(&mut self) {
        self.geometry_only = true;
        if let Backend::Laz(laz) = &mut self.backend {
            if let Decompressor::Pipelined(p) = &mut laz.decompressor {
                p.decode_geometry_only();
            }
        }
    }

    fn lost_chunks(&self) -> Vec<LostChunk> {
        LasSource::lost_chunks(self).to_vec()
    }
}

/// Inputs the fuzz target `las` found (fuzz/regressions/las/), each checked
/// through `LasSource::open`, the path every command opens a LAS/LAZ file
/// with.
#[cfg(test)]
mod fuzz_regressions {
    use super::*;

    /// Writes `bytes` to a file named `name` and opens it.
    fn open_bytes(
        name: &str,
        bytes: &[u8],
    ) -> (tempfile::TempDir, std::path::PathBuf, Result<LasSource>) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(name);
        std::fs::write(&path, bytes).unwrap();
        let r = LasSource::open(&path);
        (dir, path, r)
    }

    /// An EVLR user id holding a newline (and other control bytes) was
    /// printed raw, which split the one-line error over two lines.
    #[test]
    fn evlr_user_id_is_quoted_and_escaped_in_the_error() {
        let bytes = include_bytes!("../../fuzz/regressions/las/evlr-user-id-newline.las");
        let (_dir, path, r) = open_bytes("evlr.las", bytes);
        let e = r.err().expect("the EVLR runs past the end of the file");
        let msg = e.to_string();
        assert_eq!(e.exit_code(), 2);
        assert!(!msg.contains('\n'), "{msg:?}");
        assert!(msg.starts_with(&path.display().to_string()), "{msg}");
        assert!(msg.contains("EVLR 0 (user \"?\\n"), "{msg}");
        assert!(
            msg.contains("runs past the end of the file (4336 bytes)"),
            "{msg}"
        );
    }

    /// A 4 KiB LAZ 1.4 file (point format 7, layered chunks) whose first
    /// chunk claims layers of gigabytes: the decoder reserved them all
    /// before reading (3 GB resident, 7 s). Now refused at open.
    #[test]
    fn corrupt_layer_sizes_are_refused_before_decoding() {
        let bytes = include_bytes!("../../fuzz/regressions/las/layer-sizes-3gb.laz");
        let (_dir, path, r) = open_bytes("layers.laz", bytes);
        let e = r.err().expect("the layer sizes exceed the chunk");
        let msg = e.to_string();
        assert_eq!(e.exit_code(), 2);
        assert!(msg.starts_with(&path.display().to_string()), "{msg}");
        assert!(
            msg.contains("its LAZ chunk 0 (from byte 1744) gives its layers"),
            "{msg}"
        );
        assert!(msg.contains("the compressed data is corrupt"), "{msg}");
    }

    /// Reads `bytes` (a file that opens) until the read fails, and checks
    /// that the failure is a bad-input error naming the file, on one line,
    /// that says the GPS times are corrupt, and that it is sticky.
    fn fails_with_corrupt_gps_times(name: &str, bytes: &[u8]) {
        let (_dir, path, r) = open_bytes(name, bytes);
        let mut src = r.expect("the header and VLRs are readable");
        let count = src.info().point_count.unwrap();
        let mut cols = PointColumns::default();
        let mut read = 0u64;
        let e = loop {
            match src.read_chunk(4096, &mut cols) {
                Ok(0) => panic!("read all {read} of {count} points without an error"),
                Ok(n) => read += n as u64,
                Err(e) => break e,
            }
        };
        let msg = e.to_string();
        assert_eq!(e.exit_code(), 2, "{msg}");
        assert!(!msg.contains('\n'), "{msg:?}");
        assert!(msg.starts_with(&path.display().to_string()), "{msg}");
        assert!(
            msg.contains("corrupt GPS time data: more than 4 time sequence switches for one point"),
            "{msg}"
        );
        assert!(src.read_chunk(4096, &mut cols).is_err(), "not sticky");
    }

    /// A 1,206-byte LAZ 1.2 file (point format 3, no usable chunk table)
    /// whose compressed GPS times decode as one switch of time sequence
    /// after another: the `laz` decoder (item version 2) recursed without
    /// bound and the process died of a stack overflow (SIGSEGV). With the
    /// patched `laz` (vendor/laz/UMBRAL-PATCH.md) the read fails with a
    /// bad-input error.
    #[test]
    fn runaway_gps_time_switches_are_an_error_not_a_stack_overflow() {
        fails_with_corrupt_gps_times(
            "gps.laz",
            include_bytes!("../../fuzz/regressions/las/gps-time-switch-recursion.laz"),
        );
    }

    /// The same in the layered decoder of LAS 1.4 point formats (an
    /// 8,948-byte file), which ran on a rayon worker of the parallel
    /// decompressor.
    #[test]
    fn runaway_layered_gps_time_switches_are_an_error_not_a_stack_overflow() {
        fails_with_corrupt_gps_times(
            "gps14.laz",
            include_bytes!("../../fuzz/regressions/las/gps-time-switch-recursion-14.laz"),
        );
    }

    /// The layer check passes good layered files and pointwise ones.
    #[test]
    fn layer_check_passes_good_chunks() {
        let data = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/compat");
        for f in [
            "laspy/tests/data/1_4_w_evlr.laz",
            "laz-rs/tests/data/point10.laz",
            "las-rs/tests/data/autzen.copc.laz",
            "las-rs/tests/data/autzen.laz",
        ] {
            let path = data.join(f);
            let mut src = LasSource::open(&path).unwrap_or_else(|e| panic!("{f}: {e}"));
            let mut cols = PointColumns::default();
            let mut n = 0;
            loop {
                let k = src
                    .read_chunk(10_000, &mut cols)
                    .unwrap_or_else(|e| panic!("{f}: {e}"));
                if k == 0 {
                    break;
                }
                n += k as u64;
            }
            assert_eq!(Some(n), src.info().point_count, "{f}");
        }
    }
}
