//! Development harness: simulate (or reuse) a street, run both detectors on
//! every stretch, print per-point scores of label 5 against barrier risers.
//! `cargo run --release --example detect_eval -- DIR KIND LENGTH SEED [DENSITY]`
//!
//! Environment: `UMBRAL_ONLY=1` scores umbral (with border merging) only;
//! `DIAG=1` prints per-entrance TP/FN/FP, FPs by truth class, FNs by the
//! label they got, and their across-façade offset from the entrance's true
//! riser (5 mm bins); with `FP0=1` also every false positive outside any
//! entrance, with `FNE=ID` every miss of entrance ID (stretch, side, a, d,
//! height above the ground model). `UCFG=FILE` lays a configuration over
//! the defaults. Use development seeds only (not 101-199).

#[path = "../tests/support/sim_eval.rs"]
mod sim_eval;

use std::path::PathBuf;
use umbral::config::{PipelineConfig, Profile};
use umbral::detect::Method;

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let dir = PathBuf::from(&a[0]);
    let kind = a.get(1).map_or("straight", |s| s.as_str());
    let length: f64 = a.get(2).map_or(50.0, |s| s.parse().unwrap());
    let seed: u64 = a.get(3).map_or(1, |s| s.parse().unwrap());
    let dens: f64 = a.get(4).map_or(1.0, |s| s.parse().unwrap());
    sim_eval::simulate(&dir, kind, length, seed, dens);
    let user = std::env::var("UCFG").ok().map(PathBuf::from);
    let cfg = PipelineConfig::load(user.as_deref()).unwrap();
    let profile = Profile::load("paper").unwrap();
    let street = sim_eval::load(&dir, &cfg);
    if std::env::var("DIAG").is_ok() {
        diag(&dir, &street, &cfg, &profile);
        return;
    }
    if std::env::var("DEBUG").is_ok() {
        debug5(
            &street,
            &cfg,
            &profile,
            std::env::var("ENT").unwrap().parse().unwrap(),
        );
    }
    for (m, merge) in [
        (Method::Umbral, false),
        (Method::Umbral, true),
        (Method::Paper, false),
        (Method::Paper, true),
    ]
    .into_iter()
    .filter(|&(m, merge)| std::env::var("UMBRAL_ONLY").is_err() || (m == Method::Umbral && merge))
    {
        let mut fpc = [0usize; 16];
        let s = sim_eval::score(&street, &cfg, &profile, m, merge, &mut fpc);
        println!(
            "{kind} seed {seed} dens {dens} {m:?} merge {merge}: TP {} FP {} FN {} P {:.3} R {:.3} F1 {:.3}  {:.2} s total, max {:.3} s/stretch, {} pts  FP classes {:?}",
            s.tp, s.fp, s.fn_, s.precision(), s.recall(), s.f1(), s.seconds, s.max_stretch_s, s.points,
            fpc.iter().enumerate().filter(|(_, &c)| c > 0).collect::<Vec<_>>()
        );
    }
}

#[allow(dead_code)]
fn debug(street: &sim_eval::Street, cfg: &PipelineConfig, profile: &Profile) {
    for (i, st) in street.stretches.iter().enumerate().take(4) {
        let r = umbral::detect::detect_stretch(st, cfg, profile, Method::Umbral);
        let mut hist = [0usize; 8];
        for &l in &r.labels {
            hist[l as usize] += 1;
        }
        println!("stretch {i}: labels {hist:?} steps {}", r.steps.len());
        for s in &r.sides {
            println!("   {s:?}");
        }
        // truth histogram of ROI points
        let mut th = [[0usize; 8]; 16];
        for (k, &l) in r.labels.iter().enumerate() {
            th[street.truth[i][k] as usize][l as usize] += 1;
        }
        for (c, row) in th.iter().enumerate() {
            if row.iter().sum::<usize>() > 0 {
                println!("   truth {c}: {row:?}");
            }
        }
    }
}

