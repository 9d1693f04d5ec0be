//! The output files of a run: `points.laz` (or `points-K.laz`) and
//! `steps.geojson` / `steps.csv`.
//!
//! The point file is written one of two ways:
//! - **carried** (`--points roi|steps`, every input LAS/LAZ with one record
//!   layout): the streaming pass kept the raw records of the labelled
//!   points in a spool, in stretch order ([`crate::stream::carry`]); they
//!   are read back, given their final labels (after the border merge) and
//!   compressed. No input is decoded twice.
//! - **second pass** (`--points all`, PLY/XYZ inputs, inputs of different
//!   layouts): every input is read again in file order against the sorted
//!   label map of the streaming pass.

use super::{CloudPass, PointsChoice};
use crate::detectability::StepDetectability;
use crate::error::{Error, Result};
use crate::io::csv_out::{CsvColumn, CsvWriter, Field};
use crate::io::geo::ToWgs84;
use crate::io::geojson::{Feature, GeoJsonOptions, GeoJsonWriter, Geometry, Position};
use crate::io::las::{LasSource, RawLayout};
use crate::io::las_labelled::{LabelledLasWriter, LABEL_FIELD};
use crate::io::las_writer::{ExtraDataType, ExtraFieldDef, LasWriter, LasWriterConfig};
use crate::io::{open_cloud, CloudFormat, GpsTimeType};
use crate::model::{ExtraColumn, PointColumns, Side, Step};
use crate::stream::carry::{Carry, RecordSpool};
use crate::stream::labels::FileLabels;
use crate::stream::{self, LabelStore, Progress};
use std::path::{Path, PathBuf};

/// The layout key of a LAS input: inputs with equal keys share one file.
fn las_key(l: &RawLayout) -> (u8, usize, [u64; 3], [u64; 3], Vec<u8>) {
    (
        l.point_format,
        l.record_len,
        l.scale.map(f64::to_bits),
        l.offset.map(f64::to_bits),
        l.extra_bytes_vlr().unwrap_or_default().to_vec(),
    )
}

/// The inputs' common raw layout when the streaming pass can carry the
/// records of `points.laz` (module docs), with the spool to use in `out`.
pub(super) fn carry_plan(
    clouds: &[PathBuf],
    infos: &[crate::io::CloudInfo],
    choice: PointsChoice,
    out: &Path,
) -> Result<Option<(Carry, RawLayout)>> {
    if !matches!(choice, PointsChoice::Roi | PointsChoice::Steps)
        || !infos
            .iter()
            .all(|i| matches!(i.format, CloudFormat::Las | CloudFormat::Laz))
    {
        return Ok(None);
    }
    let mut layouts = Vec::new();
    for c in clouds {
        layouts.push(LasSource::open(c)?.raw_layout());
    }
    if !layouts.windows(2).all(|w| las_key(&w[0]) == las_key(&w[1])) {
        return Ok(None);
    }
    let layout = layouts.swap_remove(0);
    let carry = Carry {
        record_len: layout.record_len,
        spool: out.join(format!(".umbral-points-{}.spool", std::process::id())),
    };
    Ok(Some((carry, layout)))
}

/// Points handed to the LAZ writer at once by [`write_carried`], per
/// thread: whole LAZ chunks (the `las` writer's 50,000 points), two per
/// thread, so that the laz crate's parallel compressor has a chunk for
/// every thread and none is left over to be compressed alone. The batch
/// size does not change the file: chunks are cut every 50,000 points of
/// the stream whatever the batches, and written in order.
const CARRIED_BATCH_PER_THREAD: usize = 2 * crate::io::las_labelled::LAZ_CHUNK_POINTS;

