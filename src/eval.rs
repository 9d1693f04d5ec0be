//! `umbral evaluate`: per-point precision, recall and F1 of barrier step
//! points (paper eq. 3–5, Table 3), and entrance-level scores against the
//! simulator's `truth.json`.
//!
//! **Matching points.** A diagnosis writes only some points (the ROI by
//! default) and not necessarily in input order, so points are matched by
//! key: GPS time (exact bits) and x, y, z rounded to the millimetre (both
//! files store coordinates at 1 mm or finer). A reference without GPS time
//! (PLY, XYZ text: no finite time in its first chunk of points) is matched
//! by x, y, z alone; points at one position are then matched by count, in
//! file order. A reference point with no match in the prediction is
//! predicted negative. Any numeric field of the reference can be the
//! label (`--label-field label --positive 1402` scores Oakland 3-D's
//! stairs). Predicted positives are
//! the prediction's points with `umbral_label` = 5; reference positives are
//! the points whose `--label-field` value is one of `--positive` (default:
//! `umbral_truth` = 5, riser) and, when a `truth.json` is used, whose
//! `umbral_entrance` names an entrance with `paper_barrier` true (risers of
//! level, too-low or too-narrow entrances are not barrier points).
//! TP = predicted positives matched to a reference positive; FP = the other
//! predicted positives (also those matching no reference point); FN =
//! reference positives not predicted.
//!
//! **Entrances.** A barrier step of `steps.csv` matches a true barrier
//! entrance when the plan distance from its edge segment to the entrance's
//! centre is at most the reach of its footprint (the hypotenuse of half its
//! width and its protrusion in front of the façade: the lowest riser of a
//! deep stair stands that far out) plus 0.5 m. Entrance TP:
//! barrier entrances matched by some step; FN: the others; FP: steps that
//! match no barrier entrance. The height error of a matched entrance is the
//! step's median height minus the true first riser (the mean of its
//! smallest and largest height along the width). Beside these, the same
//! counts restricted to *visible* barrier entrances: those whose first
//! riser the scan reached over at least `min_visible_riser_m`
//! (`config/evaluate.toml`) of its width.

use crate::cli::EvaluateArgs;
use crate::error::{Error, Result};
use crate::io::las_labelled::LABEL_FIELD;
use crate::io::open_cloud;
use crate::model::{label, PointColumns};
use serde::Serialize;
use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};

/// Extra margin around an entrance's span for a step to match it, metres.
pub const ENTRANCE_MATCH_M: f64 = 0.5;

/// How far (plan distance from the entrance's centre, at the façade) a
/// detected step may lie to match an entrance: the farthest point of its
/// footprint (half its width along the façade, its protrusion in front of
/// it: the lowest riser of a deep stair) plus `ENTRANCE_MATCH_M`.
pub fn match_reach(e: &serde_json::Value) -> f64 {
    let num = |k: &str| e.get(k).and_then(|v| v.as_f64()).unwrap_or(0.0);
    (num("width") / 2.0).hypot(num("protrusion").max(0.0)) + ENTRANCE_MATCH_M
}

/// `config/evaluate.toml`, compiled in.
pub const DEFAULT_TOML: &str = include_str!("../config/evaluate.toml");

/// Settings of the entrance scores (`config/evaluate.toml`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvaluateConfig {
    /// Smallest seen length of a barrier entrance's first riser (width x
    /// `riser_visible_fraction`) for it to count as visible, metres.
    pub min_visible_riser_m: f64,
}

impl EvaluateConfig {
    /// The compiled-in defaults.
    pub fn load_default() -> Result<Self> {
        let origin = Path::new("config/evaluate.toml");
        let c: Self = toml::from_str(DEFAULT_TOML).map_err(|e| {
            Error::bad_input(
                origin,
                format!(
                    "invalid configuration: {}",
                    crate::config::toml_problem(&e, DEFAULT_TOML)
                ),
            )
        })?;
        if !(c.min_visible_riser_m.is_finite() && c.min_visible_riser_m >= 0.0) {
            return Err(Error::bad_input(
                origin,
                format!(
                    "min_visible_riser_m must be a finite length >= 0, not {}",
                    c.min_visible_riser_m
                ),
            ));
        }
        Ok(c)
    }
}

