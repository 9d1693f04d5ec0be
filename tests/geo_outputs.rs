//! Georeferenced outputs: CRS → WGS84 against independent references, and
//! the GeoJSON / CSV writers end to end.
//!
//! The reference positions are not taken from proj4rs. They come from
//! published control points (Ordnance Survey's worked example) or from
//! formulas written out here, independently of the library:
//! - Transverse Mercator: Krüger's series to n⁶ as given by Karney (2011),
//!   "Transverse Mercator with an accuracy of a few nanometers", J. Geodesy
//!   85, eqs. 7–11 and 35; accurate to well under 1 mm inside a UTM zone.
//!   Checked itself against the OS control point below.
//! - Lambert Conformal Conic 2SP: Snyder (1987), "Map Projections — A
//!   Working Manual", USGS PP 1395, eqs. 15-1, 15-2, 15-7a, 15-8, 15-9a,
//!   14-15 (closed form, exact).
//! - Web Mercator: the spherical Mercator closed form (Snyder eq. 7-1, 7-2).
//! - Datum shifts: the seven-parameter Helmert (position-vector convention,
//!   as PROJ's `+towgs84`) through geocentric coordinates.
//! - RD New: the published approximation formulas of Schreutelkamp and
//!   Strang van Hees, "Benaderingsformules voor de transformatie tussen RD-
//!   en WGS84-kaartcoördinaten" (NGT Geodesia 43, 2001), good to ~1 m.

use std::f64::consts::PI;
use umbral::io::geo::ToWgs84;

const GRS80: (f64, f64) = (6_378_137.0, 1.0 / 298.257_222_101);
const WGS84: (f64, f64) = (6_378_137.0, 1.0 / 298.257_223_563);
/// Airy 1830 (OSGB36): a = 6377563.396, b = 6356256.909 (OS guide, annex A).
const AIRY: (f64, f64) = (
    6_377_563.396,
    (6_377_563.396 - 6_356_256.909) / 6_377_563.396,
);
/// Bessel 1841 (Amersfoort): a = 6377397.155, 1/f = 299.1528128.
const BESSEL: (f64, f64) = (6_377_397.155, 1.0 / 299.152_812_8);

fn dms(d: f64, m: f64, s: f64) -> f64 {
    d + m / 60.0 + s / 3600.0
}

/// Transverse Mercator parameters (angles in degrees).
struct Tm {
    ellps: (f64, f64),
    lat0: f64,
    lon0: f64,
    k0: f64,
    fe: f64,
    fn_: f64,
}

impl Tm {
    fn utm(zone: u32, south: bool, ellps: (f64, f64)) -> Tm {
        Tm {
            ellps,
            lat0: 0.0,
            lon0: zone as f64 * 6.0 - 183.0,
            k0: 0.9996,
            fe: 500_000.0,
            fn_: if south { 10_000_000.0 } else { 0.0 },
        }
    }

    /// Karney (2011) eq. 7–11: (ξ, η) scaled by the rectifying radius A.
    fn xi_eta(&self, lat: f64, dlon: f64) -> (f64, f64) {
        let (a, f) = self.ellps;
        let n = f / (2.0 - f);
        let n2 = n * n;
        let n3 = n2 * n;
        let n4 = n3 * n;
        let n5 = n4 * n;
        let n6 = n5 * n;
        let big_a = a / (1.0 + n) * (1.0 + n2 / 4.0 + n4 / 64.0 + n6 / 256.0);
        let alpha = [
            n / 2.0 - 2.0 * n2 / 3.0 + 5.0 * n3 / 16.0 + 41.0 * n4 / 180.0 - 127.0 * n5 / 288.0
                + 7891.0 * n6 / 37800.0,
            13.0 * n2 / 48.0 - 3.0 * n3 / 5.0 + 557.0 * n4 / 1440.0 + 281.0 * n5 / 630.0
                - 1_983_433.0 * n6 / 1_935_360.0,
            61.0 * n3 / 240.0 - 103.0 * n4 / 140.0
                + 15061.0 * n5 / 26880.0
                + 167_603.0 * n6 / 181_440.0,
            49561.0 * n4 / 161_280.0 - 179.0 * n5 / 168.0 + 6_601_661.0 * n6 / 7_257_600.0,
            34729.0 * n5 / 80640.0 - 3_418_889.0 * n6 / 1_995_840.0,
            212_378_941.0 * n6 / 319_334_400.0,
        ];
        let e = (f * (2.0 - f)).sqrt();
        let phi = lat.to_radians();
        let lam = dlon.to_radians();
        // Conformal latitude: tan χ = sinh(atanh(sin φ) − e·atanh(e·sin φ)).
        let t = (phi.sin().atanh() - e * (e * phi.sin()).atanh()).sinh();
        let xi_p = t.atan2(lam.cos());
        let eta_p = (lam.sin() / (1.0 + t * t).sqrt()).atanh();
        let (mut xi, mut eta) = (xi_p, eta_p);
        for (j, a_j) in alpha.iter().enumerate() {
            let k = 2.0 * (j as f64 + 1.0);
            xi += a_j * (k * xi_p).sin() * (k * eta_p).cosh();
            eta += a_j * (k * xi_p).cos() * (k * eta_p).sinh();
        }
        (big_a * xi, big_a * eta)
    }

