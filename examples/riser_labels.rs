//! Development harness: where umbral's label 5 and the simulator's truth
//! disagree on the risers of barrier entrances the detector *found*.
//!
//! `cargo run --release --example riser_labels -- DIR...`
//!
//! Each DIR is a simulated street (cloud.laz, trajectory.csv, truth.json, as
//! written by `umbral simulate` or `scripts/accuracy.sh`). Every stretch and
//! side is run through umbral's detector (no border merging: per-point
//! labels only). For each barrier entrance with at least one true positive
//! in a side's ROI, the step model is taken from the truth: the riser plane
//! (median distance `d` in front of the façade of the entrance's riser
//! points that are not on end faces), the lower level (median height above
//! the ground model of the sidewalk points 5-30 cm in front of it), the
//! upper level (median height of the tread points 5-30 cm behind it), and
//! the riser's ends along the façade (the extent of its front points).
//! Every TP, FP and FN point near it (FP: within 0.5 m of its ends along the
//! façade) is written to stdout as one CSV row:
//!
//! `street,stretch,side,entrance,what,truth,label,a_out,dd,hg,lo,hi,d`
//!
//! `what` is TP/FP/FN, `truth` the simulator's class, `label` umbral's,
//! `a_out` the distance along the façade beyond the nearer end (negative:
//! inside the riser's extent), `dd` the distance in front of the riser plane
//! (negative: behind it, towards the façade), `hg` the height above the
//! ground model, `lo`/`hi` the two levels, `d` the distance in front of the
//! façade. FN points outside every ROI are
//! rows with `label` 255 and no geometry. `scripts/riser_buckets.py` sums
//! the rows into buckets. Use development seeds only.

#[path = "../tests/support/sim_eval.rs"]
mod sim_eval;

use std::collections::BTreeMap;
use std::path::PathBuf;
use umbral::config::{PipelineConfig, Profile};
use umbral::roi::percentile;

fn main() {
    let user = std::env::var("UCFG").ok().map(PathBuf::from);
    let cfg = PipelineConfig::load(user.as_deref()).unwrap();
    let profile = Profile::load("paper").unwrap();
    println!("street,stretch,side,entrance,what,truth,label,a_out,dd,hg,lo,hi,d");
    for dir in std::env::args().skip(1).map(PathBuf::from) {
        let name = dir.file_name().unwrap().to_string_lossy().to_string();
        let street = sim_eval::load(&dir, &cfg);
        let mut in_roi: BTreeMap<u16, usize> = BTreeMap::new();
        let mut total: BTreeMap<u16, usize> = BTreeMap::new();
        for (si, st) in street.stretches.iter().enumerate() {
            for i in 0..st.owned {
                if street.positive[si][i] {
                    *total.entry(street.entrance[si][i]).or_default() += 1;
                }
            }
            let rois = umbral::roi::isolate(st, &cfg.roi);
            let local = umbral::roi::LocalCoords::of(st);
            for roi in &rois {
                let det =
                    umbral::steps_umbral::detect_with_doors(st, &local, roi, &cfg, &profile.step);
                let side = format!("{:?}", roi.report.side);
                let owned = |k: usize| (roi.idx[k] as usize) < st.owned;
                let ent = |k: usize| street.entrance[si][roi.idx[k] as usize];
                let pos = |k: usize| street.positive[si][roi.idx[k] as usize];
                let cls = |k: usize| street.truth[si][roi.idx[k] as usize];
                // Entrances found in this ROI: those with a TP here.
                let mut members: BTreeMap<u16, Vec<usize>> = BTreeMap::new();
                let mut found: BTreeMap<u16, bool> = BTreeMap::new();
                for k in 0..roi.len() {
                    if !owned(k) || !pos(k) {
                        continue;
                    }
                    *in_roi.entry(ent(k)).or_default() += 1;
                    members.entry(ent(k)).or_default().push(k);
                    if det.labels[k] == 5 {
                        found.insert(ent(k), true);
                    }
                }
                struct Model {
                    rd: f64,
                    lo: f64,
                    hi: f64,
                    a0: f64,
                    a1: f64,
                }
                let mut models: BTreeMap<u16, Model> = BTreeMap::new();
                for (&e, ks) in &members {
                    if !found.contains_key(&e) || ks.len() < 5 {
                        continue;
                    }
                    // Riser plane: the front face is the points farthest
                    // from the façade; end faces run back towards it.
                    let mut ds: Vec<f64> = ks.iter().map(|&k| roi.d[k]).collect();
                    let dmax = percentile(&mut ds, 90.0);
                    let front: Vec<usize> = ks
                        .iter()
                        .copied()
                        .filter(|&k| roi.d[k] >= dmax - 0.04)
                        .collect();
                    let mut v: Vec<f64> = front.iter().map(|&k| roi.d[k]).collect();
                    let rd = percentile(&mut v, 50.0);
                    let mut al: Vec<f64> = front.iter().map(|&k| roi.a[k]).collect();
                    let a0 = percentile(&mut al, 0.0);
                    let a1 = percentile(&mut al, 100.0);
                    let level = |c: u8, sgn: f64| {
                        let mut v: Vec<f64> = (0..roi.len())
                            .filter(|&k| {
                                let dd = sgn * (roi.d[k] - rd);
                                owned(k)
                                    && cls(k) == c
                                    && (0.05..=0.3).contains(&dd)
                                    && roi.a[k] >= a0
                                    && roi.a[k] <= a1
                            })
                            .map(|k| roi.hg[k])
                            .collect();
                        if v.is_empty() {
                            f64::NAN
                        } else {
                            percentile(&mut v, 50.0)
                        }
                    };
                    let lo = level(umbral::sim::truth::class::SIDEWALK, 1.0);
                    let hi = level(umbral::sim::truth::class::STEP_TREAD, -1.0);
                    models.insert(e, Model { rd, lo, hi, a0, a1 });
                }
                for k in 0..roi.len() {
                    if !owned(k) {
                        continue;
                    }
                    let l = det.labels[k];
                    let what = match (l == 5, pos(k)) {
                        (true, true) => "TP",
                        (true, false) => "FP",
                        (false, true) => "FN",
                        _ => continue,
                    };
                    // The entrance: its own, or for a FP the found entrance
                    // whose riser extent (widened by 0.5 m) holds it.
                    let m = if pos(k) {
                        models.get(&ent(k)).map(|m| (ent(k), m))
                    } else {
                        models
                            .iter()
                            .find(|(_, m)| roi.a[k] >= m.a0 - 0.5 && roi.a[k] <= m.a1 + 0.5)
                            .map(|(&e, m)| (e, m))
                    };
                    let Some((e, m)) = m else {
                        if what == "FP" {
                            println!(
                                "{name},{si},{side},0,FP,{},{l},nan,nan,{:.4},nan,nan,{:.4}",
                                cls(k),
                                roi.hg[k],
                                roi.d[k]
                            );
                        }
                        continue;
                    };
                    let a_out = (m.a0 - roi.a[k]).max(roi.a[k] - m.a1);
                    println!(
                        "{name},{si},{side},{e},{what},{},{l},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4}",
                        cls(k),
                        a_out,
                        roi.d[k] - m.rd,
                        roi.hg[k],
                        m.lo,
                        m.hi,
                        roi.d[k]
                    );
                }
            }
        }
        for (e, n) in total {
            let r = in_roi.get(&e).copied().unwrap_or(0);
            // FN points outside every ROI: one row each, no geometry.
            for _ in r..n {
                println!("{name},-1,-,{e},FN,5,255,nan,nan,nan,nan,nan,nan");
            }
        }
    }
}
