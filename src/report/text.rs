//! Text helpers of the report: HTML escaping, number formatting, axis ticks.

use std::borrow::Cow;
use std::fmt::Write as _;

/// `s` made safe as HTML text and as a double- or single-quoted attribute.
pub(crate) fn esc(s: &str) -> Cow<'_, str> {
    if !s.contains(['&', '<', '>', '"', '\'']) {
        return Cow::Borrowed(s);
    }
    let mut o = String::with_capacity(s.len() + 16);
    for ch in s.chars() {
        match ch {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&#39;"),
            c => o.push(c),
        }
    }
    Cow::Owned(o)
}

/// `v` with `decimals` decimals, "—" when not finite; never "-0".
pub(crate) fn num(v: f64, decimals: usize) -> String {
    if !v.is_finite() {
        return "—".into();
    }
    let s = format!("{v:.decimals$}");
    if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') {
        s[1..].to_string()
    } else {
        s
    }
}

/// Appends a pixel coordinate rounded to 0.1 px, without a trailing ".0".
pub(crate) fn px(out: &mut String, v: f64) {
    let t = (v * 10.0).round() as i64;
    if t < 0 {
        out.push('-');
    }
    let a = t.unsigned_abs();
    let _ = write!(out, "{}", a / 10);
    if !a.is_multiple_of(10) {
        let _ = write!(out, ".{}", a % 10);
    }
}

/// A pixel coordinate as a string (see [`px`]).
pub(crate) fn pxs(v: f64) -> String {
    let mut s = String::new();
    px(&mut s, v);
    s
}

/// A "nice" step (1, 2 or 5 × 10^k) near `span / target`.
pub(crate) fn nice_step(span: f64, target: f64) -> f64 {
    if !(span.is_finite() && span > 0.0 && target > 0.0) {
        return 1.0;
    }
    let raw = span / target;
    let mag = 10f64.powf(raw.log10().floor());
    let f = raw / mag;
    let m = if f < 1.5 {
        1.0
    } else if f < 3.5 {
        2.0
    } else if f < 7.5 {
        5.0
    } else {
        10.0
    };
    m * mag
}

/// Multiples of `step` within `[lo, hi]` (inclusive, with a little slack
/// for rounding), as integers × step to avoid accumulated error.
pub(crate) fn ticks(lo: f64, hi: f64, step: f64) -> Vec<f64> {
    if !(lo.is_finite() && hi.is_finite() && step > 0.0) || hi < lo {
        return Vec::new();
    }
    let eps = step * 1e-9;
    let first = ((lo - eps) / step).ceil() as i64;
    let last = ((hi + eps) / step).floor() as i64;
    (first..=last.min(first + 200))
        .map(|k| k as f64 * step)
        .collect()
}

/// Decimals to print tick values of `step` without noise (0.25 → 2).
pub(crate) fn decimals_for(step: f64) -> usize {
    let mut d = 0;
    let mut s = step;
    while d < 6 && (s - s.round()).abs() > 1e-6 {
        s *= 10.0;
        d += 1;
    }
    d
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escapes_every_special_character() {
        assert_eq!(
            esc(r#"<a href="x">'&'</a>"#),
            "&lt;a href=&quot;x&quot;&gt;&#39;&amp;&#39;&lt;/a&gt;"
        );
        assert!(matches!(esc("plain façade"), Cow::Borrowed(_)));
    }

    #[test]
    fn numbers_are_stable() {
        assert_eq!(num(0.04449, 3), "0.044");
        assert_eq!(num(-0.0001, 2), "0.00");
        assert_eq!(num(-1.5, 1), "-1.5");
        assert_eq!(num(f64::NAN, 1), "—");
        assert_eq!(pxs(12.04), "12");
        assert_eq!(pxs(12.06), "12.1");
        assert_eq!(pxs(-0.26), "-0.3");
        assert_eq!(pxs(-0.04), "0");
    }

    #[test]
    fn ticks_are_nice_and_cover_the_range() {
        assert_eq!(nice_step(2.3, 5.0), 0.5);
        assert_eq!(nice_step(180.0, 5.0), 50.0);
        assert_eq!(nice_step(9.0, 5.0), 2.0);
        assert_eq!(nice_step(7.0, 5.0), 1.0);
        assert_eq!(ticks(-0.3, 1.6, 0.5), vec![0.0, 0.5, 1.0, 1.5]);
        assert_eq!(ticks(0.0, 100.0, 50.0), vec![0.0, 50.0, 100.0]);
        assert!(ticks(1.0, 0.0, 0.5).is_empty());
        assert_eq!(decimals_for(0.5), 1);
        assert_eq!(decimals_for(0.25), 2);
        assert_eq!(decimals_for(20.0), 0);
    }
}
