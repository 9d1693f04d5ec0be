//! `report.html` in a real browser: headless Chromium (Debian's `chromium`)
//! loads the written report from disk, with every load from outside the
//! file forbidden by the page's own policy, and dumps the DOM after the
//! page's self-check has run. The test checks that the page loaded without
//! console errors, that the self-check passed (every marker leads to a
//! rendered card with its picture) and that every entrance has its card and
//! its map marker.
//!
//! Chromium missing is a failure, not a skip: CI installs it (`.ci/run`).
//! Set `UMBRAL_SKIP_CHROMIUM=1` to skip on a machine without it, and
//! `UMBRAL_CHROMIUM=/path` to use another binary. `UMBRAL_REPORT_KEEP=DIR`
//! keeps the reports written (to look at them).

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use umbral::entrance::{
    Entrance, EntranceKind, ProfilePoint, Ramp, ReportInput, Riser, StreetStats, Verdict,
};
use umbral::model::Side;

/// A small deterministic generator (no dependency): xorshift64*.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn noise(&mut self, sd: f64) -> f64 {
        (self.next() + self.next() + self.next() - 1.5) * 2.0 * sd
    }
}

/// The surface height at `across` m from the façade of an entrance with
/// these risers (from the sidewalk inwards) and ramp (below the risers).
fn surface(risers: &[Riser], ramp: Option<&Ramp>, across: f64) -> f64 {
    let top = risers.iter().map(|r| r.offset_m).fold(0.0, f64::max);
    let mut z = match ramp {
        Some(r) if across < top + r.length_m => {
            r.rise_m * ((top + r.length_m - across) / r.length_m).min(1.0)
        }
        _ => 0.0,
    };
    for r in risers {
        if across < r.offset_m {
            z += r.height_m;
        }
    }
    z
}

/// One entrance of the synthetic street, shaped by `k` (cycles through the
/// kinds and verdicts), at station `s` along a street running east then
/// bending north-east.
fn entrance(id: u32, k: u32, s: f64, rng: &mut Rng) -> Entrance {
    let side = if k.is_multiple_of(2) {
        Side::Left
    } else {
        Side::Right
    };
    let (kind, risers, ramp, verdict) = match k % 6 {
        0 => (EntranceKind::Level, vec![], None, Verdict::Accessible),
        1 => (
            EntranceKind::SingleStep,
            vec![(0.045, 0.25)],
            None,
            Verdict::Inaccessible,
        ),
        2 => (
            EntranceKind::Stairs,
            vec![(0.16, 0.9), (0.155, 0.6), (0.15, 0.3)],
            None,
            Verdict::Inaccessible,
        ),
        3 => (
            EntranceKind::Ramp,
            vec![],
            Some((6.5, 1.4)),
            Verdict::Accessible,
        ),
        4 => (
            EntranceKind::StepAndRamp,
            vec![(0.03, 0.2)],
            Some((8.0, 1.0)),
            Verdict::Inaccessible,
        ),
        _ => (EntranceKind::Level, vec![], None, Verdict::Undetermined),
    };
    let risers: Vec<Riser> = risers
        .into_iter()
        .map(|(h, o)| Riser {
            height_m: h,
            offset_m: o,
            width_m: 1.1,
        })
        .collect();
    let ramp = ramp.map(|(slope, len): (f64, f64)| Ramp {
        slope_pct: slope,
        length_m: len,
        rise_m: slope / 100.0 * len,
    });
    let total =
        risers.iter().map(|r| r.height_m).sum::<f64>() + ramp.as_ref().map_or(0.0, |r| r.rise_m);
    let profile_points = (0..160)
        .map(|i| {
            let across = -0.3 + i as f64 * 0.018 + rng.noise(0.004);
            let up = surface(&risers, ramp.as_ref(), across) + rng.noise(0.003);
            ProfilePoint {
                across: across as f32,
                up: up as f32,
            }
        })
        .collect();
    let (c, d) = street_at(s, side);
    let centre = [c[0], c[1], 50.0];
    let span = [
        [c[0] - 0.55 * d[0], c[1] - 0.55 * d[1], 50.0],
        [c[0] + 0.55 * d[0], c[1] + 0.55 * d[1], 50.0],
    ];
    Entrance {
        id,
        stretch: (s / 20.0) as usize,
        side,
        centre,
        span,
        width_m: 1.1,
        kind,
        risers,
        ramp,
        total_rise_m: total,
        verdict,
        reason: format!("entrance {id}: <{kind:?}> & \"{verdict:?}\" under profile uk"),
        profile: "uk".into(),
        density_pts_m2: 400.0 + 10.0 * k as f64,
        min_detectable_m: 0.009,
        profile_points,
    }
}

