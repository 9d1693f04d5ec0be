//! Entrances on hand-built shapes: a street along x, the scanner's path on
//! y = 0, a façade on the left at y = 5 m, the sidewalk at z = 0 from a
//! 120 mm kerb at y = 2 m (3 m out) to the façade; points every 2 cm on
//! every surface seen from the street, with a ±2 mm deterministic jitter.

use super::group::entrances;
use super::model::{EntranceKind, Verdict};
use crate::config::{PipelineConfig, Profile};
use crate::detect::{detect_stretch, Method};
use crate::detectability::Detectability;
use crate::model::{label, Stretch, StretchFrame, StretchPoints};

const F: f64 = 5.0;
const SP: f64 = 0.02;
const RECESS: f64 = 0.3;

#[derive(Default)]
struct Scene {
    /// Door opening along x.
    door: Option<(f64, f64)>,
    /// Risers in front of the door: (edge y, top z), outermost first.
    risers: Vec<(f64, f64)>,
    /// Ramp up to the door: (length, rise).
    ramp: Option<(f64, f64)>,
    /// A plinth along the whole façade: (proud, height).
    plinth: Option<(f64, f64)>,
    /// A step with no door opening (a flush closed door): (x range, edge y,
    /// top z); its tread runs from the edge to the wall.
    flush_step: Option<((f64, f64), f64, f64)>,
}

fn jitter(i: usize) -> f64 {
    ((i * 2_654_435_761) % 9) as f64 / 8.0 * 0.004 - 0.002
}

impl Scene {
    fn in_door(&self, x: f64) -> bool {
        self.door.is_some_and(|(a, b)| x >= a && x < b)
    }

    /// Height of the walkable surface at (x, y).
    fn floor(&self, x: f64, y: f64) -> f64 {
        if y < 2.0 {
            return -0.12;
        }
        let mut z = 0.0;
        if let Some(((a, b), e, top)) = self.flush_step {
            if x >= a && x < b && y >= e {
                z = top;
            }
        }
        if self.in_door(x) {
            for &(e, top) in &self.risers {
                if y >= e {
                    z = top;
                }
            }
            if let Some((len, rise)) = self.ramp {
                let y0 = F - len;
                if y >= y0 {
                    z = rise * ((y - y0) / len).min(1.0);
                }
            }
        }
        z
    }

    fn build(&self) -> Stretch {
        let mut p = StretchPoints::default();
        let mut n = 0usize;
        let mut push = |p: &mut StretchPoints, x: f64, y: f64, z: f64| {
            n += 1;
            p.push(x, y, z + jitter(n), f64::NAN, n as u64);
        };
        let nx = (6.0 / SP) as usize;
        for i in 0..nx {
            let x = -0.5 + i as f64 * SP;
            // Walkable surfaces, the door recess included.
            let y_end = if self.in_door(x) { F + RECESS } else { F };
            let mut y = 1.0;
            while y < y_end {
                push(&mut p, x, y, self.floor(x, y));
                y += SP;
            }
            // Kerb face.
            let mut z = -0.12;
            while z < 0.0 {
                push(&mut p, x, 2.0, z);
                z += SP;
            }
            // Riser faces.
            if self.in_door(x) {
                let mut lo = 0.0;
                for &(e, top) in &self.risers {
                    let mut z = lo;
                    while z < top {
                        push(&mut p, x, e, z);
                        z += SP;
                    }
                    lo = top;
                }
            }
            if let Some(((a, b), e, top)) = self.flush_step {
                if x >= a && x < b {
                    let mut z = 0.0;
                    while z < top {
                        push(&mut p, x, e, z);
                        z += SP;
                    }
                }
            }
            // Wall, door, plinth.
            let sill = self.floor(x, F + RECESS - 0.01);
            let (wall_from, door) = if self.in_door(x) {
                (sill + 2.2, true)
            } else {
                (0.0, false)
            };
            let mut z = wall_from;
            while z < 4.5 {
                push(&mut p, x, F, z);
                z += SP;
            }
            if door {
                let mut z = sill;
                while z < sill + 2.2 {
                    push(&mut p, x, F + RECESS, z);
                    z += SP;
                }
            }
            if let Some((proud, h)) = self.plinth {
                let mut z = 0.0;
                while z < h {
                    push(&mut p, x, F - proud, z);
                    z += SP;
                }
            }
        }
        let owned = p.len();
        Stretch {
            frame: StretchFrame {
                index: 0,
                origin: [0.0, 0.0, 0.0],
                end: [5.0, 0.0, 0.0],
                v: [1.0, 0.0, 0.0],
                w: [0.0, 1.0, 0.0],
                u: [0.0, 0.0, 1.0],
                station_start: 0.0,
                station_end: 5.0,
                t_enter: None,
                t_exit: None,
            },
            points: p,
            owned,
        }
    }
}

