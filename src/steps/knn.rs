//! Exact k-nearest-neighbour search on a dense uniform grid, for the
//! paper detector's normals ([`super::normal_nz`]): no tree, no allocation
//! per query, and ties broken by point index so that the neighbours are
//! those of a brute-force scan sorted by `(d², index)`.

/// Mean points per occupied cell that [`GridKnn`] aims at (performance
/// only: the neighbours found do not depend on it).
const GRID_TARGET_OCCUPANCY: f64 = 8.0;
/// Cell-face distances used to stop or prune are shortened by this share
/// of a cell, so rounding never hides a point that ties the k-th.
const GRID_SLACK: f64 = 1e-9;
/// Most cells of the dense grid per point (bounds its memory).
const GRID_MAX_CELLS_PER_POINT: usize = 4;

/// Exact k-nearest-neighbour search over a dense uniform grid of cubic
/// cells: points are counting-sorted by cell once, and a query visits the
/// shells of cells around its own (nearest first, skipping cells farther
/// than the current k-th neighbour) until no unvisited cell can hold a
/// nearer point. Ties in distance are broken by the smaller point index, so
/// the result is the one a brute-force scan sorting by `(d², index)` gives.
/// Queries allocate nothing: results go to a caller-owned buffer.
pub struct GridKnn {
    lo: [f64; 3],
    cell: f64,
    dims: [usize; 3],
    /// Start of each cell's points in `order`/`sorted` (length cells + 1).
    start: Vec<u32>,
    /// Point indices in cell order.
    order: Vec<u32>,
    /// Coordinates in cell order (cache-friendly scans).
    sorted: Vec<[f64; 3]>,
}

impl GridKnn {
    /// Grid over `pts` (finite coordinates) sized for `k`-NN queries.
    pub fn new(pts: &[[f64; 3]], k: usize) -> GridKnn {
        let n = pts.len().max(1);
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for p in pts {
            for j in 0..3 {
                lo[j] = lo[j].min(p[j]);
                hi[j] = hi[j].max(p[j]);
            }
        }
        if pts.is_empty() {
            (lo, hi) = ([0.0; 3], [0.0; 3]);
        }
        let ext = [0, 1, 2].map(|j| (hi[j] - lo[j]).max(1e-9));
        // First guess: points filling the box; then one correction assuming
        // they lie on surfaces (occupancy grows with the cell's area).
        let vol = ext[0] * ext[1] * ext[2];
        let mut cell = (vol * k as f64 / n as f64).cbrt();
        let mut grid = GridKnn::build(pts, lo, ext, cell);
        let occupied = grid.start.windows(2).filter(|w| w[1] > w[0]).count().max(1);
        let occ = pts.len() as f64 / occupied as f64;
        let refined = cell * (GRID_TARGET_OCCUPANCY / occ.max(1e-9)).sqrt();
        if (refined / cell - 1.0).abs() > 0.25 {
            cell = refined;
            grid = GridKnn::build(pts, lo, ext, cell);
        }
        grid
    }

    fn build(pts: &[[f64; 3]], lo: [f64; 3], ext: [f64; 3], cell: f64) -> GridKnn {
        let cap = (GRID_MAX_CELLS_PER_POINT * pts.len()).max(4096) as f64;
        let count = |c: f64| ext.map(|e| (e / c).floor() + 1.0).iter().product::<f64>();
        let mut cell = cell.max(1e-9);
        while count(cell) > cap {
            cell *= (count(cell) / cap).cbrt().max(1.01);
        }
        let dims = ext.map(|e| (e / cell).floor() as usize + 1);
        let ncell = dims[0] * dims[1] * dims[2];
        let mut g = GridKnn {
            lo,
            cell,
            dims,
            start: vec![0; ncell + 1],
            order: vec![0; pts.len()],
            sorted: vec![[0.0; 3]; pts.len()],
        };
        let keys: Vec<u32> = pts.iter().map(|p| g.flat(g.cell_of(p)) as u32).collect();
        for &c in &keys {
            g.start[c as usize + 1] += 1;
        }
        for c in 0..ncell {
            g.start[c + 1] += g.start[c];
        }
        let mut fill: Vec<u32> = g.start[..ncell].to_vec();
        for (i, &c) in keys.iter().enumerate() {
            let at = fill[c as usize] as usize;
            g.order[at] = i as u32;
            g.sorted[at] = pts[i];
            fill[c as usize] += 1;
        }
        g
    }