/// Whether a truth entrance's first riser was seen over at least
/// `min_visible_riser_m` (width x `riser_visible_fraction`; an entrance
/// without that field counts as visible).
pub fn riser_visible(e: &serde_json::Value, cfg: &EvaluateConfig) -> bool {
    let width = e.get("width").and_then(|v| v.as_f64()).unwrap_or(0.0);
    match e.get("riser_visible_fraction").and_then(|v| v.as_f64()) {
        Some(f) => f * width >= cfg.min_visible_riser_m,
        None => true,
    }
}

/// Per-point scores.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct PointScores {
    /// True positives.
    pub tp: u64,
    /// False positives.
    pub fp: u64,
    /// False negatives.
    pub fn_: u64,
    /// TP / (TP + FP).
    pub precision: f64,
    /// TP / (TP + FN).
    pub recall: f64,
    /// Harmonic mean of precision and recall.
    pub f1: f64,
    /// Reference points read.
    pub reference_points: u64,
    /// Prediction points read.
    pub prediction_points: u64,
    /// Predicted positives that match no reference point.
    pub unmatched_predicted_positives: u64,
    /// Reference positives found among the prediction's points (in its
    /// ROI, by default), whatever their predicted label.
    pub reference_positives_written: u64,
    /// Those points per predicted label code (index = `umbral_label`).
    pub reference_positive_labels: Vec<u64>,
    /// False positives matched to a reference point, per value of the
    /// reference's label field (index = code, for codes 0 to 255; the
    /// simulator's truth classes: 3 sidewalk, 4 façade, 5 riser (of an
    /// entrance that is not a barrier, when the truth restricts), 6 tread,
    /// 7 ramp, ...). Where the detector's false points lie.
    pub fp_reference_labels: Vec<u64>,
    /// Per entrance of the reference (`umbral_entrance`, when it has that
    /// field), its reference positives and the labels they were given.
    pub per_entrance: Vec<EntrancePositives>,
    /// How points were matched: `"gps time and coordinates"` or
    /// `"coordinates"` (a reference without GPS time).
    pub matched_by: &'static str,
}

impl PointScores {
    fn finish(mut self) -> Self {
        let (tp, fp, fn_) = (self.tp as f64, self.fp as f64, self.fn_ as f64);
        self.precision = if tp + fp > 0.0 { tp / (tp + fp) } else { 0.0 };
        self.recall = if tp + fn_ > 0.0 { tp / (tp + fn_) } else { 0.0 };
        let (p, r) = (self.precision, self.recall);
        self.f1 = if p + r > 0.0 {
            2.0 * p * r / (p + r)
        } else {
            0.0
        };
        self
    }
}

/// The reference positives of one entrance and what the prediction made
/// of them (a diagnostic: which stage lost a missed entrance).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct EntrancePositives {
    /// Entrance id (`umbral_entrance`).
    pub id: u64,
    /// Its reference positives.
    pub positives: u64,
    /// Of them, among the prediction's points (the rest lie outside the
    /// written points: outside every ROI with `--points roi`).
    pub written: u64,
    /// Those written, per predicted label code (index = `umbral_label`).
    pub labels: Vec<u64>,
}

/// One matched barrier entrance.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EntranceMatch {
    /// Entrance id.
    pub id: u64,
    /// True first riser height, metres.
    pub true_height_m: f64,
    /// Median height of the matching step, metres.
    pub detected_height_m: f64,
    /// Detected − true, metres.
    pub error_m: f64,
}

/// Entrance-level scores.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct EntranceScores {
    /// Barrier entrances found.
    pub tp: u64,
    /// Steps matching no barrier entrance.
    pub fp: u64,
    /// Barrier entrances missed.
    pub fn_: u64,
    /// Entrances in truth.json.
    pub entrances: u64,
    /// Of them, barriers under the paper's rule.
    pub barrier_entrances: u64,
    /// Barrier entrances whose first riser was seen over at least
    /// `min_visible_riser_m` (`config/evaluate.toml`).
    pub visible_barrier_entrances: u64,
    /// Of them, found.
    pub visible_tp: u64,
    /// Of them, missed.
    pub visible_fn: u64,
    /// The `min_visible_riser_m` used, metres.
    pub min_visible_riser_m: f64,
    /// Mean absolute height error over matched entrances, metres.
    pub mean_abs_height_error_m: Option<f64>,
    /// Each matched entrance.
    pub matches: Vec<EntranceMatch>,
}

