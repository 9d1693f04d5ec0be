//! The ground of a block: the road, the kerbs (with ramps where a garage
//! cuts them) and the sidewalks. The sidewalk runs on under the buildings so
//! that doorways and recesses have a floor.

use super::prims::Faces;
use super::{Block, SceneGen, DEPTH};
use crate::sim::config::StreetKind;
use crate::sim::truth::{class as C, Side};

impl SceneGen {
    /// Road, kerbs and sidewalks for stations `s0..s1`, with a ramp at
    /// each kerb cut in `cuts` (per side).
    pub(super) fn ground(&self, out: &mut Block, s0: f64, s1: f64, cuts: &[Vec<(f64, f64)>; 2]) {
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
}
