//! Helpers shared by umbral's fuzz targets.
//!
//! umbral opens its inputs by path (a LAS/LAZ file is memory-mapped), so the
//! targets write each fuzz input to a scratch file and hand umbral the path:
//! the fuzzed code is exactly what the CLI runs. The scratch directory is
//! per process, in RAM (`/dev/shm`) when the machine has it.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

static DIR: OnceLock<PathBuf> = OnceLock::new();

/// The scratch directory of this process, created on first use.
pub fn scratch_dir() -> &'static Path {
    DIR.get_or_init(|| {
        let shm = Path::new("/dev/shm");
        let base = if shm.is_dir() {
            shm.to_path_buf()
        } else {
            std::env::temp_dir()
        };
        let dir = base.join(format!("umbral-fuzz-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("cannot create the fuzz scratch directory");
        dir
    })
}

/// Writes `data` to the scratch file `name` (replacing it) and returns its
/// path.
pub fn write_scratch(name: &str, data: &[u8]) -> PathBuf {
    let path = scratch_dir().join(name);
    std::fs::write(&path, data).expect("cannot write the fuzz scratch file");
    path
}

/// Runs rayon (which the LAZ decompressor uses) on one thread: the fuzzer
/// then runs one input at a time on one core, and a panic inside a worker
/// is as reproducible as one on the caller.
pub fn one_thread() {
    // Fails only when the global pool already exists, which is fine.
    let _ = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build_global();
}

/// Checks what every failure of umbral on bad input must be: an error that
/// names the file (`path`), mapped to exit code 2 (bad input), never an
/// internal error.
pub fn check_error(err: &umbral::Error, path: &Path) {
    let msg = err.to_string();
    assert_eq!(
        err.exit_code(),
        2,
        "bad input gave exit code {} instead of 2: {msg}",
        err.exit_code()
    );
    let shown = path.display().to_string();
    assert!(
        msg.contains(&shown),
        "the error does not name the file {shown}: {msg}"
    );
    assert!(!msg.contains('\n'), "the error is not one line: {msg:?}");
}