/// The full evaluation.
#[derive(Debug, Clone, Serialize)]
pub struct Evaluation {
    /// Per-point scores.
    pub points: PointScores,
    /// Entrance scores (with a truth file).
    pub entrances: Option<EntranceScores>,
    /// Truth file used.
    pub truth: Option<PathBuf>,
}

type Key = (u64, i64, i64, i64);

/// What a point is matched by.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum MatchBy {
    /// GPS time and coordinates.
    TimeAndCoords,
    /// Coordinates alone (the reference has no GPS time).
    Coords,
}

impl MatchBy {
    fn name(self) -> &'static str {
        match self {
            MatchBy::TimeAndCoords => "gps time and coordinates",
            MatchBy::Coords => "coordinates",
        }
    }
}

fn key(c: &PointColumns, i: usize, by: MatchBy) -> Key {
    let mm = |v: f64| (v * 1000.0).round() as i64;
    let t = match by {
        MatchBy::TimeAndCoords => c.gps_time[i].to_bits(),
        MatchBy::Coords => 0,
    };
    (t, mm(c.x[i]), mm(c.y[i]), mm(c.z[i]))
}

/// Coordinates alone when the reference's first chunk of points has no
/// finite GPS time (PLY and XYZ text without a time column).
fn match_by(reference: &Path) -> Result<MatchBy> {
    let mut src = open_cloud(reference)?;
    let mut cols = PointColumns::default();
    let _ = src.read_chunk(65_536, &mut cols)?;
    Ok(if cols.gps_time.iter().any(|t| t.is_finite()) {
        MatchBy::TimeAndCoords
    } else {
        MatchBy::Coords
    })
}

/// The point files of a prediction directory.
fn prediction_files(dir: &Path) -> Result<Vec<PathBuf>> {
    let one = dir.join("points.laz");
    if one.exists() {
        return Ok(vec![one]);
    }
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| Error::io(dir, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("points-") && n.ends_with(".laz"))
        })
        .collect();
    v.sort();
    if v.is_empty() {
        return Err(Error::bad_input(
            dir,
            "no points.laz in the prediction directory (was diagnose run with --points none?)",
        ));
    }
    Ok(v)
}

/// Predicted positives by key (count per key), and points read.
fn predicted_positives(dir: &Path, by: MatchBy) -> Result<(HashMap<Key, u32>, u64)> {
    let mut pos = HashMap::new();
    let mut n = 0u64;
    let mut cols = PointColumns::default();
    for f in prediction_files(dir)? {
        let mut src = open_cloud(&f)?;
        if !src.info().extra_fields.iter().any(|e| e == LABEL_FIELD) {
            return Err(Error::bad_input(
                &f,
                format!("has no {LABEL_FIELD} field: not an umbral diagnose output"),
            ));
        }
        while src.read_chunk(65_536, &mut cols)? > 0 {
            n += cols.len() as u64;
            let labels = cols.extra(LABEL_FIELD).unwrap_or_default().to_vec();
            for (i, l) in labels.iter().enumerate() {
                if *l == f64::from(label::BARRIER_STEP) {
                    *pos.entry(key(&cols, i, by)).or_insert(0) += 1;
                }
            }
        }
    }
    Ok((pos, n))
}

