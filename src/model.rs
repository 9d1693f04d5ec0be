//! Plain data passed between layers.
//!
//! Nothing here reads a file or spawns a thread. Coordinates are f64 world
//! coordinates in the cloud's projected CRS, in metres.

use serde::{Deserialize, Serialize};

/// A chunk of points as columns (structure of arrays).
///
/// Columns are kept separate because the stages touch few attributes of many
/// points (x, y, z, time) and the writers need the rest untouched.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PointColumns {
    /// World x (easting), metres.
    pub x: Vec<f64>,
    /// World y (northing), metres.
    pub y: Vec<f64>,
    /// World z (height), metres.
    pub z: Vec<f64>,
    /// GPS time in the file's time base; NaN when the format has none.
    pub gps_time: Vec<f64>,
    /// Pulse return intensity (0 when the format has none).
    pub intensity: Vec<u16>,
    /// ASPRS classification code as stored in the file.
    pub classification: Vec<u8>,
    /// Return number (1-based; 0 when unknown).
    pub return_number: Vec<u8>,
    /// Number of returns of the pulse (0 when unknown).
    pub number_of_returns: Vec<u8>,
    /// Point source id (flight line / scanner head).
    pub point_source_id: Vec<u16>,
    /// Index of the point in its file (0-based, in file order).
    pub index: Vec<u64>,
    /// Per-point extra attributes (LAS extra bytes, PLY properties beyond
    /// x y z, text columns beyond the third), each as f64 values.
    pub extra: Vec<ExtraColumn>,
}

/// One named per-point attribute beyond the standard ones.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ExtraColumn {
    /// Field name as stored in the file (e.g. `umbral_truth`, `label`).
    pub name: String,
    /// One value per point.
    pub values: Vec<f64>,
}

impl PointColumns {
    /// Number of points held.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// True when no point is held.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Removes every point, keeping the allocations for reuse.
    pub fn clear(&mut self) {
        self.x.clear();
        self.y.clear();
        self.z.clear();
        self.gps_time.clear();
        self.intensity.clear();
        self.classification.clear();
        self.return_number.clear();
        self.number_of_returns.clear();
        self.point_source_id.clear();
        self.index.clear();
        for e in &mut self.extra {
            e.values.clear();
        }
    }

    /// The extra column called `name`, if there is one.
    pub fn extra(&self, name: &str) -> Option<&[f64]> {
        self.extra
            .iter()
            .find(|e| e.name == name)
            .map(|e| e.values.as_slice())
    }

    /// Reserves room for `n` more points in every column.
    pub fn reserve(&mut self, n: usize) {
        self.x.reserve(n);
        self.y.reserve(n);
        self.z.reserve(n);
        self.gps_time.reserve(n);
        self.intensity.reserve(n);
        self.classification.reserve(n);
        self.return_number.reserve(n);
        self.number_of_returns.reserve(n);
        self.point_source_id.reserve(n);
        self.index.reserve(n);
    }

    /// Appends the points of `other` (same extra fields, by position; the
    /// first append into empty columns takes `other`'s extra field names).
    pub fn append(&mut self, other: &PointColumns) {
        self.x.extend_from_slice(&other.x);
        self.y.extend_from_slice(&other.y);
        self.z.extend_from_slice(&other.z);
        self.gps_time.extend_from_slice(&other.gps_time);
        self.intensity.extend_from_slice(&other.intensity);
        self.classification.extend_from_slice(&other.classification);
        self.return_number.extend_from_slice(&other.return_number);
        self.number_of_returns
            .extend_from_slice(&other.number_of_returns);
        self.point_source_id
            .extend_from_slice(&other.point_source_id);
        self.index.extend_from_slice(&other.index);
        if self.extra.is_empty() {
            self.extra = other
                .extra
                .iter()
                .map(|e| ExtraColumn {
                    name: e.name.clone(),
                    values: Vec::new(),
                })
                .collect();
        }
        for (a, e) in self.extra.iter_mut().zip(&other.extra) {
            a.values.extend_from_slice(&e.values);
        }
    }

    /// The points at `idx` (in that order) as a cloud of their own: every
    /// column picked, `index` renumbered from 0 as in a file of just these
    /// points. Panics on an index out of range (a caller's bug).
    pub fn select(&self, idx: &[usize]) -> PointColumns {
        fn pick<T: Copy>(v: &[T], idx: &[usize]) -> Vec<T> {
            idx.iter().map(|&i| v[i]).collect()
        }
        PointColumns {
            x: pick(&self.x, idx),
            y: pick(&self.y, idx),
            z: pick(&self.z, idx),
            gps_time: pick(&self.gps_time, idx),
            intensity: pick(&self.intensity, idx),
            classification: pick(&self.classification, idx),
            return_number: pick(&self.return_number, idx),
            number_of_returns: pick(&self.number_of_returns, idx),
            point_source_id: pick(&self.point_source_id, idx),
            index: (0..idx.len() as u64).collect(),
            extra: self
                .extra
                .iter()
                .map(|e| ExtraColumn {
                    name: e.name.clone(),
                    values: pick(&e.values, idx),
                })
                .collect(),
        }
    }
}

