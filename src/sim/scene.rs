//! Scene generation, block by block along the street.
//!
//! Every block (`street.block_length` of stations) is generated from its own
//! seed `derive(seed, [block])`, so a block's geometry depends only on the
//! seed and its index; the scanner keeps only the blocks within range. The
//! geometry is built in the street's curvilinear frame (station `s`, lateral
//! `u` outwards from the road edge on each side, height `h`) and turned into
//! world primitives at once. On curves long pieces are split into short
//! chords.

use super::config::{SimConfig, StreetKind};
use super::geometry::{add, cross, norm, scale, sub, Prim, Shape, Tag, V3};
use super::rng::Rng;
use super::street::Street;
use super::truth::{class as C, paper_barrier, DistractorTruth, EntranceKind, EntranceTruth, Side};

/// Cross-section of one side of the street (constant along it).
#[derive(Debug, Clone, Copy)]
pub struct SideParams {
    /// Which side.
    pub side: Side,
    /// Half road width (0 on narrow streets).
    pub road_half: f64,
    /// Kerb height above the road.
    pub curb_h: f64,
    /// Kerb stone width.
    pub curb_w: f64,
    /// Sidewalk width (kerb back to building line).
    pub sidewalk_w: f64,
    /// Cross slope (rise per metre towards the façade).
    pub slope: f64,
}

impl SideParams {
    /// Lateral offset `w` of a distance `u` from the road edge.
    pub fn w(&self, u: f64) -> f64 {
        self.side.sign() * (self.road_half + u)
    }
    /// `u` of a lateral offset.
    pub fn u(&self, w: f64) -> f64 {
        w.abs() - self.road_half
    }
    /// Ground height (relative to the centre line's road level) at `u`.
    pub fn ground_h(&self, u: f64) -> f64 {
        if u < 0.0 {
            0.0
        } else if u < self.curb_w {
            self.curb_h
        } else {
            self.curb_h + self.slope * (u - self.curb_w)
        }
    }
    /// `u` of the building line.
    pub fn building_line(&self) -> f64 {
        self.curb_w + self.sidewalk_w
    }
}

/// Face classes in side-relative terms.
#[derive(Debug, Clone, Copy)]
struct Faces {
    start: u8,
    end: u8,
    front: u8,
    back: u8,
    bottom: u8,
    top: u8,
}

impl Faces {
    fn all(c: u8) -> Self {
        Faces {
            start: c,
            end: c,
            front: c,
            back: c,
            bottom: c,
            top: c,
        }
    }
    fn with_top(c: u8, top: u8) -> Self {
        Faces {
            top,
            ..Faces::all(c)
        }
    }
    /// Box face order −a0, +a0, −a1, +a1, −a2, +a2 with a1 = left normal.
    fn to_array(self, side: Side) -> [u8; 6] {
        let (neg_n, pos_n) = match side {
            Side::Left => (self.front, self.back),
            Side::Right => (self.back, self.front),
        };
        [self.start, self.end, neg_n, pos_n, self.bottom, self.top]
    }
}

/// A façade stretch of one building (for density bookkeeping).
#[derive(Debug, Clone, Copy)]
pub struct FacadeSpan {
    /// Side.
    pub side: Side,
    /// Station range.
    pub s0: f64,
    /// End station.
    pub s1: f64,
    /// `u` of the façade plane.
    pub u: f64,
}

/// One generated block.
#[derive(Debug, Clone)]
pub struct Block {
    /// Block index.
    pub index: u64,
    /// World primitives.
    pub prims: Vec<Prim>,
    /// Entrances (ids assigned in block order).
    pub entrances: Vec<EntranceTruth>,
    /// Distractors.
    pub distractors: Vec<DistractorTruth>,
    /// Façades per building.
    pub facades: Vec<FacadeSpan>,
    /// Station intervals per side where the façade foot is not plain wall
    /// (openings, plinths, shop windows, shutters).
    pub foot_excluded: [Vec<(f64, f64)>; 2],
}

/// The scene generator: street-wide parameters plus the entrance counter.
#[derive(Debug, Clone)]
pub struct SceneGen {
    cfg: SimConfig,
    /// The centre line.
    pub street: Street,
    /// Cross-sections, index 0 left, 1 right.
    pub sides: [SideParams; 2],
    next_id: u32,
    seg: f64,
}

/// Opening in a façade wall.
#[derive(Debug, Clone, Copy)]
struct Opening {
    s0: f64,
    s1: f64,
    /// Top of the opening above the foot.
    top: f64,
    /// Class of the reveal faces and soffit.
    reveal: u8,
}

/// Building depth behind the façade (rays through openings stop inside).
const DEPTH: f64 = 1.6;

impl SceneGen {
    /// Draws the street-wide parameters from the seed.
    pub fn new(cfg: &SimConfig) -> Self {
        let street = Street::new(cfg);
        let mut rng = Rng::derived(cfg.seed, &[0x5EEE7]);
        let s = &cfg.street;
        let narrow = s.kind == StreetKind::Narrow;
        let mk = |side: Side, rng: &mut Rng| SideParams {
            side,
            road_half: if narrow { 0.0 } else { s.road_width / 2.0 },
            curb_h: if narrow {
                0.0
            } else {
                rng.within(s.curb_height)
            },
            curb_w: if narrow { 0.0 } else { 0.15 },
            sidewalk_w: if narrow {
                s.narrow_width / 2.0
            } else {
                rng.within(s.sidewalk_width)
            },
            slope: rng.within(s.cross_slope_percent) / 100.0,
        };
        let left = mk(Side::Left, &mut rng);
        let right = mk(Side::Right, &mut rng);
        SceneGen {
            cfg: cfg.clone(),
            street,
            sides: [left, right],
            next_id: 1,
            seg: if street.radius.is_some() {
                2.0
            } else {
                f64::INFINITY
            },
        }
    }