/// How many of the reference positives `left` (by key, with counts) are
/// among the prediction's points, and their predicted labels.
fn positives_written(
    dir: &Path,
    by: MatchBy,
    mut left: HashMap<Key, u32>,
    entrance_of: &HashMap<Key, u64>,
    per_entrance: &mut std::collections::BTreeMap<u64, EntrancePositives>,
) -> Result<(u64, Vec<u64>)> {
    let mut n = 0u64;
    let mut per_label = Vec::new();
    if left.is_empty() {
        return Ok((n, per_label));
    }
    let mut cols = PointColumns::default();
    for f in prediction_files(dir)? {
        let mut src = open_cloud(&f)?;
        while src.read_chunk(65_536, &mut cols)? > 0 {
            let labels = cols.extra(LABEL_FIELD).unwrap_or_default().to_vec();
            for (i, l) in labels.iter().enumerate() {
                let k = key(&cols, i, by);
                if let Some(c) = left.get_mut(&k).filter(|c| **c > 0) {
                    *c -= 1;
                    n += 1;
                    let l = *l as usize;
                    if per_label.len() <= l {
                        per_label.resize(l + 1, 0);
                    }
                    per_label[l] += 1;
                    if let Some(pe) = entrance_of.get(&k).and_then(|e| per_entrance.get_mut(e)) {
                        pe.written += 1;
                        if pe.labels.len() <= l {
                            pe.labels.resize(l + 1, 0);
                        }
                        pe.labels[l] += 1;
                    }
                }
            }
        }
    }
    Ok((n, per_label))
}

fn parse_codes(s: &str) -> Result<Vec<f64>> {
    s.split(',')
        .map(|c| {
            c.trim().parse::<u32>().map(f64::from).map_err(|_| {
                Error::Usage(format!("--positive {s:?}: expected codes like 5 or 5,6"))
            })
        })
        .collect()
}

fn read_truth(path: &Path) -> Result<serde_json::Value> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    serde_json::from_str(&text).map_err(|e| Error::bad_input(path, format!("not valid JSON: {e}")))
}

/// Per-point scores of prediction directory `dir` against `reference`.
/// `barrier_ids`: when given, reference positives must also carry one of
/// these ids in `umbral_entrance`.
pub fn score_points(
    dir: &Path,
    reference: &Path,
    label_field: &str,
    positive: &[f64],
    barrier_ids: Option<&HashSet<u64>>,
) -> Result<PointScores> {
    let by = match_by(reference)?;
    let (mut pred, pred_n) = predicted_positives(dir, by)?;
    let pred_total: u64 = pred.values().map(|c| u64::from(*c)).sum();
    let mut s = PointScores {
        prediction_points: pred_n,
        matched_by: by.name(),
        ..PointScores::default()
    };
    let mut src = open_cloud(reference)?;
    if !src.info().extra_fields.iter().any(|e| e == label_field) {
        return Err(Error::bad_input(
            reference,
            format!(
                "has no field {label_field:?} (fields: {}); choose one with --label-field",
                src.info().extra_fields.join(", ")
            ),
        ));
    }
    let mut cols = PointColumns::default();
    let mut matched = 0u64;
    let mut positives: HashMap<Key, u32> = HashMap::new();
    let mut entrance_of: HashMap<Key, u64> = HashMap::new();
    let mut per_entrance: std::collections::BTreeMap<u64, EntrancePositives> = Default::default();
    while src.read_chunk(65_536, &mut cols)? > 0 {
        s.reference_points += cols.len() as u64;
        let labels = cols.extra(label_field).unwrap_or_default();
        let entrances = cols.extra(crate::sim::ENTRANCE_FIELD);
        for i in 0..cols.len() {
            let mut truth = positive.contains(&labels[i]);
            if let (true, Some(ids)) = (truth, barrier_ids) {
                let e = entrances.map_or(0.0, |e| e[i]);
                truth = ids.contains(&(e as u64));
            }
            let k = key(&cols, i, by);
            if truth {
                *positives.entry(k).or_insert(0) += 1;
                if let Some(e) = entrances {
                    let id = e[i] as u64;
                    entrance_of.insert(k, id);
                    let pe = per_entrance.entry(id).or_default();
                    pe.id = id;
                    pe.positives += 1;
                }
            }
            let predicted = match pred.get_mut(&k) {
                Some(c) if *c > 0 => {
                    *c -= 1;
                    matched += 1;
                    true
                }
                _ => false,
            };
            match (predicted, truth) {
                (true, true) => s.tp += 1,
                (true, false) => {
                    s.fp += 1;
                    let l = labels[i];
                    if (0.0..=255.0).contains(&l) && l.fract() == 0.0 {
                        let l = l as usize;
                        if s.fp_reference_labels.len() <= l {
                            s.fp_reference_labels.resize(l + 1, 0);
                        }
                        s.fp_reference_labels[l] += 1;
                    }
                }
                (false, true) => s.fn_ += 1,
                (false, false) => {}
            }
        }
    }
    let (written, per_label) =
        positives_written(dir, by, positives, &entrance_of, &mut per_entrance)?;
    s.per_entrance = per_entrance.into_values().collect();
    s.reference_positives_written = written;
    s.reference_positive_labels = per_label;
    s.unmatched_predicted_positives = pred_total - matched;
    s.fp += s.unmatched_predicted_positives;
    Ok(s.finish())
}

