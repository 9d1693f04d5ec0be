//! Plain data passed between layers.
//!
//! Nothing here reads a file or spawns a thread. Coordinates are f64 world
//! coordinates in the cloud's projected CRS, in metres.

/// A chunk of points as columns (structure of arrays).
///
/// Columns are kept separate because the stages touch few attributes of many
/// points (x, y, z, time) and the writers need the rest untouched.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PointColumns {
    /// World x (easting), metres.
    pub x: Vec<f64>,
    /// World y (northing), metres.
    pub y: Vec<f64>,
    /// World z (height), metres.
    pub z: Vec<f64>,
    /// GPS time in the file's time base; NaN when the format has none.
    pub gps_time: Vec<f64>,
    /// Pulse return intensity (0 when the format has none).
    pub intensity: Vec<u16>,
    /// ASPRS classification code as stored in the file.
    pub classification: Vec<u8>,
    /// Return number (1-based; 0 when unknown).
    pub return_number: Vec<u8>,
    /// Number of returns of the pulse (0 when unknown).
    pub number_of_returns: Vec<u8>,
    /// Point source id (flight line / scanner head).
    pub point_source_id: Vec<u16>,
    /// Index of the point in its file (0-based, in file order).
    pub index: Vec<u64>,
    /// Per-point extra attributes (LAS extra bytes, PLY properties beyond
    /// x y z, text columns beyond the third), each as f64 values.
    pub extra: Vec<ExtraColumn>,
}

/// One named per-point attribute beyond the standard ones.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ExtraColumn {
    /// Field name as stored in the file (e.g. `umbral_truth`, `label`).
    pub name: String,
    /// One value per point.
    pub values: Vec<f64>,
}

impl PointColumns {
    /// Number of points held.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// True when no point is held.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Removes every point, keeping the allocations for reuse.
    pub fn clear(&mut self) {
        self.x.clear();
        self.y.clear();
        self.z.clear();
        self.gps_time.clear();
        self.intensity.clear();
        self.classification.clear();
        self.return_number.clear();
        self.number_of_returns.clear();
        self.point_source_id.clear();
        self.index.clear();
        for e in &mut self.extra {
            e.values.clear();
        }
    }

    /// The extra column called `name`, if there is one.
    pub fn extra(&self, name: &str) -> Option<&[f64]> {
        self.extra
            .iter()
            .find(|e| e.name == name)
            .map(|e| e.values.as_slice())
    }

    /// Reserves room for `n` more points in every column.
    pub fn reserve(&mut self, n: usize) {
        self.x.reserve(n);
        self.y.reserve(n);
        self.z.reserve(n);
        self.gps_time.reserve(n);
        self.intensity.reserve(n);
        self.classification.reserve(n);
        self.return_number.reserve(n);
        self.number_of_returns.reserve(n);
        self.point_source_id.reserve(n);
        self.index.reserve(n);
    }
}

/// An axis-aligned 3-D box, metres.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Bounds3 {
    /// Minimum corner (x, y, z).
    pub min: [f64; 3],
    /// Maximum corner (x, y, z).
    pub max: [f64; 3],
}

impl Bounds3 {
    /// An empty box that any point will grow.
    pub fn empty() -> Self {
        Bounds3 {
            min: [f64::INFINITY; 3],
            max: [f64::NEG_INFINITY; 3],
        }
    }

    /// True when no point has been added.
    pub fn is_empty(&self) -> bool {
        (0..3).any(|i| self.min[i] > self.max[i])
    }

    /// Grows the box to hold `p`.
    pub fn grow(&mut self, p: [f64; 3]) {
        for (i, v) in p.iter().enumerate() {
            self.min[i] = self.min[i].min(*v);
            self.max[i] = self.max[i].max(*v);
        }
    }
}
