//! Per-stage benches on a small simulated street (default 15 m, seed 1,
//! default density), simulated once into `target/bench/` and reused.
//!
//! `cargo bench --bench stages` (about a minute); `UMBRAL_BENCH_LENGTH=M`
//! picks another length. Stages: LAZ decode (`read_chunk`), stretch location
//! and overlap routing (`StretchIndex`), ROI isolation, the umbral and paper
//! detectors on the middle stretch, the paper's normals alone (the grid k-NN
//! now, the former kiddo code as "before"), and the LAZ write of the ROI
//! points with their labels. Added with the streaming engine's speed-ups:
//! the producer's decode (geometry and raw records, `read_geometry_raw`),
//! the router over every chunk (`Router::route_raw` with records, closing
//! and recycling each stretch's buffers), the whole per-stretch stage
//! (`detect_stretch`) and the entrance candidates alone. Added by the
//! perf2 branch: the LAZ write in batches of whole chunks for every thread
//! (`labelled_laz_roi_points_batched`, as `points.laz` is written now).

#[path = "../tests/support/normals_kiddo.rs"]
mod normals_kiddo;
#[path = "../tests/support/sim_eval.rs"]
mod sim_eval;

use criterion::{criterion_group, criterion_main, BatchSize, Criterion, Throughput};
use std::collections::HashMap;
use std::hint::black_box;
use std::path::PathBuf;
use std::time::Duration;
use umbral::config::{PipelineConfig, Profile};
use umbral::detect::{detect_stretch, Method};
use umbral::io::las::LasSource;
use umbral::io::las_labelled::LabelledLasWriter;
use umbral::io::open_cloud;
use umbral::model::{label, PointColumns};
use umbral::trajectory::{segment, PathSample, StretchIndex};

/// Points per read, as the engine reads.
const CHUNK: usize = 50_000;

struct Fixture {
    dir: PathBuf,
    /// Stretch frames of the segmentation.
    frames: Vec<umbral::model::StretchFrame>,
    cfg: PipelineConfig,
    profile: Profile,
    street: sim_eval::Street,
    index: StretchIndex,
    /// Every point of the cloud, in file order.
    xyz: Vec<[f64; 3]>,
    /// The middle stretch.
    mid: usize,
}

fn fixture() -> Fixture {
    let length: f64 = std::env::var("UMBRAL_BENCH_LENGTH")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(15.0);
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target"));
    let dir = target.join(format!("bench/stages-straight-{length}m-seed1"));
    sim_eval::simulate(&dir, "straight", length, 1, 1.0);
    let cfg = PipelineConfig::load(None).expect("default config");
    let profile = Profile::load("paper").expect("paper profile");
    let street = sim_eval::load(&dir, &cfg);
    let traj =
        umbral::io::trajectory::read_trajectory(&dir.join("trajectory.csv"), &Default::default())
            .expect("trajectory");
    let path: Vec<PathSample> = traj
        .points
        .iter()
        .map(|p| PathSample::timed(p.time, p.x, p.y, p.z))
        .collect();
    let seg = segment(&path, &cfg.segmentation).expect("segmentation");
    let index = StretchIndex::new(&seg);
    let frames = seg.stretches().to_vec();
    let mut src = open_cloud(&dir.join("cloud.laz")).expect("cloud");
    let mut cols = PointColumns::default();
    let mut xyz = Vec::new();
    while src.read_chunk(CHUNK, &mut cols).expect("read") > 0 {
        xyz.extend((0..cols.x.len()).map(|i| [cols.x[i], cols.y[i], cols.z[i]]));
    }
    let mid = street.stretches.len() / 2;
    eprintln!(
        "bench street: {} ({} points, {} stretches; middle stretch {} with {} points)",
        dir.display(),
        xyz.len(),
        street.stretches.len(),
        mid,
        street.stretches[mid].points.len()
    );
    Fixture {
        dir,
        frames,
        cfg,
        profile,
        street,
        index,
        xyz,
        mid,
    }
}

