//! `LasSource` on files made here: round trips through the `las` crate's
//! writer for every point format (LAS and LAZ), and hand-broken files.

use las::point::{Classification, Format};
use las::{Builder, Color, GpsTimeType, Point, Transform, Vector, Vlr, Writer};
use std::io::BufWriter;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use umbral::io::las::LasSource;
use umbral::io::{open_cloud, CloudFormat, GpsTimeType as UGps, PointSource};
use umbral::model::PointColumns;

const SCALE: [f64; 3] = [0.001, 0.002, 0.0005];
const OFFSET: [f64; 3] = [600_000.0, 5_000_000.0, 100.0];

/// One extra-bytes descriptor (192 bytes).
fn descriptor(code: u8, options: u8, name: &str, scale: f64, offset: f64) -> Vec<u8> {
    let mut d = vec![0u8; 192];
    d[2] = code;
    d[3] = options;
    d[4..4 + name.len()].copy_from_slice(name.as_bytes());
    d[112..120].copy_from_slice(&scale.to_le_bytes());
    d[136..144].copy_from_slice(&offset.to_le_bytes());
    d
}

/// Extra bytes of point `i`: an i16 (scaled 0.01, offset 2) then an f64.
fn extra_bytes_of(i: usize) -> Vec<u8> {
    let mut b = (((i % 60_000) as i64 - 30_000) as i16)
        .to_le_bytes()
        .to_vec();
    b.extend((i as f64 * 0.25 - 7.0).to_le_bytes());
    b
}

fn extra_values_of(i: usize) -> (f64, f64) {
    let raw = ((i % 60_000) as i64 - 30_000) as i16;
    (f64::from(raw) * 0.01 + 2.0, i as f64 * 0.25 - 7.0)
}

/// The points written for format `f`: every attribute varies.
fn make_point(f: &Format, i: usize, extra: bool) -> Point {
    let i64 = i as i64;
    let raw = [
        (i64 * 7919) % 2_000_000 - 1_000_000,
        (i64 * 104_729) % 3_000_000 - 1_500_000,
        (i64 * 31) % 80_000 - 1_000,
    ];
    let coord = |k: usize| raw[k] as f64 * SCALE[k] + OFFSET[k];
    // The las crate accepts returns up to 5 in legacy formats.
    let (max_ret, class_mod) = if f.is_extended { (15, 256) } else { (5, 32) };
    let n_returns = (i % max_ret) as u8 + 1;
    let mut class = (i * 13 % class_mod) as u8;
    if class == 12 {
        class = 13; // 12 is "overlap", refused by the las crate
    }
    Point {
        x: coord(0),
        y: coord(1),
        z: coord(2),
        intensity: (i * 37 % 65_536) as u16,
        return_number: (i % n_returns as usize) as u8 + 1,
        number_of_returns: n_returns,
        classification: Classification::new(class).expect("class"),
        point_source_id: (i * 7 % 65_536) as u16,
        gps_time: f.has_gps_time.then_some(1.0e5 + i as f64 * 0.5),
        color: f.has_color.then_some(Color {
            red: i as u16,
            green: 2,
            blue: 3,
        }),
        waveform: f.has_waveform.then(Default::default),
        nir: f.has_nir.then_some(9),
        // Runs of points on each of the four scanner channels of the
        // extended formats: layered LAZ keeps a context per channel, built
        // when the channel is first met in a chunk.
        scanner_channel: if f.is_extended { (i / 7 % 4) as u8 } else { 0 },
        extra_bytes: if extra { extra_bytes_of(i) } else { Vec::new() },
        ..Default::default()
    }
}

fn version_for(format: u8) -> (u8, u8) {
    match format {
        0..=3 => (1, 2),
        4 | 5 => (1, 3),
        _ => (1, 4),
    }
}

