//! Views of a [`Source`] for miette's renderer (source text × labels → the text miette reads):
//! the whole text with a line index, or, when a rendered line is long, a clipped snippet.
//!
//! Why clip: miette's graphical handler pads an underline with `{:width$}`, and Rust's
//! formatter panics ("Formatting argument out of range") on a width above `u16::MAX`
//! (miette 7.6.0, `src/handlers/graphical.rs:1159`, `render_single_line_highlights`), so a label
//! past column 65 535 of its line panics. It also copies and measures the whole line for every
//! report, which makes a thousand reports on a 1 MB line take seconds. A snippet keeps a
//! window of [`CLIP_CONTEXT_CHARS`] around each label end, marks the cut with [`CLIP_MARKER`],
//! maps the labels into it, and still reports the true line and column in the header.
//!
//! The same snippet shows control characters (an escape byte, a lone carriage return) as
//! their Unicode control pictures (`␛`, `␍`): printed raw, a hostile or corrupted file could
//! move the cursor, clear the screen or recolour the terminal of whoever reads the report.

use std::ops::Range;
use std::sync::Arc;

use miette::{LabeledSpan, MietteError, MietteSpanContents, SourceCode, SourceSpan, SpanContents};

use crate::span::Source;

/// Lines of at most this many bytes are shown whole, as miette shows them; longer ones are
/// clipped. Far below the `u16::MAX` columns where miette panics, and wide enough that every
/// hand-written line keeps its full text.
pub(super) const LONG_LINE_BYTES: usize = 256;

/// Characters kept on each side of a label's start and end on a clipped line: the label and
/// about one terminal line of text around it.
pub(super) const CLIP_CONTEXT_CHARS: usize = 40;

/// What stands for the text cut out of a clipped line.
pub(super) const CLIP_MARKER: &str = "…";

/// Lines shown before and after a label: miette's default (`GraphicalReportHandler::
/// context_lines`), which every handler of this crate keeps.
const CONTEXT_LINES: usize = 1;

/// Whether byte `b` of a line is shown as a control picture: the C0 controls and DEL, but not
/// the tab (miette expands it) nor a carriage return ending the line (a CRLF file).
fn is_shown_as_picture(line: &[u8], at: usize) -> bool {
    match line.get(at) {
        Some(b'\t') => false,
        Some(b'\r') => at + 1 != line.len(),
        Some(&b) => b < 0x20 || b == 0x7f,
        None => false,
    }
}

/// The control picture of control byte `b` (U+2400 to U+241F, U+2421 for DEL).
fn control_picture(b: u8) -> char {
    if b == 0x7f {
        '\u{2421}'
    } else {
        char::from_u32(0x2400 + u32::from(b)).unwrap_or(char::REPLACEMENT_CHARACTER)
    }
}

/// Bytes per checkpoint of the character count (see [`LineIndex::chars_before`]).
const CHAR_CHECKPOINT_BYTES: usize = 4096;

/// Line starts of a text and checkpoints of its character count, so that offset → line and
/// column costs `O(log lines + CHAR_CHECKPOINT_BYTES)`, not a scan from the line start (which
/// made `--format json` quadratic on a long line with many diagnostics).
pub(crate) struct LineIndex {
    starts: Vec<usize>,
    /// `chars[i]`: characters in `text[..i * CHAR_CHECKPOINT_BYTES]`.
    chars: Vec<usize>,
    len: usize,
}

/// Whether `b` starts a UTF-8 character (is not a continuation byte).
fn starts_char(b: u8) -> bool {
    (b as i8) >= -0x40
}

impl LineIndex {
    /// The index of `text`'s lines (one pass).
    pub(crate) fn new(text: &str) -> Self {
        let starts = std::iter::once(0)
            .chain(
                text.bytes()
                    .enumerate()
                    .filter(|(_, b)| *b == b'\n')
                    .map(|(i, _)| i + 1),
            )
            .collect();
        let mut chars = Vec::with_capacity(text.len() / CHAR_CHECKPOINT_BYTES + 1);
        let mut count = 0;
        chars.push(0);
        for chunk in text.as_bytes().chunks(CHAR_CHECKPOINT_BYTES) {
            count += chunk.iter().filter(|b| starts_char(**b)).count();
            chars.push(count);
        }
        LineIndex {
            starts,
            chars,
            len: text.len(),
        }
    }