    /// Geographic (degrees) → (easting, northing) in metres.
    fn forward(&self, lat: f64, lon: f64) -> (f64, f64) {
        let (xi, eta) = self.xi_eta(lat, lon - self.lon0);
        let (xi0, _) = self.xi_eta(self.lat0, 0.0);
        (self.fe + self.k0 * eta, self.fn_ + self.k0 * (xi - xi0))
    }
}

/// Lambert Conformal Conic 2SP (Snyder ch. 15), angles in degrees.
struct Lcc {
    ellps: (f64, f64),
    lat1: f64,
    lat2: f64,
    lat0: f64,
    lon0: f64,
    fe: f64,
    fn_: f64,
}

impl Lcc {
    fn forward(&self, lat: f64, lon: f64) -> (f64, f64) {
        let (a, f) = self.ellps;
        let e = (f * (2.0 - f)).sqrt();
        let m = |p: f64| p.cos() / (1.0 - (e * p.sin()).powi(2)).sqrt();
        let t = |p: f64| {
            (PI / 4.0 - p / 2.0).tan() / ((1.0 - e * p.sin()) / (1.0 + e * p.sin())).powf(e / 2.0)
        };
        let (p1, p2, p0, p) = (
            self.lat1.to_radians(),
            self.lat2.to_radians(),
            self.lat0.to_radians(),
            lat.to_radians(),
        );
        let n = (m(p1).ln() - m(p2).ln()) / (t(p1).ln() - t(p2).ln());
        let big_f = m(p1) / (n * t(p1).powf(n));
        let rho = a * big_f * t(p).powf(n);
        let rho0 = a * big_f * t(p0).powf(n);
        let theta = n * (lon - self.lon0).to_radians();
        (
            self.fe + rho * theta.sin(),
            self.fn_ + rho0 - rho * theta.cos(),
        )
    }
}

/// Geodetic (degrees, h in m) → geocentric XYZ.
fn to_geocentric((a, f): (f64, f64), lat: f64, lon: f64, h: f64) -> [f64; 3] {
    let e2 = f * (2.0 - f);
    let (p, l) = (lat.to_radians(), lon.to_radians());
    let n = a / (1.0 - e2 * p.sin().powi(2)).sqrt();
    [
        (n + h) * p.cos() * l.cos(),
        (n + h) * p.cos() * l.sin(),
        (n * (1.0 - e2) + h) * p.sin(),
    ]
}

/// Geocentric XYZ → geodetic (lat, lon) in degrees (fixed-point iteration).
fn to_geodetic((a, f): (f64, f64), [x, y, z]: [f64; 3]) -> (f64, f64) {
    let e2 = f * (2.0 - f);
    let p = x.hypot(y);
    let mut phi = z.atan2(p * (1.0 - e2));
    for _ in 0..20 {
        let n = a / (1.0 - e2 * phi.sin().powi(2)).sqrt();
        let h = p / phi.cos() - n;
        phi = z.atan2(p * (1.0 - e2 * n / (n + h)));
    }
    (phi.to_degrees(), y.atan2(x).to_degrees())
}

/// Seven-parameter Helmert, position-vector convention (PROJ `+towgs84`):
/// translations in m, rotations in arc-seconds, scale in ppm.
fn helmert([x, y, z]: [f64; 3], p: [f64; 7]) -> [f64; 3] {
    let r = PI / (180.0 * 3600.0);
    let (rx, ry, rz, m) = (p[3] * r, p[4] * r, p[5] * r, 1.0 + p[6] * 1e-6);
    [
        p[0] + m * (x - rz * y + ry * z),
        p[1] + m * (rz * x + y - rx * z),
        p[2] + m * (-ry * x + rx * y + z),
    ]
}

/// A geodetic position on a local datum → WGS84 (lat, lon) by Helmert.
fn datum_to_wgs84(ellps: (f64, f64), lat: f64, lon: f64, p: [f64; 7]) -> (f64, f64) {
    to_geodetic(WGS84, helmert(to_geocentric(ellps, lat, lon, 0.0), p))
}

/// OSGB36 → WGS84: the OS guide's WGS84 → OSGB36 parameters, reversed
/// (tx −446.448, ty +125.157, tz −542.060 m; rx −0.1502″, ry −0.2470″,
/// rz −0.8421″; s +20.4894 ppm).
const OSGB36_TO_WGS84: [f64; 7] = [446.448, -125.157, 542.060, 0.1502, 0.2470, 0.8421, -20.4894];
/// Amersfoort → WGS84 as in the EPSG:28992 definition.
const AMERSFOORT_TO_WGS84: [f64; 7] = [
    565.2369, 50.0087, 465.658, -0.406857, 0.350733, -1.87035, 4.0812,
];

fn bng() -> Tm {
    Tm {
        ellps: AIRY,
        lat0: 49.0,
        lon0: -2.0,
        k0: 0.999_601_271_7,
        fe: 400_000.0,
        fn_: -100_000.0,
    }
}