/// Writes `n` points of `format` to `path` with the las crate.
fn write_cloud(path: &Path, format: u8, laz: bool, n: usize, extra: bool) {
    let mut b = Builder::from(version_for(format));
    let mut f = Format::new(format).unwrap();
    f.is_compressed = laz;
    if extra {
        f.extra_bytes = 10;
        let mut data = descriptor(4, 8 | 16, "height_cm", 0.01, 2.0);
        data.extend(descriptor(10, 0, "confidence", 0.0, 0.0));
        b.vlrs.push(Vlr {
            user_id: "LASF_Spec".into(),
            record_id: 4,
            description: "extra bytes".into(),
            data,
        });
    }
    b.point_format = f;
    b.gps_time_type = GpsTimeType::Standard;
    b.transforms = Vector {
        x: Transform {
            scale: SCALE[0],
            offset: OFFSET[0],
        },
        y: Transform {
            scale: SCALE[1],
            offset: OFFSET[1],
        },
        z: Transform {
            scale: SCALE[2],
            offset: OFFSET[2],
        },
    };
    let header = b.into_header().expect("header");
    let file = BufWriter::new(std::fs::File::create(path).unwrap());
    let mut w = Writer::new(file, header).expect("writer");
    for i in 0..n {
        w.write_point(make_point(&f, i, extra)).expect("write");
    }
    w.close().expect("close");
}

/// Reads everything in chunks of `chunk`, concatenated.
fn read_all(src: &mut LasSource, chunk: usize) -> umbral::Result<PointColumns> {
    let mut all = PointColumns::default();
    let mut cols = PointColumns::default();
    loop {
        let n = src.read_chunk(chunk, &mut cols)?;
        if n == 0 {
            return Ok(all);
        }
        assert!(n <= chunk);
        assert_eq!(cols.len(), n);
        all.x.extend(&cols.x);
        all.y.extend(&cols.y);
        all.z.extend(&cols.z);
        all.gps_time.extend(&cols.gps_time);
        all.intensity.extend(&cols.intensity);
        all.classification.extend(&cols.classification);
        all.return_number.extend(&cols.return_number);
        all.number_of_returns.extend(&cols.number_of_returns);
        all.point_source_id.extend(&cols.point_source_id);
        all.index.extend(&cols.index);
        if all.extra.is_empty() {
            all.extra = cols.extra.clone();
        } else {
            for (a, c) in all.extra.iter_mut().zip(&cols.extra) {
                assert_eq!(a.name, c.name);
                a.values.extend(&c.values);
            }
        }
    }
}

fn check_round_trip(dir: &Path, format: u8, laz: bool, n: usize, extra: bool, chunk: usize) {
    let ext = if laz { "laz" } else { "las" };
    let path = dir.join(format!("f{format}_{n}.{ext}"));
    write_cloud(&path, format, laz, n, extra);
    let what = format!("format {format} {ext} ({n} points, chunks of {chunk})");
    let mut src = LasSource::open(&path).unwrap_or_else(|e| panic!("{what}: {e}"));
    let f = Format::new(format).unwrap();
    {
        let info = src.info();
        assert_eq!(info.point_format, Some(format), "{what}");
        assert_eq!(info.point_count, Some(n as u64), "{what}");
        let v = version_for(format);
        assert_eq!(info.version, Some(format!("{}.{}", v.0, v.1)), "{what}");
        assert_eq!(
            info.format,
            if laz {
                CloudFormat::Laz
            } else {
                CloudFormat::Las
            }
        );
        assert_eq!(info.scale, Some(SCALE));
        assert_eq!(info.offset, Some(OFFSET));
        let gps = f.has_gps_time.then_some(UGps::AdjustedStandard);
        assert_eq!(info.gps_time_type, gps, "{what}");
        let names: Vec<&str> = info.extra_fields.iter().map(|s| s.as_str()).collect();
        let want: &[&str] = if extra {
            &["height_cm", "confidence"]
        } else {
            &[]
        };
        assert_eq!(names, want, "{what}");
    }
    let got = read_all(&mut src, chunk).unwrap_or_else(|e| panic!("{what}: {e}"));
    assert_eq!(got.len(), n, "{what}");
    for i in 0..n {
        let p = make_point(&f, i, extra);
        let ctx = || format!("{what}, point {i}");
        assert_eq!(got.x[i].to_bits(), p.x.to_bits(), "{}", ctx());
        assert_eq!(got.y[i].to_bits(), p.y.to_bits(), "{}", ctx());
        assert_eq!(got.z[i].to_bits(), p.z.to_bits(), "{}", ctx());
        match p.gps_time {
            Some(t) => assert_eq!(got.gps_time[i], t, "{}", ctx()),
            None => assert!(got.gps_time[i].is_nan(), "{}", ctx()),
        }
        assert_eq!(got.intensity[i], p.intensity, "{}", ctx());
        assert_eq!(
            got.classification[i],
            u8::from(p.classification),
            "{}",
            ctx()
        );
        assert_eq!(got.return_number[i], p.return_number, "{}", ctx());
        assert_eq!(got.number_of_returns[i], p.number_of_returns, "{}", ctx());
        assert_eq!(got.point_source_id[i], p.point_source_id, "{}", ctx());
        assert_eq!(got.index[i], i as u64, "{}", ctx());
        if extra {
            let (h, c) = extra_values_of(i);
            assert!((got.extra[0].values[i] - h).abs() < 1e-9, "{}", ctx());
            assert_eq!(got.extra[1].values[i], c, "{}", ctx());
        }
    }
    // After the end, reads keep returning 0.
    let mut cols = PointColumns::default();
    assert_eq!(src.read_chunk(chunk, &mut cols).unwrap(), 0);
    assert!(cols.is_empty());
}