/// Point of the façade foot at station `s` on `side` (6 m from the path),
/// and the unit direction of the street there. The path runs east for
/// 20 m then turns 30° to the north.
fn street_at(s: f64, side: Side) -> ([f64; 2], [f64; 2]) {
    let (p, d) = path_at(s);
    let sign = if side == Side::Left { 1.0 } else { -1.0 };
    ([p[0] - sign * 6.0 * d[1], p[1] + sign * 6.0 * d[0]], d)
}

fn path_at(s: f64) -> ([f64; 2], [f64; 2]) {
    let (x0, y0) = (431_250.0, 4_581_900.0);
    if s <= 20.0 {
        ([x0 + s, y0], [1.0, 0.0])
    } else {
        let a = 30f64.to_radians();
        let d = [a.cos(), a.sin()];
        ([x0 + 20.0 + (s - 20.0) * d[0], y0 + (s - 20.0) * d[1]], d)
    }
}

fn street(n: u32, length: f64) -> ReportInput {
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let entrances: Vec<Entrance> = (0..n)
        .map(|i| {
            entrance(
                i + 1,
                i,
                1.0 + (length - 2.0) * i as f64 / n as f64,
                &mut rng,
            )
        })
        .collect();
    let mut stats: [StreetStats; 3] = Default::default();
    for e in &entrances {
        let side = if e.side == Side::Left { 1 } else { 2 };
        for k in [0, side] {
            let s = &mut stats[k];
            s.entrances += 1;
            match e.verdict {
                Verdict::Accessible => s.accessible += 1,
                Verdict::Inaccessible => {
                    s.inaccessible += 1;
                    s.inaccessible_facade_m += e.width_m;
                }
                Verdict::Undetermined => s.undetermined += 1,
            }
        }
    }
    for (k, f) in [(0, 2.0), (1, 1.0), (2, 1.0)] {
        stats[k].facade_m = f * length;
    }
    let facades = [Side::Left, Side::Right]
        .into_iter()
        .flat_map(|side| {
            let ends = [0.0, 20.0, length];
            (0..2).map(move |i| [street_at(ends[i], side).0, street_at(ends[i + 1], side).0])
        })
        .collect();
    ReportInput {
        title: "synthetic <street> & co.laz".into(),
        profile: (
            "uk".into(),
            "Approved Document M: thresholds ≤ 15 mm; ramps 1:12 up to 2 m".into(),
        ),
        path: (0..=(length * 10.0) as usize)
            .map(|i| path_at(i as f64 / 10.0).0)
            .collect(),
        facades,
        entrances,
        stats,
        crs: "ETRS89 / UTM zone 30N (EPSG:25830)".into(),
    }
}

fn chromium() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("UMBRAL_CHROMIUM") {
        return Some(PathBuf::from(p));
    }
    let default = Path::new("/usr/bin/chromium");
    if default.exists() {
        return Some(default.to_path_buf());
    }
    std::env::var_os("PATH").and_then(|paths| {
        std::env::split_paths(&paths)
            .map(|d| d.join("chromium"))
            .find(|p| p.exists())
    })
}

