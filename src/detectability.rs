//! How small a step the data can show: the calibration of the smallest
//! detectable riser height against the point density on the façade foot
//! (`config/detectability.toml`), and the density measure it is keyed by.

use std::collections::HashSet;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::{Error, Result};

/// The calibration shipped with umbral.
pub const DEFAULT_TOML: &str = include_str!("../config/detectability.toml");

/// One calibration row.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrationPoint {
    /// Foot density (points per occupied m²).
    pub density_pts_m2: f64,
    /// Smallest riser height detected at that density (m).
    pub min_height_m: f64,
}

/// The smallest detectable step height as a function of foot density.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Detectability {
    /// Plan cell of the density measure (m).
    pub density_cell_m: f64,
    /// Range noise of the calibration scans (m, 1 sigma).
    pub noise_m: f64,
    /// Rows in increasing density.
    pub point: Vec<CalibrationPoint>,
    /// When a found step lower than the detectable height is kept all the
    /// same (absent: never; every such step is demoted).
    #[serde(default)]
    pub evidence: EvidenceRule,
}

/// A found step lower than the detectable height is still a barrier when
/// its own measurement says it is a real step (`[evidence]`; see
/// `config/detectability.toml`): the calibration is a recall measure (the
/// smallest height found in every seed of the sweep), not a bound on what
/// one well-measured step can show.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvidenceRule {
    /// At least this many bins of the step's chain whose own offset stands
    /// `umbral.evidence_z` standard errors above zero (`strong_bins`).
    pub min_strong_bins: u32,
    /// ... and at least this share of all its bins: the height is borne by
    /// most of the chain, not by a few bins of a long one (the sidewalk's
    /// unevenness along a wall chains many bins, a few of them strong).
    pub min_strong_share: f64,
    /// Both surfaces at the edge are level across the façade: the
    /// magnitude of their median slopes (`upper_slope`, `lower_slope`) is
    /// at most this. The foot and the top of a ramp rising towards a door
    /// also make a real level offset between the two windows, but with one
    /// of them on the sloping ramp.
    pub max_level_slope: f64,
    /// ... except the upper surface where the entrance stage found no ramp
    /// at the step (`max_level_slope` there): then its slope may reach
    /// this. Behind a riser of 15-30 mm at a door the upper window (0.1 m
    /// deep) holds the threshold and the foot of the door leaf, and its
    /// fitted slope reads 0.05-0.18 on true barriers; a ramp's foot has
    /// the same signature, which is why a ramp found there keeps the
    /// strict bound.
    #[serde(default)]
    pub max_upper_slope_without_ramp: f64,
    /// How near (plan distance, m) an entrance candidate's span with a ramp
    /// must come to the step's edge for the ramp to count as the step's.
    #[serde(default)]
    pub ramp_search_m: f64,
    /// Where the lower surface rises towards the edge more steeply than
    /// `max_level_slope` (the lower window on the top of a ramp), the step
    /// still holds when its offset at the edge (its median height less
    /// `lower_rise_m`, the rise of the ramp between its window's points
    /// and the edge) reaches the profile's minimum step height: a ramp
    /// that meets its landing flush has no offset left there, a step on
    /// top of the ramp keeps its riser.
    #[serde(default)]
    pub ramp_top_at_edge: bool,
}

impl Default for EvidenceRule {
    /// Never keeps a step below the detectable height.
    fn default() -> Self {
        EvidenceRule {
            min_strong_bins: u32::MAX,
            min_strong_share: 1.0,
            max_level_slope: 0.0,
            max_upper_slope_without_ramp: 0.0,
            ramp_search_m: 0.0,
            ramp_top_at_edge: false,
        }
    }
}