    /// Number of blocks covering the street.
    pub fn block_count(&self) -> u64 {
        (self.cfg.street.length / self.cfg.street.block_length)
            .ceil()
            .max(1.0) as u64
    }

    /// Station range of block `b`.
    pub fn block_range(&self, b: u64) -> (f64, f64) {
        let l = self.cfg.street.block_length;
        let s0 = b as f64 * l;
        (s0, (s0 + l).min(self.cfg.street.length))
    }

    /// Generates block `b`. Blocks must be generated in increasing order
    /// (entrance ids are assigned sequentially).
    pub fn block(&mut self, b: u64) -> Block {
        let (s0, s1) = self.block_range(b);
        let mut out = Block {
            index: b,
            prims: Vec::new(),
            entrances: Vec::new(),
            distractors: Vec::new(),
            facades: Vec::new(),
            foot_excluded: [Vec::new(), Vec::new()],
        };
        let mut cuts: [Vec<(f64, f64)>; 2] = [Vec::new(), Vec::new()];
        for side in [Side::Left, Side::Right] {
            let mut rng = Rng::derived(self.cfg.seed, &[b, side.index() as u64, 1]);
            self.buildings(&mut out, &mut rng, side, s0, s1, &mut cuts[side.index()]);
        }
        self.ground(&mut out, s0, s1, &cuts);
        for side in [Side::Left, Side::Right] {
            let mut rng = Rng::derived(self.cfg.seed, &[b, side.index() as u64, 2]);
            self.distractors(&mut out, &mut rng, side, s0, s1, &cuts[side.index()]);
        }
        self.occlusion(&mut out);
        out
    }

    // ----- primitive builders -------------------------------------------

    fn sp(&self, side: Side) -> SideParams {
        self.sides[side.index()]
    }

    /// Splits a station range into chords no longer than `self.seg`.
    fn pieces(&self, s0: f64, s1: f64) -> Vec<(f64, f64, bool)> {
        let n = ((s1 - s0) / self.seg).ceil().max(1.0) as usize;
        (0..n)
            .map(|i| {
                let a = s0 + (s1 - s0) * i as f64 / n as f64;
                let b = s0 + (s1 - s0) * (i + 1) as f64 / n as f64;
                (a, b, n > 1)
            })
            .collect()
    }

    /// Half length along the street of a chord, enough to close the joints
    /// of split pieces.
    fn half_len(&self, a: f64, b: f64, w0: f64, w1: f64, split: bool) -> f64 {
        let st = self.street.stretch(w0).max(self.street.stretch(w1));
        (b - a) / 2.0 * st + if split { 0.01 } else { 0.0 }
    }

    /// Vertical box (axes: horizontal tangent, left normal, up) between
    /// stations s0..s1, u0..u1 and heights h0..h1 relative to the road level
    /// of the centre line at each piece's middle station.
    #[allow(clippy::too_many_arguments)]
    fn vbox(
        &self,
        out: &mut Vec<Prim>,
        side: Side,
        s0: f64,
        s1: f64,
        u0: f64,
        u1: f64,
        h0: f64,
        h1: f64,
        faces: Faces,
        entrance: u16,
        refl: f32,
    ) {
        let sp = self.sp(side);
        let (wa, wb) = (sp.w(u0), sp.w(u1));
        for (a, b, split) in self.pieces(s0, s1) {
            let sm = 0.5 * (a + b);
            let f = self.street.frame(sm);
            let wm = 0.5 * (wa + wb);
            let c = add(f.p, add(scale(f.n, wm), [0.0, 0.0, 0.5 * (h0 + h1)]));
            out.push(Prim {
                shape: Shape::Obb {
                    c,
                    axes: [f.t, f.n, [0.0, 0.0, 1.0]],
                    half: [
                        self.half_len(a, b, wa, wb, split),
                        0.5 * (wb - wa).abs(),
                        0.5 * (h1 - h0),
                    ],
                },
                tag: Tag {
                    class: faces.to_array(side),
                    entrance,
                    reflectance: refl,
                },
            });
        }
    }

    /// A slab following the grade whose top runs from height `ha` at `u0`
    /// to `hb` at `u1` (cross slope), `thick` deep.
    #[allow(clippy::too_many_arguments)]
    fn slab(
        &self,
        out: &mut Vec<Prim>,
        side: Side,
        s0: f64,
        s1: f64,
        u0: f64,
        u1: f64,
        ha: f64,
        hb: f64,
        thick: f64,
        faces: Faces,
        entrance: u16,
        refl: f32,
    ) {
        let sp = self.sp(side);
        let (wa, wb) = (sp.w(u0), sp.w(u1));
        let dhdw = (hb - ha) / (wb - wa);
        for (a, b, split) in self.pieces(s0, s1) {
            let sm = 0.5 * (a + b);
            let f = self.street.frame(sm);
            let a1 = norm(add(f.n, scale(f.up3, dhdw)));
            let a2 = cross(f.t3, a1);
            let wm = 0.5 * (wa + wb);
            let top = add(f.p, add(scale(f.n, wm), [0.0, 0.0, 0.5 * (ha + hb)]));
            let c = sub(top, scale(a2, 0.5 * thick));
            let along =
                self.half_len(a, b, wa, wb, split) * (1.0 + self.street.grade.powi(2)).sqrt();
            out.push(Prim {
                shape: Shape::Obb {
                    c,
                    axes: [f.t3, a1, a2],
                    half: [
                        along,
                        0.5 * (wb - wa).abs() * (1.0 + dhdw * dhdw).sqrt(),
                        0.5 * thick,
                    ],
                },
                tag: Tag {
                    class: faces.to_array(side),
                    entrance,
                    reflectance: refl,
                },
            });
        }
    }

