use super::*;
use crate::entrance::{ProfilePoint, Ramp, Riser};

fn entrance(id: u32, side: Side, x: f64, verdict: Verdict) -> Entrance {
    let y = if side == Side::Left { 6.0 } else { -6.0 };
    Entrance {
        id,
        stretch: 0,
        side,
        centre: [x, y, 100.0],
        span: [[x - 0.5, y, 100.0], [x + 0.5, y, 100.0]],
        width_m: 1.0,
        kind: EntranceKind::SingleStep,
        risers: vec![Riser {
            height_m: 0.045,
            offset_m: 0.3,
            width_m: 1.0,
        }],
        ramp: None,
        total_rise_m: 0.045,
        verdict,
        reason: "single 45 mm step; profile uk allows 15 mm".into(),
        profile: "uk".into(),
        density_pts_m2: 850.0,
        min_detectable_m: 0.008,
        profile_points: (0..200)
            .map(|i| {
                let across = -0.2 + i as f32 * 0.01;
                let up = if across < 0.3 { 0.045 } else { 0.0 };
                ProfilePoint { across, up }
            })
            .collect(),
    }
}

fn street(entrances: Vec<Entrance>) -> ReportInput {
    ReportInput {
        title: "street.laz".into(),
        profile: ("uk".into(), "Approved Document M".into()),
        path: (0..=60).map(|i| [i as f64 * 0.5, 0.0]).collect(),
        facades: vec![[[0.0, 6.0], [30.0, 6.0]], [[0.0, -6.0], [30.0, -6.0]]],
        entrances,
        stats: Default::default(),
        crs: "EPSG:25830".into(),
    }
}

/// The `translate(x y)` of the marker of entrance `id`.
fn marker_xy(html: &str, id: u32) -> (f64, f64) {
    let key = format!("href=\"#entrance-{id}\" data-id=\"{id}\"><g transform=\"translate(");
    let at = html.find(&key).expect("marker") + key.len();
    let rest = &html[at..];
    let end = rest.find(')').unwrap();
    let mut it = rest[..end].split(' ').map(|v| v.parse::<f64>().unwrap());
    (it.next().unwrap(), it.next().unwrap())
}

/// Every marker label: (x, y) on its panel, digits, panel index.
fn label_positions(html: &str) -> Vec<(f64, f64, usize, usize)> {
    let mut out = Vec::new();
    for (k, panel) in html.split("<svg class=\"map\"").skip(1).enumerate() {
        for m in panel.split("<g transform=\"translate(").skip(1) {
            let Some(t) = m.find("<text y=\"") else {
                continue;
            };
            let end = m.find(')').unwrap();
            if t > m.find("</g>").unwrap() {
                continue;
            }
            let mut it = m[..end].split(' ').map(|v| v.parse::<f64>().unwrap());
            let (x, y) = (it.next().unwrap(), it.next().unwrap());
            let rest = &m[t + 9..];
            let dy: f64 = rest[..rest.find('"').unwrap()].parse().unwrap();
            let id = &rest[rest.find('>').unwrap() + 1..rest.find("</text>").unwrap()];
            out.push((x, y + dy, id.len(), k));
        }
    }
    out
}

#[test]
fn one_card_and_one_marker_per_entrance() {
    let input = street(vec![
        entrance(1, Side::Left, 5.0, Verdict::Accessible),
        entrance(2, Side::Right, 12.0, Verdict::Inaccessible),
        entrance(3, Side::Left, 25.0, Verdict::Undetermined),
    ]);
    let html = render(&input).unwrap();
    assert_eq!(html.matches("<article class=\"card").count(), 3);
    assert_eq!(html.matches("<a class=\"mk").count(), 3);
    for (id, cls) in [(1, "acc"), (2, "ina"), (3, "und")] {
        assert!(html.contains(&format!("class=\"card v-{cls}\" id=\"entrance-{id}\"")));
        assert!(html.contains(&format!("<a class=\"mk v-{cls}\" href=\"#entrance-{id}\"")));
    }
    // One picture per card, plus the map panel.
    assert_eq!(html.matches("<svg class=\"prof\"").count(), 3);
    assert_eq!(html.matches("<svg class=\"map\"").count(), 1);
    assert_eq!(label_positions(&html).len(), 3, "room for every label");
    assert!(html.contains("45 mm"));
    assert!(html.contains("x 12.00 · y -6.00 · z 100.00"));
}

