//! Stage tests: synthetic shapes whose answer is known, then simulated
//! streets scored per point against the simulator's truth.

#[path = "support/sim_eval.rs"]
mod sim_eval;

use umbral::config::{PipelineConfig, Profile};
use umbral::detect::{detect_stretch, Method};
use umbral::model::{label, Side, Stretch, StretchFrame, StretchPoints};

/// Small deterministic noise generator (xorshift), uniform in [-a, a].
struct Noise(u64);
impl Noise {
    fn next(&mut self, a: f64) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0) * a
    }
}

/// A synthetic scene along +x: scanner at (0, 0, 2.4), left façade at
/// y = `facade_y`, ground z = `grade` · x.
struct Scene {
    pts: Vec<[f64; 3]>,
    noise: Noise,
    spacing: f64,
    grade: f64,
    /// Half-range of the uniform noise on each coordinate.
    noise_m: f64,
}

impl Scene {
    fn new(grade: f64) -> Scene {
        Scene {
            pts: Vec::new(),
            noise: Noise(0x9e37_79b9_7f4a_7c15),
            spacing: 0.015,
            grade,
            noise_m: 0.003,
        }
    }
    fn push(&mut self, x: f64, y: f64, z: f64) {
        let n = self.noise_m;
        let p = [
            x + self.noise.next(n),
            y + self.noise.next(n),
            z + self.noise.next(n),
        ];
        self.pts.push(p);
    }
    /// Points on a rectangle spanned from `o` by `e1`, `e2`, unless `skip`.
    fn rect(
        &mut self,
        o: [f64; 3],
        e1: [f64; 3],
        e2: [f64; 3],
        skip: &dyn Fn(f64, f64, f64) -> bool,
    ) {
        let l1 = (e1[0] * e1[0] + e1[1] * e1[1] + e1[2] * e1[2]).sqrt();
        let l2 = (e2[0] * e2[0] + e2[1] * e2[1] + e2[2] * e2[2]).sqrt();
        let (n1, n2) = ((l1 / self.spacing) as usize, (l2 / self.spacing) as usize);
        for i in 0..=n1 {
            for j in 0..=n2 {
                let (s, t) = (i as f64 / n1.max(1) as f64, j as f64 / n2.max(1) as f64);
                let p = [
                    o[0] + s * e1[0] + t * e2[0],
                    o[1] + s * e1[1] + t * e2[1],
                    o[2] + s * e1[2] + t * e2[2],
                ];
                if !skip(p[0], p[1], p[2]) {
                    self.push(p[0], p[1], p[2]);
                }
            }
        }
    }
    /// Ground from y0 to y1 (x from -1 to 6), following the grade.
    fn ground(&mut self, y0: f64, y1: f64, dz: f64, skip: &dyn Fn(f64, f64) -> bool) {
        let g = self.grade;
        let nx = (7.0 / self.spacing) as usize;
        let ny = ((y1 - y0) / self.spacing) as usize;
        for i in 0..=nx {
            for j in 0..=ny {
                let x = -1.0 + i as f64 * self.spacing;
                let y = y0 + j as f64 * self.spacing;
                if !skip(x, y) {
                    self.push(x, y, g * x + dz);
                }
            }
        }
    }
    /// A vertical wall at y from x -1 to 6, z from the ground to 3.5 m.
    fn wall(&mut self, y: f64) {
        let g = self.grade;
        let nx = (7.0 / self.spacing) as usize;
        let nz = (3.5 / self.spacing) as usize;
        for i in 0..=nx {
            for j in 0..=nz {
                let x = -1.0 + i as f64 * self.spacing;
                let z = g * x + j as f64 * self.spacing;
                self.push(x, y, z);
            }
        }
    }
    /// A level scene sampled every `spacing` with `noise_m` of noise.
    fn sampled(spacing: f64, noise_m: f64) -> Scene {
        Scene {
            spacing,
            noise_m,
            ..Scene::new(0.0)
        }
    }
    /// The façade at y = 6 (x from -1 to 6, 3.5 m high) with a door
    /// opening over x0..x1 from the floor `floor` up 2.1 m: the door leaf
    /// 0.1 m behind the wall and the opening's floor between them.
    fn wall_with_door(&mut self, x0: f64, x1: f64, floor: f64) {
        self.rect(
            [-1.0, 6.0, 0.0],
            [7.0, 0.0, 0.0],
            [0.0, 0.0, 3.5],
            &|x, _, z| x > x0 && x < x1 && z < floor + 2.1,
        );
        self.rect(
            [x0, 6.1, floor],
            [x1 - x0, 0.0, 0.0],
            [0.0, 0.0, 2.1],
            &|_, _, _| false,
        );
        self.rect(
            [x0, 6.0, floor],
            [x1 - x0, 0.0, 0.0],
            [0.0, 0.1, 0.0],
            &|_, _, _| false,
        );
    }
    /// A box step against the façade at `facade_y`: x in [x0, x1], depth
    /// `depth` in front, from the ground (at z0 + grade·x) up to `h` above it.
    fn step(&mut self, facade_y: f64, x0: f64, x1: f64, depth: f64, z0: f64, h: f64) {
        self.wedge(facade_y, x0, x1, depth, z0, h, h);
    }
    /// [`Scene::step`] whose height changes linearly along x from `h0` at
    /// `x0` to `h1` at `x1` (a variable step: its top slopes along the façade).
    #[allow(clippy::too_many_arguments)]
    fn wedge(&mut self, facade_y: f64, x0: f64, x1: f64, depth: f64, z0: f64, h0: f64, h1: f64) {
        let g = self.grade;
        let y = facade_y - depth;
        let s = self.spacing;
        let nx = ((x1 - x0) / s) as usize;
        let nd = (depth / s) as usize;
        let height = |x: f64| h0 + (h1 - h0) * (x - x0) / (x1 - x0);
        for i in 0..=nx {
            let x = x0 + i as f64 * (x1 - x0) / nx as f64;
            let base = g * x + z0;
            let h = height(x);
            let nz = (h / s).ceil() as usize + 1;
            for j in 0..=nz {
                self.push(x, y, base + h * j as f64 / nz as f64);
            }
            for k in 0..=nd {
                self.push(x, y + k as f64 * depth / nd as f64, base + h);
            }
        }
        for x in [x0, x1] {
            let base = g * x + z0;
            let h = height(x);
            let nz = (h / s).ceil() as usize + 1;
            for j in 0..=nz {
                for k in 0..=nd {
                    self.push(
                        x,
                        y + k as f64 * depth / nd as f64,
                        base + h * j as f64 / nz as f64,
                    );
                }
            }
        }
    }
    fn stretch(&self) -> Stretch {
        let g = self.grade;
        let n = (1.0 + g * g).sqrt();
        let mut points = StretchPoints::default();
        for (i, p) in self.pts.iter().enumerate() {
            points.push(p[0], p[1], p[2], i as f64, i as u64);
        }
        let owned = points.len();
        Stretch {
            frame: StretchFrame {
                index: 0,
                origin: [0.0, 0.0, 2.4],
                end: [5.0, 0.0, 2.4 + 5.0 * g],
                v: [1.0 / n, 0.0, g / n],
                w: [0.0, 1.0, 0.0],
                u: [-g / n, 0.0, 1.0 / n],
                station_start: 0.0,
                station_end: 5.0,
                t_enter: None,
                t_exit: None,
            },
            points,
            owned,
        }
    }
}

fn cfg() -> (PipelineConfig, Profile) {
    (
        PipelineConfig::load(None).unwrap(),
        Profile::load("paper").unwrap(),
    )
}

/// A street scene with a façade at y = 6 and a sidewalk in front of it.
fn facade_scene(grade: f64, step: Option<(f64, f64, f64, f64)>) -> Scene {
    let mut s = Scene::new(grade);
    let (x0, x1, depth, h) = step.unwrap_or((0.0, 0.0, 0.0, 0.0));
    let under = move |x: f64, y: f64| step.is_some() && x > x0 && x < x1 && y > 6.0 - depth;
    s.ground(2.0, 6.0, 0.0, &under);
    s.wall(6.0);
    if step.is_some() {
        s.step(6.0, x0, x1, depth, 0.0, h);
    }
    s
}

fn count(labels: &[u8], code: u8) -> usize {
    labels.iter().filter(|&&l| l == code).count()
}

#[test]
fn normals_of_a_plane_are_vertical_and_of_a_wall_horizontal() {
    let mut plane = Vec::new();
    let mut wall = Vec::new();
    let mut n = Noise(7);
    for i in 0..40 {
        for j in 0..40 {
            plane.push([i as f64 * 0.02, j as f64 * 0.02, n.next(0.002)]);
            wall.push([i as f64 * 0.02, n.next(0.002), j as f64 * 0.02]);
        }
    }
    let nz = umbral::steps::normal_nz(&plane, 25);
    assert!(nz.iter().all(|&v| v > 0.95), "plane normals not vertical");
    let nz = umbral::steps::normal_nz(&wall, 25);
    assert!(nz.iter().all(|&v| v < 0.05), "wall normals not horizontal");
}

#[test]
fn box_step_is_one_group_of_the_right_size_for_both_methods() {
    let (cfg, prof) = cfg();
    let st = facade_scene(0.0, Some((2.0, 3.0, 0.3, 0.05))).stretch();
    for m in [Method::Umbral, Method::Paper] {
        let r = detect_stretch(&st, &cfg, &prof, m);
        let barriers: Vec<_> = r.steps.iter().filter(|s| s.barrier).collect();
        println!(
            "{m:?}: {:?}",
            barriers
                .iter()
                .map(|s| (s.width_m, s.height_max_m, s.height_median_m))
                .collect::<Vec<_>>()
        );
        assert_eq!(barriers.len(), 1, "{m:?}: {:?}", r.steps);
        let s = barriers[0];
        assert_eq!(s.side, Side::Left);
        assert!((s.width_m - 1.0).abs() <= 0.05, "{m:?} width {}", s.width_m);
        assert!(
            (s.height_max_m - 0.05).abs() <= 0.005,
            "{m:?} height {}",
            s.height_max_m
        );
        assert!(count(&r.labels, label::BARRIER_STEP) > 0);
        let left = r.sides.iter().find(|s| s.side == Side::Left).unwrap();
        assert!(left.has_roi);
        assert!((left.facade_offset_m.unwrap() - 6.0).abs() < 0.02);
    }
}

