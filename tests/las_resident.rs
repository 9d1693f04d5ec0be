//! The LAS/LAZ reader gives back the mapped pages behind its read position:
//! after a file is read end to end, only a small part of its map is still
//! resident, whatever the file size (Linux only: measured in
//! `/proc/self/smaps`).
#![cfg(target_os = "linux")]

use las::point::Format;
use las::{Builder, Point, Transform, Vector, Writer};
use std::io::BufWriter;
use std::path::Path;
use umbral::io::las::LasSource;
use umbral::io::PointSource;
use umbral::model::PointColumns;

const SCALE: f64 = 0.001;

/// The integer coordinates of point `i` (varied enough that LAZ does not
/// compress them to nothing).
fn raw_xyz(i: u64) -> [i64; 3] {
    let h = i.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 40;
    [
        (i * 3) as i64 + (h % 997) as i64,
        (h % 100_000) as i64,
        ((h >> 7) % 5_000) as i64,
    ]
}

fn write_cloud(path: &Path, laz: bool, n: u64) {
    let mut b = Builder::from((1, 2));
    let mut f = Format::new(1).unwrap();
    f.is_compressed = laz;
    b.point_format = f;
    let t = Transform {
        scale: SCALE,
        offset: 0.0,
    };
    b.transforms = Vector { x: t, y: t, z: t };
    let header = b.into_header().expect("header");
    let file = BufWriter::new(std::fs::File::create(path).unwrap());
    let mut w = Writer::new(file, header).expect("writer");
    for i in 0..n {
        let [x, y, z] = raw_xyz(i);
        w.write_point(Point {
            x: x as f64 * SCALE,
            y: y as f64 * SCALE,
            z: z as f64 * SCALE,
            intensity: (i % 65_536) as u16,
            gps_time: Some(i as f64 * 1e-3),
            ..Default::default()
        })
        .expect("write");
    }
    w.close().expect("close");
}

/// Resident bytes of the mappings of `path` in this process.
fn resident_bytes_of(path: &Path) -> u64 {
    let smaps = std::fs::read_to_string("/proc/self/smaps").expect("smaps");
    let name = path.canonicalize().unwrap().to_string_lossy().into_owned();
    let mut inside = false;
    let mut total = 0;
    for line in smaps.lines() {
        let first = line.split_whitespace().next().unwrap_or("");
        if first.contains('-') && first.chars().all(|c| c.is_ascii_hexdigit() || c == '-') {
            inside = line.ends_with(&name);
        } else if inside && line.starts_with("Rss:") {
            let kb: u64 = line.split_whitespace().nth(1).unwrap().parse().unwrap();
            total += kb * 1024;
        }
    }
    total
}

/// Reads `path` end to end in chunks, checking every point against the
/// values written; returns the largest resident size of its map seen
/// between chunks, and the resident size after the end.
fn read_checking(path: &Path, n: u64) -> (u64, u64) {
    let mut src = LasSource::open(path).expect("open");
    let mut cols = PointColumns::default();
    let mut next = 0u64;
    let mut peak = 0;
    let mut reads = 0;
    loop {
        let got = src.read_chunk(100_000, &mut cols).expect("read");
        if got == 0 {
            break;
        }
        for k in 0..got {
            let i = next + k as u64;
            let [x, y, z] = raw_xyz(i);
            assert_eq!(cols.index[k], i);
            assert!((cols.x[k] - x as f64 * SCALE).abs() < 1e-6, "x of {i}");
            assert!((cols.y[k] - y as f64 * SCALE).abs() < 1e-6, "y of {i}");
            assert!((cols.z[k] - z as f64 * SCALE).abs() < 1e-6, "z of {i}");
            assert_eq!(cols.intensity[k], (i % 65_536) as u16);
        }
        next += got as u64;
        reads += 1;
        if reads % 4 == 0 {
            peak = peak.max(resident_bytes_of(path));
        }
    }
    assert_eq!(next, n);
    let after = resident_bytes_of(path);
    // Released pages come back when touched again: the VLRs still read.
    let layout = src.raw_layout();
    assert_eq!(layout.point_format, 1);
    (peak.max(after), after)
}

fn check_bounded(laz: bool, n: u64) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(if laz { "big.laz" } else { "big.las" });
    write_cloud(&path, laz, n);
    let size = std::fs::metadata(&path).unwrap().len();
    assert!(
        size > 8 << 20,
        "test file too small to mean anything: {size} bytes"
    );
    // Sanity check of the measure: a map read whole without release is
    // resident whole.
    {
        let file = std::fs::File::open(&path).unwrap();
        // SAFETY: read-only map of a file nobody changes during the test.
        let map = unsafe { memmap2::Mmap::map(&file) }.unwrap();
        let sum: u64 = map.iter().step_by(4096).map(|&b| u64::from(b)).sum();
        std::hint::black_box(sum);
        let whole = resident_bytes_of(&path);
        assert!(whole > size * 9 / 10, "measure broken: {whole} of {size}");
    }
    let (peak, after) = read_checking(&path, n);
    assert!(
        peak < size / 4,
        "{} bytes of the {size}-byte map resident while reading",
        peak
    );
    assert!(after < size / 4, "{after} bytes of {size} resident after");
}

#[test]
fn las_read_leaves_little_of_the_map_resident() {
    // 28-byte records: about 14 MB.
    check_bounded(false, 500_000);
}

#[test]
fn laz_read_leaves_little_of_the_map_resident() {
    // Forty chunks of 50,000 points, decoded in parallel batches.
    check_bounded(true, 2_000_000);
}
