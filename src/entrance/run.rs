//! The entrance block of `umbral diagnose`, run once after the
//! cross-border merge of the steps: grouping, verdicts, statistics, the
//! entrance files and the report's input.

use std::path::{Path, PathBuf};

use super::group::{entrances, street_stats};
use super::model::{Entrance, ReportInput, StreetStats};
use crate::config::{PipelineConfig, Profile};
use crate::detectability::Detectability;
use crate::error::Result;
use crate::io::geo::Georef;
use crate::model::{Step, StretchResult};

/// What the entrance block made.
#[derive(Debug, Clone)]
pub struct EntranceRun {
    /// The entrances.
    pub entrances: Vec<Entrance>,
    /// Whole run, left, right.
    pub stats: [StreetStats; 3],
    /// Files written.
    pub files: Vec<PathBuf>,
    /// The `entrances` block of `summary.json`.
    pub summary: serde_json::Value,
    /// Everything `report.html` shows.
    pub report: ReportInput,
}

/// Most path vertices kept for the report's overview map.
const PATH_VERTICES: usize = 2000;

/// Groups, judges and writes the entrances of a run into `out`.
#[allow(clippy::too_many_arguments)]
pub fn diagnose_entrances(
    results: &[StretchResult],
    steps: &[Step],
    profile: &Profile,
    cfg: &PipelineConfig,
    geo: &Georef,
    path: &[[f64; 2]],
    title: String,
    out: &Path,
) -> Result<EntranceRun> {
    let det = Detectability::load_default()?;
    let list = entrances(results, steps, profile, &cfg.entrances, &det);
    let feet: Vec<_> = results
        .iter()
        .flat_map(|r| r.entrances.sides.iter().map(move |s| (r.stretch, s)))
        .collect();
    let foot_refs: Vec<_> = feet.iter().map(|(_, s)| *s).collect();
    let stats = street_stats(&list, &foot_refs);
    let files = crate::io::entrances_out::write_entrances(
        &list,
        geo,
        (
            cfg.entrances.osm_limited_step_m,
            profile.min_clear_width_m(),
        ),
        out,
    )?;
    let per_side: Vec<_> = feet
        .iter()
        .map(|(i, s)| {
            let md = det.min_detectable_m(s.density_pts_m2);
            serde_json::json!({
                "stretch": i,
                "side": s.side,
                "density_pts_m2": s.density_pts_m2,
                "min_detectable_m": if md.is_finite() { Some(md) } else { None },
                "facade_m": s.facade_m,
            })
        })
        .collect();
    let summary = serde_json::json!({
        "profile": profile.name,
        "run": stats[0],
        "left": stats[1],
        "right": stats[2],
        "per_stretch_side": per_side,
    });
    let step = path.len().div_ceil(PATH_VERTICES).max(1);
    let mut thin: Vec<[f64; 2]> = path.iter().step_by(step).copied().collect();
    if let (Some(l), Some(t)) = (path.last(), thin.last()) {
        if l != t {
            thin.push(*l);
        }
    }
    let report = ReportInput {
        title,
        profile: (profile.name.clone(), profile.description.clone()),
        path: thin,
        facades: feet.iter().map(|(_, s)| s.facade_line).collect(),
        entrances: list.clone(),
        stats: stats.clone(),
        crs: geo.name().to_string(),
    };
    Ok(EntranceRun {
        entrances: list,
        stats,
        files,
        summary,
        report,
    })
}
