//! PLY and XYZ readers: real public files and hand-made files with known
//! values, including truncated and malformed ones.

use std::io::Write;
use std::path::{Path, PathBuf};
use umbral::io::ply::PlySource;
use umbral::io::xyz::{XyzOptions, XyzSource};
use umbral::io::{open_cloud, CloudFormat, PointSource};
use umbral::model::{Bounds3, PointColumns};

const LILLE: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../shared/data/urban/lille/Lille_street_small.ply"
);
const OAKLAND_AC: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../shared/data/urban/oakland/oakland_part2_ac.xyz_label_conf"
);
const OAKLAND_AD: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../shared/data/urban/oakland/oakland_part2_ad.xyz_label_conf"
);

/// Reads every point of `src` in chunks of `chunk`, concatenated.
fn read_all(src: &mut dyn PointSource, chunk: usize) -> umbral::Result<PointColumns> {
    let mut all = PointColumns::default();
    let mut buf = PointColumns::default();
    loop {
        let n = src.read_chunk(chunk, &mut buf)?;
        if n == 0 {
            return Ok(all);
        }
        assert_eq!(buf.len(), n);
        for c in [&buf.gps_time, &buf.y, &buf.z] {
            assert_eq!(c.len(), n);
        }
        assert_eq!(buf.intensity.len(), n);
        assert_eq!(buf.index.len(), n);
        assert_eq!(buf.classification.len(), n);
        assert_eq!(buf.point_source_id.len(), n);
        all.x.extend_from_slice(&buf.x);
        all.y.extend_from_slice(&buf.y);
        all.z.extend_from_slice(&buf.z);
        all.gps_time.extend_from_slice(&buf.gps_time);
        all.intensity.extend_from_slice(&buf.intensity);
        all.index.extend_from_slice(&buf.index);
        if all.extra.is_empty() {
            all.extra = buf.extra.clone();
        } else {
            for (a, b) in all.extra.iter_mut().zip(&buf.extra) {
                assert_eq!(a.name, b.name);
                assert_eq!(b.values.len(), n);
                a.values.extend_from_slice(&b.values);
            }
        }
    }
}

fn bounds(p: &PointColumns) -> Bounds3 {
    let mut b = Bounds3::empty();
    for i in 0..p.len() {
        b.grow([p.x[i], p.y[i], p.z[i]]);
    }
    b
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::File::create(&p).unwrap().write_all(bytes).unwrap();
    p
}

/// The error of opening and reading `path` fully as a PLY file.
fn ply_err(path: &Path) -> String {
    match PlySource::open(path) {
        Err(e) => e.to_string(),
        Ok(mut s) => match read_all(&mut s, 7) {
            Err(e) => e.to_string(),
            Ok(p) => panic!("{} read {} points without error", path.display(), p.len()),
        },
    }
}

// ---------------------------------------------------------------- PLY ----

#[test]
fn lille_real_file() {
    let path = Path::new(LILLE);
    let mut src = open_cloud(path).unwrap();
    let info = src.info().clone();
    assert_eq!(info.format, CloudFormat::Ply);
    assert_eq!(info.point_count, Some(170_610));
    assert_eq!(info.bounds, None);
    assert_eq!(info.gps_time_type, None);
    assert!(info.extra_fields.is_empty());
    assert_eq!(info.file_size, 2_047_533);
    let pts = read_all(src.as_mut(), 50_000).unwrap();
    assert_eq!(pts.len(), 170_610);
    assert!(pts.index.iter().enumerate().all(|(i, &v)| v == i as u64));
    assert!(pts.gps_time.iter().all(|t| t.is_nan()));
    // First vertex, checked against the raw float32 bytes.
    assert_eq!(pts.x[0], -883.2545166015625);
    assert_eq!(pts.y[0], -927.606201171875);
    assert_eq!(pts.z[0], 22.06669807434082);
    // A 25 x 37 m street crop, some 13 m of height (road to facade).
    let b = bounds(&pts);
    let ext = [0, 1, 2].map(|i| b.max[i] - b.min[i]);
    assert!((20.0..30.0).contains(&ext[0]), "{ext:?}");
    assert!((32.0..42.0).contains(&ext[1]), "{ext:?}");
    assert!((5.0..30.0).contains(&ext[2]), "{ext:?}");
    // Reading again in odd-sized chunks gives the same points.
    let mut src = PlySource::open(path).unwrap();
    let again = read_all(&mut src, 997).unwrap();
    assert_eq!(again.x, pts.x);
    assert_eq!(again.z, pts.z);
}