#[test]
fn round_trip_every_point_format_las_and_laz() {
    let dir = tempfile::tempdir().unwrap();
    for format in 0..=10u8 {
        for laz in [false, true] {
            check_round_trip(dir.path(), format, laz, 1_000, format % 3 == 0, 300);
        }
    }
}

#[test]
fn round_trip_several_laz_chunks() {
    let dir = tempfile::tempdir().unwrap();
    // 50,000-point LAZ chunks: pointwise (format 1) and layered (format 7),
    // read in chunk sizes that do and do not line up with them.
    check_round_trip(dir.path(), 1, true, 120_001, false, 50_000);
    check_round_trip(dir.path(), 7, true, 120_001, true, 7_777);
    check_round_trip(dir.path(), 3, false, 120_001, true, 50_000);
}

/// `geometry_only`: the same x, y, z, GPS time and indices as a whole
/// read, for every point format, LAS and LAZ (layered LAZ skips its other
/// layers), over several LAZ chunks; the other columns stay empty, and raw
/// records are refused afterwards (their other fields were not decoded).
#[test]
fn geometry_only_reads_the_same_geometry_and_leaves_the_rest() {
    let dir = tempfile::tempdir().unwrap();
    for (format, laz, n) in (0..=10u8)
        .flat_map(|f| [(f, false, 1_000), (f, true, 1_000)])
        .chain([(6, true, 120_001), (8, true, 120_001), (3, true, 120_001)])
    {
        let ext = if laz { "laz" } else { "las" };
        let path = dir.path().join(format!("g{format}_{n}.{ext}"));
        write_cloud(&path, format, laz, n, format % 2 == 0);
        let what = format!("format {format} {ext}, {n} points");
        let whole = read_all(&mut LasSource::open(&path).unwrap(), 7_777).unwrap();
        let mut src = LasSource::open(&path).unwrap();
        src.geometry_only();
        let geo = read_all(&mut src, 7_777).unwrap_or_else(|e| panic!("{what}: {e}"));
        assert_eq!(geo.len(), n, "{what}");
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&geo.x), bits(&whole.x), "{what}");
        assert_eq!(bits(&geo.y), bits(&whole.y), "{what}");
        assert_eq!(bits(&geo.z), bits(&whole.z), "{what}");
        assert_eq!(bits(&geo.gps_time), bits(&whole.gps_time), "{what}");
        assert_eq!(geo.index, whole.index, "{what}");
        assert_eq!(whole.intensity.len(), n, "{what}");
        assert!(
            geo.intensity.is_empty() && geo.classification.is_empty(),
            "{what}"
        );
        assert!(geo.extra.iter().all(|c| c.values.is_empty()), "{what}");
        let mut again = LasSource::open(&path).unwrap();
        again.geometry_only();
        let err = again.read_raw_chunk(10, &mut Vec::new()).unwrap_err();
        assert!(err.to_string().contains("geometry_only"), "{what}: {err}");
    }
}

// ---------------------------------------------------------------- bad files