/// Ground distance in metres between two (lon, lat) positions (small
/// differences: local flat approximation is plenty).
fn metres_apart((lon1, lat1): (f64, f64), (lon2, lat2): (f64, f64)) -> f64 {
    let dn = (lat1 - lat2) * 111_320.0;
    let de = (lon1 - lon2) * 111_320.0 * lat1.to_radians().cos();
    dn.hypot(de)
}

/// Checks `t.lonlat(e, n)` against `(lon, lat)` within `tol` metres, and the
/// inverse back onto `(e, n)` within 1 mm, or 3 mm through a Helmert shift
/// (PROJ inverts the seven parameters to first order only: a residue of the
/// order of rotation × scale × Earth radius).
fn check(t: &ToWgs84, (e, n): (f64, f64), (lon, lat): (f64, f64), tol: f64, what: &str) {
    let got = t.lonlat(e, n).unwrap_or_else(|err| panic!("{what}: {err}"));
    let d = metres_apart(got, (lon, lat));
    assert!(
        d <= tol,
        "{what}: got {got:?}, want ({lon}, {lat}): {d:.4} m apart"
    );
    let (be, bn) = t.to_source(got.0, got.1).unwrap();
    let unit = if t.name().contains("us-ft") || t.epsg() == Some(2263) {
        1200.0 / 3937.0
    } else {
        1.0
    };
    let back = (be - e).hypot(bn - n) * unit;
    let helmert = matches!(t.epsg(), Some(27700 | 28992));
    assert!(
        back < if helmert { 3e-3 } else { 1e-3 },
        "{what}: round trip off by {back} m"
    );
}

#[test]
fn kruger_series_reproduces_the_os_control_point() {
    // Ordnance Survey, "A guide to coordinate systems in Great Britain",
    // annex C worked example: Caister water tower, OSGB36
    // φ = 52°39′27.2531″N, λ = 1°43′4.5177″E → E 651409.903, N 313177.270.
    let (e, n) = bng().forward(dms(52.0, 39.0, 27.2531), dms(1.0, 43.0, 4.5177));
    assert!((e - 651_409.903).abs() < 1e-3, "E {e}");
    assert!((n - 313_177.270).abs() < 1e-3, "N {n}");
    // And the trivial UTM one: equator on the central meridian.
    let (e, n) = Tm::utm(29, false, GRS80).forward(0.0, -9.0);
    assert!((e - 500_000.0).abs() < 1e-9 && n.abs() < 1e-9);
}