#[allow(dead_code)]
fn debug2(street: &sim_eval::Street, cfg: &PipelineConfig, si: usize) {
    let st = &street.stretches[si];
    let rois = umbral::roi::isolate(st, &cfg.roi);
    let fr = umbral::roi::LocalFrame::of(st);
    for roi in &rois {
        if let Some(m) = &roi.model {
            println!("side {:?} a0 {:.2}", roi.report.side, m.a0);
            for b in 0..m.facade_x.len() {
                print!("[{:.2} {:.3}] ", m.facade_x[b], m.ground_h[b]);
            }
            println!();
            let sign = if roi.report.side == umbral::model::Side::Left {
                1.0
            } else {
                -1.0
            };
            // truth-5 points: local coords
            for k in 0..st.owned {
                if street.truth[si][k] == 5 && k % 7 == 0 {
                    let (a, c, h) = fr.local(st.points.x[k], st.points.y[k], st.points.z[k]);
                    if sign * c > 0.0 {
                        let d = m.facade_at(a) - sign * c;
                        print!("({a:.2} d{d:.2} hg{:.3}) ", h - m.ground_at(a));
                    }
                }
            }
            println!();
        }
    }
}

#[allow(dead_code)]
fn debug3(street: &sim_eval::Street, cfg: &PipelineConfig, profile: &Profile) {
    let mut per: std::collections::BTreeMap<u16, [usize; 3]> = Default::default();
    for m in [Method::Umbral] {
        for (i, st) in street.stretches.iter().enumerate() {
            let r = umbral::detect::detect_stretch(st, cfg, profile, m);
            for (k, &l) in r.labels.iter().enumerate() {
                let e = street.entrance[i][k];
                if street.positive[i][k] {
                    per.entry(e).or_default()[if l == 5 { 0 } else { 1 }] += 1;
                } else if l == 5 {
                    per.entry(e).or_default()[2] += 1;
                }
            }
            for s in &r.steps {
                println!(
                    "  stretch {i} step {:?} h {:.3}/{:.3} w {:.2} barrier {} at {:.1},{:.1}",
                    s.side,
                    s.height_max_m,
                    s.height_median_m,
                    s.width_m,
                    s.barrier,
                    s.edge[0][0],
                    s.edge[0][1]
                );
            }
        }
    }
    for (e, v) in per {
        println!("entrance {e}: TP {} FN {} FP {}", v[0], v[1], v[2]);
    }
}

#[allow(dead_code)]
fn debug4(street: &sim_eval::Street, cfg: &PipelineConfig, profile: &Profile, si: usize) {
    let st = &street.stretches[si];
    let rois = umbral::roi::isolate(st, &cfg.roi);
    let local = umbral::roi::LocalCoords::of(st);
    for roi in &rois {
        let det = umbral::steps_umbral::detect_with_doors(st, &local, roi, cfg, &profile.step);
        let mut hist = std::collections::BTreeMap::<(i64, i64, u8), usize>::new();
        for (k, &l) in det.labels.iter().enumerate() {
            if l == 5 {
                let i = roi.idx[k] as usize;
                let t = if i < st.owned {
                    street.truth[si][i]
                } else {
                    99
                };
                *hist
                    .entry((
                        (roi.d[k] * 20.0).floor() as i64,
                        (roi.hg[k] * 100.0).floor() as i64,
                        t,
                    ))
                    .or_default() += 1;
            }
        }
        println!("{:?} {:?}", roi.report.side, hist);
    }
}

#[allow(dead_code)]
fn debug5(street: &sim_eval::Street, cfg: &PipelineConfig, profile: &Profile, ent: u16) {
    for (si, st) in street.stretches.iter().enumerate() {
        let rois = umbral::roi::isolate(st, &cfg.roi);
        let local = umbral::roi::LocalCoords::of(st);
        for roi in &rois {
            let det = umbral::steps_umbral::detect_with_doors(st, &local, roi, cfg, &profile.step);
            let mut hist = std::collections::BTreeMap::<(i64, i64, u8), usize>::new();
            let mut inroi = 0;
            for (k, &l) in det.labels.iter().enumerate() {
                let i = roi.idx[k] as usize;
                if i < st.owned && street.entrance[si][i] == ent && street.positive[si][i] {
                    inroi += 1;
                    if l != 5 {
                        *hist
                            .entry((
                                (roi.d[k] * 20.0).floor() as i64,
                                (roi.hg[k] * 20.0).floor() as i64,
                                l,
                            ))
                            .or_default() += 1;
                    }
                }
            }
            let total = (0..st.owned)
                .filter(|&i| street.entrance[si][i] == ent && street.positive[si][i])
                .count();
            if inroi > 0 || total > 0 {
                println!("stretch {si} {:?}: positives {total}, in roi {inroi}, FN by (d/5cm, hg/5cm, label) {:?}", roi.report.side, hist);
            }
        }
    }
}

