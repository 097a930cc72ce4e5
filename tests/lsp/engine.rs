//! Every request of the engine, in process, with snapshots of the responses.

use lsp_types::{NumberOrString, Position};
use stlc::CheckOptions;
use stlc::lsp::{Engine, LspError};
use stlc::span::Source;

use super::support::{edit, find, json, pos, uri, warm_water};

fn open(text: &str) -> Engine {
    let mut engine = Engine::new(CheckOptions::default());
    engine.open(&uri(), text.to_owned(), 1);
    engine
}

#[test]
fn the_shipped_spec_is_clean_because_its_allow_comment_is_honoured() {
    let text = warm_water();
    let mut engine = open(&text);
    assert_eq!(engine.diagnostics(&uri()).expect("open").len(), 0);
    // Deleting the `// stlc: allow(strict_inequality)` line brings the lint back, as
    // `stlc check` reports it.
    let at = find(&text, "// stlc: allow", 0);
    engine
        .change(&uri(), 2, &[edit(at, pos(at.line + 1, 0), "")])
        .expect("open");
    let diags = engine.diagnostics(&uri()).expect("open");
    assert!(!diags.is_empty());
    let edited = engine.text(&uri()).expect("open").to_owned();
    assert_eq!(diags, fresh(&edited));
    insta::assert_snapshot!(json(&diags));
}

/// The diagnostics of a new engine for `text`.
fn fresh(text: &str) -> Vec<lsp_types::Diagnostic> {
    open(text).diagnostics(&uri()).expect("open")
}

#[test]
fn diagnostics_carry_the_checkers_codes_spans_and_help() {
    let text = "period 60 s;\n// a comment with °C and 𝑥 before the error\noutput y : °C in [0, 100];\nspec p = always[0 s, 10 min] (y >= zz);\n";
    let diags = fresh(text);
    let checked = stlc::check_source(&Source::new("x", text), &CheckOptions::default());
    let codes: Vec<String> = checked.diagnostics.iter().map(|d| d.code()).collect();
    let ours: Vec<String> = diags
        .iter()
        .filter_map(|d| match &d.code {
            Some(NumberOrString::String(s)) => Some(s.clone()),
            _ => None,
        })
        .collect();
    assert_eq!(ours, codes);
    let zz = diags.first().expect("one diagnostic");
    assert_eq!(zz.range.start, find(text, "zz)", 0));
    assert_eq!(zz.range.end, find(text, "zz)", 2));
    insta::assert_snapshot!(json(&diags));
}

#[test]
fn secondary_labels_become_related_information() {
    let text = "period 60 s;\ninput u : kW in [0, 1];\noutput u : degC;\nspec p = always[0 s, 1 min] (u >= 0 kW);\n";
    let diags = fresh(text);
    let twice = diags
        .iter()
        .find(|d| d.related_information.is_some())
        .expect("the duplicate has a related location");
    let related = twice.related_information.as_ref().expect("some");
    assert_eq!(related.len(), 1);
    insta::assert_snapshot!(json(&diags));
}

#[test]
fn utf16_positions_of_edits_are_converted() {
    // `𝑥` is two UTF-16 units and four bytes, `°` one unit and two bytes.
    let text = "period 60 s; // 𝑥°\noutput y : degC;\n";
    let mut engine = open(text);
    // Insert after `𝑥°` (3 units past `𝑥`'s start), then a character inside the pair.
    let after = find(text, "𝑥", 3);
    engine
        .change(&uri(), 2, &[edit(after, after, "!")])
        .expect("open");
    assert_eq!(
        engine.text(&uri()),
        Some("period 60 s; // 𝑥°!\noutput y : degC;\n")
    );
    let inside = find(text, "𝑥", 1);
    engine
        .change(&uri(), 3, &[edit(inside, inside, "?")])
        .expect("open");
    // Inside a surrogate pair rounds down to the character's start.
    assert_eq!(
        engine.text(&uri()),
        Some("period 60 s; // ?𝑥°!\noutput y : degC;\n")
    );
    // Positions past the line's end or past the last line clamp.
    engine
        .change(&uri(), 4, &[edit(pos(0, 999), pos(0, 999), "#")])
        .expect("open");
    engine
        .change(&uri(), 5, &[edit(pos(99, 0), pos(120, 7), "// end\n")])
        .expect("open");
    assert_eq!(
        engine.text(&uri()),
        Some("period 60 s; // ?𝑥°!#\noutput y : degC;\n// end\n")
    );
    assert_eq!(engine.version(&uri()), Some(5));
}