/// An axis-aligned 3-D box, metres.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Bounds3 {
    /// Minimum corner (x, y, z).
    pub min: [f64; 3],
    /// Maximum corner (x, y, z).
    pub max: [f64; 3],
}

impl Bounds3 {
    /// An empty box that any point will grow.
    pub fn empty() -> Self {
        Bounds3 {
            min: [f64::INFINITY; 3],
            max: [f64::NEG_INFINITY; 3],
        }
    }

    /// True when no point has been added.
    pub fn is_empty(&self) -> bool {
        (0..3).any(|i| self.min[i] > self.max[i])
    }

    /// Grows the box to hold `p`.
    pub fn grow(&mut self, p: [f64; 3]) {
        for (i, v) in p.iter().enumerate() {
            self.min[i] = self.min[i].min(*v);
            self.max[i] = self.max[i].max(*v);
        }
    }
}

/// Side of the street relative to the direction of travel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Side {
    /// Left of the direction of travel (`w` coordinate ≥ 0).
    Left,
    /// Right of the direction of travel (`w` coordinate < 0).
    Right,
}

impl Side {
    /// The side of a point whose `w` (across) coordinate is `across`; a
    /// point exactly on the path counts as left.
    pub fn of(across: f64) -> Side {
        if across >= 0.0 {
            Side::Left
        } else {
            Side::Right
        }
    }
}

/// The frame and extent of one stretch S_i (vector V_i).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StretchFrame {
    /// Index `i` of the stretch, 0-based in travel order.
    pub index: usize,
    /// Start node of V_i (world, metres): origin of the local frame.
    pub origin: [f64; 3],
    /// End node of V_i (world, metres).
    pub end: [f64; 3],
    /// Unit vector along the street, with its slope: the 3-D chord
    /// `end - origin`, normalised.
    pub v: [f64; 3],
    /// Horizontal unit vector perpendicular to `v`, to the left of travel.
    pub w: [f64; 3],
    /// `v × w`: unit, perpendicular to both, upwards (tilted with the slope).
    pub u: [f64; 3],
    /// Horizontal arc length along the (smoothed) path at `origin`, metres.
    pub station_start: f64,
    /// Horizontal arc length along the path at `end`, metres.
    pub station_end: f64,
    /// Earliest time the scanner was in the stretch; `None` without time.
    pub t_enter: Option<f64>,
    /// Latest time the scanner was in the stretch; `None` without time.
    pub t_exit: Option<f64>,
}

impl StretchFrame {
    /// Horizontal arc length of the stretch's vector, metres.
    pub fn length_m(&self) -> f64 {
        self.station_end - self.station_start
    }

    /// Local coordinates `[along v, across w, up u]` of world point `p`,
    /// relative to `origin`, metres.
    pub fn to_local(&self, p: [f64; 3]) -> [f64; 3] {
        let d = [
            p[0] - self.origin[0],
            p[1] - self.origin[1],
            p[2] - self.origin[2],
        ];
        let dot = |a: [f64; 3]| d[0] * a[0] + d[1] * a[1] + d[2] * a[2];
        [dot(self.v), dot(self.w), dot(self.u)]
    }

    /// World point of local coordinates `[along, across, up]`.
    pub fn to_world(&self, l: [f64; 3]) -> [f64; 3] {
        let mut p = self.origin;
        for (k, pk) in p.iter_mut().enumerate() {
            *pk += l[0] * self.v[k] + l[1] * self.w[k] + l[2] * self.u[k];
        }
        p
    }
}

/// Per-point labels written to `points.laz` (`umbral_label`, u8) and used by
/// the evaluation. Documented in `docs/outputs.md`.
pub mod label {
    /// Outside every ROI.
    pub const OUTSIDE: u8 = 0;
    /// In a ROI, none of the below.
    pub const ROI: u8 = 1;
    /// ROI ground (the walkable surface in front of the façade).
    pub const ROI_GROUND: u8 = 2;
    /// Vertical ROI point (|n_z| below the threshold).
    pub const ROI_VERTICAL: u8 = 3;
    /// Part of a level change lower than the profile's minimum step height
    /// (accessible under it).
    pub const LEVEL_CHANGE: u8 = 4;
    /// Point of an inaccessible (barrier) step: the contract for per-point
    /// evaluation.
    pub const BARRIER_STEP: u8 = 5;
    /// Ramp surface.
    pub const RAMP: u8 = 6;
    /// Point of a step that is a barrier by height but narrower than the
    /// minimum free passage (dropped by the width test).
    pub const NARROW_STEP: u8 = 7;
    /// Point of a step that is a barrier by its measured height but lower
    /// than the smallest height detectable at the foot density where it
    /// stands (`config/detectability.toml`), and whose own measurement is
    /// not well supported (its `[evidence]` rule): the data cannot support
    /// it, so it is not counted as a barrier (set by `diagnose` after the
    /// border join).
    pub const BELOW_DETECTABLE: u8 = 8;
}

