//! Test helper: simulated streets cut into stretches and scored per point.
//! Shared by `tests/stages.rs` and `examples/detect_eval.rs` (via `#[path]`).
#![allow(dead_code)]

use std::collections::HashSet;
use std::path::Path;
use umbral::config::{PipelineConfig, Profile};
use umbral::detect::{detect_stretch, Method};
use umbral::model::{label, Stretch, StretchPoints};
use umbral::trajectory::{segment, PathSample, StretchIndex};

/// A simulated street read back: points with truth, and its stretches.
pub struct Street {
    /// The stretches (owned points + overlap).
    pub stretches: Vec<Stretch>,
    /// Truth class per owned point, per stretch.
    pub truth: Vec<Vec<u8>>,
    /// Whether the point is a riser of a barrier entrance, per stretch.
    pub positive: Vec<Vec<bool>>,
    /// Entrance id per owned point, per stretch.
    pub entrance: Vec<Vec<u16>>,
}

/// Reads `dir` (cloud.laz, trajectory.csv, truth.json) and builds stretches.
pub fn load(dir: &Path, cfg: &PipelineConfig) -> Street {
    let truth: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("truth.json")).unwrap()).unwrap();
    let barrier: HashSet<u64> = truth["entrances"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|e| e["paper_barrier"].as_bool().unwrap_or(false))
        .map(|e| e["id"].as_u64().unwrap())
        .collect();
    let traj =
        umbral::io::trajectory::read_trajectory(&dir.join("trajectory.csv"), &Default::default())
            .unwrap();
    let path: Vec<PathSample> = traj
        .points
        .iter()
        .map(|p| PathSample::timed(p.time, p.x, p.y, p.z))
        .collect();
    let seg = segment(&path, &cfg.segmentation).unwrap();
    let index = StretchIndex::new(&seg);
    let ns = seg.stretches().len();
    let mut own: Vec<StretchPoints> = vec![StretchPoints::default(); ns];
    let mut ovl: Vec<StretchPoints> = vec![StretchPoints::default(); ns];
    let mut own_t: Vec<Vec<u8>> = vec![Vec::new(); ns];
    let mut own_p: Vec<Vec<bool>> = vec![Vec::new(); ns];
    let mut own_e: Vec<Vec<u16>> = vec![Vec::new(); ns];
    let mut src = umbral::io::open_cloud(&dir.join("cloud.laz")).unwrap();
    let mut cols = Default::default();
    let mut id = 0u64;
    loop {
        let got = src.read_chunk(1 << 20, &mut cols).unwrap();
        if got == 0 {
            break;
        }
        let tr = cols.extra("umbral_truth").unwrap().to_vec();
        let ent = cols.extra("umbral_entrance").unwrap().to_vec();
        for i in 0..got {
            let (x, y, z, t) = (cols.x[i], cols.y[i], cols.z[i], cols.gps_time[i]);
            id += 1;
            let Some(loc) = index.locate(x, y, z) else {
                continue;
            };
            own[loc.stretch].push(x, y, z, t, id);
            let cls = tr[i] as u8;
            own_t[loc.stretch].push(cls);
            own_e[loc.stretch].push(ent[i] as u16);
            own_p[loc.stretch].push(cls == 5 && barrier.contains(&(ent[i] as u64)));
            let o = index.overlap_targets(&loc);
            for j in [o.previous, o.next].into_iter().flatten() {
                ovl[j].push(x, y, z, t, id);
            }
        }
    }
    let stretches = seg
        .stretches()
        .iter()
        .enumerate()
        .map(|(i, f)| {
            let mut p = std::mem::take(&mut own[i]);
            let owned = p.len();
            let o = &ovl[i];
            for k in 0..o.len() {
                p.push(o.x[k], o.y[k], o.z[k], o.gps_time[k], o.id[k]);
            }
            Stretch {
                frame: f.clone(),
                points: p,
                owned,
            }
        })
        .collect();
    Street {
        stretches,
        truth: own_t,
        positive: own_p,
        entrance: own_e,
    }
}

/// Per-point score of label 5 against barrier risers.
#[derive(Debug, Clone, Copy, Default)]
pub struct Score {
    pub tp: usize,
    pub fp: usize,
    pub fn_: usize,
    pub seconds: f64,
    pub points: usize,
    pub max_stretch_s: f64,
}

impl Score {
    pub fn precision(&self) -> f64 {
        self.tp as f64 / (self.tp + self.fp).max(1) as f64
    }
    pub fn recall(&self) -> f64 {
        self.tp as f64 / (self.tp + self.fn_).max(1) as f64
    }
    pub fn f1(&self) -> f64 {
        let (p, r) = (self.precision(), self.recall());
        if p + r == 0.0 {
            0.0
        } else {
            2.0 * p * r / (p + r)
        }
    }
}

