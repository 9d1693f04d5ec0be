//! The run journal: per-stretch results committed to disk as the engine's
//! sink receives them, so that `umbral diagnose --resume` after a crash, a
//! `kill -9` or a power cut skips the stretches already diagnosed.
//!
//! Layout, in the output directory:
//!
//! ```text
//! OUT/.umbral-journal/header.json    identity of the run (written atomically, once)
//! OUT/.umbral-journal/stretches.bin  one record per committed stretch, appended
//! ```
//!
//! `header.json` holds the [`RunIdentity`]: each input's absolute path, size,
//! modification time and a hash of its first and last 64 KiB (the LAS header,
//! VLRs and, for LAZ, the chunk table), the same for the trajectory (whose
//! whole content is hashed), hashes of the effective configuration and
//! profile, the method and the flags that change results. A resume whose
//! identity differs is refused, naming what differs.
//!
//! `stretches.bin` is append-only. Each record is
//!
//! ```text
//! "UJR1" | payload length (u32 LE) | FNV-1a 64 of the payload (u64 LE) | payload
//! payload = CBOR length (u32 LE) | CBOR of the StretchResult and its steps' point ids
//!         | labels: (point id u64 LE, label u8) per labelled owned point
//! ```
//!
//! and is fsynced before the next stretch is committed. A record cut short
//! by a crash (or whose checksum does not match) ends the journal: it and
//! anything after it are ignored and truncated away when the run resumes.
//! CBOR keeps every f64 bit-exact (NaN included), so a resumed run writes
//! byte-identical outputs.
//!
//! The hashes are FNV-1a 64: they detect a changed file or setting, they are
//! not a defence against someone forging a collision.

#![deny(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing)]

use crate::error::{Error, Result};
use crate::model::StretchResult;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fs::{File, OpenOptions};
use std::io::{BufReader, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

/// Name of the journal directory inside the output directory.
pub const DIR_NAME: &str = ".umbral-journal";
/// The identity file.
pub const HEADER_FILE: &str = "header.json";
/// The record file.
pub const RECORDS_FILE: &str = "stretches.bin";
/// Format tag of `header.json`.
pub const FORMAT: &str = "umbral-journal/1";

const MAGIC: [u8; 4] = *b"UJR1";
/// Bytes hashed at each end of an input file.
const HEAD_BYTES: u64 = 64 * 1024;
/// Largest record accepted when reading (a corrupt length field is not
/// allowed to ask for gigabytes).
const MAX_RECORD: u32 = 1 << 31;

/// FNV-1a, 64 bits.
#[derive(Debug, Clone, Copy)]
pub struct Fnv64(u64);

impl Default for Fnv64 {
    fn default() -> Self {
        Fnv64(0xcbf2_9ce4_8422_2325)
    }
}

impl Fnv64 {
    /// Adds `bytes`.
    pub fn update(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.0 ^= u64::from(*b);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }

    /// The hash so far.
    pub fn finish(&self) -> u64 {
        self.0
    }

    /// The hash of `bytes`.
    pub fn of(bytes: &[u8]) -> u64 {
        let mut h = Fnv64::default();
        h.update(bytes);
        h.finish()
    }
}

fn hex(h: u64) -> String {
    format!("{h:016x}")
}

/// What identifies one input file.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct FileIdentity {
    /// Absolute path (as given when it cannot be made absolute).
    pub path: String,
    /// Size in bytes.
    pub size: u64,
    /// Modification time, nanoseconds since the Unix epoch (None when the
    /// file system does not tell).
    pub mtime_ns: Option<u64>,
    /// FNV-1a 64 (hex) of the hashed bytes.
    pub hash: String,
}

