//! The per-stretch stages composed: ROI isolation, then step detection by
//! the chosen method. This is the one function the engine calls per stretch.

use crate::config::{PipelineConfig, Profile};
use crate::model::{label, Stretch, StretchResult};

/// Which step detector to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// A faithful reproduction of Balado et al. (2018), for comparison.
    Paper,
    /// umbral's own detector (the default).
    Umbral,
}

impl std::str::FromStr for Method {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "paper" => Ok(Method::Paper),
            "umbral" => Ok(Method::Umbral),
            _ => Err(format!("unknown method {s:?} (expected umbral or paper)")),
        }
    }
}

/// Runs the stages on one stretch. Pure: no files, no threads of its own.
///
/// ROI isolation ([`crate::roi::isolate`]) on both sides, then the chosen
/// detector on each side's ROI ([`crate::steps::detect`] for `paper`,
/// [`crate::steps_umbral::detect`] for `umbral`). Labels are given for the
/// owned points; steps carry the ids of all their points (owned and
/// overlap) and are reported only when they hold at least one owned point.
/// Then the entrance candidates of each side
/// ([`crate::entrance::find::side_candidates`]: door openings, ramps, foot
/// density), grouped into entrances after the cross-border merge.
pub fn detect_stretch(
    stretch: &Stretch,
    cfg: &PipelineConfig,
    profile: &Profile,
    method: Method,
) -> StretchResult {
    let mut labels = vec![label::OUTSIDE; stretch.owned];
    let mut steps = Vec::new();
    let mut sides = Vec::new();
    let mut entrances = crate::entrance::StretchEntrances::default();
    // Local coordinates of every point, shared by the ROI isolation and the
    // entrance candidates (each would otherwise transform the whole stretch),
    // in buffers this thread reuses from one stretch to the next.
    thread_local! {
        static LOCAL: std::cell::RefCell<crate::roi::LocalCoords> = Default::default();
    }
    let mut local = LOCAL.with(|l| std::mem::take(&mut *l.borrow_mut()));
    local.fill(stretch);
    for roi in crate::roi::isolate_in(stretch, &local, &cfg.roi) {
        // The side's door openings: the thresholds of umbral's detector and
        // the spans of the entrance candidates.
        let open = crate::entrance::find::door_openings(&local, &roi, &cfg.entrances);
        let mut det = match method {
            Method::Paper => crate::steps::detect(stretch, &roi, &cfg.steps, &profile.step),
            Method::Umbral => {
                crate::steps_umbral::detect_at_openings(stretch, &roi, cfg, &profile.step, &open)
            }
        };
        // Entrance candidates (openings, ramps: label 6) at this side's foot.
        let (cands, foot) = crate::entrance::find::side_candidates_in(
            stretch,
            &local,
            &roi,
            &open,
            &det.steps,
            &mut det.labels,
            &cfg.entrances,
        );
        entrances.candidates.extend(cands);
        entrances.sides.extend(foot);
        for (k, &i) in roi.idx.iter().enumerate() {
            if let Some(l) = labels.get_mut(i as usize) {
                *l = det.labels[k];
            }
        }
        steps.extend(det.steps);
        let mut report = roi.report;
        report.vertical_points = det.vertical_points;
        sides.push(report);
    }
    LOCAL.with(|l| *l.borrow_mut() = local);
    StretchResult {
        stretch: stretch.frame.index,
        labels,
        steps,
        sides,
        entrances,
    }
}