/// Writes `points.laz` from the records carried by the streaming pass:
/// the spooled labelled points, in stretch order, with their final labels;
/// returns the file and the number of points.
///
/// A reader thread reads the spool, resolves the labels and cuts the kept
/// records into batches of whole LAZ chunks while this thread compresses
/// the batch before on the rayon pool (chunks in parallel, written in
/// order): the bytes are the same for any thread count.
pub(super) fn write_carried(
    spool: &mut RecordSpool,
    layout: &RawLayout,
    labels: &LabelStore,
    choice: PointsChoice,
    out: &Path,
    progress: &Progress,
) -> Result<(Vec<PathBuf>, u64)> {
    let dest = out.join("points.laz");
    let mut w = LabelledLasWriter::create(&dest, layout, true)?;
    let len = spool.record_len();
    let batch = CARRIED_BATCH_PER_THREAD * rayon::current_num_threads().max(1);
    let mut r = spool.reader()?;
    // Two batches in flight (one sent, one being filled), and their
    // buffers going back to be filled again.
    let (tx, rx) = crossbeam_channel::bounded::<Result<Batch>>(1);
    let (free_tx, free_rx) = crossbeam_channel::bounded::<Batch>(2);
    std::thread::scope(|ts| -> Result<()> {
        let reader = ts.spawn(move || {
            if let Err(e) = carried_batches(&mut r, len, labels, choice, batch, &tx, &free_rx) {
                let _ = tx.send(Err(e));
            }
        });
        // On an error the receiver is dropped on return, which ends the
        // reader at its next send.
        for b in rx {
            let b = b?;
            progress.points(b.read);
            w.write(&b.records, &b.labels)?;
            let _ = free_tx.try_send(b);
        }
        // A reader that panicked has dropped its sender too: the loop
        // ended early, and the file must not be finished short.
        reader
            .join()
            .map_err(|_| Error::Internal("the spool reader panicked".into()))
    })?;
    let total = w.finish()?;
    Ok((vec![dest], total))
}

/// Kept records with their labels, and the spool records read for them.
#[derive(Default)]
struct Batch {
    records: Vec<u8>,
    labels: Vec<u8>,
    read: usize,
}

/// Reads the spool to its end and sends the kept records in batches of
/// `batch` points (the last one shorter), in spool order.
fn carried_batches(
    r: &mut crate::stream::carry::SpoolReader<'_>,
    len: usize,
    labels: &LabelStore,
    choice: PointsChoice,
    batch: usize,
    tx: &crossbeam_channel::Sender<Result<Batch>>,
    free: &crossbeam_channel::Receiver<Batch>,
) -> Result<()> {
    let gone = || Error::Internal("the LAZ writer stopped".into());
    let (mut ids, mut carried, mut records) = (Vec::new(), Vec::new(), Vec::new());
    let mut cur = Batch::default();
    loop {
        let n = r.next_batch(
            stream::producer::CHUNK,
            &mut ids,
            &mut carried,
            &mut records,
        )?;
        cur.read += n;
        for (k, (id, c)) in ids.iter().zip(&carried).enumerate() {
            let l = labels.resolve(*id, *c);
            if choice.keeps(l) {
                cur.records
                    .extend_from_slice(&records[k * len..(k + 1) * len]);
                cur.labels.push(l);
            }
        }
        if n == 0 || cur.labels.len() >= batch {
            let mut next = free.try_recv().unwrap_or_default();
            next.records.clear();
            next.labels.clear();
            next.read = 0;
            if n != 0 {
                // Whole chunks go; the rest starts the next batch.
                next.records.extend_from_slice(&cur.records[batch * len..]);
                next.labels.extend_from_slice(&cur.labels[batch..]);
                cur.records.truncate(batch * len);
                cur.labels.truncate(batch);
            }
            tx.send(Ok(std::mem::replace(&mut cur, next)))
                .map_err(|_| gone())?;
        }
        if n == 0 {
            return Ok(());
        }
    }
}

