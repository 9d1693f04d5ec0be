//! Point → stretch assignment: [`StretchIndex`] (documented there, as
//! this module is private).

use super::{CuttingPlane, Segmentation, Side};

/// Where a point lies relative to the stretches.
///
/// Coordinates are f64 metres relative to the stretch origin. They are
/// transient (computed per point and used at once), and f64 keeps the
/// plane tests exact with world coordinates of millions of metres; a stage
/// that stores many of them may narrow them to f32 (a few µm at 50 m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Location {
    /// Index of the stretch that owns the point.
    pub stretch: usize,
    /// Coordinate along `v` (with the street's slope) from the origin.
    pub along: f64,
    /// Coordinate along `w` (horizontal, positive to the left).
    pub across: f64,
    /// Coordinate along `u` (up, tilted with the slope).
    pub up: f64,
    /// Plan distance from the path: from the line of the stretch's chord,
    /// i.e. `|across|`. Continuous across joints, since a joint plane is the
    /// bisector of its two chords.
    pub distance: f64,
    /// Side of the street, from the sign of `across`.
    pub side: Side,
    /// Horizontal distance ahead of the stretch's start plane (≥ 0).
    pub from_start: f64,
    /// Horizontal distance behind the stretch's end plane (> 0, or ≥ 0 for
    /// the last stretch).
    pub to_end: f64,
}

/// Why a point belongs to no stretch (for the engine's counters).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize)]
pub enum Outside {
    /// Behind the first plane, within `max_distance_m` of the first vector's
    /// line.
    BeforeStart,
    /// Ahead of the last plane, within `max_distance_m` of the last vector's
    /// line.
    AfterEnd,
    /// Farther than `max_distance_m` from the path. Also: non-finite
    /// coordinates, and the rare point within reach of the path that no
    /// stretch accepts (on the inside of a bend tighter than
    /// `max_distance_m`, past where its cutting planes cross).
    TooFar,
}

/// Stretches beyond a cutting plane that a point is close to, so it should
/// also be copied into their overlap buffers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct OverlapTargets {
    /// The previous stretch, when the point is near the start plane.
    pub previous: Option<usize>,
    /// The next stretch, when the point is near the end plane.
    pub next: Option<usize>,
}

impl OverlapTargets {
    /// True when the point is context for no other stretch.
    pub fn is_empty(&self) -> bool {
        self.previous.is_none() && self.next.is_none()
    }

    /// The target stretches, previous first.
    pub fn iter(&self) -> impl Iterator<Item = usize> {
        self.previous.into_iter().chain(self.next)
    }
}

/// Per-stretch data the hot loop reads, packed together.
#[derive(Debug, Clone, Copy)]
struct Rec {
    origin: [f64; 3],
    v: [f64; 3],
    w: [f64; 2],
    u: [f64; 3],
}

/// What the acceptance test of one stretch found.
#[derive(Debug, Clone, Copy)]
struct Hit {
    from_start: f64,
    end: f64,
    across: f64,
}

/// Uniform grid over the plan, each cell listing candidate stretches
/// (compressed rows: `items[starts[c]..starts[c + 1]]`, ascending).
#[derive(Debug, Clone)]
struct Grid {
    x0: f64,
    y0: f64,
    inv_cell: f64,
    nx: usize,
    ny: usize,
    starts: Vec<u32>,
    items: Vec<u32>,
}

impl Grid {
    #[inline]
    fn candidates(&self, x: f64, y: f64) -> &[u32] {
        let fx = (x - self.x0) * self.inv_cell;
        let fy = (y - self.y0) * self.inv_cell;
        // Also false for NaN.
        if !(fx >= 0.0 && fy >= 0.0 && fx < self.nx as f64 && fy < self.ny as f64) {
            return &[];
        }
        let c = fy as usize * self.nx + fx as usize;
        // c < nx * ny, and starts has nx * ny + 1 entries.
        let (Some(&a), Some(&b)) = (self.starts.get(c), self.starts.get(c + 1)) else {
            return &[];
        };
        self.items.get(a as usize..b as usize).unwrap_or(&[])
    }
}

