//! Trajectory segmentation: the scanner path cut into stretches (paper
//! section 3.1, SPEC "The pipeline" step 1).
//!
//! [`segment`] resamples the path at regular horizontal arc-length intervals
//! `l` into vectors V_i and gives each one a [`StretchFrame`] (`v` along the
//! street with its slope, `w` horizontal to the left, `u = v × w` up) and the
//! two vertical [`CuttingPlane`]s that bound its stretch S_i. A
//! [`StretchIndex`] built from the result tells, for any world point, which
//! stretch owns it and where it lies in that stretch's frame.
//!
//! This is a pure stage: plain data in, plain data out, no files, no threads.
//!
//! ```
//! use umbral::trajectory::{segment, PathSample, SegmentParams, Side, StretchIndex};
//!
//! // 120 m due east at 10 m/s, sampled at 100 Hz.
//! let path: Vec<PathSample> = (0..=1200)
//!     .map(|k| PathSample::timed(k as f64 * 0.01, k as f64 * 0.1, 0.0, 0.0))
//!     .collect();
//! let seg = segment(&path, &SegmentParams::default())?;
//! assert_eq!(seg.stretches().len(), 24); // 120 m / 5 m
//!
//! let index = StretchIndex::new(&seg);
//! let loc = index.locate(12.0, 3.0, 1.5).expect("on the street");
//! assert_eq!((loc.stretch, loc.side), (2, Side::Left)); // north is left
//! assert!((loc.along - 2.0).abs() < 1e-9 && (loc.up - 1.5).abs() < 1e-9);
//! # Ok::<(), umbral::trajectory::SegmentError>(())
//! ```
//!
//! # Decisions
//! - **Smoothing.** Raw samples are grouped into consecutive runs whose
//!   horizontal extent stays below `smoothing_m` (0.5 m by default) and each
//!   run is replaced by its mean. A vehicle standing still collapses into one
//!   vertex (no zero-length vectors, no NaN directions), GNSS jitter is
//!   averaged over the run, and 100–200 Hz paths shrink by two orders of
//!   magnitude before anything else is done. The first and last raw samples
//!   stay as end vertices, so the stretches cover the whole path; their own
//!   jitter moves an end node by a few cm (a fraction of a degree on the end
//!   vector's direction), where averaging them away would shorten the path by
//!   up to half a run.
//! - **Directions from chords.** `v` is the 3-D chord of the resampled vector
//!   (start node to end node), never a local tangent: on 5 m chords a few cm
//!   of noise tilt the frame by a fraction of a degree.
//! - **Remainder.** After the full vectors, a remainder of at least
//!   `min_remainder_m` becomes a last, shorter vector; a smaller one is
//!   merged into the last full vector (which then spans up to
//!   `l + min_remainder_m`). A path shorter than `l` is one vector.
//! - **Joint planes.** The plane between V_{i-1} and V_i goes through their
//!   common node with the horizontal normal `normalize(h_{i-1} + h_i)` (the
//!   bisector of the two plan directions). Both stretches evaluate the same
//!   stored plane with the same arithmetic, so there are no gaps and no
//!   overlaps: S_{i-1} takes the points strictly behind it, S_i the points on
//!   or ahead of it. The first and last planes are perpendicular to their
//!   vector. A joint that turns back by more than 170° is an error
//!   ([`SegmentError::Reverses`]): no plane can separate the two vectors.
//! - **Time.** `t_enter`/`t_exit` come from the raw samples: the earliest and
//!   latest time the scanner was between the stretch's planes, with plane
//!   crossings interpolated between consecutive samples.

#![deny(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing)]

use serde::{Deserialize, Serialize};
use std::sync::OnceLock;

mod index;

pub use crate::model::{Side, StretchFrame};
pub use index::{Location, Outside, OverlapTargets, StretchIndex};

/// One sample of the scanner path, in world coordinates (metres, the
/// cloud's projected CRS).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathSample {
    /// Acquisition time in the cloud's time base; `None` for a path without
    /// time (e.g. a street centreline from a GIS). Either every sample of a
    /// path has a time or none has.
    pub time: Option<f64>,
    /// World x (easting), metres.
    pub x: f64,
    /// World y (northing), metres.
    pub y: f64,
    /// World z (height), metres.
    pub z: f64,
}

impl PathSample {
    /// A sample with a time.
    pub fn timed(time: f64, x: f64, y: f64, z: f64) -> Self {
        PathSample {
            time: Some(time),
            x,
            y,
            z,
        }
    }

    /// A sample without time.
    pub fn untimed(x: f64, y: f64, z: f64) -> Self {
        PathSample {
            time: None,
            x,
            y,
            z,
        }
    }
}

