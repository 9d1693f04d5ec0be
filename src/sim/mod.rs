//! Synthetic MLS street with ground truth (`umbral simulate`).
//!
//! A street (straight, curved, sloped or a narrow pedestrian street) with
//! kerbs, sidewalks, façades, entrances of many kinds and distractors is
//! generated block by block from a seed ([`scene`]); a vehicle drives along
//! it with one or two rotating heads ([`scanner`]); every pulse is ray cast
//! against a BVH of the blocks within range ([`bvh`], [`geometry`]). The
//! points are written in GPS-time order, one chunk of scanning at a time, to
//! `cloud.laz` with two truth fields, next to `trajectory.csv` and
//! `truth.json`. Memory does not grow with the street length; the output is
//! byte-identical for a given configuration whatever the thread count.
//!
//! ```no_run
//! use umbral::sim::{run, SimConfig};
//! let mut cfg = SimConfig::default();
//! cfg.street.length = 60.0;
//! let summary = run(&cfg, std::path::Path::new("out"), false).unwrap();
//! println!("{} points", summary.points);
//! ```

pub mod bvh;
pub mod config;
pub mod geometry;
pub mod rng;
pub mod scanner;
pub mod scene;
pub mod street;
pub mod truth;

pub use config::{Heads, SimConfig, StreetKind};

use crate::error::{Error, Result};
use crate::io::las_writer::{ExtraDataType, ExtraFieldDef, LasWriter, LasWriterConfig};
use crate::io::GpsTimeType;
use crate::model::{ExtraColumn, PointColumns};
use bvh::Bvh;
use rayon::prelude::*;
use scanner::Scanner;
use scene::{Block, SceneGen};
use serde::Serialize;
use std::collections::{HashMap, VecDeque};
use std::path::{Path, PathBuf};
use truth::{class as C, DistractorTruth, EntranceTruth, Side};

/// EPSG code of the simulated CRS.
pub const EPSG: u32 = 25829;

/// OGC WKT1 of EPSG:25829, ETRS89 / UTM zone 29N.
pub const EPSG_25829_WKT: &str = concat!(
    "PROJCS[\"ETRS89 / UTM zone 29N\",",
    "GEOGCS[\"ETRS89\",DATUM[\"European_Terrestrial_Reference_System_1989\",",
    "SPHEROID[\"GRS 1980\",6378137,298.257222101,AUTHORITY[\"EPSG\",\"7019\"]],",
    "TOWGS84[0,0,0,0,0,0,0],AUTHORITY[\"EPSG\",\"6258\"]],",
    "PRIMEM[\"Greenwich\",0,AUTHORITY[\"EPSG\",\"8901\"]],",
    "UNIT[\"degree\",0.0174532925199433,AUTHORITY[\"EPSG\",\"9122\"]],",
    "AUTHORITY[\"EPSG\",\"4258\"]],",
    "PROJECTION[\"Transverse_Mercator\"],",
    "PARAMETER[\"latitude_of_origin\",0],PARAMETER[\"central_meridian\",-9],",
    "PARAMETER[\"scale_factor\",0.9996],PARAMETER[\"false_easting\",500000],",
    "PARAMETER[\"false_northing\",0],",
    "UNIT[\"metre\",1,AUTHORITY[\"EPSG\",\"9001\"]],",
    "AXIS[\"Easting\",EAST],AXIS[\"Northing\",NORTH],",
    "AUTHORITY[\"EPSG\",\"25829\"]]"
);

/// Name of the truth class extra-bytes field.
pub const TRUTH_FIELD: &str = "umbral_truth";
/// Name of the entrance id extra-bytes field.
pub const ENTRANCE_FIELD: &str = "umbral_entrance";

/// Façade-foot density of one side of the street.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct SideDensity {
    /// Side.
    pub side: Side,
    /// Median horizontal distance from the trajectory to the façade, m.
    pub distance: f64,
    /// Median distance from the scanner to the middle of the façade foot
    /// band (0.25 m above the sidewalk), m: the `r` of eq. 2.
    pub range: f64,
    /// Eq. 2, D = PRR / (2π r v), median over the bins, points/m².
    pub predicted: f64,
    /// Measured: façade (class 4) points 0–0.5 m above the sidewalk per m²
    /// of façade, median over 1 m bins of plain wall, points/m².
    pub measured: f64,
    /// Number of 1 m bins measured.
    pub bins: usize,
}