/// Cap on grid cells (4 M cells: 16 MB of row starts); a larger plan gets
/// coarser cells.
const MAX_CELLS: f64 = 4_194_304.0;

/// Slack used when registering regions in cells and when deciding that two
/// regions overlap, metres. Only makes the index more conservative (more
/// candidates), never less correct.
const EPS: f64 = 1e-4;

/// Finds the stretch that owns any world point.
///
/// A point belongs to stretch `i` when it is on or ahead of plane `i`,
/// strictly behind plane `i + 1` (on or behind it for the last stretch) and
/// at most `max_distance_m` in plan from the line of the stretch's chord
/// (`|across| <= max_distance_m`). Consecutive stretches evaluate their
/// shared plane identically, so they never both take a point. Stretches
/// that are not neighbours can both accept a point only where the path comes
/// back near itself (a street driven twice, the inside of a bend tighter than
/// `max_distance_m`); there the stretch with the smallest `|across|` wins,
/// and the lower index on a tie. Every point is thus given to exactly one
/// stretch or to none.
///
/// Speed: a uniform grid over the plan lists in each cell the few stretches
/// whose region (a convex polygon: the two half-planes cut by the
/// `±max_distance_m` band) overlaps the cell. A stretch whose region
/// overlaps no other region than its two neighbours' is *exclusive*: when it
/// accepts a point, no other stretch can. [`StretchIndex::locate`] tests the
/// candidates of the point's cell (about two) and stops at the first exclusive
/// one that accepts it; [`StretchIndex::locate_near`] first tries the hint
/// and its two neighbours, answering without the grid when one of them is
/// exclusive and accepts the point. Both give the same answer for every
/// point.
#[derive(Debug, Clone)]
pub struct StretchIndex {
    planes: Vec<CuttingPlane>,
    recs: Vec<Rec>,
    exclusive: Vec<bool>,
    grid: Grid,
    max_distance: f64,
    overlap_m: f64,
}

impl StretchIndex {
    /// Builds the index of `seg`, with its `max_distance_m` and `overlap_m`.
    pub fn new(seg: &Segmentation) -> Self {
        let planes = seg.planes().to_vec();
        let max_distance = seg.params().max_distance_m;
        let recs: Vec<Rec> = seg
            .stretches()
            .iter()
            .map(|s| Rec {
                origin: s.origin,
                v: s.v,
                w: [s.w[0], s.w[1]],
                u: s.u,
            })
            .collect();
        // Planes are one more than the stretches: stretch i runs from plane
        // i to plane i + 1.
        let polys: Vec<Vec<[f64; 2]>> = recs
            .iter()
            .zip(planes.iter().zip(planes.iter().skip(1)))
            .map(|(r, (start, end))| region_polygon(r, start, end, max_distance))
            .collect();
        let grid = build_grid(&polys, seg.params().vector_length_m);
        let exclusive = find_exclusive(&grid, &polys);
        StretchIndex {
            planes,
            recs,
            exclusive,
            grid,
            max_distance,
            overlap_m: seg.params().overlap_m,
        }
    }

    /// Number of stretches.
    pub fn stretch_count(&self) -> usize {
        self.recs.len()
    }

    /// The stretch owning world point `(x, y, z)` and the point's local
    /// coordinates, or `None` outside every stretch.
    #[inline]
    pub fn locate(&self, x: f64, y: f64, z: f64) -> Option<Location> {
        self.try_locate(x, y, z).ok()
    }

    /// Like [`locate`](Self::locate), but says why a point is outside.
    pub fn try_locate(&self, x: f64, y: f64, z: f64) -> Result<Location, Outside> {
        let mut best: Option<(usize, Hit)> = None;
        for &i in self.grid.candidates(x, y) {
            let i = i as usize;
            if let Some(hit) = self.test(i, x, y) {
                // No other stretch can accept a point an exclusive one has.
                if self.exclusive.get(i) == Some(&true) {
                    return Ok(self.location(i, hit, x, y, z));
                }
                if best
                    .as_ref()
                    .is_none_or(|(_, b)| hit.across.abs() < b.across.abs())
                {
                    best = Some((i, hit));
                }
            }
        }
        match best {
            Some((i, hit)) => Ok(self.location(i, hit, x, y, z)),
            None => Err(self.reason(x, y)),
        }
    }