/// Runs `method` on every stretch of `street` and scores it. FP classes
/// (truth class of the false positives) are counted into `fp_classes`.
pub fn score(
    street: &Street,
    cfg: &PipelineConfig,
    profile: &Profile,
    method: Method,
    merge: bool,
    fp_classes: &mut [usize; 16],
) -> Score {
    let mut s = Score::default();
    let mut results = Vec::new();
    for st in &street.stretches {
        let t0 = std::time::Instant::now();
        let r = detect_stretch(st, cfg, profile, method);
        let dt = t0.elapsed().as_secs_f64();
        s.seconds += dt;
        s.max_stretch_s = s.max_stretch_s.max(dt);
        s.points += st.points.len();
        results.push(r);
    }
    if merge {
        merge_border_steps(street, profile, &mut results);
    }
    for (i, r) in results.iter().enumerate() {
        for (k, &l) in r.labels.iter().enumerate() {
            let pos = street.positive[i][k];
            let pred = l == label::BARRIER_STEP;
            match (pred, pos) {
                (true, true) => s.tp += 1,
                (true, false) => {
                    s.fp += 1;
                    fp_classes[(street.truth[i][k] as usize).min(15)] += 1;
                }
                (false, true) => s.fn_ += 1,
                _ => {}
            }
        }
    }
    s
}

/// Simulates a street of `kind` and `length` with `seed` into `dir`.
pub fn simulate(dir: &Path, kind: &str, length: f64, seed: u64, density_scale: f64) {
    if dir.join("truth.json").exists() {
        return;
    }
    let mut cfg = umbral::sim::SimConfig {
        seed,
        ..Default::default()
    };
    cfg.street.length = length;
    cfg.street.kind = kind.parse().unwrap();
    cfg.scanner.density_scale = density_scale;
    umbral::sim::run(&cfg, dir, false).unwrap();
}

/// What the engine does with steps cut by a stretch border (a stand-in for
/// the test): steps sharing points are one step; a merged step at least the
/// profile's minimum width turns its narrow (7) owned points into 5.
pub fn merge_border_steps(
    street: &Street,
    profile: &Profile,
    results: &mut [umbral::model::StretchResult],
) {
    use std::collections::HashMap;
    let steps: Vec<&umbral::model::Step> = results.iter().flat_map(|r| r.steps.iter()).collect();
    let mut parent: Vec<usize> = (0..steps.len()).collect();
    fn root(p: &mut [usize], mut i: usize) -> usize {
        while p[i] != i {
            p[i] = p[p[i]];
            i = p[i];
        }
        i
    }
    let mut owner: HashMap<u64, usize> = HashMap::new();
    for (si, st) in steps.iter().enumerate() {
        for &id in &st.point_ids {
            if let Some(&o) = owner.get(&id) {
                let (a, b) = (root(&mut parent, o), root(&mut parent, si));
                parent[a] = b;
            } else {
                let _ = owner.insert(id, si);
            }
        }
    }
    let mut groups: HashMap<usize, Vec<usize>> = HashMap::new();
    for i in 0..steps.len() {
        groups.entry(root(&mut parent, i)).or_default().push(i);
    }
    let mut promote: HashSet<u64> = HashSet::new();
    let mut xy: HashMap<u64, [f64; 2]> = HashMap::new();
    for st in &street.stretches {
        for k in 0..st.points.len() {
            if owner.contains_key(&st.points.id[k]) {
                let _ = xy.insert(st.points.id[k], [st.points.x[k], st.points.y[k]]);
            }
        }
    }
    for members in groups.values() {
        if members.len() < 2 {
            continue;
        }
        let pts: Vec<[f64; 2]> = members
            .iter()
            .flat_map(|&m| {
                steps[m]
                    .point_ids
                    .iter()
                    .filter_map(|id| xy.get(id).copied())
            })
            .collect();
        if umbral::steps::plan_diameter(&pts) >= profile.step.min_width_m {
            for &m in members {
                promote.extend(steps[m].point_ids.iter().copied());
            }
        }
    }
    for (i, r) in results.iter_mut().enumerate() {
        let st = &street.stretches[i];
        for (k, l) in r.labels.iter_mut().enumerate() {
            if *l == label::NARROW_STEP && promote.contains(&st.points.id[k]) {
                *l = label::BARRIER_STEP;
            }
        }
    }
}
