//! GPS time bases: telling them apart and converting between them.
//!
//! LAS files count GPS time either in seconds of the GPS week or as adjusted
//! standard GPS time (GPS seconds since 1980-01-06 minus 1e9, global encoding
//! bit 0). Trajectories come from navigation software that may use either,
//! full GPS seconds, or Unix time. A trajectory and a cloud in different bases
//! never overlap in time, which would silently drop every point; this module
//! recognises the base from the values and converts where the GPS week can be
//! known from one side.

#![deny(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing)]

use crate::io::GpsTimeType;
use serde::Serialize;

/// Seconds in a GPS week.
pub const WEEK_S: f64 = 604_800.0;
/// Offset of adjusted standard GPS time.
pub const ADJUSTED_OFFSET_S: f64 = 1e9;
/// Unix time of the GPS epoch (1980-01-06T00:00:00Z).
pub const GPS_EPOCH_UNIX_S: f64 = 315_964_800.0;
/// GPS − UTC in seconds since 2017-01-01 (no leap second has been added
/// since).
pub const GPS_UTC_LEAP_S: f64 = 18.0;

/// A time base recognised from values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum TimeBase {
    /// Seconds of the GPS week.
    WeekSeconds,
    /// Adjusted standard GPS time.
    AdjustedStandard,
    /// Seconds too large for either: full GPS seconds or Unix time.
    Absolute,
    /// Values that fit no known base.
    Unknown,
}

impl TimeBase {
    /// The base in words.
    pub fn describe(self) -> &'static str {
        match self {
            TimeBase::WeekSeconds => "GPS week seconds",
            TimeBase::AdjustedStandard => "adjusted standard GPS time",
            TimeBase::Absolute => "full GPS or Unix seconds",
            TimeBase::Unknown => "an unknown time base",
        }
    }
}

impl From<GpsTimeType> for TimeBase {
    fn from(t: GpsTimeType) -> Self {
        match t {
            GpsTimeType::WeekSeconds => TimeBase::WeekSeconds,
            GpsTimeType::AdjustedStandard => TimeBase::AdjustedStandard,
        }
    }
}

/// Recognises the base of times spanning `[min, max]`.
pub fn classify(min: f64, max: f64) -> TimeBase {
    if !(min.is_finite() && max.is_finite()) {
        TimeBase::Unknown
    } else if min >= 0.0 && max <= WEEK_S + 3600.0 {
        TimeBase::WeekSeconds
    } else if min > -ADJUSTED_OFFSET_S && max < ADJUSTED_OFFSET_S {
        TimeBase::AdjustedStandard
    } else if min >= ADJUSTED_OFFSET_S && max < 4e9 {
        TimeBase::Absolute
    } else {
        TimeBase::Unknown
    }
}

/// The outcome of matching a trajectory's time base to a cloud's.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Reconciled {
    /// The trajectory's time range expressed in the cloud's base.
    pub trajectory_range: [f64; 2],
    /// Seconds to add to trajectory times to bring them into the cloud's
    /// base (0 when they already agree). For week-seconds clouds this holds
    /// within one week.
    pub shift_s: f64,
    /// True when the bases differed and a conversion was applied.
    pub converted: bool,
    /// A sentence for the user.
    pub note: String,
}

fn overlaps(a: [f64; 2], b: [f64; 2]) -> bool {
    a[0] <= b[1] && b[0] <= a[1]
}

/// Brings the trajectory's time range into the cloud's time base where that
/// can be done without guessing, and says what was found.
pub fn reconcile(cloud_type: Option<GpsTimeType>, cloud: [f64; 2], traj: [f64; 2]) -> Reconciled {
    let cb_values = classify(cloud[0], cloud[1]);
    let tb = classify(traj[0], traj[1]);
    let mut header_note = String::new();
    let cb = match cloud_type.map(TimeBase::from) {
        Some(h) if h != cb_values && cb_values != TimeBase::Unknown => {
            header_note = format!(
                " (the header says {}, but the point times look like {})",
                h.describe(),
                cb_values.describe()
            );
            cb_values
        }
        Some(h) => h,
        None => cb_values,
    };
    let same = |shift: f64, note: String| Reconciled {
        trajectory_range: [traj[0] + shift, traj[1] + shift],
        shift_s: shift,
        converted: shift != 0.0,
        note,
    };
    if cb == tb {
        return same(
            0.0,
            format!(
                "cloud and trajectory both use {}{header_note}",
                cb.describe()
            ),
        );
    }
    let mut candidates: Vec<(f64, String)> = Vec::new();
    match (cb, tb) {
        (TimeBase::WeekSeconds, TimeBase::AdjustedStandard) => {
            let week = ((traj[0] + ADJUSTED_OFFSET_S) / WEEK_S).floor();
            candidates.push((
                ADJUSTED_OFFSET_S - week * WEEK_S,
                format!("trajectory in adjusted standard GPS time converted to week seconds of GPS week {week}"),
            ));
        }
        (TimeBase::AdjustedStandard, TimeBase::WeekSeconds) => {
            let week = ((cloud[0] + ADJUSTED_OFFSET_S) / WEEK_S).floor();
            for w in [week, week - 1.0, week + 1.0] {
                candidates.push((
                    w * WEEK_S - ADJUSTED_OFFSET_S,
                    format!("trajectory in GPS week seconds placed in GPS week {w} (taken from the cloud's times) and converted to adjusted standard GPS time"),
                ));
            }
        }
        (TimeBase::AdjustedStandard, TimeBase::Absolute) => {
            candidates.push((
                -ADJUSTED_OFFSET_S,
                "trajectory in full GPS seconds: 1e9 s subtracted to match the cloud's adjusted standard GPS time".into(),
            ));
            candidates.push((
                -GPS_EPOCH_UNIX_S + GPS_UTC_LEAP_S - ADJUSTED_OFFSET_S,
                "trajectory in Unix time: converted to adjusted standard GPS time (18 leap seconds)".into(),
            ));
        }
        (TimeBase::WeekSeconds, TimeBase::Absolute) => {
            for (off, what) in [
                (0.0, "full GPS seconds"),
                (-GPS_EPOCH_UNIX_S + GPS_UTC_LEAP_S, "Unix time"),
            ] {
                let gps = traj[0] + off;
                let week = (gps / WEEK_S).floor();
                candidates.push((
                    off - week * WEEK_S,
                    format!("trajectory in {what} converted to week seconds of GPS week {week}"),
                ));
            }
        }
        _ => {}
    }
    for (shift, note) in &candidates {
        if overlaps(cloud, [traj[0] + shift, traj[1] + shift]) {
            return same(*shift, format!("{note}{header_note}"));
        }
    }
    same(
        0.0,
        format!(
            "time bases differ: the cloud uses {}{header_note}, the trajectory {}; {}",
            cb.describe(),
            tb.describe(),
            if candidates.is_empty() {
                "no conversion is known between them"
            } else {
                "no conversion makes them overlap"
            }
        ),
    )
}

