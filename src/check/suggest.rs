//! "Did you mean" suggestions (edit distance, as cargo and rustc compute them).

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

#[cfg(test)]
mod tests {
    use super::closest;

    #[test]
    fn suggests_near_names_only() {
        assert_eq!(closest("t_strat", ["t_start", "y"]), Some("t_start"));
        assert_eq!(closest("kw", ["kW", "W"]), Some("kW"));
        assert_eq!(closest("zzz", ["t_start"]), None);
    }
}
