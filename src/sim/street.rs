//! The street centre line and its curvilinear frame: station `s` along the
//! centre line, lateral offset `w` (positive to the left of the direction of
//! travel) and height `h` above the centre line's road level.

use super::config::{SimConfig, StreetKind};
use super::geometry::{cross, norm, V3};

/// Centre line of a straight, curved (left-turning arc) or sloped street.
#[derive(Debug, Clone, Copy)]
pub struct Street {
    /// Centre line at station 0 (x, y, z).
    pub origin: V3,
    /// Math angle (counter-clockwise from +x) of the travel direction at 0.
    pub psi0: f64,
    /// Arc radius for curves (None when straight).
    pub radius: Option<f64>,
    /// Rise per metre of station.
    pub grade: f64,
    /// Length, metres.
    pub length: f64,
}

/// The local frame at a station.
#[derive(Debug, Clone, Copy)]
pub struct Frame {
    /// Centre line point, road level.
    pub p: V3,
    /// Horizontal unit tangent.
    pub t: V3,
    /// Horizontal unit normal to the left.
    pub n: V3,
    /// Unit tangent following the grade.
    pub t3: V3,
    /// Unit "up" of the grade-following frame (t3 × n).
    pub up3: V3,
}

impl Street {
    /// The street of a configuration.
    pub fn new(cfg: &SimConfig) -> Self {
        let s = &cfg.street;
        Street {
            origin: cfg.crs.origin,
            psi0: (90.0 - cfg.crs.bearing_deg).to_radians(),
            radius: (s.kind == StreetKind::Curved).then_some(s.radius),
            grade: if s.kind == StreetKind::Sloped {
                s.grade_percent / 100.0
            } else {
                0.0
            },
            length: s.length,
        }
    }

    /// Heading (math angle) at station `s`.
    pub fn psi(&self, s: f64) -> f64 {
        match self.radius {
            Some(r) => self.psi0 + s / r,
            None => self.psi0,
        }
    }

    /// The frame at station `s`.
    pub fn frame(&self, s: f64) -> Frame {
        let psi = self.psi(s);
        let t = [psi.cos(), psi.sin(), 0.0];
        let n = [-psi.sin(), psi.cos(), 0.0];
        let (x, y) = match self.radius {
            Some(r) => {
                let n0 = [-self.psi0.sin(), self.psi0.cos()];
                let c = [self.origin[0] + r * n0[0], self.origin[1] + r * n0[1]];
                (c[0] - r * n[0], c[1] - r * n[1])
            }
            None => (self.origin[0] + s * t[0], self.origin[1] + s * t[1]),
        };
        let p = [x, y, self.origin[2] + self.grade * s];
        let t3 = norm([t[0], t[1], self.grade]);
        let up3 = cross(t3, n);
        Frame { p, t, n, t3, up3 }
    }

    /// World point of local (s, w, h).
    pub fn world(&self, s: f64, w: f64, h: f64) -> V3 {
        let f = self.frame(s);
        [f.p[0] + w * f.n[0], f.p[1] + w * f.n[1], f.p[2] + h]
    }

    /// Road-level height of the centre line at station `s`.
    pub fn z(&self, s: f64) -> f64 {
        self.origin[2] + self.grade * s
    }

    /// Local (s, w) of a world x, y.
    pub fn local(&self, x: f64, y: f64) -> (f64, f64) {
        match self.radius {
            Some(r) => {
                let n0 = [-self.psi0.sin(), self.psi0.cos()];
                let c = [self.origin[0] + r * n0[0], self.origin[1] + r * n0[1]];
                let d = [x - c[0], y - c[1]];
                let rho = (d[0] * d[0] + d[1] * d[1]).sqrt();
                let psi = d[0].atan2(-d[1]);
                let mut a = psi - self.psi0;
                // Wrap into (−π, π] around the start.
                a = (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                    - std::f64::consts::PI;
                (a * r, r - rho)
            }
            None => {
                let t = [self.psi0.cos(), self.psi0.sin()];
                let d = [x - self.origin[0], y - self.origin[1]];
                (d[0] * t[0] + d[1] * t[1], -d[0] * t[1] + d[1] * t[0])
            }
        }
    }

    /// Length along the street at lateral offset `w` of one metre of station.
    pub fn stretch(&self, w: f64) -> f64 {
        match self.radius {
            Some(r) => (r - w) / r,
            None => 1.0,
        }
    }

    /// Compass bearing (degrees clockwise from north) at station `s`.
    pub fn bearing_deg(&self, s: f64) -> f64 {
        (90.0 - self.psi(s).to_degrees()).rem_euclid(360.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn local_inverts_world() {
        for kind in [StreetKind::Straight, StreetKind::Curved, StreetKind::Sloped] {
            let mut cfg = SimConfig::default();
            cfg.street.kind = kind;
            let st = Street::new(&cfg);
            for &(s, w) in &[(0.0, 0.0), (12.5, 3.0), (150.0, -9.0), (60.0, 14.0)] {
                let p = st.world(s, w, 0.0);
                let (s2, w2) = st.local(p[0], p[1]);
                assert!(
                    (s - s2).abs() < 1e-6 && (w - w2).abs() < 1e-6,
                    "{kind:?} {s} {w} {s2} {w2}"
                );
            }
        }
    }
}
