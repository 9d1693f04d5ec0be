//! The moving scanner: vehicle pose along the lane, rotating heads, ray
//! casting of one profile with range noise and intensity.

use super::bvh::Bvh;
use super::config::{Heads, SimConfig, StreetKind};
use super::geometry::{add, dot, scale, V3};
use super::rng::Rng;
use super::street::Street;
use super::truth::class as C;

/// One rotating head.
#[derive(Debug, Clone, Copy)]
pub struct Head {
    /// Point source id written for its points (1-based).
    pub id: u16,
    /// Angle of the profile plane about the vertical, radians.
    pub tilt: f64,
    /// Fraction of a pulse period by which its pulses lag.
    pub phase: f64,
}

/// Vehicle pose: scanner origin and the vehicle axes.
#[derive(Debug, Clone, Copy)]
pub struct Pose {
    /// Scanner origin (world).
    pub o: V3,
    /// Forward (following the grade).
    pub fwd: V3,
    /// Left (horizontal).
    pub left: V3,
    /// Up.
    pub up: V3,
    /// Station.
    pub s: f64,
}

/// The points of one profile (all heads), in time order.
#[derive(Debug, Default, Clone)]
pub struct ProfilePoints {
    /// World x.
    pub x: Vec<f64>,
    /// World y.
    pub y: Vec<f64>,
    /// World z.
    pub z: Vec<f64>,
    /// GPS time.
    pub t: Vec<f64>,
    /// Intensity.
    pub intensity: Vec<u16>,
    /// Head id.
    pub head: Vec<u16>,
    /// Truth class.
    pub class: Vec<u8>,
    /// Entrance id.
    pub entrance: Vec<u16>,
    /// Number of pulses fired.
    pub pulses: u64,
}

/// Scanner geometry and timing.
#[derive(Debug, Clone)]
pub struct Scanner {
    street: Street,
    /// Heads.
    pub heads: Vec<Head>,
    /// Pulses per profile per head.
    pub pulses_per_profile: usize,
    /// Pulse rate of one head (pulses_per_profile × profile_rate).
    pub head_rate: f64,
    /// Profiles per second.
    pub profile_rate: f64,
    /// Vehicle speed, m/s.
    pub speed: f64,
    /// Lateral offset of the scanner (w, positive left).
    pub lane_w: f64,
    /// Height above the road.
    pub height: f64,
    /// First pulse time.
    pub t0: f64,
    /// Trajectory sampling rate, Hz.
    pub trajectory_rate: f64,
    noise: f64,
    max_range: f64,
    seed: u64,
    trig: Vec<(f64, f64)>,
    /// Step scene: pulses are fired only to the right, with the sine of
    /// their elevation within these bounds.
    sector: Option<(f64, f64)>,
}

impl Scanner {
    /// The scanner of a configuration.
    pub fn new(cfg: &SimConfig, street: Street) -> Self {
        let sc = &cfg.scanner;
        let tilt = sc.head_tilt_deg.to_radians();
        let heads = match sc.heads {
            Heads::One => vec![Head {
                id: 1,
                tilt,
                phase: 0.0,
            }],
            Heads::Two => vec![
                Head {
                    id: 1,
                    tilt,
                    phase: 0.0,
                },
                Head {
                    id: 2,
                    tilt: -tilt,
                    phase: 0.5,
                },
            ],
        };
        let per_head = cfg.effective_pulse_rate() / heads.len() as f64;
        let n = (per_head / sc.profile_rate).round().max(8.0) as usize;
        let trig = (0..n)
            .map(|j| {
                let th = std::f64::consts::TAU * j as f64 / n as f64;
                (th.cos(), th.sin())
            })
            .collect();
        Scanner {
            street,
            heads,
            pulses_per_profile: n,
            head_rate: n as f64 * sc.profile_rate,
            profile_rate: sc.profile_rate,
            speed: cfg.speed(),
            lane_w: if cfg.street.kind == StreetKind::Narrow {
                0.0
            } else {
                -sc.lane_offset
            },
            height: sc.height,
            t0: sc.start_gps_time,
            trajectory_rate: sc.trajectory_rate,
            noise: sc.range_noise,
            max_range: sc.max_range,
            seed: cfg.seed,
            trig,
            sector: cfg
                .step_scene
                .as_ref()
                .filter(|_| cfg.street.kind == StreetKind::Step)
                .map(|t| {
                    let [lo, hi] = t.sector_deg;
                    (lo.to_radians().sin(), hi.to_radians().sin())
                }),
        }
    }

