//! The entrance-level result of a diagnosis: the contract between the
//! entrance grouping (`entrance::*`), its writers (GeoJSON, CSV) and the
//! HTML report. Positions are in the cloud's source CRS (metres).

use serde::Serialize;

use crate::model::Side;

/// What an auditor is told about one entrance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// A wheelchair user can get in under the profile.
    Accessible,
    /// Something at the entrance breaks the profile.
    Inaccessible,
    /// The data cannot tell (density too low for the profile's threshold,
    /// occlusion, ...): never reported as accessible.
    Undetermined,
}

/// The shape of the level change in front of an entrance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum EntranceKind {
    /// Sidewalk and sill at one level (within what can be measured).
    Level,
    /// One riser.
    SingleStep,
    /// Two or more risers.
    Stairs,
    /// An inclined walkable surface, no riser.
    Ramp,
    /// A ramp and at least one riser.
    StepAndRamp,
}

/// One measured riser of an entrance, ordered from the sidewalk inwards.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Riser {
    /// Riser height (m).
    pub height_m: f64,
    /// Signed distance of the riser edge from the façade plane along the
    /// outward façade normal (m): positive in front of the façade.
    pub offset_m: f64,
    /// Width of the riser along the façade (m).
    pub width_m: f64,
}

/// A measured ramp in front of (or inside the recess of) an entrance.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct Ramp {
    /// Slope along its fall line (percent).
    pub slope_pct: f64,
    /// Horizontal length along the fall line (m).
    pub length_m: f64,
    /// Height difference bottom to top (m).
    pub rise_m: f64,
}

/// A point of the side profile of an entrance, for pictures: `across` is the
/// signed distance from the façade plane along the outward normal (m),
/// `up` the height above the local sidewalk (m).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct ProfilePoint {
    /// Distance from the façade along the outward normal (m).
    pub across: f32,
    /// Height above the sidewalk in front of the entrance (m).
    pub up: f32,
}

/// One diagnosed entrance.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Entrance {
    /// 1-based id, in stretch order then along the street.
    pub id: u32,
    /// Stretch holding the entrance centre.
    pub stretch: usize,
    /// Side of the street.
    pub side: Side,
    /// Centre of the entrance at the façade foot (source CRS, m).
    pub centre: [f64; 3],
    /// Ends of the entrance opening along the façade foot (source CRS, m).
    pub span: [[f64; 3]; 2],
    /// Width of the opening along the façade (m).
    pub width_m: f64,
    /// Shape of the level change.
    pub kind: EntranceKind,
    /// Risers from the sidewalk inwards (empty when level or ramp only).
    pub risers: Vec<Riser>,
    /// The ramp, if one was measured.
    pub ramp: Option<Ramp>,
    /// Total level change sidewalk → sill (m).
    pub total_rise_m: f64,
    /// The verdict under `profile`.
    pub verdict: Verdict,
    /// One line in plain words: "single 45 mm step; profile uk allows 15 mm".
    pub reason: String,
    /// Name of the profile the verdict was made under.
    pub profile: String,
    /// Points per m² on the façade foot around the entrance.
    pub density_pts_m2: f64,
    /// Smallest step height that can be told at that density and noise (m).
    pub min_detectable_m: f64,
    /// A thinned side profile of the points at the entrance, for pictures.
    pub profile_points: Vec<ProfilePoint>,
}

/// Street statistics, per side and for the whole run.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct StreetStats {
    /// Entrances found.
    pub entrances: u32,
    /// Of which accessible.
    pub accessible: u32,
    /// Of which inaccessible.
    pub inaccessible: u32,
    /// Of which undetermined.
    pub undetermined: u32,
    /// Façade length (m) examined (sides with an ROI).
    pub facade_m: f64,
    /// Façade length (m) along inaccessible entrances' widths.
    pub inaccessible_facade_m: f64,
}

/// Everything the HTML report shows.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReportInput {
    /// Title (the input file names).
    pub title: String,
    /// Profile name and its one-line description.
    pub profile: (String, String),
    /// The path of the scanner (source CRS, plan x y), for the overview map.
    pub path: Vec<[f64; 2]>,
    /// Façade foot lines found per stretch and side (source CRS, plan).
    pub facades: Vec<[[f64; 2]; 2]>,
    /// The entrances.
    pub entrances: Vec<Entrance>,
    /// Statistics: whole run, left side, right side.
    pub stats: [StreetStats; 3],
    /// CRS name (for the map's caption).
    pub crs: String,
}
