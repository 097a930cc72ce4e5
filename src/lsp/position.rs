//! Positions: LSP `Position`s (line, UTF-16 code unit) ↔ byte offsets into a document's text.
//!
//! The protocol counts characters in UTF-16 code units by default, and a client may send any
//! position: a line past the end, a character past the line's end, or one inside a surrogate
//! pair. Each is clamped to the nearest valid place (the spec says a character past the end
//! of a line means its end), so no position from a client can make the server panic.

use lsp_types::{Position, Range};

use crate::span::Span;

/// The byte offsets at which lines start, for one text.
#[derive(Clone, Debug, Default)]
pub(crate) struct LineIndex {
    /// `starts[0] == 0`; one entry per line, after each `\n`.
    starts: Vec<usize>,
}

impl LineIndex {
    /// Indexes `text`.
    pub(crate) fn new(text: &str) -> Self {
        let mut starts = vec![0];
        starts.extend(text.match_indices('\n').map(|(i, _)| i + 1));
        LineIndex { starts }
    }

    /// The byte range of line `line` without its line break, clamped to the text.
    fn line_range(&self, text: &str, line: usize) -> (usize, usize) {
        let start = self.starts.get(line).copied().unwrap_or(text.len());
        let end = self
            .starts
            .get(line + 1)
            .map_or(text.len(), |next| next.saturating_sub(1));
        // A CRLF line ends before its `\r`: a position is never placed between `\r` and `\n`.
        let end = if text.get(start..end).is_some_and(|l| l.ends_with('\r')) {
            end - 1
        } else {
            end
        };
        (start, end.max(start))
    }

    /// The byte offset of `pos` in `text`, clamped to a char boundary inside the text.
    pub(crate) fn offset(&self, text: &str, pos: Position) -> usize {
        let line = usize::try_from(pos.line).unwrap_or(usize::MAX);
        if line >= self.starts.len() {
            return text.len();
        }
        let (start, end) = self.line_range(text, line);
        let Some(content) = text.get(start..end) else {
            return text.len();
        };
        let mut units = 0u32;
        for (i, c) in content.char_indices() {
            let width = u32::try_from(c.len_utf16()).unwrap_or(u32::MAX);
            // A position inside a surrogate pair rounds down to the character's start.
            if units.saturating_add(width) > pos.character {
                return start + i;
            }
            units = units.saturating_add(width);
        }
        end
    }

    /// The LSP position of byte `offset` (clamped to the text and rounded down to a char
    /// boundary).
    pub(crate) fn position(&self, text: &str, offset: usize) -> Position {
        let mut offset = offset.min(text.len());
        while !text.is_char_boundary(offset) {
            offset -= 1;
        }
        let line = self
            .starts
            .partition_point(|&s| s <= offset)
            .saturating_sub(1);
        let start = self.starts.get(line).copied().unwrap_or(0);
        let character = text
            .get(start..offset)
            .map_or(0, |l| l.chars().map(char::len_utf16).sum::<usize>());
        Position {
            line: u32::try_from(line).unwrap_or(u32::MAX),
            character: u32::try_from(character).unwrap_or(u32::MAX),
        }
    }

    /// The LSP range of a byte span.
    pub(crate) fn range(&self, text: &str, span: Span) -> Range {
        Range {
            start: self.position(text, span.start as usize),
            end: self.position(text, span.end as usize),
        }
    }

    /// The byte range of an LSP range, in order (a reversed range is swapped).
    pub(crate) fn byte_range(&self, text: &str, range: Range) -> (usize, usize) {
        let a = self.offset(text, range.start);
        let b = self.offset(text, range.end);
        (a.min(b), a.max(b))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pos(line: u32, character: u32) -> Position {
        Position { line, character }
    }

    #[test]
    fn utf16_round_trip() {
        // `°` is one UTF-16 unit and two bytes; `𝑥` is two units (a surrogate pair), 4 bytes.
        let text = "a°b\n𝑥y\r\nz";
        let idx = LineIndex::new(text);
        assert_eq!(idx.offset(text, pos(0, 2)), 3);
        assert_eq!(idx.position(text, 3), pos(0, 2));
        assert_eq!(idx.offset(text, pos(1, 2)), 9);
        assert_eq!(idx.position(text, 9), pos(1, 2));
        // Inside the surrogate pair: the character's start.
        assert_eq!(idx.offset(text, pos(1, 1)), 5);
        assert_eq!(idx.offset(text, pos(2, 0)), 12);
    }

    #[test]
    fn invalid_positions_clamp() {
        let text = "ab\r\ncd";
        let idx = LineIndex::new(text);
        // Past the end of a CRLF line: before its `\r`.
        assert_eq!(idx.offset(text, pos(0, 99)), 2);
        assert_eq!(idx.offset(text, pos(7, 0)), text.len());
        assert_eq!(idx.offset(text, pos(u32::MAX, u32::MAX)), text.len());
        assert_eq!(idx.position(text, 999), pos(1, 2));
        assert_eq!(
            idx.byte_range(text, Range::new(pos(1, 1), pos(0, 1))),
            (1, 5)
        );
    }
}
