//! The MLS trajectory reader, on hand-made files.

use std::path::{Path, PathBuf};
use umbral::io::trajectory::{
    read_trajectory, ColumnMap, ColumnRef, TimeGap, Trajectory, TrajectoryOptions,
};
use umbral::Error;

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn read(dir: &Path, name: &str, text: &str) -> Trajectory {
    let p = write(dir, name, text);
    read_trajectory(&p, &TrajectoryOptions::default()).unwrap_or_else(|e| panic!("{name}: {e}"))
}

fn read_with(dir: &Path, name: &str, text: &str, opts: &TrajectoryOptions) -> Trajectory {
    let p = write(dir, name, text);
    read_trajectory(&p, opts).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// The error message of reading `text`; it must name the file.
fn err_with(dir: &Path, name: &str, text: &str, opts: &TrajectoryOptions) -> String {
    let p = write(dir, name, text);
    match read_trajectory(&p, opts) {
        Ok(t) => panic!("{name}: read {} points without error", t.points.len()),
        Err(e) => {
            assert!(matches!(e, Error::BadInput { .. }), "{name}: {e:?}");
            let s = e.to_string();
            assert!(s.contains(name), "message does not name the file: {s}");
            s
        }
    }
}

fn err(dir: &Path, name: &str, text: &str) -> String {
    err_with(dir, name, text, &TrajectoryOptions::default())
}

fn map(s: &str) -> TrajectoryOptions {
    TrajectoryOptions {
        columns: Some(ColumnMap::parse(s).unwrap()),
        ..Default::default()
    }
}

/// Checks the three samples every positive test file holds.
fn check_three(t: &Trajectory) {
    assert_eq!(t.points.len(), 3);
    assert!(t.has_time);
    let p = &t.points;
    assert_eq!([p[0].time, p[1].time, p[2].time], [100.0, 100.01, 100.02]);
    assert_eq!([p[0].x, p[1].x, p[2].x], [651000.5, 651000.75, 651001.0]);
    assert_eq!(
        [p[0].y, p[1].y, p[2].y],
        [6862000.25, 6862000.5, 6862000.75]
    );
    assert_eq!([p[0].z, p[1].z, p[2].z], [35.0, 35.125, 35.25]);
    assert!(t.gaps.is_empty());
}

const ROWS: [[&str; 7]; 3] = [
    [
        "100.0",
        "651000.5",
        "6862000.25",
        "35.0",
        "0.5",
        "-1.0",
        "90.0",
    ],
    [
        "100.01",
        "651000.75",
        "6862000.5",
        "35.125",
        "0.6",
        "-1.1",
        "90.5",
    ],
    [
        "100.02",
        "651001.0",
        "6862000.75",
        "35.25",
        "0.7",
        "-1.2",
        "91.0",
    ],
];

fn table(sep: &str, ncols: usize, header: Option<&str>) -> String {
    let mut s = String::new();
    if let Some(h) = header {
        s += h;
        s += "\n";
    }
    for r in ROWS {
        s += &r[..ncols].join(sep);
        s += "\n";
    }
    s
}

#[test]
fn each_delimiter_with_and_without_header() {
    let dir = tempfile::tempdir().unwrap();
    for (sep, name, want) in [
        (",", "comma", ','),
        (";", "semi", ';'),
        ("\t", "tab", '\t'),
        ("   ", "spaces", ' '),
        (" \t ", "mixed", '\t'),
    ] {
        let t = read(dir.path(), &format!("{name}.txt"), &table(sep, 4, None));
        check_three(&t);
        assert_eq!(t.delimiter, want, "{name}");
        assert!(!t.has_header);
        assert!(t
            .points
            .iter()
            .all(|p| p.roll.is_none() && p.heading.is_none()));

        let h = ["time", "x", "y", "z", "roll", "pitch", "heading"].join(sep);
        let t = read(
            dir.path(),
            &format!("{name}_h.csv"),
            &table(sep, 7, Some(&h)),
        );
        check_three(&t);
        assert!(t.has_header);
        assert_eq!(t.delimiter, want, "{name}");
        assert_eq!(t.points[2].roll, Some(0.7));
        assert_eq!(t.points[2].pitch, Some(-1.2));
        assert_eq!(t.points[2].heading, Some(91.0));
    }
    // Spaces around comma-separated fields, a trailing comma.
    let t = read(
        dir.path(),
        "loose.csv",
        "100.0 , 651000.5, 6862000.25 ,35.0,\n100.01,651000.75,6862000.5,35.125,\n\
         100.02,651001.0,6862000.75,35.25,\n",
    );
    check_three(&t);
    assert_eq!(t.columns.to_string(), "time=0,x=1,y=2,z=3");
    for h in ["time,x,y,z", "time,x,y,z,"] {
        let text = format!("{h}\n{}", table(",", 4, None).replace('\n', ",\n"));
        let t = read(dir.path(), "trailing.csv", &text);
        check_three(&t);
        assert!(t.has_header);
    }
}

#[test]
fn bom_crlf_comments_and_blank_lines() {
    let dir = tempfile::tempdir().unwrap();
    let text = format!(
        "\u{feff}# exported trajectory\r\n\r\n{}",
        table(",", 4, Some("Time,X,Y,Z")).replace('\n', "\r\n\r\n# c\r\n")
    );
    let t = read(dir.path(), "bom.csv", &text);
    check_three(&t);
    let t = read(
        dir.path(),
        "bom2.csv",
        &format!("\u{feff}{}", table(";", 4, None)),
    );
    check_three(&t);
}

#[test]
fn header_aliases_units_and_ignored_columns() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        "gps_time,easting,northing,height",
        "GPSTime;Easting;Northing;Altitude",
        "gpstime\te\tn\talt",
        "t x y elevation",
        "timestamp,East,North,Z",
        "%time,x,y,z",
        "\"Time [s]\",\"X (m)\",\"Y (m)\",\"Z (m)\"",
        "TIME,EASTING,NORTHING,ELEVATION",
    ];
    for (i, h) in cases.iter().enumerate() {
        let sep = if h.contains(';') {
            ";"
        } else if h.contains('\t') {
            "\t"
        } else if h.contains(',') {
            ","
        } else {
            " "
        };
        let t = read(
            dir.path(),
            &format!("alias{i}.txt"),
            &table(sep, 4, Some(h)),
        );
        check_three(&t);
        assert_eq!(
            t.columns,
            ColumnMap::parse("time=0,x=1,y=2,z=3").unwrap(),
            "{h}"
        );
    }
    // Angles by alias, columns out of order, an unknown column ignored.
    let text = "quality,yaw,Roll,PITCH,alt,north,east,gps_time\n\
                good,90.0,0.5,-1.0,35.0,6862000.25,651000.5,100.0\n\
                good,90.5,0.6,-1.1,35.125,6862000.5,651000.75,100.01\n\
                bad,91.0,0.7,-1.2,35.25,6862000.75,651001.0,100.02\n";
    let t = read(dir.path(), "order.csv", text);
    check_three(&t);
    assert_eq!(t.points[0].heading, Some(90.0));
    assert_eq!(t.points[1].roll, Some(0.6));
    assert_eq!(t.points[2].pitch, Some(-1.2));
    assert_eq!(
        t.columns,
        ColumnMap::parse("time=7,x=6,y=5,z=4,roll=2,pitch=3,heading=1").unwrap()
    );
    let t = read(
        dir.path(),
        "azimuth.txt",
        &table(" ", 5, Some("t e n z azimuth")),
    );
    assert_eq!(t.points[0].heading, Some(0.5));
    assert_eq!(t.points[0].roll, None);
}