fn write_bytes(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

/// A small valid file's bytes.
fn valid_bytes(dir: &Path, format: u8, laz: bool, n: usize) -> Vec<u8> {
    let p = dir.join(format!("valid_{format}_{laz}_{n}"));
    write_cloud(&p, format, laz, n, false);
    std::fs::read(&p).unwrap()
}

/// Opening and reading everything must fail; returns the message, which
/// must name the file. A panic fails the test.
fn must_fail(path: &Path) -> String {
    let r = catch_unwind(AssertUnwindSafe(|| -> umbral::Result<usize> {
        let mut src = open_cloud(path)?;
        let mut cols = PointColumns::default();
        let mut total = 0;
        loop {
            let n = src.read_chunk(50_000, &mut cols)?;
            if n == 0 {
                return Ok(total);
            }
            total += n;
        }
    }));
    let name = path.file_name().unwrap().to_string_lossy().into_owned();
    match r {
        Ok(Err(e)) => {
            let msg = e.to_string();
            assert!(msg.contains(&name), "message does not name {name}: {msg}");
            assert_eq!(e.exit_code(), 2, "{msg}");
            msg
        }
        Ok(Ok(n)) => panic!("{name}: expected an error, read {n} points"),
        Err(_) => panic!("{name}: panicked"),
    }
}

fn put_u32(b: &mut [u8], at: usize, v: u32) {
    b[at..at + 4].copy_from_slice(&v.to_le_bytes());
}

#[test]
fn header_claiming_four_billion_points() {
    let dir = tempfile::tempdir().unwrap();
    let mut b = valid_bytes(dir.path(), 0, false, 10);
    let size = b.len();
    put_u32(&mut b, 107, 4_000_000_000);
    let p = write_bytes(dir.path(), "billions.las", &b);
    let msg = must_fail(&p);
    assert!(
        msg.contains(&format!(
            "header says 4000000000 points of 20 bytes (needs 80000000000 bytes after offset 227) but the file has {size} bytes"
        )),
        "{msg}"
    );
    // The same lie in a LAZ header is caught by the chunk table.
    let mut b = valid_bytes(dir.path(), 1, true, 10);
    put_u32(&mut b, 107, 4_000_000_000);
    let p = write_bytes(dir.path(), "billions.laz", &b);
    let msg = must_fail(&p);
    assert!(msg.contains("header says 4000000000 points"), "{msg}");
}

#[test]
fn truncated_las() {
    let dir = tempfile::tempdir().unwrap();
    let b = valid_bytes(dir.path(), 1, false, 100);
    let cut = 227 + 28 * 40 + 5;
    let p = write_bytes(dir.path(), "truncated.las", &b[..cut]);
    let msg = must_fail(&p);
    assert!(msg.contains("header says 100 points of 28 bytes"), "{msg}");
    assert!(msg.contains("room for 40 whole points"), "{msg}");
    // Cut inside the header.
    let p = write_bytes(dir.path(), "stub.las", &b[..100]);
    let msg = must_fail(&p);
    assert!(msg.contains("too short"), "{msg}");
}

#[test]
fn vlr_running_past_the_end_of_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let mut b = valid_bytes(dir.path(), 0, false, 3);
    // Append a VLR header claiming 60,000 bytes and announce it.
    let mut vlr = vec![0u8; 54];
    vlr[2..11].copy_from_slice(b"LASF_Spec");
    vlr[18..20].copy_from_slice(&4u16.to_le_bytes());
    vlr[20..22].copy_from_slice(&60_000u16.to_le_bytes());
    let mut c = b[..227].to_vec();
    c.extend(&vlr);
    c.extend(&b[227..]);
    put_u32(&mut c, 100, 1);
    put_u32(&mut c, 96, 227 + 54);
    let p = write_bytes(dir.path(), "long_vlr.las", &c);
    let msg = must_fail(&p);
    assert!(
        msg.contains("VLR 0") && msg.contains("past the end of the file"),
        "{msg}"
    );

    // Four billion VLRs.
    put_u32(&mut b, 100, u32::MAX);
    let p = write_bytes(dir.path(), "many_vlrs.las", &b);
    let msg = must_fail(&p);
    assert!(msg.contains("header says 4294967295 VLRs"), "{msg}");
}

