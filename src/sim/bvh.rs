//! A bounding volume hierarchy over the primitives of the loaded blocks,
//! for first-hit ray casting.

use super::geometry::{Aabb, Hit, Prim, V3};

#[derive(Debug, Clone)]
struct Node {
    bb: Aabb,
    /// Leaf: first primitive index; inner: index of the right child (the
    /// left child follows the node).
    start: u32,
    /// Number of primitives (0 for an inner node).
    count: u32,
}

/// A BVH owning its primitives (reordered for locality).
#[derive(Debug, Clone)]
pub struct Bvh {
    nodes: Vec<Node>,
    prims: Vec<Prim>,
}

const LEAF: usize = 4;

impl Bvh {
    /// Builds the hierarchy (median split on the longest axis of the
    /// centroids' box).
    pub fn build(prims: Vec<Prim>) -> Self {
        let boxes: Vec<Aabb> = prims.iter().map(|p| p.aabb()).collect();
        let mut idx: Vec<usize> = (0..prims.len()).collect();
        let mut nodes = Vec::with_capacity(2 * prims.len() / LEAF + 1);
        if !prims.is_empty() {
            build_rec(&boxes, &mut idx, 0, &mut nodes);
        }
        let mut slots: Vec<Option<Prim>> = prims.into_iter().map(Some).collect();
        let prims = idx
            .iter()
            .map(|&i| slots[i].take().expect("unique"))
            .collect();
        Bvh { nodes, prims }
    }

    /// Number of primitives.
    pub fn len(&self) -> usize {
        self.prims.len()
    }

    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.prims.is_empty()
    }

    /// The primitive `i` (as numbered in [`Hit::prim`]).
    pub fn prim(&self, i: u32) -> &Prim {
        &self.prims[i as usize]
    }

    /// The first hit of the ray `o + t d` (|d| = 1) with t < tmax.
    pub fn cast(&self, o: V3, d: V3, tmax: f64) -> Option<Hit> {
        if self.nodes.is_empty() {
            return None;
        }
        let inv = [1.0 / d[0], 1.0 / d[1], 1.0 / d[2]];
        let mut best: Option<Hit> = None;
        let mut tbest = tmax;
        let mut stack = [0u32; 64];
        let mut sp = 0usize;
        let mut node = 0usize;
        self.nodes[0].bb.hit(o, inv, tbest)?;
        loop {
            let n = &self.nodes[node];
            if n.count > 0 {
                let s = n.start as usize;
                for (k, p) in self.prims[s..s + n.count as usize].iter().enumerate() {
                    if let Some((t, normal, class)) = p.intersect(o, d, tbest) {
                        tbest = t;
                        best = Some(Hit {
                            t,
                            normal,
                            class,
                            prim: (s + k) as u32,
                        });
                    }
                }
            } else {
                let l = node + 1;
                let r = n.start as usize;
                let tl = self.nodes[l].bb.hit(o, inv, tbest);
                let tr = self.nodes[r].bb.hit(o, inv, tbest);
                match (tl, tr) {
                    (Some(a), Some(b)) => {
                        let (near, far) = if a <= b { (l, r) } else { (r, l) };
                        stack[sp] = far as u32;
                        sp += 1;
                        node = near;
                        continue;
                    }
                    (Some(_), None) => {
                        node = l;
                        continue;
                    }
                    (None, Some(_)) => {
                        node = r;
                        continue;
                    }
                    (None, None) => {}
                }
            }
            // Pop the next node still worth visiting.
            loop {
                if sp == 0 {
                    return best;
                }
                sp -= 1;
                let cand = stack[sp] as usize;
                if self.nodes[cand].bb.hit(o, inv, tbest).is_some() {
                    node = cand;
                    break;
                }
            }
        }
    }
}

fn build_rec(boxes: &[Aabb], idx: &mut [usize], offset: usize, nodes: &mut Vec<Node>) -> usize {
    let mut bb = Aabb::empty();
    let mut cb = Aabb::empty();
    for &i in idx.iter() {
        bb = bb.union(&boxes[i]);
        let c = boxes[i].centre();
        cb = cb.union(&Aabb { min: c, max: c });
    }
    let me = nodes.len();
    nodes.push(Node {
        bb,
        start: offset as u32,
        count: idx.len() as u32,
    });
    if idx.len() <= LEAF {
        return me;
    }
    let ext: Vec<f64> = (0..3).map(|k| cb.max[k] - cb.min[k]).collect();
    let axis = if ext[0] >= ext[1] && ext[0] >= ext[2] {
        0
    } else if ext[1] >= ext[2] {
        1
    } else {
        2
    };
    if ext[axis] <= 0.0 {
        return me;
    }
    let mid = idx.len() / 2;
    idx.select_nth_unstable_by(mid, |&a, &b| {
        let ca = boxes[a].min[axis] + boxes[a].max[axis];
        let cb = boxes[b].min[axis] + boxes[b].max[axis];
        ca.total_cmp(&cb).then(a.cmp(&b))
    });
    let (left, right) = idx.split_at_mut(mid);
    build_rec(boxes, left, offset, nodes);
    let r = build_rec(boxes, right, offset + mid, nodes);
    nodes[me].start = r as u32;
    nodes[me].count = 0;
    me
}

#[cfg(test)]
mod tests {
    use super::super::geometry::{Shape, Tag};
    use super::super::rng::Rng;
    use super::*;

    #[test]
    fn matches_brute_force() {
        let mut rng = Rng::new(3);
        let prims: Vec<Prim> = (0..300)
            .map(|i| Prim {
                shape: Shape::Obb {
                    c: [
                        rng.range(-20.0, 20.0),
                        rng.range(-20.0, 20.0),
                        rng.range(-5.0, 5.0),
                    ],
                    axes: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
                    half: [
                        rng.range(0.1, 2.0),
                        rng.range(0.1, 2.0),
                        rng.range(0.1, 2.0),
                    ],
                },
                tag: Tag::uniform((i % 13) as u8, 0, 0.5),
            })
            .collect();
        let bvh = Bvh::build(prims.clone());
        for _ in 0..2000 {
            let o = [
                rng.range(-30.0, 30.0),
                rng.range(-30.0, 30.0),
                rng.range(-8.0, 8.0),
            ];
            let d = super::super::geometry::norm([rng.normal(), rng.normal(), rng.normal()]);
            let brute = prims
                .iter()
                .filter_map(|p| p.intersect(o, d, 50.0).map(|h| h.0))
                .fold(f64::INFINITY, f64::min);
            match bvh.cast(o, d, 50.0) {
                Some(h) => assert!((h.t - brute).abs() < 1e-9),
                None => assert!(brute.is_infinite()),
            }
        }
    }
}