#[test]
fn narrow_step_is_dropped_by_the_width_test() {
    let (cfg, prof) = cfg();
    let st = facade_scene(0.0, Some((1.5, 2.1, 0.3, 0.05))).stretch();
    for m in [Method::Umbral, Method::Paper] {
        let r = detect_stretch(&st, &cfg, &prof, m);
        assert_eq!(count(&r.labels, label::BARRIER_STEP), 0, "{m:?}");
        assert!(count(&r.labels, label::NARROW_STEP) > 0, "{m:?}");
        assert!(r.steps.iter().all(|s| !s.barrier));
    }
}

#[test]
fn curb_three_metres_in_front_of_the_facade_is_outside_the_roi() {
    let (cfg, prof) = cfg();
    let mut s = Scene::new(0.0);
    s.ground(1.0, 3.0, -0.12, &|_, _| false); // road
    s.rect(
        [-1.0, 3.0, -0.12],
        [7.0, 0.0, 0.0],
        [0.0, 0.0, 0.12],
        &|_, _, _| false,
    ); // curb riser
    s.ground(3.0, 6.0, 0.0, &|_, _| false); // sidewalk
    s.wall(6.0);
    let st = s.stretch();
    for m in [Method::Umbral, Method::Paper] {
        let r = detect_stretch(&st, &cfg, &prof, m);
        for (k, &l) in r.labels.iter().enumerate() {
            if st.points.y[k] < 3.5 {
                assert_eq!(
                    l,
                    label::OUTSIDE,
                    "{m:?}: point at y {} in the ROI",
                    st.points.y[k]
                );
            }
        }
        assert!(r.steps.is_empty(), "{m:?}");
    }
}

#[test]
fn step_high_above_the_ground_is_not_a_barrier() {
    let (cfg, prof) = cfg();
    let mut s = Scene::new(0.0);
    // A 0.35 m terrace (a wall, higher than any step) with a 50 mm step on it.
    s.ground(2.0, 6.0, 0.0, &|x, y| x > 1.0 && x < 4.0 && y > 5.0);
    s.wall(6.0);
    s.step(6.0, 1.0, 4.0, 1.0, 0.0, 0.35);
    s.step(6.0, 2.0, 3.0, 0.5, 0.35, 0.05);
    let st = s.stretch();
    for m in [Method::Umbral, Method::Paper] {
        let r = detect_stretch(&st, &cfg, &prof, m);
        assert_eq!(count(&r.labels, label::BARRIER_STEP), 0, "{m:?}");
        assert!(r.steps.iter().all(|s| !s.barrier), "{m:?}");
    }
}

#[test]
fn side_without_facade_has_no_roi_and_says_why() {
    let (cfg, prof) = cfg();
    let mut s = facade_scene(0.0, None);
    // Right side: an open square with one tree trunk.
    s.ground(-8.0, -1.5, 0.0, &|_, _| false);
    s.rect(
        [2.0, -5.0, 0.0],
        [0.3, 0.0, 0.0],
        [0.0, 0.0, 3.0],
        &|_, _, _| false,
    );
    let st = s.stretch();
    let r = detect_stretch(&st, &cfg, &prof, Method::Umbral);
    let right = r.sides.iter().find(|s| s.side == Side::Right).unwrap();
    assert!(!right.has_roi);
    assert!(
        right.note.as_deref().unwrap_or("").contains("no façade"),
        "{:?}",
        right.note
    );
    let left = r.sides.iter().find(|s| s.side == Side::Left).unwrap();
    assert!(left.has_roi);
}

#[test]
fn small_step_on_a_sloped_street_is_found_by_umbral() {
    let (cfg, prof) = cfg();
    let st = facade_scene(0.06, Some((2.0, 3.2, 0.3, 0.03))).stretch();
    let r = detect_stretch(&st, &cfg, &prof, Method::Umbral);
    let b: Vec<_> = r.steps.iter().filter(|s| s.barrier).collect();
    assert_eq!(b.len(), 1, "{:?}", r.steps);
    assert!(
        (b[0].height_max_m - 0.03).abs() <= 0.006,
        "{}",
        b[0].height_max_m
    );
    assert!((b[0].width_m - 1.2).abs() <= 0.06, "{}", b[0].width_m);
}

/// A 15 mm × 1.2 m step on a sidewalk scanned at `spacing` with uniform
/// noise of ±`noise_m`: the found steps and how each compares with the
/// detectable height and the evidence rule.
fn sparse_small_step(
    spacing: f64,
    noise_m: f64,
) -> Vec<(
    umbral::model::Step,
    umbral::detectability::StepDetectability,
)> {
    let (cfg, prof) = cfg();
    let mut s = Scene::new(0.0);
    s.spacing = spacing;
    s.noise_m = noise_m;
    let under = |x: f64, y: f64| x > 2.0 && x < 3.2 && y > 5.7;
    s.ground(2.0, 6.0, 0.0, &under);
    s.wall(6.0);
    s.step(6.0, 2.0, 3.2, 0.3, 0.0, 0.015);
    let r = detect_stretch(&s.stretch(), &cfg, &prof, Method::Umbral);
    let det = umbral::detectability::Detectability::load_default().unwrap();
    let f = umbral::detectability::step_detectability(
        &r.steps,
        std::slice::from_ref(&r),
        &det,
        prof.step.min_height_m,
    );
    r.steps.into_iter().zip(f).collect()
}

#[test]
fn a_well_measured_step_below_the_detectable_height_stays_a_barrier() {
    // ~620 pts/m² (0.04 m grid), noise ±4 mm: the calibration asks for
    // ~19 mm there, but each 0.2 m bin of the riser measures the 15 mm
    // offset on ~10 points a side, many standard errors above zero.
    let found = sparse_small_step(0.04, 0.004);
    let b: Vec<_> = found.iter().filter(|(s, _)| s.barrier).collect();
    assert_eq!(b.len(), 1, "{found:?}");
    let (s, d) = b[0];
    assert!(
        d.below_detectable && d.well_supported,
        "{d:?} {:?}",
        s.evidence
    );
    assert!(
        (s.height_max_m - 0.015).abs() <= 0.004,
        "{}",
        s.height_max_m
    );
    assert!(s.evidence.strong_bins >= 5, "{:?}", s.evidence);
    // The same scene in noise ±25 mm (σ 14 mm): the detector now also
    // chains the noise of the sidewalk into "steps" of 15-23 mm; none has
    // bins that stand out enough to be well supported, so any of them below
    // the detectable height is demoted. (Since a riser ends where the open
    // ground is seen behind its line, Round 7, the lowest of these chains
    // are trimmed narrow here, as the real step's end bins are in this
    // noise: the ones left are the 19-23 mm chains, none below the
    // detectable height; the first scene checks the demotion rule's other
    // side.)
    let found = sparse_small_step(0.04, 0.025);
    let noise: Vec<_> = found.iter().filter(|(s, _)| s.barrier).collect();
    assert!(noise.len() >= 2, "{found:?}");
    for (s, d) in noise {
        assert!(!d.well_supported, "{d:?} {:?}", s.evidence);
    }
}

#[test]
fn variable_step_whose_top_slopes_along_the_facade_is_one_barrier() {
    // A 1.2 m wide step 0.3 m deep rising from 10 mm to 190 mm along the
    // façade: its top changes by 30 mm per 0.2 m bin, more than
    // `link_level_m` (25 mm) allows, so only the sloping-top link holds it together.
    let (cfg, prof) = cfg();
    let mut sc = Scene::new(0.0);
    let (x0, x1, depth) = (2.0, 3.2, 0.3);
    sc.ground(2.0, 6.0, 0.0, &|x, y| x > x0 && x < x1 && y > 6.0 - depth);
    sc.wall(6.0);
    sc.wedge(6.0, x0, x1, depth, 0.0, 0.01, 0.19);
    let st = sc.stretch();
    let r = detect_stretch(&st, &cfg, &prof, Method::Umbral);
    let b: Vec<_> = r.steps.iter().filter(|s| s.barrier).collect();
    assert_eq!(b.len(), 1, "{:?}", r.steps);
    assert!(b[0].height_max_m > 0.13, "{}", b[0].height_max_m);
    assert!(b[0].width_m > 0.9, "{}", b[0].width_m);
    // Without it the chain breaks where the top changes faster than
    // link_level_m per bin: no piece is a door wide.
    let mut no_slope = cfg.clone();
    no_slope.umbral.link_slope_max = 0.0;
    let r = detect_stretch(&st, &no_slope, &prof, Method::Umbral);
    let wide = r
        .steps
        .iter()
        .filter(|s| s.barrier && s.width_m > 0.9)
        .count();
    assert_eq!(wide, 0, "{:?}", r.steps);
}

#[test]
fn protruding_step_is_as_wide_as_between_its_end_faces() {
    // A 0.86 m wide, 0.1 m high step 0.3 m deep whose corners were not seen
    // (the riser within 8 cm of either end, the tread's and the end faces'
    // front 6 cm there: a pole, a pedestrian's legs), but whose end faces
    // were behind them: 0.70 m of riser, 0.86 m from face to face. (With
    // the riser's own extent as its width, this step is narrow.)
    let (cfg, prof) = cfg();
    let mut sc = Scene::new(0.0);
    let (x0, x1, depth, h) = (2.0, 2.86, 0.3, 0.1);
    let y = 6.0 - depth;
    sc.ground(2.0, 6.0, 0.0, &|x, yy| x > x0 && x < x1 && yy > y);
    sc.wall(6.0);
    sc.rect(
        [x0, y, 0.0],
        [x1 - x0, 0.0, 0.0],
        [0.0, 0.0, h],
        &|x, _, _| x < x0 + 0.08 || x > x1 - 0.08,
    );
    // ... nor the tread's front edge there (the corner).
    sc.rect(
        [x0, y, h],
        [x1 - x0, 0.0, 0.0],
        [0.0, depth, 0.0],
        &|x, yy, _| (x < x0 + 0.08 || x > x1 - 0.08) && yy < y + 0.06,
    );
    // The end faces' front 6 cm (at the corners) are hidden too, so no
    // riser-line point reaches the step's ends.
    for x in [x0, x1] {
        sc.rect(
            [x, y, 0.0],
            [0.0, depth, 0.0],
            [0.0, 0.0, h],
            &|_, yy, _| yy < y + 0.06,
        );
    }
    let st = sc.stretch();
    let r = detect_stretch(&st, &cfg, &prof, Method::Umbral);
    let b: Vec<_> = r.steps.iter().filter(|s| s.barrier).collect();
    assert_eq!(b.len(), 1, "{:?}", r.steps);
    assert!((b[0].width_m - 0.86).abs() <= 0.04, "{}", b[0].width_m);
}