    /// Calls `f(i, nn)` for every point `i` of the cloud the grid was built
    /// on, `nn` being its `k` nearest (as [`GridKnn::nearest`] gives them),
    /// in grid order. The points of the 3×3×3 cells around a cell are
    /// gathered once for all the queries of that cell; a query whose k-th
    /// neighbour could lie outside them falls back to [`GridKnn::nearest`].
    pub fn each_self_knn(&self, k: usize, mut f: impl FnMut(usize, &[(f64, u32)])) {
        let mut nn: Vec<(f64, u32)> = Vec::with_capacity(k);
        if k == 0 {
            (0..self.order.len()).for_each(|i| f(i, &nn));
            return;
        }
        let mut block = Block::default();
        for c in 0..self.start.len() - 1 {
            let (a, b) = (self.start[c] as usize, self.start[c + 1] as usize);
            if a == b {
                continue;
            }
            block.gather(self, c);
            for t in a..b {
                let q = &self.sorted[t];
                if !block.nearest(q, k, &mut nn) {
                    self.nearest(q, k, &mut nn);
                }
                f(self.order[t] as usize, &nn);
            }
        }
    }

    #[inline]
    fn cell_of(&self, p: &[f64; 3]) -> [usize; 3] {
        [0, 1, 2]
            .map(|j| (((p[j] - self.lo[j]) / self.cell).max(0.0) as usize).min(self.dims[j] - 1))
    }

    #[inline]
    fn flat(&self, c: [usize; 3]) -> usize {
        (c[2] * self.dims[1] + c[1]) * self.dims[0] + c[0]
    }

    /// The `k` nearest points to `q` into `out` as `(d², index)`, nearest
    /// first (ties: smaller index first). Fewer when the grid holds fewer.
    pub fn nearest(&self, q: &[f64; 3], k: usize, out: &mut Vec<(f64, u32)>) {
        out.clear();
        if k == 0 || self.order.is_empty() {
            return;
        }
        let c = self.cell_of(q);
        let ci = c.map(|v| v as isize);
        let dims = self.dims.map(|v| v as isize);
        let s = self.cell;
        for r in 0isize.. {
            let range = |j: usize| (ci[j] - r).max(0)..=(ci[j] + r).min(dims[j] - 1);
            for z in range(2) {
                for y in range(1) {
                    let (x0, x1) = (ci[0] - r, ci[0] + r);
                    if (z - ci[2]).abs() < r && (y - ci[1]).abs() < r {
                        // Inside the shell's z and y extent: only its two x faces.
                        for x in [x0, x1] {
                            if x >= 0 && x < dims[0] {
                                self.scan_cell(q, [x as usize, y as usize, z as usize], k, out);
                            }
                        }
                    } else {
                        for x in range(0) {
                            self.scan_cell(q, [x as usize, y as usize, z as usize], k, out);
                        }
                    }
                }
            }
            // Distance from q to the nearest face of the visited cube that
            // has cells beyond it.
            let mut bound = f64::INFINITY;
            for j in 0..3 {
                if ci[j] - r > 0 {
                    bound = bound.min(q[j] - (self.lo[j] + (ci[j] - r) as f64 * s));
                }
                if ci[j] + r < dims[j] - 1 {
                    bound = bound.min(self.lo[j] + (ci[j] + r + 1) as f64 * s - q[j]);
                }
            }
            if bound == f64::INFINITY {
                break;
            }
            // The slack covers rounding between a point's cell and the
            // faces computed here.
            let bound = (bound - GRID_SLACK * s).max(0.0);
            if out.len() == k && out[k - 1].0 <= bound * bound {
                break;
            }
        }
    }

    /// Offers the points of `cell` to the sorted best-`k` list `out`.
    #[inline]
    fn scan_cell(&self, q: &[f64; 3], cell: [usize; 3], k: usize, out: &mut Vec<(f64, u32)>) {
        let full = out.len() == k;
        if full {
            // Skip a cell wholly farther than the current k-th neighbour.
            let mut d2 = 0.0;
            for j in 0..3 {
                let a = self.lo[j] + cell[j] as f64 * self.cell;
                let b = a + self.cell;
                let d = if q[j] < a {
                    a - q[j]
                } else if q[j] > b {
                    q[j] - b
                } else {
                    0.0
                };
                let d = (d - GRID_SLACK * self.cell).max(0.0);
                d2 += d * d;
            }
            if d2 > out[k - 1].0 {
                return;
            }
        }
        let f = self.flat(cell);
        let (a, b) = (self.start[f] as usize, self.start[f + 1] as usize);
        for t in a..b {
            let p = &self.sorted[t];
            let (dx, dy, dz) = (p[0] - q[0], p[1] - q[1], p[2] - q[2]);
            let d2 = dx * dx + dy * dy + dz * dz;
            offer(out, k, (d2, self.order[t]));
        }
    }
}

