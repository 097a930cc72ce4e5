//! The requests that help while typing, in process: completion, semantic tokens, and the
//! client's settings (params, `end`, lint levels).

use lsp_types::{CompletionItem, DiagnosticSeverity, NumberOrString, SemanticTokens};
use serde_json::json;
use stlc::CheckOptions;
use stlc::lsp::{Engine, LspError, SettingsError};

use super::support::{find, json, pos, uri, warm_water};

fn open(text: &str) -> Engine {
    let mut engine = Engine::new(CheckOptions::default());
    engine.open(&uri(), text.to_owned(), 1);
    engine
}

/// The labels of the completions at the end of `text`.
fn labels_at_end(text: &str) -> Vec<String> {
    let engine = open(text);
    let lines = text.split('\n').count() as u32;
    let last = text.rsplit('\n').next().unwrap_or_default();
    let at = pos(
        lines - 1,
        last.chars().map(char::len_utf16).sum::<usize>() as u32,
    );
    labels(&engine.completion(&uri(), at).expect("open"))
}

fn labels(items: &[CompletionItem]) -> Vec<String> {
    items.iter().map(|i| i.label.clone()).collect()
}

const HEADER: &str = "period 60 s;\ninput u : kW in [0, 26.5];\noutput y : degC;\nparam t_start = 420 s;\nlet on = u >= 21.2 kW;\nspec s0 = always[0 s, end] (on);\n";

#[test]
fn completion_offers_the_units_of_the_places_dimension() {
    // A comparison with a power, an interval bound, a signal's range, a declared unit.
    let power = labels_at_end(&format!("{HEADER}spec s = always[0 s, 10 min] (u >= 3 "));
    assert_eq!(power, ["W", "kW", "MW"]);
    let time = labels_at_end(&format!("{HEADER}spec s = always[0 s, 10 "));
    assert_eq!(time, ["ms", "s", "min", "h"]);
    let range = labels_at_end("period 60 s;\noutput z : degC in [0, 4 ");
    assert_eq!(range, ["degC"]);
    let annotated = labels_at_end("period 60 s;\nparam p : kWh = 3 ");
    assert_eq!(annotated, ["J", "kJ", "MJ", "Wh", "kWh"]);
    // A prefix narrows them; after `:` every unit fits.
    let typed = labels_at_end(&format!("{HEADER}spec s = always[0 s, 10 mi"));
    assert_eq!(typed, ["min"]);
    let any = labels_at_end("period 60 s;\noutput z :");
    assert!(any.len() > 20 && any.contains(&"degC".to_owned()) && any.contains(&"kW".to_owned()));
}

#[test]
fn completion_offers_names_operators_and_literals() {
    let mut engine = open(&format!("{HEADER}spec s = "));
    let at = pos(6, 9);
    let plain = engine.completion(&uri(), at).expect("open");
    // Signals, params and lets, not specs; the operators; `true` and `false`.
    assert_eq!(
        labels(&plain),
        [
            "u",
            "y",
            "t_start",
            "on",
            "always",
            "eventually",
            "historically",
            "once",
            "until",
            "release",
            "since",
            "true",
            "false"
        ]
    );
    engine.set_snippet_support(true);
    let snippets = engine.completion(&uri(), at).expect("open");
    insta::assert_snapshot!(json(&snippets));
    // Inside an interval: `end`; after a prefix: only what matches it; in a comment: nothing.
    assert!(labels_at_end(&format!("{HEADER}spec s = always[0 s, ")).contains(&"end".to_owned()));
    assert_eq!(
        labels_at_end(&format!("{HEADER}spec s = always[0 s, end] (t_s")),
        ["t_start"]
    );
    assert!(labels_at_end(&format!("{HEADER}// a comment about u")).is_empty());
}

/// Semantic tokens decoded to absolute positions, with the text they cover.
fn decode(text: &str, tokens: &SemanticTokens) -> String {
    let legend = [
        "keyword",
        "operator",
        "variable",
        "parameter",
        "function",
        "number",
        "type",
        "comment",
    ];
    let lines: Vec<&str> = text.split('\n').collect();
    let (mut line, mut start) = (0u32, 0u32);
    let mut out = String::new();
    for t in &tokens.data {
        if t.delta_line > 0 {
            line += t.delta_line;
            start = t.delta_start;
        } else {
            start += t.delta_start;
        }
        let l = lines[line as usize];
        let units: Vec<u16> = l.encode_utf16().collect();
        let covered = String::from_utf16_lossy(&units[start as usize..(start + t.length) as usize]);
        out.push_str(&format!(
            "{line}:{start} {} {} `{covered}`\n",
            legend[t.token_type as usize], t.token_modifiers_bitset
        ));
    }
    out
}