impl FileIdentity {
    /// Size, mtime and the hash of the first and last 64 KiB of `path`
    /// (`whole`: of all of it).
    pub fn of(path: &Path, whole: bool) -> Result<Self> {
        let meta = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
        let size = meta.len();
        let mtime_ns = meta
            .modified()
            .ok()
            .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
            .and_then(|d| u64::try_from(d.as_nanos()).ok());
        let mut f = File::open(path).map_err(|e| Error::io(path, e))?;
        let mut h = Fnv64::default();
        let mut buf = vec![0u8; 64 * 1024];
        let mut hash_range = |f: &mut File, start: u64, len: u64| -> std::io::Result<()> {
            let _ = f.seek(SeekFrom::Start(start))?;
            let mut left = len;
            while left > 0 {
                let n = (left.min(buf.len() as u64)) as usize;
                // n <= buf.len() (the min above): shrinking never fails,
                // and a shorter buffer only means more rounds.
                buf.truncate(n);
                f.read_exact(&mut buf)?;
                h.update(&buf);
                left -= n as u64;
            }
            Ok(())
        };
        let r = if whole || size <= 2 * HEAD_BYTES {
            hash_range(&mut f, 0, size)
        } else {
            hash_range(&mut f, 0, HEAD_BYTES)
                .and_then(|_| hash_range(&mut f, size - HEAD_BYTES, HEAD_BYTES))
        };
        r.map_err(|e| Error::io(path, e))?;
        let abs = std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf());
        Ok(FileIdentity {
            path: abs.display().to_string(),
            size,
            mtime_ns,
            hash: hex(h.finish()),
        })
    }
}

/// The settings that change per-stretch results.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Settings {
    /// Detector (`umbral` or `paper`).
    pub method: String,
    /// FNV-1a 64 (hex) of the effective configuration as TOML.
    pub config_hash: String,
    /// FNV-1a 64 (hex) of the effective regulation profile as TOML.
    pub profile_hash: String,
    /// `--crs`.
    pub crs: Option<String>,
    /// `--traj-columns`.
    pub traj_columns: Option<String>,
    /// `--traj-no-time`.
    pub traj_no_time: bool,
}

impl Settings {
    /// Settings from their parts (the configuration and profile as the TOML
    /// text `config.toml` and `profile.toml` would hold).
    pub fn new(
        method: &str,
        config_toml: &str,
        profile_toml: &str,
        crs: Option<&str>,
        traj_columns: Option<&str>,
        traj_no_time: bool,
    ) -> Self {
        Settings {
            method: method.to_string(),
            config_hash: hex(Fnv64::of(config_toml.as_bytes())),
            profile_hash: hex(Fnv64::of(profile_toml.as_bytes())),
            crs: crs.map(str::to_string),
            traj_columns: traj_columns.map(str::to_string),
            traj_no_time,
        }
    }
}

/// Everything that must be equal for a journal to be resumed.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct RunIdentity {
    /// [`FORMAT`].
    pub format: String,
    /// umbral's version.
    pub umbral_version: String,
    /// The inputs, in command-line order (point ids depend on it).
    pub inputs: Vec<FileIdentity>,
    /// The trajectory (its whole content hashed).
    pub trajectory: FileIdentity,
    /// The settings.
    pub settings: Settings,
    /// FNV-1a 64 (hex) of the settings as JSON: one value to compare.
    pub settings_hash: String,
    /// Number of stretches of the segmentation.
    pub stretches: usize,
}

impl RunIdentity {
    /// The identity of a run of `clouds` against `trajectory`.
    pub fn new(
        clouds: &[PathBuf],
        trajectory: &Path,
        settings: Settings,
        stretches: usize,
    ) -> Result<Self> {
        let inputs = clouds
            .iter()
            .map(|c| FileIdentity::of(c, false))
            .collect::<Result<Vec<_>>>()?;
        let trajectory = FileIdentity::of(trajectory, true)?;
        let json = serde_json::to_string(&settings)
            .map_err(|e| Error::Internal(format!("cannot hash the settings: {e}")))?;
        Ok(RunIdentity {
            format: FORMAT.to_string(),
            umbral_version: env!("CARGO_PKG_VERSION").to_string(),
            inputs,
            trajectory,
            settings_hash: hex(Fnv64::of(json.as_bytes())),
            settings,
            stretches,
        })
    }

