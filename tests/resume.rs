//! The run journal and `umbral diagnose --resume`, end to end on a small
//! simulated street (30 m, 6 stretches): a run killed with SIGKILL once its
//! journal holds a committed stretch, then resumed, writes every output
//! byte for byte as an uninterrupted run does (summary.json: all but its
//! "run" block, which holds timings); a resume with another configuration,
//! a plain run over an interrupted one and a run into a directory another
//! process is writing are refused with exit code 2; a
//! torn last record is ignored; a run killed after its last stretch
//! resumes without diagnosing any; resuming a finished run rewrites the
//! same outputs.

use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_umbral");
const JOURNAL: &str = ".umbral-journal";
const STRETCHES: usize = 6;

/// The simulated street, made once per test binary.
fn street() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap().keep();
        let mut cfg = umbral::sim::SimConfig {
            seed: 3,
            ..Default::default()
        };
        cfg.street.length = 30.0;
        cfg.scanner.density_scale = 0.25;
        let _ = umbral::sim::run(&cfg, &dir, false).unwrap();
        dir
    })
}

fn diagnose_cmd(out: &Path, extra: &[&str]) -> Command {
    let mut c = Command::new(BIN);
    let _ = c
        .arg("--quiet")
        .arg("diagnose")
        .arg(street().join("cloud.laz"))
        .arg("--trajectory")
        .arg(street().join("trajectory.csv"))
        .arg("--out")
        .arg(out)
        .args(extra);
    c
}

fn diagnose(out: &Path, extra: &[&str]) -> Output {
    diagnose_cmd(out, extra).output().unwrap()
}

fn ok(o: &Output) {
    assert!(
        o.status.success(),
        "exit {:?}: {}",
        o.status.code(),
        String::from_utf8_lossy(&o.stderr)
    );
}

/// An uninterrupted run, made once.
fn reference() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let out = tempfile::tempdir().unwrap().keep().join("out");
        ok(&diagnose(&out, &[]));
        out
    })
}

/// Whole records in a journal's record file (its framing: magic, payload
/// length, checksum, payload).
fn whole_records(path: &Path) -> usize {
    let Ok(b) = std::fs::read(path) else { return 0 };
    let (mut at, mut n) = (0usize, 0usize);
    while b.len() >= at + 16 && &b[at..at + 4] == b"UJR1" {
        let len = u32::from_le_bytes(b[at + 4..at + 8].try_into().unwrap()) as usize;
        if b.len() < at + 16 + len {
            break;
        }
        at += 16 + len;
        n += 1;
    }
    n
}

/// Runs `diagnose` into a new directory and kills it with SIGKILL as soon
/// as its journal holds `records` whole records.
fn killed_after(records: usize) -> PathBuf {
    let out = tempfile::tempdir().unwrap().keep().join("out");
    let file = out.join(JOURNAL).join("stretches.bin");
    let mut child = diagnose_cmd(&out, &[])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while whole_records(&file) < records {
        if let Some(st) = child.try_wait().unwrap() {
            panic!("the run ended ({st}) before {records} stretches were committed");
        }
        assert!(
            t0.elapsed() < Duration::from_secs(300),
            "no stretch committed"
        );
        std::thread::sleep(Duration::from_millis(2));
    }
    child.kill().unwrap(); // SIGKILL on Unix
    let _ = child.wait().unwrap();
    assert!(
        out.join(JOURNAL).join("header.json").is_file(),
        "the run finished before it could be killed"
    );
    out
}

/// The output directory of a run killed as soon as its journal held one
/// committed stretch, made once (tests copy it).
fn interrupted() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| killed_after(1))
}

/// A private copy of directory `src` in a new temp dir.
fn copy_dir(src: &Path) -> PathBuf {
    let dst = tempfile::tempdir().unwrap().keep().join("out");
    copy_tree(src, &dst);
    dst
}

fn copy_tree(src: &Path, dst: &Path) {
    std::fs::create_dir_all(dst).unwrap();
    for e in std::fs::read_dir(src).unwrap() {
        let e = e.unwrap();
        let to = dst.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_tree(&e.path(), &to);
        } else {
            let _ = std::fs::copy(e.path(), &to).unwrap();
        }
    }
}

/// Every entry of `dir` (names, hidden ones included) with its bytes.
fn files(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| {
            let e = e.unwrap();
            let name = e.file_name().to_string_lossy().into_owned();
            let bytes = if e.file_type().unwrap().is_dir() {
                b"<dir>".to_vec()
            } else {
                std::fs::read(e.path()).unwrap()
            };
            (name, bytes)
        })
        .collect()
}

fn without_run(bytes: &[u8]) -> Value {
    let mut v: Value = serde_json::from_slice(bytes).unwrap();
    assert!(v.as_object_mut().unwrap().remove("run").is_some());
    v
}