    /// Number of profiles needed to drive the street.
    pub fn profile_count(&self) -> u64 {
        (self.street.length / self.speed * self.profile_rate).floor() as u64 + 1
    }

    /// Seconds from the first pulse to the end of the last profile.
    pub fn duration(&self) -> f64 {
        self.profile_count() as f64 / self.profile_rate
    }

    /// Pose at `dt` seconds after the first pulse.
    pub fn pose(&self, dt: f64) -> Pose {
        let s = self.speed * dt;
        let f = self.street.frame(s);
        let o = add(add(f.p, scale(f.n, self.lane_w)), [0.0, 0.0, self.height]);
        Pose {
            o,
            fwd: f.t3,
            left: f.n,
            up: f.up3,
            s,
        }
    }

    /// Station of profile `k`.
    pub fn profile_station(&self, k: u64) -> f64 {
        self.speed * k as f64 / self.profile_rate
    }

    /// Casts profile `k` against `bvh`.
    pub fn profile(&self, k: u64, bvh: &Bvh) -> ProfilePoints {
        let n = self.pulses_per_profile;
        let nh = self.heads.len();
        let mut out = ProfilePoints::default();
        let cap = n * nh * 3 / 4;
        out.x.reserve(cap);
        out.y.reserve(cap);
        out.z.reserve(cap);
        out.t.reserve(cap);
        out.intensity.reserve(cap);
        out.head.reserve(cap);
        out.class.reserve(cap);
        out.entrance.reserve(cap);
        let mut rng = Rng::derived(self.seed, &[0x0015E, k]);
        let dt0 = k as f64 / self.profile_rate;
        let p0 = self.pose(dt0);
        let p1 = self.pose(dt0 + 1.0 / self.profile_rate);
        let tk = self.t0 + dt0;
        // Profile-plane axes per head (fixed during a profile).
        let axes: Vec<(V3, V3)> = self
            .heads
            .iter()
            .map(|h| {
                let u = add(scale(p0.left, h.tilt.cos()), scale(p0.fwd, h.tilt.sin()));
                (u, p0.up)
            })
            .collect();
        let step = scale(add(p1.o, scale(p0.o, -1.0)), 1.0 / n as f64);
        // The mirror's angle is not locked to the vehicle's position: each
        // profile starts at a different fraction of the angular step (a
        // golden-ratio sequence), so successive profiles sample different
        // heights of the same wall instead of the same scan lines.
        let phase: Vec<(f64, f64)> = (0..self.heads.len())
            .map(|h| {
                let frac = ((k as f64 + 0.5 * h as f64) * 0.618_033_988_749_894_9).fract();
                let a = frac * std::f64::consts::TAU / n as f64;
                (a.cos(), a.sin())
            })
            .collect();
        for j in 0..n {
            let (c0, s0) = self.trig[j];
            for (hi, head) in self.heads.iter().enumerate() {
                let (pc, ps) = phase[hi];
                let (c, s) = (c0 * pc - s0 * ps, s0 * pc + c0 * ps);
                if let Some((lo, hi)) = self.sector {
                    // `c` < 0: towards the right of travel; `s`: the sine
                    // of the elevation (the street is level).
                    if c >= 0.0 || s < lo || s > hi {
                        continue;
                    }
                }
                let frac = j as f64 + head.phase;
                let o = add(p0.o, scale(step, frac));
                let (u, up) = axes[hi];
                let d = add(scale(u, c), scale(up, s));
                out.pulses += 1;
                let Some(hit) = bvh.cast(o, d, self.max_range) else {
                    continue;
                };
                let prim = bvh.prim(hit.prim);
                let r = hit.t + self.noise * rng.normal();
                let p = add(o, scale(d, r));
                let cos_inc = dot(d, hit.normal).abs();
                let refl = f64::from(prim.tag.reflectance);
                let i = refl * (0.25 + 0.75 * cos_inc) / (1.0 + hit.t / 20.0)
                    * (1.0 + 0.03 * rng.normal());
                out.x.push(p[0]);
                out.y.push(p[1]);
                out.z.push(p[2]);
                out.t.push(tk + frac / self.head_rate);
                out.intensity.push((i.clamp(0.0, 1.0) * 65535.0) as u16);
                out.head.push(head.id);
                out.class.push(hit.class);
                out.entrance.push(if hit.class == C::NONE {
                    0
                } else {
                    prim.tag.entrance
                });
            }
        }
        out
    }
}