    /// The 0-based line holding byte `offset`.
    pub(super) fn line_of(&self, offset: usize) -> usize {
        self.starts
            .partition_point(|&s| s <= offset)
            .saturating_sub(1)
    }

    /// 1-based line of `offset` (a binary search).
    pub(crate) fn line(&self, offset: usize) -> usize {
        self.line_of(offset) + 1
    }

    /// First byte of 0-based `line`.
    pub(super) fn line_start(&self, line: usize) -> usize {
        self.starts.get(line).copied().unwrap_or(self.len)
    }

    /// One past the last byte of 0-based `line`, its `\n` excluded.
    fn line_end(&self, line: usize) -> usize {
        self.starts
            .get(line + 1)
            .map_or(self.len, |next| next.saturating_sub(1))
    }

    /// Index of the last line that has text: the empty "line" after a final `\n` is not one
    /// (miette does not show it either).
    fn last_line(&self) -> usize {
        let last = self.starts.len().saturating_sub(1);
        if last > 0 && self.line_start(last) == self.len {
            last - 1
        } else {
            last
        }
    }

    /// Characters in `text[..offset]`.
    fn chars_before(&self, text: &str, offset: usize) -> usize {
        let offset = offset.min(text.len());
        let chunk = offset / CHAR_CHECKPOINT_BYTES;
        let base = self.chars.get(chunk).copied().unwrap_or(0);
        let tail = text
            .as_bytes()
            .get(chunk * CHAR_CHECKPOINT_BYTES..offset)
            .map_or(0, |b| b.iter().filter(|b| starts_char(**b)).count());
        base + tail
    }

    /// 1-based line and character column of `offset`.
    pub(super) fn line_col(&self, text: &str, offset: usize) -> (usize, usize) {
        let line = self.line_of(offset);
        let start = self.line_start(line);
        let column = self.chars_before(text, offset) - self.chars_before(text, start);
        (line + 1, column + 1)
    }
}

/// A source with its line index, so that reading the lines around a span costs time
/// proportional to those lines, not to the offset (miette's `str` source scans from the
/// start of the text, which makes many diagnostics in a big file quadratic).
#[derive(Clone)]
pub(super) struct IndexedSource {
    pub(super) src: Source,
    pub(super) lines: Arc<LineIndex>,
}

impl IndexedSource {
    pub(super) fn new(src: &Source) -> Self {
        IndexedSource {
            src: src.clone(),
            lines: Arc::new(LineIndex::new(&src.text)),
        }
    }
}

impl SourceCode for IndexedSource {
    fn read_span<'a>(
        &'a self,
        span: &SourceSpan,
        context_lines_before: usize,
        context_lines_after: usize,
    ) -> Result<Box<dyn SpanContents<'a> + 'a>, MietteError> {
        let text: &str = &self.src.text;
        let first = self
            .lines
            .line_of(span.offset())
            .saturating_sub(context_lines_before);
        let last = self
            .lines
            .line_of(span.offset() + span.len().saturating_sub(1))
            + context_lines_after;
        let lo = self.lines.line_start(first);
        let hi = self.lines.line_start(last + 1);
        let window = text.get(lo..hi).ok_or(MietteError::OutOfBounds)?;
        let local = SourceSpan::new(span.offset().saturating_sub(lo).into(), span.len());
        let inner = window.read_span(&local, context_lines_before, context_lines_after)?;
        let found = *inner.span();
        Ok(Box::new(MietteSpanContents::new_named(
            self.src.name.to_string(),
            inner.data(),
            SourceSpan::new((found.offset() + lo).into(), found.len()),
            inner.line() + first,
            inner.column(),
            inner.line_count() + first,
        )))
    }
}

/// A kept piece of the original text: original bytes `orig` sit at `synth` in the snippet.
#[derive(Clone, Debug)]
struct Piece {
    orig: Range<usize>,
    synth: usize,
}

/// A line of the snippet: where it starts in the snippet, its 0-based line in the original,
/// and the original offset of its first byte.
#[derive(Clone, Debug)]
struct SnippetLine {
    synth: usize,
    line: usize,
    orig_start: usize,
}

/// Lines around the labels of one diagnostic, long lines clipped to windows around the labels'
/// ends: miette reads this instead of the whole text, and the labels are mapped into it with
/// [`Snippet::map_label`]. Consecutive lines form groups; a span read never crosses a group.
#[derive(Clone, Debug)]
pub(super) struct Snippet {
    name: Arc<str>,
    text: String,
    pieces: Vec<Piece>,
    /// Per group, its lines (in order).
    groups: Vec<Vec<SnippetLine>>,
}