/// A step `h` high, 1.2 m wide (x 2.07-3.27: its ends inside the 0.2 m
/// bins, as a real step's fall) and 0.3 m deep protruding from the façade,
/// all of it seen, on a level sidewalk: the barrier steps found and the
/// sidewalk points beside its ends (more than 2 cm past them along the
/// façade, within 3 cm of the riser line) labelled a barrier step.
fn protruding_low_step(h: f64) -> (Vec<umbral::model::Step>, usize) {
    let (cfg, prof) = cfg();
    let st = facade_scene(0.0, Some((2.07, 3.27, 0.3, h))).stretch();
    let r = detect_stretch(&st, &cfg, &prof, Method::Umbral);
    let beside = (0..st.points.len())
        .filter(|&k| {
            let (x, y) = (st.points.x[k], st.points.y[k]);
            r.labels[k] == label::BARRIER_STEP
                && !(2.05..=3.29).contains(&x)
                && (y - 5.7).abs() < 0.03
        })
        .count();
    (r.steps.into_iter().filter(|s| s.barrier).collect(), beside)
}

#[test]
fn low_protruding_step_is_as_wide_as_its_riser_not_the_sidewalk_beside_it() {
    // Beyond a protruding step's end the riser line crosses the open
    // sidewalk, whose points near the ground pass the nearest-surface test
    // as often as the riser's foot does; the riser's extent is that of its
    // points clear of the ground's noise (30 mm: dense enough to measure an
    // end), or the end faces' (60 mm).
    // The open ground is looked for behind the riser plane where the chain
    // measured it (an end bin only partly covered by the step can place its
    // edge centimetres in front of the riser, and the sidewalk in front of
    // it then lay "behind": the 30 mm step came out 1.147 m before Round 8).
    for (h, tol) in [(0.03, 0.03), (0.06, 0.03)] {
        let (b, beside) = protruding_low_step(h);
        assert_eq!(b.len(), 1, "{h}: {b:?}");
        println!("{h}: width {:.3} m, {beside} beside", b[0].width_m);
        assert!((b[0].width_m - 1.2).abs() <= tol, "{h}: {}", b[0].width_m);
        assert!(beside <= 5, "{h}: {beside} sidewalk points beside the ends");
    }
}

#[test]
fn fifteen_mm_step_fully_seen_is_found_at_its_true_width() {
    // A 15 mm riser keeps only its top part clear of the ground's noise:
    // too few points to measure an end from, so its width must not come
    // from them (it would be cut short).
    let (b, _) = protruding_low_step(0.015);
    assert_eq!(b.len(), 1, "{b:?}");
    assert!(b[0].width_m >= 1.2 - 0.03, "{}", b[0].width_m);
    assert!(b[0].width_m <= 1.2 + 0.15, "{}", b[0].width_m);
}

/// A door opening x0..x1 in the façade at y = 6, its door 0.12 m behind the
/// façade line, with a step `h` high flush with the façade in the opening
/// (its riser on the façade line, its tread running back to the door), as
/// the simulator builds a non-protruding door step; a level sidewalk; its
/// points `spacing` apart with `noise` (m) on each coordinate.
fn flush_door_step(x0: f64, x1: f64, h: f64, spacing: f64, noise: f64) -> Scene {
    flush_door_step_with_riser(x0, x1, h, spacing, noise).0
}

/// [`flush_door_step`], and the range of its riser's points.
fn flush_door_step_with_riser(
    x0: f64,
    x1: f64,
    h: f64,
    spacing: f64,
    noise: f64,
) -> (Scene, std::ops::Range<usize>) {
    let mut sc = Scene::new(0.0);
    sc.spacing = spacing;
    sc.noise_m = noise;
    let (w, back, top) = (x1 - x0, 0.12, 2.2);
    sc.ground(2.0, 6.0, 0.0, &|_, _| false);
    sc.rect(
        [-1.0, 6.0, 0.0],
        [x0 + 1.0, 0.0, 0.0],
        [0.0, 0.0, 3.5],
        &|_, _, _| false,
    );
    // The façade ends at x = 5.8 (the stretch's last façade points).
    sc.rect(
        [x1, 6.0, 0.0],
        [5.8 - x1, 0.0, 0.0],
        [0.0, 0.0, 3.5],
        &|_, _, _| false,
    );
    sc.rect(
        [x0, 6.0, h + top],
        [w, 0.0, 0.0],
        [0.0, 0.0, 3.5 - h - top],
        &|_, _, _| false,
    );
    let at = sc.pts.len();
    sc.rect([x0, 6.0, 0.0], [w, 0.0, 0.0], [0.0, 0.0, h], &|_, _, _| {
        false
    });
    let riser = at..sc.pts.len();
    sc.rect([x0, 6.0, h], [w, 0.0, 0.0], [0.0, back, 0.0], &|_, _, _| {
        false
    });
    sc.rect(
        [x0, 6.0 + back, h],
        [w, 0.0, 0.0],
        [0.0, 0.0, top],
        &|_, _, _| false,
    );
    for x in [x0, x1] {
        sc.rect(
            [x, 6.0, 0.0],
            [0.0, back, 0.0],
            [0.0, 0.0, h + top],
            &|_, _, _| false,
        );
    }
    (sc, riser)
}

#[test]
fn low_flush_door_step_is_as_wide_as_its_door_where_the_facade_model_follows_the_door() {
    // A 30 mm x 0.82 m flush step: in the middle of the stretch, and near
    // its end (the façade's points end at x = 5.8), where the façade model's
    // median window is cut short: over the opening's last bin (x 5.0-5.5)
    // it follows the door, 0.12 m behind the façade line, and over the
    // bin before it the wall, so the riser's distance from the model jumps
    // by 0.12 m within the step, and the chain broke in two narrow steps
    // (seed 719's entrance 2, measured under 0.8 m on four streets).
    for x0 in [2.07, 4.6] {
        let w = flush_barrier_width(flush_door_step(x0, x0 + 0.82, 0.03, 0.015, 0.003), x0);
        assert!((w - 0.82).abs() <= 0.03, "{x0}: {w}");
    }
}

/// The width of the one barrier step umbral's detector finds in `sc` (a
/// flush door step placed at `x0`, named in the messages).
fn flush_barrier_width(sc: Scene, x0: f64) -> f64 {
    let (cfg, prof) = cfg();
    let r = detect_stretch(&sc.stretch(), &cfg, &prof, Method::Umbral);
    let b: Vec<_> = r.steps.iter().filter(|s| s.barrier).collect();
    assert_eq!(b.len(), 1, "{x0}: {:?}", r.steps);
    println!("{x0}: width {:.4} m", b[0].width_m);
    b[0].width_m
}

#[test]
fn flush_door_step_ends_at_its_jambs_not_short_of_them() {
    // A 45 mm x 0.82 m flush door step, just over the 0.8 m passage, its
    // points 2 cm apart with 5 mm of noise on each coordinate (a door's
    // reveal seen obliquely carries its range noise partly along the
    // façade): the riser following stops at the first jamb point above the
    // tread, which the noise puts up to 5 mm inside the opening, and the
    // riser's last point lies up to a spacing short of it. With the end
    // midway between the two this step came out under 0.8 m at x0 = 2.07
    // (label 7, no barrier: the test fails); at the jamb point it is
    // 0.810 m at all four positions.
    for x0 in [2.07, 2.074, 2.078, 2.082] {
        let w = flush_barrier_width(flush_door_step(x0, x0 + 0.82, 0.045, 0.02, 0.005), x0);
        assert!((0.805..=0.83).contains(&w), "{x0}: {w}");
    }
}

/// Of the points of part `name` that `keep` keeps: how many are labelled a
/// barrier step, and how many there are.
fn barrier_share(
    parts: &[(&str, std::ops::Range<usize>)],
    labels: &[u8],
    name: &str,
    keep: impl Fn(usize) -> bool,
) -> (usize, usize) {
    let rg = parts.iter().find(|p| p.0 == name).unwrap().1.clone();
    let ks: Vec<usize> = rg.filter(|&k| keep(k)).collect();
    let n = ks
        .iter()
        .filter(|&&k| labels[k] == label::BARRIER_STEP)
        .count();
    (n, ks.len())
}