/// Barrier steps of `dir/steps.csv`: (edge endpoints in plan, median height).
/// Rows whose `barrier` column is `false` (steps demoted for being lower
/// than the detectable height) are skipped.
fn read_steps(dir: &Path) -> Result<Vec<([[f64; 3]; 2], f64)>> {
    let p = dir.join("steps.csv");
    let text = std::fs::read_to_string(&p).map_err(|e| Error::io(&p, e))?;
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let col = |n: &str| {
        head.iter()
            .position(|h| *h == n)
            .ok_or_else(|| Error::bad_input(&p, format!("no column {n}")))
    };
    let (x0, y0, x1, y1, h) = (
        col("x0")?,
        col("y0")?,
        col("x1")?,
        col("y1")?,
        col("height_median_m")?,
    );
    let barrier = head.iter().position(|h| *h == "barrier");
    let mut out = Vec::new();
    for (k, l) in lines.enumerate() {
        let f: Vec<&str> = l.split(',').collect();
        if barrier.is_some_and(|b| f.get(b) == Some(&"false")) {
            continue;
        }
        let num = |i: usize| -> Result<f64> {
            f.get(i)
                .and_then(|v| v.parse().ok())
                .ok_or_else(|| Error::bad_input(&p, format!("line {}: bad number", k + 2)))
        };
        out.push((
            [[num(x0)?, num(y0)?, 0.0], [num(x1)?, num(y1)?, 0.0]],
            num(h)?,
        ));
    }
    Ok(out)
}

/// Entrance-level scores of `dir`'s steps against `truth`.
pub fn score_entrances(
    dir: &Path,
    truth: &serde_json::Value,
    truth_path: &Path,
) -> Result<EntranceScores> {
    let steps = read_steps(dir)?;
    let list = truth
        .get("entrances")
        .and_then(|e| e.as_array())
        .ok_or_else(|| Error::bad_input(truth_path, "has no \"entrances\" list"))?;
    let num = |e: &serde_json::Value, k: &str| e.get(k).and_then(|v| v.as_f64());
    let cfg = EvaluateConfig::load_default()?;
    let mut s = EntranceScores {
        entrances: list.len() as u64,
        min_visible_riser_m: cfg.min_visible_riser_m,
        ..EntranceScores::default()
    };
    let mut step_used = vec![false; steps.len()];
    for e in list {
        if e.get("paper_barrier").and_then(|b| b.as_bool()) != Some(true) {
            continue;
        }
        s.barrier_entrances += 1;
        let visible = riser_visible(e, &cfg);
        s.visible_barrier_entrances += u64::from(visible);
        let (Some(x), Some(y)) = (num(e, "x"), num(e, "y")) else {
            return Err(Error::bad_input(truth_path, "an entrance lacks x or y"));
        };
        let reach = match_reach(e);
        let c = [x, y, 0.0];
        let best = steps
            .iter()
            .enumerate()
            .map(|(k, (edge, _))| (k, crate::stream::merge::segment_distance(*edge, [c, c])))
            .filter(|(_, d)| *d <= reach)
            .min_by(|a, b| a.1.total_cmp(&b.1));
        match best {
            Some((k, _)) => {
                s.tp += 1;
                s.visible_tp += u64::from(visible);
                let truth_h =
                    (num(e, "riser_min").unwrap_or(0.0) + num(e, "riser_max").unwrap_or(0.0)) / 2.0;
                s.matches.push(EntranceMatch {
                    id: e.get("id").and_then(|v| v.as_u64()).unwrap_or(0),
                    true_height_m: truth_h,
                    detected_height_m: steps[k].1,
                    error_m: steps[k].1 - truth_h,
                });
                // Every step within reach of this entrance is accounted for.
                for (j, (edge, _)) in steps.iter().enumerate() {
                    if crate::stream::merge::segment_distance(*edge, [c, c]) <= reach {
                        step_used[j] = true;
                    }
                }
            }
            None => {
                s.fn_ += 1;
                s.visible_fn += u64::from(visible);
            }
        }
    }
    s.fp = step_used.iter().filter(|u| !**u).count() as u64;
    if !s.matches.is_empty() {
        s.mean_abs_height_error_m =
            Some(s.matches.iter().map(|m| m.error_m.abs()).sum::<f64>() / s.matches.len() as f64);
    }
    Ok(s)
}