fn run(scene: &Scene, profile: &str) -> (Vec<super::Entrance>, Vec<u8>) {
    let cfg = PipelineConfig::load(None).unwrap();
    let profile = Profile::load(profile).unwrap();
    let st = scene.build();
    let r = detect_stretch(&st, &cfg, &profile, Method::Umbral);
    let labels = r.labels.clone();
    let results = vec![r];
    let merged = crate::stream::merge_steps(&results, &profile, cfg.umbral.max_gap_m, |_| None);
    let det = Detectability::load_default().unwrap();
    (
        entrances(&results, &merged.steps, &profile, &cfg.entrances, &det),
        labels,
    )
}

#[test]
fn a_single_step_is_a_single_step() {
    let s = Scene {
        door: Some((2.0, 3.2)),
        risers: vec![(F - 0.3, 0.045)],
        ..Default::default()
    };
    let (e, _) = run(&s, "uk");
    assert_eq!(e.len(), 1, "{e:#?}");
    let e = &e[0];
    assert_eq!(e.kind, EntranceKind::SingleStep, "{e:#?}");
    assert!((e.risers[0].height_m - 0.045).abs() < 0.008, "{e:#?}");
    assert!((e.width_m - 1.2).abs() < 0.25, "{e:#?}");
    assert_eq!(e.verdict, Verdict::Inaccessible);
    assert!(
        e.reason.contains("single") && e.reason.contains("uk"),
        "{}",
        e.reason
    );
    assert!(
        (e.centre[0] - 2.6).abs() < 0.2 && (e.centre[1] - F).abs() < 0.1,
        "{e:#?}"
    );
}

#[test]
fn three_risers_are_stairs_with_three_heights() {
    let s = Scene {
        door: Some((1.5, 3.0)),
        risers: vec![(F - 0.6, 0.15), (F - 0.3, 0.30), (F, 0.45)],
        ..Default::default()
    };
    let (e, _) = run(&s, "paper");
    assert_eq!(e.len(), 1, "{e:#?}");
    let e = &e[0];
    assert_eq!(e.kind, EntranceKind::Stairs, "{e:#?}");
    assert_eq!(e.risers.len(), 3, "{e:#?}");
    for r in &e.risers {
        assert!((r.height_m - 0.15).abs() < 0.015, "{e:#?}");
    }
    // From the sidewalk inwards.
    assert!(e.risers[0].offset_m > e.risers[1].offset_m);
    assert!((e.total_rise_m - 0.45).abs() < 0.04, "{e:#?}");
    assert_eq!(e.verdict, Verdict::Inaccessible);
}

#[test]
fn an_8_percent_ramp_is_a_ramp_labelled_6() {
    let s = Scene {
        door: Some((2.0, 3.5)),
        ramp: Some((1.2, 0.096)),
        ..Default::default()
    };
    let (e, labels) = run(&s, "uk");
    assert_eq!(e.len(), 1, "{e:#?}");
    let e = &e[0];
    assert_eq!(e.kind, EntranceKind::Ramp, "{e:#?}");
    let r = e.ramp.as_ref().unwrap();
    assert!((r.slope_pct - 8.0).abs() < 1.0, "{r:?}");
    assert!((r.length_m - 1.2).abs() < 0.15, "{r:?}");
    assert_eq!(e.verdict, Verdict::Accessible, "{}", e.reason);
    assert!(labels.iter().filter(|&&l| l == label::RAMP).count() > 100);
    assert!(!labels.contains(&label::BARRIER_STEP));
}

#[test]
fn a_plinth_and_a_kerb_are_no_entrance() {
    let s = Scene {
        plinth: Some((0.02, 0.2)),
        ..Default::default()
    };
    let (e, labels) = run(&s, "uk");
    assert!(e.is_empty(), "{e:#?}");
    assert!(!labels.contains(&label::BARRIER_STEP));
}

