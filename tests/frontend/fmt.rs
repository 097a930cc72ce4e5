//! `stlc fmt`: the canonical printer is idempotent and preserves the parse
//! (`parse(fmt(s)) == parse(s)` modulo spans, compared through a span-free dump).
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::indexing_slicing,
    clippy::panic
)]

use proptest::prelude::*;
use stlc::cli::fmt::format_source;
use stlc::span::Source;
use stlc::syntax::{parse, print};

/// The span-free dump of a text's parse; panics on syntax errors.
fn dump(text: &str) -> String {
    let src = Source::new("t.stl", text);
    let parsed = parse(&src);
    assert!(
        parsed.errors.is_empty(),
        "syntax errors in:\n{text}\n{:?}",
        parsed.errors
    );
    print::dump(text, &parsed.file)
}

fn fmt(text: &str) -> String {
    format_source(&Source::new("t.stl", text))
        .unwrap_or_else(|d| panic!("{}", d.render_plain(&Source::new("t.stl", text))))
}

fn assert_roundtrip(text: &str) {
    let once = fmt(text);
    assert_eq!(
        dump(&once),
        dump(text),
        "fmt changed the parse of:\n{text}\n---\n{once}"
    );
    assert_eq!(fmt(&once), once, "fmt is not idempotent on:\n{text}");
}

#[test]
fn warm_water_is_formatted_canonically() {
    let text = std::fs::read_to_string("specs/warm_water.stl").unwrap();
    assert_roundtrip(&text);
    insta::assert_snapshot!(fmt(&text));
}

#[test]
fn fixtures_and_specs_roundtrip() {
    let mut n = 0;
    assert_roundtrip(&std::fs::read_to_string("docs/tour.stl").unwrap());
    for dir in ["specs", "tests/fixtures/check", "tests/fixtures/lint"] {
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            let Ok(text) = std::fs::read_to_string(&path) else {
                continue;
            };
            if !parse(&Source::new("t", text.as_str())).errors.is_empty() {
                continue;
            }
            assert_roundtrip(&text);
            n += 1;
        }
    }
    assert!(n >= 30, "{n}");
}

#[test]
fn comments_and_blank_lines_are_kept() {
    let text = "// header\n\nperiod   60 s ;   // h\n\n\n\noutput y:degC in[0,100];\n/* block */\nlet a = y>=40 degC and not (y  > 90 degC);  \nspec s = always[0 s,end] /* inside */ a;\n// trailer\n";
    let out = fmt(text);
    insta::assert_snapshot!(out);
    assert_roundtrip(text);
}

/// Whitespace, and now and then a comment, between tokens.
fn sep() -> impl Strategy<Value = &'static str> {
    prop::sample::select(vec![
        " ",
        " ",
        " ",
        "  ",
        "\n",
        "\t",
        " /* c */ ",
        " // c\n",
    ])
}

fn real_expr() -> impl Strategy<Value = String> {
    let leaf = prop::sample::select(vec![
        "u", "y", "3", "0.5 kW", "40 degC", "t_start", "2.5e1", ".5 s",
    ])
    .prop_map(str::to_owned);
    leaf.prop_recursive(4, 24, 3, |inner| {
        prop_oneof![
            (
                inner.clone(),
                prop::sample::select(vec!["+", "-", "*", "/"]),
                inner.clone(),
                sep()
            )
                .prop_map(|(a, op, b, s)| format!("{a}{s}{op}{s}{b}")),
            (inner.clone(), sep()).prop_map(|(a, s)| format!("({s}{a}{s})")),
            inner.prop_map(|a| format!("-{a}")),
        ]
    })
}

fn interval() -> impl Strategy<Value = String> {
    (
        prop::sample::select(vec!["0 s", "60 s", "t_start", "1 min"]),
        prop::sample::select(vec!["end", "120 s", "2 h", "t_start"]),
        sep(),
    )
        .prop_map(|(a, b, s)| format!("[{s}{a},{s}{b}{s}]"))
}

