//! The `syntax` pass: source text → [`ast::File`] with spans, plus every syntax error.
//!
//! The file is split at top-level `;`; runs of declarations are parsed in one pest call with
//! the grammar's fast rules, and a run that fails is parsed declaration by declaration with
//! the diagnostic rules (`grammar/stl.pest`), so all errors of a file are reported and the
//! valid declarations still reach `check`.

pub mod ast;
mod build;
pub mod error;
mod grammar;
mod pest_error;
pub mod print;
mod reparse;
pub(crate) mod split;

pub use error::{SyntaxError, TimeLiteralError};
pub use reparse::reparse;

use crate::span::{Source, Span};

/// The longest name or unit symbol, in bytes. Names are echoed in messages and help lines;
/// a longer one is a generated or corrupted file, refused before it fills a terminal.
pub const MAX_NAME_BYTES: usize = 256;

/// The reserved words of the spec language: none of them can name a declaration (the
/// grammar's keyword rules and the parser's name check agree on this list).
pub const KEYWORDS: [&str; 25] = [
    "period",
    "input",
    "output",
    "state",
    "disturbance",
    "param",
    "const",
    "let",
    "spec",
    "in",
    "always",
    "eventually",
    "until",
    "release",
    "historically",
    "once",
    "since",
    "end",
    "true",
    "false",
    "not",
    "and",
    "or",
    "implies",
    "iff",
];

/// A parsed file: the declarations that parsed, and the errors of those that did not.
#[derive(Debug, Default)]
pub struct Parsed {
    /// The declarations that parsed, in source order.
    pub file: ast::File,
    /// Syntax errors, in source order.
    pub errors: Vec<SyntaxError>,
    /// The comments (the formatter re-attaches them).
    pub(crate) comments: Vec<split::Comment>,
    /// What each chunk of the split parsed to, in order ([`reparse`] reuses them).
    pub(crate) chunks: Vec<ChunkParse>,
}

/// What one chunk of the split (one declaration's text) parsed to.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ChunkParse {
    /// The chunk's bytes.
    pub(crate) span: Span,
    /// The index of its declaration in [`Parsed::file`], when it parsed to exactly one
    /// without errors.
    pub(crate) decl: Option<u32>,
}

/// The [`ChunkParse`] of each parsable chunk, from the declarations (in order) and the errors
/// (sorted by position) they produced.
fn chunk_parses(
    chunks: &[split::Chunk],
    decls: &[ast::Decl],
    errors: &[SyntaxError],
) -> Vec<ChunkParse> {
    let error_starts: Vec<u32> = errors.iter().map(error_start).collect();
    let mut next_decl = 0usize;
    chunks
        .iter()
        .filter(|c| c.has_code && !c.too_deep)
        .map(|c| {
            let inside = |start: u32| c.span.start <= start && start < c.span.end;
            let first = next_decl;
            while decls.get(next_decl).is_some_and(|d| inside(d.span.start)) {
                next_decl += 1;
            }
            let errors_from = error_starts.partition_point(|&e| e < c.span.start);
            let has_error = error_starts.get(errors_from).is_some_and(|&e| inside(e));
            let decl = (next_decl == first + 1 && !has_error)
                .then(|| u32::try_from(first).ok())
                .flatten();
            ChunkParse { span: c.span, decl }
        })
        .collect()
}

/// Source bytes parsed per call of the fast rules: enough that pest's set-up per call is
/// amortised, few enough that its token queue (some 25 bytes per source byte) stays small
/// and short-lived.
const RUN_BYTES: usize = 16 * 1024;

/// Parses a source file, recovering at declaration boundaries.
///
/// Runs of whole declarations are parsed in one pest call each; a run with a syntax error
/// is parsed again declaration by declaration, so that every error is reported and the
/// valid declarations around it are kept.
pub fn parse(src: &Source) -> Parsed {
    let text: &str = &src.text;
    if u32::try_from(text.len()).is_err() {
        return Parsed {
            file: ast::File { decls: Vec::new() },
            errors: vec![error::FileTooLarge { bytes: text.len() }.into()],
            comments: Vec::new(),
            chunks: Vec::new(),
        };
    }
    let split = split::split(text);
    let mut errors = split.errors;
    let mut decls = Vec::with_capacity(split.chunks.len());
    let mut comments = split.comments.iter().peekable();
    let parsed = |c: &split::Chunk| c.has_code && !c.too_deep;
    let mut rest = split.chunks.as_slice();
    while let Some((first, _)) = rest.split_first() {
        if !parsed(first) {
            rest = rest.get(1..).unwrap_or_default();
            continue;
        }
        // INVARIANT: chunks are contiguous (each starts where the previous one ends).
        let start = first.span.start as usize;
        let len = rest
            .iter()
            .take_while(|c| parsed(c))
            .enumerate()
            .take_while(|&(k, c)| k == 0 || (c.span.end as usize) - start <= RUN_BYTES)
            .count();
        let (run, after) = rest.split_at(len);
        rest = after;
        let end = run.last().map_or(start, |c| c.span.end as usize);
        let Some(run_text) = blank_comments(text, start, end, &mut comments) else {
            continue;
        };
        if build::parse_run(&run_text, start, &mut decls, &mut errors).is_ok() {
            continue;
        }
        for chunk in run {
            let (a, b) = (chunk.span.start as usize, chunk.span.end as usize);
            let Some(chunk_text) = run_text.get(a - start..b - start) else {
                continue;
            };
            match build::parse_decl(chunk_text, a, text.len()) {
                Ok(Some(decl)) => decls.push(decl),
                Ok(None) => {}
                Err(e) => errors.push(e),
            }
        }
    }
    errors.sort_by_key(error_start);
    let chunks = chunk_parses(&split.chunks, &decls, &errors);
    Parsed {
        file: ast::File { decls },
        errors,
        comments: split.comments,
        chunks,
    }
}

