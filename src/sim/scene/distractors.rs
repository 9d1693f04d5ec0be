//! Distractors: the things a detector must not mistake for an entrance
//! step, or that hide one from the scanner — parked cars, trees, bollards,
//! pedestrians (some standing on entrance steps), A-boards and benches —
//! kept clear of the entrances (cars and trees also of kerb cuts), each
//! recorded as
//! [`DistractorTruth`]. [`SceneGen::occlusion`] then lists, per entrance,
//! the kinds of distractor in front of it.

use super::prims::Faces;
use super::{Block, SceneGen};
use crate::sim::config::StreetKind;
use crate::sim::geometry::{add, cross, norm, scale, Prim, Shape, Tag};
use crate::sim::rng::Rng;
use crate::sim::truth::{class as C, DistractorTruth, Side};

impl SceneGen {
    /// Places the distractors on `side` between stations `s0..s1`, clear of
    /// the entrances already in `out` and of the kerb cuts.
    pub(super) fn distractors(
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

    /// Records, per entrance, the kinds of distractor overlapping its
    /// station range on its side (plinths, baseboards and shop windows excepted).
    pub(super) fn occlusion(&self, out: &mut Block) {
        let ds = out.distractors.clone();
        for e in &mut out.entrances {
            let (a, b) = (e.station - e.width / 2.0, e.station + e.width / 2.0);
            let mut occ: Vec<String> = Vec::new();
            for d in &ds {
                if d.side != e.side || matches!(d.kind, "plinth" | "baseboard" | "shop_window") {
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
