//! When a stretch may be closed: the engine's proof that no later point can
//! fall in it.
//!
//! Two facts are combined, both conservative:
//!
//! - **Files.** The header bounds of each input say which stretches it may
//!   hold points for (the stretch's plan box, padded). A stretch none of
//!   whose files is still to be read is complete. Files are read in the
//!   order of the first stretch they touch, so spatial tiles given in any
//!   order are read along the street and close its stretches behind them.
//! - **Time.** Within a file whose points have so far come in time order
//!   (mobile scanning writes them so), once the GPS time is past the moment
//!   the scanner reached `station_end + overlap_m + max_distance_m`, no
//!   later point of that file can lie in the stretch or in its overlap: a
//!   point is kept only within `max_distance_m` of the path, and the
//!   scanner sees it at most that far along the path from where it stands
//!   (scan planes within 45° of the perpendicular to travel). The time is
//!   the latest exit time of the stretches up to that station, so a stop
//!   on the way only delays the closing.
//!
//! A stretch closes when every file that may hold its points is done, or
//! when the only one left is the file being read and the time rule holds
//! for it. A trajectory without time, or a file that goes back in time,
//! leaves the file rule alone (stretches close spatially, as files end).

use crate::model::{Bounds3, StretchFrame};
use crate::trajectory::SegmentParams;

/// Why a stretch could be closed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Closing {
    /// Not yet.
    No,
    /// Every file that may hold its points has been read.
    Files,
    /// The time stream of the file being read is past it.
    Time,
}

/// The file being read and how far its time-ordered stream has come.
#[derive(Debug, Clone, Copy)]
pub struct Cursor {
    /// Input number (position on the command line).
    pub file: usize,
    /// GPS time (cloud base) below which no later point of the file falls,
    /// or `None` when its points are not in time order.
    pub watermark: Option<f64>,
    /// Seconds to add to trajectory times to bring them into the cloud's
    /// base.
    pub shift_s: f64,
}

/// The closing rules of one run.
#[derive(Debug, Clone)]
pub struct Schedule {
    files_of: Vec<Vec<u32>>,
    t_close: Vec<Option<f64>>,
    done: Vec<bool>,
    order: Vec<usize>,
}

/// The plan box of a stretch's points and overlap, padded by `pad`.
fn stretch_box(f: &StretchFrame, pad: f64) -> [f64; 4] {
    [
        f.origin[0].min(f.end[0]) - pad,
        f.origin[1].min(f.end[1]) - pad,
        f.origin[0].max(f.end[0]) + pad,
        f.origin[1].max(f.end[1]) + pad,
    ]
}

fn touches(b: &Option<Bounds3>, r: [f64; 4]) -> bool {
    match b {
        // No header bounds: the file may hold anything.
        None => true,
        Some(b) if b.is_empty() => false,
        Some(b) => b.min[0] <= r[2] && r[0] <= b.max[0] && b.min[1] <= r[3] && r[1] <= b.max[1],
    }
}

impl Schedule {
    /// The schedule of `frames` (trajectory time base) for inputs with
    /// header `bounds`.
    pub fn new(frames: &[StretchFrame], bounds: &[Option<Bounds3>], p: &SegmentParams) -> Self {
        // Points of a stretch lie within max_distance_m of its chord's
        // line, between its two cutting planes, and its overlap within
        // overlap_m beyond them. At a bend a plane is the bisector of two
        // chords, so the region reaches past the chord's end node by
        // max_distance_m / cos(half the turn): at most 1.5 max_distance_m
        // for turns up to 96°, which city streets do not exceed between
        // two nodes a few metres apart.
        let pad = 1.5 * p.max_distance_m + p.overlap_m;
        let files_of: Vec<Vec<u32>> = frames
            .iter()
            .map(|f| {
                let r = stretch_box(f, pad);
                (0..bounds.len())
                    .filter(|&k| touches(&bounds[k], r))
                    .map(|k| k as u32)
                    .collect()
            })
            .collect();
        let n = frames.len();
        let last_station = frames.last().map_or(0.0, |f| f.station_end);
        let mut t_close = Vec::with_capacity(n);
        for (i, f) in frames.iter().enumerate() {
            let reach = f.station_end + p.overlap_m + p.max_distance_m;
            if reach >= last_station {
                // The scanner never provably leaves it behind: close it when
                // the files end.
                t_close.push(None);
                continue;
            }
            let mut t = f.t_exit;
            for g in &frames[i + 1..] {
                if g.station_start >= reach {
                    break;
                }
                t = match (t, g.t_exit) {
                    (Some(a), Some(b)) => Some(a.max(b)),
                    _ => None,
                };
            }
            t_close.push(t);
        }
        // Read order: by the first stretch whose chord (with its overlap)
        // the file's bounds reach, so that pieces and tiles are read along
        // the street whatever their order on the command line.
        let first: Vec<usize> = (0..bounds.len())
            .map(|k| {
                let near = frames
                    .iter()
                    .position(|f| touches(&bounds[k], stretch_box(f, p.overlap_m)));
                let any = files_of.iter().position(|fs| fs.contains(&(k as u32)));
                near.or(any).unwrap_or(usize::MAX)
            })
            .collect();
        let mut order: Vec<usize> = (0..bounds.len()).collect();
        order.sort_by_key(|&k| (first[k], k));
        Schedule {
            files_of,
            t_close,
            done: vec![false; bounds.len()],
            order,
        }
    }