/// Evaluates as the arguments say.
pub fn evaluate(a: &EvaluateArgs) -> Result<Evaluation> {
    let positive = parse_codes(&a.positive)?;
    let truth_path = match &a.truth {
        Some(t) => {
            if !t.exists() {
                return Err(Error::bad_input(t, "truth file not found"));
            }
            Some(t.clone())
        }
        None => a
            .reference
            .parent()
            .map(|d| d.join("truth.json"))
            .filter(|p| p.exists()),
    };
    let truth = truth_path.as_deref().map(read_truth).transpose()?;
    let barrier_ids: Option<HashSet<u64>> = truth.as_ref().map(|t| {
        t.get("entrances")
            .and_then(|e| e.as_array())
            .map(|l| {
                l.iter()
                    .filter(|e| e.get("paper_barrier").and_then(|b| b.as_bool()) == Some(true))
                    .filter_map(|e| e.get("id").and_then(|v| v.as_u64()))
                    .collect()
            })
            .unwrap_or_default()
    });
    // Only the simulator's own label field is tied to its entrances.
    let restrict = barrier_ids
        .as_ref()
        .filter(|_| a.label_field == crate::sim::TRUTH_FIELD);
    let points = score_points(
        &a.prediction,
        &a.reference,
        &a.label_field,
        &positive,
        restrict,
    )?;
    let entrances = match (&truth, &truth_path) {
        (Some(t), Some(p)) => Some(score_entrances(&a.prediction, t, p)?),
        _ => None,
    };
    Ok(Evaluation {
        points,
        entrances,
        truth: truth_path,
    })
}

/// The whole `umbral evaluate` command.
pub fn run(a: &EvaluateArgs) -> Result<()> {
    let e = evaluate(a)?;
    if a.json {
        let s = serde_json::to_string_pretty(&e)
            .map_err(|err| Error::Internal(format!("cannot write JSON: {err}")))?;
        println!("{s}");
        return Ok(());
    }
    print!("{}", text(&e));
    Ok(())
}

