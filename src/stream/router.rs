//! Point → stretch routing: owned buffers, overlap copies, drop counts.

use crate::model::PointColumns;
use crate::model::{point_id, Stretch, StretchFrame, StretchPoints};
use crate::trajectory::{Outside, StretchIndex};
use serde::Serialize;

/// How many points went where.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct RouteCounts {
    /// Points seen.
    pub read: u64,
    /// Points owned by some stretch.
    pub routed: u64,
    /// Copies made into neighbours' overlap buffers.
    pub overlap_copies: u64,
    /// Dropped: behind the first cutting plane.
    pub before_start: u64,
    /// Dropped: ahead of the last cutting plane.
    pub after_end: u64,
    /// Dropped: farther than `max_distance_m` from the path (or not finite).
    pub too_far: u64,
}

impl RouteCounts {
    /// Points dropped, for any reason.
    pub fn dropped(&self) -> u64 {
        self.before_start + self.after_end + self.too_far
    }
}

/// Buffers of one stretch while the cloud is read.
#[derive(Debug, Default)]
struct Buffers {
    owned: StretchPoints,
    overlap: StretchPoints,
}

/// Routes points into per-stretch buffers with a [`StretchIndex`].
#[derive(Debug)]
pub struct Router<'a> {
    index: &'a StretchIndex,
    buffers: Vec<Buffers>,
    hint: usize,
    counts: RouteCounts,
}

impl<'a> Router<'a> {
    /// A router with one empty buffer per stretch of `index`.
    pub fn new(index: &'a StretchIndex) -> Self {
        Router {
            index,
            buffers: (0..index.stretch_count())
                .map(|_| Buffers::default())
                .collect(),
            hint: 0,
            counts: RouteCounts::default(),
        }
    }

    /// Routes a chunk of file number `file`: each point goes to its owning
    /// stretch and, near a cutting plane, also to the neighbour's overlap.
    pub fn route(&mut self, file: usize, cols: &PointColumns) {
        for i in 0..cols.len() {
            let (x, y, z) = (cols.x[i], cols.y[i], cols.z[i]);
            self.counts.read += 1;
            match self.index.try_locate_near(self.hint, x, y, z) {
                Ok(loc) => {
                    self.hint = loc.stretch;
                    self.counts.routed += 1;
                    let id = point_id(file, cols.index[i]);
                    let t = cols.gps_time.get(i).copied().unwrap_or(f64::NAN);
                    self.buffers[loc.stretch].owned.push(x, y, z, t, id);
                    for j in self.index.overlap_targets(&loc).iter() {
                        self.buffers[j].overlap.push(x, y, z, t, id);
                        self.counts.overlap_copies += 1;
                    }
                }
                Err(Outside::BeforeStart) => self.counts.before_start += 1,
                Err(Outside::AfterEnd) => self.counts.after_end += 1,
                Err(Outside::TooFar) => self.counts.too_far += 1,
            }
        }
    }

    /// The counts so far.
    pub fn counts(&self) -> &RouteCounts {
        &self.counts
    }

    /// Ends routing: one [`Stretch`] per frame (owned points first, then
    /// overlap), in stretch order, and the counts.
    pub fn finish(self, frames: &[StretchFrame]) -> (Vec<Stretch>, RouteCounts) {
        let stretches = self
            .buffers
            .into_iter()
            .zip(frames)
            .map(|(b, f)| {
                let owned = b.owned.len();
                let mut points = b.owned;
                let o = b.overlap;
                points.x.extend(o.x);
                points.y.extend(o.y);
                points.z.extend(o.z);
                points.gps_time.extend(o.gps_time);
                points.id.extend(o.id);
                Stretch {
                    frame: f.clone(),
                    points,
                    owned,
                }
            })
            .collect();
        (stretches, self.counts)
    }
}