#[test]
fn positional_columns_without_header() {
    let dir = tempfile::tempdir().unwrap();
    for n in 4..=7 {
        let t = read(dir.path(), &format!("pos{n}.txt"), &table(" ", n, None));
        check_three(&t);
        let p = t.points[0];
        assert_eq!(p.roll, (n >= 5).then_some(0.5));
        assert_eq!(p.pitch, (n >= 6).then_some(-1.0));
        assert_eq!(p.heading, (n >= 7).then_some(90.0));
    }
    // A text column in the data is not mistaken for a header.
    let text = "100.0,651000.5,6862000.25,35.0,OK\n100.01,651000.75,6862000.5,35.125,OK\n\
                100.02,651001.0,6862000.75,35.25,LOST\n";
    let e = err(dir.path(), "status.csv", text);
    assert!(
        e.contains("line 1: the roll (column 4) value \"OK\" is not a number"),
        "{e}"
    );
    let t = read_with(dir.path(), "status2.csv", text, &map("time=0,x=1,y=2,z=3"));
    check_three(&t);
    assert!(!t.has_header);
}

#[test]
fn column_map_override() {
    let dir = tempfile::tempdir().unwrap();
    // By position, skipping a header and unused columns.
    let text = "id,GPSTime,Easting,Northing,H,Heading\n\
                a,100.0,651000.5,6862000.25,35.0,90\n\
                b,100.01,651000.75,6862000.5,35.125,91\n\
                c,100.02,651001.0,6862000.75,35.25,92\n";
    let t = read_with(
        dir.path(),
        "map_idx.csv",
        text,
        &map("time=1,x=2,y=3,z=4,heading=5"),
    );
    check_three(&t);
    assert!(t.has_header);
    assert_eq!(t.points[2].heading, Some(92.0));
    // By header name (case-insensitive).
    let t = read_with(
        dir.path(),
        "map_name.csv",
        text,
        &map("time=gpstime,x=Easting,y=NORTHING,z=h"),
    );
    check_three(&t);
    assert_eq!(t.points[0].heading, None);
    assert_eq!(t.columns, ColumnMap::parse("time=1,x=2,y=3,z=4").unwrap());
    // Without the map the header lacks z ("H" is no alias).
    let e = err(dir.path(), "nomap.csv", text);
    assert!(e.contains("the header (line 1) has no z column"), "{e}");
    assert!(e.contains("--traj-columns"), "{e}");
    // Map errors against the file.
    let e = err_with(dir.path(), "m1.csv", text, &map("time=1,x=2,y=3,z=9"));
    assert!(
        e.contains("puts z in column 9") && e.contains("line 2 has only 6 columns"),
        "{e}"
    );
    let e = err_with(dir.path(), "m2.csv", text, &map("time=1,x=2,y=3,z=Up"));
    assert!(
        e.contains("\"Up\"") && e.contains("header (line 1) has no such column"),
        "{e}"
    );
    let e = err_with(
        dir.path(),
        "m3.txt",
        &table(" ", 4, None),
        &map("time=T,x=1,y=2,z=3"),
    );
    assert!(e.contains("no header line"), "{e}");
    // Explicit delimiter.
    let opts = TrajectoryOptions {
        delimiter: Some('|'),
        ..Default::default()
    };
    let t = read_with(dir.path(), "pipe.txt", &table("|", 4, None), &opts);
    check_three(&t);
    assert_eq!(t.delimiter, '|');
}