#[test]
fn a_level_door_is_accessible_only_where_density_allows() {
    let s = Scene {
        door: Some((2.0, 3.0)),
        ..Default::default()
    };
    let (e, _) = run(&s, "uk");
    assert_eq!(e.len(), 1, "{e:#?}");
    assert_eq!(e[0].kind, EntranceKind::Level, "{e:#?}");
    // 2 cm spacing: 2,500 points/m², where 15 mm is about what can be told.
    let det = Detectability::load_default().unwrap();
    let md = det.min_detectable_m(e[0].density_pts_m2);
    let want = if md > 0.015 {
        Verdict::Undetermined
    } else {
        Verdict::Accessible
    };
    assert_eq!(e[0].verdict, want, "{}", e[0].reason);
    // Under us-ada (6.4 mm) the same door cannot be called accessible.
    let (e, _) = run(&s, "us-ada");
    assert_eq!(e[0].verdict, Verdict::Undetermined, "{}", e[0].reason);
}

const PROFILES: [&str; 5] = ["paper", "uk", "eu-20mm", "us-ada", "es"];

#[test]
fn baseboards_plinths_and_window_bases_are_no_entrance_under_any_profile() {
    // (proud, height): a baseboard, a plinth, a shop-window base.
    for (proud, h) in [(0.012, 0.08), (0.03, 0.35), (0.03, 0.45)] {
        let s = Scene {
            plinth: Some((proud, h)),
            ..Default::default()
        };
        for prof in PROFILES {
            let (e, _) = run(&s, prof);
            assert!(e.is_empty(), "{prof}, ledge {proud} x {h}: {e:#?}");
        }
    }
}

#[test]
fn a_step_in_front_of_a_flush_door_is_an_entrance_under_any_profile() {
    // No door opening: the step alone makes the entrance (its tread stands
    // 0.3 m in front of the wall).
    let s = Scene {
        flush_step: Some(((2.0, 3.2), F - 0.3, 0.1)),
        ..Default::default()
    };
    for prof in PROFILES {
        let (e, _) = run(&s, prof);
        assert_eq!(e.len(), 1, "{prof}: {e:#?}");
        assert_eq!(e[0].kind, EntranceKind::SingleStep, "{prof}: {e:#?}");
        assert_eq!(e[0].verdict, Verdict::Inaccessible, "{prof}: {e:#?}");
        assert!((e[0].risers[0].height_m - 0.1).abs() < 0.01, "{e:#?}");
    }
}

#[test]
fn a_long_ledge_without_an_opening_is_no_entrance() {
    // The same step, but running 5 m along the façade: a ledge.
    let s = Scene {
        flush_step: Some(((-0.4, 4.9), F - 0.3, 0.1)),
        ..Default::default()
    };
    for prof in PROFILES {
        let (e, _) = run(&s, prof);
        assert!(e.is_empty(), "{prof}: {e:#?}");
    }
}

#[test]
fn a_step_narrower_than_its_door_says_why_it_is_a_barrier() {
    use crate::model::{Side, Step};
    let mut s = Step {
        stretch: 0,
        side: Side::Left,
        height_max_m: 0.025,
        height_median_m: 0.025,
        width_m: 0.7,
        edge: [[0.0, 5.0, 0.0], [0.7, 5.0, 0.0]],
        ground_z: 0.0,
        point_ids: Vec::new(),
        barrier: true,
        evidence: Default::default(),
        door_width_m: Some(1.1),
    };
    let base = "single 25 mm step; profile paper allows 15 mm".to_string();
    let note = |s: &Step, v| {
        super::group::door_note(base.clone(), v, &[(0, 0.025)], std::slice::from_ref(s), 0.8)
    };
    assert_eq!(
        note(&s, Verdict::Inaccessible),
        "single 25 mm step; profile paper allows 15 mm; the step is 0.70 m wide and leaves the 1.10 m door no 0.80 m step-free passage"
    );
    // Not inaccessible (a riser lower than what the density can tell):
    // nothing to explain.
    assert_eq!(note(&s, Verdict::Undetermined), base);
    // A barrier by its own width.
    s.door_width_m = None;
    assert_eq!(note(&s, Verdict::Inaccessible), base);
}
