//! CRS information from LAS VLRs: OGC WKT (WKT1 or WKT2) and GeoTIFF keys.
//!
//! Only what umbral needs is extracted: the EPSG code of the horizontal CRS
//! and the WKT text. Nothing here fails: unusable input gives `None`.

use crate::io::{Crs, CrsSource};

/// GeoTIFF key ids used here.
const GT_MODEL_TYPE: u16 = 1024;
const GEOGRAPHIC_TYPE: u16 = 2048;
const PROJECTED_CS_TYPE: u16 = 3072;
/// GTModelType value for projected coordinates.
const MODEL_PROJECTED: u16 = 1;
/// GeoTIFF "user-defined" code.
const USER_DEFINED: u16 = 32767;

/// Builds the CRS from the optional WKT VLR payload and GeoKeyDirectoryTag
/// VLR payload. WKT is preferred; GeoTIFF is used when there is no WKT or
/// the WKT names no EPSG code. `source` says which one gave the EPSG code
/// (or, without any code, whether a WKT text is there).
pub(crate) fn crs_from_vlrs(wkt: Option<&[u8]>, geokeys: Option<&[u8]>) -> Crs {
    // A payload without any CRS node (seen: empty, or just `''`) is no WKT.
    let wkt_text = wkt
        .map(wkt_string)
        .filter(|s| parse_wkt(s).iter().any(|n| is_crs(&n.keyword)));
    let wkt_epsg = wkt_text.as_deref().and_then(wkt_epsg);
    let geotiff_epsg = geokeys.and_then(geotiff_epsg);
    let (epsg, source) = match (wkt_epsg, geotiff_epsg, &wkt_text) {
        (Some(e), _, _) => (Some(e), CrsSource::Wkt),
        (None, Some(e), _) => (Some(e), CrsSource::GeoTiff),
        (None, None, Some(_)) => (None, CrsSource::Wkt),
        (None, None, None) => (None, CrsSource::None),
    };
    Crs {
        epsg,
        wkt: wkt_text,
        source,
    }
}

/// The WKT payload as text: up to the first NUL, lossy UTF-8, trimmed.
fn wkt_string(b: &[u8]) -> String {
    let end = b.iter().position(|&c| c == 0).unwrap_or(b.len());
    String::from_utf8_lossy(b.get(..end).unwrap_or(b))
        .trim()
        .to_string()
}

/// EPSG code from a GeoKeyDirectoryTag payload (u16 array): the
/// ProjectedCSTypeGeoKey, else the GeographicTypeGeoKey. User-defined codes
/// and keys stored outside the directory are ignored. The geographic code is
/// not used when the model type says the coordinates are projected (it would
/// be the base CRS of a user-defined projection, not the CRS of the data).
pub(crate) fn geotiff_epsg(b: &[u8]) -> Option<u32> {
    let word = |i: usize| -> Option<u16> {
        let s: [u8; 2] = b.get(2 * i..2 * i + 2)?.try_into().ok()?;
        Some(u16::from_le_bytes(s))
    };
    if word(0)? != 1 {
        return None; // KeyDirectoryVersion is always 1
    }
    let declared = usize::from(word(3)?);
    let available = (b.len() / 2).saturating_sub(4) / 4;
    let mut model = None;
    let mut projected = None;
    let mut geographic = None;
    for k in 0..declared.min(available) {
        let base = 4 + 4 * k;
        let (Some(id), Some(location), Some(count), Some(value)) =
            (word(base), word(base + 1), word(base + 2), word(base + 3))
        else {
            break;
        };
        if location != 0 || count != 1 {
            continue; // value not stored inline: not a code
        }
        match id {
            GT_MODEL_TYPE => model = Some(value),
            PROJECTED_CS_TYPE => projected = Some(value),
            GEOGRAPHIC_TYPE => geographic = Some(value),
            _ => {}
        }
    }
    let usable = |v: Option<u16>| v.filter(|&c| c != 0 && c != USER_DEFINED).map(u32::from);
    usable(projected).or_else(|| {
        if model == Some(MODEL_PROJECTED) {
            None
        } else {
            usable(geographic)
        }
    })
}

