//! "Did you mean" suggestions (edit distance, as cargo and rustc compute them).

/// The candidate closest to `name`, if it is close enough to be a plausible typo: at most
/// one edit per three characters (so names of one or two characters only match up to case,
/// since any other one-letter name is one edit away).
pub(crate) fn closest<'a>(
    name: &str,
    candidates: impl IntoIterator<Item = &'a str>,
) -> Option<&'a str> {
    let limit = name.chars().count() / 3;
    let lower = name.to_lowercase();
    candidates
        .into_iter()
        .filter(|c| *c != name)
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
