//! Snapshots of rendered diagnostics: every fixture under `tests/fixtures/{syntax,check,lint}`
//! is checked and its source and report are snapshotted together. A fixture's first lines
//! may set options: `// params: NAME=VALUE,...` and `// end: TIME`.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::indexing_slicing,
    clippy::panic
)]

use std::collections::BTreeSet;
use std::path::Path;

use stlc::check::{CheckOptions, check_source};
use stlc::cli::spec_file::parse_param_override;
use stlc::diag::{Diagnostics, Severity};
use stlc::syntax::{decode, parse_time_literal};

/// Checks a fixture file as `stlc check` would.
fn check_fixture(path: &Path) -> (String, Diagnostics) {
    let bytes = std::fs::read(path).unwrap();
    let name = format!(
        "{}/{}",
        path.parent()
            .unwrap()
            .file_name()
            .unwrap()
            .to_string_lossy(),
        path.file_name().unwrap().to_string_lossy()
    );
    let (src, utf8) = decode(&name, bytes);
    let mut opts = CheckOptions::default();
    for line in src.text.lines().take_while(|l| l.starts_with("//")) {
        if let Some(p) = line.strip_prefix("// params: ") {
            opts.params = p
                .split(',')
                .map(|kv| parse_param_override(kv).unwrap())
                .collect();
        }
        if let Some(e) = line.strip_prefix("// end: ") {
            opts.end_s = Some(parse_time_literal(e).unwrap());
        }
    }
    let checked = check_source(&src, &opts);
    let mut diags = Diagnostics::new();
    if let Some(e) = utf8 {
        diags.error(e);
    }
    diags.extend(checked.diagnostics);
    diags.sort();
    let report = format!(
        "----- SOURCE\n{}\n----- DIAGNOSTICS\n{}",
        src.text,
        diags.render_plain(&src)
    );
    (report, diags)
}

#[test]
fn fixtures_render() {
    insta::glob!("../fixtures", "{syntax,check,lint}/*.stl", |path| {
        let (report, diags) = check_fixture(path);
        // The fixture's name starts with the code it demonstrates.
        let dir = path
            .parent()
            .unwrap()
            .file_name()
            .unwrap()
            .to_string_lossy()
            .into_owned();
        let stem = path.file_stem().unwrap().to_string_lossy().into_owned();
        let codes: Vec<String> = diags.iter().map(|d| d.code()).collect();
        let expected_prefix = format!("stlc::{dir}::");
        assert!(
            stem.starts_with("many_")
                || codes.iter().any(|c| c.starts_with(&expected_prefix)
                    && stem.starts_with(&c[expected_prefix.len()..])),
            "{}: expected a `{expected_prefix}{stem}` diagnostic, got {codes:?}",
            path.display()
        );
        if dir == "lint" {
            assert!(
                !diags.has_errors(),
                "{}: lint fixtures must be valid",
                path.display()
            );
        }
        insta::assert_snapshot!(report);
    });
}

/// Every code the front end can emit on a file (`file_too_large` needs a 4 GiB file and
/// `parser_limit` is unreachable behind the nesting pre-scan; both are unit-tested).
const CODES: &[&str] = &[
    "stlc::syntax::unexpected_token",
    "stlc::syntax::too_deeply_nested",
    "stlc::syntax::number_out_of_range",
    "stlc::syntax::unterminated_comment",
    "stlc::syntax::invalid_utf8",
    "stlc::check::unknown_name",
    "stlc::check::duplicate_declaration",
    "stlc::check::missing_period",
    "stlc::check::duplicate_period",
    "stlc::check::invalid_period",
    "stlc::check::expected_formula",
    "stlc::check::expected_real",
    "stlc::check::unknown_unit",
    "stlc::check::bad_unit_declaration",
    "stlc::syntax::name_too_long",
    "stlc::check::unit_mismatch",
    "stlc::check::temperature_scale",
    "stlc::check::nonlinear",
    "stlc::check::division_by_zero",
    "stlc::check::non_finite",
    "stlc::check::not_constant",
    "stlc::check::bound_without_unit",
    "stlc::check::bound_not_time",
    "stlc::check::negative_bound",
    "stlc::check::reversed_interval",
    "stlc::check::end_lower_bound",
    "stlc::check::not_multiple_of_period",
    "stlc::check::interval_too_long",
    "stlc::check::empty_range",
    "stlc::check::cyclic_definition",
    "stlc::check::spec_reference",
    "stlc::check::unknown_param",
    "stlc::lint::strict_inequality",
    "stlc::lint::predicate_never_true",
    "stlc::lint::predicate_always_true",
    "stlc::lint::single_sample_interval",
    "stlc::lint::unused_declaration",
    "stlc::lint::horizon_exceeds_end",
    "stlc::lint::no_specs",
];

#[test]
fn fixtures_cover_every_code() {
    let mut seen = BTreeSet::new();
    let mut count = 0;
    for dir in ["syntax", "check", "lint"] {
        for entry in std::fs::read_dir(Path::new("tests/fixtures").join(dir)).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "stl") {
                count += 1;
                let (_, diags) = check_fixture(&path);
                seen.extend(diags.iter().map(|d| d.code()));
            }
        }
    }
    assert!(count >= 40, "only {count} fixtures");
    for code in CODES {
        assert!(seen.contains(*code), "no fixture emits `{code}`");
    }
    for code in &seen {
        assert!(
            CODES.contains(&code.as_str()),
            "`{code}` is missing from CODES"
        );
    }
    let lints: BTreeSet<&str> = stlc::check::lint::LINTS.iter().map(|(c, _)| *c).collect();
    for l in lints {
        assert!(CODES.contains(&l), "lint `{l}` is missing from CODES");
    }
}

#[test]
fn diagnostics_are_sorted_and_all_reported() {
    let (_, diags) = check_fixture(Path::new("tests/fixtures/check/many_errors_sorted.stl"));
    let starts: Vec<u32> = diags
        .iter()
        .filter_map(|d| d.span())
        .map(|s| s.start)
        .collect();
    let mut sorted = starts.clone();
    sorted.sort_unstable();
    assert_eq!(starts, sorted);
    assert!(
        diags
            .iter()
            .filter(|d| d.severity == Severity::Error)
            .count()
            >= 4
    );
}
