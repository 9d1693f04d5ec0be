//! Ground truth records written to `truth.json`, and the label codes.

use serde::Serialize;

/// Truth class codes of the `umbral_truth` extra-bytes field.
pub mod class {
    /// Unlabelled (never written for a hit).
    pub const NONE: u8 = 0;
    /// Road surface.
    pub const ROAD: u8 = 1;
    /// Kerb (riser and top, and kerb cuts).
    pub const CURB: u8 = 2;
    /// Sidewalk (and pedestrian-street) ground.
    pub const SIDEWALK: u8 = 3;
    /// Façade wall.
    pub const FACADE: u8 = 4;
    /// Vertical face of an entrance step or stair riser.
    pub const STEP_RISER: u8 = 5;
    /// Step tread or landing top.
    pub const STEP_TREAD: u8 = 6;
    /// Ramp surface (and its sides).
    pub const RAMP: u8 = 7;
    /// Door, shutter, recessed door reveal.
    pub const DOOR: u8 = 8;
    /// Baseboard / plinth / shop-window base.
    pub const PLINTH: u8 = 9;
    /// Car.
    pub const CAR: u8 = 10;
    /// Tree.
    pub const TREE: u8 = 11;
    /// Pedestrian.
    pub const PEDESTRIAN: u8 = 12;
    /// Street furniture (bollard, A-board, bench).
    pub const FURNITURE: u8 = 13;
}

/// Side of the street relative to the direction of travel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    /// Left of the direction of travel (positive lateral offset).
    Left,
    /// Right of the direction of travel.
    Right,
}

impl Side {
    /// +1 for left, −1 for right.
    pub fn sign(self) -> f64 {
        match self {
            Side::Left => 1.0,
            Side::Right => -1.0,
        }
    }
    /// 0 for left, 1 for right.
    pub fn index(self) -> usize {
        match self {
            Side::Left => 0,
            Side::Right => 1,
        }
    }
}

/// Entrance kinds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum EntranceKind {
    /// No height difference.
    Level,
    /// One step.
    Step,
    /// One step whose riser height varies along its width.
    VariableStep,
    /// Two or more steps.
    Stairs,
    /// A ramp up to the door.
    Ramp,
    /// A ramp and then a step at the door.
    StepRamp,
    /// Door recessed behind the façade (with a sill step or level).
    Recessed,
    /// Closed door or shutter flush with the façade.
    Closed,
    /// Garage entrance (level, maybe with a kerb cut).
    Garage,
}

/// One entrance of the scene.
#[derive(Debug, Clone, Serialize)]
pub struct EntranceTruth {
    /// Id stored in `umbral_entrance` (1-based).
    pub id: u16,
    /// Side of the street.
    pub side: Side,
    /// Kind.
    pub kind: EntranceKind,
    /// Centre of the door opening on the façade line, source CRS x.
    pub x: f64,
    /// Centre y.
    pub y: f64,
    /// Height of the sidewalk at the façade foot there.
    pub z: f64,
    /// Station of the centre along the street centre line, m.
    pub station: f64,
    /// Width along the façade, m.
    pub width: f64,
    /// Riser heights from the bottom up, m (variable step: [min, max]).
    pub riser_heights: Vec<f64>,
    /// Smallest height of the first riser along its width (includes the
    /// street grade), m; 0 when there is no riser.
    pub riser_min: f64,
    /// Largest height of the first riser along its width, m.
    pub riser_max: f64,
    /// Number of steps.
    pub step_count: u32,
    /// Tread depth of stairs, m.
    pub tread_depth: Option<f64>,
    /// How far the first riser stands in front of the façade line, m
    /// (negative: behind it).
    pub protrusion: f64,
    /// Ramp slope, percent.
    pub ramp_slope_percent: Option<f64>,
    /// Ramp length (horizontal), m.
    pub ramp_length: Option<f64>,
    /// Depth of the door behind the façade, m.
    pub recess_depth: f64,
    /// Garage with a kerb cut.
    pub curb_cut: bool,
    /// Distractors standing between the street and the entrance (kinds).
    pub occluders: Vec<String>,
    /// Share of 5 cm bins along the first riser that received at least one
    /// riser point (None when there is no riser).
    pub riser_visible_fraction: Option<f64>,
    /// True verdict under the `paper` criteria: some riser in
    /// [15 mm, 200 mm] and width ≥ 0.8 m.
    pub paper_barrier: bool,
}

/// One distractor of the scene.
#[derive(Debug, Clone, Serialize)]
pub struct DistractorTruth {
    /// `plinth`, `shop_window`, `car`, `tree`, `pedestrian`, `bollard`,
    /// `a_board`, `bench`.
    pub kind: &'static str,
    /// Side of the street.
    pub side: Side,
    /// Station of its centre, m.
    pub station: f64,
    /// Length along the street, m.
    pub length: f64,
    /// Height, m.
    pub height: f64,
    /// Centre x (source CRS).
    pub x: f64,
    /// Centre y.
    pub y: f64,
}

/// The paper's barrier rule for one entrance.
pub fn paper_barrier(risers_max: &[f64], width: f64) -> bool {
    width >= 0.8 - 1e-9
        && risers_max
            .iter()
            .any(|h| (0.015 - 1e-9..=0.200 + 1e-9).contains(h))
}
