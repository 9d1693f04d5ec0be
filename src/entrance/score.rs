//! Entrances found against the simulator's truth (`truth.json`): matching,
//! true verdicts under a profile, confusion matrix, height and slope
//! errors. Used by `tests/entrances.rs` and `examples/entrance_table.rs`.

use super::group::verdict;
use super::model::{Entrance, EntranceKind, Ramp, Verdict};
use crate::config::Profile;
use crate::model::Side;
use serde::Serialize;
use serde_json::Value;

/// One truth entrance, as far as verdicts go.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TruthEntrance {
    /// Truth id.
    pub id: u64,
    /// Side.
    pub side: Side,
    /// Simulator kind (`step`, `closed`, ...).
    pub sim_kind: String,
    /// Centre on the façade line (source CRS).
    pub xy: [f64; 2],
    /// Width (m).
    pub width: f64,
    /// Riser heights, bottom up (m).
    pub risers: Vec<f64>,
    /// Largest height of the first riser along its width (m).
    pub riser_max: f64,
    /// Ramp, if any.
    pub ramp: Option<Ramp>,
    /// Kind in umbral's terms.
    pub kind: EntranceKind,
    /// True verdict under the profile (from the true geometry).
    pub verdict: Verdict,
}

/// Reads the entrances of a `truth.json` and judges them under `profile`.
/// Closed flush doors (no recess, no riser) are left out: no geometry
/// tells them from the wall.
pub fn truth_entrances(truth: &Value, profile: &Profile) -> Vec<TruthEntrance> {
    let mut out = Vec::new();
    for e in truth["entrances"].as_array().into_iter().flatten() {
        let sim_kind = e["kind"].as_str().unwrap_or("").to_string();
        if sim_kind == "closed" {
            continue;
        }
        let f = |k: &str| e[k].as_f64().unwrap_or(0.0);
        let mut risers: Vec<f64> = e["riser_heights"]
            .as_array()
            .into_iter()
            .flatten()
            .filter_map(Value::as_f64)
            .collect();
        let riser_max = f("riser_max");
        if sim_kind == "variable_step" {
            risers = vec![riser_max];
        }
        let ramp = e["ramp_slope_percent"].as_f64().map(|s| {
            let l = f("ramp_length");
            Ramp {
                slope_pct: s,
                length_m: l,
                rise_m: s / 100.0 * l,
            }
        });
        let kind = match (risers.len(), ramp.is_some()) {
            (0, false) => EntranceKind::Level,
            (0, true) => EntranceKind::Ramp,
            (_, true) => EntranceKind::StepAndRamp,
            (1, false) => EntranceKind::SingleStep,
            _ => EntranceKind::Stairs,
        };
        let hs: Vec<(f64, f64)> = risers
            .iter()
            .enumerate()
            .map(|(k, &h)| (h, if k == 0 { h.max(riser_max) } else { h }))
            .collect();
        let width = f("width");
        let (v, _) = verdict(kind, &hs, ramp.as_ref(), width, profile, 0.0, false);
        out.push(TruthEntrance {
            id: e["id"].as_u64().unwrap_or(0),
            side: if e["side"].as_str() == Some("left") {
                Side::Left
            } else {
                Side::Right
            },
            sim_kind,
            xy: [f("x"), f("y")],
            width,
            risers,
            riser_max,
            ramp,
            kind,
            verdict: v,
        });
    }
    out
}

/// Pairs of (found index, truth index), greedy by plan distance: same side,
/// centres within half the truth width plus `slack_m`. Unpaired entries are
/// false entrances and missed ones.
pub fn match_entrances(
    found: &[Entrance],
    truth: &[TruthEntrance],
    slack_m: f64,
) -> Vec<(usize, usize)> {
    let mut cand: Vec<(f64, usize, usize)> = Vec::new();
    for (i, f) in found.iter().enumerate() {
        for (j, t) in truth.iter().enumerate() {
            let d = (f.centre[0] - t.xy[0]).hypot(f.centre[1] - t.xy[1]);
            if f.side == t.side && d <= 0.5 * t.width + slack_m {
                cand.push((d, i, j));
            }
        }
    }
    cand.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
    let (mut fi, mut tj) = (vec![false; found.len()], vec![false; truth.len()]);
    let mut out = Vec::new();
    for (_, i, j) in cand {
        if !fi[i] && !tj[j] {
            fi[i] = true;
            tj[j] = true;
            out.push((i, j));
        }
    }
    out.sort();
    out
}

/// Scores of one run.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Scores {
    /// Truth entrances (closed flush doors left out).
    pub truth: usize,
    /// Found entrances.
    pub found: usize,
    /// Matched pairs.
    pub matched: usize,
    /// Matched with the same kind.
    pub kind_right: usize,
    /// `confusion[t][f]`: t = true verdict (accessible, inaccessible), f =
    /// found verdict (accessible, inaccessible, undetermined, missed).
    pub confusion: [[usize; 4]; 2],
    /// Found entrances with no truth entrance (false entrances).
    pub false_entrances: usize,
    /// |found − true| riser height of matched risers (m), same riser count.
    pub height_errors: Vec<f64>,
    /// |found − true| ramp slope (percentage points).
    pub slope_errors: Vec<f64>,
}

fn vi(v: Verdict) -> usize {
    match v {
        Verdict::Accessible => 0,
        Verdict::Inaccessible => 1,
        Verdict::Undetermined => 2,
    }
}

/// Scores `found` against `truth`.
pub fn score(found: &[Entrance], truth: &[TruthEntrance], slack_m: f64) -> Scores {
    let pairs = match_entrances(found, truth, slack_m);
    let mut s = Scores {
        truth: truth.len(),
        found: found.len(),
        matched: pairs.len(),
        ..Default::default()
    };
    let mut hit = vec![false; truth.len()];
    for &(i, j) in &pairs {
        let (f, t) = (&found[i], &truth[j]);
        hit[j] = true;
        if f.kind == t.kind {
            s.kind_right += 1;
        }
        let tv = vi(t.verdict).min(1);
        s.confusion[tv][vi(f.verdict)] += 1;
        if f.risers.len() == t.risers.len() {
            for (a, b) in f.risers.iter().zip(&t.risers) {
                s.height_errors.push((a.height_m - b).abs());
            }
        }
        if let (Some(a), Some(b)) = (&f.ramp, &t.ramp) {
            s.slope_errors.push((a.slope_pct - b.slope_pct).abs());
        }
    }
    for (j, t) in truth.iter().enumerate() {
        if !hit[j] {
            s.confusion[vi(t.verdict).min(1)][3] += 1;
        }
    }
    s.false_entrances = found.len() - pairs.len();
    s
}
