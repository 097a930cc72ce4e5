//! Hostile inputs: the front end must answer every input with diagnostics, never a panic,
//! a stack overflow or a hang. Runs on the test harness's threads (2 MiB stacks), so deep
//! recursion would show up here.
//!
//! `STLC_LONG=1` runs the property tests with 1 000 000 cases each (release mode advised:
//! `STLC_LONG=1 cargo test --release --test syntax_robust`).
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::indexing_slicing,
    clippy::panic
)]

use proptest::prelude::*;
use stlc::check::{CheckOptions, check_source};
use stlc::span::Source;
use stlc::syntax::{KEYWORDS, decode};

const HEADER: &str = "period 60 s;\ninput u : kW in [0, 26.5];\noutput y : degC in [0, 100];\n";

/// Checks bytes as `stlc check` does and returns the diagnostic codes.
fn codes(bytes: Vec<u8>) -> Vec<String> {
    let (src, utf8) = decode("t.stl", bytes);
    let checked = check_source(&src, &CheckOptions::default());
    // Rendering must not panic either.
    let _ = checked.diagnostics.render_plain(&src);
    let _ = checked.diagnostics.to_json(&src);
    if let Some(spec) = &checked.spec {
        // INVARIANT of the HIR: children precede parents.
        for (i, node) in spec.formulas.iter().enumerate() {
            let children: Vec<u32> = match &node.kind {
                stlc::hir::Formula::Not(a)
                | stlc::hir::Formula::Always(_, a)
                | stlc::hir::Formula::Eventually(_, a)
                | stlc::hir::Formula::Historically(_, a)
                | stlc::hir::Formula::Once(_, a) => vec![a.0],
                stlc::hir::Formula::And(xs) | stlc::hir::Formula::Or(xs) => {
                    xs.iter().map(|x| x.0).collect()
                }
                stlc::hir::Formula::Implies(a, b)
                | stlc::hir::Formula::Iff(a, b)
                | stlc::hir::Formula::Until(_, a, b)
                | stlc::hir::Formula::Release(_, a, b)
                | stlc::hir::Formula::Since(_, a, b) => vec![a.0, b.0],
                _ => vec![],
            };
            assert!(children.iter().all(|&c| (c as usize) < i));
        }
    }
    let mut v: Vec<String> = utf8
        .iter()
        .map(|_| "stlc::syntax::invalid_utf8".to_owned())
        .collect();
    v.extend(checked.diagnostics.iter().map(|d| d.code()));
    v
}

fn spec_with(body: &str) -> Vec<u8> {
    format!("{HEADER}spec s = {body};\n").into_bytes()
}

#[test]
fn hundred_thousand_parentheses() {
    let body = format!("{}y >= 40 degC{}", "(".repeat(100_000), ")".repeat(100_000));
    let c = codes(spec_with(&body));
    assert!(
        c.contains(&"stlc::syntax::too_deeply_nested".to_owned()),
        "{c:?}"
    );
}

#[test]
fn hundred_thousand_unclosed_parentheses_and_brackets() {
    let c = codes(spec_with(&"([".repeat(100_000)));
    assert!(
        c.contains(&"stlc::syntax::too_deeply_nested".to_owned()),
        "{c:?}"
    );
}

#[test]
fn hundred_thousand_prefix_operators() {
    for (op, n) in [
        ("!", 100_000),
        ("not ", 100_000),
        ("-", 100_000),
        ("always[0 s, 60 s] ", 10_000),
        ("once[0 s, 60 s] ", 10_000),
    ] {
        let body = format!("{}(y >= 40 degC)", op.repeat(n));
        let c = codes(spec_with(&body));
        assert!(
            c.contains(&"stlc::syntax::too_deeply_nested".to_owned()),
            "{op}: {c:?}"
        );
    }
}

#[test]
fn long_right_associative_and_flat_chains() {
    let implies = vec!["y >= 40 degC"; 100_000].join(" -> ");
    assert!(codes(spec_with(&implies)).contains(&"stlc::syntax::too_deeply_nested".to_owned()));
    // Flat chains are fine however long: they stay n-ary.
    let and = vec!["y >= 40 degC"; 100_000].join(" && ");
    assert!(
        !codes(spec_with(&and))
            .iter()
            .any(|c| c.starts_with("stlc::syntax"))
    );
    let sum = format!("{} <= 1e5 kW", vec!["u"; 100_000].join(" + "));
    assert!(
        !codes(spec_with(&sum))
            .iter()
            .any(|c| !c.starts_with("stlc::lint"))
    );
    let until = vec!["y >= 40 degC"; 1_000].join(" until[0 s, 60 s] ");
    let _ = codes(spec_with(&until));
}

#[test]
fn long_let_chains_cost_no_stack() {
    let mut text = String::from(HEADER);
    text.push_str("let a0 = y >= 40 degC;\n");
    for i in 1..20_000 {
        text.push_str(&format!("let a{i} = a{} && y <= 90 degC;\n", i - 1));
    }
    text.push_str("spec s = always[0 s, end] a19999;\n");
    let c = codes(text.clone().into_bytes());
    assert!(
        !c.iter()
            .any(|c| c.starts_with("stlc::check") || c.starts_with("stlc::syntax")),
        "{c:?}"
    );
    // The same chain declared backwards (every reference forward).
    let mut rev = String::from(HEADER);
    rev.push_str("spec s = always[0 s, end] a19999;\n");
    for i in (1..20_000).rev() {
        rev.push_str(&format!("let a{i} = a{} && y <= 90 degC;\n", i - 1));
    }
    rev.push_str("let a0 = y >= 40 degC;\n");
    let c = codes(rev.into_bytes());
    assert!(
        !c.iter()
            .any(|c| c.starts_with("stlc::check") || c.starts_with("stlc::syntax")),
        "{c:?}"
    );
}

