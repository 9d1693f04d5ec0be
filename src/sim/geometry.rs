//! Ray casting primitives in world coordinates: oriented boxes, vertical
//! cylinders and vertical ellipsoids, each carrying its truth labels.

/// A 3-vector (metres).
pub type V3 = [f64; 3];

/// a + b
pub fn add(a: V3, b: V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
/// a − b
pub fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
/// a · k
pub fn scale(a: V3, k: f64) -> V3 {
    [a[0] * k, a[1] * k, a[2] * k]
}
/// a · b
pub fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
/// a × b
pub fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
/// a / |a|
pub fn norm(a: V3) -> V3 {
    let l = dot(a, a).sqrt();
    scale(a, 1.0 / l)
}

/// Truth labels and optics of a primitive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tag {
    /// Truth class per face: boxes use −a0, +a0, −a1, +a1, −a2, +a2; round
    /// shapes use index 0 for every face.
    pub class: [u8; 6],
    /// Entrance id (0 = none).
    pub entrance: u16,
    /// Diffuse reflectance 0–1 (drives the intensity).
    pub reflectance: f32,
}

impl Tag {
    /// The same class on every face.
    pub fn uniform(class: u8, entrance: u16, reflectance: f32) -> Self {
        Tag {
            class: [class; 6],
            entrance,
            reflectance,
        }
    }
}

/// The geometric shape of a primitive.
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    /// Oriented box: centre, orthonormal axes, half extents along them.
    Obb {
        /// Centre.
        c: V3,
        /// Orthonormal axes.
        axes: [V3; 3],
        /// Half extents along the axes.
        half: V3,
    },
    /// Vertical cylinder with caps.
    Cylinder {
        /// Axis x, y.
        c: [f64; 2],
        /// Radius.
        r: f64,
        /// Bottom and top z.
        z: [f64; 2],
    },
    /// Ellipsoid with a vertical axis: horizontal radius `r`, vertical `rz`.
    Ellipsoid {
        /// Centre.
        c: V3,
        /// Horizontal semi-axis.
        r: f64,
        /// Vertical semi-axis.
        rz: f64,
    },
}

/// A shape with its labels.
#[derive(Debug, Clone, PartialEq)]
pub struct Prim {
    /// Geometry.
    pub shape: Shape,
    /// Labels.
    pub tag: Tag,
}

/// A ray hit.
#[derive(Debug, Clone, Copy)]
pub struct Hit {
    /// Distance along the (unit) ray.
    pub t: f64,
    /// Unit surface normal (world).
    pub normal: V3,
    /// Truth class of the face hit.
    pub class: u8,
    /// Index of the primitive in its scene.
    pub prim: u32,
}

/// Axis-aligned box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aabb {
    /// Minimum corner.
    pub min: V3,
    /// Maximum corner.
    pub max: V3,
}

impl Aabb {
    /// The empty box.
    pub fn empty() -> Self {
        Aabb {
            min: [f64::INFINITY; 3],
            max: [f64::NEG_INFINITY; 3],
        }
    }
    /// The smallest box holding both.
    pub fn union(&self, o: &Aabb) -> Aabb {
        let mut r = *self;
        for i in 0..3 {
            r.min[i] = r.min[i].min(o.min[i]);
            r.max[i] = r.max[i].max(o.max[i]);
        }
        r
    }
    /// Centre.
    pub fn centre(&self) -> V3 {
        scale(add(self.min, self.max), 0.5)
    }
    /// Entry distance of a ray (origin `o`, inverse direction `inv`) within
    /// `[0, tmax]`, if it meets the box.
    #[inline]
    pub fn hit(&self, o: V3, inv: V3, tmax: f64) -> Option<f64> {
        let mut t0 = 0.0f64;
        let mut t1 = tmax;
        for i in 0..3 {
            let a = (self.min[i] - o[i]) * inv[i];
            let b = (self.max[i] - o[i]) * inv[i];
            let (lo, hi) = if a < b { (a, b) } else { (b, a) };
            // NaN (0 * inf) compares false and leaves the interval unchanged.
            if lo > t0 {
                t0 = lo;
            }
            if hi < t1 {
                t1 = hi;
            }
            if t0 > t1 {
                return None;
            }
        }
        Some(t0)
    }
}