#[test]
fn markers_sit_where_the_entrances_are() {
    // The path runs along +x: no rotation, left side on top, 1 m = scale px.
    let input = street(vec![
        entrance(1, Side::Left, 5.0, Verdict::Accessible),
        entrance(2, Side::Right, 15.0, Verdict::Inaccessible),
        entrance(3, Side::Left, 25.0, Verdict::Undetermined),
    ]);
    let html = render(&input).unwrap();
    let (a, b, c) = (
        marker_xy(&html, 1),
        marker_xy(&html, 2),
        marker_xy(&html, 3),
    );
    let scale = (c.0 - a.0) / 20.0;
    assert!(scale > 1.0);
    assert!((b.0 - a.0 - 10.0 * scale).abs() < 0.2, "{a:?} {b:?} {c:?}");
    // Left (y = +6) is above the path, right (y = -6) below it, 12 m apart.
    assert!((a.1 - c.1).abs() < 0.1);
    assert!((b.1 - a.1 - 12.0 * scale).abs() < 0.2);
    // The path runs west to east: north points up.
    assert!(
        html.contains("rotate(0.0)\"><path d=\"M0 -16"),
        "north arrow"
    );
}

#[test]
fn reversed_travel_turns_the_map() {
    let mut input = street(vec![
        entrance(1, Side::Left, 5.0, Verdict::Accessible),
        entrance(2, Side::Left, 25.0, Verdict::Accessible),
    ]);
    input.path.reverse();
    let html = render(&input).unwrap();
    // Travelling west: entrance 2 (east) comes first, north points down.
    assert!(marker_xy(&html, 2).0 < marker_xy(&html, 1).0);
    assert!(html.contains("rotate(180.0)"), "north arrow");
}

#[test]
fn a_long_street_is_cut_into_panels_with_each_marker_once() {
    let n = 1_200;
    let es: Vec<Entrance> = (0..n)
        .map(|i| {
            let side = if i % 2 == 0 { Side::Left } else { Side::Right };
            entrance(i + 1, side, i as f64 * 0.4, Verdict::Inaccessible)
        })
        .collect();
    let mut input = street(es);
    input.path = (0..=4_800).map(|i| [i as f64 * 0.1, 0.0]).collect();
    input.facades = vec![[[0.0, 6.0], [480.0, 6.0]], [[0.0, -6.0], [480.0, -6.0]]];
    let html = render(&input).unwrap();
    let panels = html.matches("<svg class=\"map\"").count();
    assert_eq!(panels, 4, "488 m in panels of at most 160 m");
    assert_eq!(html.matches("<a class=\"mk").count(), n as usize);
    assert_eq!(html.matches("<article class=\"card").count(), n as usize);
    // 0.8 m between entrances on a side at 8.2 px/m: three rows of labels
    // hold only some of the four-digit ids; none is drawn over another.
    let labels = label_positions(&html);
    assert!(
        labels.len() > n as usize / 4 && labels.len() < n as usize,
        "{}",
        labels.len()
    );
    for (i, a) in labels.iter().enumerate() {
        for b in &labels[i + 1..] {
            let apart = (a.0 - b.0).abs() >= (a.2 + b.2) as f64 * 3.5 + 4.0;
            assert!(
                apart || (a.1 - b.1).abs() > 1.0 || a.3 != b.3,
                "{a:?} {b:?}"
            );
        }
    }
    // Light enough to open: under 5 kB per entrance with 200 points each
    // (4.1 kB measured).
    assert!(
        html.len() < 5_000 * n as usize,
        "{} bytes for {n} entrances",
        html.len()
    );
}