    /// What differs between the journal's identity (`self`) and this run's
    /// (`now`), one phrase each; empty when they agree.
    pub fn differences(&self, now: &RunIdentity) -> Vec<String> {
        let mut d = Vec::new();
        if self.format != now.format {
            d.push(format!(
                "journal format {} (this umbral writes {})",
                self.format, now.format
            ));
        }
        if self.umbral_version != now.umbral_version {
            d.push(format!(
                "umbral version {} (now {})",
                self.umbral_version, now.umbral_version
            ));
        }
        if self.inputs.len() != now.inputs.len() {
            d.push(format!(
                "{} input clouds (now {})",
                self.inputs.len(),
                now.inputs.len()
            ));
        }
        for (k, (a, b)) in self.inputs.iter().zip(&now.inputs).enumerate() {
            file_differences(&format!("input {k}"), a, b, &mut d);
        }
        file_differences("trajectory", &self.trajectory, &now.trajectory, &mut d);
        let (a, b) = (&self.settings, &now.settings);
        if a.method != b.method {
            d.push(format!("method {} (now {})", a.method, b.method));
        }
        if a.config_hash != b.config_hash {
            d.push("the effective configuration (--config)".into());
        }
        if a.profile_hash != b.profile_hash {
            d.push("the regulation profile (--profile)".into());
        }
        if a.crs != b.crs {
            d.push(format!("--crs {:?} (now {:?})", a.crs, b.crs));
        }
        if a.traj_columns != b.traj_columns {
            d.push(format!(
                "--traj-columns {:?} (now {:?})",
                a.traj_columns, b.traj_columns
            ));
        }
        if a.traj_no_time != b.traj_no_time {
            d.push(format!(
                "--traj-no-time {} (now {})",
                a.traj_no_time, b.traj_no_time
            ));
        }
        if d.is_empty() && self.settings_hash != now.settings_hash {
            d.push("the settings hash".into());
        }
        if d.is_empty() && self.stretches != now.stretches {
            d.push(format!(
                "{} stretches (now {})",
                self.stretches, now.stretches
            ));
        }
        d
    }
}

fn file_differences(what: &str, a: &FileIdentity, b: &FileIdentity, d: &mut Vec<String>) {
    if a.path != b.path {
        d.push(format!("{what} was {} (now {})", a.path, b.path));
        return;
    }
    if a.size != b.size {
        d.push(format!(
            "{what} {}: size {} bytes (now {})",
            a.path, a.size, b.size
        ));
    } else if a.hash != b.hash {
        d.push(format!("{what} {}: content changed", a.path));
    } else if a.mtime_ns != b.mtime_ns {
        d.push(format!("{what} {}: modification time changed", a.path));
    }
}

/// One committed stretch as stored.
#[derive(Serialize, Deserialize)]
struct Body {
    result: StretchResult,
    /// `Step::point_ids` of `result.steps` (not part of Step's serde form).
    step_ids: Vec<Vec<u64>>,
}

/// A committed stretch: its result (labels moved out) and the labels of its
/// labelled owned points.
#[derive(Debug, Clone, PartialEq)]
pub struct Committed {
    /// The result, `labels` empty.
    pub result: StretchResult,
    /// (point id, label) of each labelled owned point, in the order the
    /// stretch gave them; empty while they are left in the journal file
    /// (`labels_at`).
    pub labelled: Vec<(u64, u8)>,
    /// Where the labelled points are in the journal file when they were
    /// not loaded with the result ([`read_records`] with `lazy`): a resumed
    /// run then holds them only while it replays their stretch.
    pub labels_at: Option<LabelsAt>,
}

/// The labelled points of a committed stretch, left in the journal file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LabelsAt {
    /// Byte offset of the first (id, label) entry in `stretches.bin`.
    pub offset: u64,
    /// Entries (9 bytes each).
    pub count: usize,
}

/// Parses (id u64 LE, label u8) entries.
fn parse_labelled(rest: &[u8]) -> Option<Vec<(u64, u8)>> {
    if !rest.len().is_multiple_of(9) {
        return None;
    }
    rest.chunks_exact(9)
        .map(|c| {
            let (id, label) = c.split_first_chunk::<8>()?;
            Some((u64::from_le_bytes(*id), *label.first()?))
        })
        .collect()
}

impl Committed {
    /// Loads the labelled points left in the journal file `path` (no-op
    /// when they are loaded already). The record's checksum was verified
    /// when the journal was read; a file changed since is an error naming
    /// it.
    pub fn load_labels(&mut self, path: &Path) -> Result<()> {
        if self.labels_at.is_some() {
            self.labelled = self.read_labels(path)?;
            self.labels_at = None;
        }
        Ok(())
    }