    /// The order in which to read the inputs.
    pub fn read_order(&self) -> &[usize] {
        &self.order
    }

    /// Marks input `file` as read to its end.
    pub fn file_done(&mut self, file: usize) {
        self.done[file] = true;
    }

    /// Inputs whose header bounds reach stretch `i`.
    pub fn files_of(&self, i: usize) -> &[u32] {
        &self.files_of[i]
    }

    /// Whether stretch `i` may be closed now, with `cur` the file being
    /// read (None between files).
    pub fn can_close(&self, i: usize, cur: Option<Cursor>) -> Closing {
        let mut pending = self.files_of[i]
            .iter()
            .map(|&k| k as usize)
            .filter(|&k| !self.done[k]);
        let Some(k) = pending.next() else {
            return Closing::Files;
        };
        if pending.next().is_some() {
            return Closing::No;
        }
        match (cur, self.t_close[i]) {
            (Some(c), Some(t)) if c.file == k && c.watermark.is_some_and(|w| w > t + c.shift_s) => {
                Closing::Time
            }
            _ => Closing::No,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(i: usize) -> StretchFrame {
        let x0 = 5.0 * i as f64;
        StretchFrame {
            index: i,
            origin: [x0, 0.0, 0.0],
            end: [x0 + 5.0, 0.0, 0.0],
            v: [1.0, 0.0, 0.0],
            w: [0.0, 1.0, 0.0],
            u: [0.0, 0.0, 1.0],
            station_start: x0,
            station_end: x0 + 5.0,
            t_enter: Some(x0),
            t_exit: Some(x0 + 5.0),
        }
    }

    fn bounds(x0: f64, x1: f64) -> Option<Bounds3> {
        Some(Bounds3 {
            min: [x0, -10.0, 0.0],
            max: [x1, 10.0, 5.0],
        })
    }

    fn params() -> SegmentParams {
        SegmentParams {
            max_distance_m: 4.0,
            overlap_m: 1.0,
            ..SegmentParams::default()
        }
    }

    #[test]
    fn time_closes_behind_the_scanner_and_files_close_the_rest() {
        let frames: Vec<StretchFrame> = (0..20).map(frame).collect();
        let s = Schedule::new(&frames, &[bounds(0.0, 100.0)], &params());
        let at = |w: f64| {
            Some(Cursor {
                file: 0,
                watermark: Some(w),
                shift_s: 0.0,
            })
        };
        // Stretch 0 ends at station 5; reach 10 is reached at t = 10 (the
        // exit time of the stretch starting before station 10).
        assert_eq!(s.can_close(0, at(9.9)), Closing::No);
        assert_eq!(s.can_close(0, at(10.1)), Closing::Time);
        // Not in time order: only the end of the file closes.
        let unordered = Some(Cursor {
            file: 0,
            watermark: None,
            shift_s: 0.0,
        });
        assert_eq!(s.can_close(0, unordered), Closing::No);
        // The last stretches wait for the end of the file.
        assert_eq!(s.can_close(19, at(1e9)), Closing::No);
        let mut s = s;
        s.file_done(0);
        assert_eq!(s.can_close(19, None), Closing::Files);
    }

    #[test]
    fn tiles_are_read_along_the_street_and_close_their_stretches() {
        let frames: Vec<StretchFrame> = (0..20).map(frame).collect();
        let b = [bounds(75.0, 100.0), bounds(0.0, 25.0), bounds(25.0, 75.0)];
        let mut s = Schedule::new(&frames, &b, &params());
        assert_eq!(s.read_order(), &[1, 2, 0]);
        s.file_done(1);
        // Stretch 0 (0-5 m) lies in tile 1 only (pad 1.5 * 4 + 1 = 7 m).
        assert_eq!(s.can_close(0, None), Closing::Files);
        // Stretch 4 (20-25 m) also reaches tile 2.
        assert_eq!(s.can_close(4, None), Closing::No);
        s.file_done(2);
        assert_eq!(s.can_close(4, None), Closing::Files);
        assert_eq!(s.can_close(19, None), Closing::No);
    }
}