/// Writes the chosen points of every input with their labels, reading the
/// inputs again; returns the files written and the number of points.
pub(super) fn write_points(
    clouds: &[PathBuf],
    passes: &[CloudPass],
    labels: &LabelStore,
    choice: PointsChoice,
    out: &Path,
    progress: &Progress,
) -> Result<(Vec<PathBuf>, u64)> {
    if choice == PointsChoice::None {
        return Ok((Vec::new(), 0));
    }
    let is_las = |p: &CloudPass| matches!(p.info.format, CloudFormat::Las | CloudFormat::Laz);
    let mut layouts = Vec::new();
    for (c, p) in clouds.iter().zip(passes) {
        layouts.push(if is_las(p) {
            Some(LasSource::open(c)?.raw_layout())
        } else {
            None
        });
    }
    let one_file = clouds.len() == 1
        || (layouts.iter().all(Option::is_some)
            && layouts
                .windows(2)
                .all(|w| las_key(w[0].as_ref().unwrap()) == las_key(w[1].as_ref().unwrap())));
    let name = |k: usize| {
        if one_file {
            out.join("points.laz")
        } else {
            out.join(format!("points-{k}.laz"))
        }
    };
    let mut files = Vec::new();
    let mut total = 0u64;
    let mut shared: Option<LabelledLasWriter> = None;
    let mut records = Vec::new();
    let mut kept = Vec::new();
    let mut lab = Vec::new();
    for (k, c) in clouds.iter().enumerate() {
        let mut file_labels = labels.file_cursor(k);
        if let Some(layout) = &layouts[k] {
            let mut src = LasSource::open(c)?;
            if passes.get(k).is_some_and(|p| !p.lost.is_empty()) {
                // The chunks the streaming pass skipped fail again.
                src.skip_bad_chunks();
            }
            let mut own: Option<LabelledLasWriter> = None;
            let w: &mut LabelledLasWriter = if one_file {
                if shared.is_none() {
                    shared = Some(LabelledLasWriter::create(&name(0), layout, true)?);
                    files.push(name(0));
                }
                shared.as_mut().unwrap()
            } else {
                files.push(name(k));
                own.insert(LabelledLasWriter::create(&name(k), layout, true)?)
            };
            let len = layout.record_len;
            // Only the points the streaming pass read (a truncated input
            // under --keep-going ends at its break; skipped chunks are
            // skipped again).
            let limit = passes.get(k).map_or(0, |p| p.points);
            let mut at = 0usize;
            // Nothing of this file is kept: no need to decode it again.
            let any = choice == PointsChoice::All || file_labels.any(|l| choice.keeps(l));
            loop {
                if !any {
                    break;
                }
                let want = limit
                    .saturating_sub(at as u64)
                    .min(stream::producer::CHUNK as u64);
                if want == 0 {
                    break;
                }
                let n = src.read_raw_chunk(want as usize, &mut records)?;
                if n == 0 {
                    break;
                }
                kept.clear();
                lab.clear();
                progress.points(n);
                // The file index of the first (past any skipped chunk).
                let base = src.last_start();
                for i in 0..n {
                    let l = file_labels.label_at(base + i as u64);
                    if choice.keeps(l) {
                        kept.extend_from_slice(&records[i * len..(i + 1) * len]);
                        lab.push(l);
                    }
                }
                w.write(&kept, &lab)?;
                total += lab.len() as u64;
                at += n;
            }
            if let Some(w) = own {
                let _ = w.finish()?;
            }
        } else {
            let limit = passes.get(k).map_or(0, |p| p.points);
            total += write_columns(c, &name(k), &mut file_labels, choice, limit, progress)?;
            files.push(name(k));
        }
    }
    if let Some(w) = shared {
        let _ = w.finish()?;
    }
    Ok((files, total))
}

