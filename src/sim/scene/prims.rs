//! Primitive builders: boxes and slabs laid out in the street's curvilinear
//! frame (station, lateral `u`, height) and emitted as world [`Prim`]s, each
//! face tagged with its ground-truth class. On curves a long piece is split
//! into short chords whose joints overlap slightly so no ray slips through.

use super::SceneGen;
use crate::sim::geometry::{add, cross, norm, scale, sub, Prim, Shape, Tag, V3};
use crate::sim::truth::Side;

/// Face classes in side-relative terms.
#[derive(Debug, Clone, Copy)]
pub(super) struct Faces {
    pub(super) start: u8,
    pub(super) end: u8,
    pub(super) front: u8,
    pub(super) back: u8,
    pub(super) bottom: u8,
    pub(super) top: u8,
}

impl Faces {
    /// Every face of class `c`.
    pub(super) fn all(c: u8) -> Self {
        Faces {
            start: c,
            end: c,
            front: c,
            back: c,
            bottom: c,
            top: c,
        }
    }
    /// Every face of class `c` except the top.
    pub(super) fn with_top(c: u8, top: u8) -> Self {
        Faces {
            top,
            ..Faces::all(c)
        }
    }
    /// Box face order −a0, +a0, −a1, +a1, −a2, +a2 with a1 = left normal.
    pub(super) fn to_array(self, side: Side) -> [u8; 6] {
        let (neg_n, pos_n) = match side {
            Side::Left => (self.front, self.back),
            Side::Right => (self.back, self.front),
        };
        [self.start, self.end, neg_n, pos_n, self.bottom, self.top]
    }
}

impl SceneGen {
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
    pub(super) fn vbox(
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
    pub(super) fn slab(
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
    pub(super) fn along_slab(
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

    pub(super) fn world(&self, side: Side, s: f64, u: f64, h: f64) -> V3 {
        self.street.world(s, self.sp(side).w(u), h)
    }
}