impl Prim {
    /// World bounding box.
    pub fn aabb(&self) -> Aabb {
        match &self.shape {
            Shape::Obb { c, axes, half } => {
                let mut ext = [0.0; 3];
                for (i, e) in ext.iter_mut().enumerate() {
                    *e = (0..3).map(|k| axes[k][i].abs() * half[k]).sum();
                }
                Aabb {
                    min: sub(*c, ext),
                    max: add(*c, ext),
                }
            }
            Shape::Cylinder { c, r, z } => Aabb {
                min: [c[0] - r, c[1] - r, z[0]],
                max: [c[0] + r, c[1] + r, z[1]],
            },
            Shape::Ellipsoid { c, r, rz } => Aabb {
                min: [c[0] - r, c[1] - r, c[2] - rz],
                max: [c[0] + r, c[1] + r, c[2] + rz],
            },
        }
    }

    /// The nearest entry of the ray `o + t d` (|d| = 1) with t in
    /// (0, tmax); rays starting inside a shape do not hit it.
    #[inline]
    pub fn intersect(&self, o: V3, d: V3, tmax: f64) -> Option<(f64, V3, u8)> {
        match &self.shape {
            Shape::Obb { c, axes, half } => {
                let rel = sub(o, *c);
                let mut t0 = f64::NEG_INFINITY;
                let mut t1 = f64::INFINITY;
                let mut face = 0usize;
                for k in 0..3 {
                    let ok = dot(rel, axes[k]);
                    let dk = dot(d, axes[k]);
                    if dk.abs() < 1e-15 {
                        if ok.abs() > half[k] {
                            return None;
                        }
                        continue;
                    }
                    let inv = 1.0 / dk;
                    let a = (-half[k] - ok) * inv;
                    let b = (half[k] - ok) * inv;
                    // Entering through the −axis face when moving along +axis.
                    let (lo, hi, f) = if a < b {
                        (a, b, 2 * k)
                    } else {
                        (b, a, 2 * k + 1)
                    };
                    if lo > t0 {
                        t0 = lo;
                        face = f;
                    }
                    if hi < t1 {
                        t1 = hi;
                    }
                    if t0 > t1 {
                        return None;
                    }
                }
                if t0 <= 1e-9 || t0 >= tmax {
                    return None;
                }
                let ax = axes[face / 2];
                let n = if face.is_multiple_of(2) {
                    scale(ax, -1.0)
                } else {
                    ax
                };
                Some((t0, n, self.tag.class[face]))
            }
            Shape::Cylinder { c, r, z } => {
                let ox = o[0] - c[0];
                let oy = o[1] - c[1];
                let mut best: Option<(f64, V3)> = None;
                let a = d[0] * d[0] + d[1] * d[1];
                if a > 1e-15 {
                    let b = ox * d[0] + oy * d[1];
                    let cc = ox * ox + oy * oy - r * r;
                    let disc = b * b - a * cc;
                    if disc >= 0.0 && cc > 0.0 {
                        let t = (-b - disc.sqrt()) / a;
                        if t > 1e-9 && t < tmax {
                            let zz = o[2] + t * d[2];
                            if zz >= z[0] && zz <= z[1] {
                                let n = [(ox + t * d[0]) / r, (oy + t * d[1]) / r, 0.0];
                                best = Some((t, n));
                            }
                        }
                    }
                }
                if d[2].abs() > 1e-15 {
                    // Caps: the one facing the ray origin.
                    let (zc, nz) = if o[2] > z[1] {
                        (z[1], 1.0)
                    } else if o[2] < z[0] {
                        (z[0], -1.0)
                    } else {
                        (f64::NAN, 0.0)
                    };
                    if nz != 0.0 {
                        let t = (zc - o[2]) / d[2];
                        if t > 1e-9 && t < tmax && best.is_none_or(|(bt, _)| t < bt) {
                            let px = ox + t * d[0];
                            let py = oy + t * d[1];
                            if px * px + py * py <= r * r {
                                best = Some((t, [0.0, 0.0, nz]));
                            }
                        }
                    }
                }
                best.map(|(t, n)| (t, n, self.tag.class[0]))
            }
            Shape::Ellipsoid { c, r, rz } => {
                // Scale z so the ellipsoid becomes a sphere of radius r.
                let k = r / rz;
                let oc = [o[0] - c[0], o[1] - c[1], (o[2] - c[2]) * k];
                let ds = [d[0], d[1], d[2] * k];
                let a = dot(ds, ds);
                let b = dot(oc, ds);
                let cc = dot(oc, oc) - r * r;
                if cc <= 0.0 {
                    return None;
                }
                let disc = b * b - a * cc;
                if disc < 0.0 {
                    return None;
                }
                let t = (-b - disc.sqrt()) / a;
                if t <= 1e-9 || t >= tmax {
                    return None;
                }
                let p = add(oc, scale(ds, t));
                let n = norm([p[0], p[1], p[2] * k]);
                Some((t, n, self.tag.class[0]))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_faces_and_labels() {
        let p = Prim {
            shape: Shape::Obb {
                c: [0.0, 0.0, 0.0],
                axes: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
                half: [1.0, 2.0, 3.0],
            },
            tag: Tag {
                class: [1, 2, 3, 4, 5, 6],
                entrance: 0,
                reflectance: 0.5,
            },
        };
        let (t, n, c) = p
            .intersect([-5.0, 0.0, 0.0], [1.0, 0.0, 0.0], 100.0)
            .unwrap();
        assert!((t - 4.0).abs() < 1e-12 && n == [-1.0, 0.0, 0.0] && c == 1);
        let (t, _, c) = p
            .intersect([0.0, 0.0, 10.0], [0.0, 0.0, -1.0], 100.0)
            .unwrap();
        assert!((t - 7.0).abs() < 1e-12 && c == 6);
        assert!(p
            .intersect([0.0, 0.0, 10.0], [0.0, 0.0, 1.0], 100.0)
            .is_none());
        assert!(p
            .intersect([0.0, 0.0, 10.0], [0.0, 0.0, -1.0], 5.0)
            .is_none());
    }

    #[test]
    fn round_shapes() {
        let cyl = Prim {
            shape: Shape::Cylinder {
                c: [0.0, 0.0],
                r: 1.0,
                z: [0.0, 2.0],
            },
            tag: Tag::uniform(11, 0, 0.3),
        };
        let (t, n, _) = cyl
            .intersect([-5.0, 0.0, 1.0], [1.0, 0.0, 0.0], 100.0)
            .unwrap();
        assert!((t - 4.0).abs() < 1e-9 && (n[0] + 1.0).abs() < 1e-9);
        let (t, n, _) = cyl
            .intersect([0.2, 0.0, 5.0], [0.0, 0.0, -1.0], 100.0)
            .unwrap();
        assert!((t - 3.0).abs() < 1e-9 && n[2] == 1.0);
        let e = Prim {
            shape: Shape::Ellipsoid {
                c: [0.0, 0.0, 10.0],
                r: 1.0,
                rz: 2.0,
            },
            tag: Tag::uniform(11, 0, 0.3),
        };
        let (t, _, _) = e
            .intersect([0.0, 0.0, 0.0], [0.0, 0.0, 1.0], 100.0)
            .unwrap();
        assert!((t - 8.0).abs() < 1e-9);
    }
}