/// Every output of `dir` equals the uninterrupted run's, byte for byte.
fn assert_same_outputs(dir: &Path) {
    let (a, b) = (files(reference()), files(dir));
    assert_eq!(
        a.keys().collect::<Vec<_>>(),
        b.keys().collect::<Vec<_>>(),
        "the same files (and no journal, temp or spill file left)"
    );
    for (name, bytes) in &a {
        if name == "summary.json" {
            assert_eq!(without_run(bytes), without_run(&b[name]), "summary.json");
        } else {
            assert!(
                bytes == &b[name],
                "{name} differs from the uninterrupted run's"
            );
        }
    }
    assert!(a.contains_key("points.laz") && a.contains_key("steps.csv"));
}

/// The committed stretches a resume reports on stderr ("resuming: K of N").
fn resumed_count(o: &Output) -> usize {
    let err = String::from_utf8_lossy(&o.stderr);
    let rest = err
        .split("resuming: ")
        .nth(1)
        .unwrap_or_else(|| panic!("no resume note: {err}"));
    let k: usize = rest.split(' ').next().unwrap().parse().unwrap();
    assert!(
        rest.starts_with(&format!("{k} of {STRETCHES} stretches")),
        "{err}"
    );
    k
}

fn expect_refused(o: &Output, says: &[&str]) {
    assert_eq!(
        o.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.contains(JOURNAL), "{err}");
    for s in says {
        assert!(err.contains(s), "{s:?} not in: {err}");
    }
}

#[test]
fn a_killed_run_resumes_to_byte_identical_outputs() {
    let out = copy_dir(interrupted());
    // The kill left no final output, only the journal.
    assert!(!out.join("summary.json").exists());
    assert!(!out.join("points.laz").exists());
    let o = diagnose(&out, &["--resume"]);
    ok(&o);
    let k = resumed_count(&o);
    assert!((1..=STRETCHES).contains(&k), "{k}");
    assert_same_outputs(&out);
    let summary: Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["run"]["resumed_stretches"], k);
    let reference: Value =
        serde_json::from_slice(&std::fs::read(reference().join("summary.json")).unwrap()).unwrap();
    assert_eq!(reference["run"]["resumed_stretches"], 0);
}

#[test]
fn an_interrupted_run_is_not_overwritten_and_other_settings_are_refused() {
    let out = copy_dir(interrupted());
    let before = files(&out.join(JOURNAL));
    // A plain run over it: refused, saying what to do.
    expect_refused(&diagnose(&out, &[]), &["--resume"]);
    // Another configuration.
    let cfg = out.parent().unwrap().join("other.toml");
    std::fs::write(&cfg, "[segmentation]\nmax_distance_m = 20.0\n").unwrap();
    let o = diagnose(&out, &["--resume", "--config", cfg.to_str().unwrap()]);
    expect_refused(&o, &["cannot resume", "configuration"]);
    // Another method.
    let o = diagnose(&out, &["--resume", "--method", "paper"]);
    expect_refused(&o, &["cannot resume", "method umbral (now paper)"]);
    // While another process holds the directory's lock (here: this test),
    // even a proper resume is refused.
    let lock = umbral::stream::journal::Journal::in_dir(&out)
        .lock()
        .unwrap();
    let o = diagnose(&out, &["--resume"]);
    expect_refused(&o, &["another umbral process"]);
    drop(lock);
    // The journal is left as it was, and a proper resume still works.
    assert_eq!(files(&out.join(JOURNAL)), before);
    ok(&diagnose(&out, &["--resume"]));
    assert_same_outputs(&out);
}

#[test]
fn a_torn_last_record_is_ignored() {
    let out = copy_dir(interrupted());
    let rec = out.join(JOURNAL).join("stretches.bin");
    let bytes = std::fs::read(&rec).unwrap();
    // A record cut short by a crash: the head of a copy of the first one.
    let len = u32::from_le_bytes(bytes[4..8].try_into().unwrap()) as usize;
    let torn = &bytes[..16 + len / 2];
    let mut f = std::fs::OpenOptions::new().append(true).open(&rec).unwrap();
    std::io::Write::write_all(&mut f, torn).unwrap();
    drop(f);
    let o = diagnose(&out, &["--resume"]);
    ok(&o);
    assert!(resumed_count(&o) >= 1);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains(&format!(
            "{} bytes of a torn last record ignored",
            torn.len()
        )),
        "{err}"
    );
    assert_same_outputs(&out);
}

#[test]
fn resuming_a_finished_run_rewrites_the_same_outputs() {
    let out = copy_dir(reference());
    let o = diagnose(&out, &["--resume"]);
    ok(&o);
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("nothing to resume"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert_same_outputs(&out);
}

#[test]
fn a_run_killed_after_its_last_stretch_resumes_without_diagnosing() {
    // Killed while it merged or wrote the outputs: every stretch is in the
    // journal, none is diagnosed again.
    let out = killed_after(STRETCHES);
    assert!(!out.join("summary.json").exists());
    let o = diagnose(&out, &["--resume"]);
    ok(&o);
    assert_eq!(resumed_count(&o), STRETCHES);
    assert_same_outputs(&out);
}