#[test]
fn a_document_closed_twice_or_never_opened_is_an_error_not_a_panic() {
    let mut engine = open("period 60 s;\n");
    engine.close(&uri()).expect("open");
    assert!(matches!(
        engine.close(&uri()),
        Err(LspError::NotOpen { .. })
    ));
    assert!(matches!(
        engine.hover(&uri(), pos(0, 0)),
        Err(LspError::NotOpen { .. })
    ));
    assert!(matches!(
        engine.change(&uri(), 2, &[edit(pos(0, 0), pos(0, 0), "x")]),
        Err(LspError::NotOpen { .. })
    ));
}

#[test]
fn hover_shows_declarations_values_horizons_and_operators() {
    let text = warm_water();
    let engine = open(&text);
    let at = |needle: &str, shift: u32| -> Position { find(&text, needle, shift) };
    let cases = [
        ("the input `u` where it is used", at("u > 0.001", 0)),
        ("the output `y` at its declaration", at("y : degC", 0)),
        ("the disturbance `w`", at("w : degC", 1)),
        (
            "the param `t_start` where it is used",
            at("t_start, end", 3),
        ),
        ("the let `on` where it is used", at("on);", 0)),
        ("the spec `phi1`", at("phi1", 0)),
        ("the operator `always`", at("always[0 s", 2)),
        ("a number: nothing", at("40 degC", 0)),
    ];
    let mut out = String::new();
    for (what, p) in cases {
        let hover = engine.hover(&uri(), p).expect("open");
        out.push_str(&format!(
            "----- {what} at {}:{}\n{}\n",
            p.line,
            p.character,
            json(&hover)
        ));
    }
    insta::assert_snapshot!(out);
}

#[test]
fn hover_on_a_binary_operator_and_an_overridden_param() {
    let text = "period 1 s;\noutput y : degC;\nparam a = 3 s;\nspec p = (y >= 1 degC) until[0 s, a] (y >= 2 degC);\n";
    let mut engine = Engine::new(CheckOptions {
        params: vec![("a".to_owned(), 5.0)],
        ..CheckOptions::default()
    });
    engine.open(&uri(), text.to_owned(), 1);
    let until = engine.hover(&uri(), find(text, "until", 1)).expect("open");
    let param = engine.hover(&uri(), find(text, "a]", 0)).expect("open");
    let spec = engine.hover(&uri(), find(text, "p =", 0)).expect("open");
    insta::assert_snapshot!(format!(
        "----- until\n{}\n----- param a\n{}\n----- spec p\n{}\n",
        json(&until),
        json(&param),
        json(&spec)
    ));
}

#[test]
fn document_symbols_list_declarations_and_requirements() {
    let engine = open(&warm_water());
    insta::assert_snapshot!(json(&engine.document_symbols(&uri()).expect("open")));
}

#[test]
fn document_symbols_keep_the_declarations_that_parse() {
    let engine = open(
        "period 60 s;\noutput y : degC;\nspec broken = always[0 s (y;\nlet ok = y >= 1 degC;\n",
    );
    let names: Vec<String> = engine
        .document_symbols(&uri())
        .expect("open")
        .into_iter()
        .map(|s| s.name)
        .collect();
    assert_eq!(names, ["period", "y", "ok"]);
}

#[test]
fn definition_goes_to_the_declared_name() {
    let text = warm_water();
    let engine = open(&text);
    let uses = [("off ||", 1), ("t_start, end", 0), ("y >= 40", 0)];
    let mut out = String::new();
    for (needle, shift) in uses {
        let def = engine
            .definition(&uri(), find(&text, needle, shift))
            .expect("open")
            .expect("a definition");
        out.push_str(&format!("{needle}: {}\n", json(&def.range)));
    }
    insta::assert_snapshot!(out);
    // A keyword and a number have none.
    for needle in ["always[0", "40 degC"] {
        assert_eq!(
            engine
                .definition(&uri(), find(&text, needle, 0))
                .expect("open"),
            None
        );
    }
}

#[test]
fn formatting_gives_the_output_of_stlc_fmt() {
    let text =
        "period   60 s;\noutput y:degC in [0,100];\nspec p=always[0 s,10 min](y>=40 degC);\n";
    let engine = open(text);
    let edits = engine.format(&uri()).expect("open");
    assert_eq!(edits.len(), 1);
    let expected = stlc::cli::fmt::format_source(&Source::new("x", text)).expect("parses");
    assert_eq!(
        edits.first().map(|e| e.new_text.as_str()),
        Some(expected.as_str())
    );
    insta::assert_snapshot!(json(&edits));
    // Formatted text needs no edit; a syntax error gives none.
    assert!(open(&expected).format(&uri()).expect("open").is_empty());
    assert!(open("spec p = (;").format(&uri()).expect("open").is_empty());
}