/// A PLY/XYZ input written as LAS 1.4 format 6 from its columns.
fn write_columns(
    cloud: &Path,
    dest: &Path,
    labels: &mut FileLabels<'_>,
    choice: PointsChoice,
    limit: u64,
    progress: &Progress,
) -> Result<u64> {
    let mut src = open_cloud(cloud)?;
    let info = src.info().clone();
    let mut fields: Vec<ExtraFieldDef> = info
        .extra_fields
        .iter()
        .filter(|n| n.as_str() != LABEL_FIELD)
        .map(|n| ExtraFieldDef::new(n, ExtraDataType::F64, ""))
        .collect();
    fields.push(ExtraFieldDef::new(
        LABEL_FIELD,
        ExtraDataType::U8,
        "umbral label",
    ));
    let offset = info
        .bounds
        .filter(|b| !b.is_empty())
        .map(|b| [b.min[0].floor(), b.min[1].floor(), 0.0])
        .unwrap_or([0.0; 3]);
    let cfg = LasWriterConfig {
        offset,
        extra_fields: fields,
        compress: true,
        gps_time_type: info.gps_time_type.unwrap_or(GpsTimeType::AdjustedStandard),
        crs_wkt: info.crs.wkt.clone(),
        ..LasWriterConfig::default()
    };
    let mut w = LasWriter::create(dest, &cfg)?;
    let mut cols = PointColumns::default();
    let mut sel = PointColumns::default();
    let mut at = 0u64;
    loop {
        let want = limit.saturating_sub(at).min(stream::producer::CHUNK as u64);
        if want == 0 {
            break;
        }
        let n = src.read_chunk(want as usize, &mut cols)?;
        if n == 0 {
            break;
        }
        at += n as u64;
        progress.points(n);
        sel.clear();
        sel.extra = cfg.extra_fields[..cfg.extra_fields.len() - 1]
            .iter()
            .map(|f| ExtraColumn {
                name: f.name.clone(),
                values: Vec::new(),
            })
            .chain([ExtraColumn {
                name: LABEL_FIELD.into(),
                values: Vec::new(),
            }])
            .collect();
        for i in 0..n {
            let l = labels.label_at(cols.index[i]);
            if !choice.keeps(l) {
                continue;
            }
            sel.x.push(cols.x[i]);
            sel.y.push(cols.y[i]);
            sel.z.push(cols.z[i]);
            sel.gps_time.push(cols.gps_time[i]);
            sel.intensity.push(cols.intensity[i]);
            sel.classification.push(cols.classification[i]);
            sel.return_number.push(cols.return_number[i].min(15));
            sel.number_of_returns
                .push(cols.number_of_returns[i].min(15));
            sel.point_source_id.push(cols.point_source_id[i]);
            let last = sel.extra.len() - 1;
            for e in &mut sel.extra[..last] {
                let v = cols.extra(&e.name).map_or(f64::NAN, |c| c[i]);
                e.values.push(v);
            }
            sel.extra[last].values.push(f64::from(l));
        }
        w.write(&sel)?;
    }
    w.finish()
}
fn side_name(s: Side) -> &'static str {
    match s {
        Side::Left => "left",
        Side::Right => "right",
    }
}