impl EvidenceRule {
    /// Whether `e` is strong enough evidence for the height of its step
    /// (`height_m`, its median); `ramp`: the entrance stage found a ramp at
    /// the step; `min_height_m`: the profile's smallest step.
    pub fn holds(
        &self,
        e: &crate::model::StepEvidence,
        ramp: bool,
        height_m: f64,
        min_height_m: f64,
    ) -> bool {
        let upper = if ramp {
            self.max_level_slope
        } else {
            self.max_level_slope.max(self.max_upper_slope_without_ramp)
        };
        let lower = e.lower_slope.abs() <= self.max_level_slope
            || (self.ramp_top_at_edge
                && e.lower_slope < 0.0
                && height_m - e.lower_rise_m >= min_height_m);
        e.bins > 0
            && e.strong_bins >= self.min_strong_bins
            && f64::from(e.strong_bins) >= self.min_strong_share * f64::from(e.bins)
            && e.upper_slope.abs() <= upper
            && lower
    }
}

impl Detectability {
    /// The shipped calibration.
    pub fn load_default() -> Result<Self> {
        Self::from_toml(DEFAULT_TOML, Path::new("config/detectability.toml"))
    }

    /// Parses and validates a calibration; errors name `origin`.
    pub fn from_toml(text: &str, origin: &Path) -> Result<Self> {
        let d: Detectability = toml::from_str(text).map_err(|e| {
            Error::bad_input(
                origin,
                format!(
                    "invalid calibration: {}",
                    crate::config::toml_problem(&e, text)
                ),
            )
        })?;
        let bad = |what: String| Err(Error::bad_input(origin, what));
        if !(d.density_cell_m > 0.0 && d.density_cell_m.is_finite()) {
            return bad(format!(
                "density_cell_m must be positive, not {}",
                d.density_cell_m
            ));
        }
        let ev = d.evidence;
        if !(ev.max_level_slope >= 0.0 && ev.max_level_slope.is_finite()) {
            return bad(format!(
                "[evidence] max_level_slope must be a finite slope >= 0, not {}",
                ev.max_level_slope
            ));
        }
        for (name, v) in [
            (
                "max_upper_slope_without_ramp",
                ev.max_upper_slope_without_ramp,
            ),
            ("ramp_search_m", ev.ramp_search_m),
        ] {
            if !(v >= 0.0 && v.is_finite()) {
                return bad(format!(
                    "[evidence] {name} must be finite and >= 0, not {v}"
                ));
            }
        }
        if !(0.0..=1.0).contains(&ev.min_strong_share) {
            return bad(format!(
                "[evidence] min_strong_share must be a share in [0, 1], not {}",
                ev.min_strong_share
            ));
        }
        if d.point.is_empty() {
            return bad("needs at least one [[point]] row".into());
        }
        for (k, p) in d.point.iter().enumerate() {
            if !(p.density_pts_m2 > 0.0 && p.density_pts_m2.is_finite()) {
                return bad(format!("row {}: density_pts_m2 must be positive", k + 1));
            }
            if !(p.min_height_m > 0.0 && p.min_height_m.is_finite()) {
                return bad(format!("row {}: min_height_m must be positive", k + 1));
            }
            if k > 0 && p.density_pts_m2 <= d.point[k - 1].density_pts_m2 {
                return bad(format!("row {}: densities must increase", k + 1));
            }
        }
        Ok(d)
    }

    /// Smallest detectable step height (m) at `density_pts_m2`. Zero or
    /// non-finite density gives infinity: nothing can be told.
    pub fn min_detectable_m(&self, density_pts_m2: f64) -> f64 {
        if !(density_pts_m2 > 0.0 && density_pts_m2.is_finite()) {
            return f64::INFINITY;
        }
        let first = self.point[0];
        let last = self.point[self.point.len() - 1];
        if density_pts_m2 <= first.density_pts_m2 {
            return first.min_height_m * (first.density_pts_m2 / density_pts_m2).sqrt();
        }
        if density_pts_m2 >= last.density_pts_m2 {
            return last.min_height_m;
        }
        let k = self
            .point
            .windows(2)
            .position(|w| density_pts_m2 <= w[1].density_pts_m2)
            .unwrap_or(self.point.len() - 2);
        let (a, b) = (self.point[k], self.point[k + 1]);
        let f = (density_pts_m2.ln() - a.density_pts_m2.ln())
            / (b.density_pts_m2.ln() - a.density_pts_m2.ln());
        a.min_height_m + f * (b.min_height_m - a.min_height_m)
    }
}

