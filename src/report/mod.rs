//! `report.html`: the auditor's report of a diagnosis, one self-contained
//! HTML file (inline CSS and SVG, a few lines of inline script, nothing
//! loaded from the network) that opens in any browser.
//!
//! It shows the street as a map-like overview (scanner path, façade foot
//! lines, entrances as markers coloured and shaped by verdict, scale bar,
//! north arrow), the street statistics, the regulation profile, and one
//! card per entrance (anchor `#entrance-N`, linked from its marker) with
//! the measurements, the verdict and its reason, and a side-profile picture
//! of the entrance's points with the measured risers and ramp drawn over
//! them.
//!
//! The output depends only on the [`ReportInput`]: no timestamp, no
//! environment, so the same diagnosis gives a byte-identical file.
//!
//! Integration: `diagnose::run` calls
//! `crate::report::write_report(&input, &args.out)?` once the entrances are
//! known, and `umbral demo` prints the path when `report.html` exists.

mod map;
mod profile_svg;
mod text;

use crate::entrance::{Entrance, EntranceKind, ReportInput, StreetStats, Verdict};
use crate::error::{Error, Result};
use crate::io::atomic::write_atomic;
use crate::model::Side;
use std::collections::HashSet;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use text::{esc, num};

/// File name of the report inside the diagnosis directory.
pub const REPORT_FILE: &str = "report.html";

/// The page's style sheet, inlined into the `<head>`.
const STYLE: &str = include_str!("style.css");

/// The page's self-check, inlined at the end of the `<body>`: it checks that
/// every map marker leads to a rendered card with its picture and records
/// the result in `body[data-check]` (read by the headless-browser test; an
/// auditor never sees it).
const SCRIPT: &str = include_str!("check.js");

/// Writes `out/report.html` atomically and returns its path.
///
/// Errors: an unwritable `out` (named), or two entrances with the same id
/// (an internal error: the anchors would clash).
pub fn write_report(input: &ReportInput, out: &Path) -> Result<PathBuf> {
    let html = render(input)?;
    let path = out.join(REPORT_FILE);
    write_atomic(&path, html.as_bytes())?;
    Ok(path)
}

/// The whole page as a string (what [`write_report`] writes).
pub fn render(input: &ReportInput) -> Result<String> {
    let mut seen = HashSet::new();
    for e in &input.entrances {
        if !seen.insert(e.id) {
            return Err(Error::Internal(format!(
                "report: entrance id {} appears twice",
                e.id
            )));
        }
    }
    // About 6 kB per entrance card plus the map: reserve once.
    let mut h = String::with_capacity(16_384 + 6_144 * input.entrances.len());
    head(input, &mut h);
    let _ = write!(
        h,
        "<body data-entrances=\"{}\">\n<header><h1>{}</h1>\n\
         <p class=\"sub\">Entrance accessibility diagnosis · profile <b>{}</b> · \
         {} entrances · coordinates in {}</p></header>\n<main>\n",
        input.entrances.len(),
        esc(&input.title),
        esc(&input.profile.0),
        input.entrances.len(),
        esc(&input.crs)
    );
    h.push_str("<section id=\"overview\"><h2>Street overview</h2>\n");
    map::overview(input, &mut h);
    h.push_str("</section>\n");
    stats_section(&input.stats, &mut h);
    profile_section(&input.profile, &mut h);
    let _ = writeln!(
        h,
        "<section id=\"entrances\"><h2>Entrances ({})</h2>",
        input.entrances.len()
    );
    if input.entrances.is_empty() {
        h.push_str("<p class=\"note\">No entrance was found.</p>\n");
    }
    for e in &input.entrances {
        card(e, &mut h);
    }
    let _ = writeln!(
        h,
        "</section>\n</main>\n<footer>Made by umbral {} · one self-contained file: \
         it needs no network.</footer>",
        env!("CARGO_PKG_VERSION")
    );
    h.push_str("<script>\n");
    h.push_str(SCRIPT);
    h.push_str("</script>\n</body>\n</html>\n");
    Ok(h)
}

fn head(input: &ReportInput, h: &mut String) {
    // The policy forbids every load from outside the file: a report that
    // tried would show errors in the browser console (and fail its test).
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <meta http-equiv=\"Content-Security-Policy\" content=\"default-src 'none'; \
         style-src 'unsafe-inline'; script-src 'unsafe-inline'; img-src data:\">\n\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n\
         <title>umbral report: {}</title>\n<style>\n{}</style>\n</head>\n",
        esc(&input.title),
        STYLE
    );
}

/// The verdict's CSS class suffix, word and legend symbol.
pub(crate) fn verdict_style(v: Verdict) -> (&'static str, &'static str, &'static str) {
    match v {
        Verdict::Accessible => ("acc", "accessible", "●"),
        Verdict::Inaccessible => ("ina", "inaccessible", "▲"),
        Verdict::Undetermined => ("und", "undetermined", "◆"),
    }
}