#[test]
fn text_fields_are_escaped() {
    let mut e = entrance(1, Side::Left, 5.0, Verdict::Inaccessible);
    e.reason = "<script>alert('x')</script> & \"more\"".into();
    e.profile = "<b>p</b>".into();
    let mut input = street(vec![e]);
    input.title = "<img src=x onerror=alert(1)>".into();
    input.crs = "\"><svg onload=alert(1)>".into();
    input.profile = ("<i>uk</i>".into(), "a < b & c".into());
    let html = render(&input).unwrap();
    assert!(!html.contains("<script>alert"));
    assert!(!html.contains("<img"));
    assert!(!html.contains("<svg onload"));
    assert!(!html.contains("<i>uk"));
    assert!(html.contains("&lt;script&gt;alert(&#39;x&#39;)&lt;/script&gt; &amp; &quot;more&quot;"));
    assert!(html.contains("a &lt; b &amp; c"));
    // Only the page's own script.
    assert_eq!(html.matches("<script>").count(), 1);
}

#[test]
fn output_is_deterministic_and_self_contained() {
    let input = street(vec![
        entrance(1, Side::Left, 5.0, Verdict::Accessible),
        entrance(2, Side::Right, 12.0, Verdict::Inaccessible),
    ]);
    let a = render(&input).unwrap();
    assert_eq!(a, render(&input).unwrap());
    // No address of any kind: nothing can be fetched.
    for s in ["http:", "https:", " src=", "@import", "url("] {
        assert!(!a.contains(s), "{s} in the page");
    }
}

#[test]
fn write_report_is_atomic_and_names_a_bad_directory() {
    let dir = tempfile::tempdir().unwrap();
    let input = street(vec![entrance(1, Side::Left, 5.0, Verdict::Accessible)]);
    let p = write_report(&input, dir.path()).unwrap();
    assert_eq!(p, dir.path().join("report.html"));
    assert_eq!(
        std::fs::read_to_string(&p).unwrap(),
        render(&input).unwrap()
    );
    assert!(!dir.path().join("report.html.tmp").exists());
    let bad = dir.path().join("missing/dir");
    let e = write_report(&input, &bad).unwrap_err();
    assert_eq!(e.exit_code(), 2);
    assert!(e.to_string().contains("missing/dir"), "{e}");
}

#[test]
fn duplicate_ids_are_an_internal_error() {
    let input = street(vec![
        entrance(4, Side::Left, 5.0, Verdict::Accessible),
        entrance(4, Side::Right, 9.0, Verdict::Accessible),
    ]);
    let e = render(&input).unwrap_err();
    assert_eq!(e.exit_code(), 1);
    assert!(e.to_string().contains("4"));
}

#[test]
fn empty_and_non_finite_inputs_do_not_panic() {
    let mut input = street(vec![]);
    input.path.clear();
    input.facades.clear();
    let html = render(&input).unwrap();
    assert!(html.contains("Nothing to draw"));
    assert!(html.contains("No entrance was found"));
    let mut e = entrance(1, Side::Left, f64::NAN, Verdict::Undetermined);
    e.width_m = f64::INFINITY;
    e.profile_points.push(ProfilePoint {
        across: f32::NAN,
        up: 0.0,
    });
    e.risers[0].height_m = f64::NAN;
    let html = render(&street(vec![e])).unwrap();
    assert!(html.contains("without a position are not on the map"));
    assert!(!html.contains("NaN") && !html.contains("inf "), "{html}");
}

#[test]
fn outline_climbs_the_ramp_then_the_risers() {
    let mut e = entrance(1, Side::Left, 5.0, Verdict::Inaccessible);
    e.kind = EntranceKind::StepAndRamp;
    e.risers = vec![
        Riser {
            height_m: 0.1,
            offset_m: 0.3,
            width_m: 1.0,
        },
        Riser {
            height_m: 0.12,
            offset_m: 0.6,
            width_m: 1.0,
        },
    ];
    e.ramp = Some(Ramp {
        slope_pct: 8.0,
        length_m: 1.0,
        rise_m: 0.08,
    });
    let o = profile_svg::outline(&e, 3.0, -0.2);
    let want = [
        (3.0, 0.0),
        (1.6, 0.0),
        (0.6, 0.08),
        (0.6, 0.08),
        (0.6, 0.2),
        (0.3, 0.2),
        (0.3, 0.3),
        (-0.2, 0.3),
    ];
    assert_eq!(o.len(), want.len());
    for (g, w) in o.iter().zip(want) {
        assert!(
            (g.0 - w.0).abs() < 1e-9 && (g.1 - w.1).abs() < 1e-9,
            "{o:?}"
        );
    }
}
