//! The third-party LAS/LAZ/COPC corpus in `../shared/data/compat/`, read the
//! way the pipeline reads: in chunks of 50,000 points.
//!
//! `EXPECTED.tsv` holds what an independent reader (laspy + lazrs) got from
//! each file. `ok` files must give the same point count and first/last
//! coordinates; `error` files must give an error naming the file (never a
//! panic); `mismatch` files (header count ≠ readable points) must give an
//! error that names the file and says what the header claims: umbral does
//! not silently diagnose a partial cloud.

use std::collections::BTreeSet;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use umbral::io::las::LasSource;
use umbral::io::{open_cloud, CrsSource, PointSource};
use umbral::model::PointColumns;

const CORPUS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/data/compat/");
const CHUNK: usize = 50_000;

struct Row {
    file: String,
    status: String,
    header_count: Option<u64>,
    read_count: Option<u64>,
    first: String,
    last_or_error: String,
}

fn expected() -> Vec<Row> {
    let text = std::fs::read_to_string(Path::new(CORPUS).join("EXPECTED.tsv"))
        .expect("EXPECTED.tsv is readable");
    text.lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let f: Vec<&str> = l.split('\t').collect();
            let get = |i: usize| f.get(i).copied().unwrap_or("").to_string();
            Row {
                file: get(0),
                status: get(1),
                header_count: get(2).parse().ok(),
                read_count: get(3).parse().ok(),
                first: get(4),
                last_or_error: get(5),
            }
        })
        .collect()
}

fn xyz(c: &PointColumns, i: usize) -> String {
    format!("{:.4} {:.4} {:.4}", c.x[i], c.y[i], c.z[i])
}

/// What reading a whole file gave.
struct Outcome {
    header_count: Option<u64>,
    count: u64,
    first: String,
    last: String,
}

fn read_all(path: &Path) -> umbral::Result<Outcome> {
    let mut src = open_cloud(path)?;
    let header_count = src.info().point_count;
    let mut cols = PointColumns::default();
    let mut out = Outcome {
        header_count,
        count: 0,
        first: String::new(),
        last: String::new(),
    };
    loop {
        let n = src.read_chunk(CHUNK, &mut cols)?;
        if n == 0 {
            break;
        }
        assert_eq!(cols.len(), n, "{}: chunk length", path.display());
        assert_eq!(cols.index[0], out.count, "{}: index column", path.display());
        if out.count == 0 {
            out.first = xyz(&cols, 0);
        }
        out.last = xyz(&cols, n - 1);
        out.count += n as u64;
    }
    Ok(out)
}

fn file_name(path: &Path) -> String {
    path.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default()
}

fn check_row(row: &Row) -> Result<(), String> {
    let path = PathBuf::from(CORPUS).join(&row.file);
    let result =
        catch_unwind(AssertUnwindSafe(|| read_all(&path))).map_err(|_| "PANICKED".to_string())?;
    match (row.status.as_str(), result) {
        ("ok", Ok(o)) => {
            let want_count = row.read_count.unwrap_or(0);
            if o.count != want_count || o.header_count != row.header_count {
                return Err(format!(
                    "read {} points (header {:?}), expected {} (header {:?})",
                    o.count, o.header_count, want_count, row.header_count
                ));
            }
            if want_count > 0 && (o.first != row.first || o.last != row.last_or_error) {
                return Err(format!(
                    "first/last {} | {}, expected {} | {}",
                    o.first, o.last, row.first, row.last_or_error
                ));
            }
            Ok(())
        }
        ("ok", Err(e)) => Err(format!("unexpected error: {e}")),
        ("error", Ok(o)) => Err(format!("expected an error, read {} points", o.count)),
        ("mismatch", Ok(o)) => Err(format!(
            "header/data mismatch not reported, read {} points",
            o.count
        )),
        ("error" | "mismatch", Err(e)) => {
            let msg = e.to_string();
            if !msg.contains(&file_name(&path)) {
                return Err(format!("error does not name the file: {msg}"));
            }
            if row.status == "mismatch" {
                let claim = format!("header says {}", row.header_count.unwrap_or(0));
                if !msg.contains(&claim) {
                    return Err(format!("mismatch error does not say \"{claim}\": {msg}"));
                }
            }
            Ok(())
        }
        (s, _) => Err(format!("unknown status {s} in EXPECTED.tsv")),
    }
}

#[test]
fn every_corpus_file_matches_expected() {
    let rows = expected();
    assert!(rows.len() >= 140, "EXPECTED.tsv has {} rows", rows.len());
    let failures: Vec<String> = rows
        .iter()
        .filter_map(|r| {
            check_row(r)
                .err()
                .map(|e| format!("{} [{}]: {e}", r.file, r.status))
        })
        .collect();
    assert!(
        failures.is_empty(),
        "{} of {} corpus files failed:\n{}",
        failures.len(),
        rows.len(),
        failures.join("\n")
    );
}