/// Parameters of the segmentation: the `[segmentation]` section of
/// `config/default.toml`.
///
/// Defaults come from that file (compiled in), never from numbers in code.
/// A section may give only some keys; missing keys take the file's values,
/// unknown keys are an error.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SegmentParams {
    /// `l`: horizontal arc length of each vector V_i, metres.
    #[serde(default = "default_vector_length_m")]
    pub vector_length_m: f64,
    /// Horizontal extent of the runs of raw samples averaged into one vertex
    /// before resampling (removes stops and jitter), metres; in
    /// `(0, vector_length_m / 2]`.
    #[serde(default = "default_smoothing_m")]
    pub smoothing_m: f64,
    /// A final remainder shorter than this is merged into the last full
    /// vector instead of becoming its own, metres; `0` keeps every remainder.
    #[serde(default = "default_min_remainder_m")]
    pub min_remainder_m: f64,
    /// Points farther than this from the path, in plan, belong to no stretch,
    /// metres.
    #[serde(default = "default_max_distance_m")]
    pub max_distance_m: f64,
    /// Points this close to a cutting plane are also copied into the overlap
    /// buffer of the stretch beyond it, metres; in `[0, vector_length_m]`
    /// (the overlap reaches the neighbouring stretch only).
    #[serde(default = "default_overlap_m")]
    pub overlap_m: f64,
}

/// The compiled-in default configuration.
const DEFAULT_CONFIG: &str = include_str!("../config/default.toml");

fn default_config() -> &'static toml::Table {
    static TABLE: OnceLock<toml::Table> = OnceLock::new();
    TABLE.get_or_init(|| {
        DEFAULT_CONFIG
            .parse::<toml::Table>()
            .unwrap_or_else(|e| panic!("config/default.toml is not valid TOML: {e}"))
    })
}

/// The number `key` of the `[segmentation]` section of the default config.
/// Missing keys are a build defect (a test reads every one), hence a panic.
fn default_number(key: &str) -> f64 {
    let value = default_config()
        .get("segmentation")
        .and_then(|s| s.get(key));
    match value {
        Some(toml::Value::Float(f)) => *f,
        Some(toml::Value::Integer(i)) => *i as f64,
        _ => panic!("config/default.toml: [segmentation] lacks the number `{key}`"),
    }
}

fn default_vector_length_m() -> f64 {
    default_number("vector_length_m")
}
fn default_smoothing_m() -> f64 {
    default_number("smoothing_m")
}
fn default_min_remainder_m() -> f64 {
    default_number("min_remainder_m")
}
fn default_max_distance_m() -> f64 {
    default_number("max_distance_m")
}
fn default_overlap_m() -> f64 {
    default_number("overlap_m")
}

impl Default for SegmentParams {
    /// The `[segmentation]` section of `config/default.toml`.
    fn default() -> Self {
        SegmentParams {
            vector_length_m: default_vector_length_m(),
            smoothing_m: default_smoothing_m(),
            min_remainder_m: default_min_remainder_m(),
            max_distance_m: default_max_distance_m(),
            overlap_m: default_overlap_m(),
        }
    }
}

impl SegmentParams {
    /// Checks that every parameter is usable.
    pub fn validate(&self) -> Result<(), SegmentError> {
        let bad = |what: String| Err(SegmentError::BadParams(what));
        let l = self.vector_length_m;
        if !(l.is_finite() && l > 0.0) {
            return bad(format!("vector_length_m must be positive, got {l}"));
        }
        if l < 0.5 {
            // Shorter than half a door: a stretch must hold enough of the
            // façade for its plane and ground fits, and a street cut that
            // finely makes millions of stretches.
            return bad(format!(
                "vector_length_m must be at least 0.5 m (the paper uses 5 m), got {l}"
            ));
        }
        let d = self.smoothing_m;
        if !(d.is_finite() && d > 0.0 && d <= l / 2.0) {
            return bad(format!(
                "smoothing_m must be positive and at most vector_length_m / 2 ({}), got {d}",
                l / 2.0
            ));
        }
        let r = self.min_remainder_m;
        if !(r.is_finite() && r >= 0.0) {
            return bad(format!("min_remainder_m must be zero or positive, got {r}"));
        }
        let m = self.max_distance_m;
        if !(m.is_finite() && m > 0.0) {
            return bad(format!("max_distance_m must be positive, got {m}"));
        }
        let o = self.overlap_m;
        if !(o.is_finite() && o >= 0.0 && o <= l) {
            // The overlap reaches the neighbouring stretch only.
            return bad(format!(
                "overlap_m must be between 0 and vector_length_m ({l}), got {o}"
            ));
        }
        Ok(())
    }
}

