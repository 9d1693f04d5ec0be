//! Plain-text rendering of `umbral info` reports.

use crate::inspect::{describe_time_type, FileReport, TrajectoryReport};
use crate::io::{CloudFormat, CrsSource, GpsTimeType};
use crate::timebase::adjusted_to_utc_string;
use std::fmt::Write;

/// Formats an integer with thousands separators.
pub fn thousands(n: u64) -> String {
    let s = n.to_string();
    let mut out = String::new();
    for (i, c) in s.chars().enumerate() {
        if i > 0 && (s.len() - i).is_multiple_of(3) {
            out.push(',');
        }
        out.push(c);
    }
    out
}

fn bytes(n: u64) -> String {
    if n >= 1 << 30 {
        format!("{:.2} GiB", n as f64 / (1u64 << 30) as f64)
    } else if n >= 1 << 20 {
        format!("{:.1} MiB", n as f64 / (1u64 << 20) as f64)
    } else if n >= 1 << 10 {
        format!("{:.1} KiB", n as f64 / 1024.0)
    } else {
        format!("{n} B")
    }
}

/// The CRS name out of a WKT (the first quoted string), if any.
fn wkt_name(wkt: &str) -> Option<&str> {
    let a = wkt.find('"')?;
    let rest = &wkt[a + 1..];
    let b = rest.find('"')?;
    Some(&rest[..b])
}

fn time_text(t: f64, ty: Option<GpsTimeType>) -> String {
    match ty {
        Some(GpsTimeType::AdjustedStandard) => {
            format!("{t:.3} ({})", adjusted_to_utc_string(t))
        }
        _ => format!("{t:.3}"),
    }
}

/// One cloud, as text.
pub fn file_text(r: &FileReport) -> String {
    let h = &r.header;
    let mut s = String::new();
    let _ = writeln!(s, "{}", h.path.display());
    let fmt = match h.format {
        CloudFormat::Las => "LAS",
        CloudFormat::Laz => "LAZ",
        CloudFormat::Ply => "PLY",
        CloudFormat::Xyz => "XYZ text",
    };
    let mut kind = fmt.to_string();
    if let (Some(v), Some(pf)) = (&h.version, h.point_format) {
        kind = format!(
            "{fmt} (LAS {v}, point format {pf}{})",
            if h.is_copc { ", COPC" } else { "" }
        );
    }
    let _ = writeln!(s, "  format        {kind}, {}", bytes(h.file_size));
    match h.point_count {
        Some(c) => {
            let legacy = h
                .legacy_point_count
                .map(|l| format!(" (legacy 32-bit count {})", thousands(l as u64)))
                .unwrap_or_default();
            let _ = writeln!(s, "  points        {}{legacy}", thousands(c));
        }
        None => {
            let _ = writeln!(s, "  points        not in a header (text file)");
        }
    }
    if let Some(sc) = &r.scan {
        let _ = writeln!(s, "  read          {} points", thousands(sc.points_read));
    }
    let b = r.scan.as_ref().and_then(|x| x.bounds).or(h.bounds);
    if let Some(b) = b {
        let _ = writeln!(
            s,
            "  bounds        x {:.3} .. {:.3}  y {:.3} .. {:.3}  z {:.3} .. {:.3}  ({:.1} x {:.1} x {:.1} m)",
            b.min[0],
            b.max[0],
            b.min[1],
            b.max[1],
            b.min[2],
            b.max[2],
            b.max[0] - b.min[0],
            b.max[1] - b.min[1],
            b.max[2] - b.min[2]
        );
    }
    if let (Some(sc), Some(of)) = (h.scale, h.offset) {
        let _ = writeln!(
            s,
            "  scale/offset  {} {} {} / {} {} {}",
            sc[0], sc[1], sc[2], of[0], of[1], of[2]
        );
    }
    let crs = match (h.crs.epsg, h.crs.source) {
        (_, CrsSource::None) => "none in the file".to_string(),
        (e, src) => {
            let from = if src == CrsSource::Wkt {
                "WKT VLR"
            } else {
                "GeoTIFF keys"
            };
            let name = h
                .crs
                .wkt
                .as_deref()
                .and_then(wkt_name)
                .map(|n| format!(" \"{n}\""))
                .unwrap_or_default();
            match e {
                Some(e) => format!("EPSG:{e}{name} (from {from})"),
                None => format!("no EPSG code{name} (from {from})"),
            }
        }
    };
    let _ = writeln!(s, "  crs           {crs}");
    let _ = writeln!(s, "  gps time      {}", describe_time_type(h.gps_time_type));
    if let Some(sc) = &r.scan {
        if let Some([a, b]) = sc.time_range {
            let _ = writeln!(
                s,
                "  time range    {} .. {} ({:.3} s)",
                time_text(a, h.gps_time_type),
                time_text(b, h.gps_time_type),
                b - a
            );
        }
        let _ = writeln!(
            s,
            "  density       {:.0} pts/m² over {:.0} m² of occupied plan area ({} m cells)",
            sc.density_per_m2, sc.occupied_area_m2, sc.cell_m
        );
    }
    if !h.extra_fields.is_empty() {
        let _ = writeln!(s, "  extra fields  {}", h.extra_fields.join(", "));
    }
    if let Some(g) = &h.generating_software {
        let _ = writeln!(s, "  software      {g}");
    }
    for w in &r.warnings {
        let _ = writeln!(s, "  warning       {w}");
    }
    s
}

/// The trajectory check, as text.
pub fn trajectory_text(t: &TrajectoryReport) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "trajectory {}", t.path.display());
    let _ = writeln!(
        s,
        "  samples       {}, {:.1} m of path",
        thousands(t.samples as u64),
        t.length_m
    );
    match (t.time_range, t.time_base) {
        (Some([a, b]), Some(base)) => {
            let _ = writeln!(
                s,
                "  time range    {a:.3} .. {b:.3} ({:.3} s), {}",
                b - a,
                base.describe()
            );
        }
        _ => {
            let _ = writeln!(s, "  time          none (a path without time)");
        }
    }
    if t.gaps.is_empty() {
        if t.time_range.is_some() {
            let _ = writeln!(s, "  gaps          none");
        }
    } else {
        let _ = writeln!(s, "  gaps          {}", t.gaps.len());
        for g in t.gaps.iter().take(10) {
            let _ = writeln!(
                s,
                "                {:.3} .. {:.3} ({:.3} s)",
                g[0],
                g[1],
                g[1] - g[0]
            );
        }
    }
    for c in &t.clouds {
        let _ = writeln!(s, "  vs {}", c.path.display());
        if let Some(n) = &c.time_base_note {
            let _ = writeln!(s, "    time base   {n}");
        }
        if let (Some(o), Some(f)) = (c.time_overlap_s, c.time_covered_fraction) {
            let _ = writeln!(
                s,
                "    overlap     {o:.3} s, {:.1} % of the cloud's time span",
                100.0 * f
            );
        }
        if c.bounds_distance_m.is_finite() {
            if c.bounds_distance_m == 0.0 {
                let _ = writeln!(
                    s,
                    "    distance    the path runs through the cloud's bounds; farthest corner {:.1} m from it",
                    c.farthest_corner_m
                );
            } else {
                let _ = writeln!(
                    s,
                    "    distance    the cloud's bounds are {:.1} m from the path (farthest corner {:.1} m)",
                    c.bounds_distance_m, c.farthest_corner_m
                );
            }
        }
        for w in &c.warnings {
            let _ = writeln!(s, "    warning     {w}");
        }
    }
    s
}
