//! Entrances: one builder for every [`EntranceKind`] (level, step, variable
//! step, stairs, ramp, step plus ramp, recessed, closed, garage). Each builds
//! its geometry in front of or inside the façade, fills in the entrance's
//! ground truth (riser heights, protrusion, ramp slope, whether the paper's
//! criterion calls it a barrier) and returns the opening the wall must leave
//! for it. A garage may ask for a kerb cut, which the ground then builds.

use super::buildings::Opening;
use super::prims::Faces;
use super::{Block, SceneGen};
use crate::sim::config::StreetKind;
use crate::sim::rng::Rng;
use crate::sim::truth::{class as C, paper_barrier, EntranceKind, EntranceTruth, Side};

impl SceneGen {
    /// Builds one entrance; returns the façade opening it needs.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn entrance(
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
                    // The landing climbs with the grade as the ramp does, so
                    // that the ramp's top meets it along the whole door: a
                    // level landing stood up to `half_grade` above the ramp's
                    // top at the downhill end, a step the truth does not hold.
                    let landing = Faces::all(C::STEP_TREAD);
                    self.along_slab(
                        p,
                        side,
                        o0,
                        o1,
                        uf + 0.02,
                        uf + 0.3,
                        top,
                        top,
                        rise + 0.3,
                        true,
                        landing,
                        id,
                        step_refl,
                    );
                }
                // The door is level; its foot reaches below the landing at
                // both ends.
                let skirt = if kind == EntranceKind::StepRamp {
                    0.05
                } else {
                    0.05 + half_grade.abs()
                };
                self.vbox(
                    p,
                    side,
                    o0,
                    o1,
                    uf + 0.3,
                    uf + 0.35,
                    door_h - skirt,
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
}
