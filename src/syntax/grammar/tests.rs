//! The grammar's two rule sets against each other: the fast rules (`fast_decls`) accept a
//! declaration chunk exactly when the diagnostic rules (`decl_chunk`) do, on random chunks
//! and near misses of valid ones.

use pest::Parser;
use proptest::prelude::*;

use super::{Rule, StlParser};

/// Pieces of declarations beside the keywords, including near misses (`3e`, `<-`, `°`).
const EXTRA_PIECES: &[&str] = &[
    "x", "_y2", "s", "kW", "°C", "°", "e", "E", "0", "12", "1.5", ".5", "1.", "3e2", "1e-3",
    "2E+1", "3e", "=", "==", "<", "<=", "<-", "<->", "->", "-", ">", ">=", "+", "*", "/", "!",
    "!=", "&&", "&", "||", "|", "(", ")", "[", "]", ",", ":", ";", "\u{feff}", "é", "\t", "\n",
    "unit", "m/s", "/s", "^2", "^-1", "^", "·",
];

/// Every keyword and every extra piece.
fn pieces() -> Vec<&'static str> {
    crate::syntax::KEYWORDS
        .iter()
        .chain(EXTRA_PIECES)
        .copied()
        .collect()
}

fn chunk() -> impl Strategy<Value = String> {
    prop::collection::vec(
        (
            prop::sample::select(pieces()),
            prop::sample::select(&["", " ", "  "][..]),
        ),
        0..24,
    )
    .prop_map(|ps| {
        // One chunk: everything up to the first `;`.
        let text: String = ps.into_iter().flat_map(|(p, s)| [p, s]).collect();
        match text.find(';') {
            Some(i) => text.get(..=i).unwrap_or_default().to_owned(),
            None => text,
        }
    })
}

/// A spacing: none (to probe keyword boundaries), a space, or a newline.
fn gap() -> impl Strategy<Value = &'static str> {
    prop::sample::select(&["", " ", " ", "\n"][..])
}

/// A well-formed expression, spaced at random.
fn expr() -> impl Strategy<Value = String> {
    let atom = prop_oneof![
        prop::sample::select(&["x", "y_1", "true", "end", "and", "t", "e"][..])
            .prop_map(str::to_owned),
        (
            prop::sample::select(&["0", "1.5", ".5", "2.", "3e2", "1E-3", "3e"][..]),
            gap(),
            prop::sample::select(&["", "s", "kW", "°C", "min", "in", "e", "and", "not"][..])
        )
            .prop_map(|(n, g, u)| format!("{n}{g}{u}")),
    ];
    atom.prop_recursive(4, 24, 3, |inner| {
        let bound = prop_oneof![Just("end".to_owned()), inner.clone()];
        prop_oneof![
            (
                prop::sample::select(&["!", "not", "-"][..]),
                gap(),
                inner.clone()
            )
                .prop_map(|(o, g, e)| format!("{o}{g}{e}")),
            (
                inner.clone(),
                gap(),
                prop::sample::select(
                    &[
                        "&&", "and", "||", "or", "->", "implies", "<->", "iff", "<", "<=", ">",
                        ">=", "==", "+", "-", "*", "/", "<-",
                    ][..]
                ),
                gap(),
                inner.clone()
            )
                .prop_map(|(a, g, o, h, b)| format!("{a}{g}{o}{h}{b}")),
            (gap(), inner.clone(), gap()).prop_map(|(g, e, h)| format!("({g}{e}{h})")),
            (
                prop::sample::select(&["always", "eventually", "historically", "once"][..]),
                gap(),
                bound.clone(),
                gap(),
                bound.clone(),
                gap(),
                inner.clone()
            )
                .prop_map(|(o, g, a, h, b, k, e)| format!("{o}{g}[{a},{h}{b}]{k}{e}")),
            (
                inner.clone(),
                gap(),
                prop::sample::select(&["until", "release", "since"][..]),
                bound.clone(),
                gap(),
                bound,
                gap(),
                inner
            )
                .prop_map(|(l, g, o, a, h, b, k, r)| format!("{l}{g}{o}[{a},{h}{b}]{k}{r}")),
        ]
    })
}

/// A declaration around an expression, then up to two random edits.
fn near_valid() -> impl Strategy<Value = String> {
    let head = prop::sample::select(
        &[
            "spec a = ",
            "let b=",
            "period ",
            "input u : kW in [",
            "output v in [",
            "state w",
            "disturbance d : °C",
            "param p : s = ",
            "const c = ",
            "letx = ",
            "spec = ",
            "let end = ",
        ][..],
    );
    let edit = (
        any::<prop::sample::Index>(),
        prop::sample::select(pieces()),
        0u8..3,
    );
    (head, expr(), expr(), prop::collection::vec(edit, 0..3)).prop_map(|(h, a, b, edits)| {
        let mut text = if h.ends_with('[') {
            format!("{h}{a}, {b}];")
        } else {
            format!("{h}{a};")
        };
        for (at, piece, kind) in edits {
            let chars: Vec<char> = text.chars().collect();
            let i = at.index(chars.len() + 1);
            let (pre, post): (String, String) = (
                chars.iter().take(i).collect(),
                chars.iter().skip(i + usize::from(kind == 1)).collect(),
            );
            text = if kind == 2 {
                format!("{pre}{post}")
            } else {
                format!("{pre}{piece}{post}")
            };
        }
        // One chunk: everything up to the first `;`.
        match text.find(';') {
            Some(i) => text.get(..=i).unwrap_or_default().to_owned(),
            None => text,
        }
    })
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: if std::env::var_os("STLC_LONG").is_some() { 1_000_000 } else { 2000 },
        failure_persistence: None,
        .. ProptestConfig::default()
    })]

    /// The fast rules accept a chunk exactly when the diagnostic rules do.
    #[test]
    fn fast_rules_accept_what_diagnostic_rules_accept(text in prop_oneof![1 => chunk(), 4 => near_valid()]) {
        let fast = StlParser::parse(Rule::fast_decls, &text).is_ok();
        let slow = StlParser::parse(Rule::decl_chunk, &text).is_ok();
        prop_assert_eq!(fast, slow, "{:?}", text);
    }
}