    /// Same answer as [`locate`](Self::locate), faster for points that
    /// arrive in acquisition order: tries stretch `hint` (the previous
    /// point's) and its two neighbours first. Any `hint` is valid.
    #[inline]
    pub fn locate_near(&self, hint: usize, x: f64, y: f64, z: f64) -> Option<Location> {
        self.try_locate_near(hint, x, y, z).ok()
    }

    /// Like [`locate_near`](Self::locate_near), but says why a point is
    /// outside. Inlined into the router's loop, where the location's
    /// `along`, `up` and `side` are not used and need not be computed.
    #[inline]
    pub fn try_locate_near(
        &self,
        hint: usize,
        x: f64,
        y: f64,
        z: f64,
    ) -> Result<Location, Outside> {
        let n = self.recs.len();
        if hint < n {
            for i in [hint, hint + 1, hint.wrapping_sub(1)] {
                if self.exclusive.get(i) == Some(&true) {
                    if let Some(hit) = self.test(i, x, y) {
                        return Ok(self.location(i, hit, x, y, z));
                    }
                }
            }
        }
        self.try_locate(x, y, z)
    }

    /// The neighbours of `loc.stretch` whose cutting plane lies within
    /// `margin_m` of the point: the point is owned by its stretch and is
    /// context (overlap) for them.
    pub fn neighbours_within(&self, loc: &Location, margin_m: f64) -> OverlapTargets {
        let i = loc.stretch;
        OverlapTargets {
            previous: (i > 0 && loc.from_start <= margin_m).then(|| i - 1),
            next: (i + 1 < self.recs.len() && loc.to_end <= margin_m).then(|| i + 1),
        }
    }

    /// Plan coordinate of `(x, y)` across stretch `i` (along `w`, positive
    /// to the left), as [`Location::across`] gives it for the stretch that
    /// owns a point (NaN for a stretch that does not exist).
    pub fn across(&self, i: usize, x: f64, y: f64) -> f64 {
        self.recs.get(i).map_or(f64::NAN, |r| {
            (x - r.origin[0]) * r.w[0] + (y - r.origin[1]) * r.w[1]
        })
    }

    /// [`neighbours_within`](Self::neighbours_within) with the
    /// segmentation's `overlap_m`.
    pub fn overlap_targets(&self, loc: &Location) -> OverlapTargets {
        self.neighbours_within(loc, self.overlap_m)
    }

    /// The acceptance test of stretch `i` (module docs).
    #[inline(always)]
    fn test(&self, i: usize, x: f64, y: f64) -> Option<Hit> {
        // Stretch i (of the grid or a hint) has planes i and i + 1.
        let (start, end_plane, r) = (
            self.planes.get(i)?,
            self.planes.get(i + 1)?,
            self.recs.get(i)?,
        );
        let from_start = start.signed_distance(x, y);
        if from_start < 0.0 {
            return None;
        }
        let end = end_plane.signed_distance(x, y);
        // Every comparison with NaN is false: a non-finite point stops here.
        let inside_end = if i + 1 == self.recs.len() {
            end <= 0.0
        } else {
            end < 0.0
        };
        if !inside_end {
            return None;
        }
        let across = (x - r.origin[0]) * r.w[0] + (y - r.origin[1]) * r.w[1];
        if across.abs() > self.max_distance {
            return None;
        }
        Some(Hit {
            from_start,
            end,
            across,
        })
    }