fn corpus_las_files(dir: &Path, root: &Path, out: &mut Vec<String>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            corpus_las_files(&p, root, out);
        } else if matches!(
            p.extension()
                .and_then(|x| x.to_str())
                .map(|x| x.to_ascii_lowercase())
                .as_deref(),
            Some("las") | Some("laz")
        ) {
            if let Ok(rel) = p.strip_prefix(root) {
                out.push(rel.to_string_lossy().into_owned());
            }
        }
    }
}

#[test]
fn every_las_file_in_the_corpus_is_listed() {
    let root = PathBuf::from(CORPUS);
    let mut files = Vec::new();
    corpus_las_files(&root, &root, &mut files);
    let listed: BTreeSet<String> = expected().into_iter().map(|r| r.file).collect();
    let missing: Vec<&String> = files.iter().filter(|f| !listed.contains(*f)).collect();
    assert!(files.len() >= 140, "found only {} files", files.len());
    assert!(missing.is_empty(), "not in EXPECTED.tsv: {missing:?}");
}

/// Every column of every `ok` file equals what the `las` crate decodes.
#[test]
fn columns_match_the_las_crate() {
    let mut failures = Vec::new();
    let mut compared = 0;
    for row in expected().iter().filter(|r| r.status == "ok") {
        let path = PathBuf::from(CORPUS).join(&row.file);
        let Ok(mut reference) = las::Reader::from_path(&path) else {
            continue;
        };
        let Ok(pd) = reference.read_all() else {
            continue;
        };
        let mut src = match LasSource::open(&path) {
            Ok(s) => s,
            Err(e) => {
                failures.push(format!("{}: {e}", row.file));
                continue;
            }
        };
        let mut all = PointColumns::default();
        let mut cols = PointColumns::default();
        while let Ok(n) = src.read_chunk(7_777, &mut cols) {
            if n == 0 {
                break;
            }
            all.x.extend(&cols.x);
            all.y.extend(&cols.y);
            all.z.extend(&cols.z);
            all.gps_time.extend(&cols.gps_time);
            all.intensity.extend(&cols.intensity);
            all.classification.extend(&cols.classification);
            all.return_number.extend(&cols.return_number);
            all.number_of_returns.extend(&cols.number_of_returns);
            all.point_source_id.extend(&cols.point_source_id);
        }
        let same_f64 = |a: &[f64], b: Vec<f64>| {
            a.len() == b.len()
                && a.iter()
                    .zip(&b)
                    .all(|(x, y)| x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan()))
        };
        let gps: Vec<f64> = match pd.gps_time() {
            Some(g) => g.collect(),
            None => vec![f64::NAN; pd.len()],
        };
        let checks = [
            ("x", same_f64(&all.x, pd.x().collect())),
            ("y", same_f64(&all.y, pd.y().collect())),
            ("z", same_f64(&all.z, pd.z().collect())),
            ("gps_time", same_f64(&all.gps_time, gps)),
            (
                "intensity",
                all.intensity == pd.intensity().collect::<Vec<_>>(),
            ),
            (
                "classification",
                all.classification == pd.classification().collect::<Vec<_>>(),
            ),
            (
                "return_number",
                all.return_number == pd.return_number().collect::<Vec<_>>(),
            ),
            (
                "number_of_returns",
                all.number_of_returns == pd.number_of_returns().collect::<Vec<_>>(),
            ),
            (
                "point_source_id",
                all.point_source_id == pd.point_source_id().collect::<Vec<_>>(),
            ),
        ];
        for (name, ok) in checks {
            if !ok {
                failures.push(format!(
                    "{}: column {name} differs from the las crate",
                    row.file
                ));
            }
        }
        compared += 1;
    }
    assert!(compared >= 120, "only {compared} files compared");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

fn open(rel: &str) -> LasSource {
    LasSource::open(&PathBuf::from(CORPUS).join(rel))
        .unwrap_or_else(|e| panic!("{rel} should open: {e}"))
}

fn open_err(rel: &str) -> String {
    let path = PathBuf::from(CORPUS).join(rel);
    let result = catch_unwind(AssertUnwindSafe(|| read_all(&path)));
    match result {
        Ok(Err(e)) => e.to_string(),
        Ok(Ok(o)) => panic!("{rel} should fail, read {} points", o.count),
        Err(_) => panic!("{rel} panicked"),
    }
}