#[test]
fn path_without_time() {
    let dir = tempfile::tempdir().unwrap();
    let text = "0 0 10\n3 4 10\n3 10 11\n";
    let e = err(dir.path(), "axis.txt", text);
    assert!(e.contains("line 1 has 3 columns, read as x y z"), "{e}");
    assert!(
        e.contains("--traj-no-time") && e.contains("--traj-columns"),
        "{e}"
    );
    let opts = TrajectoryOptions {
        allow_no_time: true,
        ..Default::default()
    };
    let t = read_with(dir.path(), "axis.txt", text, &opts);
    assert!(!t.has_time);
    assert_eq!(t.points.len(), 3);
    assert!(t.points.iter().all(|p| p.time.is_nan()));
    assert_eq!(t.time_range(), None);
    assert_eq!(t.length_m(), 11.0);
    let b = t.bounds();
    assert_eq!((b.min, b.max), ([0.0, 0.0, 10.0], [3.0, 10.0, 11.0]));
    assert_eq!(t.columns.time, None);
    // A header without time, and a map without time.
    let e = err(dir.path(), "axis_h.csv", "x,y,z\n0,0,0\n1,1,1\n");
    assert!(
        e.contains("the header (line 1: x, y, z) has no time column"),
        "{e}"
    );
    let t = read_with(dir.path(), "axis_h.csv", "x,y,z\n0,0,0\n1,1,1\n", &opts);
    assert!(t.has_header && !t.has_time);
    let e = err_with(
        dir.path(),
        "axis_m.txt",
        &table(" ", 4, None),
        &map("x=1,y=2,z=3"),
    );
    assert!(e.contains("the column map gives no time column"), "{e}");
    // Times need not increase without time: a path may come back on itself.
    let t = read_with(dir.path(), "back.txt", "0 0 0\n1 0 0\n0 0 0\n", &opts);
    assert_eq!(t.length_m(), 2.0);
}

