//! Text for messages, shared by every pass and front end: "did you mean" suggestions (edit
//! distance, as cargo and rustc compute them) and numbers printed short.

/// The candidate closest to `name`, if it is close enough to be a plausible typo: at most
/// one edit per three characters, at least one; a name of one or two characters only
/// matches candidates with the same first letter (any one-letter name is one edit away
/// from any other).
pub(crate) fn closest<'a>(
    name: &str,
    candidates: impl IntoIterator<Item = &'a str>,
) -> Option<&'a str> {
    let lower = name.to_lowercase();
    let len = name.chars().count();
    let limit = (len / 3).max(1);
    let first = lower.chars().next();
    candidates
        .into_iter()
        .filter(|c| *c != name)
        .filter(|c| len > 2 || c.to_lowercase().chars().next() == first)
        .map(|c| {
            // A difference in case only is the likeliest typo of all.
            let d = if c.to_lowercase() == lower {
                0
            } else {
                strsim::damerau_levenshtein(name, c)
            };
            (d, c)
        })
        .filter(|(d, _)| *d <= limit)
        .min_by_key(|&(d, c)| (d, c))
        .map(|(_, c)| c)
}

/// A number for messages: integers without a fraction, others with up to 10 significant
/// digits (so that `0.1 + 0.2` prints as `0.3`).
pub(crate) fn fmt_num(v: f64) -> String {
    /// Below this magnitude an integral float prints exactly as an integer.
    const EXACT_INTEGER: f64 = 1e15;
    if v.fract() == 0.0 && v.abs() < EXACT_INTEGER {
        return format!("{v:.0}");
    }
    /// Beyond these magnitudes a number prints in exponent form (`1e300`, not 301 digits).
    const PLAIN_MAX: f64 = 1e15;
    const PLAIN_MIN: f64 = 1e-6;
    let s = format!("{v:.10e}");
    match s.parse::<f64>() {
        Ok(r) if r != 0.0 && (r.abs() >= PLAIN_MAX || r.abs() < PLAIN_MIN) => format!("{r:e}"),
        Ok(r) => format!("{r}"),
        Err(_) => s,
    }
}

#[cfg(test)]
mod tests {
    use super::{closest, fmt_num};

    #[test]
    fn suggests_near_names_only() {
        assert_eq!(closest("t_strat", ["t_start", "y"]), Some("t_start"));
        assert_eq!(closest("kw", ["kW", "W"]), Some("kW"));
        assert_eq!(closest("zzz", ["t_start"]), None);
    }

    #[test]
    fn numbers_print_short() {
        assert_eq!(fmt_num(1e300), "1e300");
        assert_eq!(fmt_num(-2.5e-9), "-2.5e-9");
        assert_eq!(fmt_num(120.0), "120");
        assert_eq!(fmt_num(0.1 + 0.2), "0.3");
        assert_eq!(fmt_num(-1.5), "-1.5");
    }
}
