//! End-to-end tests of the simulator: density against eq. 2, labels against
//! truth.json, determinism, time order, curved and sloped streets.
//! The cloud is read back with the `las` crate directly.

use serde_json::Value;
use std::path::Path;
use umbral::sim::{self, SimConfig, StreetKind};

struct Cloud {
    x: Vec<f64>,
    y: Vec<f64>,
    z: Vec<f64>,
    t: Vec<f64>,
    head: Vec<u16>,
    class: Vec<u8>,
    entrance: Vec<u16>,
}

fn read_cloud(path: &Path) -> Cloud {
    let mut r = las::Reader::from_path(path).unwrap();
    let h = r.header().clone();
    assert_eq!(h.point_format().to_u8().unwrap(), 6);
    assert_eq!(h.point_format().extra_bytes, 3);
    assert!(h.gps_time_type().is_standard());
    assert!(h.vlrs().iter().any(|v| v.user_id == "LASF_Projection"
        && v.record_id == 2112
        && String::from_utf8_lossy(&v.data).contains("AUTHORITY[\"EPSG\",\"25829\"]]")));
    assert!(h
        .vlrs()
        .iter()
        .any(|v| v.user_id == "LASF_Spec" && v.record_id == 4 && v.data.len() == 384));
    let d = r.read_all().unwrap();
    let rl = d.record_len();
    let raw = d.raw_bytes();
    let n = d.len();
    assert_eq!(n as u64, h.number_of_points());
    let mut class = Vec::with_capacity(n);
    let mut entrance = Vec::with_capacity(n);
    for rec in raw.chunks(rl) {
        class.push(rec[30]);
        entrance.push(u16::from_le_bytes([rec[31], rec[32]]));
    }
    Cloud {
        x: d.x().collect(),
        y: d.y().collect(),
        z: d.z().collect(),
        t: d.gps_time().unwrap().collect(),
        head: d.point_source_id().collect(),
        class,
        entrance,
    }
}

fn truth(dir: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("truth.json")).unwrap()).unwrap()
}

fn trajectory(dir: &Path) -> Vec<[f64; 7]> {
    let text = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next().unwrap(), "time,x,y,z,roll,pitch,heading");
    lines
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|f| f.parse().unwrap()).collect();
            [v[0], v[1], v[2], v[3], v[4], v[5], v[6]]
        })
        .collect()
}

/// Street frame of a straight street: (station, lateral to the left).
fn local(cfg: &SimConfig, x: f64, y: f64) -> (f64, f64) {
    let psi = (90.0 - cfg.crs.bearing_deg).to_radians();
    let (dx, dy) = (x - cfg.crs.origin[0], y - cfg.crs.origin[1]);
    (
        dx * psi.cos() + dy * psi.sin(),
        -dx * psi.sin() + dy * psi.cos(),
    )
}

fn base(length: f64, scale: f64) -> SimConfig {
    let mut c = SimConfig::default();
    c.street.length = length;
    c.scanner.density_scale = scale;
    c
}

fn quiet(mut c: SimConfig) -> SimConfig {
    let d = &mut c.distractors;
    d.plinth_share = 0.0;
    d.shop_windows = false;
    d.cars = false;
    d.trees = false;
    d.pedestrians = false;
    d.bollards = false;
    d.a_boards = false;
    d.benches = false;
    c
}

/// Plan position of a curved street's centre of curvature (the street
/// turns left from the origin along the bearing).
fn curve_centre(cfg: &SimConfig) -> [f64; 2] {
    let r = cfg.street.radius;
    let psi = (90.0 - cfg.crs.bearing_deg).to_radians();
    [
        cfg.crs.origin[0] - r * psi.sin(),
        cfg.crs.origin[1] + r * psi.cos(),
    ]
}

