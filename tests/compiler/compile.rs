//! Snapshots of `stlc compile`'s listing, boolean and robust, for every spec in `specs/` and
//! every fixture in `tests/fixtures/compile/` (one per operator family). A fixture may start
//! with `// horizon: N` (default 10).
#![allow(clippy::unwrap_used, clippy::indexing_slicing)]

use std::path::Path;

use stlc::check::{CheckOptions, check_source};
use stlc::milp::print::{Provenance, listing};
use stlc::milp::{CompileOptions, EncodeOptions, Encoding, RobustGoal, compile};
use stlc::span::Source;

fn horizon(text: &str) -> u32 {
    text.lines()
        .find_map(|l| l.strip_prefix("// horizon:"))
        .map_or(10, |h| h.trim().parse().unwrap())
}

fn render(path: &Path) -> String {
    let text = std::fs::read_to_string(path).unwrap();
    let name = path.file_name().unwrap().to_string_lossy().into_owned();
    let source = Source::new(name.clone(), text.clone());
    let checked = check_source(&source, &CheckOptions::default());
    let spec = checked.spec.expect("fixture checks");
    let names: Vec<String> = spec.requirements.iter().map(|r| r.name.clone()).collect();
    let n = horizon(&text);
    let mut out = format!("----- SOURCE\n{text}");
    for (label, encoding) in [
        ("BOOLEAN", Encoding::Boolean),
        ("ROBUST", Encoding::Robust(RobustGoal::Maximize)),
    ] {
        let compiled = compile(
            &spec,
            &CompileOptions {
                horizon: n,
                end: None,
                encode: EncodeOptions {
                    encoding,
                    ..EncodeOptions::default()
                },
            },
        )
        .unwrap();
        let title = format!("{name}: horizon {n}");
        out.push_str(&format!("----- {label}\n"));
        out.push_str(&listing(
            &compiled.model,
            &Provenance {
                source: Some(&source),
                requirements: &names,
                title: &title,
            },
        ));
    }
    out
}

/// Named per file (not `insta::glob!`, whose names change when the file count goes to 2).
#[test]
fn listing_of_example_specs() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("specs");
    let mut paths: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "stl"))
        .collect();
    paths.sort();
    assert!(!paths.is_empty());
    for path in paths {
        let stem = path.file_stem().unwrap().to_string_lossy().into_owned();
        insta::assert_snapshot!(format!("spec_{stem}"), render(&path));
    }
}

#[test]
fn listing_of_operator_fixtures() {
    insta::glob!("../fixtures", "compile/*.stl", |path| {
        insta::assert_snapshot!(render(path));
    });
}

#[test]
fn encoding_errors() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/compile/errors");
    let mut paths: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    paths.sort();
    for path in &paths {
        let path = path.as_path();
        let text = std::fs::read_to_string(path).unwrap();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let source = Source::new(name, text.clone());
        let spec = check_source(&source, &CheckOptions::default())
            .spec
            .expect("fixture checks");
        let err = compile(
            &spec,
            &CompileOptions {
                horizon: 4,
                end: None,
                encode: EncodeOptions::default(),
            },
        )
        .unwrap_err();
        let mut diags = stlc::diag::Diagnostics::new();
        diags.error(err);
        let stem = path.file_stem().unwrap().to_string_lossy().into_owned();
        insta::assert_snapshot!(
            format!("error_{stem}"),
            format!(
                "----- SOURCE\n{text}----- DIAGNOSTICS\n{}",
                diags.render_plain(&source)
            )
        );
    }
}

/// A let chain nests its formula as deep as the chain is long, and lowering recurses once per
/// level. Before lowering grew its stack, `stlc compile` overflowed the main thread's 8 MiB
/// at 14 000 levels (measured; 10 000 passed): a test thread's 2 MiB holds about a quarter.
#[test]
fn a_let_chain_thousands_deep_compiles() {
    const LETS: usize = 6_000;
    let mut text = String::from("period 1 s;\noutput x;\nlet a0 = x >= 0;\n");
    for i in 1..LETS {
        text.push_str(&format!("let a{i} = a{} && x >= {};\n", i - 1, i % 3));
    }
    text.push_str(&format!("spec s = a{};\n", LETS - 1));
    let source = Source::new("chain.stl".to_owned(), text);
    let spec = check_source(&source, &CheckOptions::default())
        .spec
        .expect("the chain checks");
    let compiled = compile(
        &spec,
        &CompileOptions {
            horizon: 2,
            end: None,
            encode: EncodeOptions::default(),
        },
    )
    .unwrap();
    // Three distinct predicates (`x >= 0`, `x >= 1`, `x >= 2`) at sample 0.
    assert!(
        compiled.model.num_rows() >= 3,
        "{}",
        compiled.model.num_rows()
    );
}