#[test]
fn evlr_running_past_the_end_of_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let mut b = valid_bytes(dir.path(), 6, false, 3);
    let end = b.len() as u64;
    let mut evlr = vec![0u8; 60];
    evlr[2..17].copy_from_slice(b"LASF_Projection");
    evlr[18..20].copy_from_slice(&2112u16.to_le_bytes());
    evlr[20..28].copy_from_slice(&(u64::MAX / 2).to_le_bytes());
    b.extend(&evlr);
    b[235..243].copy_from_slice(&end.to_le_bytes());
    put_u32(&mut b, 243, 1);
    let p = write_bytes(dir.path(), "long_evlr.las", &b);
    let msg = must_fail(&p);
    assert!(
        msg.contains("EVLR 0") && msg.contains("past the end of the file"),
        "{msg}"
    );
    // Billions of EVLRs.
    put_u32(&mut b, 243, u32::MAX);
    let p = write_bytes(dir.path(), "many_evlrs.las", &b);
    must_fail(&p);
}

#[test]
fn zero_scale_factor() {
    let dir = tempfile::tempdir().unwrap();
    let mut b = valid_bytes(dir.path(), 1, false, 3);
    b[139..147].copy_from_slice(&0f64.to_le_bytes());
    let p = write_bytes(dir.path(), "zero_scale.las", &b);
    let msg = must_fail(&p);
    assert!(msg.contains("y scale factor is 0"), "{msg}");
}

#[test]
fn empty_file_and_wrong_signature() {
    let dir = tempfile::tempdir().unwrap();
    let p = write_bytes(dir.path(), "empty.las", b"");
    assert!(must_fail(&p).contains("file is empty"));
    let e = LasSource::open(&p).err().expect("error").to_string();
    assert!(
        e.contains("empty.las") && e.contains("file is empty"),
        "{e}"
    );

    let mut b = valid_bytes(dir.path(), 0, false, 3);
    b[..4].copy_from_slice(b"LASX");
    let p = write_bytes(dir.path(), "not_lasf.las", &b);
    assert!(must_fail(&p).contains("\"LASF\" signature"));
    let e = LasSource::open(&p).err().expect("error").to_string();
    assert!(
        e.contains("not_lasf.las") && e.contains("\"LASF\" signature"),
        "{e}"
    );
}

#[test]
fn unknown_format_and_short_records() {
    let dir = tempfile::tempdir().unwrap();
    let mut b = valid_bytes(dir.path(), 0, false, 3);
    b[104] = 11;
    let p = write_bytes(dir.path(), "format11.las", &b);
    assert!(must_fail(&p).contains("unknown point data record format 11"));
    let mut b = valid_bytes(dir.path(), 1, false, 3);
    b[105..107].copy_from_slice(&20u16.to_le_bytes());
    let p = write_bytes(dir.path(), "short_records.las", &b);
    assert!(must_fail(&p).contains("shorter than the 28 bytes of point format 1"));
    let mut b = valid_bytes(dir.path(), 1, false, 3);
    b[25] = 9;
    let p = write_bytes(dir.path(), "version19.las", &b);
    assert!(must_fail(&p).contains("unsupported LAS version 1.9"));
}

fn chunk_table_offset(b: &[u8]) -> usize {
    let start = u32::from_le_bytes(b[96..100].try_into().unwrap()) as usize;
    i64::from_le_bytes(b[start..start + 8].try_into().unwrap()) as usize
}

#[test]
fn truncated_laz_reports_where_it_broke() {
    let dir = tempfile::tempdir().unwrap();
    let b = valid_bytes(dir.path(), 1, true, 120_001);
    let table = chunk_table_offset(&b);
    let start = u32::from_le_bytes(b[96..100].try_into().unwrap()) as usize;
    let data = table - start;
    // Cuts in the header, at the data start and in each chunk.
    let cuts = [
        150,
        start + 4,
        start + 8 + data / 6,
        start + data / 2,
        start + 5 * data / 6,
        table - 1,
    ];
    for (k, cut) in cuts.iter().enumerate() {
        let p = write_bytes(dir.path(), &format!("cut{k}.laz"), &b[..*cut]);
        let msg = must_fail(&p);
        if *cut > start + 8 + data / 2 {
            // The first chunk decoded: the message says where it stopped.
            assert!(msg.contains("stopped at point"), "cut {cut}: {msg}");
        }
    }
    // Cuts in the chunk table: the point data is whole, so either an error
    // or, reading without the table, every point.
    for (k, cut) in [table, table + 4, table + 9, b.len() - 1]
        .iter()
        .enumerate()
    {
        let name = format!("cut_table{k}.laz");
        let p = write_bytes(dir.path(), &name, &b[..*cut]);
        let r = catch_unwind(AssertUnwindSafe(|| {
            let mut src = LasSource::open(&p)?;
            read_all(&mut src, 50_000)
        }));
        match r {
            Ok(Ok(all)) => assert_eq!(all.len(), 120_001, "{name}"),
            Ok(Err(e)) => assert!(e.to_string().contains(&name), "{e}"),
            Err(_) => panic!("{name} panicked"),
        }
    }
}