/// The evaluation as text (paper Table 3 columns).
pub fn text(e: &Evaluation) -> String {
    let p = &e.points;
    let mut s = format!(
        "points: TP {}  FP {}  FN {}  precision {:.2} %  recall {:.2} %  F1 {:.2} %\n",
        p.tp,
        p.fp,
        p.fn_,
        100.0 * p.precision,
        100.0 * p.recall,
        100.0 * p.f1
    );
    s.push_str(&format!(
        "  {} reference points, {} prediction points, {} predicted positives matching no reference point (matched by {})\n",
        p.reference_points, p.prediction_points, p.unmatched_predicted_positives, p.matched_by
    ));
    if p.tp + p.fn_ > 0 {
        let labels: Vec<String> = p
            .reference_positive_labels
            .iter()
            .enumerate()
            .filter(|(_, c)| **c > 0)
            .map(|(l, c)| format!("{c} labelled {l}"))
            .collect();
        s.push_str(&format!(
            "  {} of {} reference positives are among the prediction's points{}\n",
            p.reference_positives_written,
            p.tp + p.fn_,
            if labels.is_empty() {
                String::new()
            } else {
                format!(" ({})", labels.join(", "))
            }
        ));
    }
    let fp_labels: Vec<String> = p
        .fp_reference_labels
        .iter()
        .enumerate()
        .filter(|(_, c)| **c > 0)
        .map(|(l, c)| format!("{c} of {l}"))
        .collect();
    if !fp_labels.is_empty() {
        s.push_str(&format!(
            "  false positives by reference label: {}\n",
            fp_labels.join(", ")
        ));
    }
    if let Some(en) = &e.entrances {
        s.push_str(&format!(
            "entrances: TP {}  FP {}  FN {}  ({} barrier entrances of {})",
            en.tp, en.fp, en.fn_, en.barrier_entrances, en.entrances
        ));
        if let Some(h) = en.mean_abs_height_error_m {
            s.push_str(&format!("  mean |height error| {:.1} mm", h * 1000.0));
        }
        s.push('\n');
        s.push_str(&format!(
            "  visible barrier entrances (first riser seen over >= {:.2} m): {} of {} found, {} missed\n",
            en.min_visible_riser_m, en.visible_tp, en.visible_barrier_entrances, en.visible_fn
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn entrance(id: u64, x: f64, width: f64, visible: Option<f64>) -> serde_json::Value {
        serde_json::json!({
            "id": id, "x": x, "y": 0.0, "width": width, "riser_min": 0.05,
            "riser_max": 0.05, "paper_barrier": true,
            "riser_visible_fraction": visible,
        })
    }

    #[test]
    fn visible_entrances_are_scored_beside_all_barrier_entrances() {
        let cfg = EvaluateConfig::load_default().unwrap();
        assert_eq!(cfg.min_visible_riser_m, 0.8);
        // 1.2 m seen over 0.9: 1.08 m visible; 0.5: 0.6 m, not visible.
        assert!(riser_visible(&entrance(1, 0.0, 1.2, Some(0.9)), &cfg));
        assert!(!riser_visible(&entrance(2, 0.0, 1.2, Some(0.5)), &cfg));
        assert!(riser_visible(&entrance(3, 0.0, 1.2, None), &cfg));
        let dir = tempfile::tempdir().unwrap();
        // One step at entrance 1 (x = 0) and one at entrance 2 (x = 10);
        // entrance 3 (x = 20, visible) and 4 (x = 30, hidden) are missed.
        std::fs::write(
            dir.path().join("steps.csv"),
            "x0,y0,x1,y1,height_median_m,barrier\n\
             -0.5,0,0.5,0,0.05,true\n9.5,0,10.5,0,0.05,true\n",
        )
        .unwrap();
        let truth = serde_json::json!({"entrances": [
            entrance(1, 0.0, 1.2, Some(0.9)),
            entrance(2, 10.0, 1.2, Some(0.5)),
            entrance(3, 20.0, 1.2, Some(1.0)),
            entrance(4, 30.0, 1.2, Some(0.2)),
        ]});
        let s = score_entrances(dir.path(), &truth, Path::new("truth.json")).unwrap();
        assert_eq!((s.tp, s.fn_, s.fp, s.barrier_entrances), (2, 2, 0, 4));
        assert_eq!(
            (s.visible_tp, s.visible_fn, s.visible_barrier_entrances),
            (1, 1, 2)
        );
    }
}

#[cfg(test)]
mod reach_tests {
    use super::*;

    #[test]
    fn the_lowest_riser_of_a_deep_narrow_stair_matches_its_entrance() {
        // A 0.96 m wide stair whose lowest riser stands 1.16 m in front of
        // the façade: half the width + 0.5 m (0.98 m) would not reach it.
        let e = serde_json::json!({
            "id": 1, "x": 0.0, "y": 0.0, "width": 0.96, "protrusion": 1.16,
            "riser_min": 0.18, "riser_max": 0.18, "paper_barrier": true,
            "riser_visible_fraction": 1.0,
        });
        assert!((match_reach(&e) - (0.48f64.hypot(1.16) + 0.5)).abs() < 1e-12);
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(
            dir.path().join("steps.csv"),
            "x0,y0,x1,y1,height_median_m,barrier\n\
             -0.48,-1.16,0.48,-1.16,0.18,true\n-0.48,-0.29,0.48,-0.29,0.18,true\n\
             -0.48,-3.0,0.48,-3.0,0.18,true\n",
        )
        .unwrap();
        let truth = serde_json::json!({ "entrances": [e] });
        let s = score_entrances(dir.path(), &truth, Path::new("truth.json")).unwrap();
        // Both risers match; the step 3 m out is still a false entrance.
        assert_eq!((s.tp, s.fn_, s.fp), (1, 0, 1));
    }
}
