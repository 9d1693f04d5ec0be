//! Labels of the labelled points only, in a sorted id map.
//!
//! Most points of a street are outside every ROI (label 0), and the
//! writing pass needs the label of each point it copies. One byte per input
//! point held for the whole run would grow with the cloud (100 MB per 100 M
//! points); this map holds the labelled points only, each as one `u64`
//! (`id << 8 | label`), so it costs 8 bytes per ROI point and nothing for
//! the rest. Sorted, it answers a look-up by binary search and gives each
//! file's labels in file order for the writing pass.
//!
//! When the raw records of the labelled points are carried to an on-disk
//! spool with their labels ([`super::carry`]), the map need not hold every
//! labelled point: [`LabelStore::steps_only`] keeps the points of steps
//! only (labels 5, 7 and 8, the only ones the border merge and the
//! detectability demotion change after the pass) and counts the others per
//! label. Its memory is then that of the step points, a small share of the
//! ROI, and the writing pass takes each point's label from the spool unless
//! it is a step point ([`LabelStore::resolve`]).

use crate::model::label;

/// Bits of a point id (file index and index in file, see
/// [`crate::model::point_id`]) that fit beside the label in one `u64`.
const ID_BITS: u32 = 56;

/// The labels of labelled points, by point id.
#[derive(Debug, Clone, Default)]
pub struct LabelStore {
    /// `id << 8 | label`; sorted once [`LabelStore::seal`] has run.
    keys: Vec<u64>,
    sealed: bool,
    /// Only step points are kept (see [`LabelStore::steps_only`]).
    steps_only: bool,
    /// Points pushed but not kept, per label (index = code).
    counted: Vec<u64>,
}

/// Labels that can change once every stretch is done: a narrow step (7)
/// joined across a border becomes a barrier (5), a barrier below the
/// detectable height becomes 8.
fn may_change(l: u8) -> bool {
    matches!(
        l,
        label::NARROW_STEP | label::BARRIER_STEP | label::BELOW_DETECTABLE
    )
}

impl LabelStore {
    /// A store that keeps the points of steps only (labels 5, 7, 8) and
    /// counts the other labelled points: for runs whose labels are carried
    /// beside the records (the spool), where the writing pass needs only
    /// the labels that changed after the pass ([`LabelStore::resolve`]).
    pub fn steps_only() -> Self {
        LabelStore {
            steps_only: true,
            ..LabelStore::default()
        }
    }

    /// Records `label` (non-zero) for point `id`; label 0 is not stored.
    pub fn push(&mut self, id: u64, l: u8) {
        debug_assert!(id < (1u64 << ID_BITS));
        if l == label::OUTSIDE {
            return;
        }
        if self.steps_only && !may_change(l) {
            let at = usize::from(l);
            if at >= self.counted.len() {
                self.counted.resize(at + 1, 0);
            }
            self.counted[at] += 1;
            return;
        }
        self.keys.push((id << 8) | u64::from(l));
        self.sealed = false;
    }

    /// The final label of point `id`, whose label at the end of the pass
    /// was `carried` (as spooled with its record): the stored label for a
    /// step point, `carried` for the others in a steps-only store.
    pub fn resolve(&self, id: u64, carried: u8) -> u8 {
        if self.steps_only && !may_change(carried) {
            carried
        } else {
            self.get(id)
        }
    }

    /// Sorts the map; needed before look-ups. Each id is stored once (a
    /// point is owned by one stretch), so sorting by key sorts by id.
    pub fn seal(&mut self) {
        if !self.sealed {
            self.keys.sort_unstable();
            self.sealed = true;
        }
    }

    /// Number of labelled points (kept or counted).
    pub fn len(&self) -> usize {
        self.keys.len() + self.counted.iter().sum::<u64>() as usize
    }

    /// True when no point is labelled.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Number of points whose label is kept in the map.
    pub fn kept(&self) -> usize {
        self.keys.len()
    }

    /// Bytes held (the memory this map costs).
    pub fn bytes(&self) -> usize {
        self.keys.capacity() * std::mem::size_of::<u64>()
    }

    fn position(&self, id: u64) -> Result<usize, usize> {
        debug_assert!(self.sealed);
        self.keys.binary_search_by(|k| (k >> 8).cmp(&id))
    }

    /// The label of point `id` (0 when it has none). In a steps-only
    /// store, exact for step points only: any other gives 0.
    pub fn get(&self, id: u64) -> u8 {
        self.position(id)
            .map_or(label::OUTSIDE, |p| (self.keys[p] & 0xff) as u8)
    }

    /// Changes the label of a labelled point (no effect on an unlabelled
    /// one, which would break the order).
    pub fn set(&mut self, id: u64, l: u8) {
        if let Ok(p) = self.position(id) {
            self.keys[p] = (id << 8) | u64::from(l);
        }
    }

