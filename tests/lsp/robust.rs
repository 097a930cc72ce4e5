//! Random edit sequences: the engine never panics, positions that are not valid UTF-16
//! places (past a line, past the file, inside a surrogate pair) are clamped, and after any
//! sequence the diagnostics equal those of a fresh check of the same text.

use lsp_types::{NumberOrString, Position};
use proptest::prelude::*;
use stlc::CheckOptions;
use stlc::lsp::Engine;
use stlc::span::Source;

use super::support::{edit, pos, uri, warm_water};

/// Pieces of text to insert: spec tokens, line breaks of both kinds, and characters that
/// are two bytes (`°`) or two UTF-16 units (`𝑥`).
const PIECES: &[&str] = &[
    "",
    "a",
    "y",
    "u",
    " ",
    ";",
    "(",
    ")",
    "[",
    "]",
    "\n",
    "\r\n",
    "°",
    "𝑥",
    "always[0 s, 1 min] ",
    "&& ",
    ">= 1 kW",
    "spec q = ",
    "// stlc: allow(strict_inequality)\n",
    "let z = u < 1 kW;",
];

fn position() -> impl Strategy<Value = Position> {
    // Lines past the end of the spec and characters past any line's end are on purpose.
    (0u32..24, prop_oneof![0u32..40, Just(u32::MAX)]).prop_map(|(l, c)| pos(l, c))
}

/// The byte offset of `p` in `text` by a second, naive implementation of the clamping: the
/// `p.character`-th UTF-16 unit of line `p.line`, rounded down inside a character, the line's
/// end (before `\r\n` or `\n`) past it, the text's end past the last line.
fn naive_offset(text: &str, p: Position) -> usize {
    let mut line_start = 0;
    for _ in 0..p.line {
        match text[line_start..].find('\n') {
            Some(i) => line_start += i + 1,
            None => return text.len(),
        }
    }
    let line_end = text[line_start..]
        .find('\n')
        .map_or(text.len(), |i| line_start + i);
    let line_end = if text[line_start..line_end].ends_with('\r') {
        line_end - 1
    } else {
        line_end
    };
    let mut units = 0u64;
    for (i, c) in text[line_start..line_end].char_indices() {
        units += c.len_utf16() as u64;
        if units > u64::from(p.character) {
            return line_start + i;
        }
    }
    line_end
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn random_edits_never_panic_and_match_a_fresh_check(
        edits in proptest::collection::vec((position(), position(), 0..PIECES.len()), 1..24),
        probes in proptest::collection::vec(position(), 4),
    ) {
        let mut model = warm_water();
        let mut engine = Engine::new(CheckOptions::default());
        engine.open(&uri(), model.clone(), 0);
        for (version, (a, b, piece)) in (1..).zip(edits) {
            let piece = PIECES.get(piece).copied().unwrap_or_default();
            let (x, y) = (naive_offset(&model, a), naive_offset(&model, b));
            model.replace_range(x.min(y)..x.max(y), piece);
            engine.change(&uri(), version, &[edit(a, b, piece)]).expect("open");
            prop_assert_eq!(engine.text(&uri()), Some(model.as_str()));
            // Every request at any position answers without panicking.
            for p in &probes {
                engine.hover(&uri(), *p).expect("open");
                engine.definition(&uri(), *p).expect("open");
            }
            engine.document_symbols(&uri()).expect("open");
            engine.format(&uri()).expect("open");
        }
        let incremental = engine.diagnostics(&uri()).expect("open");
        let mut fresh = Engine::new(CheckOptions::default());
        fresh.open(&uri(), model.clone(), 0);
        prop_assert_eq!(&incremental, &fresh.diagnostics(&uri()).expect("open"));
        // And the same codes as `stlc check` of that text, in its order.
        let checked = stlc::check_source(&Source::new("x", model.as_str()), &CheckOptions::default());
        let codes: Vec<String> = checked.diagnostics.iter().map(|d| d.code()).collect();
        let ours: Vec<String> = incremental
            .iter()
            .filter_map(|d| match &d.code {
                Some(NumberOrString::String(s)) => Some(s.clone()),
                _ => None,
            })
            .collect();
        prop_assert_eq!(ours, codes);
        engine.close(&uri()).expect("open");
        prop_assert!(engine.close(&uri()).is_err());
    }
}

/// Pieces that change where declarations split: `;`, comment openers and closers.
const SPLITTERS: &[&str] = &[";", "/*", "*/", "//", "\n", "spec", "let a = ", "(", "]"];

/// A byte offset of `text` on a character boundary, from a random number.
fn boundary(text: &str, pick: usize) -> usize {
    let mut at = pick % (text.len() + 1);
    while !text.is_char_boundary(at) {
        at -= 1;
    }
    at
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 128, ..ProptestConfig::default() })]

    /// `syntax::reparse` after any sequence of edits gives what a fresh parse gives: the
    /// same declarations (spans included) and the same errors.
    #[test]
    fn reparse_equals_a_fresh_parse(
        edits in proptest::collection::vec(
            (any::<usize>(), 0usize..12, 0..PIECES.len() + SPLITTERS.len()),
            1..16,
        ),
    ) {
        let mut text = warm_water();
        let mut parsed = stlc::syntax::parse(&Source::new("x", text.as_str()));
        for (pick, len, piece) in edits {
            let piece = PIECES
                .iter()
                .chain(SPLITTERS)
                .nth(piece)
                .copied()
                .unwrap_or_default();
            let start = boundary(&text, pick);
            let end = boundary(&text, start + len);
            let before = text.clone();
            text.replace_range(start..end.max(start), piece);
            let src = Source::new("x", text.as_str());
            parsed = stlc::syntax::reparse(&src, parsed, &before);
            let fresh = stlc::syntax::parse(&src);
            prop_assert_eq!(&parsed.file, &fresh.file);
            prop_assert_eq!(&parsed.errors, &fresh.errors);
        }
    }
}

#[test]
fn reparse_of_a_large_spec_after_a_keystroke_in_the_middle_equals_a_fresh_parse() {
    let mut text = String::from("period 60 s;\noutput y : degC in [0, 100];\n");
    for i in 0..2000 {
        text.push_str(&format!(
            "spec s{i} = always[0 s, 10 min] (y >= {} degC);\n",
            i % 100
        ));
    }
    let parsed = stlc::syntax::parse(&Source::new("x", text.as_str()));
    let before = text.clone();
    // `s1000` becomes `s10000`: a declaration in the middle changes, the rest move by one.
    let at = text.find("s1000 ").expect("present") + 1;
    text.insert(at, '0');
    let src = Source::new("x", text.as_str());
    let reparsed = stlc::syntax::reparse(&src, parsed, &before);
    let fresh = stlc::syntax::parse(&src);
    assert_eq!(reparsed.file, fresh.file);
    assert!(reparsed.errors.is_empty());
    assert_eq!(reparsed.file.decls.len(), 2002);
}