#[test]
fn semantic_tokens_type_names_by_their_declaration() {
    let text = warm_water();
    let engine = open(&text);
    let tokens = engine.semantic_tokens(&uri()).expect("open");
    insta::assert_snapshot!(decode(&text, &tokens));
    // A block comment over two lines is one token per line; `°` counts one UTF-16 unit.
    let text = "/* a\n   b */ period 60 s;\noutput y : °C;\n";
    let tokens = open(text).semantic_tokens(&uri()).expect("open");
    assert_eq!(
        decode(text, &tokens),
        "0:0 comment 0 `/* a`\n1:0 comment 0 `   b */`\n1:8 keyword 0 `period`\n1:15 number 0 `60`\n1:18 type 0 `s`\n2:0 keyword 0 `output`\n2:7 variable 1 `y`\n2:11 type 0 `°C`\n"
    );
}

fn codes_and_severities(engine: &Engine) -> Vec<(String, DiagnosticSeverity)> {
    engine
        .diagnostics(&uri())
        .expect("open")
        .into_iter()
        .map(|d| match (d.code, d.severity) {
            (Some(NumberOrString::String(c)), Some(s)) => (c, s),
            other => panic!("a code and a severity, got {other:?}"),
        })
        .collect()
}

#[test]
fn settings_from_the_client_set_params_end_and_lint_levels() {
    let text = "period 60 s;\ninput u : kW in [0, 26.5];\nparam t_start = 7 min;\nspec s = always[t_start, 10 min] (u > 0.001 kW);\n";
    // The command line allowed the lint.
    let mut engine = Engine::new(CheckOptions {
        allow: vec!["strict_inequality"],
        ..CheckOptions::default()
    });
    engine.open(&uri(), text.to_owned(), 1);
    assert!(codes_and_severities(&engine).is_empty());
    // The client sets it back to a warning, then denies it.
    engine
        .configure(&json!({ "stlc": { "lints": { "strict_inequality": "warn" } } }))
        .expect("valid settings");
    assert_eq!(
        codes_and_severities(&engine),
        [(
            "stlc::lint::strict_inequality".to_owned(),
            DiagnosticSeverity::WARNING
        )]
    );
    engine
        .configure(&json!({ "lints": { "stlc::lint::strict_inequality": "deny" } }))
        .expect("valid settings, without the `stlc` wrapper");
    assert_eq!(
        codes_and_severities(&engine),
        [(
            "stlc::lint::strict_inequality".to_owned(),
            DiagnosticSeverity::ERROR
        )]
    );
    // `end` brings the horizon lint; a param override shows in the hover.
    engine
        .configure(&json!({ "stlc": { "end": "5 min", "params": { "t_start": 8 } } }))
        .expect("valid settings");
    let codes: Vec<String> = codes_and_severities(&engine)
        .into_iter()
        .map(|(c, _)| c)
        .collect();
    assert!(
        codes.contains(&"stlc::lint::horizon_exceeds_end".to_owned()),
        "{codes:?}"
    );
    let hover = engine
        .hover(&uri(), find(text, "t_start,", 1))
        .expect("open")
        .expect("a hover");
    let lsp_types::HoverContents::Markup(markup) = hover.contents else {
        panic!("markdown");
    };
    assert!(
        markup.value.contains("`8 min` (overridden)"),
        "{}",
        markup.value
    );
    // Refused settings keep the ones in force.
    let before = engine.diagnostics(&uri()).expect("open");
    for bad in [
        json!({ "stlc": { "end": "20" } }),
        json!({ "stlc": { "lints": { "strict_inequalty": "allow" } } }),
        json!({ "stlc": { "params": { "t_start": "soon" } } }),
        json!({ "stlc": { "lints": "allow" } }),
    ] {
        let err = engine.configure(&bad).expect_err("refused");
        assert!(matches!(err, LspError::Settings(_)), "{err:?}");
        assert_eq!(engine.diagnostics(&uri()).expect("open"), before);
    }
    let lint = engine
        .configure(&json!({ "stlc": { "lints": { "strict_inequalty": "allow" } } }))
        .expect_err("refused");
    let LspError::Settings(SettingsError::UnknownLint { help, .. }) = lint else {
        panic!("an unknown lint, got {lint:?}");
    };
    assert_eq!(help, "did you mean `strict_inequality`?");
}