/// Points per m² of the plan cells (side `cell_m`) that the points occupy.
/// Counting occupied cells only keeps occlusion shadows (a parked car) from
/// diluting the figure. Empty input gives 0.
///
/// The calibration (`config/detectability.toml`) is keyed by this measure
/// taken over the ground points in front of the façade: in `diagnose`, the
/// ROI ground points (label 2) of a side; in the simulator's step scene
/// (`truth.json`, `step_scene.foot_density`), the sidewalk points within
/// `step_scene.foot_band_m` in front of the façade.
pub fn foot_density(plan: impl IntoIterator<Item = [f64; 2]>, cell_m: f64) -> f64 {
    let mut acc = FootDensity::new(cell_m);
    acc.extend(plan);
    acc.density()
}

/// [`foot_density`] gathered point by point (or chunk by chunk).
#[derive(Debug, Clone)]
pub struct FootDensity {
    cell_m: f64,
    cells: HashSet<(i64, i64)>,
    points: u64,
}

impl FootDensity {
    /// An empty measure with plan cells of side `cell_m`.
    pub fn new(cell_m: f64) -> Self {
        FootDensity {
            cell_m,
            cells: HashSet::new(),
            points: 0,
        }
    }

    /// Adds one point (non-finite coordinates are skipped).
    pub fn add(&mut self, x: f64, y: f64) {
        if x.is_finite() && y.is_finite() {
            self.cells.insert((
                (x / self.cell_m).floor() as i64,
                (y / self.cell_m).floor() as i64,
            ));
            self.points += 1;
        }
    }

    /// Adds many points.
    pub fn extend(&mut self, plan: impl IntoIterator<Item = [f64; 2]>) {
        for [x, y] in plan {
            self.add(x, y);
        }
    }

    /// Points counted.
    pub fn points(&self) -> u64 {
        self.points
    }

    /// Occupied cells.
    pub fn cells(&self) -> usize {
        self.cells.len()
    }

    /// Points per m² of the occupied cells; 0 when empty.
    pub fn density(&self) -> f64 {
        if self.cells.is_empty() {
            0.0
        } else {
            self.points as f64 / (self.cells.len() as f64 * self.cell_m * self.cell_m)
        }
    }
}

/// How a merged step compares with the smallest height detectable where it
/// stands (`steps.csv`, `steps.geojson`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepDetectability {
    /// Foot density of the step's stretch and side (points per occupied
    /// m²; NaN when that side measured none).
    pub density_pts_m2: f64,
    /// Smallest step height detectable at that density (m; infinite when
    /// no density was measured).
    pub detectable_m: f64,
    /// The step's largest height is below `detectable_m`: the data cannot
    /// support it (a barrier by its measured height is demoted, see
    /// `docs/outputs.md`).
    pub below_detectable: bool,
    /// The step's own measurement passes the evidence rule
    /// ([`EvidenceRule`]): below the detectable height, it stays a barrier.
    pub well_supported: bool,
}

/// Whether an entrance candidate with a ramp, of the step's side and
/// stretch or a neighbour, comes within `reach` of the step's edge.
fn ramp_at(s: &crate::model::Step, results: &[crate::model::StretchResult], reach: f64) -> bool {
    results
        .iter()
        .filter(|r| r.stretch + 1 >= s.stretch && r.stretch <= s.stretch + 1)
        .flat_map(|r| r.entrances.candidates.iter())
        .any(|c| {
            c.side == s.side
                && c.ramp.is_some()
                && crate::stream::merge::segment_distance(s.edge, c.span) <= reach
        })
}

