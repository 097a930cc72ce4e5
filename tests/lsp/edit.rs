//! The requests that change or search the text, in process: references, rename (and its
//! refusals), quick fixes from the checker's suggestions, range formatting.

use lsp_types::{CodeActionKind, CodeActionOrCommand, Position, Range, TextEdit, WorkspaceEdit};
use stlc::CheckOptions;
use stlc::lsp::{Engine, LspError, RenameRefusal};
use stlc::span::Source;

use super::support::{find, json, pos, uri, warm_water};

fn open(text: &str) -> Engine {
    let mut engine = Engine::new(CheckOptions::default());
    engine.open(&uri(), text.to_owned(), 1);
    engine
}

/// `text` with `edits` applied (last first, so earlier ranges stay valid), positions
/// converted by the tests' own UTF-16 counting.
fn apply(text: &str, edits: &[TextEdit]) -> String {
    let offset = |p: Position| -> usize {
        let mut line_start = 0;
        for _ in 0..p.line {
            line_start += text[line_start..].find('\n').expect("the line exists") + 1;
        }
        let mut units = 0;
        for (i, c) in text[line_start..].char_indices() {
            if units >= p.character as usize {
                return line_start + i;
            }
            units += c.len_utf16();
        }
        text.len()
    };
    let mut sorted: Vec<&TextEdit> = edits.iter().collect();
    sorted.sort_by_key(|e| std::cmp::Reverse((e.range.start.line, e.range.start.character)));
    let mut out = text.to_owned();
    for e in sorted {
        out.replace_range(offset(e.range.start)..offset(e.range.end), &e.new_text);
    }
    out
}

/// The edits of a one-document workspace edit.
fn edits_of(edit: &WorkspaceEdit) -> Vec<TextEdit> {
    edit.changes
        .as_ref()
        .and_then(|c| c.get(&uri()))
        .cloned()
        .expect("edits for the document")
}

#[test]
fn references_find_every_use_of_a_declaration() {
    let text = warm_water();
    let engine = open(&text);
    // From a use of `u`: its declaration and its four uses.
    let with_decl = engine
        .references(&uri(), find(&text, "u < 0.01", 0), true)
        .expect("open")
        .expect("u is declared");
    assert_eq!(with_decl.len(), 5);
    assert_eq!(with_decl[0].range.start, find(&text, "u : kW", 0));
    let without = engine
        .references(&uri(), find(&text, "u : kW", 0), false)
        .expect("open")
        .expect("u is declared");
    assert_eq!(without.len(), 4);
    assert_eq!(&with_decl[1..], without.as_slice());
    // `on` is declared once and used once; a keyword and a number have no references.
    let on = engine
        .references(&uri(), find(&text, "on);", 1), true)
        .expect("open")
        .expect("on is declared");
    insta::assert_snapshot!(json(&on));
    for needle in ["always[0", "40 degC"] {
        assert_eq!(
            engine
                .references(&uri(), find(&text, needle, 0), true)
                .expect("open"),
            None
        );
    }
}

#[test]
fn rename_changes_the_declaration_and_every_use() {
    let text = warm_water();
    let engine = open(&text);
    let at = find(&text, "t_start, end", 2);
    assert_eq!(
        engine.prepare_rename(&uri(), at).expect("open"),
        Some(Range::new(
            find(&text, "t_start, end", 0),
            find(&text, "t_start, end", 7)
        ))
    );
    let edit = engine.rename(&uri(), at, "t_on").expect("a valid rename");
    let renamed = apply(&text, &edits_of(&edit));
    assert_eq!(renamed, text.replace("t_start", "t_on"));
    // The renamed spec checks as the original did.
    let checked = stlc::check_source(
        &Source::new("x", renamed.as_str()),
        &CheckOptions::default(),
    );
    assert!(checked.diagnostics.is_empty());
    insta::assert_snapshot!(json(&edit));
}

#[test]
fn rename_refuses_a_clash_a_keyword_a_non_name_and_a_non_declaration() {
    let text = warm_water();
    let engine = open(&text);
    let on_y = find(&text, "y >= 40", 0);
    let refusal = |at: Position, name: &str| match engine.rename(&uri(), at, name) {
        Err(LspError::RenameRefused { new_name, reason }) => {
            assert_eq!(new_name, name);
            reason
        }
        other => panic!("expected a refusal of `{name}`, got {other:?}"),
    };
    assert_eq!(refusal(on_y, "u"), RenameRefusal::Clash);
    assert_eq!(refusal(on_y, "phi2"), RenameRefusal::Clash);
    assert_eq!(refusal(on_y, "always"), RenameRefusal::Keyword);
    assert_eq!(refusal(on_y, "2y"), RenameRefusal::NotAName);
    assert_eq!(refusal(on_y, "y z"), RenameRefusal::NotAName);
    assert_eq!(
        refusal(find(&text, "always[0", 1), "x"),
        RenameRefusal::NothingHere
    );
    assert_eq!(
        engine
            .prepare_rename(&uri(), find(&text, "40 degC", 0))
            .expect("open"),
        None
    );
    // Renaming to the same name changes nothing.
    let same = engine.rename(&uri(), on_y, "y").expect("allowed");
    assert!(edits_of(&same).is_empty());
    let message = engine
        .rename(&uri(), on_y, "u")
        .map(drop)
        .map_err(|e| e.to_string());
    insta::assert_snapshot!(format!("{message:?}"));
}