fn formula() -> impl Strategy<Value = String> {
    let leaf = prop_oneof![
        (
            real_expr(),
            prop::sample::select(vec!["<", "<=", ">", ">=", "=="]),
            real_expr(),
            sep()
        )
            .prop_map(|(a, op, b, s)| format!("{a}{s}{op}{s}{b}")),
        prop::sample::select(vec!["true", "false", "on", "off"]).prop_map(str::to_owned),
    ];
    leaf.prop_recursive(5, 48, 3, |inner| {
        let bin =
            prop::sample::select(vec!["&&", "and", "||", "or", "->", "implies", "<->", "iff"]);
        let t1 = prop::sample::select(vec!["always", "eventually", "historically", "once"]);
        let t2 = prop::sample::select(vec!["until", "release", "since"]);
        prop_oneof![
            (inner.clone(), bin, inner.clone(), sep())
                .prop_map(|(a, op, b, s)| format!("{a}{s}{op}{s}{b}")),
            (inner.clone(), sep()).prop_map(|(a, s)| format!("({s}{a}{s})")),
            (prop::sample::select(vec!["!", "not "]), inner.clone())
                .prop_map(|(n, a)| format!("{n}{a}")),
            (t1, interval(), inner.clone(), sep()).prop_map(|(t, i, a, s)| format!("{t}{i}{s}{a}")),
            (inner.clone(), t2, interval(), inner, sep())
                .prop_map(|(a, t, i, b, s)| format!("{a}{s}{t}{i}{s}{b}")),
        ]
    })
}

fn file() -> impl Strategy<Value = String> {
    (prop::collection::vec((formula(), sep(), prop::bool::ANY), 1..4), sep()).prop_map(|(specs, s)| {
        let mut text = format!("period{s}60 s;{s}input u : kW in [0,{s}26.5];\noutput y : degC;\nparam t_start = 420 s;\n");
        for (i, (f, s, as_let)) in specs.into_iter().enumerate() {
            let kw = if as_let { "let" } else { "spec" };
            text.push_str(&format!("{kw} p{i}{s}={s}{f}{s};{s}\n"));
        }
        text
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, failure_persistence: None, .. ProptestConfig::default() })]

    #[test]
    fn fmt_preserves_the_parse_and_is_idempotent(text in file()) {
        assert_roundtrip(&text);
    }
}

/// Every `.stl` file under `dir` (recursively), skipping build output and tool directories.
fn stl_files(dir: &std::path::Path, out: &mut Vec<std::path::PathBuf>) {
    const SKIP: [&str; 5] = ["target", ".git", ".deps", "out", "node_modules"];
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        if path.is_dir() {
            if !SKIP.contains(&name.as_str()) {
                stl_files(&path, out);
            }
        } else if path.extension().is_some_and(|e| e == "stl") {
            out.push(path);
        }
    }
}

/// A newcomer's first `stlc fmt --check` passes on whatever spec they open: every `.stl` in
/// the repository that parses is in canonical form. (The syntax-error fixtures cannot be
/// formatted; each of them is checked to have a syntax error instead.)
#[test]
fn every_spec_in_the_repository_is_canonical() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = Vec::new();
    stl_files(root, &mut files);
    files.sort();
    let mut canonical = 0;
    let mut not_canonical = Vec::new();
    for path in &files {
        let Ok(text) = std::fs::read_to_string(path) else {
            // Invalid UTF-8 is a syntax fixture of its own.
            assert!(
                path.starts_with(root.join("tests/fixtures/syntax")),
                "{}",
                path.display()
            );
            continue;
        };
        match format_source(&Source::new("t.stl", text.as_str())) {
            Ok(formatted) if formatted == text => canonical += 1,
            Ok(_) => not_canonical.push(path.display().to_string()),
            Err(_) => assert!(
                path.starts_with(root.join("tests/fixtures/syntax")),
                "{} does not parse",
                path.display()
            ),
        }
    }
    assert!(
        not_canonical.is_empty(),
        "not canonical (run `stlc fmt --write` on them): {not_canonical:#?}"
    );
    assert!(canonical >= 40, "only {canonical} canonical specs found");
}

/// `fmt --write` keeps a CRLF file CRLF.
#[test]
fn crlf_is_kept() {
    let dir = std::env::temp_dir().join(format!("stlc-fmt-crlf-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("crlf.stl");
    std::fs::write(
        &path,
        "period 60 s;\r\noutput  y : degC;\r\nspec s = always[0 s, 1 min] (y >= 1 degC);\r\n",
    )
    .unwrap();
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_stlc"))
        .args(["fmt", "--write"])
        .arg(&path)
        .status()
        .unwrap();
    assert!(status.success());
    let written = std::fs::read_to_string(&path).unwrap();
    assert_eq!(
        written,
        "period 60 s;\r\noutput y : degC;\r\nspec s = always[0 s, 1 min] (y >= 1 degC);\r\n"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