/// Loads `html` in headless Chromium; returns the DOM after the scripts ran
/// and Chromium's log (stderr). `None` when skipping without Chromium.
fn dump_dom(html: &Path, work: &Path) -> Option<(String, String)> {
    let Some(bin) = chromium() else {
        if std::env::var_os("UMBRAL_SKIP_CHROMIUM").is_some() {
            eprintln!("report_html: chromium not found, skipped (UMBRAL_SKIP_CHROMIUM is set)");
            return None;
        }
        panic!(
            "report_html: chromium not found (looked at $UMBRAL_CHROMIUM, /usr/bin/chromium, \
             $PATH). Install Debian's package: apt-get install -y chromium (.ci/run does), \
             or set UMBRAL_SKIP_CHROMIUM=1 to skip this test."
        );
    };
    let (out, err) = (work.join("dom.html"), work.join("chromium.log"));
    let start = Instant::now();
    let mut child = Command::new(&bin)
        .args([
            "--headless",
            "--disable-gpu",
            "--no-sandbox",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--disable-extensions",
            "--enable-logging=stderr",
            "--v=0",
        ])
        .arg(format!(
            "--user-data-dir={}",
            work.join("profile").display()
        ))
        .arg("--dump-dom")
        .arg(format!("file://{}", html.display()))
        .stdin(Stdio::null())
        .stdout(std::fs::File::create(&out).unwrap())
        .stderr(std::fs::File::create(&err).unwrap())
        .spawn()
        .unwrap_or_else(|e| panic!("report_html: cannot start {}: {e}", bin.display()));
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if start.elapsed() > Duration::from_secs(180) {
            let _ = child.kill();
            let _ = child.wait();
            panic!("report_html: chromium did not finish within 180 s");
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let log = std::fs::read_to_string(&err).unwrap_or_default();
    assert!(status.success(), "chromium failed ({status}):\n{log}");
    eprintln!(
        "report_html: chromium rendered {} in {:.2} s",
        html.display(),
        start.elapsed().as_secs_f64()
    );
    Some((std::fs::read_to_string(&out).unwrap(), log))
}

/// Console messages in Chromium's log: script errors and loads refused by
/// the page's policy are logged as CONSOLE lines (the report writes none).
fn console_lines(log: &str) -> Vec<&str> {
    log.lines()
        .filter(|l| l.contains("CONSOLE") || l.contains("Uncaught") || l.contains("Refused to"))
        .collect()
}

/// The value of attribute `name` on the `<body>` of `dom`.
fn body_attr<'a>(dom: &'a str, name: &str) -> Option<&'a str> {
    let body = &dom[dom.find("<body")?..];
    let tag = &body[..body.find('>')?];
    let key = format!("{name}=\"");
    let at = tag.find(&key)? + key.len();
    Some(&tag[at..at + tag[at..].find('"')?])
}

/// Writes the report of `input`, loads it in Chromium and checks it; returns
/// the DOM (`None` when skipping without Chromium).
fn check_in_browser(input: &ReportInput, name: &str) -> Option<String> {
    let work = tempfile::tempdir().unwrap();
    let report = umbral::report::write_report(input, work.path()).unwrap();
    if let Some(keep) = std::env::var_os("UMBRAL_REPORT_KEEP") {
        let dir = PathBuf::from(keep);
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::copy(&report, dir.join(format!("{name}.html"))).unwrap();
    }
    let (dom, log) = dump_dom(&report, work.path())?;
    let console = console_lines(&log);
    assert!(
        console.is_empty(),
        "console messages:\n{}",
        console.join("\n")
    );
    let n = input.entrances.len();
    assert_eq!(body_attr(&dom, "data-check"), Some("ok"), "self-check");
    assert_eq!(
        body_attr(&dom, "data-markers"),
        Some(n.to_string().as_str())
    );
    assert_eq!(dom.matches("<article class=\"card").count(), n);
    for e in &input.entrances {
        let id = e.id;
        assert!(
            dom.contains(&format!("id=\"entrance-{id}\"")),
            "card of entrance {id}"
        );
        assert!(
            dom.contains(&format!("href=\"#entrance-{id}\" data-id=\"{id}\"")),
            "marker of entrance {id}"
        );
    }
    Some(dom)
}

