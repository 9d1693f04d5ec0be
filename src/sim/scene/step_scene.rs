//! The test-step scene (`street.kind = "step"`, `[step_scene]`): one plain
//! façade on the right (scanner) side along the whole street, with a row of
//! single steps in front of it, each under a door opening like a `step`
//! entrance of the ordinary street, and nothing else: no building on the
//! left, no plinth, no shop window, no distractor. It is the controlled scene
//! of the density sweep (paper Fig. 10): every riser is fully visible and its
//! height is exactly the configured one (the street is level).

use super::buildings::Opening;
use super::prims::Faces;
use super::{Block, FacadeSpan, SceneGen, DEPTH};
use crate::sim::truth::{class as C, paper_barrier, EntranceKind, EntranceTruth, Side};

/// Reflectances of the scene's materials (fixed: the scene has no draws).
const WALL_REFL: f32 = 0.5;
const STEP_REFL: f32 = 0.4;
const DOOR_REFL: f32 = 0.35;
/// The door stands this far behind the façade; the tread runs on to it.
const DOOR_SET: f64 = 0.12;
/// Wall height and door opening height above the tread, m.
const WALL_H: f64 = 8.0;
const DOOR_H: f64 = 2.2;

impl SceneGen {
    /// Builds the façade and the steps of block `out` (stations `s0..s1`,
    /// the whole street: the scene is validated to be one block).
    pub(super) fn step_scene(&mut self, out: &mut Block, s0: f64, s1: f64) {
        let Some(ts) = self.cfg.step_scene.clone() else {
            return;
        };
        let side = Side::Right;
        let sp = self.sp(side);
        let uf = sp.building_line();
        let hb = sp.ground_h(uf);
        out.facades.push(FacadeSpan {
            side,
            s0,
            s1,
            u: uf,
        });
        let riser = Faces {
            front: C::STEP_RISER,
            start: C::STEP_RISER,
            end: C::STEP_RISER,
            ..Faces::with_top(C::STEP_TREAD, C::STEP_TREAD)
        };
        let door = Faces::all(C::DOOR);
        let mut openings = Vec::new();
        for (k, &h) in ts.heights.iter().enumerate() {
            let (o0, o1) = ts.step_range(k, self.cfg.street.length);
            if self.next_id > u32::from(u16::MAX) {
                break;
            }
            let id = self.next_id as u16;
            self.next_id += 1;
            let base = sp.ground_h(uf - ts.depth);
            let p = &mut out.prims;
            self.vbox(
                p,
                side,
                o0,
                o1,
                uf - ts.depth,
                uf + DOOR_SET,
                base - 0.3,
                base + h,
                riser,
                id,
                STEP_REFL,
            );
            self.vbox(
                p,
                side,
                o0,
                o1,
                uf + DOOR_SET,
                uf + DOOR_SET + 0.05,
                base + h - 0.05,
                hb + h + DOOR_H - 0.05,
                door,
                id,
                DOOR_REFL,
            );
            openings.push(Opening {
                s0: o0,
                s1: o1,
                top: h + DOOR_H,
                reveal: C::DOOR,
            });
            out.foot_excluded[side.index()].push((o0, o1));
            let station = 0.5 * (o0 + o1);
            let c = self.world(side, station, uf, hb);
            out.entrances.push(EntranceTruth {
                id,
                side,
                kind: EntranceKind::Step,
                x: c[0],
                y: c[1],
                z: c[2],
                station,
                width: ts.width,
                riser_heights: vec![h],
                riser_min: h,
                riser_max: h,
                step_count: 1,
                tread_depth: None,
                protrusion: ts.depth,
                ramp_slope_percent: None,
                ramp_length: None,
                recess_depth: DOOR_SET,
                curb_cut: false,
                occluders: Vec::new(),
                riser_visible_fraction: None,
                paper_barrier: paper_barrier(&[h], ts.width),
            });
        }
        // Walls between the openings and lintels over them.
        let wall_bottom = hb - 0.6;
        let p = &mut out.prims;
        let mut cur = s0;
        let mut prev = C::FACADE;
        for op in &openings {
            let f = Faces {
                start: prev,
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
                hb + WALL_H,
                f,
                0,
                WALL_REFL,
            );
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
                hb + WALL_H,
                f,
                0,
                WALL_REFL,
            );
            cur = op.s1;
            prev = op.reveal;
        }
        let f = Faces {
            start: prev,
            ..Faces::all(C::FACADE)
        };
        self.vbox(
            p,
            side,
            cur,
            s1,
            uf,
            uf + DEPTH,
            wall_bottom,
            hb + WALL_H,
            f,
            0,
            WALL_REFL,
        );
    }
}