    #[inline(always)]
    // Called only with a stretch `test` accepted, so recs[i] exists.
    #[allow(clippy::indexing_slicing)]
    fn location(&self, i: usize, hit: Hit, x: f64, y: f64, z: f64) -> Location {
        let r = &self.recs[i];
        let d = [x - r.origin[0], y - r.origin[1], z - r.origin[2]];
        Location {
            stretch: i,
            along: d[0] * r.v[0] + d[1] * r.v[1] + d[2] * r.v[2],
            across: hit.across,
            up: d[0] * r.u[0] + d[1] * r.u[1] + d[2] * r.u[2],
            distance: hit.across.abs(),
            side: Side::of(hit.across),
            from_start: hit.from_start,
            to_end: -hit.end,
        }
    }

    /// Why a point no stretch accepts is outside.
    fn reason(&self, x: f64, y: f64) -> Outside {
        let near_line = |r: Option<&Rec>| {
            r.is_some_and(|r| {
                let across = (x - r.origin[0]) * r.w[0] + (y - r.origin[1]) * r.w[1];
                across.abs() <= self.max_distance
            })
        };
        // The first plane starts the first stretch, the last ends the last.
        let behind = |p: Option<&CuttingPlane>| p.is_some_and(|p| p.signed_distance(x, y) < 0.0);
        let ahead = |p: Option<&CuttingPlane>| p.is_some_and(|p| p.signed_distance(x, y) > 0.0);
        if behind(self.planes.first()) && near_line(self.recs.first()) {
            Outside::BeforeStart
        } else if ahead(self.planes.last()) && near_line(self.recs.last()) {
            Outside::AfterEnd
        } else {
            Outside::TooFar
        }
    }
}

/// The plan region of a stretch as a convex polygon (counter-clockwise,
/// world x y): the band `|across| <= max_distance` cut by the start plane
/// (keep ahead) and the end plane (keep behind).
fn region_polygon(
    r: &Rec,
    start: &CuttingPlane,
    end: &CuttingPlane,
    max_distance: f64,
) -> Vec<[f64; 2]> {
    let w = r.w;
    let h = [w[1], -w[0]];
    let o = [r.origin[0], r.origin[1]];
    let e = [end.point[0] - o[0], end.point[1] - o[1]];
    let chord = e[0] * h[0] + e[1] * h[1];
    // How far along the chord a plane can reach inside the band.
    let reach = |n: [f64; 2]| {
        let (c, s) = (n[0] * h[0] + n[1] * h[1], n[0] * w[0] + n[1] * w[1]);
        if c > 1e-3 {
            max_distance * s.abs() / c
        } else {
            max_distance * 1e3
        }
    };
    let b = reach(start.normal) + reach(end.normal) + chord.abs() + 1.0;
    let m = max_distance;
    let local = |a: f64, c: f64| [a * h[0] + c * w[0], a * h[1] + c * w[1]];
    let rect = vec![
        local(-b, -m),
        local(chord + b, -m),
        local(chord + b, m),
        local(-b, m),
    ];
    // Offsets from the origin, so the clipping keeps its precision with
    // large world coordinates.
    let ns = start.normal;
    let ne = end.normal;
    let poly = clip(&rect, ns, 0.0);
    let poly = clip(&poly, [-ne[0], -ne[1]], -(e[0] * ne[0] + e[1] * ne[1]));
    poly.into_iter()
        .map(|p| [p[0] + o[0], p[1] + o[1]])
        .collect()
}

/// Keeps the part of convex polygon `poly` where `p · n >= c`.
fn clip(poly: &[[f64; 2]], n: [f64; 2], c: f64) -> Vec<[f64; 2]> {
    let g = |p: [f64; 2]| p[0] * n[0] + p[1] * n[1] - c;
    let mut out = Vec::with_capacity(poly.len() + 1);
    // Each edge: a vertex and the next, the last closing on the first.
    for (&a, &b) in poly.iter().zip(poly.iter().cycle().skip(1)) {
        let (ga, gb) = (g(a), g(b));
        if ga >= 0.0 {
            out.push(a);
        }
        if (ga >= 0.0) != (gb >= 0.0) {
            let t = ga / (ga - gb);
            out.push([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]);
        }
    }
    out
}