/// (EPSG code, zone, south, ellipsoid, [(lat, lon)]).
type UtmCase = (u32, u32, bool, (f64, f64), &'static [(f64, f64)]);

#[test]
fn utm_etrs89_wgs84_nad83_against_kruger() {
    // Places where MLS campaigns run, including near zone edges (±3° from
    // the central meridian).
    let cases: &[UtmCase] = &[
        (
            25829,
            29,
            false,
            GRS80,
            &[
                (42.880_556, -8.544_444),
                (42.240_6, -8.720_7),
                (43.362_3, -8.411_5),
                (37.0, -6.0),
            ],
        ),
        (
            25830,
            30,
            false,
            GRS80,
            &[(40.416_775, -3.703_79), (43.263, -2.935), (36.72, -4.42)],
        ),
        (
            25831,
            31,
            false,
            GRS80,
            &[(41.387_4, 2.168_6), (48.853, 2.349_9)],
        ),
        (25833, 33, false, GRS80, &[(52.520_0, 13.405_0)]),
        (
            32629,
            29,
            false,
            WGS84,
            &[(42.880_556, -8.544_444), (38.722_3, -9.139_3)],
        ),
        (32630, 30, false, WGS84, &[(40.416_775, -3.703_79)]),
        (32756, 56, true, WGS84, &[(-33.856_8, 151.215_3)]),
        (32719, 19, true, WGS84, &[(-33.448_9, -70.669_3)]),
        (
            26910,
            10,
            false,
            GRS80,
            &[(37.774_9, -122.419_4), (47.606_2, -122.332_1)],
        ),
        (26918, 18, false, GRS80, &[(40.748_44, -73.985_664)]),
    ];
    for (code, zone, south, ellps, points) in cases {
        let t = ToWgs84::from_epsg(*code).unwrap();
        let tm = Tm::utm(*zone, *south, *ellps);
        for &(lat, lon) in points.iter() {
            let en = tm.forward(lat, lon);
            check(
                &t,
                en,
                (lon, lat),
                1e-3,
                &format!("EPSG:{code} at {lat},{lon}"),
            );
        }
    }
}

#[test]
fn british_national_grid_caister_and_others() {
    let t = ToWgs84::from_epsg(27700).unwrap();
    // The OS control point itself: its published E/N, and its published
    // OSGB36 φ/λ shifted to WGS84 with the Helmert above.
    let (lat, lon) = (dms(52.0, 39.0, 27.2531), dms(1.0, 43.0, 4.5177));
    let (wlat, wlon) = datum_to_wgs84(AIRY, lat, lon, OSGB36_TO_WGS84);
    check(
        &t,
        (651_409.903, 313_177.270),
        (wlon, wlat),
        2e-3,
        "Caister",
    );
    // The shift is real (~100 m here): a transform that skipped it would fail.
    assert!(metres_apart((lon, lat), (wlon, wlat)) > 50.0);
    for (lat, lon) in [(51.500_7, -0.124_6), (55.953_3, -3.188_3), (50.066, -5.715)] {
        let en = bng().forward(lat, lon);
        let (wlat, wlon) = datum_to_wgs84(AIRY, lat, lon, OSGB36_TO_WGS84);
        check(&t, en, (wlon, wlat), 2e-3, &format!("BNG at {lat},{lon}"));
    }
}

#[test]
fn lambert_93_against_snyder() {
    let t = ToWgs84::from_epsg(2154).unwrap();
    let l93 = Lcc {
        ellps: GRS80,
        lat1: 49.0,
        lat2: 44.0,
        lat0: 46.5,
        lon0: 3.0,
        fe: 700_000.0,
        fn_: 6_600_000.0,
    };
    // The projection's origin is (700000, 6600000) by definition.
    check(
        &t,
        (700_000.0, 6_600_000.0),
        (3.0, 46.5),
        1e-6,
        "L93 origin",
    );
    for (lat, lon) in [
        (48.853, 2.349_9),
        (43.296_5, 5.369_8),
        (48.573_4, 7.752_1),
        (42.7, -1.5),
    ] {
        let en = l93.forward(lat, lon);
        check(&t, en, (lon, lat), 1e-3, &format!("L93 at {lat},{lon}"));
    }
}

#[test]
fn state_plane_in_us_feet_against_snyder() {
    // EPSG:2263 NAD83 / New York Long Island (ftUS).
    let t = ToWgs84::from_epsg(2263).unwrap();
    let ny = Lcc {
        ellps: GRS80,
        lat1: dms(41.0, 2.0, 0.0),
        lat2: dms(40.0, 40.0, 0.0),
        lat0: dms(40.0, 10.0, 0.0),
        lon0: -74.0,
        fe: 300_000.0,
        fn_: 0.0,
    };
    let ft = 1200.0 / 3937.0;
    for (lat, lon) in [(40.748_44, -73.985_664), (40.689_2, -74.044_5)] {
        let (e, n) = ny.forward(lat, lon);
        check(
            &t,
            (e / ft, n / ft),
            (lon, lat),
            1e-3,
            &format!("NY LI at {lat},{lon}"),
        );
    }
}

#[test]
fn rd_new_origin_exact_and_published_formula() {
    let t = ToWgs84::from_epsg(28992).unwrap();
    // At the false origin the stereographic inverse is exactly the origin
    // (Amersfoort, Bessel φ0 52°09′22.178″, λ0 5°23′15.500″); the datum
    // shift is then the Helmert of the definition.
    let (lat0, lon0) = (dms(52.0, 9.0, 22.178), dms(5.0, 23.0, 15.5));
    let (wlat, wlon) = datum_to_wgs84(BESSEL, lat0, lon0, AMERSFOORT_TO_WGS84);
    check(&t, (155_000.0, 463_000.0), (wlon, wlat), 2e-3, "RD origin");
    // The published approximation (Schreutelkamp & Strang van Hees):
    // φ = 52.15517440 + ΣKpq·dXᵖ·dYᵠ/3600, λ = 5.38720621 + ΣLpq·dXᵖ·dYᵠ/3600,
    // dX = (X − 155000)·1e-5, dY = (Y − 463000)·1e-5.
    const K: [(i32, i32, f64); 11] = [
        (0, 1, 3235.65389),
        (2, 0, -32.58297),
        (0, 2, -0.24750),
        (2, 1, -0.84978),
        (0, 3, -0.06550),
        (2, 2, -0.01709),
        (1, 0, -0.00738),
        (4, 0, 0.00530),
        (2, 3, -0.00039),
        (4, 1, 0.00033),
        (1, 1, -0.00012),
    ];
    const L: [(i32, i32, f64); 12] = [
        (1, 0, 5260.52916),
        (1, 1, 105.94684),
        (1, 2, 2.45656),
        (3, 0, -0.81885),
        (1, 3, 0.05594),
        (3, 1, -0.05607),
        (0, 1, 0.01199),
        (3, 2, -0.00256),
        (1, 4, 0.00128),
        (0, 2, 0.00022),
        (2, 0, -0.00022),
        (5, 0, 0.00026),
    ];
    let approx = |x: f64, y: f64| {
        let (dx, dy) = ((x - 155_000.0) * 1e-5, (y - 463_000.0) * 1e-5);
        let sum = |c: &[(i32, i32, f64)]| {
            c.iter()
                .map(|&(p, q, k)| k * dx.powi(p) * dy.powi(q))
                .sum::<f64>()
                / 3600.0
        };
        (5.387_206_21 + sum(&L), 52.155_174_40 + sum(&K))
    };
    // Amsterdam, Rotterdam, Groningen, Maastricht, Vlissingen. Both the
    // formula and the Helmert are sub-metre methods; they agree to a nearly
    // constant 0.29–0.30 m here (measured), so 0.5 m catches any real error.
    for (x, y) in [
        (121_000.0, 487_000.0),
        (92_500.0, 437_500.0),
        (233_500.0, 582_000.0),
        (176_000.0, 317_500.0),
        (30_900.0, 385_000.0),
    ] {
        check(&t, (x, y), approx(x, y), 0.5, &format!("RD at {x},{y}"));
    }
}

#[test]
fn web_mercator_closed_form() {
    let t = ToWgs84::from_epsg(3857).unwrap();
    let r = 6_378_137.0;
    for (lat, lon) in [
        (42.880_556f64, -8.544_444f64),
        (-33.856_8, 151.215_3),
        (0.0, 0.0),
        (70.0, 179.0),
    ] {
        let x = r * lon.to_radians();
        let y = r * (PI / 4.0 + lat.to_radians() / 2.0).tan().ln();
        check(
            &t,
            (x, y),
            (lon, lat),
            1e-3,
            &format!("3857 at {lat},{lon}"),
        );
    }
}

#[test]
fn geographic_non_wgs84_source() {
    // ED50 geographic (EPSG:4230): a three-parameter shift, ~100 m in Spain.
    let t = ToWgs84::from_epsg(4230).unwrap();
    let intl = (6_378_388.0, 1.0 / 297.0);
    let (lat, lon) = (42.88, -8.54);
    let (wlat, wlon) = datum_to_wgs84(intl, lat, lon, [-87.0, -98.0, -121.0, 0.0, 0.0, 0.0, 0.0]);
    let got = t.lonlat(lon, lat).unwrap();
    assert!(
        metres_apart(got, (wlon, wlat)) < 2e-3,
        "{got:?} vs ({wlon}, {wlat})"
    );
    assert!(metres_apart(got, (lon, lat)) > 50.0);
    let e = t.lonlat(537_000.0, 4_747_000.0).unwrap_err().to_string();
    assert!(e.contains("geographic"), "{e}");
}

#[test]
fn proj_string_override_matches_epsg() {
    let a = ToWgs84::from_epsg(25829).unwrap();
    let b = ToWgs84::from_user("+proj=utm +zone=29 +ellps=GRS80 +units=m +no_defs").unwrap();
    let pa = a.lonlat(537_000.0, 4_747_000.0).unwrap();
    let pb = b.lonlat(537_000.0, 4_747_000.0).unwrap();
    assert!(metres_apart(pa, pb) < 1e-6, "{pa:?} {pb:?}");
}

#[test]
fn coverage_of_campaign_crss() {
    // Every code here must build; the UTM ones must also round-trip a point
    // in their own zone.
    let mut codes: Vec<u32> = (25828..=25838).collect();
    codes.extend(32601..=32660);
    codes.extend(32701..=32760);
    codes.extend(26910..=26919);
    codes.extend([
        2154, 28992, 27700, 3857, 4326, 4258, 2227, 2263, 6420, 6539, 3035, 31467,
    ]);
    codes.extend([2056, 3763, 5514, 25832, 25833, 5972, 7415, 7856, 3003, 2100]);
    for code in codes {
        let t = ToWgs84::from_epsg(code).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(t.epsg(), Some(code));
        // A point a little off the natural origin, given back in source units.
        let (lon, lat) = match code {
            32601..=32660 | 25828..=25838 | 26910..=26919 => {
                let zone = code % 100;
                (zone as f64 * 6.0 - 183.0 + 0.5, 45.0)
            }
            32701..=32760 => ((code % 100) as f64 * 6.0 - 183.0 + 0.5, -30.0),
            _ => continue,
        };
        let (x, y) = t.to_source(lon, lat).unwrap();
        let back = t.lonlat(x, y).unwrap();
        assert!(
            metres_apart(back, (lon, lat)) < 1e-3,
            "EPSG:{code}: {back:?}"
        );
    }
}

// ---------------------------------------------------------------------------
// Where the CRS comes from
// ---------------------------------------------------------------------------

use std::path::Path;
use umbral::io::geo::epsg_from_wkt;
use umbral::io::{Crs, CrsSource};

fn crs(epsg: Option<u32>, wkt: Option<&str>, source: CrsSource) -> Crs {
    Crs {
        epsg,
        wkt: wkt.map(str::to_string),
        source,
    }
}

#[test]
fn wkt1_projected_and_compound() {
    let wkt = r#"PROJCS["ETRS89 / UTM zone 29N",GEOGCS["ETRS89",DATUM["European_Terrestrial_Reference_System_1989",SPHEROID["GRS 1980",6378137,298.257222101,AUTHORITY["EPSG","7019"]],AUTHORITY["EPSG","6258"]],PRIMEM["Greenwich",0,AUTHORITY["EPSG","8901"]],UNIT["degree",0.0174532925199433,AUTHORITY["EPSG","9122"]],AUTHORITY["EPSG","4258"]],PROJECTION["Transverse_Mercator"],PARAMETER["central_meridian",-9],UNIT["metre",1,AUTHORITY["EPSG","9001"]],AXIS["Easting",EAST],AXIS["Northing",NORTH],AUTHORITY["EPSG","25829"]]"#;
    assert_eq!(epsg_from_wkt(wkt), Some(25829));
    let compound = format!(
        r#"COMPD_CS["ETRS89 / UTM 29N + EGM08",{wkt},VERT_CS["EGM2008 height",VERT_DATUM["EGM2008",2005],AUTHORITY["EPSG","3855"]],AUTHORITY["EPSG","99999"]]"#
    );
    assert_eq!(epsg_from_wkt(&compound), Some(25829));
}

#[test]
fn wkt2_with_id_and_quotes() {
    let wkt = r#"PROJCRS["RGF93 v1 / ""Lambert-93""",
        BASEGEOGCRS["RGF93 v1", DATUM["Reseau Geodesique Francais 1993 v1",
          ELLIPSOID["GRS 1980",6378137,298.257222101]], ID["EPSG",4171]],
        CONVERSION["Lambert-93", METHOD["Lambert Conic Conformal (2SP)", ID["EPSG",9802]]],
        CS[Cartesian,2], AXIS["easting (X)",east], ID["EPSG",2154]]"#;
    assert_eq!(epsg_from_wkt(wkt), Some(2154));
    // ESRI WKT: no authority.
    let esri = r#"PROJCS["ETRS_1989_UTM_Zone_29N",GEOGCS["GCS_ETRS_1989",DATUM["D_ETRS_1989",SPHEROID["GRS_1980",6378137.0,298.257222101]],PRIMEM["Greenwich",0.0],UNIT["Degree",0.0174532925199433]],PROJECTION["Transverse_Mercator"],UNIT["Meter",1.0]]"#;
    assert_eq!(epsg_from_wkt(esri), None);
    assert_eq!(epsg_from_wkt("PROJCS[\"broken\","), None);
    assert_eq!(epsg_from_wkt(""), None);
}