#[test]
fn huge_numbers_are_diagnosed() {
    assert!(
        codes(spec_with("y >= 1e999 degC"))
            .contains(&"stlc::syntax::number_out_of_range".to_owned())
    );
    let long_digits = format!("y >= {} degC", "9".repeat(400));
    assert!(
        codes(spec_with(&long_digits)).contains(&"stlc::syntax::number_out_of_range".to_owned())
    );
    assert!(codes(spec_with("y >= 1e308 * 1e308")).contains(&"stlc::check::non_finite".to_owned()));
    assert!(
        codes(spec_with("always[0 s, 1e300 h] (y > 1)"))
            .contains(&"stlc::check::interval_too_long".to_owned())
    );
    // Underflow is not an error: it is zero.
    assert!(
        !codes(spec_with("y >= 1e-400 degC"))
            .iter()
            .any(|c| c.starts_with("stlc::syntax"))
    );
}

#[test]
fn invalid_utf8_and_empty_files_are_diagnosed() {
    assert!(
        codes(vec![0xff, 0xfe, 0x00, b';', 0xc3])
            .contains(&"stlc::syntax::invalid_utf8".to_owned())
    );
    assert_eq!(
        codes(Vec::new()),
        vec!["stlc::check::missing_period".to_owned()]
    );
    assert!(!codes(b"   \n// nothing\n/* at all */".to_vec()).is_empty());
    assert!(!codes(vec![0u8; 10_000]).is_empty());
}

#[test]
fn many_errors_stay_linear() {
    // 20 000 broken declarations and 20 000 unknown names: all reported, quickly.
    let mut text = String::from(HEADER);
    for i in 0..20_000 {
        text.push_str(&format!(
            "spec s{i} = always[0 s, end] (q{i} > ;\nlet t{i} = zz{i} > 1;\n"
        ));
    }
    let c = codes(text.into_bytes());
    assert!(c.len() >= 40_000, "{}", c.len());
}

/// Besides the keywords, tokens that make random inputs look like specs often enough to reach
/// the checker.
const OTHER_TOKENS: &[&str] = &[
    "u", "y", "w", "x", "t_start", "G", "60 s", "0 s", "1 min", "2 h", "ms", "kW", "W", "degC",
    "°C", "K", "m", "40", "0.5", "1e999", "1e-3", ".5", "2.", "(", ")", "[", "]", ",", ";", ":",
    "=", "==", "<", "<=", ">", ">=", "!", "!=", "&&", "||", "->", "<->", "+", "-", "*", "/", "&",
    "|", "//", "/*", "*/", "\n", " ", "\t", "\u{FEFF}", "é", "\u{0}", "{", "}", "\"", "#", "@",
];

/// The keywords and [`OTHER_TOKENS`].
fn tokens() -> Vec<&'static str> {
    KEYWORDS.iter().chain(OTHER_TOKENS).copied().collect()
}

fn token_soup() -> impl Strategy<Value = Vec<u8>> {
    prop::collection::vec(prop::sample::select(tokens()), 0..60)
        .prop_map(|ts| ts.join(" ").into_bytes())
}

fn mutated_spec() -> impl Strategy<Value = Vec<u8>> {
    let seed = include_str!("../../specs/warm_water.stl")
        .as_bytes()
        .to_vec();
    let len = seed.len();
    prop::collection::vec((0..len, any::<u8>(), 0u8..3), 1..8).prop_map(move |edits| {
        let mut s = seed.clone();
        for (pos, byte, kind) in edits {
            let pos = pos.min(s.len());
            match kind {
                0 => s.insert(pos, byte),
                1 if pos < s.len() => {
                    s.remove(pos);
                }
                _ if pos < s.len() => s[pos] = byte,
                _ => {}
            }
        }
        s
    })
}

fn cases() -> u32 {
    if std::env::var_os("STLC_LONG").is_some() {
        1_000_000
    } else {
        300
    }
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: cases(),
        failure_persistence: None,
        .. ProptestConfig::default()
    })]

    #[test]
    fn random_token_soup_never_panics(bytes in token_soup()) {
        let _ = codes(bytes);
    }

    #[test]
    fn mutated_specs_never_panic(bytes in mutated_spec()) {
        let _ = codes(bytes);
    }

    #[test]
    fn random_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..200)) {
        let _ = codes(bytes);
    }
}

#[test]
#[ignore = "slow (about a minute): cargo test --release --test frontend -- --ignored fifty_megabyte_file"]
fn fifty_megabyte_file() {
    let decl = "spec s = always[0 s, end] (y >= 40 degC && u <= 26.5 kW) || eventually[0 s, 10 min] (y > 45 degC);\n";
    let mut text = String::from(HEADER);
    let mut i = 0usize;
    while text.len() < 50 * 1024 * 1024 {
        text.push_str(&decl.replace("spec s", &format!("spec s{i}")));
        i += 1;
    }
    let src = Source::new("big.stl", text);
    let checked = check_source(&src, &CheckOptions::default());
    assert!(checked.spec.is_some());
}