/// True unless a separating axis (an edge normal of either convex polygon)
/// keeps them more than `eps` apart.
fn overlap(a: &[[f64; 2]], b: &[[f64; 2]], eps: f64) -> bool {
    for poly in [a, b] {
        for (&p, &q) in poly.iter().zip(poly.iter().cycle().skip(1)) {
            let (dx, dy) = (q[0] - p[0], q[1] - p[1]);
            let len = dx.hypot(dy);
            if len <= 1e-12 {
                continue;
            }
            let axis = [-dy / len, dx / len];
            let (a0, a1) = project(a, axis);
            let (b0, b1) = project(b, axis);
            if a1 + eps < b0 || b1 + eps < a0 {
                return false;
            }
        }
    }
    true
}

fn project(poly: &[[f64; 2]], axis: [f64; 2]) -> (f64, f64) {
    poly.iter()
        .map(|p| p[0] * axis[0] + p[1] * axis[1])
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        })
}

fn bbox(poly: &[[f64; 2]]) -> [f64; 4] {
    poly.iter().fold(
        [
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        ],
        |b, p| {
            [
                b[0].min(p[0]),
                b[1].min(p[1]),
                b[2].max(p[0]),
                b[3].max(p[1]),
            ]
        },
    )
}

/// Registers every region in every cell it overlaps.
fn build_grid(polys: &[Vec<[f64; 2]>], vector_length: f64) -> Grid {
    let mut all = bbox(&[]);
    for p in polys {
        let b = bbox(p);
        all = [
            all[0].min(b[0]),
            all[1].min(b[1]),
            all[2].max(b[2]),
            all[3].max(b[3]),
        ];
    }
    let (x0, y0) = (all[0] - 2.0 * EPS, all[1] - 2.0 * EPS);
    let (wx, wy) = (all[2] - x0 + 2.0 * EPS, all[3] - y0 + 2.0 * EPS);
    // Half a vector length per cell keeps candidates to about two (finer
    // cells gained nothing measurable); a huge campaign plan gets coarser
    // cells rather than unbounded memory.
    let cell = (0.5 * vector_length).max((wx * wy / MAX_CELLS).sqrt());
    let nx = ((wx / cell).ceil() as usize).max(1);
    let ny = ((wy / cell).ceil() as usize).max(1);
    let inv_cell = 1.0 / cell;
    let clamp_x = |v: f64| ((v - x0) * inv_cell).floor().clamp(0.0, (nx - 1) as f64) as usize;
    let clamp_y = |v: f64| ((v - y0) * inv_cell).floor().clamp(0.0, (ny - 1) as f64) as usize;

    let mut pairs: Vec<(u32, u32)> = Vec::new();
    for (i, poly) in polys.iter().enumerate() {
        let b = bbox(poly);
        for iy in clamp_y(b[1] - EPS)..=clamp_y(b[3] + EPS) {
            for ix in clamp_x(b[0] - EPS)..=clamp_x(b[2] + EPS) {
                let (cx, cy) = (x0 + ix as f64 * cell, y0 + iy as f64 * cell);
                let cell_box = [
                    [cx, cy],
                    [cx + cell, cy],
                    [cx + cell, cy + cell],
                    [cx, cy + cell],
                ];
                if overlap(poly, &cell_box, EPS) {
                    pairs.push(((iy * nx + ix) as u32, i as u32));
                }
            }
        }
    }
    pairs.sort_unstable();
    let mut starts = vec![0u32; nx * ny + 1];
    // Counts per cell (c < nx * ny), then their running sums.
    for &(c, _) in &pairs {
        if let Some(count) = starts.get_mut(c as usize + 1) {
            *count += 1;
        }
    }
    let mut sum = 0u32;
    for start in &mut starts {
        sum += *start;
        *start = sum;
    }
    Grid {
        x0,
        y0,
        inv_cell,
        nx,
        ny,
        starts,
        items: pairs.into_iter().map(|(_, i)| i).collect(),
    }
}