    /// Count of labelled points per label code (index = code; index 0 is
    /// left at 0).
    pub fn per_label(&self) -> Vec<u64> {
        let mut out = vec![0u64; 8];
        if out.len() < self.counted.len() {
            out.resize(self.counted.len(), 0);
        }
        for (o, c) in out.iter_mut().zip(&self.counted) {
            *o += c;
        }
        for k in &self.keys {
            let l = (k & 0xff) as usize;
            if l >= out.len() {
                out.resize(l + 1, 0);
            }
            out[l] += 1;
        }
        out
    }

    /// A cursor over the labels of file `file`, for reading its points in
    /// file order (a store holding every labelled point: not steps-only).
    pub fn file_cursor(&self, file: usize) -> FileLabels<'_> {
        debug_assert!(!self.steps_only);
        let lo = crate::model::point_id(file, 0);
        let hi = crate::model::point_id(file + 1, 0);
        let a = self.keys.partition_point(|k| (k >> 8) < lo);
        let b = self.keys.partition_point(|k| (k >> 8) < hi);
        FileLabels {
            keys: &self.keys[a..b],
            at: 0,
        }
    }
}

/// The labels of one file's points, looked up in increasing index order.
#[derive(Debug, Clone)]
pub struct FileLabels<'a> {
    keys: &'a [u64],
    at: usize,
}

impl FileLabels<'_> {
    /// True when the file has at least one point whose label satisfies
    /// `keep`.
    pub fn any(&self, keep: impl Fn(u8) -> bool) -> bool {
        self.keys.iter().any(|k| keep((k & 0xff) as u8))
    }

    /// The label of the point at `index` in the file. Calls must come with
    /// non-decreasing indices (file order); a smaller index than the last
    /// falls back to a binary search.
    pub fn label_at(&mut self, index: u64) -> u8 {
        let low = |k: u64| (k >> 8) & ((1u64 << 40) - 1);
        if self.at > 0 && self.at <= self.keys.len() && low(self.keys[self.at - 1]) >= index {
            self.at = self.keys.partition_point(|k| low(*k) < index);
        }
        while self.at < self.keys.len() && low(self.keys[self.at]) < index {
            self.at += 1;
        }
        match self.keys.get(self.at) {
            Some(k) if low(*k) == index => (k & 0xff) as u8,
            _ => label::OUTSIDE,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::point_id;

    #[test]
    fn stores_only_labelled_points_and_finds_them() {
        let mut s = LabelStore::default();
        s.push(point_id(1, 5), 3);
        s.push(point_id(0, 9), 5);
        s.push(point_id(0, 2), 0);
        s.push(point_id(0, 1), 1);
        s.seal();
        assert_eq!(s.len(), 3);
        assert_eq!(s.get(point_id(0, 9)), 5);
        assert_eq!(s.get(point_id(0, 2)), 0);
        assert_eq!(s.get(point_id(1, 5)), 3);
        s.set(point_id(0, 9), 7);
        assert_eq!(s.get(point_id(0, 9)), 7);
        assert_eq!(s.per_label()[7], 1);
        let mut c = s.file_cursor(0);
        let got: Vec<u8> = (0..12).map(|i| c.label_at(i)).collect();
        assert_eq!(got, vec![0, 1, 0, 0, 0, 0, 0, 0, 0, 7, 0, 0]);
        assert_eq!(c.label_at(1), 1);
        let mut c1 = s.file_cursor(1);
        assert_eq!(c1.label_at(5), 3);
        assert!(c1.any(|l| l == 3));
        assert!(!s.file_cursor(2).any(|_| true));
    }

    #[test]
    fn a_steps_only_store_keeps_step_points_and_counts_the_rest() {
        let mut s = LabelStore::steps_only();
        s.push(point_id(0, 1), label::ROI);
        s.push(point_id(0, 2), label::ROI_GROUND);
        s.push(point_id(0, 3), label::NARROW_STEP);
        s.push(point_id(0, 4), label::BARRIER_STEP);
        s.push(point_id(0, 5), label::OUTSIDE);
        s.push(point_id(0, 6), label::ROI_GROUND);
        s.seal();
        assert_eq!(s.len(), 5);
        assert_eq!(s.kept(), 2);
        s.set(point_id(0, 3), label::BARRIER_STEP);
        s.set(point_id(0, 4), label::BELOW_DETECTABLE);
        assert_eq!(s.resolve(point_id(0, 1), label::ROI), label::ROI);
        assert_eq!(
            s.resolve(point_id(0, 3), label::NARROW_STEP),
            label::BARRIER_STEP
        );
        assert_eq!(
            s.resolve(point_id(0, 4), label::BARRIER_STEP),
            label::BELOW_DETECTABLE
        );
        assert_eq!(s.get(point_id(0, 2)), label::OUTSIDE);
        let per = s.per_label();
        assert_eq!(per[1], 1);
        assert_eq!(per[2], 2);
        assert_eq!(per[5], 1);
        assert_eq!(per[7], 0);
        assert_eq!(per[8], 1);
        // A full store resolves from its own map whatever was carried.
        let mut f = LabelStore::default();
        f.push(point_id(0, 1), label::ROI);
        f.seal();
        assert_eq!(f.resolve(point_id(0, 1), label::ROI_GROUND), label::ROI);
    }
}
