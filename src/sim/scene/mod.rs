//! Scene generation, block by block along the street.
//!
//! Every block (`street.block_length` of stations) is generated from its own
//! seed `derive(seed, [block])`, so a block's geometry depends only on the
//! seed and its index; the scanner keeps only the blocks within range. The
//! geometry is built in the street's curvilinear frame (station `s`, lateral
//! `u` outwards from the road edge on each side, height `h`) and turned into
//! world primitives at once. On curves long pieces are split into short
//! chords.
//!
//! This file holds the street-wide parameters and the order in which a block
//! is put together; each part of the scene has its own file:
//! `prims.rs` (boxes and slabs in the curvilinear frame), `buildings.rs`
//! (façades, set-backs, plinths, shop windows), `entrances.rs` (every
//! entrance kind and its ground truth), `ground.rs` (road, kerbs, kerb cuts,
//! sidewalks) and `distractors.rs` (cars, trees, bollards, pedestrians,
//! street furniture, and which of them occlude an entrance). The order in
//! [`SceneGen::block`] matters: buildings come first because garage
//! entrances cut the kerb the ground is then built around, and the
//! distractors keep clear of the entrances already placed.

mod buildings;
mod distractors;
mod entrances;
mod ground;
mod prims;
mod step_scene;

use super::config::{SimConfig, StreetKind};
use super::geometry::Prim;
use super::rng::Rng;
use super::street::Street;
use super::truth::{DistractorTruth, EntranceTruth, Side};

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
        if self.cfg.street.kind == StreetKind::Step {
            self.step_scene(&mut out, s0, s1);
            self.ground(&mut out, s0, s1, &cuts);
            return out;
        }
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

    /// Cross-section of `side`.
    fn sp(&self, side: Side) -> SideParams {
        self.sides[side.index()]
    }
}