/// The byte `n` characters before `p` in `text`, not before `floor`.
fn back_chars(text: &str, p: usize, floor: usize, n: usize) -> usize {
    text.get(floor..p)
        .and_then(|s| s.char_indices().rev().nth(n.saturating_sub(1)))
        .map_or(floor, |(i, _)| floor + i)
}

/// The byte `n` characters after `p` in `text`, not after `ceil`.
fn forward_chars(text: &str, p: usize, ceil: usize, n: usize) -> usize {
    text.get(p..ceil)
        .and_then(|s| s.char_indices().nth(n))
        .map_or(ceil, |(i, _)| p + i)
}

/// The largest char boundary of `text` at or below `p`.
fn floor_boundary(text: &str, p: usize) -> usize {
    let mut p = p.min(text.len());
    while !text.is_char_boundary(p) {
        p -= 1;
    }
    p
}

impl Snippet {
    /// The snippet for `labels` of `src`, or `None` when every line miette would show is at
    /// most [`LONG_LINE_BYTES`] long and free of control characters (then the whole text is
    /// read, as before).
    pub(super) fn clip(src: &IndexedSource, labels: &[LabeledSpan]) -> Option<Snippet> {
        let text: &str = &src.src.text;
        let index = &src.lines;
        let points: Vec<usize> = labels
            .iter()
            .flat_map(|l| {
                let start = floor_boundary(text, l.offset());
                let end = floor_boundary(text, l.offset().saturating_add(l.len())).max(start);
                [start, end]
            })
            .collect();
        // Line ranges to show: each label's lines with context, merged into groups.
        let mut ranges: Vec<(usize, usize)> = labels
            .iter()
            .map(|l| {
                let start = l.offset().min(text.len());
                let last = l
                    .offset()
                    .saturating_add(l.len().saturating_sub(1))
                    .max(start);
                let first = index.line_of(start);
                (
                    first.saturating_sub(CONTEXT_LINES),
                    // A label at the very end may sit on the empty line after a final `\n`.
                    (index.line_of(last) + CONTEXT_LINES)
                        .min(index.last_line().max(index.line_of(last))),
                )
            })
            .collect();
        ranges.sort_unstable();
        let mut groups: Vec<(usize, usize)> = Vec::new();
        for (a, b) in ranges {
            match groups.last_mut() {
                Some(g) if a <= g.1 + 1 => g.1 = g.1.max(b),
                _ => groups.push((a, b)),
            }
        }
        let needs_snippet = groups.iter().any(|&(a, b)| {
            (a..=b).any(|l| {
                let (start, end) = (index.line_start(l), index.line_end(l));
                let line = text.as_bytes().get(start..end).unwrap_or_default();
                end - start > LONG_LINE_BYTES
                    || (0..line.len()).any(|at| is_shown_as_picture(line, at))
            })
        });
        if !needs_snippet {
            return None;
        }
        let mut snippet = Snippet {
            name: src.src.name.clone(),
            text: String::new(),
            pieces: Vec::new(),
            groups: Vec::new(),
        };
        let mut sorted = points;
        sorted.sort_unstable();
        sorted.dedup();
        for (a, b) in groups {
            let mut lines = Vec::new();
            for line in a..=b {
                let (start, end) = (index.line_start(line), index.line_end(line));
                lines.push(SnippetLine {
                    synth: snippet.text.len(),
                    line,
                    orig_start: start,
                });
                let lo = sorted.partition_point(|&p| p < start);
                let hi = sorted.partition_point(|&p| p <= end);
                snippet.push_line(text, start, end, sorted.get(lo..hi).unwrap_or_default());
            }
            snippet.groups.push(lines);
        }
        Some(snippet)
    }