    /// The labelled points: those loaded already, or else read from the
    /// journal file `path` (and not kept).
    pub fn read_labels(&self, path: &Path) -> Result<Vec<(u64, u8)>> {
        let Some(at) = self.labels_at else {
            return Ok(self.labelled.clone());
        };
        let bytes = at
            .count
            .checked_mul(9)
            .ok_or_else(|| Error::bad_input(path, "a journal record's label count overflows"))?;
        let mut f = File::open(path).map_err(|e| Error::io(path, e))?;
        f.seek(SeekFrom::Start(at.offset))
            .map_err(|e| Error::io(path, e))?;
        let mut buf = vec![0u8; bytes];
        f.read_exact(&mut buf).map_err(|e| Error::io(path, e))?;
        parse_labelled(&buf).ok_or_else(|| {
            Error::bad_input(
                path,
                format!(
                    "the labels of stretch {} changed since the journal was read",
                    self.result.stretch
                ),
            )
        })
    }
}

/// Encodes one record (header and payload).
fn encode(result: &StretchResult, labelled: &[(u64, u8)]) -> Result<Vec<u8>> {
    let body = Body {
        result: StretchResult {
            labels: Vec::new(),
            ..result.clone()
        },
        step_ids: result.steps.iter().map(|s| s.point_ids.clone()).collect(),
    };
    let mut cbor = Vec::new();
    ciborium::into_writer(&body, &mut cbor)
        .map_err(|e| Error::Internal(format!("cannot encode a journal record: {e}")))?;
    let cbor_len = u32::try_from(cbor.len())
        .map_err(|_| Error::Internal("journal record too large".into()))?;
    let mut payload = Vec::with_capacity(4 + cbor.len() + 9 * labelled.len());
    payload.extend_from_slice(&cbor_len.to_le_bytes());
    payload.extend_from_slice(&cbor);
    for (id, l) in labelled {
        payload.extend_from_slice(&id.to_le_bytes());
        payload.push(*l);
    }
    frame(&payload)
}

/// A record around `payload`: magic, length, checksum, payload.
fn frame(payload: &[u8]) -> Result<Vec<u8>> {
    let len = u32::try_from(payload.len())
        .ok()
        .filter(|n| *n <= MAX_RECORD)
        .ok_or_else(|| Error::Internal("journal record too large".into()))?;
    let mut rec = Vec::with_capacity(16 + payload.len());
    rec.extend_from_slice(&MAGIC);
    rec.extend_from_slice(&len.to_le_bytes());
    rec.extend_from_slice(&Fnv64::of(payload).to_le_bytes());
    rec.extend_from_slice(payload);
    Ok(rec)
}

/// Decodes a payload whose checksum matched; None when it does not parse.
///
/// With `lazy` (the payload's byte offset in the file), the labelled
/// points are checked but left in the file ([`Committed::labels_at`]).
fn decode(payload: &[u8], lazy: Option<u64>) -> Option<Committed> {
    let n = u32::from_le_bytes(payload.get(..4)?.try_into().ok()?) as usize;
    let cbor = payload.get(4..4usize.checked_add(n)?)?;
    let rest = payload.get(4 + n..)?;
    if rest.len() % 9 != 0 {
        return None;
    }
    let body: Body = ciborium::from_reader(cbor).ok()?;
    let mut result = body.result;
    if body.step_ids.len() != result.steps.len() {
        return None;
    }
    for (s, ids) in result.steps.iter_mut().zip(body.step_ids) {
        s.point_ids = ids;
    }
    let (labelled, labels_at) = match lazy {
        // The same check as the eager parse: whole (id, label) entries.
        Some(at) if rest.len().is_multiple_of(9) => (
            Vec::new(),
            Some(LabelsAt {
                offset: at.checked_add(u64::try_from(4 + n).ok()?)?,
                count: rest.len() / 9,
            }),
        ),
        Some(_) => return None,
        None => (parse_labelled(rest)?, None),
    };
    Some(Committed {
        result,
        labelled,
        labels_at,
    })
}

/// What a journal holds when a run resumes.
#[derive(Debug, Default)]
pub struct Loaded {
    /// Committed stretches by index.
    pub committed: BTreeMap<usize, Committed>,
    /// Bytes of `stretches.bin` that hold whole, valid records.
    pub valid_len: u64,
    /// Bytes after them that were ignored (a torn or corrupt tail).
    pub ignored_bytes: u64,
}