/// Stretches whose region overlaps no region other than its neighbours'.
fn find_exclusive(grid: &Grid, polys: &[Vec<[f64; 2]>]) -> Vec<bool> {
    let mut exclusive = vec![true; polys.len()];
    for (&from, &to) in grid.starts.iter().zip(grid.starts.iter().skip(1)) {
        let items = grid.items.get(from as usize..to as usize).unwrap_or(&[]);
        for (k, &a) in items.iter().enumerate() {
            for &b in items.iter().skip(k + 1) {
                let (a, b) = (a as usize, b as usize);
                // Items are stretch indices, below polys.len().
                let (Some(&ea), Some(&eb), Some(pa), Some(pb)) = (
                    exclusive.get(a),
                    exclusive.get(b),
                    polys.get(a),
                    polys.get(b),
                ) else {
                    continue;
                };
                // Neighbours never share a point: their common plane
                // decides. Items are ascending, so b > a.
                if b == a + 1 || !(ea || eb) {
                    continue;
                }
                if overlap(pa, pb, EPS) {
                    for e in [a, b] {
                        if let Some(e) = exclusive.get_mut(e) {
                            *e = false;
                        }
                    }
                }
            }
        }
    }
    exclusive
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clip_keeps_the_positive_side() {
        let square = [[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]];
        let half = clip(&square, [1.0, 0.0], 1.0);
        let b = bbox(&half);
        assert_eq!(b, [1.0, 0.0, 2.0, 2.0]);
        assert_eq!(half.len(), 4);
    }

    #[test]
    fn overlap_separates_and_touches() {
        let a = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        let far = [[1.1, 0.0], [2.0, 0.0], [2.0, 1.0], [1.1, 1.0]];
        let touching = [[1.0, 0.5], [2.0, 0.5], [2.0, 1.5], [1.0, 1.5]];
        let diamond = [[1.6, 1.0], [2.2, 1.6], [1.6, 2.2], [1.0, 1.6]];
        assert!(!overlap(&a, &far, EPS));
        assert!(overlap(&a, &touching, EPS));
        // Bounding boxes overlap, the shapes do not: only an edge normal of
        // the diamond separates them.
        assert!(!overlap(&a, &diamond, EPS));
    }

    fn arc_index(radius: f64, length: f64) -> StretchIndex {
        let path: Vec<_> = (0..=(length / 0.1) as usize)
            .map(|k| {
                let a = k as f64 * 0.1 / radius;
                crate::trajectory::PathSample::untimed(
                    700_000.0 + radius * a.cos(),
                    4_000_000.0 + radius * a.sin(),
                    0.0,
                )
            })
            .collect();
        let seg = crate::trajectory::segment(&path, &Default::default()).unwrap();
        StretchIndex::new(&seg)
    }

    fn mean_candidates(idx: &StretchIndex) -> f64 {
        let g = &idx.grid;
        let busy = (0..g.nx * g.ny)
            .filter(|&c| g.starts[c + 1] > g.starts[c])
            .count();
        g.items.len() as f64 / busy as f64
    }

    #[test]
    fn gentle_curves_are_exclusive_and_tight_bends_are_not() {
        let gentle = arc_index(80.0, 200.0);
        assert!(gentle.exclusive.iter().all(|&e| e));
        assert!(
            mean_candidates(&gentle) < 3.5,
            "{}",
            mean_candidates(&gentle)
        );
        let tight = arc_index(10.0, 40.0);
        assert!(tight.exclusive.iter().any(|&e| !e));
    }

    #[test]
    fn grid_outside_is_empty() {
        let polys = vec![vec![[0.0, 0.0], [10.0, 0.0], [10.0, 4.0], [0.0, 4.0]]];
        let g = build_grid(&polys, 5.0);
        assert_eq!(g.candidates(5.0, 2.0), &[0]);
        assert!(g.candidates(-1.0, 2.0).is_empty());
        assert!(g.candidates(f64::NAN, 2.0).is_empty());
        assert!(g.candidates(5.0, 1e9).is_empty());
    }
}