#[test]
fn crs_from_wkt_when_epsg_missing() {
    let wkt = r#"PROJCS["WGS 84 / UTM zone 30N",AUTHORITY["EPSG","32630"]]"#;
    let t = ToWgs84::new(&crs(None, Some(wkt), CrsSource::Wkt)).unwrap();
    assert_eq!(t.epsg(), Some(32630));
}

#[test]
fn no_crs_error_says_how_to_fix() {
    let e = ToWgs84::for_file(&Crs::unknown(), Path::new("street.laz")).unwrap_err();
    let m = e.to_string();
    assert!(m.starts_with("street.laz: "), "{m}");
    assert!(m.contains("no CRS") && m.contains("--crs EPSG:"), "{m}");
    assert_eq!(e.exit_code(), 2);
    let e = ToWgs84::new(&Crs::unknown()).unwrap_err();
    assert!(e.to_string().starts_with("(cloud): "), "{e}");

    let esri = r#"PROJCS["ETRS_1989_UTM_Zone_29N",UNIT["Meter",1.0]]"#;
    let m = ToWgs84::new(&crs(None, Some(esri), CrsSource::Wkt))
        .unwrap_err()
        .to_string();
    assert!(
        m.contains("\"ETRS_1989_UTM_Zone_29N\" (from its WKT VLR) has no EPSG"),
        "{m}"
    );
    let m = ToWgs84::new(&crs(None, None, CrsSource::GeoTiff))
        .unwrap_err()
        .to_string();
    assert!(m.contains("GeoTIFF keys") && m.contains("--crs"), "{m}");
}