    /// Boxes with vertical sides whose top runs linearly from `ha` at s0 to
    /// `hb` at s1 and whose bottom lies `depth` below the lower top. With
    /// `follow_grade` the heights are relative to the road level at each
    /// station (the box climbs with a sloped street); otherwise relative to
    /// the road level at the middle of s0..s1 (level unless ha != hb).
    #[allow(clippy::too_many_arguments)]
    fn along_slab(
        &self,
        out: &mut Vec<Prim>,
        side: Side,
        s0: f64,
        s1: f64,
        u0: f64,
        u1: f64,
        ha: f64,
        hb: f64,
        depth: f64,
        follow_grade: bool,
        faces: Faces,
        entrance: u16,
        refl: f32,
    ) {
        let sp = self.sp(side);
        let (wa, wb) = (sp.w(u0), sp.w(u1));
        let g = self.street.grade;
        let smid = 0.5 * (s0 + s1);
        for (a, b, split) in self.pieces(s0, s1) {
            let sm = 0.5 * (a + b);
            let f = self.street.frame(sm);
            let lerp = |s: f64| ha + (hb - ha) * (s - s0) / (s1 - s0);
            // Heights relative to the road level at `sm`.
            let (mut ta, mut tb) = (lerp(a), lerp(b));
            if follow_grade {
                ta -= g * (sm - a);
                tb += g * (b - sm);
            } else {
                ta += g * (smid - sm);
                tb += g * (smid - sm);
            }
            let len = self.half_len(a, b, wa, wb, split) * 2.0;
            let a0 = norm(add(f.t, [0.0, 0.0, (tb - ta) / len]));
            let a2 = cross(a0, f.n);
            let thick = 0.5 * (ta - tb).abs() + depth;
            let wm = 0.5 * (wa + wb);
            let top = add(f.p, add(scale(f.n, wm), [0.0, 0.0, 0.5 * (ta + tb)]));
            let c = sub(top, scale(a2, 0.5 * thick));
            out.push(Prim {
                shape: Shape::Obb {
                    c,
                    axes: [a0, f.n, a2],
                    half: [
                        0.5 * (len * len + (tb - ta).powi(2)).sqrt(),
                        0.5 * (wb - wa).abs(),
                        0.5 * thick,
                    ],
                },
                tag: Tag {
                    class: faces.to_array(side),
                    entrance,
                    reflectance: refl,
                },
            });
        }
    }

    fn world(&self, side: Side, s: f64, u: f64, h: f64) -> V3 {
        self.street.world(s, self.sp(side).w(u), h)
    }

    // ----- road, kerbs, sidewalks ----------------------------------------

    fn ground(&self, out: &mut Block, s0: f64, s1: f64, cuts: &[Vec<(f64, f64)>; 2]) {
        let narrow = self.cfg.street.kind == StreetKind::Narrow;
        let p = &mut out.prims;
        // Deepest set-back plus the building depth: the sidewalk runs on
        // under the buildings so door openings have a floor.
        let under = self.cfg.buildings.setback[1] + DEPTH;
        if !narrow {
            // Road: one slab across both lanes (as the left side's u < 0).
            let rh = self.sides[0].road_half;
            self.slab(
                p,
                Side::Left,
                s0,
                s1,
                -2.0 * rh,
                0.0,
                0.0,
                0.0,
                0.3,
                Faces::all(C::ROAD),
                0,
                0.12,
            );
        }
        for side in [Side::Left, Side::Right] {
            let sp = self.sp(side);
            let uf = sp.building_line() + under;
            // Pieces of station range between kerb cuts.
            let mut spans = Vec::new();
            let mut a = s0;
            for &(c0, c1) in &cuts[side.index()] {
                if c0 > a {
                    spans.push((a, c0, false));
                }
                spans.push((c0.max(s0), c1.min(s1), true));
                a = c1;
            }
            if a < s1 {
                spans.push((a, s1, false));
            }
            for (a, b, cut) in spans {
                if b <= a {
                    continue;
                }
                if narrow {
                    self.slab(
                        p,
                        side,
                        a,
                        b,
                        0.0,
                        uf,
                        0.0,
                        sp.ground_h(uf),
                        0.3,
                        Faces::all(C::SIDEWALK),
                        0,
                        0.25,
                    );
                } else if cut {
                    // Kerb cut: a ramp from the road to the sidewalk 0.8 m in.
                    let ue = sp.curb_w + 0.65;
                    self.slab(
                        p,
                        side,
                        a,
                        b,
                        0.0,
                        ue,
                        0.02,
                        sp.ground_h(ue),
                        0.4,
                        Faces::all(C::CURB),
                        0,
                        0.3,
                    );
                    self.slab(
                        p,
                        side,
                        a,
                        b,
                        ue,
                        uf,
                        sp.ground_h(ue),
                        sp.ground_h(uf),
                        0.3,
                        Faces::all(C::SIDEWALK),
                        0,
                        0.28,
                    );
                } else {
                    self.along_slab(
                        p,
                        side,
                        a,
                        b,
                        0.0,
                        sp.curb_w,
                        sp.curb_h,
                        sp.curb_h,
                        sp.curb_h + 0.3,
                        true,
                        Faces::all(C::CURB),
                        0,
                        0.3,
                    );
                    let ua = sp.curb_w;
                    self.slab(
                        p,
                        side,
                        a,
                        b,
                        ua,
                        uf,
                        sp.ground_h(ua),
                        sp.ground_h(uf),
                        0.3,
                        Faces::all(C::SIDEWALK),
                        0,
                        0.28,
                    );
                }
            }
        }
    }

    // ----- buildings and entrances -----------------------------------------