fn stages(c: &mut Criterion) {
    let f = fixture();
    let n = f.xyz.len() as u64;
    let cloud = f.dir.join("cloud.laz");
    let st = &f.street.stretches[f.mid];

    let mut g = c.benchmark_group("decode");
    g.throughput(Throughput::Elements(n));
    g.bench_function("laz_read_chunk", |b| {
        b.iter(|| {
            let mut src = open_cloud(&cloud).expect("cloud");
            let mut cols = PointColumns::default();
            let mut total = 0usize;
            loop {
                let got = src.read_chunk(CHUNK, &mut cols).expect("read");
                if got == 0 {
                    break total;
                }
                total += got;
            }
        })
    });
    // What the engine's producer does: positions, times and indices only,
    // with the raw records of the same points.
    g.bench_function("laz_read_geometry_raw", |b| {
        b.iter(|| {
            let mut src = LasSource::open(&cloud).expect("cloud");
            let (mut cols, mut raw) = (PointColumns::default(), Vec::new());
            let mut total = 0usize;
            loop {
                let got = src
                    .read_geometry_raw(CHUNK, &mut cols, &mut raw)
                    .expect("read");
                if got == 0 {
                    break total;
                }
                total += got;
            }
        })
    });
    g.finish();

    // The router over the whole cloud, as the engine drives it on a
    // time-ordered file: chunks in file order, a stretch closed once the
    // stream is three stretches past it (the engine decides by GPS time;
    // points arriving later are counted as late), its buffers given back
    // as a worker gives them.
    let chunks = geometry_chunks(&cloud);
    let record_len = LasSource::open(&cloud).expect("cloud").record_len();
    let mut g = c.benchmark_group("router");
    g.throughput(Throughput::Elements(n));
    g.bench_function("router_route_raw_close", |b| {
        b.iter(|| {
            let mut r = umbral::stream::Router::new(&f.index).with_records(record_len);
            let (mut next, mut kept) = (0usize, 0usize);
            let (mut hint, nf) = (0usize, f.frames.len());
            for (cols, raw) in &chunks {
                r.route_raw(0, cols, raw);
                let last = cols.len() - 1;
                if let Some(loc) =
                    f.index
                        .locate_near(hint, cols.x[last], cols.y[last], cols.z[last])
                {
                    hint = loc.stretch;
                }
                while next + 3 <= hint {
                    let (s, rec) = r.close_carried(next, &f.frames[next]).expect("close");
                    kept += s.points.len();
                    r.recycle(s.points, rec);
                    next += 1;
                }
            }
            while next < nf {
                let (s, _) = r.close_carried(next, &f.frames[next]).expect("close");
                kept += s.points.len();
                next += 1;
            }
            black_box((kept, r.counts().late))
        })
    });
    g.finish();

    let mut g = c.benchmark_group("route");
    g.throughput(Throughput::Elements(n));
    g.bench_function("stretch_index_locate_near", |b| {
        b.iter(|| {
            let (mut hint, mut owned, mut overlap) = (0usize, 0usize, 0usize);
            for p in &f.xyz {
                if let Some(loc) = f.index.locate_near(hint, p[0], p[1], p[2]) {
                    hint = loc.stretch;
                    owned += 1;
                    overlap += f.index.overlap_targets(&loc).iter().count();
                }
            }
            black_box((owned, overlap))
        })
    });
    g.finish();

    let mut g = c.benchmark_group("stretch");
    g.throughput(Throughput::Elements(st.points.len() as u64));
    g.bench_function("roi_isolate", |b| {
        b.iter(|| umbral::roi::isolate(black_box(st), &f.cfg.roi))
    });
    let rois = umbral::roi::isolate(st, &f.cfg.roi);
    let local = umbral::roi::LocalCoords::of(st);
    // The detector with each side's door openings, as `detect_stretch`
    // runs it (the openings found once, outside the loop).
    let open: Vec<_> = rois
        .iter()
        .map(|r| umbral::entrance::find::door_openings(&local, r, &f.cfg.entrances))
        .collect();
    let detect = |k: usize, r| {
        umbral::steps_umbral::detect_at_openings(st, r, &f.cfg, &f.profile.step, &open[k])
    };
    g.bench_function("umbral_detect", |b| {
        b.iter(|| {
            rois.iter()
                .enumerate()
                .map(|(k, r)| detect(k, r))
                .collect::<Vec<_>>()
        })
    });
    g.bench_function("paper_detect", |b| {
        b.iter(|| {
            rois.iter()
                .map(|r| umbral::steps::detect(st, r, &f.cfg.steps, &f.profile.step))
                .collect::<Vec<_>>()
        })
    });
    // Door openings, cross-sections, ramps and foot densities of both
    // sides, from the stretch's local coordinates (computed once, as
    // `detect_stretch` does).
    let dets: Vec<_> = rois.iter().enumerate().map(|(k, r)| detect(k, r)).collect();
    g.bench_function("entrance_candidates", |b| {
        b.iter(|| {
            rois.iter()
                .zip(&dets)
                .map(|(r, d)| {
                    let mut labels = d.labels.clone();
                    umbral::entrance::find::side_candidates_in(
                        st,
                        &local,
                        r,
                        &umbral::entrance::find::door_openings(&local, r, &f.cfg.entrances),
                        &d.steps,
                        &mut labels,
                        &f.cfg.entrances,
                    )
                })
                .collect::<Vec<_>>()
        })
    });
    // The whole per-stretch stage a worker runs.
    g.bench_function("detect_stretch", |b| {
        b.iter(|| detect_stretch(black_box(st), &f.cfg, &f.profile, Method::Umbral))
    });
    g.finish();

    // The paper's normals alone, on the larger ROI side of the stretch.
    let clouds = normals_kiddo::roi_clouds(std::slice::from_ref(st), &f.cfg);
    if let Some(pts) = clouds.iter().max_by_key(|c| c.len()) {
        eprintln!("normals: {} ROI points, k = {}", pts.len(), f.cfg.steps.knn);
        let mut g = c.benchmark_group("normals");
        g.throughput(Throughput::Elements(pts.len() as u64));
        g.bench_function("grid_knn_after", |b| {
            b.iter(|| umbral::steps::normal_nz(black_box(pts), f.cfg.steps.knn))
        });
        g.bench_function("kiddo_before", |b| {
            b.iter(|| normals_kiddo::normal_nz_kiddo(black_box(pts), f.cfg.steps.knn))
        });
        g.finish();
    }

    // points.laz of the default run: the ROI points' raw records + labels.
    let (records, labels, layout) = roi_records(&f);
    let out = tempfile::tempdir().expect("tempdir");
    let mut g = c.benchmark_group("write");
    g.throughput(Throughput::Elements(labels.len() as u64));
    g.bench_function("labelled_laz_roi_points", |b| {
        b.iter_batched(
            || out.path().join("points.laz"),
            |path| {
                let mut w = LabelledLasWriter::create(&path, &layout, true).expect("writer");
                let len = layout.record_len;
                for (r, l) in records.chunks(CHUNK * len).zip(labels.chunks(CHUNK)) {
                    w.write(r, l).expect("write");
                }
                w.finish().expect("finish")
            },
            BatchSize::PerIteration,
        )
    });
    // As `write_carried` hands them over: batches of two whole LAZ chunks
    // per thread, so that every thread compresses a chunk (the bytes are
    // the same as above).
    let batch = 2 * umbral::io::las_labelled::LAZ_CHUNK_POINTS * rayon::current_num_threads();
    g.bench_function("labelled_laz_roi_points_batched", |b| {
        b.iter_batched(
            || out.path().join("points.laz"),
            |path| {
                let mut w = LabelledLasWriter::create(&path, &layout, true).expect("writer");
                let len = layout.record_len;
                for (r, l) in records.chunks(batch * len).zip(labels.chunks(batch)) {
                    w.write(r, l).expect("write");
                }
                w.finish().expect("finish")
            },
            BatchSize::PerIteration,
        )
    });
    g.finish();
}

