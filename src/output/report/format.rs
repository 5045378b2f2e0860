//! Numbers as a reader wants them in the report: significant figures, thousands separators,
//! powers of ten as superscripts (HTML).

/// `v` to `digits` significant figures: plain for 10^-3 <= |v| < 10^5, else as
/// "m × 10<sup>e</sup>"; "n/a" for a missing or non-finite value.
pub fn sig(v: f64, digits: usize) -> String {
    if !v.is_finite() {
        return "n/a".to_string();
    }
    if v == 0.0 {
        return "0".to_string();
    }
    let digits = digits.max(1);
    let e = v.abs().log10().floor() as i32;
    // Rounding may carry into the next decade (9.996 -> 10.0): take the exponent after it.
    let rounded: f64 = format!("{v:.prec$e}", prec = digits - 1)
        .parse()
        .unwrap_or(v);
    let e = if rounded.abs() >= 10f64.powi(e + 1) {
        e + 1
    } else {
        e
    };
    if (-3..5).contains(&e) {
        let decimals = (digits as i32 - 1 - e).max(0) as usize;
        format!("{rounded:.decimals$}")
    } else {
        let m = rounded / 10f64.powi(e);
        format!(
            "{m:.prec$} × 10<sup>{}</sup>",
            exponent(e),
            prec = digits - 1
        )
    }
}

/// `v` to `digits` significant figures without trailing zeros: (0.0200, 3) -> "0.02",
/// (12.00, 4) -> "12".
pub fn trimmed(v: f64, digits: usize) -> String {
    let s = sig(v, digits);
    if s.contains('.') && !s.contains('×') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// An exponent with a true minus sign.
fn exponent(e: i32) -> String {
    if e < 0 {
        format!("−{}", -e)
    } else {
        e.to_string()
    }
}

/// A whole number with thousands separators: 565026 -> "565,026".
pub fn int(n: u64) -> String {
    let s = n.to_string();
    let mut out = String::new();
    for (k, c) in s.chars().enumerate() {
        if k > 0 && (s.len() - k).is_multiple_of(3) {
            out.push(',');
        }
        out.push(c);
    }
    out
}

/// A fraction as a percentage to `digits` significant figures: 0.43345 -> "43.3%".
pub fn percent(f: f64, digits: usize) -> String {
    format!("{}%", sig(100.0 * f, digits))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn significant_figures_units_and_separators() {
        assert_eq!(sig(1.782696751279505, 3), "1.78");
        assert_eq!(sig(0.3457573354480578, 3), "0.346");
        assert_eq!(sig(120.0, 3), "120");
        assert_eq!(sig(323.81999, 4), "323.8");
        assert_eq!(sig(9.996, 3), "10.0");
        assert_eq!(sig(0.0009996, 3), "0.00100");
        assert_eq!(sig(0.00009996, 3), "1.00 × 10<sup>−4</sup>");
        assert_eq!(sig(3.738e-5, 2), "3.7 × 10<sup>−5</sup>");
        assert_eq!(sig(-2.5e7, 2), "-2.5 × 10<sup>7</sup>");
        assert_eq!(sig(0.0012, 2), "0.0012");
        assert_eq!(sig(0.0, 3), "0");
        assert_eq!(sig(f64::NAN, 3), "n/a");
        assert_eq!(
            (trimmed(0.02, 3), trimmed(0.4, 3), trimmed(194.0, 3)),
            ("0.02".into(), "0.4".into(), "194".into())
        );
        assert_eq!(
            (trimmed(100.0, 3), trimmed(12.0, 4)),
            ("100".into(), "12".into())
        );
        assert_eq!(trimmed(323.81999, 4), "323.8");
        assert_eq!(int(565026), "565,026");
        assert_eq!(int(97), "97");
        assert_eq!(int(1000), "1,000");
        assert_eq!(percent(0.43345432546884455, 3), "43.3%");
    }
}