/// Why a path or a parameter set cannot be segmented. The I/O layer adds
/// the file name when it turns this into a crate error.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SegmentError {
    /// A parameter is out of range; the text says which and why.
    #[error("segmentation parameters: {0}")]
    BadParams(String),
    /// Fewer than two path samples.
    #[error("the trajectory has {0} sample(s); at least 2 are needed")]
    TooFewSamples(usize),
    /// A coordinate or a time is NaN or infinite.
    #[error("trajectory sample {index} has a non-finite coordinate or time")]
    NonFinite {
        /// 0-based index of the sample.
        index: usize,
    },
    /// Some samples have a time and others do not.
    #[error("trajectory sample {index} has a time but sample 0 has none, or the reverse")]
    MixedTime {
        /// 0-based index of the first sample that differs from sample 0.
        index: usize,
    },
    /// Times decrease: the samples are not in acquisition order.
    #[error("trajectory time goes backwards at sample {index} ({previous} then {time}); samples must be in acquisition order")]
    TimeBackwards {
        /// 0-based index of the sample whose time is smaller.
        index: usize,
        /// Time of the sample before it.
        previous: f64,
        /// Its time.
        time: f64,
    },
    /// All samples lie (horizontally) at one place: the smoothed path, whose
    /// length is given, is shorter than a millimetre.
    #[error("the trajectory has no horizontal extent (smoothed length {0} m)")]
    NoExtent(f64),
    /// The smoothed path is longer than the Earth's circumference (or its
    /// length overflows): the coordinates cannot be metres of a projected
    /// CRS.
    #[error("the trajectory is {0:.3e} m long, longer than the Earth's circumference: its coordinates are not metres of a projected CRS, or some are wrong")]
    TooLong(f64),
    /// The path cut into vectors of `vector_length_m` makes more stretches
    /// than memory can hold.
    #[error("the trajectory of {length_m:.0} m cut into vectors of {vector_length_m} m makes {stretches:.3e} stretches, more than memory can hold")]
    TooManyStretches {
        /// Smoothed path length, metres.
        length_m: f64,
        /// The vector length it is cut into, metres.
        vector_length_m: f64,
        /// Stretches it would make.
        stretches: f64,
    },
    /// The path turns back on itself (a reversing manoeuvre).
    #[error("the trajectory turns back on itself by {turn_deg:.0}° at station {station_m:.1} m; split it there")]
    Reverses {
        /// Arc length along the path of the joint, metres.
        station_m: f64,
        /// Turn between the two vectors, degrees.
        turn_deg: f64,
    },
}

/// A vertical plane perpendicular to the path, bounding stretches.
///
/// Plane `j` separates stretch `j - 1` (behind it) from stretch `j` (on or
/// ahead of it).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CuttingPlane {
    /// The node the plane goes through (world, metres).
    pub point: [f64; 3],
    /// Horizontal unit normal `[nx, ny]`, pointing in the direction of
    /// travel.
    pub normal: [f64; 2],
    /// Horizontal arc length along the path at `point`, metres.
    pub station: f64,
}

impl CuttingPlane {
    /// Signed horizontal distance of `(x, y)` from the plane: positive ahead
    /// of it (in the direction of travel), negative behind.
    #[inline]
    pub fn signed_distance(&self, x: f64, y: f64) -> f64 {
        (x - self.point[0]) * self.normal[0] + (y - self.point[1]) * self.normal[1]
    }
}

/// The path cut into stretches: frames, cutting planes and the parameters
/// used.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Segmentation {
    stretches: Vec<StretchFrame>,
    planes: Vec<CuttingPlane>,
    length_m: f64,
    has_time: bool,
    params: SegmentParams,
}

impl Segmentation {
    /// The stretches, in travel order (at least one).
    pub fn stretches(&self) -> &[StretchFrame] {
        &self.stretches
    }

    /// The cutting planes, one more than the stretches: plane `i` starts
    /// stretch `i`, plane `i + 1` ends it.
    pub fn planes(&self) -> &[CuttingPlane] {
        &self.planes
    }

    /// Horizontal arc length of the (smoothed) path, metres.
    pub fn length_m(&self) -> f64 {
        self.length_m
    }

    /// True when the path had times (so every frame has `t_enter`/`t_exit`).
    pub fn has_time(&self) -> bool {
        self.has_time
    }

    /// The parameters the segmentation was made with.
    pub fn params(&self) -> &SegmentParams {
        &self.params
    }
}

/// Largest turn between consecutive vectors that still gets a joint plane:
/// beyond it the bisector normal is too short to separate the two vectors.
const MAX_TURN_DEG: f64 = 170.0;

/// The Earth's equatorial circumference, metres: no street is longer, so a
/// longer path has coordinates that are not projected metres.
const EARTH_CIRCUMFERENCE_M: f64 = 40_075_017.0;