/// Every quick fix for the diagnostics at `at`, with its title and the text it produces.
fn fixes(engine: &Engine, text: &str, at: Position) -> String {
    let actions = engine
        .code_actions(&uri(), Range::new(at, at), None)
        .expect("open");
    assert!(!actions.is_empty(), "a fix at {at:?}");
    let mut out = String::new();
    for action in actions {
        let CodeActionOrCommand::CodeAction(a) = action else {
            panic!("code actions, not commands");
        };
        assert_eq!(a.kind, Some(CodeActionKind::QUICKFIX));
        let edit = a.edit.expect("an edit");
        let fixed = apply(text, &edits_of(&edit));
        let codes: Vec<_> = a
            .diagnostics
            .unwrap_or_default()
            .into_iter()
            .filter_map(|d| d.code)
            .collect();
        out.push_str(&format!(
            "----- {} (preferred: {:?}, fixes {})\n{fixed}",
            a.title,
            a.is_preferred,
            json(&codes).replace('\n', "")
        ));
    }
    out
}

/// The diagnostics' codes of `text` after a fix.
fn codes_after(text: &str) -> Vec<String> {
    stlc::check_source(&Source::new("x", text), &CheckOptions::default())
        .diagnostics
        .iter()
        .map(|d| d.code())
        .collect()
}

#[test]
fn quick_fixes_apply_the_checkers_suggestions() {
    let text = "period 60 s;\noutput y : degC in [0, 100];\nparam t_start = 60 s;\nspec a = always[t_strat, 10 min] (y >= 40 degC);\nspec b = always[0 s, 10 min] (y >= 40 degc);\nspec c = always[0 s, 90 s] (y >= 40 degC);\nspec d = always[0 s, 10 min] (y >= 313.15 K);\nspec e = eventually[0, 2] (y >= 1 degC);\n";
    let engine = open(text);
    let mut out = String::new();
    for needle in ["t_strat", "degc", "90 s", "313.15 K", "2]"] {
        out.push_str(&format!("===== at `{needle}`\n"));
        out.push_str(&fixes(&engine, text, find(text, needle, 0)));
    }
    insta::assert_snapshot!(out);
    // Applying the preferred fixes leaves a spec that checks.
    let mut fixed = text.to_owned();
    for (from, to) in [
        ("t_strat", "t_start"),
        ("degc", "degC"),
        ("90 s", "120 s"),
        ("313.15 K", "40 degC"),
        ("[0, 2]", "[0, 120 s]"),
    ] {
        fixed = fixed.replace(from, to);
    }
    assert_eq!(codes_after(&fixed), Vec::<String>::new());
}

#[test]
fn a_lint_is_fixed_by_its_suggestion_or_allowed_by_a_comment() {
    let text = "period 60 s;\ninput u : kW in [0, 26.5];\n    spec s = always[0 s, 10 min] (u > 0.001 kW);\n";
    let engine = open(text);
    let out = fixes(&engine, text, find(text, "u > 0.001", 2));
    insta::assert_snapshot!(out);
    assert_eq!(
        codes_after(&text.replace("u > 0.001", "u >= 0.001")),
        Vec::<String>::new()
    );
    // The inserted comment allows the lint: the file checks clean.
    let allowed = text.replace(
        "    spec s",
        "    // stlc: allow(strict_inequality)\n    spec s",
    );
    assert!(out.contains(&allowed));
    assert_eq!(codes_after(&allowed), Vec::<String>::new());
    // No fixes away from the diagnostic, or when the client asks for other kinds.
    assert!(
        engine
            .code_actions(&uri(), Range::new(pos(0, 0), pos(0, 3)), None)
            .expect("open")
            .is_empty()
    );
    let at = find(text, "u > 0.001", 2);
    assert!(
        engine
            .code_actions(
                &uri(),
                Range::new(at, at),
                Some(&[CodeActionKind::SOURCE_ORGANIZE_IMPORTS])
            )
            .expect("open")
            .is_empty()
    );
}

#[test]
fn range_formatting_formats_the_declarations_it_touches() {
    let text = "period 60 s;\noutput y : degC in [0, 100];\nspec a=always[0 s,10 min](y>=40 degC);\nspec b=always[0 s,10 min](y>=41 degC);\n";
    let engine = open(text);
    // A range inside `spec a` only.
    let at = find(text, "always[0 s,10 min](y>=40", 3);
    let edits = engine
        .format_range(&uri(), Range::new(at, at))
        .expect("open");
    let formatted = apply(text, &edits);
    insta::assert_snapshot!(formatted);
    assert!(formatted.contains("spec b=always[0 s,10 min](y>=41 degC);"));
    // Both: the same as formatting the whole file.
    let whole = engine.format(&uri()).expect("open");
    let both = engine
        .format_range(&uri(), Range::new(pos(2, 0), pos(3, 5)))
        .expect("open");
    assert_eq!(apply(text, &both), apply(text, &whole));
    // A formatted range needs no edit; a syntax error elsewhere does not stop it.
    let broken = format!("{formatted}spec c = (;\n");
    let engine = open(&broken);
    let b = find(&broken, "spec b", 0);
    let edits = engine.format_range(&uri(), Range::new(b, b)).expect("open");
    assert_eq!(edits.len(), 1);
    let a = find(&broken, "spec a", 0);
    assert!(
        engine
            .format_range(&uri(), Range::new(a, a))
            .expect("open")
            .is_empty()
    );
}