fn percentile(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

#[test]
fn facade_foot_density_follows_eq2() {
    let cfg = quiet(base(40.0, 1.0));
    let dir = tempfile::tempdir().unwrap();
    let summary = sim::run(&cfg, dir.path(), false).unwrap();
    let c = read_cloud(&dir.path().join("cloud.laz"));
    let tr = truth(dir.path());
    let right = &tr["sides"][1];
    let (curb_h, slope) = (
        right["curb_height"].as_f64().unwrap(),
        right["cross_slope_percent"].as_f64().unwrap() / 100.0,
    );
    let road_half = right["road_half_width"].as_f64().unwrap();
    let z0 = cfg.crs.origin[2];
    // Count façade points 0–0.5 m above the sidewalk per metre of station.
    let mut counts = [0u32; 40];
    for i in 0..c.x.len() {
        if c.class[i] != 4 {
            continue;
        }
        let (s, w) = local(&cfg, c.x[i], c.y[i]);
        if w > 0.0 || !(0.0..40.0).contains(&s) {
            continue;
        }
        let u = -w - road_half;
        let ground = z0 + curb_h + slope * (u - 0.15);
        if (0.0..=0.5).contains(&(c.z[i] - ground)) {
            counts[s as usize] += 1;
        }
    }
    let entrances = tr["entrances"].as_array().unwrap();
    let mut dens: Vec<f64> = (10..30)
        .filter(|&k| {
            entrances.iter().filter(|e| e["side"] == "right").all(|e| {
                let (s, w) = (e["station"].as_f64().unwrap(), e["width"].as_f64().unwrap());
                (k as f64) > s + w / 2.0 + 0.2 || (k as f64 + 1.0) < s - w / 2.0 - 0.2
            })
        })
        .map(|k| counts[k] as f64 / 0.5)
        .collect();
    assert!(dens.len() >= 5, "too few plain bins: {}", dens.len());
    let measured = percentile(&mut dens, 0.5);
    let near = &summary.density[1];
    let predicted = near.predicted;
    // Eq. 2 with PRR 691 kHz at r ≈ 6 m, 20 km/h.
    assert!(near.range > 5.0 && near.range < 8.0, "{near:?}");
    assert!(predicted > 2500.0 && predicted < 4000.0, "{predicted}");
    let ratio = measured / predicted;
    assert!(
        (0.7..=1.3).contains(&ratio),
        "measured {measured} vs eq. 2 {predicted} (ratio {ratio})"
    );
    let own = summary.measured_density / predicted;
    assert!(
        (0.7..=1.3).contains(&own),
        "summary measured {} vs {predicted}",
        summary.measured_density
    );
    assert!(
        (summary.measured_density - measured).abs() / measured < 0.15,
        "{} vs {measured}",
        summary.measured_density
    );
}

#[test]
fn labels_match_truth_and_runs_are_deterministic() {
    let mut cfg = base(50.0, 0.3);
    cfg.seed = 7;
    // Many entrances, every kind.
    cfg.entrances.gap = [1.0, 3.0];
    let a = tempfile::tempdir().unwrap();
    let b = tempfile::tempdir().unwrap();
    let pool1 = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let pool2 = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let sa = pool1.install(|| sim::run(&cfg, a.path(), false)).unwrap();
    let sb = pool2.install(|| sim::run(&cfg, b.path(), false)).unwrap();
    assert_eq!(sa.points, sb.points);
    for f in ["cloud.laz", "trajectory.csv", "truth.json"] {
        let x = std::fs::read(a.path().join(f)).unwrap();
        let y = std::fs::read(b.path().join(f)).unwrap();
        assert!(x == y, "{f} differs between 1 and 2 threads");
    }
    for f in ["cloud.laz.tmp", "truth.json.tmp", "trajectory.csv.tmp"] {
        assert!(!a.path().join(f).exists());
    }

    let c = read_cloud(&a.path().join("cloud.laz"));
    let tr = truth(a.path());
    let n = c.x.len();
    assert!(n > 100_000);
    // Finite, time ordered, two heads, truth classes in range.
    assert!(c
        .x
        .iter()
        .chain(&c.y)
        .chain(&c.z)
        .chain(&c.t)
        .all(|v| v.is_finite()));
    assert!(
        c.t.windows(2).all(|w| w[0] <= w[1]),
        "points not in GPS time order"
    );
    assert!(c.head.iter().all(|&h| h == 1 || h == 2));
    assert!(c.class.iter().all(|&k| (1..=13).contains(&k)));
    let traj = trajectory(a.path());
    assert!(traj[0][0] <= c.t[0] && traj.last().unwrap()[0] >= c.t[n - 1]);
    assert!(traj
        .windows(2)
        .all(|w| (w[1][0] - w[0][0] - 0.01).abs() < 1e-6));
    for p in &traj {
        let (s, w) = local(&cfg, p[1], p[2]);
        assert!(
            s > -0.1 && s < 50.5 && w.abs() < cfg.street.road_width / 2.0,
            "trajectory off the road: {s} {w}"
        );
        assert!((p[3] - cfg.crs.origin[2] - cfg.scanner.height).abs() < 1e-6);
    }

    let entrances = tr["entrances"].as_array().unwrap();
    assert!(entrances.len() >= 12, "{}", entrances.len());
    let kinds: std::collections::BTreeSet<&str> = entrances
        .iter()
        .map(|e| e["kind"].as_str().unwrap())
        .collect();
    assert!(kinds.len() >= 6, "{kinds:?}");
    // No riser points outside entrances.
    assert!(!(0..n).any(|i| c.class[i] == 5 && c.entrance[i] == 0));
    let mut checked = 0;
    for e in entrances {
        let id = e["id"].as_u64().unwrap() as u16;
        let (ex, ey) = (e["x"].as_f64().unwrap(), e["y"].as_f64().unwrap());
        let width = e["width"].as_f64().unwrap();
        let station = e["station"].as_f64().unwrap();
        let idx: Vec<usize> = (0..n).filter(|&i| c.entrance[i] == id).collect();
        for &i in &idx {
            let d = (c.x[i] - ex).hypot(c.y[i] - ey);
            assert!(
                d < width / 2.0 + 2.0,
                "entrance {id}: point {d:.2} m from its centre"
            );
        }
        let risers: Vec<usize> = idx.iter().copied().filter(|&i| c.class[i] == 5).collect();
        let heights: Vec<f64> = e["riser_heights"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        if heights.is_empty() {
            assert!(
                risers.is_empty(),
                "entrance {id} ({}) has no riser but {} riser points",
                e["kind"],
                risers.len()
            );
            continue;
        }
        let visible = e["riser_visible_fraction"].as_f64().unwrap();
        if visible < 0.8 || risers.len() < 20 || !e["occluders"].as_array().unwrap().is_empty() {
            continue; // occluded
        }
        for &i in &risers {
            let (s, _) = local(&cfg, c.x[i], c.y[i]);
            assert!(
                (s - station).abs() <= width / 2.0 + 0.05,
                "entrance {id}: riser point outside its width"
            );
        }
        let expected = if e["kind"] == "stairs" {
            heights.iter().sum::<f64>()
        } else {
            e["riser_max"].as_f64().unwrap()
        };
        let mut z: Vec<f64> = risers.iter().map(|&i| c.z[i]).collect();
        let span = percentile(&mut z, 0.995) - percentile(&mut z, 0.005);
        assert!(
            (span - expected).abs() < 0.02 + 3.0 * 0.008,
            "entrance {id} ({}): riser span {span:.3} vs {expected:.3}",
            e["kind"]
        );
        checked += 1;
    }
    assert!(checked >= 4, "only {checked} entrances checked");
    assert!(!tr["distractors"].as_array().unwrap().is_empty());

    // Another seed, another street.
    let mut other = cfg.clone();
    other.seed = 8;
    let o = tempfile::tempdir().unwrap();
    sim::run(&other, o.path(), false).unwrap();
    let t2 = truth(o.path());
    assert_ne!(t2["entrances"], tr["entrances"]);
}

#[test]
fn curved_street_follows_the_arc() {
    let mut cfg = base(60.0, 0.08);
    cfg.street.kind = StreetKind::Curved;
    let dir = tempfile::tempdir().unwrap();
    sim::run(&cfg, dir.path(), false).unwrap();
    let r = cfg.street.radius;
    let centre = curve_centre(&cfg);
    let rho = |x: f64, y: f64| (x - centre[0]).hypot(y - centre[1]);
    let traj = trajectory(dir.path());
    for p in &traj {
        assert!((rho(p[1], p[2]) - (r + cfg.scanner.lane_offset)).abs() < 1e-3);
    }
    // The heading turns by length / radius.
    let turn = traj[0][6] - traj.last().unwrap()[6];
    assert!((turn.to_radians() - 60.4 / r).abs() < 0.02, "turn {turn}");
    let tr = truth(dir.path());
    let c = read_cloud(&dir.path().join("cloud.laz"));
    for (si, sign) in [(0usize, 1.0), (1, -1.0)] {
        let side = &tr["sides"][si];
        let line = side["road_half_width"].as_f64().unwrap()
            + 0.15
            + side["sidewalk_width"].as_f64().unwrap();
        let (lo, hi) = (r - sign * (line + 0.5 + 0.05), r - sign * (line - 0.05));
        let (lo, hi) = (lo.min(hi), lo.max(hi));
        let mut total = 0;
        let mut inside = 0;
        for i in 0..c.x.len() {
            let d = rho(c.x[i], c.y[i]);
            if c.class[i] == 4 && (d - r) * sign < 0.0 && c.z[i] - cfg.crs.origin[2] < 3.0 {
                total += 1;
                // Façade fronts lie on arcs at the building line (+ set-back).
                if d >= lo && d <= hi {
                    inside += 1;
                }
            }
        }
        assert!(total > 1000);
        assert!(
            inside as f64 > 0.8 * total as f64,
            "side {si}: {inside} of {total} façade points on the arc"
        );
    }
}

#[test]
fn curved_street_openings_are_as_wide_as_their_truth() {
    // On a curved street boxes are split into chords that overlap at their
    // joints; neither that overlap (1 cm) nor the curve may push a wall
    // past its edge into a door opening, or the opening (and a flush step
    // in it) is narrower than the truth's width. On the outer side of the
    // curve (the right) a chord as long as its back face's arc would run
    // past the front's by ~1 cm per metre of chord. Without range noise the
    // wall's points beside each entrance lie outside its width, to the
    // coordinates' quantisation, on both sides.
    let mut cfg = quiet(base(60.0, 0.15));
    cfg.street.kind = StreetKind::Curved;
    cfg.scanner.range_noise = 0.0;
    let dir = tempfile::tempdir().unwrap();
    sim::run(&cfg, dir.path(), false).unwrap();
    let centre = curve_centre(&cfg);
    let polar = |x: f64, y: f64| {
        (
            (x - centre[0]).hypot(y - centre[1]),
            (y - centre[1]).atan2(x - centre[0]),
        )
    };
    let tr = truth(dir.path());
    let c = read_cloud(&dir.path().join("cloud.laz"));
    for side in ["left", "right"] {
        let mut checked = 0;
        let mut near = 0;
        for e in tr["entrances"].as_array().unwrap() {
            if e["side"] != side {
                continue;
            }
            let (ex, ey, ez) = (
                e["x"].as_f64().unwrap(),
                e["y"].as_f64().unwrap(),
                e["z"].as_f64().unwrap(),
            );
            let half = 0.5 * e["width"].as_f64().unwrap();
            let (rf, th) = polar(ex, ey);
            let mut inside = Vec::new();
            for i in 0..c.x.len() {
                let (rho, phi) = polar(c.x[i], c.y[i]);
                let dz = c.z[i] - ez;
                if c.class[i] != 4 || (rho - rf).abs() > 0.02 || !(0.3..1.8).contains(&dz) {
                    continue;
                }
                let arc = (phi - th).abs() * rf;
                if arc < half + 0.05 {
                    near += 1;
                    if arc < half - 0.002 {
                        inside.push(half - arc);
                    }
                }
            }
            let deepest = inside.iter().cloned().fold(0.0, f64::max);
            assert!(
                inside.is_empty(),
                "{side} entrance {}: {} wall points inside its width, up to {deepest:.4} m",
                e["id"],
                inside.len()
            );
            checked += 1;
        }
        assert!(checked >= 4, "{side}: {checked} entrances");
        assert!(
            near > 100,
            "{side}: {near} wall points beside the entrances"
        );
    }
}

#[test]
fn sloped_street_follows_the_grade() {
    let mut cfg = quiet(base(50.0, 0.08));
    cfg.street.kind = StreetKind::Sloped;
    let g = cfg.street.grade_percent / 100.0;
    let dir = tempfile::tempdir().unwrap();
    sim::run(&cfg, dir.path(), false).unwrap();
    for p in trajectory(dir.path()) {
        let (s, _) = local(&cfg, p[1], p[2]);
        assert!((p[3] - (cfg.crs.origin[2] + g * s + cfg.scanner.height)).abs() < 1e-3);
        assert!((p[5] - g.atan().to_degrees()).abs() < 1e-4);
    }
    let c = read_cloud(&dir.path().join("cloud.laz"));
    let mut worst: f64 = 0.0;
    let mut n = 0;
    for i in 0..c.x.len() {
        if c.class[i] == 3 || c.class[i] == 1 {
            let (s, _) = local(&cfg, c.x[i], c.y[i]);
            // Ground stays within kerb + cross-slope of the graded road level.
            let dz = c.z[i] - (cfg.crs.origin[2] + g * s);
            worst = worst.max(dz.abs());
            n += 1;
        }
    }
    assert!(n > 1000);
    assert!(worst < 0.3, "ground departs {worst} m from the grade");
    // The lowest façade points climb with the street.
    let lows: Vec<(f64, f64)> = (0..c.x.len())
        .filter(|&i| c.class[i] == 4)
        .map(|i| (local(&cfg, c.x[i], c.y[i]).0, c.z[i]))
        .collect();
    // Fit the lowest façade point per metre against the station: it climbs
    // with the grade.
    let mut pts = Vec::new();
    for k in 5..45 {
        let k = k as f64;
        let zmin = lows
            .iter()
            .filter(|(s, _)| (s - k).abs() < 0.5)
            .map(|p| p.1)
            .fold(f64::INFINITY, f64::min);
        if zmin.is_finite() {
            pts.push((k, zmin - cfg.crs.origin[2]));
        }
    }
    assert!(pts.len() > 30);
    let n = pts.len() as f64;
    let (ms, mz) = (
        pts.iter().map(|p| p.0).sum::<f64>() / n,
        pts.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let slope = pts.iter().map(|p| (p.0 - ms) * (p.1 - mz)).sum::<f64>()
        / pts.iter().map(|p| (p.0 - ms).powi(2)).sum::<f64>();
    assert!(
        (slope - g).abs() < 0.01,
        "façade foot climbs at {slope} for a grade of {g}"
    );
    let mut off: Vec<f64> = pts.iter().map(|p| p.1 - g * p.0).collect();
    let med = percentile(&mut off, 0.5);
    assert!(med > 0.0 && med < 0.4, "façade foot {med} m above the road");
}

#[test]
fn sloped_street_ramps_meet_their_landing_along_the_whole_door() {
    // A ramp climbs with the grade, as the sidewalk it starts from does, so
    // the landing in front of the door must too: a level landing stood up
    // to grade x half the width above the ramp's top at the downhill end
    // (30-60 mm on a 6 % street), a step the truth (a ramp, no riser) does
    // not hold. Without range noise, across each ramp's door (away from its
    // end faces) the ramp's highest points and the landing's meet within a
    // few millimetres (the ramp runs on 2 cm under the landing at its slope).
    let mut cfg = quiet(base(40.0, 0.6));
    cfg.street.kind = StreetKind::Sloped;
    cfg.scanner.range_noise = 0.0;
    let e = &mut cfg.entrances;
    (e.level, e.step, e.variable_step, e.stairs) = (0.0, 0.0, 0.0, 0.0);
    (e.step_ramp, e.recessed, e.closed, e.garage) = (0.0, 0.0, 0.0, 0.0);
    e.ramp = 1.0;
    let dir = tempfile::tempdir().unwrap();
    sim::run(&cfg, dir.path(), false).unwrap();
    let tr = truth(dir.path());
    let c = read_cloud(&dir.path().join("cloud.laz"));
    let (mut ramps, mut slices) = (0, 0);
    for (k, e) in tr["entrances"].as_array().unwrap().iter().enumerate() {
        assert_eq!(e["kind"], "ramp");
        let id = e["id"].as_u64().unwrap() as u16;
        let (s0, _) = local(&cfg, e["x"].as_f64().unwrap(), e["y"].as_f64().unwrap());
        let inner = 0.5 * e["width"].as_f64().unwrap() - 0.1;
        let mut ramp_top = vec![f64::NEG_INFINITY; 40];
        let mut landing: Vec<Vec<f64>> = vec![Vec::new(); 40];
        for i in 0..c.x.len() {
            if c.entrance[i] != id || !(c.class[i] == 6 || c.class[i] == 7) {
                continue;
            }
            let ds = local(&cfg, c.x[i], c.y[i]).0 - s0;
            if ds.abs() >= inner {
                continue;
            }
            let b = ((ds + 2.0) / 0.1) as usize;
            if c.class[i] == 7 {
                ramp_top[b] = ramp_top[b].max(c.z[i]);
            } else {
                landing[b].push(c.z[i]);
            }
        }
        let mut seen = 0;
        for b in 0..40 {
            if landing[b].len() < 3 || !ramp_top[b].is_finite() {
                continue;
            }
            let z = percentile(&mut landing[b], 0.5);
            let gap = z - ramp_top[b];
            assert!(
                gap.abs() < 0.01,
                "entrance {k}: at {:+.2} m along its door the landing stands {gap:+.3} m above the ramp's top",
                b as f64 * 0.1 - 2.0 + 0.05
            );
            seen += 1;
        }
        if seen >= 3 {
            ramps += 1;
            slices += seen;
        }
    }
    assert!(ramps >= 3, "only {ramps} ramps seen across their door");
    assert!(slices >= 20);
}

#[test]
fn narrow_street_has_no_kerb_and_scanner_in_the_middle() {
    let mut cfg = base(30.0, 0.05);
    cfg.street.kind = StreetKind::Narrow;
    let dir = tempfile::tempdir().unwrap();
    sim::run(&cfg, dir.path(), false).unwrap();
    for p in trajectory(dir.path()) {
        assert!(local(&cfg, p[1], p[2]).1.abs() < 1e-3);
    }
    let c = read_cloud(&dir.path().join("cloud.laz"));
    assert!(!c.class.iter().any(|&k| k == 1 || k == 2 || k == 10));
    let walls: Vec<f64> = (0..c.x.len())
        .filter(|&i| c.class[i] == 4)
        .map(|i| local(&cfg, c.x[i], c.y[i]).1.abs())
        .collect();
    assert!(walls
        .iter()
        .all(|&w| w > 2.9 && w < 3.0 + cfg.buildings.setback[1] + 1.7));
}
