//! Helpers shared by the language-server tests.

use std::str::FromStr;

use lsp_types::{Position, Range, TextDocumentContentChangeEvent, Uri};

/// The URI every test opens its document at.
pub fn uri() -> Uri {
    Uri::from_str("file:///work/spec.stl").expect("a valid URI")
}

/// A position.
pub fn pos(line: u32, character: u32) -> Position {
    Position { line, character }
}

/// An incremental change replacing `start..end` with `text`.
pub fn edit(start: Position, end: Position, text: &str) -> TextDocumentContentChangeEvent {
    TextDocumentContentChangeEvent {
        range: Some(Range { start, end }),
        range_length: None,
        text: text.to_owned(),
    }
}

/// The position of `needle`'s first occurrence (plus `shift` UTF-16 units), counted
/// independently of the server: a second implementation of the UTF-16 conversion.
pub fn find(text: &str, needle: &str, shift: u32) -> Position {
    let at = text.find(needle).expect("the needle is in the text");
    let before = &text[..at];
    let line = before.matches('\n').count();
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let character: usize = text[line_start..at].chars().map(char::len_utf16).sum();
    pos(line as u32, character as u32 + shift)
}

/// The warm-water spec of the paper, as shipped.
pub fn warm_water() -> String {
    std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/specs/warm_water.stl"))
        .expect("specs/warm_water.stl is readable")
}

/// A JSON value pretty-printed for a snapshot.
pub fn json(value: &impl serde::Serialize) -> String {
    serde_json::to_string_pretty(value).expect("responses serialise")
}