/// [`StepDetectability`] of each step, from the foot density of the
/// stretch and side that found it (`StretchResult::entrances.sides`);
/// `min_height_m`: the profile's smallest step.
pub fn step_detectability(
    steps: &[crate::model::Step],
    results: &[crate::model::StretchResult],
    det: &Detectability,
    min_height_m: f64,
) -> Vec<StepDetectability> {
    let by: std::collections::BTreeMap<(usize, bool), f64> = results
        .iter()
        .flat_map(|r| {
            r.entrances.sides.iter().map(move |f| {
                (
                    (r.stretch, f.side == crate::model::Side::Left),
                    f.density_pts_m2,
                )
            })
        })
        .collect();
    steps
        .iter()
        .map(|s| {
            let density = by
                .get(&(s.stretch, s.side == crate::model::Side::Left))
                .copied()
                .unwrap_or(f64::NAN);
            let detectable_m = det.min_detectable_m(density);
            StepDetectability {
                density_pts_m2: density,
                detectable_m,
                below_detectable: s.height_max_m < detectable_m,
                well_supported: det.evidence.holds(
                    &s.evidence,
                    ramp_at(s, results, det.evidence.ramp_search_m),
                    s.height_median_m,
                    min_height_m,
                ),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_calibration_loads_and_falls_with_density() {
        let d = Detectability::load_default().unwrap();
        let lo = d.min_detectable_m(d.point[0].density_pts_m2 / 4.0);
        let mid = d.min_detectable_m(d.point[0].density_pts_m2);
        let hi = d.min_detectable_m(1e9);
        assert!(lo > mid && mid >= hi, "{lo} {mid} {hi}");
        assert!((lo - 2.0 * mid).abs() < 1e-12, "1/sqrt extrapolation");
        assert_eq!(d.min_detectable_m(0.0), f64::INFINITY);
    }

    #[test]
    fn interpolates_in_log_density() {
        let text = "density_cell_m = 0.25\nnoise_m = 0.008\n[[point]]\ndensity_pts_m2 = 100.0\nmin_height_m = 0.04\n[[point]]\ndensity_pts_m2 = 10000.0\nmin_height_m = 0.02\n";
        let d = Detectability::from_toml(text, Path::new("t.toml")).unwrap();
        assert!((d.min_detectable_m(1000.0) - 0.03).abs() < 1e-12);
    }

    #[test]
    fn rejects_unordered_rows() {
        let text = "density_cell_m = 0.25\nnoise_m = 0.008\n[[point]]\ndensity_pts_m2 = 100.0\nmin_height_m = 0.04\n[[point]]\ndensity_pts_m2 = 50.0\nmin_height_m = 0.02\n";
        let e = Detectability::from_toml(text, Path::new("t.toml")).unwrap_err();
        assert!(
            e.to_string().contains("t.toml") && e.to_string().contains("increase"),
            "{e}"
        );
    }

    #[test]
    fn a_step_lower_than_its_density_can_show_is_flagged() {
        use crate::entrance::{SideFoot, StretchEntrances};
        use crate::model::{Side, Step, StretchResult};
        let d = Detectability::load_default().unwrap();
        // Stretch 0 right: 100 points/m² (about 48 mm detectable); stretch 1
        // right: 5,000 (10 mm); stretch 1 left: no foot measured.
        let foot = |side, density| SideFoot {
            side,
            density_pts_m2: density,
            facade_m: 10.0,
            facade_line: [[0.0, 0.0], [10.0, 0.0]],
        };
        let result = |stretch, sides| StretchResult {
            stretch,
            labels: Vec::new(),
            steps: Vec::new(),
            sides: Vec::new(),
            entrances: StretchEntrances {
                candidates: Vec::new(),
                sides,
            },
        };
        let results = vec![
            result(0, vec![foot(Side::Right, 100.0)]),
            result(1, vec![foot(Side::Right, 5000.0)]),
        ];
        let step = |stretch, side, h| Step {
            stretch,
            side,
            height_max_m: h,
            height_median_m: h,
            width_m: 1.0,
            edge: [[0.0; 3], [1.0, 0.0, 0.0]],
            ground_z: 0.0,
            point_ids: Vec::new(),
            barrier: true,
            evidence: Default::default(),
            door_width_m: None,
        };
        let steps = vec![
            step(0, Side::Right, 0.03),
            step(0, Side::Right, 0.065),
            step(1, Side::Right, 0.03),
            step(1, Side::Left, 0.03),
        ];
        let f = step_detectability(&steps, &results, &d, 0.015);
        let md0 = d.min_detectable_m(100.0);
        assert!(md0 > 0.04 && md0 < 0.06, "{md0}");
        assert_eq!(f[0].detectable_m, md0);
        assert!(f[0].below_detectable, "30 mm at 100 pts/m²: {f:?}");
        assert!(!f[1].below_detectable, "65 mm at 100 pts/m²: {f:?}");
        assert!(!f[2].below_detectable, "30 mm at 5,000 pts/m²: {f:?}");
        assert!((f[2].detectable_m - 0.010).abs() < 1e-9);
        // No density measured: nothing can be told, so nothing supports it.
        assert!(f[3].density_pts_m2.is_nan() && f[3].detectable_m.is_infinite());
        assert!(f[3].below_detectable);
    }

    #[test]
    fn a_well_supported_step_below_detectable_is_kept_a_weak_one_is_not() {
        use crate::entrance::{SideFoot, StretchEntrances};
        use crate::model::{Side, Step, StepEvidence, StretchResult};
        let d = Detectability::load_default().unwrap();
        let results = vec![StretchResult {
            stretch: 0,
            labels: Vec::new(),
            steps: Vec::new(),
            sides: Vec::new(),
            entrances: StretchEntrances {
                candidates: Vec::new(),
                sides: vec![SideFoot {
                    side: Side::Right,
                    density_pts_m2: 400.0,
                    facade_m: 10.0,
                    facade_line: [[0.0, 0.0], [10.0, 0.0]],
                }],
            },
        }];
        // A 15 mm step measured over 1.2 m: 6 bins, each ~1.5 mm standard
        // error, so each on its own 10 standard errors above zero.
        let strong = StepEvidence {
            bins: 6,
            wide_bins: 0,
            support_lower: 120,
            support_upper: 110,
            bin_se_m: 0.0015,
            height_se_m: 0.0006,
            strong_bins: 6,
            upper_slope: 0.01,
            lower_slope: -0.015,
            lower_rise_m: 0.001,
        };
        let step = |evidence| Step {
            stretch: 0,
            side: Side::Right,
            height_max_m: 0.015,
            height_median_m: 0.015,
            width_m: 1.2,
            edge: [[0.0; 3], [1.2, 0.0, 0.0]],
            ground_z: 0.0,
            point_ids: Vec::new(),
            barrier: true,
            evidence,
            door_width_m: None,
        };
        let steps = vec![
            step(strong),
            // The same height from 2 bins that stand out and 3 that do not.
            step(StepEvidence {
                bins: 5,
                strong_bins: 2,
                bin_se_m: 0.005,
                ..strong
            }),
            // A long chain of which only a few bins stand out.
            step(StepEvidence {
                bins: 30,
                strong_bins: 6,
                bin_se_m: 0.005,
                ..strong
            }),
            // A ramp's foot: a real offset under a surface sloping 9 %
            // (a ramp is found at it: see below, without one it is kept as
            // a step at a door whose threshold slopes the upper window).
            step(StepEvidence {
                upper_slope: -0.09,
                ..strong
            }),
            // A ramp's top: a level landing above a ramp sloping 9 %,
            // whose window's points lie 7 cm in front of the edge on
            // average: at the edge less than 15 mm is left.
            step(StepEvidence {
                lower_slope: -0.09,
                lower_rise_m: 0.0063,
                ..strong
            }),
            // The paper's detector measures no per-bin offsets.
            step(StepEvidence::default()),
        ];
        // The entrance stage found a ramp 0.5 m in front of the steps.
        let mut with_ramp = results.clone();
        with_ramp[0]
            .entrances
            .candidates
            .push(crate::entrance::Candidate {
                stretch: 0,
                side: Side::Right,
                span: [[0.2, -0.5, 0.0], [1.0, -0.5, 0.0]],
                outward: [0.0, -1.0],
                station_m: 0.6,
                opening: true,
                recess_m: Some(0.1),
                door_rise_m: Some(0.1),
                opening_bottom_m: None,
                ramp: Some(crate::entrance::Ramp {
                    slope_pct: 9.0,
                    length_m: 1.1,
                    rise_m: 0.1,
                }),
                ground_z: 0.0,
                density_pts_m2: 400.0,
                profile_points: Vec::new(),
            });
        assert!(d.min_detectable_m(400.0) > 0.02, "the case is below it");
        for (r, ramp_foot) in [(&results, true), (&with_ramp, false)] {
            let f = step_detectability(&steps, r, &d, 0.015);
            assert!(f.iter().all(|x| x.below_detectable), "{f:?}");
            let kept: Vec<bool> = f.iter().map(|x| x.well_supported).collect();
            assert_eq!(kept, [true, false, false, ramp_foot, false, false]);
        }
        // Without a ramp the upper surface may slope up to
        // max_upper_slope_without_ramp (a door's threshold), not beyond.
        let ev = d.evidence;
        assert!(ev.max_upper_slope_without_ramp > ev.max_level_slope);
        for (slope, kept) in [
            (0.15, true),
            (ev.max_upper_slope_without_ramp + 0.01, false),
        ] {
            let e = StepEvidence {
                upper_slope: -slope,
                ..strong
            };
            assert_eq!(
                ev.holds(&e, false, 0.015, 0.015),
                kept,
                "upper slope {slope}"
            );
            assert!(
                !ev.holds(&e, true, 0.015, 0.015),
                "upper slope {slope} at a ramp"
            );
        }
        // On the ramp's top a 25 mm offset leaves 18.7 mm at the edge: a
        // step stands on the ramp. Not when the lower surface falls
        // towards the edge (its mean then stands above the edge's foot),
        // nor under a profile whose smallest step is 20 mm.
        assert!(ev.ramp_top_at_edge);
        let top = StepEvidence {
            lower_slope: -0.09,
            lower_rise_m: 0.0063,
            ..strong
        };
        assert!(ev.holds(&top, true, 0.025, 0.015));
        assert!(!ev.holds(&top, true, 0.025, 0.020));
        assert!(!ev.holds(&top, true, 0.020, 0.015));
        let falling = StepEvidence {
            lower_slope: 0.09,
            lower_rise_m: 0.0,
            ..strong
        };
        assert!(!ev.holds(&falling, true, 0.025, 0.015));
        // A calibration without an [evidence] table keeps none.
        let old = "density_cell_m = 0.25\nnoise_m = 0.008\n[[point]]\ndensity_pts_m2 = 1041.0\nmin_height_m = 0.015\n";
        let old = Detectability::from_toml(old, Path::new("t.toml")).unwrap();
        assert!(!step_detectability(&steps, &results, &old, 0.015)[0].well_supported);
    }

    #[test]
    fn foot_density_counts_occupied_cells() {
        // 4 points in each of two 0.5 m cells, one cell empty between them.
        let pts: Vec<[f64; 2]> = (0..4)
            .flat_map(|k| {
                let d = 0.1 * k as f64;
                [[0.1 + d, 0.1], [1.1 + d, 0.1]]
            })
            .collect();
        assert!((foot_density(pts.clone(), 0.5) - 8.0 / 0.5).abs() < 1e-12);
        assert_eq!(foot_density(Vec::new(), 0.5), 0.0);
        // Point by point, with a non-finite point skipped: the same figure.
        let mut acc = FootDensity::new(0.5);
        for [x, y] in pts {
            acc.add(x, y);
        }
        acc.add(f64::NAN, 0.0);
        assert_eq!((acc.points(), acc.cells()), (8, 2));
        assert!((acc.density() - 16.0).abs() < 1e-12);
    }
}