#[test]
fn report_loads_in_chromium_and_shows_every_entrance() {
    let input = street(12, 36.0);
    if let Some(dom) = check_in_browser(&input, "street-12") {
        // The text fields went through as text, not as markup.
        assert!(!dom.contains("<street>") && !dom.contains("<SingleStep>"));
        assert!(dom.contains("&lt;SingleStep&gt;"));
    }
}

#[test]
fn report_of_1200_entrances_loads_in_chromium() {
    let input = street(1_200, 1_000.0);
    let t = Instant::now();
    let html = umbral::report::render(&input).unwrap();
    eprintln!(
        "report_html: 1200 entrances: {} bytes rendered in {:.3} s",
        html.len(),
        t.elapsed().as_secs_f64()
    );
    check_in_browser(&input, "street-1200");
}

/// The check above can fail: a page with a script error and a load from
/// outside (refused by the same policy as the report's) is caught.
#[test]
fn console_check_catches_a_broken_page() {
    let work = tempfile::tempdir().unwrap();
    let page = work.path().join("broken.html");
    let report = umbral::report::render(&street(1, 10.0)).unwrap();
    let head_end = report.find("</head>").unwrap();
    let broken = format!(
        "{}</head><body><img src=\"https://example.invalid/x.png\"><script>noSuchFunction();</script></body></html>",
        &report[..head_end]
    );
    std::fs::write(&page, broken).unwrap();
    let Some((_, log)) = dump_dom(&page, work.path()) else {
        return;
    };
    let console = console_lines(&log);
    assert!(
        console.iter().any(|l| l.contains("noSuchFunction")),
        "script error not seen:\n{log}"
    );
    assert!(
        console.iter().any(|l| l.contains("example.invalid")),
        "refused load not seen:\n{log}"
    );
}