#[test]
fn helpers_and_gaps() {
    let dir = tempfile::tempdir().unwrap();
    let text = "time x y z\n10 0 0 1\n10.5 3 4 2\n12 3 4 0\n12.1 6 8 5\n20 6 8 5\n";
    let t = read(dir.path(), "gaps.txt", text);
    assert_eq!(t.time_range(), Some((10.0, 20.0)));
    assert_eq!(t.length_m(), 10.0);
    let b = t.bounds();
    assert_eq!((b.min, b.max), ([0.0, 0.0, 0.0], [6.0, 8.0, 5.0]));
    assert_eq!(
        t.gaps,
        [
            TimeGap {
                start: 10.5,
                end: 12.0,
                line: 4
            },
            TimeGap {
                start: 12.1,
                end: 20.0,
                line: 6
            }
        ]
    );
    assert!((t.gaps[1].duration_s() - 7.9).abs() < 1e-12);
    let opts = TrajectoryOptions {
        max_gap_s: 5.0,
        ..Default::default()
    };
    let t = read_with(dir.path(), "gaps.txt", text, &opts);
    assert_eq!(t.gaps.len(), 1);
    assert_eq!(t.gaps[0].line, 6);
    // A bad max_gap_s is a usage error.
    for bad in [0.0, -1.0, f64::NAN] {
        let opts = TrajectoryOptions {
            max_gap_s: bad,
            ..Default::default()
        };
        let e = read_trajectory(&dir.path().join("gaps.txt"), &opts).unwrap_err();
        assert!(matches!(e, Error::Usage(_)), "{e}");
    }
}

#[test]
fn time_must_strictly_increase() {
    let dir = tempfile::tempdir().unwrap();
    let e = err(
        dir.path(),
        "dup.txt",
        "# t x y z\n100.5 0 0 0\n100.75 1 0 0\n\n100.75 2 0 0\n",
    );
    assert!(
        e.contains("line 5: time 100.75 repeats time 100.75 on line 3"),
        "{e}"
    );
    assert!(
        e.contains("strictly increase") && e.contains("not sorted"),
        "{e}"
    );
    let e = err(
        dir.path(),
        "back.csv",
        "time,x,y,z\n1,0,0,0\n2,0,0,0\n3,0,0,0\n2.5,0,0,0\n",
    );
    assert!(
        e.contains("line 5: time 2.5 is earlier than time 3 on line 4"),
        "{e}"
    );
}