#[test]
fn end_faces_are_labelled_and_the_plinth_beside_them_is_not() {
    // A 1 m wide, 0.1 m high step 0.3 m deep against the façade, its end
    // faces seen, and beside each end a plinth 5 cm proud of the wall and
    // 12 cm high, 1 cm clear of the face (its front lies between the wall and the riser, above the
    // ground: where end-face candidates are looked for). Every point's
    // surface is known: the riser's front and its end faces (what the
    // simulator's truth counts as riser) must be labelled 5; the plinth,
    // the wall, the tread and the sidewalk (beyond the step's ends, or in
    // front of the riser) must not be, beyond a few points in the corners'
    // noise.
    let (cfg, prof) = cfg();
    let mut sc = Scene::new(0.0);
    let (x0, x1, depth, h) = (2.0, 3.0, 0.3, 0.1);
    let y = 6.0 - depth;
    let mut parts: Vec<(&str, std::ops::Range<usize>)> = Vec::new();
    let mut mark = |sc: &Scene, name: &'static str, from: usize| {
        parts.push((name, from..sc.pts.len()));
        sc.pts.len()
    };
    let mut at = 0;
    sc.ground(2.0, 6.0, 0.0, &|x, yy| {
        (x > x0 && x < x1 && yy > y) || (!(x0..=x1).contains(&x) && yy > 5.95)
    });
    at = mark(&sc, "ground", at);
    sc.wall(6.0);
    at = mark(&sc, "wall", at);
    for (p0, p1) in [(x0 - 0.6, x0 - 0.01), (x1 + 0.01, x1 + 0.6)] {
        // Plinth: front face and top, beside the step.
        sc.rect(
            [p0, 5.95, 0.0],
            [p1 - p0, 0.0, 0.0],
            [0.0, 0.0, 0.12],
            &|_, _, _| false,
        );
        sc.rect(
            [p0, 5.95, 0.12],
            [p1 - p0, 0.0, 0.0],
            [0.0, 0.05, 0.0],
            &|_, _, _| false,
        );
    }
    at = mark(&sc, "plinth", at);
    sc.rect(
        [x0, y, 0.0],
        [x1 - x0, 0.0, 0.0],
        [0.0, 0.0, h],
        &|_, _, _| false,
    );
    at = mark(&sc, "riser", at);
    for x in [x0, x1] {
        sc.rect(
            [x, y, 0.0],
            [0.0, depth - 0.05, 0.0],
            [0.0, 0.0, h],
            &|_, _, _| false,
        );
    }
    at = mark(&sc, "end face", at);
    sc.rect(
        [x0, y, h],
        [x1 - x0, 0.0, 0.0],
        [0.0, depth, 0.0],
        &|_, _, _| false,
    );
    mark(&sc, "tread", at);
    let st = sc.stretch();
    let r = detect_stretch(&st, &cfg, &prof, Method::Umbral);
    let b: Vec<_> = r.steps.iter().filter(|s| s.barrier).collect();
    assert_eq!(b.len(), 1, "{:?}", r.steps);
    // Points of a part, and how many of them are labelled 5; `inner`: only
    // those off the two levels (a riser's bottom and top rows lie on the
    // ground and on the tread: no label can tell them from those).
    let share = |name: &str, inner: bool| {
        barrier_share(&parts, &r.labels, name, |k| {
            !inner || (st.points.z[k] > 0.01 && st.points.z[k] < h - 0.01)
        })
    };
    let all: Vec<_> = ["riser", "end face", "plinth", "wall", "tread", "ground"]
        .iter()
        .map(|&p| (p, share(p, false), share(p, true)))
        .collect();
    for name in ["riser", "end face"] {
        let (n, of) = share(name, true);
        assert!(n as f64 >= 0.95 * of as f64, "{name}: {all:?}");
    }
    for name in ["plinth", "wall", "ground"] {
        let (n, _) = share(name, false);
        assert!(n <= 5, "{name}: {all:?}");
    }
    // The tread's front row and side columns lie on the riser's and the
    // faces' top corners.
    let (n, of) = share("tread", false);
    assert!(n as f64 <= 0.02 * of as f64, "tread: {all:?}");
    // The width runs face to face.
    assert!((b[0].width_m - 1.0).abs() <= 0.03, "{}", b[0].width_m);
}

#[test]
fn level_tread_on_a_grade_hidden_in_its_middle_is_one_step_as_wide_as_its_riser() {
    // A 1 m wide step 0.3 m deep on an 8 % grade whose tread is level (as
    // built: the sidewalk climbs along it), so its riser is 0.14 m high at
    // its lower end and 0.06 m at the other. The middle 0.6 m of the tread
    // is hidden (a pedestrian standing on it); the riser is seen all along.
    // Only a bin at each end then holds an edge, and the two edges' heights
    // above the sidewalk differ by 8 % x 0.8 m = 64 mm, far more than
    // `link_level_m`: at the same absolute height they are one tread.
    let (cfg, prof) = cfg();
    let g = 0.08;
    let mut sc = Scene::new(g);
    let (x0, x1, depth) = (2.0, 3.0, 0.3);
    let y = 6.0 - depth;
    let top = 0.1 + g * 2.5;
    let mut parts: Vec<(&str, std::ops::Range<usize>)> = Vec::new();
    let at = sc.pts.len();
    sc.ground(2.0, 6.0, 0.0, &|x, yy| x > x0 && x < x1 && yy > y);
    parts.push(("ground", at..sc.pts.len()));
    sc.wall(6.0);
    // The riser, from the sidewalk up to the level top.
    let at = sc.pts.len();
    let sp = sc.spacing;
    let nx = ((x1 - x0) / sp) as usize;
    for i in 0..=nx {
        let x = x0 + i as f64 * (x1 - x0) / nx as f64;
        let h = top - g * x;
        let nz = (h / sp).ceil() as usize + 1;
        for j in 0..=nz {
            sc.push(x, y, g * x + h * j as f64 / nz as f64);
        }
    }
    parts.push(("riser", at..sc.pts.len()));
    let at = sc.pts.len();
    sc.rect(
        [x0, y, top],
        [x1 - x0, 0.0, 0.0],
        [0.0, depth, 0.0],
        &|x, _, _| x > x0 + 0.2 && x < x1 - 0.2,
    );
    parts.push(("tread", at..sc.pts.len()));
    // The pedestrian: legs and body rising from the tread's front, 4 cm
    // behind the riser, over the hidden middle. In front of the upper
    // window they are no walkable surface, so those bins have no edge.
    sc.rect(
        [x0 + 0.2, y + 0.04, top],
        [x1 - x0 - 0.4, 0.0, 0.0],
        [0.0, 0.0, 1.0],
        &|_, _, _| false,
    );
    let st = sc.stretch();
    let r = detect_stretch(&st, &cfg, &prof, Method::Umbral);
    let b: Vec<_> = r.steps.iter().filter(|s| s.barrier).collect();
    assert_eq!(b.len(), 1, "{:?}", r.steps);
    assert!((b[0].width_m - 1.0).abs() <= 0.05, "{}", b[0].width_m);
    assert!(
        b[0].height_max_m > 0.11 && b[0].height_max_m < 0.15,
        "{}",
        b[0].height_max_m
    );
    let labelled = |name: &str, inner: bool| {
        barrier_share(&parts, &r.labels, name, |k| {
            let (x, z) = (st.points.x[k], st.points.z[k]);
            !inner || (z > g * x + 0.01 && z < top - 0.01)
        })
    };
    // The riser is labelled all along, across the hidden middle too ...
    let (n, of) = labelled("riser", true);
    assert!(n as f64 >= 0.95 * of as f64, "riser {n} of {of}");
    // ... the sidewalk and the tread are not (beyond the corners' rows).
    let (n, _) = labelled("ground", false);
    assert!(n <= 5, "ground {n}");
    let (n, of) = labelled("tread", false);
    assert!(n as f64 <= 0.05 * of as f64, "tread {n} of {of}");
}

/// Simulated streets, on seeds the detector was not developed on (its
/// development used seeds 4-10; 101-199 are kept for `scripts/accuracy.sh`).
#[test]
fn simulated_streets_umbral_beats_paper() {
    let (cfg, prof) = cfg();
    let base = tempfile::tempdir().unwrap();
    let mut results = Vec::new();
    for (kind, seed) in [("straight", 2), ("straight", 3), ("sloped", 2)] {
        let dir = base.path().join(format!("{kind}_{seed}"));
        sim_eval::simulate(&dir, kind, 40.0, seed, 1.0);
        let street = sim_eval::load(&dir, &cfg);
        let mut fpc = [0usize; 16];
        let u = sim_eval::score(&street, &cfg, &prof, Method::Umbral, true, &mut fpc);
        let p = sim_eval::score(&street, &cfg, &prof, Method::Paper, true, &mut fpc);
        println!(
            "{kind} seed {seed}: umbral P {:.3} R {:.3} F1 {:.3} | paper P {:.3} R {:.3} F1 {:.3}",
            u.precision(),
            u.recall(),
            u.f1(),
            p.precision(),
            p.recall(),
            p.f1()
        );
        results.push((kind, seed, u.precision(), u.f1(), p.f1()));
    }
    for (kind, seed, up, u, p) in results {
        assert!(u >= UMBRAL_MIN_F1, "{kind} seed {seed}: umbral F1 {u:.3}");
        assert!(
            up >= UMBRAL_MIN_PRECISION,
            "{kind} seed {seed}: umbral precision {up:.3}"
        );
        assert!(
            u >= p + 0.2,
            "{kind} seed {seed}: umbral {u:.3} vs paper {p:.3}"
        );
    }
}

/// At a quarter of the default density the paper's 25-NN normals see
/// almost no riser; umbral's level offsets still do.
#[test]
fn quarter_density_umbral_stays_well_above_paper() {
    let (cfg, prof) = cfg();
    let base = tempfile::tempdir().unwrap();
    for (kind, seed) in [("straight", 3), ("narrow", 3)] {
        let dir = base.path().join(format!("{kind}_{seed}_q"));
        sim_eval::simulate(&dir, kind, 30.0, seed, 0.25);
        let street = sim_eval::load(&dir, &cfg);
        let mut fpc = [0usize; 16];
        let u = sim_eval::score(&street, &cfg, &prof, Method::Umbral, true, &mut fpc);
        let p = sim_eval::score(&street, &cfg, &prof, Method::Paper, true, &mut fpc);
        println!(
            "{kind} seed {seed} 0.25x: umbral P {:.3} R {:.3} F1 {:.3} | paper F1 {:.3}",
            u.precision(),
            u.recall(),
            u.f1(),
            p.f1()
        );
        assert!(
            u.f1() >= UMBRAL_QUARTER_MIN_F1,
            "{kind} seed {seed} 0.25x: umbral F1 {:.3}",
            u.f1()
        );
        assert!(
            u.f1() >= p.f1() + 0.4,
            "{kind} seed {seed} 0.25x: umbral {:.3} vs paper {:.3}",
            u.f1(),
            p.f1()
        );
    }
}