#[test]
fn forged_laz_chunk_tables_do_not_allocate() {
    let dir = tempfile::tempdir().unwrap();
    let b = valid_bytes(dir.path(), 1, true, 120_001);
    let table = chunk_table_offset(&b);

    // A chunk count of 4 billion: the table is ignored and the fixed-size
    // chunks are decoded without it.
    let mut c = b.clone();
    put_u32(&mut c, table + 4, u32::MAX);
    let p = write_bytes(dir.path(), "many_chunks.laz", &c);
    let mut src = LasSource::open(&p).expect("readable without its table");
    assert_eq!(read_all(&mut src, 50_000).unwrap().len(), 120_001);

    // A table whose byte counts exceed the file, written with laz itself.
    let mut forged = laz::laszip::ChunkTable::with_capacity(3);
    for _ in 0..3 {
        forged.push(laz::laszip::ChunkTableEntry {
            point_count: 50_000,
            byte_count: 4_000_000_000,
        });
    }
    let vlr = laz::LazVlrBuilder::default()
        .with_point_format(1, 0)
        .unwrap()
        .build();
    let mut c = b[..table].to_vec();
    forged.write_to(&mut c, &vlr).unwrap();
    let p = write_bytes(dir.path(), "huge_chunks.laz", &c);
    let mut src = LasSource::open(&p).expect("readable without its table");
    assert_eq!(read_all(&mut src, 50_000).unwrap().len(), 120_001);

    // COPC: variable-size layered chunks, which store their own point
    // counts, so a forged table count is survivable too.
    let corpus = concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/data/compat/");
    let mut c = std::fs::read(format!("{corpus}las-rs/tests/data/autzen.copc.laz")).unwrap();
    let table = chunk_table_offset(&c);
    put_u32(&mut c, table + 4, u32::MAX);
    let p = write_bytes(dir.path(), "copc_many_chunks.laz", &c);
    let mut src = LasSource::open(&p).expect("readable without its table");
    let all = read_all(&mut src, 50_000).unwrap();
    assert_eq!(all.len(), 107);
    assert_eq!(
        format!("{:.4} {:.4} {:.4}", all.x[0], all.y[0], all.z[0]),
        "638433.0700 849326.8000 425.5100"
    );
}

#[test]
fn corrupt_laz_data_never_panics() {
    let dir = tempfile::tempdir().unwrap();
    let b = valid_bytes(dir.path(), 3, true, 60_000);
    let table = chunk_table_offset(&b);
    let start = u32::from_le_bytes(b[96..100].try_into().unwrap()) as usize;
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    for k in 0..24 {
        let mut c = b.clone();
        for _ in 0..(1 + k % 4) {
            let at = start + 8 + (next() as usize) % (table - start - 8);
            c[at] ^= (next() as u8) | 1;
        }
        let p = write_bytes(dir.path(), &format!("corrupt{k}.laz"), &c);
        let r = catch_unwind(AssertUnwindSafe(|| {
            let mut src = LasSource::open(&p)?;
            read_all(&mut src, 50_000)
        }));
        match r {
            Ok(Ok(all)) => assert_eq!(all.len(), 60_000),
            Ok(Err(e)) => assert!(e.to_string().contains(&format!("corrupt{k}.laz")), "{e}"),
            Err(_) => panic!("corrupt{k}.laz panicked"),
        }
    }
}

#[test]
fn errors_are_sticky_and_zero_max_reads_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let b = valid_bytes(dir.path(), 1, true, 120_001);
    let table = chunk_table_offset(&b);
    let p = write_bytes(dir.path(), "sticky.laz", &b[..table - 10]);
    let mut src = LasSource::open(&p).expect("opens; breaks later");
    let mut cols = PointColumns::default();
    assert_eq!(src.read_chunk(0, &mut cols).unwrap(), 0);
    let mut first_err = None;
    for _ in 0..5 {
        if let Err(e) = src.read_chunk(50_000, &mut cols) {
            first_err = Some(e.to_string());
            break;
        }
    }
    let first_err = first_err.expect("an error before the end");
    let again = src.read_chunk(50_000, &mut cols).unwrap_err().to_string();
    assert_eq!(first_err, again);
    assert!(cols.is_empty());
}