/// One node of a WKT tree: `KEYWORD[arg, arg, ...]`.
#[derive(Debug)]
struct Node {
    keyword: String,
    args: Vec<Arg>,
}

#[derive(Debug)]
enum Arg {
    Text(String),
    Node(Node),
}

/// Deepest nesting accepted (real WKT nests less than 10 levels).
const MAX_DEPTH: usize = 64;

struct Parser<'a> {
    s: &'a [u8],
    i: usize,
}

impl Parser<'_> {
    fn skip_ws(&mut self) {
        while self.s.get(self.i).is_some_and(|c| c.is_ascii_whitespace()) {
            self.i += 1;
        }
    }

    /// A quoted string (with `""` as an escaped quote) or a bare token.
    fn atom(&mut self) -> Option<String> {
        self.skip_ws();
        if self.s.get(self.i) == Some(&b'"') {
            self.i += 1;
            let mut out = Vec::new();
            loop {
                match self.s.get(self.i)? {
                    b'"' if self.s.get(self.i + 1) == Some(&b'"') => {
                        out.push(b'"');
                        self.i += 2;
                    }
                    b'"' => {
                        self.i += 1;
                        break;
                    }
                    &c => {
                        out.push(c);
                        self.i += 1;
                    }
                }
            }
            Some(String::from_utf8_lossy(&out).into_owned())
        } else {
            let start = self.i;
            while self.s.get(self.i).is_some_and(|c| {
                !matches!(c, b'[' | b']' | b'(' | b')' | b',' | b'"') && !c.is_ascii_whitespace()
            }) {
                self.i += 1;
            }
            let tok = self.s.get(start..self.i).filter(|t| !t.is_empty())?;
            Some(String::from_utf8_lossy(tok).into_owned())
        }
    }

    /// An argument: a node when a bare token is followed by a bracket.
    fn arg(&mut self, depth: usize) -> Option<Arg> {
        self.skip_ws();
        let quoted = self.s.get(self.i) == Some(&b'"');
        let atom = self.atom()?;
        self.skip_ws();
        if !quoted && matches!(self.s.get(self.i), Some(b'[') | Some(b'(')) {
            Some(Arg::Node(self.node_body(atom, depth)?))
        } else {
            Some(Arg::Text(atom))
        }
    }

    /// The bracketed part of a node whose keyword was just read.
    fn node_body(&mut self, keyword: String, depth: usize) -> Option<Node> {
        if depth > MAX_DEPTH {
            return None;
        }
        self.i += 1; // the opening bracket
        let mut args = Vec::new();
        loop {
            self.skip_ws();
            match self.s.get(self.i)? {
                b']' | b')' => {
                    self.i += 1;
                    break;
                }
                b',' => self.i += 1,
                _ => args.push(self.arg(depth + 1)?),
            }
        }
        Some(Node {
            keyword: keyword.to_ascii_uppercase(),
            args,
        })
    }
}

/// The top-level nodes of a WKT text (parsing stops at the first error).
fn parse_wkt(text: &str) -> Vec<Node> {
    let mut p = Parser {
        s: text.as_bytes(),
        i: 0,
    };
    let mut nodes = Vec::new();
    while p.i < p.s.len() {
        match p.arg(0) {
            Some(Arg::Node(n)) => nodes.push(n),
            Some(Arg::Text(_)) => {}
            None => break,
        }
        p.skip_ws();
        if p.s.get(p.i) == Some(&b',') {
            p.i += 1;
        }
    }
    nodes
}

/// Keywords of CRS nodes (WKT1 and WKT2).
fn is_crs(keyword: &str) -> bool {
    matches!(
        keyword,
        "PROJCS"
            | "GEOGCS"
            | "GEOCCS"
            | "VERT_CS"
            | "COMPD_CS"
            | "PROJCRS"
            | "PROJECTEDCRS"
            | "GEOGCRS"
            | "GEOGRAPHICCRS"
            | "GEODCRS"
            | "GEODETICCRS"
            | "VERTCRS"
            | "VERTICALCRS"
            | "COMPOUNDCRS"
            | "BOUNDCRS"
    )
}