/// The points a stretch holds, as columns in world coordinates.
///
/// The first `owned` points belong to the stretch; the rest are overlap from
/// its neighbours, given as context only (labels and steps are reported for
/// owned points alone).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct StretchPoints {
    /// World x, metres.
    pub x: Vec<f64>,
    /// World y, metres.
    pub y: Vec<f64>,
    /// World z, metres.
    pub z: Vec<f64>,
    /// GPS time (NaN when the cloud has none).
    pub gps_time: Vec<f64>,
    /// Global point id: `(file index << 40) | index in file`.
    pub id: Vec<u64>,
}

impl StretchPoints {
    /// Number of points.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// True when there are none.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Appends one point.
    pub fn push(&mut self, x: f64, y: f64, z: f64, t: f64, id: u64) {
        self.x.push(x);
        self.y.push(y);
        self.z.push(z);
        self.gps_time.push(t);
        self.id.push(id);
    }
}

/// Builds a global point id from a file index and the point's index in it.
pub fn point_id(file: usize, index: u64) -> u64 {
    ((file as u64) << 40) | (index & ((1u64 << 40) - 1))
}

/// One stretch S_i with its points: the unit of work of every stage.
#[derive(Debug, Clone, PartialEq)]
pub struct Stretch {
    /// Frame and extent.
    pub frame: StretchFrame,
    /// Owned points first, then overlap.
    pub points: StretchPoints,
    /// How many of `points` are owned.
    pub owned: usize,
}

/// A barrier (or candidate) step found at the foot of a façade.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Step {
    /// Stretch that found it (the one owning most of its points).
    pub stretch: usize,
    /// Side of the street.
    pub side: Side,
    /// Largest riser height, metres.
    pub height_max_m: f64,
    /// Median riser height along the step, metres.
    pub height_median_m: f64,
    /// Width along the façade (largest plan distance between its points),
    /// metres.
    pub width_m: f64,
    /// The two ends of the step edge (world, metres), in travel order.
    pub edge: [[f64; 3]; 2],
    /// Ground height in front of it (world z), metres.
    pub ground_z: f64,
    /// Ids of the points labelled as this step (owned and overlap).
    #[serde(skip)]
    pub point_ids: Vec<u64>,
    /// True when it passes every test of the profile (height in range,
    /// near the ground, wide enough): an inaccessible step.
    pub barrier: bool,
    /// What its height measurement rests on (umbral's detector; all zero
    /// for the paper's, which measures no level offset).
    #[serde(default)]
    pub evidence: StepEvidence,
    /// Width (metres) of the door opening that this step, with the door's
    /// other barrier risers, leaves no step-free passage through, when that
    /// and not its own width makes it a barrier (umbral's detector: a step
    /// narrower than `step.min_width_m`; see
    /// `steps_umbral::door_thresholds`). None otherwise.
    #[serde(default)]
    pub door_width_m: Option<f64>,
}

/// The evidence behind a step's measured height (umbral's detector): the
/// edge chain's per-bin level-offset measurements along the façade.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct StepEvidence {
    /// Bins along the façade (`umbral.bin_m`) with an edge in the chain.
    pub bins: u32,
    /// Of them, bins where a level was fitted on the bin and its two
    /// neighbours (a sparse window), so that fit shares points with the
    /// adjacent bins' fits.
    pub wide_bins: u32,
    /// Inliers of the lower (sidewalk) level fits, summed over the bins.
    pub support_lower: u32,
    /// Inliers of the upper (tread, sill) level fits, summed over the bins.
    pub support_upper: u32,
    /// Median over the bins of one bin's offset standard error (each
    /// level's residual RMS over the square root of its inliers, in
    /// quadrature), metres.
    pub bin_se_m: f64,
    /// Standard error of the chain's inverse-variance weighted mean offset
    /// (bins taken as independent), metres.
    pub height_se_m: f64,
    /// Bins whose own offset is at least `umbral.evidence_z` of its own
    /// standard errors (a bin that noise alone almost never makes).
    pub strong_bins: u32,
    /// Median over the bins of the upper level's slope across the façade
    /// (height per metre away from the building; a tread is level, a ramp
    /// rising towards the door is negative).
    pub upper_slope: f64,
    /// The same for the lower level (the sidewalk in front of the edge; at
    /// the top of a ramp, the ramp).
    pub lower_slope: f64,
    /// Median over the bins of how much the lower level, carried along its
    /// own slope from where its window's points lie to the edge, rises on
    /// the way (m, >= 0): at a ramp's top the lower window lies on the
    /// ramp, and the offset at the edge is the bin's offset less this.
    pub lower_rise_m: f64,
}