    /// Appends line `text[start..end]` (clipped around `points` if long) and a `\n`.
    fn push_line(&mut self, text: &str, start: usize, end: usize, points: &[usize]) {
        let windows: Vec<(usize, usize)> = if end - start <= LONG_LINE_BYTES {
            vec![(start, end)]
        } else if points.is_empty() {
            // A context line: its beginning.
            vec![(
                start,
                forward_chars(text, start, end, 2 * CLIP_CONTEXT_CHARS),
            )]
        } else {
            let mut merged: Vec<(usize, usize)> = Vec::new();
            for &p in points {
                let w = (
                    back_chars(text, p, start, CLIP_CONTEXT_CHARS),
                    forward_chars(text, p, end, CLIP_CONTEXT_CHARS),
                );
                match merged.last_mut() {
                    // Joining costs less than a marker when the gap is small.
                    Some(m) if w.0 <= m.1 + CLIP_MARKER.len() => m.1 = m.1.max(w.1),
                    _ => merged.push(w),
                }
            }
            merged
        };
        let mut at = start;
        let line = text.as_bytes().get(start..end).unwrap_or_default();
        for (a, b) in windows {
            if a > at {
                self.text.push_str(CLIP_MARKER);
            }
            // A control byte splits the window: its picture takes its place between two
            // pieces, and a label on it maps onto the picture.
            let mut from = a;
            for p in a..b {
                if is_shown_as_picture(line, p - start) {
                    self.push_piece(text, from, p);
                    let byte = line.get(p - start).copied().unwrap_or_default();
                    self.text.push(control_picture(byte));
                    from = p + 1;
                }
            }
            self.push_piece(text, from, b);
            at = b;
        }
        if at < end {
            self.text.push_str(CLIP_MARKER);
        }
        self.text.push('\n');
    }

    /// Appends original bytes `text[a..b]` as one piece.
    fn push_piece(&mut self, text: &str, a: usize, b: usize) {
        self.pieces.push(Piece {
            orig: a..b,
            synth: self.text.len(),
        });
        self.text.push_str(text.get(a..b).unwrap_or_default());
    }

    /// The snippet offset of original offset `p` (a label end: always inside a piece).
    fn map(&self, p: usize) -> usize {
        let i = self.pieces.partition_point(|piece| piece.orig.start <= p);
        self.pieces.get(i.saturating_sub(1)).map_or(0, |piece| {
            piece.synth + p.saturating_sub(piece.orig.start).min(piece.orig.len())
        })
    }

    /// `label` in snippet offsets.
    pub(super) fn map_label(&self, label: &LabeledSpan) -> LabeledSpan {
        let start = self.map(label.offset());
        let end = self
            .map(label.offset().saturating_add(label.len()))
            .max(start);
        let span = SourceSpan::new(start.into(), end - start);
        let text = label.label().map(str::to_owned);
        if label.primary() {
            LabeledSpan::new_primary_with_span(text, span)
        } else {
            LabeledSpan::new_with_span(text, span)
        }
    }

    /// The original offset of snippet offset `p` (inside a piece, or the nearest piece start).
    fn unmap(&self, p: usize) -> usize {
        let i = self.pieces.partition_point(|piece| piece.synth <= p);
        self.pieces.get(i.saturating_sub(1)).map_or(0, |piece| {
            piece.orig.start + (p - piece.synth).min(piece.orig.len())
        })
    }
}

impl SourceCode for Snippet {
    fn read_span<'a>(
        &'a self,
        span: &SourceSpan,
        context_lines_before: usize,
        context_lines_after: usize,
    ) -> Result<Box<dyn SpanContents<'a> + 'a>, MietteError> {
        let start = span.offset();
        let last = start + span.len().saturating_sub(1);
        let group = self
            .groups
            .iter()
            .find(|g| {
                g.first().is_some_and(|l| l.synth <= start)
                    && g.last().is_some_and(|l| start <= self.line_end(l))
            })
            .ok_or(MietteError::OutOfBounds)?;
        let line_at = |p: usize| group.partition_point(|l| l.synth <= p).saturating_sub(1);
        let (i, j) = (line_at(start), line_at(last.max(start)));
        // A span that leaves its group (two far labels merged by miette) is read per label.
        if group.last().is_some_and(|l| last > self.line_end(l)) {
            return Err(MietteError::OutOfBounds);
        }
        let first = group
            .get(i.saturating_sub(context_lines_before))
            .ok_or(MietteError::OutOfBounds)?;
        let end_line = group
            .get((j + context_lines_after).min(group.len() - 1))
            .ok_or(MietteError::OutOfBounds)?;
        let line = group.get(i).ok_or(MietteError::OutOfBounds)?;
        // miette's convention: without context lines the data starts at the span and the
        // column is the span's (the header's `file:line:col`); with them, at the line start.
        let (lo, column) = if context_lines_before == 0 {
            (start, self.unmap(start).saturating_sub(line.orig_start))
        } else {
            (first.synth, 0)
        };
        let hi = self.line_end(end_line) + 1;
        let data = self.text.get(lo..hi).ok_or(MietteError::OutOfBounds)?;
        let first_line = if context_lines_before == 0 {
            line.line
        } else {
            first.line
        };
        Ok(Box::new(MietteSpanContents::new_named(
            self.name.to_string(),
            data.as_bytes(),
            SourceSpan::new(lo.into(), hi - lo),
            first_line,
            column,
            end_line.line - first_line + 1,
        )))
    }
}