/// The points of the 3×3×3 cells around one cell, gathered once for all
/// the queries of that cell (most k-NN of a cell's points lie there).
#[derive(Default)]
struct Block {
    x: Vec<f64>,
    y: Vec<f64>,
    z: Vec<f64>,
    idx: Vec<u32>,
    d2: Vec<f64>,
    /// Candidates within the radius tried, as (d², index).
    near: Vec<(f64, u32)>,
    /// The previous query's k-th d² (0: none yet).
    tau: f64,
    /// Faces of the block that have cells beyond them: (axis, coordinate,
    /// +1 for an upper face, -1 for a lower one).
    faces: Vec<(usize, f64, f64)>,
    cell: f64,
}

impl Block {
    fn gather(&mut self, g: &GridKnn, flat: usize) {
        let c = [
            flat % g.dims[0],
            (flat / g.dims[0]) % g.dims[1],
            flat / (g.dims[0] * g.dims[1]),
        ];
        self.x.clear();
        self.y.clear();
        self.z.clear();
        self.idx.clear();
        self.faces.clear();
        self.cell = g.cell;
        let r = |j: usize| c[j].saturating_sub(1)..=(c[j] + 1).min(g.dims[j] - 1);
        for z in r(2) {
            for y in r(1) {
                // Cells along x are contiguous: one run per (y, z) row.
                let f0 = g.flat([*r(0).start(), y, z]);
                let f1 = g.flat([*r(0).end(), y, z]);
                for t in g.start[f0] as usize..g.start[f1 + 1] as usize {
                    let p = &g.sorted[t];
                    self.x.push(p[0]);
                    self.y.push(p[1]);
                    self.z.push(p[2]);
                    self.idx.push(g.order[t]);
                }
            }
        }
        for (j, &cj) in c.iter().enumerate() {
            if cj >= 2 {
                self.faces
                    .push((j, g.lo[j] + (cj - 1) as f64 * g.cell, -1.0));
            }
            if cj + 2 < g.dims[j] {
                self.faces
                    .push((j, g.lo[j] + (cj + 2) as f64 * g.cell, 1.0));
            }
        }
    }

    /// The `k` nearest to `q` (a point of the block's middle cell) into
    /// `out`, as [`GridKnn::nearest`] gives them, when they are provably all
    /// in the block; false otherwise (`out` is then to be recomputed).
    fn nearest(&mut self, q: &[f64; 3], k: usize, out: &mut Vec<(f64, u32)>) -> bool {
        out.clear();
        let n = self.idx.len();
        if n < k {
            return false;
        }
        self.d2.clear();
        self.d2.extend((0..n).map(|j| {
            let (dx, dy, dz) = (self.x[j] - q[0], self.y[j] - q[1], self.z[j] - q[2]);
            dx * dx + dy * dy + dz * dz
        }));
        // Every candidate within `tau` (from the previous query's k-th
        // distance, which is close) is kept; when that is at least k of
        // them, the k nearest are among them. Else widen and retry.
        let mut tau = if self.tau > 0.0 {
            self.tau * 1.5
        } else {
            f64::INFINITY
        };
        loop {
            self.near.clear();
            for j in 0..n {
                if self.d2[j] <= tau {
                    self.near.push((self.d2[j], self.idx[j]));
                }
            }
            if self.near.len() >= k || tau == f64::INFINITY {
                break;
            }
            tau = if tau > 1e300 {
                f64::INFINITY
            } else {
                tau * 4.0
            };
        }
        self.near
            .sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        out.extend_from_slice(&self.near[..k]);
        self.tau = out[k - 1].0;
        let mut bound = f64::INFINITY;
        for &(j, at, dir) in &self.faces {
            bound = bound.min(dir * (at - q[j]));
        }
        if bound == f64::INFINITY {
            return true;
        }
        let bound = (bound - GRID_SLACK * self.cell).max(0.0);
        out[k - 1].0 <= bound * bound
    }
}

/// Offers `cand` to the best-`k` list `out`, sorted by (d², index).
#[inline]
fn offer(out: &mut Vec<(f64, u32)>, k: usize, cand: (f64, u32)) {
    if out.len() == k {
        let w = out[k - 1];
        if cand.0 > w.0 || (cand.0 == w.0 && cand.1 > w.1) {
            return;
        }
        let _ = out.pop();
    }
    let at = out.partition_point(|e| e.0 < cand.0 || (e.0 == cand.0 && e.1 < cand.1));
    out.insert(at, cand);
}
