//! Formatting: a document (or the declarations a range touches) → the edits that turn it
//! into `stlc fmt`'s output.
//!
//! The formatter needs a whole syntax tree. A document with a syntax error gets no edits; a
//! range is widened to the declarations it touches, which are formatted on their own, so a
//! syntax error elsewhere in the file does not stop it.

use lsp_types::{Position, Range, TextEdit};
use miette::Diagnostic as _;

use super::engine::Document;
use crate::cli::fmt::{format_source, with_line_endings_of};
use crate::span::Source;
use crate::syntax::Parsed;

/// The edit to `stlc fmt`'s output for the whole document: none when it is formatted, or
/// when it has a syntax error.
pub(crate) fn whole(doc: &Document, src: &Source) -> Vec<TextEdit> {
    let Ok(formatted) = format_source(src) else {
        return Vec::new();
    };
    let formatted = with_line_endings_of(&doc.text, formatted);
    if formatted == doc.text {
        return Vec::new();
    }
    // One edit replacing the whole text: the formatter's output is small, and clients
    // keep the cursor close enough (ruff's first formatter did the same).
    vec![TextEdit {
        range: Range {
            start: Position::default(),
            end: doc.lines.position(&doc.text, doc.text.len()),
        },
        new_text: formatted,
    }]
}

/// The edit formatting the declarations that the byte range `start..end` touches, from the
/// first one's keyword to the last one's `;`: none when they are formatted already, when
/// they do not parse, or when the range touches no declaration.
pub(crate) fn range(
    doc: &Document,
    src: &Source,
    parsed: &Parsed,
    (start, end): (usize, usize),
) -> Vec<TextEdit> {
    let touched = |d: &&crate::syntax::ast::Decl| {
        d.span.start as usize <= end && start <= d.span.end as usize
    };
    let mut decls = parsed.file.decls.iter().filter(touched);
    let Some(first) = decls.next() else {
        return Vec::new();
    };
    let last = decls.next_back().unwrap_or(first);
    let (a, b) = (first.span.start as usize, last.span.end as usize);
    // A syntax error between the touched declarations would be dropped by the formatter.
    let inside = |l: miette::LabeledSpan| a <= l.offset() && l.offset() <= b;
    if parsed
        .errors
        .iter()
        .any(|e| e.labels().is_some_and(|mut labels| labels.any(inside)))
    {
        return Vec::new();
    }
    let Some(piece) = doc.text.get(a..b) else {
        return Vec::new();
    };
    let Ok(formatted) = format_source(&Source::new(src.name.clone(), piece)) else {
        return Vec::new();
    };
    // The piece ends at a `;`: the formatter's final line break belongs to the text after it.
    let formatted = with_line_endings_of(&doc.text, formatted.trim_end().to_owned());
    if formatted == piece {
        return Vec::new();
    }
    vec![TextEdit {
        range: doc.lines.range(&doc.text, crate::span::Span::new(a, b)),
        new_text: formatted,
    }]
}