/// What umbral reliably reaches on these unseen streets at default density
/// (measured: F1 0.933, 0.906, 0.915; precision 0.933, 0.884, 0.958), with
/// a margin; the target is 0.95 (see docs/accuracy.md).
const UMBRAL_MIN_F1: f64 = 0.85;
const UMBRAL_MIN_PRECISION: f64 = 0.85;
/// ... and at a quarter of it (measured: F1 0.870 straight, 0.812 narrow;
/// the paper's method 0.000 on both).
const UMBRAL_QUARTER_MIN_F1: f64 = 0.7;

/// `st` without its points nearer the path than `lane_m` (in the
/// stretch's own frame, as the stages measure it), and the indices of the
/// points kept.
fn without_lane(st: &Stretch, lane_m: f64) -> (Stretch, Vec<usize>) {
    let fr = umbral::roi::LocalFrame::of(st);
    let p = &st.points;
    let keep: Vec<usize> = (0..p.len())
        .filter(|&i| fr.local(p.x[i], p.y[i], p.z[i]).1.abs() >= lane_m)
        .collect();
    let mut thin = StretchPoints::default();
    for &i in &keep {
        thin.push(p.x[i], p.y[i], p.z[i], p.gps_time[i], p.id[i]);
    }
    let thin = Stretch {
        frame: st.frame.clone(),
        points: thin,
        owned: keep.iter().filter(|&&i| i < st.owned).count(),
    };
    (thin, keep)
}

/// The streaming engine does not keep the points of the scanner's own lane
/// (nearer the path than `roi.min_distance_m`, `Router::with_lane`): a
/// quarter of a street scan. Every stage must give the same result without
/// them, for both detectors, on a curved street (where the lane's edge and
/// the cutting planes are not square to each other) and on a narrow
/// pedestrian street (façades within reach of the entrance stage's
/// cross-sections from the lane).
#[test]
fn stages_give_the_same_result_without_the_scanners_lane() {
    let (cfg, prof) = cfg();
    let base = tempfile::tempdir().unwrap();
    let (mut total, mut lane, mut steps) = (0usize, 0usize, 0usize);
    let mut stretches = Vec::new();
    for kind in ["curved", "narrow"] {
        let dir = base.path().join(kind);
        sim_eval::simulate(&dir, kind, 30.0, 5, 1.0);
        stretches.extend(sim_eval::load(&dir, &cfg).stretches);
    }
    for st in &stretches {
        let (thin, keep) = without_lane(st, cfg.roi.min_distance_m);
        total += st.owned;
        lane += st.owned - thin.owned;
        for m in [Method::Umbral, Method::Paper] {
            let full = detect_stretch(st, &cfg, &prof, m);
            let part = detect_stretch(&thin, &cfg, &prof, m);
            let i = st.frame.index;
            assert_eq!(full.steps, part.steps, "stretch {i} {m:?}: steps");
            assert_eq!(full.sides, part.sides, "stretch {i} {m:?}: sides");
            assert_eq!(
                full.entrances, part.entrances,
                "stretch {i} {m:?}: entrances"
            );
            let mut k = 0;
            for (j, &l) in full.labels.iter().enumerate() {
                if keep.get(k) == Some(&j) {
                    assert_eq!(part.labels[k], l, "stretch {i} {m:?}: label of point {j}");
                    k += 1;
                } else {
                    assert_eq!(l, label::OUTSIDE, "stretch {i} {m:?}: lane point {j}");
                }
            }
            steps += full.steps.len();
        }
    }
    assert!(
        lane * 10 > total,
        "{lane} of {total} owned points in the lane"
    );
    assert!(steps > 0, "no step to compare");
}

/// [`stages_give_the_same_result_without_the_scanners_lane`] where the
/// lane is within reach of the entrance stage: a façade 2.5 m from the path
/// (its cross-sections look 1.5 m in front of the wall), a recessed door
/// with a 100 mm step in front, and ground from under the scanner to the
/// wall.
#[test]
fn a_facade_near_the_lane_gives_the_same_entrance_without_the_lane() {
    let (cfg, prof) = cfg();
    let mut s = Scene::new(0.0);
    let under = |x: f64, y: f64| x > 1.9 && x < 3.1 && y > 2.2;
    s.ground(-1.0, 2.5, 0.0, &under);
    let door = |x: f64, _: f64, z: f64| x > 2.0 && x < 3.0 && z < 2.2;
    s.rect([-1.0, 2.5, 0.0], [7.0, 0.0, 0.0], [0.0, 0.0, 3.5], &door);
    s.rect(
        [2.0, 2.62, 0.1],
        [1.0, 0.0, 0.0],
        [0.0, 0.0, 2.1],
        &|_, _, _| false,
    );
    s.step(2.5, 1.9, 3.1, 0.3, 0.0, 0.1);
    let st = s.stretch();
    let (thin, keep) = without_lane(&st, cfg.roi.min_distance_m);
    assert!(keep.len() < st.points.len(), "no point in the lane");
    for m in [Method::Umbral, Method::Paper] {
        let full = detect_stretch(&st, &cfg, &prof, m);
        let part = detect_stretch(&thin, &cfg, &prof, m);
        assert!(
            !full.entrances.candidates.is_empty(),
            "{m:?}: no entrance candidate"
        );
        assert_eq!(full.entrances, part.entrances, "{m:?}: entrances");
        assert_eq!(full.steps, part.steps, "{m:?}: steps");
        assert_eq!(full.sides, part.sides, "{m:?}: sides");
    }
}