/// Cuts `path` (samples in acquisition order) into stretches.
///
/// See the module docs for how stops, jitter, the remainder and joints are
/// handled.
pub fn segment(path: &[PathSample], params: &SegmentParams) -> Result<Segmentation, SegmentError> {
    params.validate()?;
    let has_time = check_path(path)?;
    let verts = smooth(path, params.smoothing_m);
    let mut stations = Vec::with_capacity(verts.len());
    let mut s = 0.0;
    let mut previous: Option<[f64; 3]> = None;
    for p in &verts {
        if let Some(q) = previous {
            s += hdist(*p, q);
        }
        stations.push(s);
        previous = Some(*p);
    }
    let length_m = s;
    // Below a millimetre there is no direction to speak of.
    if length_m <= 1e-3 {
        return Err(SegmentError::NoExtent(length_m));
    }
    // Finite coordinates far apart can still overflow the length.
    if !length_m.is_finite() || length_m > EARTH_CIRCUMFERENCE_M {
        return Err(SegmentError::TooLong(length_m));
    }

    let too_many = || SegmentError::TooManyStretches {
        length_m,
        vector_length_m: params.vector_length_m,
        stretches: length_m / params.vector_length_m,
    };
    let node_st = node_stations(length_m, params.vector_length_m, params.min_remainder_m)
        .ok_or_else(too_many)?;
    let nodes = interpolate(&verts, &stations, &node_st);
    if nodes.len() != node_st.len() {
        // Only when `verts` is empty, which a path of two samples or more
        // never gives.
        return Err(SegmentError::NoExtent(length_m));
    }

    let n = node_st.len().saturating_sub(1);
    // Reserved fallibly: an absurd count is an error, not an abort.
    let mut stretches: Vec<StretchFrame> = Vec::new();
    let mut plan_dirs: Vec<[f64; 2]> = Vec::new();
    let mut planes: Vec<CuttingPlane> = Vec::new();
    stretches
        .try_reserve_exact(n)
        .and_then(|_| plan_dirs.try_reserve_exact(n))
        .and_then(|_| planes.try_reserve_exact(n + 1))
        .map_err(|_| too_many())?;
    let vectors = nodes.iter().zip(nodes.iter().skip(1));
    let spans = node_st.iter().zip(node_st.iter().skip(1));
    for (i, ((&o, &e), (&station_start, &station_end))) in vectors.zip(spans).enumerate() {
        let d = sub(e, o);
        let hl = d[0].hypot(d[1]);
        if hl <= 1e-6 * params.vector_length_m {
            return Err(SegmentError::Reverses {
                station_m: station_start,
                turn_deg: 180.0,
            });
        }
        let v = scale(d, 1.0 / norm(d));
        let h = [d[0] / hl, d[1] / hl];
        let w = [-h[1], h[0], 0.0];
        let u = cross(v, w);
        plan_dirs.push(h);
        stretches.push(StretchFrame {
            index: i,
            origin: o,
            end: e,
            v,
            w,
            u,
            station_start,
            station_end,
            t_enter: None,
            t_exit: None,
        });
    }

    let cos_max_turn = MAX_TURN_DEG.to_radians().cos();
    for (j, (&point, &station)) in nodes.iter().zip(&node_st).enumerate() {
        // Plane j joins vector j - 1 (behind) and vector j (ahead); the
        // first and the last plane have one of them only.
        let behind = j.checked_sub(1).and_then(|i| plan_dirs.get(i));
        let normal = match (behind, plan_dirs.get(j)) {
            (Some(&a), Some(&b)) => {
                let c = a[0] * b[0] + a[1] * b[1];
                if c < cos_max_turn {
                    return Err(SegmentError::Reverses {
                        station_m: station,
                        turn_deg: c.clamp(-1.0, 1.0).acos().to_degrees(),
                    });
                }
                let m = [a[0] + b[0], a[1] + b[1]];
                let ml = m[0].hypot(m[1]);
                [m[0] / ml, m[1] / ml]
            }
            (Some(&a), None) | (None, Some(&a)) => a,
            // No vector at all: node_stations gives two nodes or more.
            (None, None) => return Err(SegmentError::NoExtent(length_m)),
        };
        planes.push(CuttingPlane {
            point,
            normal,
            station,
        });
    }

    if has_time {
        assign_times(path, &planes, &mut stretches);
    }

    Ok(Segmentation {
        stretches,
        planes,
        length_m,
        has_time,
        params: params.clone(),
    })
}