/// Reads the records of `path` up to the first torn or corrupt one.
/// Stretches outside `0..stretches` end the journal the same way. With
/// `lazy`, the labelled points of each record are left in the file
/// ([`Committed::load_labels`]).
pub fn read_records(path: &Path, stretches: usize, lazy: bool) -> Result<Loaded> {
    let f = File::open(path).map_err(|e| Error::io(path, e))?;
    let total = f.metadata().map_err(|e| Error::io(path, e))?.len();
    let mut r = BufReader::with_capacity(1 << 20, f);
    let mut out = Loaded::default();
    let mut at = 0u64;
    loop {
        let mut head = [0u8; 16];
        if total - at < 16 || r.read_exact(&mut head).is_err() {
            break;
        }
        if head[..4] != MAGIC {
            break;
        }
        let mut b4 = [0u8; 4];
        b4.copy_from_slice(&head[4..8]);
        let len = u32::from_le_bytes(b4);
        let mut b8 = [0u8; 8];
        b8.copy_from_slice(&head[8..16]);
        let sum = u64::from_le_bytes(b8);
        if len > MAX_RECORD || u64::from(len) > total - at - 16 {
            break;
        }
        let mut payload = vec![0u8; len as usize];
        if r.read_exact(&mut payload).is_err() || Fnv64::of(&payload) != sum {
            break;
        }
        let Some(c) = decode(&payload, lazy.then_some(at + 16)) else {
            break;
        };
        if c.result.stretch >= stretches {
            break;
        }
        let _ = out.committed.entry(c.result.stretch).or_insert(c);
        at += 16 + u64::from(len);
    }
    out.valid_len = at;
    out.ignored_bytes = total - at;
    Ok(out)
}

/// Appends committed stretches to `stretches.bin`, each made durable before
/// [`JournalWriter::commit`] returns.
#[derive(Debug)]
pub struct JournalWriter {
    path: PathBuf,
    file: File,
    /// Records written by this writer.
    pub written: u64,
}

impl JournalWriter {
    /// Opens `path` for appending after its first `valid_len` bytes (the
    /// rest, a torn tail, is cut off); creates it when missing.
    pub fn open(path: &Path, valid_len: u64) -> Result<Self> {
        let file = OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(path)
            .map_err(|e| Error::io(path, e))?;
        file.set_len(valid_len).map_err(|e| Error::io(path, e))?;
        file.sync_all().map_err(|e| Error::io(path, e))?;
        let mut file = file;
        let _ = file
            .seek(SeekFrom::Start(valid_len))
            .map_err(|e| Error::io(path, e))?;
        Ok(JournalWriter {
            path: path.to_path_buf(),
            file,
            written: 0,
        })
    }

    /// Appends one stretch and fsyncs it.
    pub fn commit(&mut self, result: &StretchResult, labelled: &[(u64, u8)]) -> Result<()> {
        let rec = encode(result, labelled)?;
        self.file
            .write_all(&rec)
            .and_then(|_| self.file.sync_data())
            .map_err(|e| Error::io(&self.path, e))?;
        self.written += 1;
        Ok(())
    }
}

/// An exclusive lock on an output directory's journal, held for the whole
/// run: a second `umbral diagnose` into the same directory is refused
/// while the first one lives. It is an advisory `flock` on
/// `.umbral-journal/lock`, released by the kernel when the process ends,
/// however it ends (so a `kill -9` leaves no stale lock). Not taken on
/// platforms without `flock`.
#[derive(Debug)]
pub struct Lock {
    _file: File,
}

/// The journal of an output directory.
#[derive(Debug, Clone)]
pub struct Journal {
    dir: PathBuf,
}

impl Journal {
    /// The journal of output directory `out` (nothing is read or created).
    pub fn in_dir(out: &Path) -> Self {
        Journal {
            dir: out.join(DIR_NAME),
        }
    }

    /// The journal directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The record file (`stretches.bin`).
    pub fn records_file(&self) -> PathBuf {
        self.dir.join(RECORDS_FILE)
    }