/// What a run produced.
#[derive(Debug, Clone, Serialize)]
pub struct SimSummary {
    /// Points written to the cloud.
    pub points: u64,
    /// Pulses fired.
    pub pulses: u64,
    /// Street length, m.
    pub street_length: f64,
    /// Scanning duration, s.
    pub duration: f64,
    /// Eq. 2 density on the near (scanner-side) façade foot, points/m².
    pub predicted_density: f64,
    /// Measured density on the near façade foot, points/m².
    pub measured_density: f64,
    /// Both sides.
    pub density: Vec<SideDensity>,
    /// Entrances in the scene.
    pub entrances: usize,
    /// Files written.
    pub files: Vec<PathBuf>,
    /// Wall-clock seconds of the run.
    pub elapsed_seconds: f64,
    /// Step scene only: the foot density of the façade side, measured as
    /// [`crate::detectability::foot_density`] does, points/m².
    pub foot_density: Option<f64>,
}

/// The `step_scene` section of `truth.json` (step scenes only).
#[derive(Debug, Clone, Serialize)]
pub struct StepSceneDoc {
    /// [`crate::detectability::foot_density`] of the sidewalk (class 3)
    /// points within `band_m` in front of the façade, between stations
    /// `stations`, points/m² of occupied `cell_m` cells.
    pub foot_density: f64,
    /// Points counted.
    pub foot_points: u64,
    /// Occupied cells.
    pub foot_cells: usize,
    /// Plan cell, m (`config/detectability.toml`, `density_cell_m`).
    pub cell_m: f64,
    /// Ground band in front of the façade, m.
    pub band_m: f64,
    /// Station range measured, m (the street ends are left out).
    pub stations: [f64; 2],
    /// The same measure on the façade: wall (class 4) points 0–0.5 m above
    /// the sidewalk between the same stations, in (station, height) cells
    /// of `cell_m`, points/m² of wall (comparable with eq. 2).
    pub wall_density: f64,
}

