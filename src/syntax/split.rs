//! A byte-level pre-scan of the source (text → declaration chunks and comments).
//!
//! It finds the top-level `;` that end declarations (outside comments), so that each
//! declaration is parsed on its own and one error does not hide the others; it measures
//! bracket nesting, so that absurdly deep input is rejected before the recursive parser
//! sees it; and it records comments, which the formatter re-attaches.

use super::error::{SyntaxError, TooDeeplyNested, UnterminatedComment};
use crate::span::Span;

/// Deepest `(`/`[` nesting accepted in one declaration. Hand-written specs stay far below;
/// the limit keeps the recursive parser, checker and printer within a small stack.
pub(crate) const MAX_NESTING: usize = 64;

/// One declaration's text: from just after the previous `;` to its own `;` (inclusive).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Chunk {
    /// The bytes of the chunk.
    pub span: Span,
    /// Whether anything but whitespace and comments is in it.
    pub has_code: bool,
    /// Whether it nests deeper than [`MAX_NESTING`] (then it is not parsed).
    pub too_deep: bool,
}

/// A comment and where it is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Comment {
    /// The comment including `//` or `/* */`.
    pub span: Span,
}

/// The result of the pre-scan.
#[derive(Debug, Default)]
pub(crate) struct Split {
    /// Declaration chunks in order.
    pub chunks: Vec<Chunk>,
    /// All comments in order.
    pub comments: Vec<Comment>,
    /// Unterminated comments and nesting errors.
    pub errors: Vec<SyntaxError>,
}

/// Splits `text` into declaration chunks.
pub(crate) fn split(text: &str) -> Split {
    let bytes = text.as_bytes();
    let mut out = Split::default();
    let mut start = 0usize;
    let mut i = 0usize;
    let mut depth = 0usize;
    let mut has_code = false;
    let mut too_deep = false;
    // An unterminated block comment runs to the end of the file; the last chunk stops
    // before it, so the parser does not report the same problem again.
    let mut code_end = bytes.len();
    while let Some(&b) = bytes.get(i) {
        match b {
            b'/' if bytes.get(i + 1) == Some(&b'/') => {
                let end = memchr_newline(bytes, i);
                out.comments.push(Comment {
                    span: Span::new(i, end),
                });
                i = end;
                continue;
            }
            b'/' if bytes.get(i + 1) == Some(&b'*') => {
                match find_block_end(bytes, i + 2) {
                    Some(end) => {
                        out.comments.push(Comment {
                            span: Span::new(i, end),
                        });
                        i = end;
                    }
                    None => {
                        out.errors.push(
                            UnterminatedComment {
                                at: Span::new(i, i + 2),
                            }
                            .into(),
                        );
                        out.comments.push(Comment {
                            span: Span::new(i, bytes.len()),
                        });
                        code_end = i;
                        i = bytes.len();
                    }
                }
                continue;
            }
            b'(' | b'[' => {
                has_code = true;
                depth += 1;
                if depth > MAX_NESTING && !too_deep {
                    too_deep = true;
                    out.errors.push(
                        TooDeeplyNested {
                            limit: MAX_NESTING,
                            at: Span::new(i, i + 1),
                        }
                        .into(),
                    );
                }
            }
            b')' | b']' => {
                has_code = true;
                depth = depth.saturating_sub(1);
            }
            b';' => {
                out.chunks.push(Chunk {
                    span: Span::new(start, i + 1),
                    has_code: true,
                    too_deep,
                });
                start = i + 1;
                depth = 0;
                has_code = false;
                too_deep = false;
            }
            b' ' | b'\t' | b'\r' | b'\n' => {}
            _ => has_code = true,
        }
        i += 1;
    }
    if start < code_end {
        out.chunks.push(Chunk {
            span: Span::new(start, code_end),
            has_code,
            too_deep,
        });
    }
    out
}

/// Offset of the next `\n` at or after `from`, or the end.
fn memchr_newline(bytes: &[u8], from: usize) -> usize {
    bytes
        .get(from..)
        .and_then(|rest| rest.iter().position(|&b| b == b'\n'))
        .map_or(bytes.len(), |p| from + p)
}

/// Offset just past the `*/` closing a block comment whose body starts at `from`.
fn find_block_end(bytes: &[u8], from: usize) -> Option<usize> {
    let rest = bytes.get(from..)?;
    rest.windows(2)
        .position(|w| w == b"*/")
        .map(|p| from + p + 2)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splits_at_top_level_semicolons_only() {
        let s = split("period 60 s; // a; b\n/* ; */ let a = true;  ");
        assert_eq!(s.chunks.len(), 3);
        assert_eq!(s.comments.len(), 2);
        assert!(!s.chunks.get(2).is_some_and(|c| c.has_code));
    }

    #[test]
    fn flags_deep_nesting_once() {
        let text = format!("spec a = {}x{};", "(".repeat(100), ")".repeat(100));
        let s = split(&text);
        assert_eq!(s.errors.len(), 1);
        assert!(s.chunks.first().is_some_and(|c| c.too_deep));
    }
}