    /// Takes the directory's lock (creating the journal directory), or
    /// fails naming the directory when another process holds it.
    pub fn lock(&self) -> Result<Lock> {
        std::fs::create_dir_all(&self.dir).map_err(|e| Error::io(&self.dir, e))?;
        let path = self.dir.join("lock");
        let file = OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&path)
            .map_err(|e| Error::io(&path, e))?;
        #[cfg(unix)]
        {
            use std::os::unix::io::AsRawFd;
            // SAFETY: flock on a file descriptor this function owns (it
            // stays open in the returned Lock); no memory is involved.
            let r = unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) };
            if r != 0 {
                let e = std::io::Error::last_os_error();
                if e.raw_os_error() == Some(libc::EWOULDBLOCK) {
                    return Err(Error::bad_input(
                        &self.dir,
                        "another umbral process is writing into this output directory; wait for it to end or choose another --out",
                    ));
                }
                return Err(Error::io(&path, e));
            }
        }
        Ok(Lock { _file: file })
    }

    /// True when a journal (its header) exists.
    pub fn exists(&self) -> bool {
        self.dir.join(HEADER_FILE).is_file() || self.dir.join(RECORDS_FILE).is_file()
    }

    /// Starts a new journal for `id`, replacing any previous one: the
    /// header is written atomically, the record file emptied.
    pub fn start(&self, id: &RunIdentity) -> Result<JournalWriter> {
        std::fs::create_dir_all(&self.dir).map_err(|e| Error::io(&self.dir, e))?;
        let w = JournalWriter::open(&self.dir.join(RECORDS_FILE), 0)?;
        let text = serde_json::to_string_pretty(id)
            .map_err(|e| Error::Internal(format!("cannot write the journal header: {e}")))?;
        crate::io::atomic::write_atomic(
            self.dir.join(HEADER_FILE),
            format!("{text}\n").as_bytes(),
        )?;
        Ok(w)
    }

    /// Reads the journal for a resume of the run `now`: refuses (bad input,
    /// naming the journal and what differs) when its identity is not
    /// `now`'s; returns the committed stretches and a writer appending after
    /// them.
    pub fn resume(&self, now: &RunIdentity, lazy: bool) -> Result<(Loaded, JournalWriter)> {
        let hp = self.dir.join(HEADER_FILE);
        let text = std::fs::read_to_string(&hp).map_err(|e| Error::io(&hp, e))?;
        let old: RunIdentity = serde_json::from_str(&text).map_err(|e| {
            Error::bad_input(
                &hp,
                format!("not a journal header umbral can read ({e}); remove the journal directory to start again"),
            )
        })?;
        let diff = old.differences(now);
        if !diff.is_empty() {
            return Err(Error::bad_input(
                &self.dir,
                format!(
                    "cannot resume: this run differs from the interrupted one in {}; rerun with the same inputs and settings, or remove {} to start again",
                    diff.join("; "),
                    self.dir.display()
                ),
            ));
        }
        let rp = self.dir.join(RECORDS_FILE);
        let loaded = if rp.exists() {
            read_records(&rp, now.stretches, lazy)?
        } else {
            Loaded::default()
        };
        let w = JournalWriter::open(&rp, loaded.valid_len)?;
        Ok((loaded, w))
    }

    /// Removes the journal (after a run that wrote every output).
    pub fn remove(&self) -> Result<()> {
        match std::fs::remove_dir_all(&self.dir) {
            Ok(()) => Ok(()),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
            Err(e) => Err(Error::io(&self.dir, e)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{Side, SideReport, Step};

    fn result(i: usize) -> StretchResult {
        StretchResult {
            stretch: i,
            labels: vec![1, 2, 3],
            steps: vec![Step {
                stretch: i,
                side: Side::Right,
                height_max_m: 0.1 + 0.2,
                height_median_m: f64::NAN,
                width_m: 1.0 / 3.0,
                edge: [[1e300, -0.0, 5e-324], [f64::INFINITY, 2.5, 3.25]],
                ground_z: 101.123_456_789_012_34,
                point_ids: vec![7, 1 << 41, 9],
                barrier: true,
                evidence: Default::default(),
                door_width_m: None,
            }],
            sides: vec![SideReport {
                side: Side::Left,
                has_roi: false,
                facade_offset_m: None,
                facade_angle_rad: Some(std::f64::consts::PI),
                ground_z: Some(-3.0e-17),
                roi_points: 5,
                vertical_points: 2,
                foot_density_per_m2: Some(f64::NAN),
                note: Some("no façade".into()),
            }],
            entrances: crate::entrance::StretchEntrances::default(),
        }
    }

    fn same(a: &StretchResult, b: &StretchResult) -> bool {
        // Debug shows every f64 exactly (shortest round-trip form, NaN
        // as NaN), so equal Debug text means bit-equal values here.
        format!("{a:?}") == format!("{b:?}")
    }

    #[test]
    fn records_round_trip_bit_exactly_and_a_torn_tail_is_ignored() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join(RECORDS_FILE);
        let mut w = JournalWriter::open(&p, 0).unwrap();
        w.commit(&result(2), &[(5, 1), (1 << 40, 5)]).unwrap();
        w.commit(&result(0), &[]).unwrap();
        drop(w);
        let whole = std::fs::metadata(&p).unwrap().len();
        let l = read_records(&p, 3, false).unwrap();
        assert_eq!(l.valid_len, whole);
        assert_eq!(l.committed.len(), 2);
        let c = &l.committed[&2];
        let want = StretchResult {
            labels: Vec::new(),
            ..result(2)
        };
        assert!(same(&c.result, &want), "{:?}", c.result);
        assert_eq!(c.result.steps[0].point_ids, vec![7, 1 << 41, 9]);
        assert_eq!(c.labelled, vec![(5, 1), (1 << 40, 5)]);
        assert_eq!(c.result.steps[0].edge[0][1].to_bits(), (-0.0f64).to_bits());
        assert_eq!(c.labels_at, None);

        // Read lazily, the labels stay in the file until asked for, and
        // then are the same.
        let mut lazy = read_records(&p, 3, true).unwrap();
        assert_eq!(lazy.valid_len, whole);
        let lc = lazy.committed.get_mut(&2).unwrap();
        assert!(lc.labelled.is_empty());
        assert_eq!(lc.labels_at.map(|a| a.count), Some(2));
        lc.load_labels(&p).unwrap();
        assert_eq!(lc.labelled, vec![(5, 1), (1 << 40, 5)]);
        assert_eq!(lc.labels_at, None);
        assert!(same(&lc.result, &want));
        let empty = lazy.committed.get_mut(&0).unwrap();
        empty.load_labels(&p).unwrap();
        assert!(empty.labelled.is_empty());
        // A journal file cut after it was read (a copy, so that `p` stays
        // whole for what follows): an error naming it.
        let cut_dir = tempfile::tempdir().unwrap();
        let cut_path = cut_dir.path().join(RECORDS_FILE);
        std::fs::copy(&p, &cut_path).unwrap();
        let mut cut = read_records(&cut_path, 3, true).unwrap();
        let f = OpenOptions::new().write(true).open(&cut_path).unwrap();
        f.set_len(20).unwrap();
        drop(f);
        let err = cut
            .committed
            .get_mut(&2)
            .unwrap()
            .load_labels(&cut_path)
            .unwrap_err();
        assert!(err.to_string().contains(RECORDS_FILE), "{err}");

        // A third record cut in the middle: the first two survive, the
        // torn bytes are reported and cut off by the next writer.
        let mut w = JournalWriter::open(&p, whole).unwrap();
        w.commit(&result(1), &[(3, 2)]).unwrap();
        drop(w);
        let full = std::fs::metadata(&p).unwrap().len();
        let f = OpenOptions::new().write(true).open(&p).unwrap();
        f.set_len(full - 5).unwrap();
        drop(f);
        let l = read_records(&p, 3, false).unwrap();
        assert_eq!(l.committed.keys().copied().collect::<Vec<_>>(), vec![0, 2]);
        assert_eq!(l.valid_len, whole);
        assert_eq!(l.ignored_bytes, full - 5 - whole);
        let _ = JournalWriter::open(&p, l.valid_len).unwrap();
        assert_eq!(std::fs::metadata(&p).unwrap().len(), whole);

        // A flipped byte inside a record ends the journal there.
        let mut bytes = std::fs::read(&p).unwrap();
        let last = bytes.len() - 3;
        bytes[last] ^= 0x40;
        std::fs::write(&p, &bytes).unwrap();
        let l = read_records(&p, 3, false).unwrap();
        assert_eq!(l.committed.keys().copied().collect::<Vec<_>>(), vec![2]);
        // A stretch index beyond the run's stretches is not accepted.
        assert!(read_records(&p, 2, false).unwrap().committed.is_empty());
    }

    fn payload(body: &Body, labels: &[u8]) -> Vec<u8> {
        let mut cbor = Vec::new();
        ciborium::into_writer(body, &mut cbor).unwrap();
        let mut p = u32::try_from(cbor.len()).unwrap().to_le_bytes().to_vec();
        p.extend_from_slice(&cbor);
        p.extend_from_slice(labels);
        p
    }

    #[test]
    fn records_that_pass_the_checksum_but_do_not_decode_end_the_journal() {
        let good = encode(&result(0), &[(4, 1)]).unwrap();
        let body = |step_ids: Vec<Vec<u64>>| Body {
            result: StretchResult {
                labels: Vec::new(),
                ..result(1)
            },
            step_ids,
        };
        let label = [4u8, 0, 0, 0, 0, 0, 0, 0, 1];
        let mut too_long = payload(&body(vec![vec![1]]), &label);
        too_long[..4].copy_from_slice(&u32::MAX.to_le_bytes());
        let bad: Vec<(&str, Vec<u8>)> = vec![
            // Step ids for two steps, the result has one.
            ("step ids", payload(&body(vec![vec![1], vec![2]]), &label)),
            ("no step ids", payload(&body(Vec::new()), &label)),
            ("torn label", payload(&body(vec![vec![1]]), &label[..5])),
            ("CBOR length past the payload", too_long),
            ("CBOR not a record", {
                let mut p = 3u32.to_le_bytes().to_vec();
                p.extend_from_slice(&[0xa1, 0x61, 0x78]);
                p
            }),
            ("payload shorter than its length prefix", vec![1, 0]),
        ];
        // The well-formed control decodes.
        let ok = payload(&body(vec![vec![1]]), &label);
        let c = decode(&ok, None).unwrap();
        assert_eq!(c.result.steps[0].point_ids, vec![1]);
        assert_eq!(c.labelled, vec![(4, 1)]);
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join(RECORDS_FILE);
        for (what, payload) in bad {
            assert!(decode(&payload, None).is_none(), "{what}");
            let after = encode(&result(2), &[]).unwrap();
            let bytes = [good.clone(), frame(&payload).unwrap(), after].concat();
            std::fs::write(&p, &bytes).unwrap();
            let l = read_records(&p, 3, false).unwrap();
            assert_eq!(
                l.committed.keys().copied().collect::<Vec<_>>(),
                vec![0],
                "{what}"
            );
            assert_eq!(l.valid_len, good.len() as u64, "{what}");
            assert_eq!(l.ignored_bytes, (bytes.len() - good.len()) as u64, "{what}");
        }
    }

    #[test]
    fn identity_differences_name_what_changed() {
        let dir = tempfile::tempdir().unwrap();
        let c = dir.path().join("c.laz");
        let t = dir.path().join("t.csv");
        std::fs::write(&c, vec![1u8; 200_000]).unwrap();
        std::fs::write(&t, "0,0,0,0\n").unwrap();
        let s = Settings::new(
            "umbral",
            "[a]\nb = 1\n",
            "name = \"paper\"\n",
            None,
            None,
            false,
        );
        let a = RunIdentity::new(std::slice::from_ref(&c), &t, s.clone(), 4).unwrap();
        assert!(a.differences(&a).is_empty());
        let s2 = Settings::new(
            "umbral",
            "[a]\nb = 2\n",
            "name = \"paper\"\n",
            None,
            None,
            false,
        );
        let b = RunIdentity::new(std::slice::from_ref(&c), &t, s2, 4).unwrap();
        let d = a.differences(&b);
        assert_eq!(
            d,
            vec!["the effective configuration (--config)".to_string()]
        );
        // A byte changed in the middle of a large file is past the hashed
        // ends, but one in its header is seen.
        let mut bytes = std::fs::read(&c).unwrap();
        bytes[10] = 9;
        std::fs::write(&c, &bytes).unwrap();
        let b = RunIdentity::new(std::slice::from_ref(&c), &t, s, 4).unwrap();
        let d = a.differences(&b);
        assert_eq!(d.len(), 1, "{d:?}");
        assert!(
            d[0].starts_with("input 0 ") && d[0].ends_with("content changed"),
            "{d:?}"
        );
    }
}