/// Writes `steps.geojson` (WGS84; not with `--crs local`, `geo` None) and
/// `steps.csv` (source CRS): the barrier steps and the steps demoted for
/// being lower than the detectable height, each with its detectability.
pub(super) fn write_steps(
    steps: &[(&Step, StepDetectability)],
    geo: Option<&ToWgs84>,
    profile: &str,
    out: &Path,
) -> Result<()> {
    let mut gj = geo
        .map(|_| GeoJsonWriter::create(out.join("steps.geojson"), &GeoJsonOptions::wgs84("steps")))
        .transpose()?;
    if geo.is_none() {
        // A steps.geojson of an earlier run would be taken for this one's.
        match std::fs::remove_file(out.join("steps.geojson")) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                return Err(Error::io(out.join("steps.geojson"), e))
            }
            _ => {}
        }
    }
    let cols = [
        CsvColumn::new("id"),
        CsvColumn::new("stretch"),
        CsvColumn::new("side"),
        CsvColumn::fixed("x", 3),
        CsvColumn::fixed("y", 3),
        CsvColumn::fixed("x0", 3),
        CsvColumn::fixed("y0", 3),
        CsvColumn::fixed("z0", 3),
        CsvColumn::fixed("x1", 3),
        CsvColumn::fixed("y1", 3),
        CsvColumn::fixed("z1", 3),
        CsvColumn::fixed("height_max_m", 4),
        CsvColumn::fixed("height_median_m", 4),
        CsvColumn::fixed("width_m", 3),
        CsvColumn::fixed("ground_z", 3),
        CsvColumn::new("points"),
        CsvColumn::new("profile"),
        CsvColumn::fixed("foot_density_pts_m2", 1),
        CsvColumn::fixed("detectable_m", 4),
        CsvColumn::new("below_detectable"),
        CsvColumn::new("barrier"),
        CsvColumn::new("bins"),
        CsvColumn::new("strong_bins"),
        CsvColumn::new("wide_bins"),
        CsvColumn::new("support_lower"),
        CsvColumn::new("support_upper"),
        CsvColumn::fixed("bin_se_m", 4),
        CsvColumn::fixed("height_se_m", 4),
        CsvColumn::fixed("upper_slope", 3),
        CsvColumn::fixed("lower_slope", 3),
        CsvColumn::fixed("lower_rise_m", 4),
        CsvColumn::new("well_supported"),
        CsvColumn::fixed("door_width_m", 3),
    ];
    let mut csv = CsvWriter::create(out.join("steps.csv"), &cols)?;
    let finite = |v: f64| v.is_finite().then_some(v);
    for (k, (s, d)) in steps.iter().enumerate() {
        let [a, b] = s.edge;
        let det = finite(d.detectable_m);
        let ev = s.evidence;
        let (cx, cy) = ((a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0);
        if let (Some(geo), Some(gj)) = (geo, gj.as_mut()) {
            let (lon0, lat0) = geo.lonlat(a[0], a[1])?;
            let (lon1, lat1) = geo.lonlat(b[0], b[1])?;
            let r3 = |v: f64| (v * 1000.0).round() / 1000.0;
            let r4 = |v: f64| (v * 10000.0).round() / 10000.0;
            let f = Feature::new(Geometry::LineString(vec![
                Position::xyz(lon0, lat0, a[2]),
                Position::xyz(lon1, lat1, b[2]),
            ]))
            .with("id", k as u64)
            .with(
                "height_m",
                serde_json::json!({"max": r4(s.height_max_m), "median": r4(s.height_median_m)}),
            )
            .with("width_m", r3(s.width_m))
            .with("door_width_m", s.door_width_m.map(r3))
            .with("side", side_name(s.side))
            .with("stretch", s.stretch as u64)
            .with("x", r3(cx))
            .with("y", r3(cy))
            .with("profile", profile)
            .with(
                "foot_density_pts_m2",
                finite(d.density_pts_m2).map(|v| (v * 10.0).round() / 10.0),
            )
            .with("detectable_m", det.map(r4))
            .with("below_detectable", d.below_detectable)
            .with("barrier", s.barrier)
            .with(
                "evidence",
                serde_json::json!({
                    "bins": ev.bins,
                    "strong_bins": ev.strong_bins,
                    "wide_bins": ev.wide_bins,
                    "support_lower": ev.support_lower,
                    "support_upper": ev.support_upper,
                    "bin_se_m": r4(ev.bin_se_m),
                    "height_se_m": r4(ev.height_se_m),
                    "upper_slope": (ev.upper_slope * 1000.0).round() / 1000.0,
                    "lower_slope": (ev.lower_slope * 1000.0).round() / 1000.0,
                    "lower_rise_m": r4(ev.lower_rise_m),
                }),
            )
            .with("well_supported", d.well_supported);
            gj.write_feature(&f)?;
        }
        csv.write_row(&[
            Field::from(k),
            Field::from(s.stretch),
            Field::from(side_name(s.side)),
            Field::from(cx),
            Field::from(cy),
            Field::from(a[0]),
            Field::from(a[1]),
            Field::from(a[2]),
            Field::from(b[0]),
            Field::from(b[1]),
            Field::from(b[2]),
            Field::from(s.height_max_m),
            Field::from(s.height_median_m),
            Field::from(s.width_m),
            Field::from(s.ground_z),
            Field::from(s.point_ids.len()),
            Field::from(profile),
            finite(d.density_pts_m2).map_or(Field::Empty, Field::Float),
            det.map_or(Field::Empty, Field::Float),
            Field::Bool(d.below_detectable),
            Field::Bool(s.barrier),
            Field::from(ev.bins),
            Field::from(ev.strong_bins),
            Field::from(ev.wide_bins),
            Field::from(ev.support_lower),
            Field::from(ev.support_upper),
            Field::Float(ev.bin_se_m),
            Field::Float(ev.height_se_m),
            Field::Float(ev.upper_slope),
            Field::Float(ev.lower_slope),
            Field::Float(ev.lower_rise_m),
            Field::Bool(d.well_supported),
            s.door_width_m.map_or(Field::Empty, Field::Float),
        ])?;
    }
    if let Some(gj) = gj {
        let _ = gj.finish()?;
    }
    let _ = csv.finish()?;
    Ok(())
}