/// Civil date-time (UTC) of an adjusted standard GPS time, as
/// "YYYY-MM-DD HH:MM:SS UTC".
pub fn adjusted_to_utc_string(t: f64) -> String {
    let unix = t + ADJUSTED_OFFSET_S + GPS_EPOCH_UNIX_S - GPS_UTC_LEAP_S;
    let secs = unix.floor() as i64;
    let days = secs.div_euclid(86_400);
    let rem = secs.rem_euclid(86_400);
    let (y, m, d) = civil_from_days(days);
    format!(
        "{y:04}-{m:02}-{d:02} {:02}:{:02}:{:02} UTC",
        rem / 3600,
        (rem % 3600) / 60,
        rem % 60
    )
}

/// Proleptic Gregorian date from days since 1970-01-01 (H. Hinnant's
/// well-known algorithm).
fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let y = yoe + era * 400;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    (if m <= 2 { y + 1 } else { y }, m, d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn classifies_ranges() {
        assert_eq!(classify(1000.0, 2000.0), TimeBase::WeekSeconds);
        assert_eq!(classify(4.5e8, 4.5e8 + 100.0), TimeBase::AdjustedStandard);
        assert_eq!(classify(1.45e9, 1.45e9 + 10.0), TimeBase::Absolute);
        assert_eq!(classify(f64::NAN, 1.0), TimeBase::Unknown);
    }

    #[test]
    fn gps_epoch_plus_1e9_is_september_2011() {
        // GPS second 1e9 is 2011-09-14 01:46:40 GPS = 01:46:25 UTC (15 leap s
        // then; we apply today's 18, so 01:46:22).
        assert_eq!(adjusted_to_utc_string(0.0), "2011-09-14 01:46:22 UTC");
    }

    #[test]
    fn week_seconds_trajectory_is_placed_in_the_clouds_week() {
        let week = 2400.0;
        let t0 = week * WEEK_S + 12_345.0 - ADJUSTED_OFFSET_S;
        let r = reconcile(
            Some(GpsTimeType::AdjustedStandard),
            [t0, t0 + 60.0],
            [12_340.0, 12_420.0],
        );
        assert!(r.converted, "{r:?}");
        assert!((r.trajectory_range[0] - (t0 - 5.0)).abs() < 1e-6);
        assert!(r.note.contains("week 2400"));
    }

    #[test]
    fn adjusted_trajectory_is_converted_to_week_seconds() {
        let t0 = 2400.0 * WEEK_S + 500.0 - ADJUSTED_OFFSET_S;
        let r = reconcile(
            Some(GpsTimeType::WeekSeconds),
            [500.0, 560.0],
            [t0, t0 + 60.0],
        );
        assert!(r.converted);
        assert!((r.trajectory_range[0] - 500.0).abs() < 1e-6);
    }

    #[test]
    fn full_gps_and_unix_trajectories_are_recognised() {
        let c0 = 4.5e8;
        let r = reconcile(
            Some(GpsTimeType::AdjustedStandard),
            [c0, c0 + 10.0],
            [c0 + 1e9, c0 + 1e9 + 10.0],
        );
        assert!(r.converted && r.note.contains("full GPS"), "{r:?}");
        let unix = c0 + ADJUSTED_OFFSET_S + GPS_EPOCH_UNIX_S - GPS_UTC_LEAP_S;
        let r = reconcile(
            Some(GpsTimeType::AdjustedStandard),
            [c0, c0 + 10.0],
            [unix, unix + 10.0],
        );
        assert!(r.converted && r.note.contains("Unix"), "{r:?}");
    }

    #[test]
    fn same_base_is_left_alone_and_disjoint_is_explained() {
        let r = reconcile(Some(GpsTimeType::WeekSeconds), [10.0, 20.0], [5.0, 25.0]);
        assert!(!r.converted && r.shift_s == 0.0);
        let r = reconcile(
            Some(GpsTimeType::WeekSeconds),
            [10.0, 20.0],
            [-5e9, -5e9 + 1.0],
        );
        assert!(!r.converted);
        assert!(r.note.contains("time bases differ"), "{}", r.note);
    }
}