/// Validates the raw path; returns whether it has times.
fn check_path(path: &[PathSample]) -> Result<bool, SegmentError> {
    let (Some(first), true) = (path.first(), path.len() >= 2) else {
        return Err(SegmentError::TooFewSamples(path.len()));
    };
    let has_time = first.time.is_some();
    let mut previous: Option<f64> = None;
    for (index, p) in path.iter().enumerate() {
        if !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite()) {
            return Err(SegmentError::NonFinite { index });
        }
        if p.time.is_some() != has_time {
            return Err(SegmentError::MixedTime { index });
        }
        if let Some(time) = p.time {
            if !time.is_finite() {
                return Err(SegmentError::NonFinite { index });
            }
            if let Some(previous) = previous {
                if time < previous {
                    return Err(SegmentError::TimeBackwards {
                        index,
                        previous,
                        time,
                    });
                }
            }
            previous = Some(time);
        }
    }
    Ok(has_time)
}

/// Replaces each run of consecutive samples that stays within `d` (in plan)
/// of the run's first sample by the run's mean, between the first and the
/// last raw sample as end vertices.
/// Empty for an empty path.
fn smooth(path: &[PathSample], d: f64) -> Vec<[f64; 3]> {
    let xyz = |p: &PathSample| [p.x, p.y, p.z];
    let (Some(first), Some(last)) = (path.first(), path.last()) else {
        return Vec::new();
    };
    let mut means = Vec::with_capacity(path.len() / 4 + 1);
    let mut run_start = 0usize;
    let mut anchor = xyz(first);
    for (k, p) in path.iter().enumerate() {
        let q = xyz(p);
        if k > run_start && hdist(q, anchor) >= d {
            means.extend(path.get(run_start..k).and_then(run_mean));
            run_start = k;
            anchor = q;
        }
    }
    means.extend(path.get(run_start..).and_then(run_mean));

    let mut verts: Vec<[f64; 3]> = Vec::with_capacity(means.len() + 2);
    let mut push = |p: [f64; 3]| {
        // Coincident vertices would only make zero-length polyline segments.
        if verts.last().is_none_or(|q| hdist(*q, p) > 0.0) {
            verts.push(p);
        }
    };
    push(xyz(first));
    for m in &means {
        push(*m);
    }
    push(xyz(last));
    verts
}

/// Mean position of a run of samples, summed relative to its first sample
/// so large world coordinates keep their centimetres; None for no sample.
fn run_mean(run: &[PathSample]) -> Option<[f64; 3]> {
    let first = run.first()?;
    let a = [first.x, first.y, first.z];
    let mut s = [0.0; 3];
    for p in run {
        s[0] += p.x - a[0];
        s[1] += p.y - a[1];
        s[2] += p.z - a[2];
    }
    let k = 1.0 / run.len() as f64;
    Some([a[0] + s[0] * k, a[1] + s[1] * k, a[2] + s[2] * k])
}

/// Stations of the nodes: `0, l, 2l, ...` and `length` last, with the
/// remainder rule of the module docs. None when there would be more
/// stations than memory can hold.
fn node_stations(length: f64, l: f64, min_remainder: f64) -> Option<Vec<f64>> {
    // Tolerance so that a 100 m path gives 20 vectors of 5 m, not 20 and a
    // 1e-13 m one.
    let tol = 1e-9 * length.max(1.0);
    let vectors = ((length + tol) / l).floor();
    // Beyond this the count does not fit a usize.
    if vectors.is_nan() || vectors >= (usize::MAX / 2) as f64 {
        return None;
    }
    let full = vectors as usize;
    let remainder = length - full as f64 * l;
    let n = if full == 0 {
        1
    } else if remainder <= tol || remainder < min_remainder {
        full
    } else {
        full + 1
    };
    let mut st: Vec<f64> = Vec::new();
    // Fails (rather than aborting the process) on a count no memory holds.
    st.try_reserve_exact(n + 1).ok()?;
    st.extend((0..n).map(|k| k as f64 * l));
    st.push(length);
    Some(st)
}

/// Points of the polyline `verts` (with cumulative horizontal `stations`)
/// at the increasing stations `at`; z is linear in horizontal arc length.
/// Empty when `verts` is empty or `stations` is not as long as `verts`.
fn interpolate(verts: &[[f64; 3]], stations: &[f64], at: &[f64]) -> Vec<[f64; 3]> {
    let (Some(&v_last), Some(&s_last), true) =
        (verts.last(), stations.last(), verts.len() == stations.len())
    else {
        return Vec::new();
    };
    let last = verts.len() - 1;
    let mut seg = 0usize;
    at.iter()
        .map(|&s| {
            if s >= s_last {
                return v_last;
            }
            while seg + 1 < last && stations.get(seg + 1).is_some_and(|&x| x <= s) {
                seg += 1;
            }
            // seg + 1 <= last here (s < s_last rules out a 1-vertex line).
            let (Some(&s0), Some(&s1), Some(&a), Some(&b)) = (
                stations.get(seg),
                stations.get(seg + 1),
                verts.get(seg),
                verts.get(seg + 1),
            ) else {
                return v_last;
            };
            let t = if s1 > s0 {
                ((s - s0) / (s1 - s0)).clamp(0.0, 1.0)
            } else {
                0.0
            };
            [
                a[0] + t * (b[0] - a[0]),
                a[1] + t * (b[1] - a[1]),
                a[2] + t * (b[2] - a[2]),
            ]
        })
        .collect()
}