/// The `truth.json` document.
#[derive(Debug, Serialize)]
struct TruthDoc<'a> {
    format: &'static str,
    config: &'a SimConfig,
    crs: CrsDoc,
    gps_time_type: &'static str,
    start_gps_time: f64,
    duration: f64,
    label_fields: [&'static str; 2],
    classes: Vec<(u8, &'static str)>,
    sides: Vec<SideDoc>,
    density: &'a [SideDensity],
    entrances: &'a [EntranceTruth],
    distractors: &'a [DistractorTruth],
    #[serde(skip_serializing_if = "Option::is_none")]
    step_scene: Option<StepSceneDoc>,
}

#[derive(Debug, Serialize)]
struct CrsDoc {
    epsg: u32,
    wkt: &'static str,
}

#[derive(Debug, Serialize)]
struct SideDoc {
    side: Side,
    road_half_width: f64,
    curb_height: f64,
    sidewalk_width: f64,
    cross_slope_percent: f64,
}

/// Names of the truth classes, by code.
pub fn class_names() -> Vec<(u8, &'static str)> {
    vec![
        (C::NONE, "unlabelled"),
        (C::ROAD, "road"),
        (C::CURB, "curb"),
        (C::SIDEWALK, "sidewalk"),
        (C::FACADE, "facade"),
        (C::STEP_RISER, "step_riser"),
        (C::STEP_TREAD, "step_tread"),
        (C::RAMP, "ramp"),
        (C::DOOR, "door"),
        (C::PLINTH, "plinth"),
        (C::CAR, "car"),
        (C::TREE, "tree"),
        (C::PEDESTRIAN, "pedestrian"),
        (C::FURNITURE, "furniture"),
    ]
}

/// Per-profile bookkeeping computed beside the ray casting.
#[derive(Debug, Default)]
struct Tally {
    /// (side, metre bin) of façade points in the foot band.
    foot: Vec<(u8, u32)>,
    /// (entrance, station, lateral) of riser points.
    riser: Vec<(u16, f64, f64)>,
    /// Step scene: plan positions of the foot band's ground points.
    ground: Vec<[f64; 2]>,
    /// Step scene: (station, height above the sidewalk) of the façade
    /// foot's wall points.
    wall: Vec<[f64; 2]>,
}

/// Where the step scene's foot density is measured: right side, `u` and
/// station ranges.
#[derive(Debug, Clone, Copy)]
struct FootBand {
    u: [f64; 2],
    s: [f64; 2],
}

fn tally(
    p: &scanner::ProfilePoints,
    street: &street::Street,
    sides: &[scene::SideParams; 2],
    nbins: usize,
    band: Option<FootBand>,
) -> Tally {
    let mut t = Tally::default();
    for i in 0..p.x.len() {
        let c = p.class[i];
        if let Some(fb) = band {
            if c == C::SIDEWALK {
                let (s, w) = street.local(p.x[i], p.y[i]);
                let u = sides[1].u(w);
                if w < 0.0 && (fb.u[0]..=fb.u[1]).contains(&u) && (fb.s[0]..=fb.s[1]).contains(&s) {
                    t.ground.push([p.x[i], p.y[i]]);
                }
                continue;
            }
        }
        if c != C::FACADE && c != C::STEP_RISER {
            continue;
        }
        let (s, w) = street.local(p.x[i], p.y[i]);
        if c == C::FACADE {
            let side = if w >= 0.0 { 0 } else { 1 };
            let sp = sides[side];
            let above = p.z[i] - street.z(s) - sp.ground_h(sp.u(w));
            if let Some(fb) = band {
                if side == 1 && (0.0..=0.5).contains(&above) && (fb.s[0]..=fb.s[1]).contains(&s) {
                    t.wall.push([s, above]);
                }
            }
            if (0.0..=0.5).contains(&above) && s >= 0.0 && (s.floor() as usize) < nbins {
                t.foot.push((side as u8, s.floor() as u32));
            }
        } else if p.entrance[i] != 0 {
            t.riser.push((p.entrance[i], s, w));
        }
    }
    t
}

/// Density bookkeeping of one 1 m bin of façade.
#[derive(Debug, Clone, Copy)]
struct Bin {
    area: f64,
    predicted: f64,
    distance: f64,
    range: f64,
}

/// Writer configuration of the simulated cloud.
pub fn cloud_writer_config(cfg: &SimConfig) -> LasWriterConfig {
    let o = cfg.crs.origin;
    LasWriterConfig {
        offset: [
            (o[0] / 1000.0).round() * 1000.0,
            (o[1] / 1000.0).round() * 1000.0,
            0.0,
        ],
        crs_wkt: Some(EPSG_25829_WKT.to_string()),
        gps_time_type: GpsTimeType::AdjustedStandard,
        extra_fields: vec![
            ExtraFieldDef::new(
                TRUTH_FIELD,
                ExtraDataType::U8,
                "umbral simulator truth class",
            ),
            ExtraFieldDef::new(
                ENTRANCE_FIELD,
                ExtraDataType::U16,
                "umbral simulator entrance id",
            ),
        ],
        system_identifier: "umbral simulate".to_string(),
        compress: true,
        ..LasWriterConfig::default()
    }
}

/// Simulates the street of `cfg` into `out_dir` (created if missing):
/// `cloud.laz`, `trajectory.csv`, `truth.json`. Prints nothing except the
/// progress bar on stderr when `progress` is set (and stderr is a terminal).
pub fn run(cfg: &SimConfig, out_dir: &Path, progress: bool) -> Result<SimSummary> {
    let started = std::time::Instant::now();
    cfg.validate(Path::new("simulation config"))?;
    std::fs::create_dir_all(out_dir).map_err(|e| Error::io(out_dir, e))?;
    let cloud_path = out_dir.join("cloud.laz");
    let traj_path = out_dir.join("trajectory.csv");
    let truth_path = out_dir.join("truth.json");

    let mut gen = SceneGen::new(cfg);
    let street = gen.street;
    let scanner = Scanner::new(cfg, street);
    let nblocks = gen.block_count();
    let block_len = cfg.street.block_length;
    // Stations a ray can reach from the scanner: on the inside of a curve a
    // metre of station is shorter than a metre of façade.
    let reach = match street.radius {
        Some(r) => cfg.scanner.max_range * r / (r - 25.0).max(r * 0.25) + 2.0,
        None => cfg.scanner.max_range + 2.0,
    };

    let writer = LasWriter::create(&cloud_path, &cloud_writer_config(cfg))?;
    let nprof = scanner.profile_count();
    let chunk = ((cfg.scanner.chunk_seconds * scanner.profile_rate).round() as u64).max(1);
    let bar = if progress {
        let b = indicatif::ProgressBar::with_draw_target(
            Some(nprof),
            indicatif::ProgressDrawTarget::stderr(),
        );
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "simulate {bar:40} {percent:>3}% {msg} eta {eta}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        b
    } else {
        indicatif::ProgressBar::hidden()
    };

    let nbins = cfg.street.length.ceil() as usize + 1;
    let mut bins: [Vec<Option<Bin>>; 2] = [vec![None; nbins], vec![None; nbins]];
    let mut counts: [Vec<u32>; 2] = [vec![0; nbins], vec![0; nbins]];
    let mut entrances: Vec<EntranceTruth> = Vec::new();
    let mut distractors: Vec<DistractorTruth> = Vec::new();
    // Per entrance with a riser: (index into `entrances`, 5 cm bins).
    let mut riser_bins: HashMap<u16, (usize, Vec<u32>)> = HashMap::new();

    let mut loaded: VecDeque<Block> = VecDeque::new();
    let mut next_block = 0u64;
    let mut bvh = Bvh::build(Vec::new());
    let mut pulses = 0u64;
    let sides = gen.sides;
    // Step scene: the foot band of the façade side, away from the ends
    // (the same margin as the façade density bins).
    let band = match (&cfg.step_scene, cfg.street.kind) {
        (Some(ts), StreetKind::Step) => {
            let uf = sides[1].building_line();
            let margin = 10.0f64.min(cfg.street.length / 4.0);
            Some(FootBand {
                u: [uf - ts.foot_band_m, uf],
                s: [margin, cfg.street.length - margin],
            })
        }
        _ => None,
    };
    let cell_m = crate::detectability::Detectability::load_default()?.density_cell_m;
    let mut foot = crate::detectability::FootDensity::new(cell_m);
    let mut wall = crate::detectability::FootDensity::new(cell_m);

    // The cloud is compressed and written on its own thread while the next
    // chunk is being ray cast; two chunks in flight at most.
    let (tx, rx) = crossbeam_channel::bounded::<PointColumns>(1);
    let points = std::thread::scope(|scope| -> Result<u64> {
        let handle = scope.spawn(move || -> Result<u64> {
            let mut writer = writer;
            for cols in rx {
                writer.write(&cols)?;
            }
            writer.finish()
        });
        let mut k0 = 0u64;
        while k0 < nprof {
            let k1 = (k0 + chunk).min(nprof);
            let sa = scanner.profile_station(k0);
            let sb = scanner.profile_station(k1);
            let bmin = ((sa - reach) / block_len).floor().max(0.0) as u64;
            let bmax = (((sb + reach) / block_len).floor().max(0.0) as u64).min(nblocks - 1);
            let mut changed = false;
            while next_block <= bmax {
                let blk = gen.block(next_block);
                register_block(&blk, &gen, &scanner, cfg, &mut bins);
                for e in &blk.entrances {
                    if e.step_count > 0 {
                        let n = ((e.width / 0.05).ceil() as usize).max(1);
                        riser_bins.insert(e.id, (entrances.len(), vec![0; n]));
                    }
                    entrances.push(e.clone());
                }
                distractors.extend(blk.distractors.iter().cloned());
                loaded.push_back(blk);
                next_block += 1;
                changed = true;
            }
            while loaded.front().is_some_and(|b| b.index < bmin) {
                loaded.pop_front();
                changed = true;
            }
            if changed {
                let prims = loaded
                    .iter()
                    .flat_map(|b| b.prims.iter().cloned())
                    .collect();
                bvh = Bvh::build(prims);
            }

            let profiles: Vec<(scanner::ProfilePoints, Tally)> = (k0..k1)
                .into_par_iter()
                .map(|k| {
                    let p = scanner.profile(k, &bvh);
                    let t = tally(&p, &street, &sides, nbins, band);
                    (p, t)
                })
                .collect();
            let n: usize = profiles.iter().map(|(p, _)| p.x.len()).sum();
            let mut cols = PointColumns {
                extra: vec![
                    ExtraColumn {
                        name: TRUTH_FIELD.into(),
                        values: Vec::with_capacity(n),
                    },
                    ExtraColumn {
                        name: ENTRANCE_FIELD.into(),
                        values: Vec::with_capacity(n),
                    },
                ],
                ..PointColumns::default()
            };
            cols.reserve(n);
            for (p, t) in &profiles {
                pulses += p.pulses;
                cols.x.extend_from_slice(&p.x);
                cols.y.extend_from_slice(&p.y);
                cols.z.extend_from_slice(&p.z);
                cols.gps_time.extend_from_slice(&p.t);
                cols.intensity.extend_from_slice(&p.intensity);
                cols.point_source_id.extend_from_slice(&p.head);
                cols.extra[0]
                    .values
                    .extend(p.class.iter().map(|&c| f64::from(c)));
                cols.extra[1]
                    .values
                    .extend(p.entrance.iter().map(|&e| f64::from(e)));
                foot.extend(t.ground.iter().copied());
                wall.extend(t.wall.iter().copied());
                for &(side, b) in &t.foot {
                    counts[side as usize][b as usize] += 1;
                }
                for &(id, s, w) in &t.riser {
                    if let Some((ei, v)) = riser_bins.get_mut(&id) {
                        let e = &entrances[*ei];
                        let along = (s - e.station) * street.stretch(w) + e.width / 2.0;
                        let b = (along / 0.05).floor();
                        if b >= 0.0 && (b as usize) < v.len() {
                            v[b as usize] += 1;
                        }
                    }
                }
            }
            drop(profiles);
            cols.classification.resize(n, 0);
            cols.return_number.resize(n, 1);
            cols.number_of_returns.resize(n, 1);
            if tx.send(cols).is_err() {
                // The writer stopped on an error; it is reported below.
                break;
            }
            bar.inc(k1 - k0);
            bar.set_message(format!("{:.0} m", sb.min(cfg.street.length)));
            k0 = k1;
        }
        drop(tx);
        handle
            .join()
            .map_err(|_| Error::Internal("the cloud writer thread panicked".into()))?
    })?;
    bar.finish_and_clear();

    write_trajectory(&traj_path, &scanner, &street)?;

    for (id, (ei, v)) in &riser_bins {
        let seen = v.iter().filter(|&&c| c > 0).count();
        let e = &mut entrances[*ei];
        debug_assert_eq!(e.id, *id);
        e.riser_visible_fraction = Some(seen as f64 / v.len() as f64);
    }

    let density: Vec<SideDensity> = [Side::Left, Side::Right]
        .iter()
        .map(|&side| side_density(side, &bins[side.index()], &counts[side.index()]))
        .collect();
    let near = if scanner.lane_w <= 0.0 {
        &density[1]
    } else {
        &density[0]
    };
    let (predicted_density, measured_density) = (near.predicted, near.measured);

    let doc = TruthDoc {
        format: "umbral-sim-truth/1",
        config: cfg,
        crs: CrsDoc {
            epsg: EPSG,
            wkt: EPSG_25829_WKT,
        },
        gps_time_type: "adjusted_standard",
        start_gps_time: scanner.t0,
        duration: scanner.duration(),
        label_fields: [TRUTH_FIELD, ENTRANCE_FIELD],
        classes: class_names(),
        sides: gen
            .sides
            .iter()
            .map(|s| SideDoc {
                side: s.side,
                road_half_width: s.road_half,
                curb_height: s.curb_h,
                sidewalk_width: s.sidewalk_w,
                cross_slope_percent: s.slope * 100.0,
            })
            .collect(),
        density: &density,
        entrances: &entrances,
        distractors: &distractors,
        step_scene: band.map(|fb| StepSceneDoc {
            foot_density: foot.density(),
            foot_points: foot.points(),
            foot_cells: foot.cells(),
            cell_m,
            band_m: fb.u[1] - fb.u[0],
            stations: fb.s,
            wall_density: wall.density(),
        }),
    };
    let json = serde_json::to_string_pretty(&doc).map_err(|e| Error::Internal(e.to_string()))?;
    write_atomic(&truth_path, json.as_bytes())?;

    Ok(SimSummary {
        points,
        pulses,
        street_length: cfg.street.length,
        duration: scanner.duration(),
        predicted_density,
        measured_density,
        density,
        entrances: entrances.len(),
        files: vec![cloud_path, traj_path, truth_path],
        elapsed_seconds: started.elapsed().as_secs_f64(),
        foot_density: band.map(|_| foot.density()),
    })
}

/// Records the façade bins of a new block that are plain wall along the
/// whole metre, with their eq. 2 prediction.
fn register_block(
    blk: &Block,
    gen: &SceneGen,
    scanner: &Scanner,
    cfg: &SimConfig,
    bins: &mut [Vec<Option<Bin>>; 2],
) {
    let street = &gen.street;
    let prr = scanner.head_rate * scanner.heads.len() as f64;
    // Skip the street ends, where the scanner does not pass on both sides.
    let margin = 10.0f64.min(cfg.street.length / 4.0);
    for f in &blk.facades {
        let si = f.side.index();
        let sp = gen.sides[si];
        let excl = &blk.foot_excluded[si];
        let wf = sp.w(f.u);
        let st = street.stretch(wf);
        let k0 = f.s0.max(margin).ceil() as i64;
        let k1 = (f.s1.min(cfg.street.length - margin)).floor() as i64;
        for k in k0..k1 {
            let (a, b) = (k as f64, k as f64 + 1.0);
            if excl.iter().any(|&(x, y)| b > x - 0.2 && a < y + 0.2) {
                continue;
            }
            let distance = (wf - scanner.lane_w).abs();
            let dz = scanner.height - (sp.ground_h(f.u) + 0.25);
            let range = distance.hypot(dz);
            let predicted = prr / (std::f64::consts::TAU * range * scanner.speed);
            if let Some(slot) = bins[si].get_mut(k as usize) {
                *slot = Some(Bin {
                    area: st * 0.5,
                    predicted,
                    distance,
                    range,
                });
            }
        }
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

fn side_density(side: Side, bins: &[Option<Bin>], counts: &[u32]) -> SideDensity {
    let used: Vec<(Bin, u32)> = bins
        .iter()
        .zip(counts)
        .filter_map(|(b, &c)| b.map(|b| (b, c)))
        .collect();
    SideDensity {
        side,
        distance: median(used.iter().map(|(b, _)| b.distance).collect()),
        range: median(used.iter().map(|(b, _)| b.range).collect()),
        predicted: median(used.iter().map(|(b, _)| b.predicted).collect()),
        measured: median(used.iter().map(|(b, c)| f64::from(*c) / b.area).collect()),
        bins: used.len(),
    }
}

fn write_trajectory(path: &Path, scanner: &Scanner, street: &street::Street) -> Result<()> {
    let mut text = String::with_capacity(64 * 1024);
    text.push_str("time,x,y,z,roll,pitch,heading\n");
    let hz = scanner.trajectory_rate;
    let n = (scanner.duration() * hz).ceil() as u64;
    let pitch = street.grade.atan().to_degrees();
    for i in 0..=n {
        let dt = i as f64 / hz;
        let p = scanner.pose(dt);
        use std::fmt::Write as _;
        let _ = writeln!(
            text,
            "{:.6},{:.4},{:.4},{:.4},0.00000,{:.5},{:.5}",
            scanner.t0 + dt,
            p.o[0],
            p.o[1],
            p.o[2],
            pitch,
            street.bearing_deg(p.s)
        );
    }
    write_atomic(path, text.as_bytes())
}

/// Writes `bytes` atomically ([`crate::io::atomic::write_atomic`]).
fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    crate::io::atomic::write_atomic(path, bytes)
}
