//! The `energies_j` of a campaign sample: a list of collision energies in J, or a range.
//!
//! - `energies_j = [40, 50, 58]`: the energies listed (integers or reals).
//! - `energies_j = { from = 40, to = 200, count = 9 }`: `count` energies from `from` to `to`,
//!   ends included, evenly spaced (`from + (to - from) i / (count - 1)`);
//!   `spacing = "log"` spaces them geometrically (`from (to / from)^(i / (count - 1))`).
//!
//! Energies must be finite and > 0, and distinct; they are returned in ascending order.

/// The energies of `energies_j`: a list, or a table `{ from, to, count[, spacing] }`.
pub fn energies(v: &toml::Value) -> std::result::Result<Vec<f64>, String> {
    let number = |key: &str, v: &toml::Value| -> std::result::Result<f64, String> {
        match v {
            toml::Value::Integer(i) => Ok(*i as f64),
            toml::Value::Float(f) => Ok(*f),
            other => Err(format!("{key} = {other} is not a number")),
        }
    };
    let mut list = match v {
        toml::Value::Array(items) => items
            .iter()
            .map(|x| number("energies_j entry", x))
            .collect::<std::result::Result<Vec<_>, _>>()?,
        toml::Value::Table(t) => {
            if let Some(k) = t
                .keys()
                .find(|k| !["from", "to", "count", "spacing"].contains(&k.as_str()))
            {
                return Err(format!(
                    "energies_j: unknown key `{k}`, expected `from`, `to`, `count`, `spacing`"
                ));
            }
            let get = |k: &str| {
                t.get(k)
                    .ok_or_else(|| format!("energies_j range needs `{k}`"))
                    .and_then(|x| number(&format!("energies_j.{k}"), x))
            };
            let (from, to, count) = (get("from")?, get("to")?, get("count")?);
            let log = match t.get("spacing").map(|s| s.as_str()) {
                None | Some(Some("linear")) => false,
                Some(Some("log")) => true,
                Some(_) => {
                    return Err(
                        "energies_j.spacing is invalid: expected \"linear\" or \"log\"".into(),
                    );
                }
            };
            if !((1.0..=10_000.0).contains(&count) && count.fract() == 0.0) {
                return Err(format!(
                    "energies_j.count = {count} is invalid: expected an integer from 1 to 10000"
                ));
            }
            let n = count as usize;
            if n == 1 && from != to {
                return Err("energies_j with count = 1 needs from = to".into());
            }
            if n > 1 && to.partial_cmp(&from) != Some(std::cmp::Ordering::Greater) {
                return Err(format!(
                    "energies_j range from {from} to {to} is invalid: expected to > from"
                ));
            }
            (0..n)
                .map(|i| match (i, log) {
                    (0, _) => from,
                    (i, _) if i == n - 1 => to,
                    (i, false) => from + (to - from) * i as f64 / (n - 1) as f64,
                    (i, true) => from * (to / from).powf(i as f64 / (n - 1) as f64),
                })
                .collect()
        }
        other => {
            return Err(format!(
                "energies_j = {other} is invalid: expected a list of energies in J, or a range \
                 {{ from = 40, to = 200, count = 9 }}"
            ));
        }
    };
    if list.is_empty() {
        return Err("energies_j is empty: expected at least one energy in J".into());
    }
    if let Some(k) = list.iter().find(|k| !(k.is_finite() && **k > 0.0)) {
        return Err(format!(
            "energy {k} J in energies_j is invalid: expected a finite number > 0"
        ));
    }
    list.sort_by(f64::total_cmp);
    if let Some(w) = list.windows(2).find(|w| w[0] == w[1]) {
        return Err(format!("energy {} J is listed twice in energies_j", w[0]));
    }
    Ok(list)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> std::result::Result<Vec<f64>, String> {
        let t: toml::Table = toml::from_str(&format!("e = {text}")).unwrap();
        energies(&t["e"])
    }

    #[test]
    fn lists_and_ranges() {
        assert_eq!(parse("[2, 1.5]").unwrap(), [1.5, 2.0]);
        assert_eq!(
            parse("{ from = 40, to = 200, count = 9 }").unwrap(),
            [40.0, 60.0, 80.0, 100.0, 120.0, 140.0, 160.0, 180.0, 200.0]
        );
        assert_eq!(parse("{ from = 5, to = 5, count = 1 }").unwrap(), [5.0]);
        let e = parse("{ from = 1, to = 100, count = 3, spacing = \"log\" }").unwrap();
        assert_eq!((e[0], e[2]), (1.0, 100.0));
        assert!((e[1] - 10.0).abs() < 1e-12);
    }

    #[test]
    fn bad_energies_are_named() {
        for (text, needle) in [
            ("[]", "energies_j is empty"),
            ("[1, 1]", "listed twice"),
            ("[-1]", "energy -1 J"),
            ("[\"a\"]", "not a number"),
            ("{ from = 1, to = 2 }", "`count`"),
            ("{ from = 1, to = 2, count = 2.5 }", "count = 2.5"),
            ("{ from = 2, to = 1, count = 2 }", "to > from"),
            (
                "{ from = 1, to = 2, count = 2, step = 1 }",
                "unknown key `step`",
            ),
            (
                "{ from = 1, to = 2, count = 2, spacing = \"cubic\" }",
                "spacing",
            ),
            ("3", "expected a list"),
        ] {
            let err = parse(text).unwrap_err();
            assert!(err.contains(needle), "{text}: {err}");
        }
    }
}