    fn buildings(
        &mut self,
        out: &mut Block,
        rng: &mut Rng,
        side: Side,
        s0: f64,
        s1: f64,
        cuts: &mut Vec<(f64, f64)>,
    ) {
        let bc = self.cfg.buildings.clone();
        let mut a = s0;
        while a < s1 - 1e-9 {
            let mut b = a + rng.within(bc.width);
            if s1 - b < bc.width[0] {
                b = s1;
            }
            let setback = rng.within(bc.setback);
            let height = rng.within(bc.height);
            self.building(out, rng, side, a, b, setback, height, cuts);
            a = b;
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn building(
        &mut self,
        out: &mut Block,
        rng: &mut Rng,
        side: Side,
        a: f64,
        b: f64,
        setback: f64,
        height: f64,
        cuts: &mut Vec<(f64, f64)>,
    ) {
        let sp = self.sp(side);
        let uf = sp.building_line() + setback;
        let hb = sp.ground_h(uf);
        let wf = sp.w(uf);
        let stretch = self.street.stretch(wf);
        let grade_drop = self.street.grade.abs() * (b - a) * 0.5;
        let wall_bottom = hb - 0.6 - grade_drop;
        let wall_top = hb + height;
        let wall_refl = rng.range(0.35, 0.65) as f32;
        out.facades.push(FacadeSpan {
            side,
            s0: a,
            s1: b,
            u: uf,
        });
        let si = side.index();

        let plinth = rng.chance(self.cfg.distractors.plinth_share);
        let mut openings: Vec<Opening> = Vec::new();
        // Walk along the frontage placing entrances and shop windows.
        let ec = self.cfg.entrances.clone();
        let mut s = a + rng.range(0.5, 2.0) / stretch;
        loop {
            let shop = self.cfg.distractors.shop_windows && rng.chance(0.25);
            if shop {
                let width = rng.range(1.8, 3.5);
                let ds = width / stretch;
                if s + ds > b - 0.5 / stretch {
                    break;
                }
                let base = rng.range(0.3, 0.6);
                let (o0, o1) = (s, s + ds);
                let p = &mut out.prims;
                self.along_slab(
                    p,
                    side,
                    o0,
                    o1,
                    uf - 0.03,
                    uf + 0.25,
                    hb + base,
                    hb + base,
                    base + 0.3,
                    true,
                    Faces::all(C::PLINTH),
                    0,
                    0.4,
                );
                self.along_slab(
                    p,
                    side,
                    o0,
                    o1,
                    uf + 0.10,
                    uf + 0.13,
                    hb + 2.6,
                    hb + 2.6,
                    2.6 - base,
                    true,
                    Faces::all(C::FACADE),
                    0,
                    0.1,
                );
                openings.push(Opening {
                    s0: o0,
                    s1: o1,
                    top: 2.6,
                    reveal: C::FACADE,
                });
                out.foot_excluded[si].push((o0, o1));
                let c = self.world(side, 0.5 * (o0 + o1), uf, hb);
                out.distractors.push(DistractorTruth {
                    kind: "shop_window",
                    side,
                    station: 0.5 * (o0 + o1),
                    length: width,
                    height: base,
                    x: c[0],
                    y: c[1],
                });
                s = o1 + rng.within(ec.gap) / stretch;
                continue;
            }
            let weights = [
                ec.level,
                ec.step,
                ec.variable_step,
                ec.stairs,
                ec.ramp,
                ec.step_ramp,
                ec.recessed,
                ec.closed,
                ec.garage,
            ];
            let kinds = [
                EntranceKind::Level,
                EntranceKind::Step,
                EntranceKind::VariableStep,
                EntranceKind::Stairs,
                EntranceKind::Ramp,
                EntranceKind::StepRamp,
                EntranceKind::Recessed,
                EntranceKind::Closed,
                EntranceKind::Garage,
            ];
            let mut kind = kinds[rng.weighted(&weights)];
            if kind == EntranceKind::Garage && self.cfg.street.kind == StreetKind::Narrow {
                kind = EntranceKind::Closed;
            }
            let mut width = match kind {
                EntranceKind::Garage => rng.range(2.4, 3.0),
                _ => rng.within(ec.width),
            };
            if kind == EntranceKind::Step && rng.chance(ec.narrow_share) {
                width = 0.6;
            }
            let ds = width / stretch;
            if s + ds > b - 0.5 / stretch {
                break;
            }
            if self.next_id > u16::MAX as u32 {
                break;
            }
            let id = self.next_id as u16;
            self.next_id += 1;
            let (o0, o1) = (s, s + ds);
            let op = self.entrance(out, rng, side, id, kind, o0, o1, width, uf, hb, cuts);
            if let Some(op) = op {
                openings.push(op);
            }
            out.foot_excluded[si].push((o0, o1));
            s = o1 + rng.within(ec.gap) / stretch;
        }

        // Walls between the openings, lintels over them.
        let p = &mut out.prims;
        let mut cur = a;
        let mut prev_reveal = C::FACADE;
        for op in &openings {
            if op.s0 > cur {
                let f = Faces {
                    start: prev_reveal,
                    end: op.reveal,
                    ..Faces::all(C::FACADE)
                };
                self.vbox(
                    p,
                    side,
                    cur,
                    op.s0,
                    uf,
                    uf + DEPTH,
                    wall_bottom,
                    wall_top,
                    f,
                    0,
                    wall_refl,
                );
            }
            let f = Faces {
                bottom: op.reveal,
                ..Faces::all(C::FACADE)
            };
            self.vbox(
                p,
                side,
                op.s0,
                op.s1,
                uf,
                uf + DEPTH,
                hb + op.top,
                wall_top,
                f,
                0,
                wall_refl,
            );
            cur = op.s1;
            prev_reveal = op.reveal;
        }
        if b > cur {
            let f = Faces {
                start: prev_reveal,
                ..Faces::all(C::FACADE)
            };
            self.vbox(
                p,
                side,
                cur,
                b,
                uf,
                uf + DEPTH,
                wall_bottom,
                wall_top,
                f,
                0,
                wall_refl,
            );
        }
        if plinth {
            let proud = rng.range(0.005, 0.03);
            let ph = rng.range(0.10, 0.40);
            let mut cur = a;
            let mut spans = Vec::new();
            for op in &openings {
                if op.s0 > cur {
                    spans.push((cur, op.s0));
                }
                cur = op.s1;
            }
            if b > cur {
                spans.push((cur, b));
            }
            for (x0, x1) in spans {
                self.along_slab(
                    p,
                    side,
                    x0,
                    x1,
                    uf - proud,
                    uf + 0.01,
                    hb + ph,
                    hb + ph,
                    ph + 0.3,
                    true,
                    Faces::all(C::PLINTH),
                    0,
                    0.45,
                );
            }
            out.foot_excluded[si].push((a, b));
            let c = self.world(side, 0.5 * (a + b), uf, hb);
            out.distractors.push(DistractorTruth {
                kind: "plinth",
                side,
                station: 0.5 * (a + b),
                length: (b - a) * stretch,
                height: ph,
                x: c[0],
                y: c[1],
            });
        }
    }

    /// Builds one entrance; returns the façade opening it needs.
    #[allow(clippy::too_many_arguments)]
    fn entrance(
        &mut self,
        out: &mut Block,
        rng: &mut Rng,
        side: Side,
        id: u16,
        kind: EntranceKind,
        o0: f64,
        o1: f64,
        width: f64,
        uf: f64,
        hb: f64,
        cuts: &mut Vec<(f64, f64)>,
    ) -> Option<Opening> {
        let sp = self.sp(side);
        let ec = self.cfg.entrances.clone();
        let g = |u: f64| sp.ground_h(u);
        // Grade across the width: the first riser's height changes by this
        // much from one end to the other.
        let half_grade = self.street.grade * 0.5 * (o1 - o0);
        let door_refl = rng.range(0.2, 0.5) as f32;
        let riser = Faces {
            front: C::STEP_RISER,
            start: C::STEP_RISER,
            end: C::STEP_RISER,
            ..Faces::with_top(C::STEP_TREAD, C::STEP_TREAD)
        };
        let step_refl = rng.range(0.3, 0.5) as f32;
        let door = Faces::all(C::DOOR);
        // Free room on the sidewalk in front of the façade.
        let room = (uf - sp.curb_w - 0.9).max(0.0);
        let mut t = EntranceTruth {
            id,
            side,
            kind,
            x: 0.0,
            y: 0.0,
            z: 0.0,
            station: 0.5 * (o0 + o1),
            width,
            riser_heights: Vec::new(),
            riser_min: 0.0,
            riser_max: 0.0,
            step_count: 0,
            tread_depth: None,
            protrusion: 0.0,
            ramp_slope_percent: None,
            ramp_length: None,
            recess_depth: 0.05,
            curb_cut: false,
            occluders: Vec::new(),
            riser_visible_fraction: None,
            paper_barrier: false,
        };
        let p = &mut out.prims;
        let mut opening = Some(Opening {
            s0: o0,
            s1: o1,
            top: 2.2,
            reveal: C::DOOR,
        });
        let set_first = |t: &mut EntranceTruth, ha: f64, hb_: f64| {
            // Riser heights at both ends including the grade.
            let a = ha + half_grade;
            let b = hb_ - half_grade;
            t.riser_min = a.min(b).max(0.0);
            t.riser_max = a.max(b).max(0.0);
        };
        match kind {
            EntranceKind::Level => {
                self.vbox(
                    p,
                    side,
                    o0,
                    o1,
                    uf + 0.05,
                    uf + 0.10,
                    hb - 0.3,
                    hb + 2.2,
                    door,
                    id,
                    door_refl,
                );
            }
            EntranceKind::Step => {
                let h = *rng.pick(&ec.step_heights);
                let prot = if rng.chance(0.5) {
                    0.0
                } else {
                    rng.range(0.25, 0.35).min(room)
                };
                let base = g(uf - prot);
                self.vbox(
                    p,
                    side,
                    o0,
                    o1,
                    uf - prot,
                    uf + 0.12,
                    base - 0.3,
                    base + h,
                    riser,
                    id,
                    step_refl,
                );
                self.vbox(
                    p,
                    side,
                    o0,
                    o1,
                    uf + 0.12,
                    uf + 0.17,
                    base + h - 0.05,
                    hb + h + 2.15,
                    door,
                    id,
                    door_refl,
                );
                t.riser_heights = vec![h];
                t.step_count = 1;
                t.protrusion = prot;
                set_first(&mut t, h, h);
                opening = Some(Opening {
                    s0: o0,
                    s1: o1,
                    top: h + 2.2,
                    reveal: C::DOOR,
                });
            }
            EntranceKind::VariableStep => {
                let lo = rng.range(0.0, 0.04);
                let hi = rng.range(0.08, 0.18);
                let (ha, hb2) = if rng.chance(0.5) { (lo, hi) } else { (hi, lo) };
                let prot = if rng.chance(0.5) {
                    0.0
                } else {
                    rng.range(0.25, 0.35).min(room)
                };
                let base = g(uf - prot);
                self.along_slab(
                    p,
                    side,
                    o0,
                    o1,
                    uf - prot,
                    uf + 0.12,
                    base + ha,
                    base + hb2,
                    ha.min(hb2) + 0.3,
                    false,
                    riser,
                    id,
                    step_refl,
                );
                self.vbox(
                    p,
                    side,
                    o0,
                    o1,
                    uf + 0.12,
                    uf + 0.17,
                    base + hi - 0.05,
                    hb + hi + 2.15,
                    door,
                    id,
                    door_refl,
                );
                t.riser_heights = vec![lo, hi];
                t.step_count = 1;
                t.protrusion = prot;
                set_first(&mut t, ha, hb2);
                opening = Some(Opening {
                    s0: o0,
                    s1: o1,
                    top: hi + 2.2,
                    reveal: C::DOOR,
                });
            }
            EntranceKind::Stairs => {
                let r = rng.within(ec.stair_riser);
                let tr = rng.within(ec.stair_tread);
                let mut n = rng.int(2, 4);
                let mut q = if rng.chance(0.5) { 1 } else { 0 };
                while (n + q) as f64 * tr > room && q > 0 {
                    q -= 1;
                }
                let inset = (n as f64 * tr) > room;
                if inset {
                    n = n.min(3);
                }
                let first_u = if inset {
                    uf
                } else {
                    uf - (n + q - 1) as f64 * tr
                };
                let base = g(first_u);
                let back = if inset {
                    uf + n as f64 * tr + 0.05
                } else {
                    uf + 0.3
                };
                for k in 1..=n {
                    let u_k = first_u + (k - 1) as f64 * tr;
                    self.vbox(
                        p,
                        side,
                        o0,
                        o1,
                        u_k,
                        back,
                        base - 0.3,
                        base + k as f64 * r,
                        riser,
                        id,
                        step_refl,
                    );
                }
                let top = base + n as f64 * r;
                self.vbox(
                    p,
                    side,
                    o0,
                    o1,
                    back,
                    back + 0.05,
                    top - 0.05,
                    top + 2.15,
                    door,
                    id,
                    door_refl,
                );
                t.riser_heights = vec![r; n as usize];
                t.step_count = n;
                t.tread_depth = Some(tr);
                t.protrusion = uf - first_u;
                t.recess_depth = back - uf;
                set_first(&mut t, r, r);
                opening = Some(Opening {
                    s0: o0,
                    s1: o1,
                    top: top - hb + 2.2,
                    reveal: C::DOOR,
                });
            }
            EntranceKind::Ramp | EntranceKind::StepRamp => {
                let slope = rng.within(ec.ramp_slope_percent) / 100.0;
                let mut rise = rng.range(0.06, 0.15);
                let mut len = rise / slope;
                let max_len = room.max(0.3);
                if len > max_len {
                    len = max_len;
                    rise = len * slope;
                }
                let u0 = uf - len;
                let foot = g(u0);
                let ramp_faces = Faces::all(C::RAMP);
                // Extend the slab 2 cm under the door at the same slope.
                self.slab(
                    p,
                    side,
                    o0,
                    o1,
                    u0,
                    uf + 0.02,
                    foot,
                    foot + rise * (len + 0.02) / len,
                    rise + 0.3,
                    ramp_faces,
                    id,
                    step_refl,
                );
                let top = foot + rise;
                let mut door_h = top;
                if kind == EntranceKind::StepRamp {
                    let h = *rng.pick(&[0.02, 0.03, 0.045, 0.065, 0.1]);
                    self.vbox(
                        p,
                        side,
                        o0,
                        o1,
                        uf,
                        uf + 0.3,
                        foot - 0.3,
                        top + h,
                        riser,
                        id,
                        step_refl,
                    );
                    door_h = top + h;
                    t.riser_heights = vec![h];
                    t.step_count = 1;
                    t.protrusion = 0.0;
                    set_first(&mut t, h, h);
                } else {
                    let landing = Faces::all(C::STEP_TREAD);
                    self.vbox(
                        p,
                        side,
                        o0,
                        o1,
                        uf + 0.02,
                        uf + 0.3,
                        foot - 0.3,
                        top,
                        landing,
                        id,
                        step_refl,
                    );
                }
                self.vbox(
                    p,
                    side,
                    o0,
                    o1,
                    uf + 0.3,
                    uf + 0.35,
                    door_h - 0.05,
                    door_h + 2.15,
                    door,
                    id,
                    door_refl,
                );
                t.ramp_slope_percent = Some((rise / len) * 100.0);
                t.ramp_length = Some(len);
                opening = Some(Opening {
                    s0: o0,
                    s1: o1,
                    top: door_h - hb + 2.2,
                    reveal: C::DOOR,
                });
            }
            EntranceKind::Recessed => {
                let d = rng.within(ec.recess_depth);
                let sill = if rng.chance(0.6) {
                    *rng.pick(&ec.step_heights)
                } else {
                    0.0
                };
                if sill > 0.0 {
                    self.vbox(
                        p,
                        side,
                        o0,
                        o1,
                        uf,
                        uf + d + 0.02,
                        hb - 0.3,
                        hb + sill,
                        riser,
                        id,
                        step_refl,
                    );
                    t.riser_heights = vec![sill];
                    t.step_count = 1;
                    set_first(&mut t, sill, sill);
                }
                self.vbox(
                    p,
                    side,
                    o0,
                    o1,
                    uf + d,
                    uf + d + 0.05,
                    hb + sill - 0.05,
                    hb + sill + 2.2,
                    door,
                    id,
                    door_refl,
                );
                t.recess_depth = d;
                opening = Some(Opening {
                    s0: o0,
                    s1: o1,
                    top: sill + 2.3,
                    reveal: C::DOOR,
                });
            }
            EntranceKind::Closed => {
                self.vbox(
                    p,
                    side,
                    o0,
                    o1,
                    uf - 0.01,
                    uf + 0.02,
                    hb - 0.3,
                    hb + 2.2,
                    door,
                    id,
                    door_refl,
                );
                t.recess_depth = 0.0;
                opening = None;
            }
            EntranceKind::Garage => {
                self.vbox(
                    p,
                    side,
                    o0,
                    o1,
                    uf + 0.10,
                    uf + 0.15,
                    hb - 0.3,
                    hb + 2.5,
                    door,
                    id,
                    door_refl,
                );
                t.recess_depth = 0.10;
                if self.cfg.street.kind != StreetKind::Narrow && rng.chance(0.6) {
                    t.curb_cut = true;
                    let stretch = self.street.stretch(sp.w(0.0));
                    cuts.push((o0 - 0.4 / stretch, o1 + 0.4 / stretch));
                }
                opening = Some(Opening {
                    s0: o0,
                    s1: o1,
                    top: 2.5,
                    reveal: C::DOOR,
                });
            }
        }
        let c = self.world(side, t.station, uf, hb);
        t.x = c[0];
        t.y = c[1];
        t.z = c[2];
        let maxes: Vec<f64> = if t.riser_heights.is_empty() {
            Vec::new()
        } else {
            let mut v = t.riser_heights.clone();
            v.push(t.riser_max);
            v
        };
        t.paper_barrier = paper_barrier(&maxes, width);
        if !t.riser_heights.is_empty() && t.riser_max <= 0.0 {
            t.paper_barrier = false;
        }
        out.entrances.push(t);
        opening
    }

    // ----- distractors -----------------------------------------------------

    fn distractors(
        &self,
        out: &mut Block,
        rng: &mut Rng,
        side: Side,
        s0: f64,
        s1: f64,
        cuts: &[(f64, f64)],
    ) {
        let dc = self.cfg.distractors.clone();
        let sp = self.sp(side);
        let narrow = self.cfg.street.kind == StreetKind::Narrow;
        // Entrance station ranges on this side (kept clear of furniture).
        let busy: Vec<(f64, f64)> = out
            .entrances
            .iter()
            .filter(|e| e.side == side)
            .map(|e| {
                (
                    e.station - e.width / 2.0 - 0.6,
                    e.station + e.width / 2.0 + 0.6,
                )
            })
            .collect();
        let free = |a: f64, b: f64, list: &[(f64, f64)]| list.iter().all(|&(x, y)| b < x || a > y);
        let uline = sp.building_line();
        let push = |out: &mut Block, kind: &'static str, s: f64, u: f64, len: f64, h: f64| {
            let c = self.world(side, s, u, 0.0);
            out.distractors.push(DistractorTruth {
                kind,
                side,
                station: s,
                length: len,
                height: h,
                x: c[0],
                y: c[1],
            });
        };
        if dc.cars && !narrow {
            let mut s = s0 + rng.range(0.5, 3.0);
            loop {
                let len = rng.range(4.2, 4.9);
                if s + len > s1 - 0.5 {
                    break;
                }
                if rng.chance(dc.car_share * 1.4) && free(s, s + len, cuts) {
                    self.car(&mut out.prims, rng, side, s, s + len);
                    push(out, "car", s + len / 2.0, -1.05, len, 1.45);
                    s += len + rng.range(0.6, 2.0);
                } else {
                    s += rng.range(3.0, 8.0);
                }
            }
        }
        if dc.trees && !narrow {
            let mut s = s0 + rng.range(1.0, dc.tree_spacing[0]);
            while s < s1 - 1.0 {
                if free(s - 1.0, s + 1.0, &busy) && free(s - 1.0, s + 1.0, cuts) {
                    let u = sp.curb_w + 0.7;
                    let c = self.world(side, s, u, 0.0);
                    let z0 = self.street.z(s) + sp.ground_h(u) - 0.1;
                    let tr = rng.range(0.12, 0.2);
                    let th = rng.range(2.5, 3.5);
                    let cr = rng.range(1.5, 2.3).min((sp.sidewalk_w - 0.7).max(0.8));
                    let rz = cr * 1.2;
                    let refl = rng.range(0.25, 0.4) as f32;
                    out.prims.push(Prim {
                        shape: Shape::Cylinder {
                            c: [c[0], c[1]],
                            r: tr,
                            z: [z0, z0 + th + 0.5],
                        },
                        tag: Tag::uniform(C::TREE, 0, refl),
                    });
                    out.prims.push(Prim {
                        shape: Shape::Ellipsoid {
                            c: [c[0], c[1], z0 + th + 0.7 * rz],
                            r: cr,
                            rz,
                        },
                        tag: Tag::uniform(C::TREE, 0, refl),
                    });
                    push(out, "tree", s, u, 2.0 * cr, th + 1.7 * rz);
                }
                s += rng.within(dc.tree_spacing);
            }
        }
        if dc.bollards && !narrow && rng.chance(0.4) {
            let n = rng.int(2, 5);
            let a = rng.range(s0 + 1.0, (s1 - 1.0 - 1.5 * n as f64).max(s0 + 1.0));
            for k in 0..n {
                let s = a + 1.5 * k as f64;
                if s > s1 - 0.2 || !free(s - 0.2, s + 0.2, &busy) {
                    continue;
                }
                let u = sp.curb_w + 0.3;
                let c = self.world(side, s, u, 0.0);
                let z0 = self.street.z(s) + sp.ground_h(u) - 0.05;
                out.prims.push(Prim {
                    shape: Shape::Cylinder {
                        c: [c[0], c[1]],
                        r: 0.08,
                        z: [z0, z0 + 0.95],
                    },
                    tag: Tag::uniform(C::FURNITURE, 0, 0.5),
                });
                push(out, "bollard", s, u, 0.16, 0.9);
            }
        }
        if dc.pedestrians {
            let expect = dc.pedestrians_per_100m * (s1 - s0) / 100.0;
            let n = (expect + rng.range(-0.5, 0.5)).round().max(0.0) as u32;
            for _ in 0..n {
                let s = rng.range(s0 + 0.5, s1 - 0.5);
                if !free(s - 0.3, s + 0.3, &busy) {
                    continue;
                }
                // Keep clear of the platform on a pedestrian street.
                let umin = if narrow { 1.3 } else { sp.curb_w + 0.6 };
                let u = rng.range(umin, uline - 0.4);
                self.pedestrian(&mut out.prims, side, s, u, sp.ground_h(u));
                push(out, "pedestrian", s, u, 0.4, 1.75);
            }
            // People on (or at) some entrance steps.
            let on_steps: Vec<(f64, f64, f64)> = out
                .entrances
                .iter()
                .filter(|e| e.side == side && e.step_count > 0 && e.ramp_length.is_none())
                .map(|e| (e.station, e.protrusion, e.riser_heights.iter().sum::<f64>()))
                .collect();
            for (s, prot, total) in on_steps {
                if !rng.chance(0.25) {
                    continue;
                }
                let uf = self.facade_u(out, side, s);
                let (u, h) = if prot >= 0.25 {
                    (uf - prot + 0.15, sp.ground_h(uf - prot) + total)
                } else {
                    (uf - 0.35, sp.ground_h(uf - 0.35))
                };
                self.pedestrian(&mut out.prims, side, s, u, h);
                push(out, "pedestrian", s, u, 0.4, 1.75);
            }
        }
        if dc.a_boards && rng.chance(0.3) {
            let s = rng.range(s0 + 1.0, s1 - 1.0);
            if free(s - 0.5, s + 0.5, &busy) {
                let u = (uline - 0.6).max(sp.curb_w + 0.4);
                self.a_board(&mut out.prims, side, s, u, sp.ground_h(u));
                push(out, "a_board", s, u, 0.6, 1.0);
            }
        }
        if dc.benches && rng.chance(0.25) {
            let s = rng.range(s0 + 1.5, s1 - 1.5);
            if free(s - 1.2, s + 1.2, &busy) {
                let u = sp.curb_w + if narrow { 0.8 } else { 1.0 };
                self.bench(&mut out.prims, side, s, u, sp.ground_h(u));
                push(out, "bench", s, u, 1.8, 0.85);
            }
        }
    }

    fn facade_u(&self, out: &Block, side: Side, s: f64) -> f64 {
        out.facades
            .iter()
            .find(|f| f.side == side && s >= f.s0 && s <= f.s1)
            .map(|f| f.u)
            .unwrap_or_else(|| self.sp(side).building_line())
    }

    fn car(&self, p: &mut Vec<Prim>, rng: &mut Rng, side: Side, a: f64, b: f64) {
        let refl = rng.range(0.3, 0.8) as f32;
        let t = Tag::uniform(C::CAR, 0, refl);
        let f = Faces::all(C::CAR);
        let (u0, u1) = (-1.95, -0.15);
        let len = b - a;
        self.vbox(p, side, a, b, u0, u1, 0.3, 0.95, f, 0, refl);
        self.vbox(
            p,
            side,
            a + 0.2 * len,
            b - 0.25 * len,
            u0 + 0.1,
            u1 - 0.1,
            0.95,
            rng.range(1.35, 1.5),
            f,
            0,
            refl,
        );
        for (s, u) in [
            (a + 0.7, u0 + 0.25),
            (a + 0.7, u1 - 0.25),
            (b - 0.8, u0 + 0.25),
            (b - 0.8, u1 - 0.25),
        ] {
            let c = self.world(side, s, u, 0.0);
            let z0 = self.street.z(s);
            p.push(Prim {
                shape: Shape::Cylinder {
                    c: [c[0], c[1]],
                    r: 0.3,
                    z: [z0, z0 + 0.32],
                },
                tag: Tag {
                    reflectance: 0.08,
                    ..t
                },
            });
        }
    }

    fn pedestrian(&self, p: &mut Vec<Prim>, side: Side, s: f64, u: f64, h: f64) {
        let c = self.world(side, s, u, 0.0);
        let z0 = self.street.z(s) + h;
        let t = Tag::uniform(C::PEDESTRIAN, 0, 0.35);
        p.push(Prim {
            shape: Shape::Cylinder {
                c: [c[0], c[1]],
                r: 0.18,
                z: [z0, z0 + 1.5],
            },
            tag: t,
        });
        p.push(Prim {
            shape: Shape::Ellipsoid {
                c: [c[0], c[1], z0 + 1.63],
                r: 0.1,
                rz: 0.12,
            },
            tag: t,
        });
    }

    fn a_board(&self, p: &mut Vec<Prim>, side: Side, s: f64, u: f64, h: f64) {
        let f = self.street.frame(s);
        let base = add(
            self.world(side, s, u, 0.0),
            [0.0, 0.0, self.street.z(s) - f.p[2] + h],
        );
        let tilt = 0.26f64; // 15°
        for sgn in [-1.0, 1.0] {
            // Panel leaning about the along-street axis.
            let up = norm(add(
                scale([0.0, 0.0, 1.0], tilt.cos()),
                scale(f.n, sgn * tilt.sin()),
            ));
            let a1 = cross(up, f.t);
            let c = add(
                add(base, scale(up, 0.5)),
                scale(f.n, -sgn * 0.5 * tilt.sin()),
            );
            p.push(Prim {
                shape: Shape::Obb {
                    c,
                    axes: [f.t, a1, up],
                    half: [0.3, 0.01, 0.5],
                },
                tag: Tag::uniform(C::FURNITURE, 0, 0.6),
            });
        }
    }

    fn bench(&self, p: &mut Vec<Prim>, side: Side, s: f64, u: f64, h: f64) {
        let f = Faces::all(C::FURNITURE);
        let half = 0.9 / self.street.stretch(self.sp(side).w(u));
        self.vbox(
            p,
            side,
            s - half,
            s + half,
            u,
            u + 0.45,
            h + 0.40,
            h + 0.45,
            f,
            0,
            0.4,
        );
        self.vbox(
            p,
            side,
            s - half,
            s + half,
            u,
            u + 0.05,
            h + 0.5,
            h + 0.85,
            f,
            0,
            0.4,
        );
        for k in [-1.0, 1.0] {
            let sl = s + k * (half - 0.1);
            self.vbox(
                p,
                side,
                sl - 0.03,
                sl + 0.03,
                u + 0.05,
                u + 0.4,
                h - 0.05,
                h + 0.4,
                f,
                0,
                0.4,
            );
        }
    }

    // ----- occlusion -------------------------------------------------------

    fn occlusion(&self, out: &mut Block) {
        let ds = out.distractors.clone();
        for e in &mut out.entrances {
            let (a, b) = (e.station - e.width / 2.0, e.station + e.width / 2.0);
            let mut occ: Vec<String> = Vec::new();
            for d in &ds {
                if d.side != e.side || matches!(d.kind, "plinth" | "shop_window") {
                    continue;
                }
                let (c, l) = (d.station - d.length / 2.0, d.station + d.length / 2.0);
                if l >= a && c <= b && !occ.iter().any(|k| k == d.kind) {
                    occ.push(d.kind.to_string());
                }
            }
            e.occluders = occ;
        }
    }
}