// ---------------------------------------------------------------------------
// Writers
// ---------------------------------------------------------------------------

use serde_json::Value;
use umbral::io::csv_out::{CsvColumn, CsvWriter};
use umbral::io::geojson::{Feature, GeoJsonOptions, GeoJsonWriter, Geometry, Position};

/// A small steps layer as `umbral diagnose` would write it: a step edge in
/// ETRS89 / UTM 29N (Santiago de Compostela), an entrance point, a stair.
fn steps_layer(t: Option<&ToWgs84>) -> Vec<Feature> {
    let p = |x: f64, y: f64, z: f64| match t {
        Some(t) => {
            let (lon, lat) = t.lonlat(x, y).unwrap();
            Position::xyz(lon, lat, z)
        }
        None => Position::xyz(x, y, z),
    };
    vec![
        Feature::new(Geometry::LineString(vec![
            p(537_120.412, 4_747_305.118, 261.045),
            p(537_121.637, 4_747_305.902, 261.051),
        ]))
        .with("id", 1)
        .with("kind", "step")
        .with("height_m", 0.045)
        .with("width_m", 1.455)
        .with("reason", "single 45 mm step, profile \"uk\": max 15 mm"),
        Feature::new(Geometry::Point(p(537_121.0, 4_747_305.5, 261.0)))
            .with("id", 2)
            .with("kind", "entrance")
            .with("verdict", "inaccessible"),
        Feature::new(Geometry::MultiLineString(vec![
            vec![
                p(537_130.0, 4_747_310.0, 261.0),
                p(537_131.0, 4_747_310.5, 261.0),
            ],
            vec![
                p(537_130.1, 4_747_310.3, 261.17),
                p(537_131.1, 4_747_310.8, 261.17),
            ],
        ]))
        .with("id", 3)
        .with("kind", "stair")
        .with("risers", 2),
    ]
}