#[test]
fn broken_laszip_truncations_are_errors() {
    // 1,000-byte truncations of a LASzip 1.x file, each also with one
    // field of its LASzip VLR broken: the error says what.
    for (name, what) in [
        ("broken_coder.laz", "coder 15"),
        ("broken_compressor.laz", "Compressor type 16"),
        ("broken_size.laz", "pointwise"),
    ] {
        let msg = open_err(&format!("laszip/data/{name}"));
        assert!(msg.contains(name), "{msg}");
        assert!(msg.contains(what), "{msg}");
    }
}

#[test]
fn header_claiming_points_the_file_lacks_is_a_clear_error() {
    let msg = open_err("pdal/test/data/las/permutations/1.2-no-points.las");
    assert!(msg.contains("1.2-no-points.las"), "{msg}");
    assert!(
        msg.contains("header says 1065 points of 34 bytes (needs 36210 bytes after offset 229) but the file has 229 bytes"),
        "{msg}"
    );
}

#[test]
fn pointwise_laz_is_an_error_not_a_panic() {
    for rel in [
        "pdal/test/data/apps/simple-laszip-compressor-version-1.2r0.laz",
        "pdal/test/data/laz/simple-laszip-compressor-version-1.2r0.laz",
    ] {
        let msg = open_err(rel);
        assert!(
            msg.contains("simple-laszip-compressor-version-1.2r0.laz"),
            "{msg}"
        );
        assert!(msg.contains("pointwise"), "{msg}");
    }
}

fn read_everything(src: &mut LasSource) -> PointColumns {
    let mut all = PointColumns::default();
    let mut cols = PointColumns::default();
    loop {
        let n = src.read_chunk(CHUNK, &mut cols).expect("readable");
        if n == 0 {
            break;
        }
        all.x.extend(&cols.x);
        all.gps_time.extend(&cols.gps_time);
        all.index.extend(&cols.index);
    }
    all
}

#[test]
fn nan_gps_times_are_read_as_nan() {
    let mut src = open("pdal/test/data/las/gps-time-nan.las");
    assert!(src.info().gps_time_type.is_some());
    let all = read_everything(&mut src);
    assert_eq!(all.gps_time.len(), 1);
    assert!(all.gps_time[0].is_nan());

    let mut src = open("laz-perf/cpp/test/raw-sets/rand1_6.las");
    let all = read_everything(&mut src);
    assert_eq!(all.x.len(), 50_000);
    assert_eq!(all.index.last(), Some(&49_999));
    let nans = all.gps_time.iter().filter(|t| t.is_nan()).count();
    assert!(nans > 0, "rand1_6.las has NaN GPS times");
    assert!(nans < all.gps_time.len(), "and finite ones");
}

#[test]
fn bad_geotiff_keys_do_not_fail_the_read() {
    // The directory declares 8 keys of which 4 are zero padding; the valid
    // ProjectedCSTypeGeoKey (3072) is 32617 (WGS 84 / UTM 17N), which
    // matches the coordinates (Ohio), so it is kept.
    let mut src = open("pdal/test/data/las/bad-geotiff-keys.las");
    let crs = &src.info().crs;
    assert!(crs.epsg.is_none() || crs.epsg == Some(32617), "{crs:?}");
    assert_eq!(read_everything(&mut src).x.len(), 10);
}

#[test]
fn lots_of_vlrs() {
    for rel in [
        "liblas/test/data/lots_of_vlr.las",
        "pdal/test/data/las/lots_of_vlr.las",
    ] {
        let mut src = open(rel);
        assert_eq!(src.info().point_count, Some(1));
        assert_eq!(read_everything(&mut src).x, vec![715001.346]);
    }
}

#[test]
fn extra_bytes_from_the_corpus() {
    // PDAL wrote copies of standard attributes as extra bytes, after 7
    // undocumented (type 0) bytes: u16×3 "Colors", i8×2 "Flags", u32
    // "Intensity", u64 "Time". The copies must equal the originals.
    let mut src = open("pdal/test/data/las/extrabytes.las");
    let names = &src.info().extra_fields;
    let want = [
        "Colors[0]",
        "Colors[1]",
        "Colors[2]",
        "Flags[0]",
        "Flags[1]",
        "Intensity",
        "Time",
    ];
    assert_eq!(names, &want);
    let mut cols = PointColumns::default();
    assert_eq!(src.read_chunk(CHUNK, &mut cols).unwrap(), 1065);
    let intensity = cols.extra("Intensity").unwrap();
    let time = cols.extra("Time").unwrap();
    for i in 0..1065 {
        assert_eq!(intensity[i], f64::from(cols.intensity[i]), "point {i}");
        assert_eq!(time[i], cols.gps_time[i].trunc(), "point {i}");
    }
    let mut src = open("las-rs/tests/data/extrabytes.laz");
    let mut cols = PointColumns::default();
    let n = src.read_chunk(CHUNK, &mut cols).unwrap();
    assert_eq!(n, 1065);
    assert_eq!(cols.extra.len(), src.info().extra_fields.len());
    assert!(cols.extra.iter().all(|c| c.values.len() == n));
    // A descriptor for bytes the records do not have is dropped.
    let src = open("lasR/inst/extdata/malformed_extrabytes.las");
    assert!(src.info().extra_fields.is_empty());
}