impl Snippet {
    /// The snippet offset of the `\n` ending `line`.
    fn line_end(&self, line: &SnippetLine) -> usize {
        self.text
            .get(line.synth..)
            .and_then(|s| s.find('\n'))
            .map_or(self.text.len(), |i| line.synth + i)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_col_is_one_based_in_characters() {
        let text = "ab\n°cd\n";
        let idx = LineIndex::new(text);
        assert_eq!(idx.line_col(text, 0), (1, 1));
        assert_eq!(idx.line_col(text, 3), (2, 1));
        assert_eq!(idx.line_col(text, 5), (2, 2));
    }

    #[test]
    fn line_col_counts_characters_across_checkpoints() {
        let text = format!("x\n{}é{}", "a".repeat(5000), "b".repeat(9000));
        let idx = LineIndex::new(&text);
        let b = text.find('b').unwrap_or_default();
        assert_eq!(idx.line_col(&text, b), (2, 5002));
        assert_eq!(idx.line_col(&text, text.len()), (2, 14002));
    }

    #[test]
    fn a_long_line_is_clipped_around_the_label() {
        let text = format!("{}HERE{}\nnext\n", "a".repeat(100_000), "b".repeat(100_000));
        let src = IndexedSource::new(&Source::new("t.stl", text));
        let label = LabeledSpan::new_primary_with_span(
            Some("x".into()),
            SourceSpan::new(100_000.into(), 4),
        );
        let snippet = Snippet::clip(&src, std::slice::from_ref(&label));
        let Some(snippet) = snippet else {
            panic!("a 200 KB line is long");
        };
        let expected = format!(
            "{m}{}HERE{}{m}\nnext\n",
            "a".repeat(CLIP_CONTEXT_CHARS),
            "b".repeat(CLIP_CONTEXT_CHARS),
            m = CLIP_MARKER
        );
        assert_eq!(snippet.text, expected);
        let mapped = snippet.map_label(&label);
        assert_eq!(
            snippet.text.get(mapped.offset()..mapped.offset() + 4),
            Some("HERE")
        );
        let header = snippet.read_span(mapped.inner(), 0, 0);
        let Ok(header) = header else {
            panic!("the label's own span reads");
        };
        assert_eq!((header.line(), header.column()), (0, 100_000));
    }

    #[test]
    fn control_characters_are_shown_as_pictures_and_labels_follow() {
        let text = "let a = 1;\n// \x1b[2J\rb\x07 x\r\nzz\x1bq\n".to_owned();
        let src = IndexedSource::new(&Source::new("t.stl", text.clone()));
        let at = text.find('q').unwrap_or_default();
        let label = LabeledSpan::new_primary_with_span(None, SourceSpan::new(at.into(), 1));
        let Some(snippet) = Snippet::clip(&src, std::slice::from_ref(&label)) else {
            panic!("a line with an escape byte needs a snippet");
        };
        assert_eq!(
            snippet.text,
            "// \u{241b}[2J\u{240d}b\u{2407} x\r\nzz\u{241b}q\n"
        );
        let mapped = snippet.map_label(&label);
        assert_eq!(
            snippet.text.get(mapped.offset()..mapped.offset() + 1),
            Some("q")
        );
        // A label on the control byte itself covers its picture.
        let esc = text.rfind('\x1b').unwrap_or_default();
        let on_esc = LabeledSpan::new_primary_with_span(None, SourceSpan::new(esc.into(), 1));
        let Some(snippet) = Snippet::clip(&src, std::slice::from_ref(&on_esc)) else {
            panic!("a snippet");
        };
        let mapped = snippet.map_label(&on_esc);
        assert_eq!(
            snippet
                .text
                .get(mapped.offset()..mapped.offset() + mapped.len()),
            Some("\u{241b}")
        );
    }

    #[test]
    fn short_lines_are_not_clipped() {
        let src = IndexedSource::new(&Source::new("t.stl", "a\nbb\nccc\n".to_owned()));
        let label = LabeledSpan::new_with_span(None, SourceSpan::new(2.into(), 2));
        assert!(Snippet::clip(&src, &[label]).is_none());
    }
}