fn children(node: &Node) -> impl Iterator<Item = &Node> {
    node.args.iter().filter_map(|a| match a {
        Arg::Node(n) => Some(n),
        Arg::Text(_) => None,
    })
}

fn texts(node: &Node) -> impl Iterator<Item = &str> {
    node.args.iter().filter_map(|a| match a {
        Arg::Text(t) => Some(t.as_str()),
        Arg::Node(_) => None,
    })
}

/// The EPSG code in the node's own (direct child) AUTHORITY or ID; the last
/// one if there are several.
fn own_epsg(node: &Node) -> Option<u32> {
    children(node)
        .filter(|c| c.keyword == "AUTHORITY" || c.keyword == "ID")
        .filter_map(|c| {
            let mut t = texts(c);
            let authority = t.next()?;
            let code = t.next()?;
            if !authority.eq_ignore_ascii_case("EPSG") {
                return None;
            }
            code.trim().parse::<u32>().ok()
        })
        .last()
}

/// The EPSG code of a CRS node: for a compound CRS the one of its horizontal
/// part (falling back to the compound's own code), for a bound CRS the one
/// of its source CRS, otherwise its own.
fn crs_epsg(node: &Node, depth: usize) -> Option<u32> {
    if depth > 4 {
        return None;
    }
    match node.keyword.as_str() {
        "COMPD_CS" | "COMPOUNDCRS" => children(node)
            .find(|c| is_crs(&c.keyword) && !c.keyword.starts_with("VERT"))
            .and_then(|h| crs_epsg(h, depth + 1))
            .or_else(|| own_epsg(node)),
        "BOUNDCRS" => children(node)
            .find(|c| c.keyword == "SOURCECRS")
            .and_then(|s| children(s).find(|c| is_crs(&c.keyword)))
            .and_then(|c| crs_epsg(c, depth + 1)),
        _ => own_epsg(node),
    }
}