#[test]
fn copc_and_info_fields() {
    let src = open("pdal/test/data/copc/lone-star.copc.laz");
    let i = src.info();
    assert!(i.is_copc);
    assert_eq!(i.format, umbral::io::CloudFormat::Laz);
    assert_eq!(i.version.as_deref(), Some("1.4"));
    assert_eq!(i.point_format, Some(6));
    assert_eq!(i.point_count, Some(518_862));
    let src = open("laspy/tests/data/simple.las");
    let i = src.info();
    assert!(!i.is_copc);
    assert_eq!(i.format, umbral::io::CloudFormat::Las);
    assert_eq!(i.generating_software.as_deref(), Some("TerraScan"));
    assert_eq!(i.point_format, Some(3));
    assert_eq!(i.legacy_point_count, Some(1065));
    assert_eq!(i.file_size, 36437);
    let b = i.bounds.unwrap();
    assert!(b.min[0] <= 635619.86 && b.max[0] >= 638982.55);
}

/// EPSG codes checked by hand in the VLRs of these files.
#[test]
fn crs_from_wkt_geotiff_and_both() {
    let cases: &[(&str, Option<u32>, CrsSource)] = &[
        // GeoTIFF only (ProjectedCSTypeGeoKey, GeographicTypeGeoKey)
        (
            "pdal/test/data/las/test_utm17.las",
            Some(32617),
            CrsSource::GeoTiff,
        ),
        (
            "pdal/test/data/las/test_utm16.las",
            Some(26916),
            CrsSource::GeoTiff,
        ),
        (
            "pdal/test/data/las/epsg_4326.las",
            Some(4326),
            CrsSource::GeoTiff,
        ),
        // WKT only: WKT1 with a (misplaced) VERTCS inside the PROJCS, WKT1,
        // WKT2, a WKT1 COMPD_CS (horizontal part's code), a GEOCCS without
        // any code
        ("pdal/test/data/las/test1_4.las", Some(2903), CrsSource::Wkt),
        (
            "pdal/test/data/las/wontcompress3.las",
            Some(26919),
            CrsSource::Wkt,
        ),
        ("laspy/tests/data/fullwave.laz", Some(32723), CrsSource::Wkt),
        (
            "las-rs/tests/data/autzen.copc.laz",
            Some(2992),
            CrsSource::Wkt,
        ),
        (
            "pdal/test/data/copc/lone-star.copc.laz",
            None,
            CrsSource::Wkt,
        ),
        // both: WKT wins; GeoTIFF is used when the WKT names no EPSG code
        (
            "pdal/test/data/las/test_epsg_4326.las",
            Some(4326),
            CrsSource::Wkt,
        ),
        (
            "pdal/test/data/las/test_epsg_4047.las",
            Some(4047),
            CrsSource::Wkt,
        ),
        (
            "pdal/test/data/laz/las_with_several_extra_byte_bloc.laz",
            Some(2154),
            CrsSource::Wkt,
        ),
        (
            "laspy/tests/data/file_with_both_wkt_and_geotiff_vlrs.las",
            Some(32104),
            CrsSource::GeoTiff,
        ),
        (
            "laspy/tests/data/simple1_4.las",
            Some(4326),
            CrsSource::GeoTiff,
        ),
        // both, neither usable (ESRI WKT without codes, user-defined keys)
        ("pdal/test/data/las/autzen_trim.las", None, CrsSource::Wkt),
        // none, and an empty WKT VLR
        ("lasR/inst/extdata/nocrs.las", None, CrsSource::None),
        ("pdal/test/data/las/warsaw_small.las", None, CrsSource::None),
    ];
    let mut failures = Vec::new();
    for (rel, epsg, source) in cases {
        let src = open(rel);
        let crs = &src.info().crs;
        if crs.epsg != *epsg || crs.source != *source {
            failures.push(format!(
                "{rel}: got {:?} from {:?}, expected {epsg:?} from {source:?}",
                crs.epsg, crs.source
            ));
        }
        if *source == CrsSource::Wkt && crs.wkt.is_none() {
            failures.push(format!("{rel}: WKT text missing"));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