/// The cloud as the engine's producer reads it: per chunk, the positions,
/// times and indices, and the raw records.
fn geometry_chunks(cloud: &std::path::Path) -> Vec<(PointColumns, Vec<u8>)> {
    let mut src = LasSource::open(cloud).expect("cloud");
    let mut out = Vec::new();
    loop {
        let (mut cols, mut raw) = (PointColumns::default(), Vec::new());
        if src
            .read_geometry_raw(CHUNK, &mut cols, &mut raw)
            .expect("read")
            == 0
        {
            break out;
        }
        out.push((cols, raw));
    }
}

/// Raw records and umbral labels of the points some ROI holds.
fn roi_records(f: &Fixture) -> (Vec<u8>, Vec<u8>, umbral::io::las::RawLayout) {
    let mut by_id: HashMap<u64, u8> = HashMap::new();
    for st in &f.street.stretches {
        let r = detect_stretch(st, &f.cfg, &f.profile, Method::Umbral);
        for (k, &l) in r.labels.iter().enumerate() {
            if l != label::OUTSIDE {
                let _ = by_id.insert(st.points.id[k], l);
            }
        }
    }
    let mut src = LasSource::open(&f.dir.join("cloud.laz")).expect("cloud");
    let layout = src.raw_layout();
    let len = layout.record_len;
    let (mut raw, mut records, mut labels) = (Vec::new(), Vec::new(), Vec::new());
    let mut id = 0u64;
    loop {
        let got = src.read_raw_chunk(CHUNK, &mut raw).expect("raw read");
        if got == 0 {
            break;
        }
        for i in 0..got {
            id += 1;
            if let Some(&l) = by_id.get(&id) {
                records.extend_from_slice(&raw[i * len..(i + 1) * len]);
                labels.push(l);
            }
        }
    }
    eprintln!("write: {} ROI points of {id}", labels.len());
    (records, labels, layout)
}

fn config() -> Criterion {
    Criterion::default()
        .sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(3))
}

criterion_group! {
    name = benches;
    config = config();
    targets = stages
}
criterion_main!(benches);