impl StepEvidence {
    /// The evidence of a step joined from pieces (across stretch borders):
    /// counts add up, the standard error of the mean combines by inverse
    /// variance, the per-bin one is the bin-weighted median of the pieces'.
    /// A piece without bins (the paper's detector) adds nothing.
    pub fn joined<'a>(parts: impl IntoIterator<Item = &'a StepEvidence>) -> StepEvidence {
        let mut out = StepEvidence::default();
        let mut wsum = 0.0;
        let mut per_bin: Vec<(f64, u32, f64, f64, f64)> = Vec::new();
        for p in parts {
            if p.bins == 0 {
                continue;
            }
            out.bins = out.bins.saturating_add(p.bins);
            out.wide_bins = out.wide_bins.saturating_add(p.wide_bins);
            out.support_lower = out.support_lower.saturating_add(p.support_lower);
            out.support_upper = out.support_upper.saturating_add(p.support_upper);
            out.strong_bins = out.strong_bins.saturating_add(p.strong_bins);
            if p.height_se_m > 0.0 {
                wsum += 1.0 / (p.height_se_m * p.height_se_m);
            }
            per_bin.push((
                p.bin_se_m,
                p.bins,
                p.upper_slope,
                p.lower_slope,
                p.lower_rise_m,
            ));
        }
        if wsum > 0.0 {
            out.height_se_m = 1.0 / wsum.sqrt();
        }
        let mut slopes: Vec<(f64, u32)> = per_bin.iter().map(|p| (p.2, p.1)).collect();
        out.upper_slope = weighted_median(&mut slopes, out.bins);
        let mut slopes: Vec<(f64, u32)> = per_bin.iter().map(|p| (p.3, p.1)).collect();
        out.lower_slope = weighted_median(&mut slopes, out.bins);
        let mut rises: Vec<(f64, u32)> = per_bin.iter().map(|p| (p.4, p.1)).collect();
        out.lower_rise_m = weighted_median(&mut rises, out.bins);
        let mut ses: Vec<(f64, u32)> = per_bin.iter().map(|p| (p.0, p.1)).collect();
        out.bin_se_m = weighted_median(&mut ses, out.bins);
        out
    }
}

/// Median of values weighted by counts summing to `total` (0 when empty).
fn weighted_median(v: &mut [(f64, u32)], total: u32) -> f64 {
    v.sort_by(|a, b| a.0.total_cmp(&b.0));
    let half = f64::from(total) / 2.0;
    let mut acc = 0.0;
    for &(x, n) in v.iter() {
        acc += f64::from(n);
        if acc >= half {
            return x;
        }
    }
    0.0
}

/// What the stages found on one side of one stretch.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SideReport {
    /// Side.
    pub side: Side,
    /// Whether a façade (and so a ROI) was found; when not, `note` says why.
    pub has_roi: bool,
    /// Plan distance of the façade plane from the stretch's chord, metres.
    pub facade_offset_m: Option<f64>,
    /// Façade angle α (radians, from world x, counter-clockwise).
    pub facade_angle_rad: Option<f64>,
    /// Ground z (25th percentile of ROI ground points), metres.
    pub ground_z: Option<f64>,
    /// Points in the ROI.
    pub roi_points: usize,
    /// Vertical points in the ROI.
    pub vertical_points: usize,
    /// Points per m² on the façade foot.
    pub foot_density_per_m2: Option<f64>,
    /// Why there is no ROI, or anything else worth saying.
    pub note: Option<String>,
}

/// The result of the stages on one stretch (serialised for the run
/// journal, [`crate::stream::journal`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StretchResult {
    /// Stretch index.
    pub stretch: usize,
    /// Label of each owned point (same order as `Stretch::points`).
    pub labels: Vec<u8>,
    /// Steps found (barrier or not), before cross-stretch merging.
    pub steps: Vec<Step>,
    /// Per side.
    pub sides: Vec<SideReport>,
    /// Entrance candidates and foot density per side, grouped into
    /// entrances after the cross-border merge (`entrance::group`).
    pub entrances: crate::entrance::StretchEntrances,
}