#[test]
fn validation_errors_name_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let cases: &[(&str, &str, &str)] = &[
        ("empty.txt", "", "holds no trajectory samples"),
        (
            "comments.txt",
            "# nothing\n\n# here\n",
            "holds no trajectory samples",
        ),
        (
            "header_only.csv",
            "time,x,y,z\n",
            "has a header (line 1) but no trajectory samples",
        ),
        (
            "one.txt",
            "# c\n1 2 3 4\n",
            "holds only one trajectory sample (line 2)",
        ),
        (
            "count.txt",
            "1 2 3 4\n2 3 4 5\n3 4 5\n",
            "line 3 has 3 columns, expected 4 as on line 1",
        ),
        (
            "count2.csv",
            "t,x,y,z\n1,2,3,4\n2,3,4,5,6\n",
            "line 3 has 5 columns, expected 4 as on line 2",
        ),
        (
            "nan.txt",
            "1 2 3 4\n2 nan 4 5\n",
            "line 2: the x (column 1) value \"nan\" is not finite",
        ),
        (
            "inf.csv",
            "time,x,y,z\n1,2,3,4\ninf,3,4,5\n",
            "line 3: the time (column 0, \"time\") value \"inf\" is not finite",
        ),
        (
            "angle.txt",
            "1 2 3 4 5 6 NaN\n2 3 4 5 6 7 8\n",
            "line 1: the heading (column 6) value \"NaN\" is not finite",
        ),
        (
            "text.txt",
            "1 2 3 4\n2 3 four 5\n",
            "line 2: the y (column 2) value \"four\" is not a number",
        ),
        (
            "decimal.csv",
            "1;2,5;3;4\n2;3,5;4;5\n",
            "line 1: the x (column 1) value \"2,5\" is not a number (decimal commas",
        ),
        (
            "eight.txt",
            "1 2 3 4 5 6 7 8\n2 3 4 5 6 7 8 9\n",
            "line 1 has 8 columns and the file has no header",
        ),
        (
            "two.txt",
            "1 2\n3 4\n",
            "line 1 has 2 columns and the file has no header",
        ),
        (
            "hdr_count.csv",
            "time,x,y\n1,2,3,4\n2,3,4,5\n",
            "the header (line 1) has 3 columns but line 2 has 4",
        ),
        (
            "two_times.csv",
            "time,gps_time,x,y,z\n1,1,2,3,4\n2,2,3,4,5\n",
            "two time columns, \"time\" (column 0) and \"gps_time\" (column 1)",
        ),
        ("binary.txt", "1 2 3 4\n\u{0}\u{ff}", "line 2"),
    ];
    for (name, text, want) in cases {
        let e = err(dir.path(), name, text);
        assert!(e.contains(want), "{name}: {e}");
    }
    // Non-UTF-8 bytes.
    let p = dir.path().join("latin1.txt");
    std::fs::write(&p, b"1 2 3 4\n2 3 4 5 \xe9\n").unwrap();
    let e = read_trajectory(&p, &TrajectoryOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("latin1.txt") && e.contains("line 2 is not UTF-8"),
        "{e}"
    );
    // A NaN or text in an unused column is fine.
    let t = read_with(
        dir.path(),
        "unused.csv",
        "time,x,y,z,speed,note\n1,2,3,4,nan,\n2,3,4,5,n/a,ok\n",
        &TrajectoryOptions::default(),
    );
    assert_eq!(t.points.len(), 2);
    // A missing file and a directory.
    let e = read_trajectory(
        &dir.path().join("missing.csv"),
        &TrajectoryOptions::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("missing.csv"), "{e}");
    let e = read_trajectory(dir.path(), &TrajectoryOptions::default()).unwrap_err();
    assert!(e.to_string().contains("directory"), "{e}");
}

#[test]
fn resolved_columns_are_reported() {
    let dir = tempfile::tempdir().unwrap();
    let t = read(dir.path(), "r.txt", &table(" ", 7, None));
    assert_eq!(t.columns.time, Some(ColumnRef::Index(0)));
    assert_eq!(t.columns.heading, Some(ColumnRef::Index(6)));
    assert_eq!(
        t.columns.to_string(),
        "time=0,x=1,y=2,z=3,roll=4,pitch=5,heading=6"
    );
    assert_eq!(t.path, dir.path().join("r.txt"));
}