/// Fills `t_enter`/`t_exit` from the raw samples: each sample is placed
/// between two planes by walking from the previous sample's slot (samples
/// are in order and within centimetres of the path), and every plane crossed
/// between two samples contributes its interpolated crossing time to the
/// stretches on both sides.
fn assign_times(path: &[PathSample], planes: &[CuttingPlane], stretches: &mut [StretchFrame]) {
    let n = stretches.len();
    // Slot k in -1..=n: -1 before plane 0, k in 0..n stretch k, n after
    // plane n. "Ahead of plane j" matches the index: on or ahead, except the
    // last plane, which the last stretch includes.
    // Planes are one more than the stretches: j is always in range.
    let ahead = |j: usize, x: f64, y: f64| {
        planes.get(j).is_some_and(|pl| {
            let f = pl.signed_distance(x, y);
            if j == n {
                f > 0.0
            } else {
                f >= 0.0
            }
        })
    };
    // Earliest and latest time seen in each stretch.
    let mut span = vec![(f64::INFINITY, f64::NEG_INFINITY); n];
    let mut seen = |k: isize, t: f64| {
        if let Some((t_min, t_max)) = usize::try_from(k).ok().and_then(|k| span.get_mut(k)) {
            *t_min = t_min.min(t);
            *t_max = t_max.max(t);
        }
    };
    let mut slot: isize = 0;
    let mut prev: Option<(f64, f64, f64, isize)> = None;
    for p in path {
        let t = p.time.unwrap_or(0.0);
        while slot < n as isize && ahead((slot + 1) as usize, p.x, p.y) {
            slot += 1;
        }
        while slot >= 0 && !ahead(slot as usize, p.x, p.y) {
            slot -= 1;
        }
        if let Some((px, py, pt, pslot)) = prev {
            let (lo, hi) = (pslot.min(slot), pslot.max(slot));
            for j in (lo + 1)..=hi {
                // lo + 1 >= 0 and hi <= n: a plane of the path.
                let Some(pl) = usize::try_from(j).ok().and_then(|j| planes.get(j)) else {
                    continue;
                };
                let (fa, fb) = (pl.signed_distance(px, py), pl.signed_distance(p.x, p.y));
                let frac = if fa != fb {
                    (fa / (fa - fb)).clamp(0.0, 1.0)
                } else {
                    0.5
                };
                let tc = pt + frac * (t - pt);
                seen(j - 1, tc);
                seen(j, tc);
            }
        }
        seen(slot, t);
        prev = Some((p.x, p.y, t, slot));
    }
    for (s, &(t_min, t_max)) in stretches.iter_mut().zip(&span) {
        if t_min <= t_max {
            s.t_enter = Some(t_min);
            s.t_exit = Some(t_max);
        }
    }
}

#[inline]
fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[inline]
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline]
fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

#[inline]
fn scale(a: [f64; 3], k: f64) -> [f64; 3] {
    [a[0] * k, a[1] * k, a[2] * k]
}

#[inline]
fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}