/// A protruding step `h` high, 1.2 m wide (x 2.0-3.2), 0.3 m deep in front
/// of the façade at y = 6, scanned from the scanner's path (x, 0, 2.4) with
/// the range noise of an MLS scanner: each point is moved along its beam
/// only, by `sigma` (1 σ; the sum of three uniform draws). The riser's
/// points lie strictly between the two levels, so every point's surface is
/// known. Returns the stretch and each part's points.
fn beam_noise_step(h: f64, sigma: f64) -> (Stretch, Vec<(&'static str, std::ops::Range<usize>)>) {
    let mut sc = Scene::new(0.0);
    let (x0, x1, depth) = (2.0, 3.2, 0.3);
    let y = 6.0 - depth;
    let s = 0.015;
    let mut parts: Vec<(&'static str, std::ops::Range<usize>)> = Vec::new();
    let mut raw: Vec<[f64; 3]> = Vec::new();
    let mut mark = |raw: &Vec<[f64; 3]>, name: &'static str, from: &mut usize| {
        parts.push((name, *from..raw.len()));
        *from = raw.len();
    };
    let mut at = 0;
    let grid =
        |raw: &mut Vec<[f64; 3]>, o: [f64; 3], e1: [f64; 3], e2: [f64; 3], n1: usize, n2: usize| {
            for i in 0..=n1 {
                for j in 0..=n2 {
                    let (u, v) = (i as f64 / n1.max(1) as f64, j as f64 / n2.max(1) as f64);
                    raw.push([
                        o[0] + u * e1[0] + v * e2[0],
                        o[1] + u * e1[1] + v * e2[1],
                        o[2] + u * e1[2] + v * e2[2],
                    ]);
                }
            }
        };
    // Sidewalk, not under the step.
    let (nx, ny) = ((7.0 / s) as usize, (4.0 / s) as usize);
    for i in 0..=nx {
        for j in 0..=ny {
            let (px, py) = (-1.0 + i as f64 * s, 2.0 + j as f64 * s);
            if !(px > x0 && px < x1 && py > y) {
                raw.push([px, py, 0.0]);
            }
        }
    }
    mark(&raw, "ground", &mut at);
    grid(
        &mut raw,
        [-1.0, 6.0, 0.0],
        [7.0, 0.0, 0.0],
        [0.0, 0.0, 3.5],
        nx,
        (3.5 / s) as usize,
    );
    mark(&raw, "wall", &mut at);
    // The riser's rows strictly between the levels, 5 mm apart.
    let rows = (h / 0.005).ceil() as usize;
    let nxr = ((x1 - x0) / s) as usize;
    for i in 0..=nxr {
        for j in 0..rows {
            raw.push([
                x0 + (x1 - x0) * i as f64 / nxr as f64,
                y,
                h * (j as f64 + 0.5) / rows as f64,
            ]);
        }
    }
    mark(&raw, "riser", &mut at);
    for px in [x0, x1] {
        for k in 0..=((depth - 0.05) / s) as usize {
            for j in 0..rows {
                raw.push([px, y + k as f64 * s, h * (j as f64 + 0.5) / rows as f64]);
            }
        }
    }
    mark(&raw, "end face", &mut at);
    grid(
        &mut raw,
        [x0, y, h],
        [x1 - x0, 0.0, 0.0],
        [0.0, depth, 0.0],
        nxr,
        (depth / s) as usize,
    );
    mark(&raw, "tread", &mut at);
    for p in raw {
        let b = [0.0, p[1], p[2] - 2.4];
        let n = (b[1] * b[1] + b[2] * b[2]).sqrt();
        let e = sigma * (sc.noise.next(1.0) + sc.noise.next(1.0) + sc.noise.next(1.0));
        sc.pts
            .push([p[0], p[1] + e * b[1] / n, p[2] + e * b[2] / n]);
    }
    (sc.stretch(), parts)
}

#[test]
fn riser_corners_go_to_the_surface_the_beam_met() {
    // Range noise moves a point along its beam: a riser point near the
    // foot or the top lands as often among the sidewalk's or the tread's
    // points as on the riser plane, and one displacement moves it both
    // across and up. The beam's line through the point meets the step's
    // profile once, so the point's surface is known whatever the noise
    // (given the fitted levels and plane): the riser's points between the
    // two levels are labelled 5, the sidewalk in front of the riser and the
    // tread behind it are not. The nearest-surface test in each surface's
    // own noise scale loses a third of a 30 mm riser's points at 8 mm noise.
    let (mut cfg, prof) = cfg();
    for (h, min_riser) in [(0.03, 0.95), (0.1, 0.95)] {
        let (mut st, parts) = beam_noise_step(h, 0.008);
        // A timed trajectory: the scanner's own path (an untimed street
        // axis keeps the nearest-surface test).
        (st.frame.t_enter, st.frame.t_exit) = (Some(0.0), Some(1.0));
        let mid = |k: usize| (2.05..=3.15).contains(&st.points.x[k]);
        let near = |k: usize| mid(k) && (st.points.y[k] - 5.7).abs() <= 0.03;
        let mut run = |beam: bool| {
            cfg.umbral.beam_riser_test = beam;
            let r = detect_stretch(&st, &cfg, &prof, Method::Umbral);
            let b: Vec<_> = r.steps.iter().filter(|s| s.barrier).cloned().collect();
            let riser = barrier_share(&parts, &r.labels, "riser", mid);
            let ground = barrier_share(&parts, &r.labels, "ground", near);
            let tread = barrier_share(&parts, &r.labels, "tread", near);
            println!("{h} beam {beam}: riser {riser:?} ground {ground:?} tread {tread:?}");
            (b, riser, ground, tread)
        };
        let old = run(false);
        let (b, riser, ground, tread) = run(true);
        assert_eq!(b.len(), 1, "{h}: {b:?}");
        assert!((b[0].width_m - 1.2).abs() <= 0.03, "{h}: {}", b[0].width_m);
        assert!(
            riser.0 as f64 >= min_riser * riser.1 as f64,
            "{h}: riser {riser:?}, without the beam test {:?}",
            old.1
        );
        // The wrongly labelled points of the levels near the riser: fewer
        // than a tenth of the riser's.
        assert!(
            (ground.0 + tread.0) as f64 <= 0.1 * riser.1 as f64,
            "{h}: ground {ground:?} tread {tread:?}"
        );
        // Without time the trajectory is no scanner's path: the nearest-
        // surface test, whatever the setting.
        let untimed = {
            let mut st = st.clone();
            (st.frame.t_enter, st.frame.t_exit) = (None, None);
            let r = detect_stretch(&st, &cfg, &prof, Method::Umbral);
            barrier_share(&parts, &r.labels, "riser", mid)
        };
        assert_eq!(untimed, old.1, "{h}: untimed");
    }
}

#[test]
fn stair_whose_lowest_riser_is_hidden_is_found_from_the_sliver_of_its_first_tread() {
    // Three 0.15 m risers 0.3 m apart in front of a door 0.45 m up, 1 m
    // wide. A car parked in front hides the sidewalk before the stair (out
    // to beyond the ROI's front band), the first riser and the front 22 cm
    // of the first tread: of that tread the scan holds only the 8 cm strip
    // before the second riser, the last points of the cross-section. The
    // second riser's lower window then reaches past them. When a candidate
    // edge needed both windows whole, no edge was tried there: the lowest
    // riser in sight sat 0.30 m above the ground and the stair went
    // unreported (seed 1213's entrance 3: 1,237 riser points, none
    // labelled); here a chain mixing two risers came out 0.30 m high.
    let (cfg, prof) = cfg();
    let mut sc = Scene::sampled(0.02, 0.004);
    let (x0, x1, h, t) = (2.0, 3.0, 0.15, 0.3);
    let ys = [6.0 - 3.0 * t, 6.0 - 2.0 * t, 6.0 - t];
    let seen_from = ys[1] - 0.08;
    let mut parts: Vec<(&str, std::ops::Range<usize>)> = Vec::new();
    sc.ground(2.0, 6.0, 0.0, &|x, y| {
        (x > x0 - 0.3 && x < x1 + 0.3 && y > 4.0 && y < ys[0]) || (x > x0 && x < x1 && y >= ys[0])
    });
    // The wall, with the door opening above the landing.
    sc.wall_with_door(x0, x1, 3.0 * h);
    for (j, &y) in ys.iter().enumerate() {
        let z = j as f64 * h;
        if j > 0 {
            let at = sc.pts.len();
            sc.rect(
                [x0, y, z],
                [x1 - x0, 0.0, 0.0],
                [0.0, 0.0, h],
                &|_, _, _| false,
            );
            parts.push((["", "riser 2", "riser 3"][j], at..sc.pts.len()));
        }
        // The tread on top of this riser, to the next riser (the landing to
        // the wall); the first one only behind `seen_from`.
        sc.rect(
            [x0, y, z + h],
            [x1 - x0, 0.0, 0.0],
            [0.0, t, 0.0],
            &|_, yy, _| yy < seen_from,
        );
        // End faces (the first level's in the car's shadow).
        if j > 0 {
            for x in [x0, x1] {
                sc.rect([x, y, z], [0.0, 6.0 - y, 0.0], [0.0, 0.0, h], &|_, _, _| {
                    false
                });
            }
        }
    }
    let st = sc.stretch();
    let r = detect_stretch(&st, &cfg, &prof, Method::Umbral);
    let b: Vec<_> = r.steps.iter().filter(|s| s.barrier).collect();
    assert!(!b.is_empty(), "{:?}", r.steps);
    for s in &b {
        assert!((s.width_m - 1.0).abs() <= 0.05, "{}", s.width_m);
        assert!((s.height_max_m - h).abs() <= 0.01, "{}", s.height_max_m);
    }
    // Both risers in sight are labelled, off their corners.
    let (mut n, mut of) = (0, 0);
    for name in ["riser 2", "riser 3"] {
        let (m, all) = barrier_share(&parts, &r.labels, name, |k| {
            let (x, zr) = (st.points.x[k], st.points.z[k] % h);
            x > x0 + 0.05 && x < x1 - 0.05 && zr > 0.02 && zr < h - 0.02
        });
        n += m;
        of += all;
    }
    assert_mostly_barrier(n, of, 100, 0.95, "risers");
}

/// Each step's (barrier, width, maximum height), for assertion messages.
fn barrier_width_height(steps: &[umbral::model::Step]) -> Vec<(bool, f64, f64)> {
    steps
        .iter()
        .map(|s| (s.barrier, s.width_m, s.height_max_m))
        .collect()
}

/// At least `share` of `of` points (and more than `min` of them) are
/// labelled a barrier step.
fn assert_mostly_barrier(n: usize, of: usize, min: usize, share: f64, what: &str) {
    assert!(
        of > min && n as f64 >= share * of as f64,
        "{what}: {n} of {of} labelled 5"
    );
}

#[test]
fn stair_riser_seen_in_part_is_labelled_with_its_stair() {
    // Three 0.15 m risers 0.3 m apart in front of a door 0.45 m up, 1.2 m
    // wide. A car parked in front hides the left part of the first riser,
    // its tread and the sidewalk before it: that riser is seen over 0.45 m
    // only and measures narrower than the paper's 0.8 m, while the two
    // above it are seen whole and are barriers. It is a riser of the same
    // stair, so its points are barrier points too, though it is not listed
    // as a step of its own (seeds 1249 and 1213: 199 and 71 riser points of
    // found stairs were labelled narrow). A lone 0.6 m step stays narrow
    // (`narrow_step_is_dropped_by_the_width_test`).
    let (cfg, prof) = cfg();
    let mut sc = Scene::sampled(0.02, 0.004);
    let (x0, x1, h, t) = (2.0, 3.2, 0.15, 0.3);
    let xv = 2.75;
    let ys = [6.0 - 3.0 * t, 6.0 - 2.0 * t, 6.0 - t];
    let mut parts: Vec<(&str, std::ops::Range<usize>)> = Vec::new();
    sc.ground(2.0, 6.0, 0.0, &|x, y| {
        (x > x0 - 0.5 && x < xv && y < ys[0]) || (x > x0 && x < x1 && y >= ys[0])
    });
    sc.wall_with_door(x0, x1, 3.0 * h);
    for (j, &y) in ys.iter().enumerate() {
        let z = j as f64 * h;
        let at = sc.pts.len();
        sc.rect(
            [x0, y, z],
            [x1 - x0, 0.0, 0.0],
            [0.0, 0.0, h],
            &|x, _, _| j == 0 && x < xv,
        );
        parts.push((["riser 1", "riser 2", "riser 3"][j], at..sc.pts.len()));
        sc.rect(
            [x0, y, z + h],
            [x1 - x0, 0.0, 0.0],
            [0.0, t, 0.0],
            &|x, _, _| j == 0 && x < xv,
        );
        for x in [x0, x1] {
            if j == 0 && x == x0 {
                continue;
            }
            sc.rect([x, y, z], [0.0, 6.0 - y, 0.0], [0.0, 0.0, h], &|_, _, _| {
                false
            });
        }
    }
    let st = sc.stretch();
    let r = detect_stretch(&st, &cfg, &prof, Method::Umbral);
    let b: Vec<_> = r.steps.iter().filter(|s| s.barrier).collect();
    let seen = barrier_width_height(&r.steps);
    // The stair is listed by its whole risers; the part-seen one is
    // labelled with it but not listed (its width is not the stair's).
    assert!(
        !b.is_empty() && b.iter().all(|s| (s.width_m - (x1 - x0)).abs() <= 0.05),
        "{seen:?}"
    );
    for name in ["riser 1", "riser 2", "riser 3"] {
        let (n, of) = barrier_share(&parts, &r.labels, name, |k| {
            let (x, zr) = (st.points.x[k], st.points.z[k] % h);
            x > x0.max(if name == "riser 1" { xv } else { x0 }) + 0.05
                && x < x1 - 0.05
                && zr > 0.02
                && zr < h - 0.02
        });
        assert_mostly_barrier(n, of, 50, 0.9, name);
    }
}

#[test]
fn low_block_in_front_of_a_barrier_step_is_no_riser_of_it() {
    // A 0.15 m step 1.2 m wide in front of a door, and on the sidewalk
    // 0.3 m before it a 0.45 m wide, 40 mm high block (a mat, a grating).
    // The block's face is a narrow riser in front of the barrier whose top
    // is level with the step's foot, but it is no riser of a stair: a
    // quarter as high as the step. It stays narrow (code 7), not 5.
    let (cfg, prof) = cfg();
    let mut sc = Scene::sampled(0.012, 0.004);
    let (x0, x1, h, y) = (2.0, 3.2, 0.15, 5.7);
    let (b0, b1, bh, by) = (2.3, 2.75, 0.04, 5.2);
    sc.ground(2.0, 6.0, 0.0, &|x, yy| {
        (x > x0 && x < x1 && yy >= y) || (x > b0 && x < b1 && yy >= by && yy < by + 0.2)
    });
    sc.wall_with_door(x0, x1, h);
    sc.rect(
        [x0, y, 0.0],
        [x1 - x0, 0.0, 0.0],
        [0.0, 0.0, h],
        &|_, _, _| false,
    );
    sc.rect(
        [x0, y, h],
        [x1 - x0, 0.0, 0.0],
        [0.0, 6.0 - y, 0.0],
        &|_, _, _| false,
    );
    for x in [x0, x1] {
        sc.rect(
            [x, y, 0.0],
            [0.0, 6.0 - y, 0.0],
            [0.0, 0.0, h],
            &|_, _, _| false,
        );
    }
    let at = sc.pts.len();
    sc.rect(
        [b0, by, 0.0],
        [b1 - b0, 0.0, 0.0],
        [0.0, 0.0, bh],
        &|_, _, _| false,
    );
    let block = at..sc.pts.len();
    sc.rect(
        [b0, by, bh],
        [b1 - b0, 0.0, 0.0],
        [0.0, 0.2, 0.0],
        &|_, _, _| false,
    );
    for x in [b0, b1] {
        sc.rect([x, by, 0.0], [0.0, 0.2, 0.0], [0.0, 0.0, bh], &|_, _, _| {
            false
        });
    }
    let st = sc.stretch();
    let r = detect_stretch(&st, &cfg, &prof, Method::Umbral);
    let seen = barrier_width_height(&r.steps);
    assert!(
        r.steps.iter().any(|s| s.barrier
            && (s.width_m - (x1 - x0)).abs() <= 0.05
            && (s.height_max_m - h).abs() <= 0.01),
        "{seen:?}"
    );
    let labels: Vec<u8> = block.clone().map(|k| r.labels[k]).collect();
    let narrow = labels.iter().filter(|&&l| l == label::NARROW_STEP).count();
    assert!(
        !labels.contains(&label::BARRIER_STEP) && 3 * narrow > labels.len(),
        "block face: {narrow} of {} narrow, labels {:?}",
        labels.len(),
        (0..9u8)
            .map(|c| labels.iter().filter(|&&l| l == c).count())
            .collect::<Vec<_>>()
    );
}

#[test]
fn riser_foot_is_labelled_up_to_the_ends_of_a_flush_step() {
    // A 0.1 m x 1.03 m flush door step, points 2 cm apart, 3 mm of noise,
    // at four positions along the bins. Beyond the chain's end bins (a bin
    // only partly covered by the step often fails the surface tests) the
    // riser is followed point by point, by its points above a quarter of
    // its height; its foot there used to keep the sidewalk's label: within
    // 0.25 m of the ends (off the corners and the two levels' rows) 86 of
    // 96 riser points got code 5 at x0 = 2.03. Now the foot there is told
    // from the sidewalk as in the chain's bins: 95-96 of 96.
    let (cfg, prof) = cfg();
    for x0 in [2.03, 2.08, 2.13, 2.18] {
        let x1 = x0 + 1.03;
        let (sc, riser) = flush_door_step_with_riser(x0, x1, 0.1, 0.02, 0.003);
        let st = sc.stretch();
        let r = detect_stretch(&st, &cfg, &prof, Method::Umbral);
        let ends: Vec<usize> = riser
            .filter(|&k| {
                let (x, z) = (st.points.x[k], st.points.z[k]);
                (x < x0 + 0.25 || x > x1 - 0.25)
                    && x > x0 + 0.01
                    && x < x1 - 0.01
                    && z > 0.01
                    && z < 0.09
            })
            .collect();
        let n = ends
            .iter()
            .filter(|&&k| r.labels[k] == label::BARRIER_STEP)
            .count();
        println!("{x0}: {n} of {} riser points near the ends", ends.len());
        assert!(
            ends.len() > 60 && n as f64 >= 0.95 * ends.len() as f64,
            "{x0}: {n} of {} riser points near the ends labelled 5",
            ends.len()
        );
    }
}

/// A simulated street (`kind`, `length` m, `seed`, ordinary density) kept
/// in the temporary directory, its truth, and the stretches read back.
fn sim_street(kind: &str, length: f64, seed: u64) -> (sim_eval::Street, serde_json::Value) {
    sim_street_at(kind, length, seed, 1.0)
}

/// [`sim_street`] at `density` times the ordinary density.
fn sim_street_at(
    kind: &str,
    length: f64,
    seed: u64,
    density: f64,
) -> (sim_eval::Street, serde_json::Value) {
    let (cfg, _) = cfg();
    let tag = if density == 1.0 {
        String::new()
    } else {
        format!("-x{density}")
    };
    let dir = std::env::temp_dir().join(format!("umbral-test-{kind}-{length}-{seed}{tag}"));
    sim_eval::simulate(&dir, kind, length, seed, density);
    let truth =
        serde_json::from_str(&std::fs::read_to_string(dir.join("truth.json")).unwrap()).unwrap();
    (sim_eval::load(&dir, &cfg), truth)
}

/// The widest barrier step that umbral's detector (with `cfg`) lists within
/// 0.5 m of entrance `e` of `street` (0 when none).
fn barrier_width_at(street: &sim_eval::Street, e: &serde_json::Value, cfg: &PipelineConfig) -> f64 {
    let (_, prof) = self::cfg();
    let (ex, ey) = (e["x"].as_f64().unwrap(), e["y"].as_f64().unwrap());
    let mut best = 0.0f64;
    for st in &street.stretches {
        for s in detect_stretch(st, cfg, &prof, Method::Umbral).steps {
            let mid = [
                0.5 * (s.edge[0][0] + s.edge[1][0]),
                0.5 * (s.edge[0][1] + s.edge[1][1]),
            ];
            if s.barrier && (mid[0] - ex).hypot(mid[1] - ey) < 0.5 {
                best = best.max(s.width_m);
            }
        }
    }
    best
}

/// Entrance `id` of a simulated street (`kind`, `length`, `seed`), a flush
/// single step `width` m wide (checked against the truth), and the widest
/// barrier step listed at it with `tweak` applied to the default
/// configuration and with the default (printed under `what`).
fn flush_step_widths(
    (kind, length, seed, id): (&str, f64, u64, u64),
    width: f64,
    what: &str,
    tweak: impl Fn(&mut PipelineConfig),
) -> (f64, f64) {
    let (cfg, _) = cfg();
    let (street, truth) = sim_street(kind, length, seed);
    let e = entrance(&truth, id);
    let ew = e["width"].as_f64().unwrap();
    assert!(e["kind"] == "step" && e["protrusion"] == 0.0 && (ew - width).abs() < 1e-3);
    let mut other = cfg.clone();
    tweak(&mut other);
    let (w1, w2) = (
        barrier_width_at(&street, e, &other),
        barrier_width_at(&street, e, &cfg),
    );
    println!("{what}: {w1:.3} m (0: no barrier step), default: {w2:.3} m");
    (ew, w2)
}

fn entrance(truth: &serde_json::Value, id: u64) -> &serde_json::Value {
    truth["entrances"]
        .as_array()
        .unwrap()
        .iter()
        .find(|e| e["id"] == id)
        .unwrap()
}

#[test]
fn flush_door_step_is_followed_two_bins_to_its_jambs() {
    // Seed 1001's straight street (Table 3), entrance 5: a 65 mm x 0.90 m
    // flush door step, seen whole. The wall beside the door is coplanar
    // with the riser and rises above the tread, the door 12 cm behind the
    // riser fills the tread's window with its points, and each bin's
    // surfaces are fitted on it and its two neighbours: the chain's edges
    // stop two bins short of the left jamb. Followed into only the one bin
    // beyond each end, the riser measured 0.786 m, under the 0.8 m passage
    // (label 7, the entrance missed on the straight and the sloped street);
    // into two, it ends at the jamb.
    let (ew, w2) = flush_step_widths(("straight", 40.0, 1001, 5), 0.9035, "one bin", |c| {
        c.umbral.end_follow_bins = 1
    });
    assert!((w2 - ew).abs() <= 0.03, "{w2:.3} m for a {ew:.3} m step");
}

#[test]
fn a_stray_point_above_the_tread_does_not_end_a_flush_step_short_of_its_jamb() {
    // Seed 1319's straight street, entrance 4: a 0.2 m x 0.813 m flush door
    // step beside a plinth, seen whole. The riser following stopped at the
    // first point above the tread on the riser line at each end, a point of
    // the door's reveal that the range noise had carried 5-9 mm into the
    // opening: 0.797 m, under the 0.8 m passage, and the entrance missed
    // (on the sloped street of the same seed too). The wall is two such
    // points: 0.80-0.83 m.
    let (ew, w2) = flush_step_widths(("straight", 45.0, 1319, 4), 0.813, "one wall point", |c| {
        c.umbral.end_wall_points = 1
    });
    assert!(
        (0.80..=ew + 0.02).contains(&w2),
        "{w2:.3} m for a {ew:.3} m step"
    );
}

#[test]
fn edges_on_a_ramp_do_not_chain_into_a_barrier_step() {
    // Seed 1303's straight street, entrance 3: a 2.5 m long 5.8 % ramp up to
    // a 65 mm step at the door. In the cross-section that holds the ramp's
    // lateral face, sidewalk and ramp points share each window and the
    // levels read a 58 mm "step" 1.6 m in front of the façade; the bins
    // further along hold the ramp's own 10 mm pseudo-edges (a window's mean
    // lies half a window from the edge). They chained on their upper
    // levels alone, 40 mm apart at their foot, and the following along
    // the ramp's surface made the chain a 0.98 m barrier step 1.3 m from
    // the door: a false entrance. An edge links to a chain only on the same
    // lower level (the one foot of one riser). Every barrier step of the
    // street now lies at a barrier entrance (within the evaluation's reach:
    // half its width, or its protrusion, plus 0.5 m).
    let (cfg, prof) = cfg();
    let (street, truth) = sim_street("straight", 40.0, 1303);
    let barriers: Vec<(f64, f64, f64)> = truth["entrances"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|e| e["paper_barrier"] == true)
        .map(|e| {
            let f = |k: &str| e[k].as_f64().unwrap();
            (
                f("x"),
                f("y"),
                (0.5 * f("width")).hypot(f("protrusion")) + 0.5,
            )
        })
        .collect();
    assert!(truth["entrances"]
        .as_array()
        .unwrap()
        .iter()
        .any(|e| e["id"] == 3 && e["kind"] == "step_ramp"));
    let mut listed = 0;
    for st in &street.stretches {
        for s in detect_stretch(st, &cfg, &prof, Method::Umbral).steps {
            if !s.barrier {
                continue;
            }
            listed += 1;
            // Distance from each entrance point to the step's edge.
            let near = barriers.iter().any(|&(x, y, reach)| {
                let (p, q) = (s.edge[0], s.edge[1]);
                let (vx, vy) = (q[0] - p[0], q[1] - p[1]);
                let l2 = vx * vx + vy * vy;
                let t = if l2 > 0.0 {
                    (((x - p[0]) * vx + (y - p[1]) * vy) / l2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                (p[0] + t * vx - x).hypot(p[1] + t * vy - y) <= reach
            });
            assert!(
                near,
                "barrier step {:.3} m high, {:.3} m wide at ({:.2}, {:.2}) is at no barrier entrance",
                s.height_max_m, s.width_m, s.edge[0][0], s.edge[0][1]
            );
        }
    }
    assert!(listed >= 5, "{listed} barrier steps listed");
}

#[test]
fn a_step_on_a_ramps_top_stays_a_barrier_and_a_flush_ramp_top_does_not() {
    // Seed 1321's straight street at a quarter of the ordinary density
    // (held-out, Round 14), entrance 14: a ramp of 7.4 % rising to a 20 mm
    // step at the door. The step is measured 25 mm high, below the 47 mm
    // detectable at that density, and it is well measured (8 strong bins),
    // but its lower window lies on the ramp, whose slope (-0.08) fails the
    // evidence rule's level test: demoted to label 8, the entrance missed.
    // Carried along its slope to the edge, the ramp rises 5 mm from where
    // its window's points lie: 20 mm are left, over the profile's 15 mm.
    // The two ramps of the street that meet their landing flush (entrances
    // 7 and 9) must not become barriers by the same rule.
    let (cfg, prof) = cfg();
    let (street, truth) = sim_street_at("straight", 52.0, 1321, 0.25);
    let e = entrance(&truth, 14);
    assert!(e["kind"] == "step_ramp" && e["riser_heights"][0] == 0.02);
    let ramps: Vec<&serde_json::Value> = truth["entrances"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|e| e["kind"] == "ramp")
        .collect();
    assert_eq!(ramps.len(), 2);
    let results: Vec<_> = street
        .stretches
        .iter()
        .map(|st| detect_stretch(st, &cfg, &prof, Method::Umbral))
        .collect();
    let steps: Vec<umbral::model::Step> = results.iter().flat_map(|r| r.steps.clone()).collect();
    let near = |s: &umbral::model::Step, e: &serde_json::Value, reach: f64| {
        let mid = [
            0.5 * (s.edge[0][0] + s.edge[1][0]),
            0.5 * (s.edge[0][1] + s.edge[1][1]),
        ];
        (mid[0] - e["x"].as_f64().unwrap()).hypot(mid[1] - e["y"].as_f64().unwrap()) < reach
    };
    let mut det = umbral::detectability::Detectability::load_default().unwrap();
    let kept = |det: &umbral::detectability::Detectability| {
        let f = umbral::detectability::step_detectability(
            &steps,
            &results,
            det,
            prof.step.min_height_m,
        );
        steps
            .iter()
            .zip(f)
            .filter(|(s, f)| s.barrier && (!f.below_detectable || f.well_supported))
            .map(|(s, f)| (s.clone(), f))
            .collect::<Vec<_>>()
    };
    let at_step: Vec<_> = kept(&det)
        .into_iter()
        .filter(|(s, _)| near(s, e, 0.5))
        .collect();
    assert!(
        at_step
            .iter()
            .any(|(s, f)| f.below_detectable
                && s.evidence.lower_slope < -det.evidence.max_level_slope),
        "no barrier kept on the ramp's top: {at_step:?}"
    );
    for (s, _) in kept(&det) {
        for r in &ramps {
            assert!(
                !near(&s, r, 0.5 * r["width"].as_f64().unwrap() + 0.5),
                "barrier {:.4} m (rise {:.4} m) at the flush ramp {}",
                s.height_median_m,
                s.evidence.lower_rise_m,
                r["id"]
            );
        }
    }
    // Without the offset at the edge the slope rule demotes the step.
    det.evidence.ramp_top_at_edge = false;
    assert!(!kept(&det).iter().any(|(s, _)| near(s, e, 0.5)));
}

#[test]
fn a_pedestrian_standing_on_a_tread_leaves_the_tread_to_be_fitted() {
    // Held-out seed 1373's curved street (2026-12-22), entrance 14: a
    // 45 mm step protruding 0.32 m, 0.82 m wide, with a pedestrian standing
    // on its tread (0.17 m from the façade, at the entrance's centre) and a
    // car beyond. The pedestrian's points fill the tread's window from the
    // tread up, so the tread's points are too few a share of it for a
    // level: no edge in the middle bins, the riser split into pieces under
    // 0.8 m (label 7, the entrance missed). The window fitted again on its
    // points under `face_cap_m`, seeded by their lowest slice, finds the
    // tread.
    let (cfg, _) = cfg();
    let (street, truth) = sim_street("curved", 60.0, 1373);
    let e = entrance(&truth, 14);
    let ew = e["width"].as_f64().unwrap();
    assert!(e["kind"] == "step" && e["riser_heights"][0] == 0.045 && ew > 0.8);
    assert!(truth["distractors"].as_array().unwrap().iter().any(|d| {
        d["kind"] == "pedestrian"
            && (d["x"].as_f64().unwrap() - e["x"].as_f64().unwrap())
                .hypot(d["y"].as_f64().unwrap() - e["y"].as_f64().unwrap())
                < 0.3
    }));
    let mut uncapped = cfg.clone();
    uncapped.umbral.face_cap_m = 100.0;
    let (w1, w2) = (
        barrier_width_at(&street, e, &uncapped),
        barrier_width_at(&street, e, &cfg),
    );
    println!("without the cap: {w1:.3} m (0: no barrier step), default: {w2:.3} m");
    assert_eq!(w1, 0.0, "the case needs the cap");
    assert!(
        w2 >= 0.8 && w2 <= ew + 0.08,
        "{w2:.3} m for a {ew:.3} m step"
    );
}

#[test]
fn a_step_narrower_than_its_door_that_leaves_it_no_passage_is_a_barrier() {
    // Held-out seed 1381's sloped street (2026-12-22), entrance 8: a 15 mm
    // step protruding 0.3 m in front of a 1.44 m door, on a 6 % grade. Its
    // tread is level, so its riser runs from 58 mm at the downhill end to
    // nothing 0.97 m along (beyond, the tread lies under the sidewalk). The
    // part over the profile's 15 mm is 0.72 m wide: measured under the
    // 0.8 m of a door, the step was narrow (label 7), the entrance missed.
    // The door opening is 1.5 m wide: the step leaves less than 0.8 m of it
    // free, so no wheelchair passes. Entrance 13, a 45 mm step 0.6 m wide in
    // front of a door as narrow, is no barrier and must stay narrow.
    let (cfg, prof) = cfg();
    let (street, truth) = sim_street("sloped", 60.0, 1381);
    let e8 = entrance(&truth, 8);
    assert!(e8["kind"] == "step" && e8["riser_heights"][0] == 0.015);
    assert!(e8["width"].as_f64().unwrap() > 1.4 && e8["riser_max"].as_f64().unwrap() > 0.05);
    let e13 = entrance(&truth, 13);
    assert!(e13["width"].as_f64().unwrap() < 0.7 && e13["paper_barrier"] == false);
    let near = |s: &umbral::model::Step, e: &serde_json::Value| {
        let mid = [
            0.5 * (s.edge[0][0] + s.edge[1][0]),
            0.5 * (s.edge[0][1] + s.edge[1][1]),
        ];
        (mid[0] - e["x"].as_f64().unwrap()).hypot(mid[1] - e["y"].as_f64().unwrap()) < 0.5
    };
    // Without the door openings: no barrier at entrance 8.
    let mut bare = Vec::new();
    for st in &street.stretches {
        for roi in umbral::roi::isolate(st, &cfg.roi) {
            let det = umbral::steps_umbral::detect(
                st,
                &roi,
                &cfg.umbral,
                &prof.step,
                umbral::steps_umbral::Doors::default(),
            );
            bare.extend(det.steps.into_iter().filter(|s| s.barrier));
        }
    }
    assert!(!bare.iter().any(|s| near(s, e8)), "the case needs the door");
    // With them (as `umbral diagnose` runs): a barrier narrower than 0.8 m,
    // and the riser's points labelled 5.
    let w = barrier_width_at(&street, e8, &cfg);
    println!("entrance 8: barrier {w:.3} m wide");
    assert!(w > 0.6 && w < 0.8, "{w:.3} m");
    let (mut five, mut pos) = (0, 0);
    let mut doors = Vec::new();
    for (si, st) in street.stretches.iter().enumerate() {
        let r = detect_stretch(st, &cfg, &prof, Method::Umbral);
        doors.extend(
            r.steps
                .iter()
                .filter(|s| s.barrier && near(s, e8))
                .map(|s| s.door_width_m),
        );
        for i in 0..st.owned {
            if street.positive[si][i] && street.entrance[si][i] == 8 {
                pos += 1;
                five += usize::from(r.labels[i] == label::BARRIER_STEP);
            }
        }
    }
    println!("entrance 8: {five} of {pos} riser points labelled 5");
    assert!(pos > 50 && five * 3 >= pos * 2, "{five} of {pos}");
    // Listed with the door it blocks (1.44 m; the opening is found in
    // 0.1 m bins).
    println!("entrance 8: door widths {doors:?}");
    assert!(!doors.is_empty());
    assert!(doors
        .iter()
        .all(|d| d.is_some_and(|w| (1.3..=1.7).contains(&w))));
    assert_eq!(barrier_width_at(&street, e13, &cfg), 0.0);
}