fn kind_word(k: EntranceKind) -> &'static str {
    match k {
        EntranceKind::Level => "level",
        EntranceKind::SingleStep => "single step",
        EntranceKind::Stairs => "stairs",
        EntranceKind::Ramp => "ramp",
        EntranceKind::StepAndRamp => "step + ramp",
    }
}

pub(crate) fn side_word(s: Side) -> &'static str {
    match s {
        Side::Left => "left",
        Side::Right => "right",
    }
}

fn stats_section(stats: &[StreetStats; 3], h: &mut String) {
    h.push_str(
        "<section id=\"stats\"><h2>Street statistics</h2>\n<table class=\"stats\">\n\
         <thead><tr><th></th><th>whole run</th><th>left side</th><th>right side</th></tr></thead>\n<tbody>\n",
    );
    type Cell = fn(&StreetStats) -> String;
    let rows: [(&str, Cell); 7] = [
        ("entrances", |s| s.entrances.to_string()),
        ("accessible", |s| s.accessible.to_string()),
        ("inaccessible", |s| s.inaccessible.to_string()),
        ("undetermined", |s| s.undetermined.to_string()),
        ("façade examined (m)", |s| num(s.facade_m, 1)),
        ("inaccessible façade (m)", |s| {
            num(s.inaccessible_facade_m, 1)
        }),
        ("inaccessible share of façade", |s| {
            if s.facade_m > 0.0 && s.inaccessible_facade_m.is_finite() {
                format!("{} %", num(100.0 * s.inaccessible_facade_m / s.facade_m, 1))
            } else {
                "—".into()
            }
        }),
    ];
    for (name, cell) in rows {
        let _ = write!(h, "<tr><th>{name}</th>");
        for s in stats {
            let _ = write!(h, "<td>{}</td>", cell(s));
        }
        h.push_str("</tr>\n");
    }
    h.push_str("</tbody></table></section>\n");
}

fn profile_section(profile: &(String, String), h: &mut String) {
    let _ = write!(
        h,
        "<section id=\"profile\"><h2>Regulation profile</h2>\n\
         <p><b class=\"pname\">{}</b>: {}</p></section>\n",
        esc(&profile.0),
        esc(&profile.1)
    );
}

/// Riser heights in mm, e.g. "160, 155 mm".
fn risers_text(e: &Entrance) -> String {
    if e.risers.is_empty() {
        return "none".into();
    }
    let hs: Vec<String> = e.risers.iter().map(|r| num(r.height_m * 1e3, 0)).collect();
    format!("{} × ({} mm)", e.risers.len(), hs.join(", "))
}

fn card(e: &Entrance, h: &mut String) {
    let (cls, word, sym) = verdict_style(e.verdict);
    let _ = write!(
        h,
        "<article class=\"card v-{cls}\" id=\"entrance-{id}\" data-id=\"{id}\">\n\
         <h3><span class=\"badge v-{cls}\">{sym} {word}</span> Entrance {id} \
         <span class=\"where\">{side} side · {kind}</span></h3>\n\
         <p class=\"reason\">{reason}</p>\n<div class=\"body\">\n<dl>\n",
        id = e.id,
        side = side_word(e.side),
        kind = kind_word(e.kind),
        reason = esc(&e.reason),
    );
    let ramp = match &e.ramp {
        Some(r) => format!(
            "{} % over {} m (rise {} mm)",
            num(r.slope_pct, 1),
            num(r.length_m, 2),
            num(r.rise_m * 1e3, 0)
        ),
        None => "none".into(),
    };
    let c = e.centre;
    let rows: [(&str, String); 10] = [
        ("width", format!("{} m", num(e.width_m, 2))),
        ("risers", risers_text(e)),
        ("ramp", ramp),
        ("total rise", format!("{} mm", num(e.total_rise_m * 1e3, 0))),
        ("profile", esc(&e.profile).into_owned()),
        (
            "point density",
            format!("{} pts/m²", num(e.density_pts_m2, 0)),
        ),
        (
            "smallest detectable step",
            format!("{} mm", num(e.min_detectable_m * 1e3, 0)),
        ),
        ("stretch", e.stretch.to_string()),
        (
            "position (source CRS)",
            format!(
                "x {} · y {} · z {}",
                num(c[0], 2),
                num(c[1], 2),
                num(c[2], 2)
            ),
        ),
        (
            "opening ends (x, y)",
            format!(
                "({}, {}) – ({}, {})",
                num(e.span[0][0], 2),
                num(e.span[0][1], 2),
                num(e.span[1][0], 2),
                num(e.span[1][1], 2)
            ),
        ),
    ];
    for (k, v) in rows {
        let _ = writeln!(h, "<dt>{k}</dt><dd>{v}</dd>");
    }
    h.push_str("</dl>\n<figure>");
    profile_svg::picture(e, h);
    h.push_str(
        "<figcaption>Side profile: points at the entrance (grey), measured \
         risers and ramp (line), façade plane dashed; the yellow band holds \
         the heights too small to be told at this point density.</figcaption></figure>\n\
         </div>\n<p class=\"top\"><a href=\"#overview\">↑ map</a></p>\n</article>\n",
    );
}

#[cfg(test)]
mod tests;
