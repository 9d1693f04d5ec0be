//! Buildings along one side of a block: the frontage is cut into buildings
//! of random width, set-back and height; along each façade the generator
//! places shop windows and entrances (see `entrances.rs`), then builds
//! the walls between the openings, the lintels over them and an optional
//! plinth (or, when `distractors.baseboard_share` asks for it, a
//! baseboard). Every non-plain stretch of façade foot is recorded in
//! [`Block::foot_excluded`] for the density bookkeeping.

use super::prims::Faces;
use super::{Block, FacadeSpan, SceneGen, DEPTH};
use crate::sim::config::StreetKind;
use crate::sim::rng::Rng;
use crate::sim::truth::{class as C, DistractorTruth, EntranceKind, Side};

/// Opening in a façade wall.
#[derive(Debug, Clone, Copy)]
pub(super) struct Opening {
    /// Station range of the opening.
    pub(super) s0: f64,
    /// End station.
    pub(super) s1: f64,
    /// Top of the opening above the foot.
    pub(super) top: f64,
    /// Class of the reveal faces and soffit.
    pub(super) reveal: u8,
}

impl SceneGen {
    /// Fills the frontage of `side` between stations `s0..s1` with
    /// buildings; garage entrances add their kerb cuts to `cuts`.
    pub(super) fn buildings(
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

    /// One building from `a` to `b`: façade openings, walls and plinth.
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
        // A baseboard (only drawn when asked for: scenes without the key
        // keep every draw) is a low, thin plinth.
        let baseboard = !plinth
            && self.cfg.distractors.baseboard_share > 0.0
            && rng.chance(self.cfg.distractors.baseboard_share);
        if plinth || baseboard {
            let (proud, ph) = if plinth {
                (rng.range(0.005, 0.03), rng.range(0.10, 0.40))
            } else {
                let d = &self.cfg.distractors;
                (
                    rng.within(d.baseboard_proud),
                    rng.within(d.baseboard_height),
                )
            };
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
                kind: if plinth { "plinth" } else { "baseboard" },
                side,
                station: 0.5 * (a + b),
                length: (b - a) * stretch,
                height: ph,
                x: c[0],
                y: c[1],
            });
        }
    }
}