#[inline]
fn hdist(a: [f64; 3], b: [f64; 3]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(n: usize, step: f64) -> Vec<PathSample> {
        (0..n)
            .map(|k| PathSample::timed(k as f64 * 0.01, k as f64 * step, 0.0, 0.0))
            .collect()
    }

    #[test]
    fn defaults_come_from_the_config_file() {
        let table: toml::Table = DEFAULT_CONFIG.parse().unwrap();
        let strict: SegmentParams = table["segmentation"].clone().try_into().unwrap();
        assert_eq!(strict, SegmentParams::default());
        assert_eq!(SegmentParams::default().vector_length_m, 5.0);
        SegmentParams::default().validate().unwrap();
    }

    #[test]
    fn partial_sections_fill_in_and_unknown_keys_fail() {
        let p: SegmentParams = toml::from_str("vector_length_m = 10").unwrap();
        assert_eq!(p.vector_length_m, 10.0);
        assert_eq!(p.overlap_m, SegmentParams::default().overlap_m);
        let e = toml::from_str::<SegmentParams>("vector_lenght_m = 10.0").unwrap_err();
        assert!(e.to_string().contains("vector_lenght_m"), "{e}");
    }

    #[test]
    fn bad_params_are_refused() {
        let base = SegmentParams::default();
        for p in [
            SegmentParams {
                vector_length_m: 0.0,
                ..base.clone()
            },
            SegmentParams {
                vector_length_m: 0.3,
                smoothing_m: 0.1,
                ..base.clone()
            },
            SegmentParams {
                smoothing_m: 3.0,
                ..base.clone()
            },
            SegmentParams {
                max_distance_m: f64::NAN,
                ..base.clone()
            },
            SegmentParams {
                overlap_m: -1.0,
                ..base.clone()
            },
            SegmentParams {
                overlap_m: 6.0,
                ..base.clone()
            },
            SegmentParams {
                min_remainder_m: -0.1,
                ..base.clone()
            },
        ] {
            assert!(matches!(
                segment(&line(100, 0.1), &p),
                Err(SegmentError::BadParams(_))
            ));
        }
    }

    #[test]
    fn node_stations_follow_the_remainder_rule() {
        assert_eq!(node_stations(10.0, 5.0, 1.0).unwrap(), vec![0.0, 5.0, 10.0]);
        assert_eq!(
            node_stations(12.0, 5.0, 1.0).unwrap(),
            vec![0.0, 5.0, 10.0, 12.0]
        );
        assert_eq!(node_stations(10.5, 5.0, 1.0).unwrap(), vec![0.0, 5.0, 10.5]);
        assert_eq!(
            node_stations(10.5, 5.0, 0.0).unwrap(),
            vec![0.0, 5.0, 10.0, 10.5]
        );
        assert_eq!(node_stations(3.0, 5.0, 1.0).unwrap(), vec![0.0, 3.0]);
        assert_eq!(node_stations(0.5, 5.0, 1.0).unwrap(), vec![0.0, 0.5]);
        // Floating-point noise is not a remainder.
        assert_eq!(node_stations(15.000000000001, 5.0, 0.0).unwrap().len(), 4);
    }

    #[test]
    fn smoothing_collapses_stops_and_keeps_the_ends() {
        let mut path = Vec::new();
        for k in 0..50 {
            path.push(PathSample::untimed(k as f64 * 0.1, 0.0, 0.0));
        }
        for _ in 0..500 {
            path.push(PathSample::untimed(5.0, 0.0, 0.0));
        }
        for k in 1..50 {
            path.push(PathSample::untimed(5.0 + k as f64 * 0.1, 0.0, 0.0));
        }
        let v = smooth(&path, 0.5);
        assert_eq!(v.first().unwrap()[0], 0.0);
        assert_eq!(v.last().unwrap()[0], path.last().unwrap().x);
        for pair in v.windows(2) {
            let d = pair[1][0] - pair[0][0];
            // Two run means are at most two run extents apart.
            assert!(d > 0.0 && d <= 1.0 + 1e-9, "{d}");
        }
        assert!(v.len() < 30);
    }

    #[test]
    fn path_errors() {
        let p = SegmentParams::default();
        assert_eq!(
            segment(&line(1, 1.0), &p),
            Err(SegmentError::TooFewSamples(1))
        );
        let mut nan = line(100, 0.1);
        nan[7].y = f64::NAN;
        assert_eq!(segment(&nan, &p), Err(SegmentError::NonFinite { index: 7 }));
        let mut mixed = line(100, 0.1);
        mixed[3].time = None;
        assert_eq!(
            segment(&mixed, &p),
            Err(SegmentError::MixedTime { index: 3 })
        );
        let mut back = line(100, 0.1);
        back[9].time = Some(0.0);
        assert!(matches!(
            segment(&back, &p),
            Err(SegmentError::TimeBackwards { index: 9, .. })
        ));
        let still: Vec<_> = (0..100)
            .map(|k| PathSample::timed(k as f64, 3.0, 4.0, 5.0))
            .collect();
        assert!(matches!(
            segment(&still, &p),
            Err(SegmentError::NoExtent(_))
        ));
        // Out 20 m and straight back: the joint turns by 180°.
        let mut there_and_back = line(200, 0.1);
        there_and_back
            .extend((1..200).map(|k| {
                PathSample::timed(2.0 + k as f64 * 0.01, 19.9 - k as f64 * 0.1, 0.0, 0.0)
            }));
        assert!(matches!(
            segment(&there_and_back, &p),
            Err(SegmentError::Reverses { .. })
        ));
    }

    #[test]
    fn degenerate_paths_are_errors() {
        let p = SegmentParams::default();
        assert_eq!(segment(&[], &p), Err(SegmentError::TooFewSamples(0)));
        // Two samples at one place, with or without time.
        let twice = [PathSample::untimed(1.0, 2.0, 3.0); 2];
        assert!(matches!(segment(&twice, &p), Err(SegmentError::NoExtent(l)) if l == 0.0));
        // Duplicates of two places 0.4 mm apart, alternating: the smoothing
        // makes one run of them, and the path is shorter than a millimetre.
        let jitter: Vec<_> = (0..40)
            .map(|k| PathSample::timed(k as f64, 0.0004 * (k % 2) as f64, 0.0, 0.0))
            .collect();
        assert!(matches!(
            segment(&jitter, &p),
            Err(SegmentError::NoExtent(_))
        ));
        // Far apart finite coordinates: longer than the Earth, or an
        // infinite length.
        for (a, b) in [(0.0, 5.0e7), (-1.0e308, 1.0e308), (0.0, f64::MAX)] {
            let far = [
                PathSample::timed(0.0, a, 0.0, 0.0),
                PathSample::timed(1.0, b, 0.0, 0.0),
            ];
            let e = segment(&far, &p).unwrap_err();
            assert!(matches!(e, SegmentError::TooLong(_)), "{a} {b}: {e:?}");
            assert!(
                e.to_string()
                    .contains("longer than the Earth's circumference"),
                "{e}"
            );
        }
        // A tiny vector length (it would make more stretches than memory
        // holds) is refused by the parameter check, before anything is
        // allocated.
        let tiny = SegmentParams {
            vector_length_m: 1e-300,
            smoothing_m: 1e-301,
            min_remainder_m: 0.0,
            max_distance_m: 1.0,
            overlap_m: 0.0,
        };
        let e = segment(&line(100, 0.1), &tiny).unwrap_err();
        assert!(matches!(e, SegmentError::BadParams(_)), "{e:?}");
        assert!(e.to_string().contains("at least 0.5 m"), "{e}");
        let half = SegmentParams {
            vector_length_m: 0.5,
            smoothing_m: 0.25,
            ..tiny.clone()
        };
        assert_eq!(half.validate(), Ok(()));
        // Below the parameter check, the station count itself is bounded.
        assert!(node_stations(1.0, 1e-300, 0.0).is_none());
        // Just a path with two samples works.
        let two = [
            PathSample::untimed(0.0, 0.0, 0.0),
            PathSample::untimed(12.0, 0.0, 0.0),
        ];
        let seg = segment(&two, &p).unwrap();
        assert_eq!(seg.stretches().len(), seg.planes().len() - 1);
        assert!(!seg.stretches().is_empty());
    }

    /// Small random paths from a few awkward values (duplicates, huge,
    /// subnormal, negative zero), with and without time: segmenting one and
    /// indexing and querying its stretches returns an answer and never
    /// panics.
    #[test]
    fn awkward_small_paths_never_panic() {
        const VALUES: [f64; 10] = [0.0, -0.0, 5e-324, 1e-3, 0.5, 5.0, 7.5, 40.0, 1e154, -1e300];
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        let p = SegmentParams::default();
        let (mut ok, mut refused) = (0, 0);
        for round in 0..3000 {
            let n = (next() % 9) as usize;
            let timed = round % 3 != 0;
            let mut t = 0.0;
            let path: Vec<_> = (0..n)
                .map(|_| {
                    let mut v = || VALUES[(next() % VALUES.len() as u64) as usize];
                    let (x, y, z) = (v(), v(), v());
                    t += (next() % 3) as f64 * 0.5;
                    if timed {
                        PathSample::timed(t, x, y, z)
                    } else {
                        PathSample::untimed(x, y, z)
                    }
                })
                .collect();
            match segment(&path, &p) {
                Ok(seg) => {
                    ok += 1;
                    assert_eq!(seg.planes().len(), seg.stretches().len() + 1);
                    let index = StretchIndex::new(&seg);
                    for s in &path {
                        let _ = index.try_locate(s.x, s.y, s.z);
                        let _ = index.try_locate_near(round, s.x + 0.3, s.y - 0.2, s.z);
                    }
                    let _ = index.try_locate(f64::NAN, 0.0, 0.0);
                }
                Err(_) => refused += 1,
            }
        }
        // The mix exercises both sides.
        assert!(
            ok > 100 && refused > 100,
            "{ok} accepted, {refused} refused"
        );
    }

    #[test]
    fn frame_round_trip() {
        let path: Vec<_> = (0..300)
            .map(|k| {
                let s = k as f64 * 0.1;
                PathSample::untimed(500_000.0 + s * 0.6, 4_600_000.0 + s * 0.8, 10.0 + 0.05 * s)
            })
            .collect();
        let seg = segment(&path, &SegmentParams::default()).unwrap();
        let f = &seg.stretches()[2];
        let p = [500_010.0, 4_600_015.0, 12.0];
        let back = f.to_world(f.to_local(p));
        for k in 0..3 {
            assert!((back[k] - p[k]).abs() < 1e-8);
        }
    }
}