/// A property type name, its byte size and a value list to test it with.
#[derive(Clone, Copy)]
enum Ty {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Ty {
    fn encode(self, v: f64, big: bool, out: &mut Vec<u8>) {
        macro_rules! put {
            ($t:ty) => {{
                let x = v as $t;
                out.extend_from_slice(&if big {
                    x.to_be_bytes()
                } else {
                    x.to_le_bytes()
                });
            }};
        }
        match self {
            Ty::I8 => put!(i8),
            Ty::U8 => put!(u8),
            Ty::I16 => put!(i16),
            Ty::U16 => put!(u16),
            Ty::I32 => put!(i32),
            Ty::U32 => put!(u32),
            Ty::F32 => put!(f32),
            Ty::F64 => put!(f64),
        }
    }
}

/// The properties of the hand-made vertex element: (type name, type, name).
const PROPS: &[(&str, Ty, &str)] = &[
    ("double", Ty::F64, "x"),
    ("float64", Ty::F64, "y"),
    ("float", Ty::F32, "z"),
    ("uchar", Ty::U8, "reflectance"),
    ("char", Ty::I8, "c8"),
    ("short", Ty::I16, "s16"),
    ("ushort", Ty::U16, "u16"),
    ("int", Ty::I32, "scalar_label"),
    ("uint32", Ty::U32, "class"),
    ("float32", Ty::F32, "f32"),
    ("double", Ty::F64, "GPStime"),
    ("int8", Ty::I8, "i8b"),
    ("uint8", Ty::U8, "u8b"),
    ("int16", Ty::I16, "i16b"),
    ("uint16", Ty::U16, "u16b"),
    ("int32", Ty::I32, "i32b"),
];

/// Rows of values exactly representable in their types.
fn rows() -> Vec<Vec<f64>> {
    vec![
        vec![
            651234.125,
            6862001.5,
            35.25,
            0.0,
            -128.0,
            -32768.0,
            0.0,
            -7.0,
            0.0,
            0.5,
            1e9 + 0.25,
            -1.0,
            255.0,
            12.0,
            65535.0,
            -2147483648.0,
        ],
        vec![
            -0.001,
            1e-3,
            -2.5,
            255.0,
            127.0,
            32767.0,
            65535.0,
            2147483647.0,
            4294967295.0,
            -1.5e30,
            123456.789,
            5.0,
            0.0,
            -12.0,
            0.0,
            2147483647.0,
        ],
        vec![
            1.0, 2.0, 3.0, 17.0, 0.0, 1.0, 2.0, 3.0, 4.0, 0.0, 0.0, 0.0, 1.0, 2.0, 3.0, 4.0,
        ],
    ]
}

/// A PLY file with PROPS and rows(); `before`/`after` are extra header
/// elements and their data placed around the vertices.
fn make_ply(format: &str, count: usize, rows: &[Vec<f64>], faces: bool) -> Vec<u8> {
    let mut h = format!("ply\nformat {format} 1.0\ncomment made by a test\n");
    h += &format!("element vertex {count}\n");
    for (t, _, n) in PROPS {
        h += &format!("property {t} {n}\n");
    }
    if faces {
        h += "element face 2\nproperty list uchar int vertex_indices\n";
    }
    h += "end_header\n";
    let mut out = h.into_bytes();
    let ascii = format == "ascii";
    let big = format == "binary_big_endian";
    for r in rows {
        if ascii {
            let line: Vec<String> = r.iter().map(|v| format!("{v}")).collect();
            out.extend_from_slice(line.join(" ").as_bytes());
            out.push(b'\n');
        } else {
            for ((_, ty, _), v) in PROPS.iter().zip(r) {
                ty.encode(*v, big, &mut out);
            }
        }
    }
    if faces {
        if ascii {
            out.extend_from_slice(b"3 0 1 2\n3 2 1 0\n");
        } else {
            for face in [[0.0, 1.0, 2.0], [2.0, 1.0, 0.0]] {
                Ty::U8.encode(3.0, big, &mut out);
                for i in face {
                    Ty::I32.encode(i, big, &mut out);
                }
            }
        }
    }
    out
}

/// ASCII values are kept as the text says (f64), binary ones as stored.
fn check_known_values(path: &Path, ascii: bool) {
    let mut src = open_cloud(path).unwrap();
    let info = src.info().clone();
    assert_eq!(info.format, CloudFormat::Ply);
    assert_eq!(info.point_count, Some(3));
    let want_extras: Vec<&str> = PROPS
        .iter()
        .map(|p| p.2)
        .filter(|n| !["x", "y", "z", "GPStime"].contains(n))
        .collect();
    assert_eq!(info.extra_fields, want_extras);
    let pts = read_all(src.as_mut(), 2).unwrap();
    assert_eq!(pts.len(), 3);
    let rows = rows();
    for (i, r) in rows.iter().enumerate() {
        assert_eq!(pts.x[i], r[0]);
        assert_eq!(pts.y[i], r[1]);
        assert_eq!(pts.z[i], if ascii { r[2] } else { r[2] as f32 as f64 });
        assert_eq!(pts.gps_time[i], r[10]);
        assert_eq!(pts.intensity[i], r[3] as u16, "reflectance is uchar");
        assert_eq!(pts.index[i], i as u64);
        for (k, name) in want_extras.iter().enumerate() {
            let col = PROPS.iter().position(|p| p.2 == *name).unwrap();
            let want = match PROPS[col].1 {
                Ty::F32 if !ascii => r[col] as f32 as f64,
                _ => r[col],
            };
            assert_eq!(pts.extra[k].name, *name);
            assert_eq!(pts.extra[k].values[i], want, "{name} row {i}");
            assert_eq!(pts.extra(name).unwrap()[i], want);
        }
    }
}

#[test]
fn ply_ascii_known_values() {
    let dir = tempfile::tempdir().unwrap();
    let p = write(dir.path(), "a.ply", &make_ply("ascii", 3, &rows(), true));
    check_known_values(&p, true);
}

#[test]
fn ply_binary_le_known_values() {
    let dir = tempfile::tempdir().unwrap();
    let data = make_ply("binary_little_endian", 3, &rows(), true);
    let p = write(dir.path(), "le.ply", &data);
    check_known_values(&p, false);
}

#[test]
fn ply_binary_be_known_values() {
    let dir = tempfile::tempdir().unwrap();
    let data = make_ply("binary_big_endian", 3, &rows(), false);
    let p = write(dir.path(), "be.ply", &data);
    check_known_values(&p, false);
}

#[test]
fn ply_crlf_header_and_float_reflectance() {
    let dir = tempfile::tempdir().unwrap();
    let text = "ply\r\nformat ascii 1.0\r\nelement vertex 2\r\nproperty float x\r\n\
                property float y\r\nproperty float z\r\nproperty float reflectance\r\n\
                end_header\r\n1 2 3 0.5\r\n4 5 6 -12.25\r\n";
    let p = write(dir.path(), "crlf.ply", text.as_bytes());
    let mut s = PlySource::open(&p).unwrap();
    let pts = read_all(&mut s, 10).unwrap();
    assert_eq!(pts.x, [1.0, 4.0]);
    assert_eq!(pts.z, [3.0, 6.0]);
    // A float reflectance is not forced into the u16 intensity.
    assert_eq!(pts.intensity, [0, 0]);
    assert_eq!(pts.extra("reflectance").unwrap(), [0.5, -12.25]);
}

#[test]
fn ply_elements_before_vertices_are_skipped() {
    let dir = tempfile::tempdir().unwrap();
    for big in [false, true] {
        let fmt = if big {
            "binary_big_endian"
        } else {
            "binary_little_endian"
        };
        let mut d = format!(
            "ply\nformat {fmt} 1.0\nelement camera 1\nproperty list uchar float k\n\
             property short id\nelement vertex 2\nproperty float x\nproperty float y\n\
             property float z\nend_header\n"
        )
        .into_bytes();
        d.push(2);
        for v in [1.5, 2.5] {
            Ty::F32.encode(v, big, &mut d);
        }
        Ty::I16.encode(7.0, big, &mut d);
        for v in [1.0, 2.0, 3.0, 4.0, 5.0, 6.0] {
            Ty::F32.encode(v, big, &mut d);
        }
        let p = write(dir.path(), "cam.ply", &d);
        let mut s = PlySource::open(&p).unwrap();
        let pts = read_all(&mut s, 10).unwrap();
        assert_eq!(pts.x, [1.0, 4.0]);
        assert_eq!(pts.z, [3.0, 6.0]);
    }
    let text = "ply\nformat ascii 1.0\nelement camera 2\nproperty list uchar float k\n\
                element vertex 1\nproperty float x\nproperty float y\nproperty float z\n\
                end_header\n2 1 2\n0\n7 8 9\n";
    let p = write(dir.path(), "cam_ascii.ply", text.as_bytes());
    let mut s = PlySource::open(&p).unwrap();
    let pts = read_all(&mut s, 10).unwrap();
    assert_eq!((pts.x[0], pts.y[0], pts.z[0]), (7.0, 8.0, 9.0));
}

#[test]
fn ply_truncated_binary_names_the_vertex() {
    let dir = tempfile::tempdir().unwrap();
    let full = make_ply("binary_little_endian", 3, &rows(), false);
    let record: usize = 8 + 8 + 4 + 1 + 1 + 2 + 2 + 4 + 4 + 4 + 8 + 1 + 1 + 2 + 2 + 4;
    let header = full.len() - 3 * record;
    // Cut inside vertex 2: the size check up front catches it.
    let p = write(dir.path(), "cut.ply", &full[..full.len() - 5]);
    let e = ply_err(&p);
    assert!(e.contains("cut.ply"), "{e}");
    assert!(e.contains("announces 3 vertices"), "{e}");
    assert!(e.contains("ends inside vertex 2"), "{e}");
    // A header count that the file could never hold is refused up front.
    let mut big = full.clone();
    let at = header - 400.min(header);
    let s = String::from_utf8_lossy(&big[at..header]).replace("vertex 3", "vertex 9");
    assert!(s.contains("vertex 9"));
    big.splice(at..header, s.bytes());
    let p = write(dir.path(), "count.ply", &big);
    let e = ply_err(&p);
    assert!(e.contains("count.ply") && e.contains("9 vertices"), "{e}");
    let huge =
        String::from_utf8_lossy(&full[..header]).replace("vertex 3", "vertex 18446744073709551615");
    let mut d = huge.into_bytes();
    d.extend_from_slice(&full[header..]);
    let p = write(dir.path(), "huge.ply", &d);
    let e = ply_err(&p);
    assert!(e.contains("18446744073709551615 vertices"), "{e}");

    // With a list element before the vertices the size check can only use
    // minimum sizes; the read itself then names the vertex.
    let mut d = b"ply\nformat binary_little_endian 1.0\nelement camera 1\n\
                  property list uchar float k\nelement vertex 2\nproperty float x\n\
                  property float y\nproperty float z\nend_header\n"
        .to_vec();
    let header = d.len();
    d.push(2);
    d.extend_from_slice(&[0u8; 8]);
    d.extend_from_slice(&[0u8; 12 + 6]);
    let p = write(dir.path(), "listcut.ply", &d);
    let e = ply_err(&p);
    assert!(e.contains("listcut.ply"), "{e}");
    assert!(e.contains("ends inside vertex 1"), "{e}");
    assert!(
        e.contains(&format!("byte offset {}", header + 9 + 18)),
        "{e}"
    );
    // ... and a list longer than the file is caught while skipping it.
    d[header] = 200;
    let p = write(dir.path(), "listlong.ply", &d);
    let e = ply_err(&p);
    assert!(e.contains("ends inside element \"camera\""), "{e}");
}

#[test]
fn ply_truncated_ascii_names_line_and_vertex() {
    let dir = tempfile::tempdir().unwrap();
    let text = "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n\
                property float z\nend_header\n1 2 3\n4 5 6\n7 8 9.000000000000000000000000000\n";
    let p = write(dir.path(), "short.ply", text.as_bytes());
    let e = ply_err(&p);
    assert!(e.contains("short.ply"), "{e}");
    assert!(e.contains("line 10") && e.contains("vertex 3"), "{e}");
}

#[test]
fn ply_bad_values_name_line() {
    let dir = tempfile::tempdir().unwrap();
    let head = "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n\
                property float z\nend_header\n";
    let cases = [
        ("1 2 3\n40 50\n", "line 9 (vertex 1) has 2 values"),
        ("1 2 3\n4 5 6 7\n", "line 9 (vertex 1) has 4 values"),
        ("1 2 3\n4 five 6\n", "line 9 (vertex 1): the value \"five\""),
        (
            "1 2 3\n4 nan 6\n",
            "line 9 (vertex 1) has a non-finite coordinate",
        ),
    ];
    for (i, (body, want)) in cases.iter().enumerate() {
        let p = write(
            dir.path(),
            &format!("v{i}.ply"),
            format!("{head}{body}").as_bytes(),
        );
        let e = ply_err(&p);
        assert!(e.contains(&format!("v{i}.ply")) && e.contains(want), "{e}");
    }
    // Non-finite binary coordinate.
    let mut d = b"ply\nformat binary_little_endian 1.0\nelement vertex 1\nproperty float x\n\
                  property float y\nproperty float z\nend_header\n"
        .to_vec();
    for v in [1.0f32, f32::INFINITY, 3.0] {
        d.extend_from_slice(&v.to_le_bytes());
    }
    let p = write(dir.path(), "inf.ply", &d);
    let e = ply_err(&p);
    assert!(e.contains("vertex 0 has a non-finite coordinate"), "{e}");
}

#[test]
fn ply_malformed_headers() {
    let dir = tempfile::tempdir().unwrap();
    let xyz = "property float x\nproperty float y\nproperty float z\n";
    let cases: Vec<(String, &str)> = vec![
        ("plx\nformat ascii 1.0\n".into(), "first line is not \"ply\""),
        (String::new(), "first line is not \"ply\""),
        (format!("ply\nformat ascii 1.0\nelement vertex 0\n{xyz}"), "without an \"end_header\""),
        (format!("ply\nformat ascii 2.0\nelement vertex 0\n{xyz}end_header\n"), "line 2: unsupported PLY version"),
        (format!("ply\nformat utf8 1.0\nelement vertex 0\n{xyz}end_header\n"), "line 2: unknown PLY format"),
        (format!("ply\nelement vertex 0\n{xyz}end_header\n"), "line 2: \"element\" comes before"),
        (format!("ply\nformat ascii 1.0\n{xyz}end_header\n"), "line 3: \"property\" comes before"),
        (format!("ply\nformat ascii 1.0\nelement vertex -5\n{xyz}end_header\n"), "line 3: the count of element \"vertex\" is \"-5\""),
        (format!("ply\nformat ascii 1.0\nelement vertex 1\nproperty float128 x\n{xyz}end_header\n"), "line 4: unknown PLY property type \"float128\""),
        (format!("ply\nformat ascii 1.0\nelement vertex 1\n{xyz}property list uchar int idx\nend_header\n"), "line 7: the vertex element has a list property (idx)"),
        ("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nend_header\n0 0\n".into(), "no \"z\" property (it has: x, y)"),
        (format!("ply\nformat ascii 1.0\nelement vertex 1\n{xyz}property float x\nend_header\n"), "declares the property \"x\" twice"),
        (format!("ply\nformat ascii 1.0\nelement face 1\n{xyz}end_header\n1 2 3\n"), "no \"vertex\" element (elements: face)"),
        (format!("ply\nformat ascii 1.0\nelement vertex 1\n{xyz}bogus line\nend_header\n"), "line 7: unknown PLY header keyword \"bogus\""),
        (format!("ply\nformat ascii 1.0\nelement vertex\n{xyz}end_header\n"), "line 3: expected \"element <name> <count>\""),
        ("ply\nformat ascii 1.0\nelement vertex 1\nproperty float\nend_header\n".into(), "line 4: expected \"property <type> <name>\""),
        ("ply\nelement".into(), "line 2: \"element\" comes before"),
        (format!("ply\nformat ascii 1.0\nformat ascii 1.0\nelement vertex 0\n{xyz}end_header\n"), "line 3: a second \"format\" line"),
        (format!("ply\ncomment\nelement vertex 0\n{xyz}end_header\n"), "line 3: \"element\" comes before"),
    ];
    for (i, (text, want)) in cases.iter().enumerate() {
        let name = format!("h{i}.ply");
        let p = write(dir.path(), &name, text.as_bytes());
        let e = ply_err(&p);
        assert!(e.contains(&name) && e.contains(want), "case {i}: {e}");
    }
    // Binary junk after "ply".
    let mut junk = b"ply\n".to_vec();
    junk.extend((0..3000u32).map(|i| (i.wrapping_mul(2654435761) >> 13) as u8));
    let p = write(dir.path(), "junk.ply", &junk);
    let _ = ply_err(&p);
}

#[test]
fn ply_never_panics_on_any_truncation_or_byte_flip() {
    let dir = tempfile::tempdir().unwrap();
    for fmt in ["ascii", "binary_little_endian", "binary_big_endian"] {
        let full = make_ply(fmt, 3, &rows(), true);
        // A fresh file each time: overwriting (truncating) a file makes ext4
        // flush it, which is slow on a busy machine.
        let mut k = 0;
        let mut fresh = || {
            k += 1;
            dir.path().join(format!("{fmt}{k}.ply"))
        };
        for len in 0..full.len() {
            let p = fresh();
            std::fs::write(&p, &full[..len]).unwrap();
            if let Ok(mut s) = PlySource::open(&p) {
                let _ = read_all(&mut s, 2);
            }
        }
        let mut seed = 12345u64;
        for _ in 0..500 {
            let mut d = full.clone();
            for _ in 0..3 {
                seed = seed
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let at = (seed >> 33) as usize % d.len();
                d[at] = (seed >> 20) as u8;
            }
            let p = fresh();
            std::fs::write(&p, &d).unwrap();
            if let Ok(mut s) = PlySource::open(&p) {
                let _ = read_all(&mut s, 2);
            }
        }
    }
}

// ---------------------------------------------------------------- XYZ ----

fn xyz_err(path: &Path, opts: XyzOptions) -> String {
    match XyzSource::open_with(path, opts) {
        Err(e) => e.to_string(),
        Ok(mut s) => match read_all(&mut s, 3) {
            Err(e) => e.to_string(),
            Ok(p) => panic!("{} read {} points without error", path.display(), p.len()),
        },
    }
}

#[test]
fn oakland_real_files() {
    let path = Path::new(OAKLAND_AC);
    let mut src = open_cloud(path).unwrap();
    let info = src.info().clone();
    assert_eq!(info.format, CloudFormat::Xyz);
    assert_eq!(info.point_count, None);
    assert_eq!(info.bounds, None);
    assert_eq!(info.extra_fields, ["label", "confidence"]);
    let pts = read_all(src.as_mut(), 30_000).unwrap();
    assert_eq!(pts.len(), 100_000);
    assert_eq!((pts.x[0], pts.y[0], pts.z[0]), (-16.97, -27.84, 5.72));
    assert!(pts.index.iter().enumerate().all(|(i, &v)| v == i as u64));
    let label = pts.extra("label").unwrap();
    let stairs = label.iter().filter(|&&l| l == 1402.0).count();
    assert!((200..=300).contains(&stairs), "{stairs} stair points");
    assert_eq!(stairs, 250);
    let conf = pts.extra("confidence").unwrap();
    assert!(
        conf.iter().all(|&c| c == 2.0),
        "ground truth has confidence 2"
    );
    let walls = label.iter().filter(|&&l| l == 1401.0).count();
    assert!(walls > 0);

    let mut src = open_cloud(Path::new(OAKLAND_AD)).unwrap();
    let pts = read_all(src.as_mut(), 65_536).unwrap();
    assert_eq!(pts.len(), 100_000);
    assert_eq!((pts.x[0], pts.y[0], pts.z[0]), (-74.01, -91.07, -6.15));
}

#[test]
fn xyz_delimiters_header_and_comments() {
    let dir = tempfile::tempdir().unwrap();
    let cases: &[(&str, &str)] = &[
        (
            "ws.xyz",
            "# a comment\n\n1 2 3 10\n  4\t5   6 11 \n// another\n7 8 9 12\n",
        ),
        ("tab.txt", "1\t2\t3\t10\n4\t5\t6\t11\n7\t8\t9\t12\n"),
        ("comma.csv", "1, 2, 3, 10\n4,5,6,11\r\n7,8,9,12,\n"),
        ("semi.txt", "\u{feff}1;2;3;10\r\n4;5;6;11\r\n7;8;9;12"),
    ];
    for (name, text) in cases {
        let p = write(dir.path(), name, text.as_bytes());
        let mut s = open_cloud(&p).unwrap();
        assert_eq!(s.info().extra_fields, ["col4"], "{name}");
        let pts = read_all(s.as_mut(), 2).unwrap();
        assert_eq!(pts.x, [1.0, 4.0, 7.0], "{name}");
        assert_eq!(pts.y, [2.0, 5.0, 8.0], "{name}");
        assert_eq!(pts.z, [3.0, 6.0, 9.0], "{name}");
        assert_eq!(pts.extra("col4").unwrap(), [10.0, 11.0, 12.0], "{name}");
        assert!(pts.gps_time.iter().all(|t| t.is_nan()));
    }
    // A header: names, columns found by name, time column to gps_time.
    let text = "GPStime,Z,Y,X,\"Intensity\",scalar_label\n\
                100.5,3,2,1,200,6\n101.5,6,5,4,201,7\n";
    let p = write(dir.path(), "head.csv", text.as_bytes());
    let mut s = XyzSource::open(&p).unwrap();
    assert_eq!(s.info().extra_fields, ["Intensity", "scalar_label"]);
    let pts = read_all(&mut s, 100).unwrap();
    assert_eq!(pts.x, [1.0, 4.0]);
    assert_eq!(pts.z, [3.0, 6.0]);
    assert_eq!(pts.gps_time, [100.5, 101.5]);
    assert_eq!(pts.intensity, [0, 0]);
    assert_eq!(pts.extra("Intensity").unwrap(), [200.0, 201.0]);
    // A header without x/y/z names: the first three columns are x y z.
    let p = write(dir.path(), "e.txt", b"E N H class\n1 2 3 4\n");
    let mut s = XyzSource::open(&p).unwrap();
    assert_eq!(s.info().extra_fields, ["class"]);
    let pts = read_all(&mut s, 100).unwrap();
    assert_eq!((pts.x[0], pts.y[0], pts.z[0]), (1.0, 2.0, 3.0));
}

#[test]
fn xyz_explicit_options() {
    let dir = tempfile::tempdir().unwrap();
    let p = write(dir.path(), "o.txt", b"h1|h2|h3|h4\n5|1|2|3\n6|4|5|6\n");
    let opts = XyzOptions {
        columns: Some(vec!["label".into(), "x".into(), "y".into(), "Z".into()]),
        delimiter: Some('|'),
    };
    let mut s = XyzSource::open_with(&p, opts).unwrap();
    assert_eq!(s.info().extra_fields, ["label"]);
    let pts = read_all(&mut s, 100).unwrap();
    assert_eq!(pts.x, [1.0, 4.0]);
    assert_eq!(pts.z, [3.0, 6.0]);
    assert_eq!(pts.extra("label").unwrap(), [5.0, 6.0]);
    // Errors in the options name the file.
    let e = xyz_err(
        &p,
        XyzOptions {
            columns: Some(vec!["a".into(), "x".into(), "y".into(), "q".into()]),
            delimiter: Some('|'),
        },
    );
    assert!(
        e.contains("o.txt") && e.contains("must name x, y and z"),
        "{e}"
    );
    let e = xyz_err(
        &p,
        XyzOptions {
            columns: Some(vec!["x".into(), "y".into(), "z".into()]),
            delimiter: Some('|'),
        },
    );
    assert!(e.contains("names 3 columns but line 2 has 4"), "{e}");
    // Columns named "_" are skipped unread.
    let p = write(dir.path(), "skip.csv", b"1,2,3,road,7\n4,5,6,curb,8\n");
    let opts = XyzOptions {
        columns: Some(["x", "y", "z", "_", "label"].map(String::from).to_vec()),
        delimiter: None,
    };
    let mut s = XyzSource::open_with(&p, opts).unwrap();
    assert_eq!(s.info().extra_fields, ["label"]);
    let pts = read_all(&mut s, 100).unwrap();
    assert_eq!(pts.extra("label").unwrap(), [7.0, 8.0]);
    assert_eq!(pts.z, [3.0, 6.0]);
    // (Without the option the first line, having text, is a header.)
    let e = xyz_err(&p, XyzOptions::default());
    assert!(
        e.contains("line 2: the road value \"curb\" is not a number"),
        "{e}"
    );
    // A header delimited differently from the data.
    let p = write(dir.path(), "hdr.txt", b"x y z i\n1,2,3,4\n");
    let s = XyzSource::open(&p).unwrap();
    assert_eq!(s.info().extra_fields, ["i"]);
    // The Oakland names come from the extension only.
    let p = write(dir.path(), "a.xyz_label_conf", b"1 2 3 1402 2\n");
    let s = XyzSource::open(&p).unwrap();
    assert_eq!(s.info().extra_fields, ["label", "confidence"]);
    let p = write(dir.path(), "a.xyz", b"1 2 3 1402 2\n");
    let s = XyzSource::open(&p).unwrap();
    assert_eq!(s.info().extra_fields, ["col4", "col5"]);
}

#[test]
fn xyz_errors_name_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let cases: &[(&str, &str)] = &[
        (
            "1 2 3\n4 5 6\n# c\n7 8\n",
            "line 4 has 2 columns, expected 3 as on line 1",
        ),
        ("1 2 3\n4 5 6 7\n", "line 2 has 4 columns, expected 3"),
        (
            "1 2 3\n4 x5 6\n",
            "line 2: the y value \"x5\" is not a number",
        ),
        (
            "1;2;3\n4;5,5;6\n",
            "line 2: the y value \"5,5\" is not a number (decimal commas",
        ),
        ("1 2 3\n4 5 nan\n", "line 2: the z coordinate is NaN"),
        ("1 2 3\ninf 5 6\n", "line 2: the x coordinate is inf"),
        (
            "1 2 3 4\n1 2 3 nan\n1 2 3 -\n",
            "line 3: the col4 value \"-\" is not a number",
        ),
        ("# only\n\n// comments\n", "holds no data lines"),
        ("x y z\n", "has a header line (line 1) but no data lines"),
        ("1 2\n3 4\n", "line 1 has 2 column(s)"),
        (
            "x y z i\n1 2 3\n",
            "the header (line 1) names 4 columns but line 2 has 3",
        ),
        ("x y x\n1 2 3\n", "the column name \"x\" occurs twice"),
        ("1,2,3\n,,\n", "line 2: the x value \"\" is not a number"),
    ];
    for (i, (text, want)) in cases.iter().enumerate() {
        let name = format!("bad{i}.txt");
        let p = write(dir.path(), &name, text.as_bytes());
        let e = xyz_err(&p, XyzOptions::default());
        assert!(e.contains(&name) && e.contains(want), "case {i}: {e}");
    }
    // Binary data given as text.
    let p = write(
        dir.path(),
        "bin.txt",
        &[0x31, 0x20, 0xff, 0xfe, 0x00, b'\n'],
    );
    let e = xyz_err(&p, XyzOptions::default());
    assert!(e.contains("line 1 is not UTF-8"), "{e}");
    // A file without line breaks is refused, not buffered whole.
    let p = write(dir.path(), "long.txt", &vec![b'1'; 2 << 20]);
    let e = xyz_err(&p, XyzOptions::default());
    assert!(e.contains("line 1 is longer than"), "{e}");
}

#[test]
fn xyz_chunking_is_exact() {
    let dir = tempfile::tempdir().unwrap();
    let mut text = String::from("# header comment\n");
    for i in 0..1000 {
        text += &format!("{} {} {}.25\n", i, -i, i * 2);
        if i % 97 == 0 {
            text += "\n# gap\n";
        }
    }
    let p = write(dir.path(), "many.xyz", text.as_bytes());
    for chunk in [1, 3, 5, 6, 999, 1000, 5000] {
        let mut s = XyzSource::open(&p).unwrap();
        let pts = read_all(&mut s, chunk).unwrap();
        assert_eq!(pts.len(), 1000);
        assert!((0..1000).all(|i| pts.x[i] == i as f64 && pts.z[i] == i as f64 * 2.0 + 0.25));
        assert!(pts.index.iter().enumerate().all(|(i, &v)| v == i as u64));
    }
}