fn write_layer(path: &std::path::Path, options: &GeoJsonOptions, features: &[Feature]) -> u64 {
    let mut w = GeoJsonWriter::create(path, options).unwrap();
    for f in features {
        w.write_feature(f).unwrap();
    }
    w.finish().unwrap()
}

#[test]
fn geojson_wgs84_is_rfc7946_and_lon_lat() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("steps.geojson");
    let t = ToWgs84::from_epsg(25829).unwrap();
    let n = write_layer(
        &path,
        &GeoJsonOptions::wgs84("steps"),
        &steps_layer(Some(&t)),
    );
    assert_eq!(n, 3);
    assert!(!dir.path().join("steps.geojson.tmp").exists());

    let v: Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    assert_eq!(v["type"], "FeatureCollection");
    assert!(v.get("crs").is_none(), "RFC 7946 has no crs member");
    let features = v["features"].as_array().unwrap();
    assert_eq!(features.len(), 3);
    let kinds: Vec<&str> = features
        .iter()
        .map(|f| f["geometry"]["type"].as_str().unwrap())
        .collect();
    assert_eq!(kinds, ["LineString", "Point", "MultiLineString"]);
    for f in features {
        assert_eq!(f["type"], "Feature");
        assert!(f["properties"].is_object());
    }
    // Santiago de Compostela: longitude ≈ −8.54 first, latitude ≈ 42.88 second.
    let c = &features[1]["geometry"]["coordinates"];
    let (lon, lat, z) = (
        c[0].as_f64().unwrap(),
        c[1].as_f64().unwrap(),
        c[2].as_f64().unwrap(),
    );
    assert!(
        (-8.56..-8.52).contains(&lon) && (42.87..42.89).contains(&lat),
        "{c}"
    );
    assert_eq!(z, 261.0);
    // ... and it is the right place, to the millimetre.
    let back = t.to_source(lon, lat).unwrap();
    assert!((back.0 - 537_121.0).abs() < 2e-3 && (back.1 - 4_747_305.5).abs() < 2e-3);
    // At most 8 decimals on lon/lat, 3 on heights.
    let text = std::fs::read_to_string(&path).unwrap();
    for num in c.as_array().unwrap() {
        let s = num.to_string();
        let decimals = s.split('.').nth(1).map_or(0, str::len);
        assert!(decimals <= 8, "{s}");
    }
    // Properties keep the order they were added in.
    let first = text
        .lines()
        .find(|l| l.contains("\"kind\":\"step\""))
        .unwrap();
    let order: Vec<usize> = [
        "\"id\"",
        "\"kind\"",
        "\"height_m\"",
        "\"width_m\"",
        "\"reason\"",
    ]
    .iter()
    .map(|k| first.find(k).unwrap())
    .collect();
    assert!(order.windows(2).all(|w| w[0] < w[1]), "{first}");
    assert_eq!(
        features[0]["properties"]["reason"],
        "single 45 mm step, profile \"uk\": max 15 mm"
    );
}

#[test]
fn geojson_source_crs_variant_names_the_crs() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("steps_25829.geojson");
    write_layer(
        &path,
        &GeoJsonOptions::source("steps", Some(25829)),
        &steps_layer(None),
    );
    let v: Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    assert_eq!(v["crs"]["type"], "name");
    assert_eq!(
        v["crs"]["properties"]["name"],
        "urn:ogc:def:crs:EPSG::25829"
    );
    assert_eq!(v["name"], "steps");
    let c = &v["features"][0]["geometry"]["coordinates"][0];
    assert_eq!(c[0].as_f64(), Some(537_120.412));
    assert_eq!(c[1].as_f64(), Some(4_747_305.118));
    // Source coordinates refused in a WGS84 file rather than written.
    let mut w =
        GeoJsonWriter::create(dir.path().join("w.geojson"), &GeoJsonOptions::wgs84("x")).unwrap();
    let e = w.write_feature(&steps_layer(None)[0]).unwrap_err();
    assert!(e.to_string().contains("not a longitude/latitude"), "{e}");
}