/// Per-entrance diagnostics of umbral's labels: for each entrance, TP, FN
/// and FP, FPs by truth class, FNs by the label they got, and the height of
/// FP/FN points relative to the entrance's true riser points (5 mm bins).
fn diag(dir: &std::path::Path, street: &sim_eval::Street, cfg: &PipelineConfig, profile: &Profile) {
    use std::collections::BTreeMap;
    let truth: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("truth.json")).unwrap()).unwrap();
    let kinds: BTreeMap<u16, String> = truth["entrances"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| {
            (
                e["id"].as_u64().unwrap() as u16,
                format!(
                    "{} {} st {:.1} w {:.2} h {:?} pb {} vis {:?}",
                    e["kind"].as_str().unwrap(),
                    e["side"].as_str().unwrap(),
                    e["station"].as_f64().unwrap(),
                    e["width"].as_f64().unwrap(),
                    e["riser_heights"],
                    e["paper_barrier"],
                    e["riser_visible_fraction"]
                ),
            )
        })
        .collect();
    #[derive(Default)]
    struct Acc {
        tp: usize,
        fn_: usize,
        fp: usize,
        fp_cls: BTreeMap<u8, usize>,
        fn_lab: BTreeMap<u8, usize>,
        fp_dd: BTreeMap<i64, usize>,
        fn_dd: BTreeMap<i64, usize>,
    }
    let mut per: BTreeMap<u16, Acc> = BTreeMap::new();
    for (si, st) in street.stretches.iter().enumerate() {
        let rois = umbral::roi::isolate(st, &cfg.roi);
        let local = umbral::roi::LocalCoords::of(st);
        for roi in &rois {
            let det = umbral::steps_umbral::detect_with_doors(st, &local, roi, cfg, &profile.step);
            // Median d of the true riser points of each entrance in this ROI.
            let mut rd: BTreeMap<u16, Vec<f64>> = BTreeMap::new();
            for k in 0..roi.len() {
                let i = roi.idx[k] as usize;
                if i < st.owned && street.truth[si][i] == 5 {
                    rd.entry(street.entrance[si][i]).or_default().push(roi.d[k]);
                }
            }
            let rmed: BTreeMap<u16, f64> = rd
                .into_iter()
                .map(|(e, mut v)| (e, umbral::roi::percentile(&mut v, 50.0)))
                .collect();
            for (k, &l) in det.labels.iter().enumerate() {
                let i = roi.idx[k] as usize;
                if i >= st.owned {
                    continue;
                }
                let e = street.entrance[si][i];
                let pos = street.positive[si][i];
                let dd = rmed
                    .get(&e)
                    .map_or(999, |m| ((roi.d[k] - m) * 200.0).round() as i64);
                let a = per.entry(e).or_default();
                match (l == 5, pos) {
                    (true, true) => a.tp += 1,
                    (true, false) => {
                        if e == 0 && std::env::var("FP0").is_ok() {
                            println!(
                                "fp0 s{si} {:?} a {:.2} d {:.3} hg {:.3} cls {}",
                                roi.report.side, roi.a[k], roi.d[k], roi.hg[k], street.truth[si][i]
                            );
                        }
                        a.fp += 1;
                        *a.fp_cls.entry(street.truth[si][i]).or_default() += 1;
                        *a.fp_dd.entry(dd).or_default() += 1;
                    }
                    (false, true) => {
                        if std::env::var("FNE").is_ok_and(|v| v.parse() == Ok(e)) {
                            println!(
                                "fne s{si} {:?} a {:.2} d {:.3} hg {:.3} lab {l}",
                                roi.report.side, roi.a[k], roi.d[k], roi.hg[k]
                            );
                        }
                        a.fn_ += 1;
                        *a.fn_lab.entry(l).or_default() += 1;
                        *a.fn_dd.entry(dd).or_default() += 1;
                    }
                    _ => {}
                }
            }
        }
    }
    for (e, a) in per {
        if a.tp + a.fn_ + a.fp == 0 {
            continue;
        }
        println!(
            "ent {e} [{}]: TP {} FN {} FP {} fp_cls {:?} fn_lab {:?}\n    fp d-5mm {:?}\n    fn d-5mm {:?}",
            kinds.get(&e).map_or("-", |s| s.as_str()),
            a.tp, a.fn_, a.fp, a.fp_cls, a.fn_lab, a.fp_dd, a.fn_dd
        );
    }
}