/// A one-byte corruption of a corpus COPC file that makes the laz crate
/// panic ("attempt to multiply with overflow") when overflow checks are on.
fn laz_panic_file(dir: &Path) -> PathBuf {
    let corpus = concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/data/compat/");
    let mut c = std::fs::read(format!("{corpus}las-rs/tests/data/autzen.copc.laz")).unwrap();
    c[3554] = 96;
    write_bytes(dir, "laz_panic.copc.laz", &c)
}

fn read_laz_panic_file(dir: &Path) -> umbral::Result<PointColumns> {
    let mut src = LasSource::open(&laz_panic_file(dir))?;
    read_all(&mut src, 50_000)
}

#[test]
fn laz_crate_panic_becomes_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let r = catch_unwind(AssertUnwindSafe(|| read_laz_panic_file(dir.path())));
    match r {
        Err(_) => panic!("the panic escaped"),
        Ok(Ok(all)) => {
            // Without overflow checks the corrupt chunk may decode to junk.
            let checks_on = cfg!(debug_assertions);
            assert!(!checks_on, "read {} points", all.len());
        }
        Ok(Err(e)) => {
            let msg = e.to_string();
            assert!(msg.contains("laz_panic.copc.laz"), "{msg}");
            if cfg!(debug_assertions) {
                assert!(msg.contains("laz crate panic"), "{msg}");
                assert!(msg.contains("points 0 to 106"), "{msg}");
            }
        }
    }
}

/// The caught panic must not print the default panic message: the test
/// binary runs itself on the panicking file and looks at its stderr.
#[test]
fn caught_panics_print_nothing() {
    if std::env::var_os("UMBRAL_PANIC_CHILD").is_some() {
        let dir = tempfile::tempdir().unwrap();
        let r = read_laz_panic_file(dir.path());
        println!("CHILD_DONE ok={}", r.is_ok());
        return;
    }
    let out = std::process::Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            "caught_panics_print_nothing",
            "--nocapture",
            "--test-threads=1",
        ])
        .env("UMBRAL_PANIC_CHILD", "1")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "child failed: {stdout}\n{stderr}");
    assert!(stdout.contains("CHILD_DONE"), "{stdout}");
    assert!(
        !stderr.contains("panicked"),
        "panic message printed: {stderr}"
    );
    assert!(
        !stdout.contains("panicked"),
        "panic message printed: {stdout}"
    );
}

#[test]
fn las14_point_count_prefers_the_64_bit_field() {
    let dir = tempfile::tempdir().unwrap();
    let b = valid_bytes(dir.path(), 6, false, 3);
    let count_at = |b: &[u8]| {
        (
            u32::from_le_bytes(b[107..111].try_into().unwrap()),
            u64::from_le_bytes(b[247..255].try_into().unwrap()),
        )
    };
    assert_eq!(count_at(&b).1, 3);
    // A legacy count that disagrees: the LAS 1.4 count wins.
    let mut c = b.clone();
    put_u32(&mut c, 107, 5);
    let p = write_bytes(dir.path(), "legacy5.las", &c);
    let mut src = LasSource::open(&p).unwrap();
    assert_eq!(src.info().point_count, Some(3));
    assert_eq!(src.info().legacy_point_count, Some(5));
    assert_eq!(read_all(&mut src, 10).unwrap().len(), 3);
    // No LAS 1.4 count: the legacy one is used.
    let mut c = b.clone();
    put_u32(&mut c, 107, 3);
    c[247..255].copy_from_slice(&0u64.to_le_bytes());
    let p = write_bytes(dir.path(), "legacy_only.las", &c);
    let mut src = LasSource::open(&p).unwrap();
    assert_eq!(src.info().point_count, Some(3));
    assert_eq!(read_all(&mut src, 2).unwrap().len(), 3);
    // GPS week time when global encoding bit 0 is clear.
    let mut c = b.clone();
    c[6] &= !1;
    let p = write_bytes(dir.path(), "week.las", &c);
    let src = LasSource::open(&p).unwrap();
    assert_eq!(src.info().gps_time_type, Some(UGps::WeekSeconds));
}