/// A report input made from a simulated street's truth (test helper, until
/// the diagnosis fills it): the scanner path from `trajectory.csv`, façade
/// foot lines offset from the path by the truth's road and sidewalk widths,
/// and one entrance per true entrance with its true risers and ramp (risers
/// one tread apart in front of the façade, profile points on that shape,
/// the opening along the chord of the street).
/// Verdicts: barrier under the paper's rule → inaccessible; a level
/// threshold → undetermined; otherwise accessible.
fn from_truth(dir: &Path) -> ReportInput {
    let truth: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("truth.json")).unwrap()).unwrap();
    let traj =
        umbral::io::trajectory::read_trajectory(&dir.join("trajectory.csv"), &Default::default())
            .unwrap();
    let path: Vec<[f64; 2]> = traj.points.iter().map(|p| [p.x, p.y]).collect();
    let mut facades = Vec::new();
    for s in truth["sides"].as_array().unwrap() {
        let off = s["road_half_width"].as_f64().unwrap() + s["sidewalk_width"].as_f64().unwrap();
        let sign = if s["side"] == "left" { 1.0 } else { -1.0 };
        let at = |i: usize| {
            let (a, b) = (path[i.saturating_sub(1)], path[(i + 1).min(path.len() - 1)]);
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let n = dx.hypot(dy).max(1e-9);
            let p = path[i];
            [p[0] - sign * off * dy / n, p[1] + sign * off * dx / n]
        };
        let step = 100; // trajectory samples (1 s at 100 Hz)
        let mut i = 0;
        while i + 1 < path.len() {
            let j = (i + step).min(path.len() - 1);
            facades.push([at(i), at(j)]);
            i = j;
        }
    }
    let (a, b) = (path[0], path[path.len() - 1]);
    let len = (b[0] - a[0]).hypot(b[1] - a[1]);
    let chord = [(b[0] - a[0]) / len, (b[1] - a[1]) / len];
    let mut rng = Rng(7);
    let mut entrances = Vec::new();
    let mut stats: [StreetStats; 3] = Default::default();
    for t in truth["entrances"].as_array().unwrap() {
        let hs: Vec<f64> = t["riser_heights"]
            .as_array()
            .unwrap()
            .iter()
            .map(|h| h.as_f64().unwrap())
            .collect();
        let tread = t["tread_depth"].as_f64().unwrap_or(0.3);
        let n = hs.len();
        let risers: Vec<Riser> = hs
            .iter()
            .enumerate()
            .map(|(k, &h)| Riser {
                height_m: h,
                offset_m: tread * (n - k) as f64,
                width_m: t["width"].as_f64().unwrap(),
            })
            .collect();
        let ramp = t["ramp_slope_percent"].as_f64().map(|s| {
            let len = t["ramp_length"].as_f64().unwrap();
            Ramp {
                slope_pct: s,
                length_m: len,
                rise_m: s / 100.0 * len,
            }
        });
        let kind = match (n, ramp.is_some()) {
            (0, false) => EntranceKind::Level,
            (0, true) => EntranceKind::Ramp,
            (_, true) => EntranceKind::StepAndRamp,
            (1, false) => EntranceKind::SingleStep,
            _ => EntranceKind::Stairs,
        };
        let verdict = if t["paper_barrier"].as_bool().unwrap() {
            Verdict::Inaccessible
        } else if kind == EntranceKind::Level {
            Verdict::Undetermined
        } else {
            Verdict::Accessible
        };
        let side = if t["side"] == "left" {
            Side::Left
        } else {
            Side::Right
        };
        let (x, y, z) = (
            t["x"].as_f64().unwrap(),
            t["y"].as_f64().unwrap(),
            t["z"].as_f64().unwrap(),
        );
        let w = t["width"].as_f64().unwrap();
        let total = hs.iter().sum::<f64>() + ramp.as_ref().map_or(0.0, |r| r.rise_m);
        let profile_points = (0..150)
            .map(|i| {
                let across = -0.3 + i as f64 * 0.02;
                let up = surface(&risers, ramp.as_ref(), across) + rng.noise(0.003);
                ProfilePoint {
                    across: across as f32,
                    up: up as f32,
                }
            })
            .collect();
        let id = t["id"].as_u64().unwrap() as u32;
        for k in [0, 1 + usize::from(side == Side::Right)] {
            let s = &mut stats[k];
            s.entrances += 1;
            match verdict {
                Verdict::Accessible => s.accessible += 1,
                Verdict::Inaccessible => {
                    s.inaccessible += 1;
                    s.inaccessible_facade_m += w;
                }
                Verdict::Undetermined => s.undetermined += 1,
            }
        }
        entrances.push(Entrance {
            id,
            stretch: 0,
            side,
            centre: [x, y, z],
            span: [
                [x - w / 2.0 * chord[0], y - w / 2.0 * chord[1], z],
                [x + w / 2.0 * chord[0], y + w / 2.0 * chord[1], z],
            ],
            width_m: w,
            kind,
            risers,
            ramp,
            total_rise_m: total,
            verdict,
            reason: format!("truth: {} ({kind:?})", t["kind"].as_str().unwrap()),
            profile: "paper".into(),
            density_pts_m2: 1000.0,
            min_detectable_m: 0.01,
            profile_points,
        });
    }
    for (k, f) in [(0, 2.0), (1, 1.0), (2, 1.0)] {
        stats[k].facade_m = f * len;
    }
    ReportInput {
        title: format!("{}", dir.join("cloud.laz").display()),
        profile: ("paper".into(), "Balado et al. 2018".into()),
        path,
        facades,
        entrances,
        stats,
        crs: format!("EPSG:{}", truth["crs"]["epsg"]),
    }
}

#[test]
fn report_of_a_simulated_street_loads_in_chromium() {
    let dir = tempfile::tempdir().unwrap();
    let mut cfg = umbral::sim::SimConfig::default();
    cfg.street.length = 30.0;
    umbral::sim::run(&cfg, dir.path(), false).unwrap();
    let input = from_truth(dir.path());
    assert!(input.entrances.len() >= 3, "{}", input.entrances.len());
    let first = input.entrances[0].reason.clone();
    let dom = check_in_browser(&input, "simulated-30m");
    assert!(dom.is_none_or(|d| d.contains(&first)), "{first}");
}