#[test]
fn geojson_is_byte_identical_for_the_same_input() {
    let dir = tempfile::tempdir().unwrap();
    let t = ToWgs84::from_epsg(25829).unwrap();
    let (a, b) = (dir.path().join("a.geojson"), dir.path().join("b.geojson"));
    write_layer(&a, &GeoJsonOptions::wgs84("steps"), &steps_layer(Some(&t)));
    let t2 = ToWgs84::from_epsg(25829).unwrap();
    write_layer(&b, &GeoJsonOptions::wgs84("steps"), &steps_layer(Some(&t2)));
    let (ba, bb) = (std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    assert_eq!(ba, bb);
    // Overwriting an existing output replaces it whole.
    write_layer(
        &a,
        &GeoJsonOptions::wgs84("steps"),
        &steps_layer(Some(&t))[..1],
    );
    let v: Value = serde_json::from_slice(&std::fs::read(&a).unwrap()).unwrap();
    assert_eq!(v["features"].as_array().unwrap().len(), 1);
}

#[test]
fn unfinished_writers_leave_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let gj = dir.path().join("steps.geojson");
    let csv = dir.path().join("steps.csv");
    {
        let mut w = GeoJsonWriter::create(&gj, &GeoJsonOptions::wgs84("steps")).unwrap();
        w.write_feature(&Feature::new(Geometry::Point(Position::xy(1.0, 2.0))))
            .unwrap();
        assert!(dir.path().join("steps.geojson.tmp").exists());
        let mut c = CsvWriter::create(&csv, &[CsvColumn::new("id")]).unwrap();
        c.write_row(&[1u32.into()]).unwrap();
        assert!(dir.path().join("steps.csv.tmp").exists());
    }
    let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert!(left.is_empty(), "{left:?}");
}

#[test]
fn unwritable_destinations_name_the_path() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("a_file");
    std::fs::write(&file, b"x").unwrap();
    // A missing directory, and a "directory" that is a regular file (a
    // permission test would pass as root, so these stand in for it).
    for path in [
        dir.path().join("missing/steps.geojson"),
        file.join("steps.geojson"),
    ] {
        let e = GeoJsonWriter::create(&path, &GeoJsonOptions::wgs84("s")).unwrap_err();
        assert!(e.to_string().contains(&path.display().to_string()), "{e}");
        assert_eq!(e.exit_code(), 2);
        let e = CsvWriter::create(&path, &[CsvColumn::new("a")]).unwrap_err();
        assert!(e.to_string().contains(&path.display().to_string()), "{e}");
        let e = umbral::io::atomic::write_atomic(&path, b"{}").unwrap_err();
        assert!(e.to_string().contains(&path.display().to_string()), "{e}");
    }
}

/// A strict RFC 4180 reader for the test: quoted fields, doubled quotes,
/// line breaks inside quotes.
fn parse_csv(text: &str) -> Vec<Vec<String>> {
    let (mut rows, mut row, mut field) = (Vec::new(), Vec::new(), String::new());
    let mut chars = text.chars().peekable();
    let mut quoted = false;
    while let Some(c) = chars.next() {
        match (quoted, c) {
            (true, '"') if chars.peek() == Some(&'"') => {
                field.push('"');
                let _ = chars.next();
            }
            (true, '"') => quoted = false,
            (true, c) => field.push(c),
            (false, '"') if field.is_empty() => quoted = true,
            (false, ',') => row.push(std::mem::take(&mut field)),
            (false, '\n') => {
                row.push(std::mem::take(&mut field));
                rows.push(std::mem::take(&mut row));
            }
            (false, c) => field.push(c),
        }
    }
    assert!(
        !quoted && field.is_empty() && row.is_empty(),
        "file ends mid-row"
    );
    rows
}

#[test]
fn csv_round_trips_through_an_rfc4180_reader() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("entrances.csv");
    let cols = [
        CsvColumn::new("id"),
        CsvColumn::new("street"),
        CsvColumn::fixed("lon", 8),
        CsvColumn::fixed("lat", 8),
        CsvColumn::fixed("step_height_m", 3),
        CsvColumn::new("verdict"),
        CsvColumn::new("reason"),
    ];
    let t = ToWgs84::from_epsg(25829).unwrap();
    let (lon, lat) = t.lonlat(537_121.0, 4_747_305.5).unwrap();
    let reasons = [
        "single 45 mm step, profile \"uk\": max 15 mm",
        "ramp 9.5 %\nlonger than 10 m",
        "",
    ];
    let mut w = CsvWriter::create(&path, &cols).unwrap();
    for (i, reason) in reasons.iter().enumerate() {
        let height = if i == 2 { None } else { Some(0.045) };
        w.write_row(&[
            (i as u64 + 1).into(),
            "Rúa do Franco, 12".into(),
            lon.into(),
            lat.into(),
            height.into(),
            "inaccessible".into(),
            (*reason).into(),
        ])
        .unwrap();
    }
    assert_eq!(w.finish().unwrap(), 3);
    let text = std::fs::read_to_string(&path).unwrap();
    let rows = parse_csv(&text);
    assert_eq!(rows.len(), 4);
    assert_eq!(
        rows[0],
        cols.iter().map(|c| c.name.clone()).collect::<Vec<_>>()
    );
    for (row, reason) in rows[1..].iter().zip(reasons) {
        assert_eq!(row.len(), cols.len());
        assert_eq!(row[1], "Rúa do Franco, 12");
        assert_eq!(row[6], reason);
        assert_eq!(row[2].split('.').nth(1).unwrap().len(), 8);
        assert!((row[2].parse::<f64>().unwrap() - lon).abs() < 5e-9);
    }
    assert_eq!(rows[1][4], "0.045");
    assert_eq!(rows[3][4], "");
}