/// The EPSG code of the outermost CRS of a WKT text: the last top-level
/// (non-vertical) CRS node's own AUTHORITY/ID, not the ones of its datum,
/// units or base CRS.
pub(crate) fn wkt_epsg(text: &str) -> Option<u32> {
    let nodes = parse_wkt(text);
    let root = nodes
        .iter()
        .rev()
        .find(|n| is_crs(&n.keyword) && !n.keyword.starts_with("VERT"))
        .or_else(|| nodes.iter().rev().find(|n| is_crs(&n.keyword)))?;
    crs_epsg(root, 0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wkt1_projected() {
        let w = r#"PROJCS["NAD83 / Oregon GIC Lambert (ft)",GEOGCS["NAD83",DATUM["North_American_Datum_1983",SPHEROID["GRS 1980",6378137,298.257222101,AUTHORITY["EPSG","7019"]],AUTHORITY["EPSG","6269"]],PRIMEM["Greenwich",0,AUTHORITY["EPSG","8901"]],UNIT["degree",0.0174532925199433,AUTHORITY["EPSG","9122"]],AUTHORITY["EPSG","4269"]],PROJECTION["Lambert_Conformal_Conic_2SP"],UNIT["foot",0.3048,AUTHORITY["EPSG","9002"]],AXIS["X",EAST],AUTHORITY["EPSG","2994"]]"#;
        assert_eq!(wkt_epsg(w), Some(2994));
    }

    #[test]
    fn wkt1_without_own_authority_gives_none() {
        let w = r#"PROJCS["x",GEOGCS["NAD83",AUTHORITY["EPSG","4269"]],UNIT["m",1,AUTHORITY["EPSG","9001"]]]"#;
        assert_eq!(wkt_epsg(w), None);
    }

    #[test]
    fn wkt2_projected_and_compound() {
        let w = r#"PROJCRS["WGS 84 / UTM zone 17N",BASEGEOGCRS["WGS 84",DATUM["World Geodetic System 1984",ELLIPSOID["WGS 84",6378137,298.257223563,LENGTHUNIT["metre",1]]],ID["EPSG",4326]],CONVERSION["UTM zone 17N",METHOD["Transverse Mercator",ID["EPSG",9807]]],CS[Cartesian,2],LENGTHUNIT["metre",1],ID["EPSG",32617]]"#;
        assert_eq!(wkt_epsg(w), Some(32617));
        let c = format!(
            r#"COMPOUNDCRS["x",{w},VERTCRS["NAVD88 height",VDATUM["NAVD88"],ID["EPSG",5703]],ID["EPSG",9999]]"#
        );
        assert_eq!(wkt_epsg(&c), Some(32617));
        let c1 = r#"COMPD_CS["Amersfoort / RD New + NAP height",PROJCS["Amersfoort / RD New",AUTHORITY["EPSG","28992"]],VERT_CS["NAP height",AUTHORITY["EPSG","5709"]],AUTHORITY["EPSG","7415"]]"#;
        assert_eq!(wkt_epsg(c1), Some(28992));
    }

    #[test]
    fn garbage_wkt_never_fails() {
        for w in [
            "",
            "PROJCS[",
            "[[[[",
            "\"unterminated",
            "PROJCS[\"a\",ID[\"EPSG\",\"x\"]]",
            &"A[".repeat(10_000),
        ] {
            let _ = wkt_epsg(w);
        }
        assert_eq!(wkt_epsg("PROJCS[\"a\",ID[\"EPSG\",\"x\"]]"), None);
    }

    fn keys(entries: &[[u16; 4]]) -> Vec<u8> {
        let mut w = vec![1u16, 1, 0, entries.len() as u16];
        for e in entries {
            w.extend_from_slice(e);
        }
        w.iter().flat_map(|v| v.to_le_bytes()).collect()
    }

    #[test]
    fn geotiff_keys() {
        assert_eq!(
            geotiff_epsg(&keys(&[[1024, 0, 1, 1], [3072, 0, 1, 26910]])),
            Some(26910)
        );
        assert_eq!(
            geotiff_epsg(&keys(&[[1024, 0, 1, 2], [2048, 0, 1, 4326]])),
            Some(4326)
        );
        // user-defined projection on a known datum: not the geographic code
        assert_eq!(
            geotiff_epsg(&keys(&[
                [1024, 0, 1, 1],
                [2048, 0, 1, 4269],
                [3072, 0, 1, 32767]
            ])),
            None
        );
        // value stored in another tag
        assert_eq!(geotiff_epsg(&keys(&[[3072, 34737, 1, 0]])), None);
        // truncated / lying directory
        let mut k = keys(&[[3072, 0, 1, 26910]]);
        k[6] = 200;
        assert_eq!(geotiff_epsg(&k), Some(26910));
        assert_eq!(geotiff_epsg(&k[..10]), None);
        assert_eq!(geotiff_epsg(&[]), None);
    }

    #[test]
    fn wkt_preferred_and_source_reported() {
        let wkt = br#"PROJCS["a",AUTHORITY["EPSG","2994"]]"#;
        let gt = keys(&[[3072, 0, 1, 26910]]);
        let c = crs_from_vlrs(Some(wkt), Some(&gt));
        assert_eq!((c.epsg, c.source), (Some(2994), CrsSource::Wkt));
        let c = crs_from_vlrs(Some(b"PROJCS[\"a\"]\0junk"), Some(&gt));
        assert_eq!((c.epsg, c.source), (Some(26910), CrsSource::GeoTiff));
        assert_eq!(c.wkt.as_deref(), Some("PROJCS[\"a\"]"));
        let c = crs_from_vlrs(None, None);
        assert_eq!(c, Crs::unknown());
        let c = crs_from_vlrs(Some(b"''"), None);
        assert_eq!(c, Crs::unknown());
    }
}