/// `text[start..end]` with the comments in it replaced by spaces of the same length (so
/// offsets stay valid); `comments` is advanced past them.
fn blank_comments<'t>(
    text: &'t str,
    start: usize,
    end: usize,
    comments: &mut std::iter::Peekable<std::slice::Iter<'_, split::Comment>>,
) -> Option<std::borrow::Cow<'t, str>> {
    let run = text.get(start..end)?;
    while comments
        .next_if(|c| (c.span.end as usize) <= start)
        .is_some()
    {}
    let mut blanked: Option<Vec<u8>> = None;
    while let Some(c) = comments.next_if(|c| (c.span.start as usize) < end) {
        let buf = blanked.get_or_insert_with(|| run.as_bytes().to_vec());
        let (a, b) = (
            (c.span.start as usize).saturating_sub(start),
            (c.span.end as usize).min(end).saturating_sub(start),
        );
        if let Some(bytes) = buf.get_mut(a..b) {
            bytes.fill(b' ');
        }
    }
    // Comments start and end at character boundaries, so the blanked text is UTF-8.
    Some(match blanked.map(String::from_utf8) {
        Some(Ok(owned)) => std::borrow::Cow::Owned(owned),
        None | Some(Err(_)) => std::borrow::Cow::Borrowed(run),
    })
}

fn error_start(e: &SyntaxError) -> u32 {
    use miette::Diagnostic;
    e.labels()
        .and_then(|mut l| l.next())
        .map_or(0, |l| u32::try_from(l.offset()).unwrap_or(u32::MAX))
}

/// Decodes file bytes as UTF-8. Invalid sequences are replaced by U+FFFD (so that the rest
/// of the file can still be checked) and reported at the first one.
pub fn decode(name: &str, bytes: Vec<u8>) -> (Source, Option<SyntaxError>) {
    match String::from_utf8(bytes) {
        Ok(text) => (Source::new(name, text), None),
        Err(e) => {
            let valid = e.utf8_error().valid_up_to();
            let text = String::from_utf8_lossy(e.as_bytes()).into_owned();
            let width = '\u{FFFD}'.len_utf8();
            let err = error::InvalidUtf8 {
                at: Span::new(valid, valid + width),
            };
            (Source::new(name, text), Some(err.into()))
        }
    }
}

/// Parses a time such as `1200 s`, `20 min` or `1.5h` into seconds (also a clap value
/// parser, for `--end` and `--duration`).
pub fn parse_time_literal(text: &str) -> Result<f64, TimeLiteralError> {
    let trimmed = text.trim();
    let (value, unit) = build::parse_literal(trimmed)
        .ok_or_else(|| TimeLiteralError::Syntax(trimmed.to_owned()))?;
    let unit = unit.ok_or_else(|| TimeLiteralError::NoUnit(trimmed.to_owned()))?;
    let known = crate::units::lookup(unit)
        .filter(|u| u.dim == crate::units::Dim::TIME)
        .ok_or_else(|| TimeLiteralError::NotTime(unit.to_owned()))?;
    let seconds = value * known.factor;
    if seconds.is_finite() && seconds >= 0.0 {
        Ok(seconds)
    } else {
        Err(TimeLiteralError::OutOfRange(trimmed.to_owned()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_literals() {
        assert_eq!(parse_time_literal("1200 s"), Ok(1200.0));
        assert_eq!(parse_time_literal("20min"), Ok(1200.0));
        assert_eq!(parse_time_literal("1.5 h"), Ok(5400.0));
        assert_eq!(parse_time_literal("250 ms"), Ok(0.25));
        assert!(matches!(
            parse_time_literal("12"),
            Err(TimeLiteralError::NoUnit(_))
        ));
        assert!(matches!(
            parse_time_literal("3 kW"),
            Err(TimeLiteralError::NotTime(_))
        ));
        assert!(matches!(
            parse_time_literal("1e999 s"),
            Err(TimeLiteralError::OutOfRange(_))
        ));
    }
}
