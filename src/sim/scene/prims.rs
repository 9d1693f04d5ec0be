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

/// How far split pieces of one box overlap at each joint, m.
const JOINT_OVERLAP_M: f64 = 0.01;

/// One chord of a box split along a curved street (see `SceneGen::pieces`).
struct Piece {
    a: f64,
    b: f64,
    /// Lengthening at the start and at the end, m.
    ext: [f64; 2],
}

impl SceneGen {
    /// Splits a station range into chords no longer than `self.seg`: per
    /// piece its stations and how far, in metres, it is lengthened at its
    /// start and at its end to close the joints between split pieces (only
    /// there: the range's own ends stay where they are, so an opening, a
    /// step's end or a wall's edge is where the scene puts it).
    fn pieces(&self, s0: f64, s1: f64) -> Vec<Piece> {
        let n = ((s1 - s0) / self.seg).ceil().max(1.0) as usize;
        (0..n)
            .map(|i| Piece {
                a: s0 + (s1 - s0) * i as f64 / n as f64,
                b: s0 + (s1 - s0) * (i + 1) as f64 / n as f64,
                ext: [
                    if i > 0 { JOINT_OVERLAP_M } else { 0.0 },
                    if i + 1 < n { JOINT_OVERLAP_M } else { 0.0 },
                ],
            })
            .collect()
    }

    /// Half length along the street of a piece's chord, and how far its
    /// centre moves along the chord from the middle station.
    ///
    /// The chord is as long as the arc at the lateral offset of the two,
    /// `w0` and `w1`, nearer the centre line: the face that looks onto the
    /// street. So where the range ends (a wall's edge at an opening, a
    /// step's end), that face ends where the scene puts it, on either side
    /// of a curve; on a curve's outer side a chord as long as the far
    /// face's arc would run past it by half its length times depth over
    /// radius (1 cm per metre of a 1.6 m deep wall on an 80 m radius, into
    /// the opening beside it). At a joint between split pieces the chord is
    /// lengthened by `JOINT_OVERLAP_M` plus what the far face's arc runs
    /// beyond the near face's there, so the joint stays closed through the
    /// whole depth. The centre moves by half the difference of the two
    /// ends' lengthenings.
    fn half_len(&self, p: &Piece, w0: f64, w1: f64) -> (f64, f64) {
        let (s0, s1) = (self.street.stretch(w0), self.street.stretch(w1));
        let near = if w0.abs() <= w1.abs() { s0 } else { s1 };
        let half = (p.b - p.a) / 2.0;
        let beyond = half * (s0.max(s1) - near);
        let ext = p.ext.map(|e| if e > 0.0 { e + beyond } else { 0.0 });
        (
            half * near + 0.5 * (ext[0] + ext[1]),
            0.5 * (ext[1] - ext[0]),
        )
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
        for pc in self.pieces(s0, s1) {
            let sm = 0.5 * (pc.a + pc.b);
            let f = self.street.frame(sm);
            let wm = 0.5 * (wa + wb);
            let (half, shift) = self.half_len(&pc, wa, wb);
            let c = add(
                f.p,
                add(
                    scale(f.n, wm),
                    add(scale(f.t, shift), [0.0, 0.0, 0.5 * (h0 + h1)]),
                ),
            );
            out.push(Prim {
                shape: Shape::Obb {
                    c,
                    axes: [f.t, f.n, [0.0, 0.0, 1.0]],
                    half: [half, 0.5 * (wb - wa).abs(), 0.5 * (h1 - h0)],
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
        for pc in self.pieces(s0, s1) {
            let sm = 0.5 * (pc.a + pc.b);
            let f = self.street.frame(sm);
            let a1 = norm(add(f.n, scale(f.up3, dhdw)));
            let a2 = cross(f.t3, a1);
            let wm = 0.5 * (wa + wb);
            let (half, shift) = self.half_len(&pc, wa, wb);
            let slope = (1.0 + self.street.grade.powi(2)).sqrt();
            let top = add(
                f.p,
                add(
                    scale(f.n, wm),
                    add(scale(f.t3, shift * slope), [0.0, 0.0, 0.5 * (ha + hb)]),
                ),
            );
            let c = sub(top, scale(a2, 0.5 * thick));
            let along = half * slope;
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
        for pc in self.pieces(s0, s1) {
            let (a, b) = (pc.a, pc.b);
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
            let (half, shift) = self.half_len(&pc, wa, wb);
            let len = half * 2.0;
            let a0 = norm(add(f.t, [0.0, 0.0, (tb - ta) / len]));
            let a2 = cross(a0, f.n);
            let thick = 0.5 * (ta - tb).abs() + depth;
            let wm = 0.5 * (wa + wb);
            let top = add(
                f.p,
                add(
                    scale(f.n, wm),
                    add(scale(a0, shift), [0.0, 0.0, 0.5 * (ta + tb)]),
                ),
            );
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
