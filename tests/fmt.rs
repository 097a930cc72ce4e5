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
