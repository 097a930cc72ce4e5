//! Diagnostics of the front end: a list of miette diagnostics (errors and warnings) of one
//! source file, sorted by position, and their renderings (graphical, plain, JSON).
//!
//! Diagnostics carry spans only; the [`Source`] is attached when they are rendered (miette's
//! delayed source code), so no pass keeps a copy of the text.

use std::borrow::Borrow;
use std::fmt;
use std::sync::Arc;

use miette::{Diagnostic, GraphicalReportHandler, GraphicalTheme, LabeledSpan, SourceCode};
use serde::Serialize;

use crate::span::{Source, Span};

/// Width of plain renderings (snapshots, `render_plain`).
const PLAIN_WIDTH: usize = 80;

/// Most diagnostics rendered per file; a file with more (a binary file, a generated file
/// gone wrong) gets a note with the count instead of megabytes of reports.
pub const MAX_RENDERED: usize = 1000;

/// Whether a diagnostic stops the spec from being used.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Severity {
    /// The spec is invalid.
    Error,
    /// The spec is valid but probably not what was meant (a lint).
    Warning,
}

/// One diagnostic with its severity.
#[derive(Clone)]
pub struct Diag {
    /// Error or warning (a warning may be promoted by `--deny-warnings`).
    pub severity: Severity,
    inner: Arc<dyn Diagnostic + Send + Sync>,
    key: (u32, u32),
}

impl fmt::Debug for Diag {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Diag")
            .field("severity", &self.severity)
            .field("code", &self.code())
            .field("message", &self.inner.to_string())
            .finish()
    }
}

impl Diag {
    fn new(severity: Severity, inner: impl Diagnostic + Send + Sync + 'static) -> Self {
        let key = primary_label(&inner).map_or((0, 0), |l| {
            let start = u32::try_from(l.offset()).unwrap_or(u32::MAX);
            (
                start,
                start.saturating_add(u32::try_from(l.len()).unwrap_or(u32::MAX)),
            )
        });
        Diag {
            severity,
            inner: Arc::new(inner),
            key,
        }
    }

    /// The stable code, e.g. `stlc::check::unknown_name`.
    pub fn code(&self) -> String {
        self.inner.code().map(|c| c.to_string()).unwrap_or_default()
    }

    /// The one-line message.
    pub fn message(&self) -> String {
        self.inner.to_string()
    }

    /// The help line, if any.
    pub fn help(&self) -> Option<String> {
        self.inner.help().map(|h| h.to_string())
    }

    /// The primary span, if the diagnostic points into the source.
    pub fn span(&self) -> Option<Span> {
        primary_label(self.inner.as_ref()).map(|l| Span::new(l.offset(), l.offset() + l.len()))
    }

    /// The diagnostic with `src` attached, ready for any miette handler.
    pub fn with_source<'a>(&'a self, src: &'a Source) -> impl Diagnostic + 'a {
        // Cheap: cloning a `Source` copies two `Arc`s, not the text.
        WithSource {
            diag: self,
            source: src.clone(),
        }
    }
}

/// The primary label, or the first one.
fn primary_label(d: &(impl Diagnostic + ?Sized)) -> Option<LabeledSpan> {
    let labels: Vec<LabeledSpan> = d.labels()?.collect();
    labels
        .iter()
        .find(|l| l.primary())
        .or_else(|| labels.first())
        .cloned()
}

/// The diagnostics of one file.
#[derive(Clone, Debug, Default)]
pub struct Diagnostics {
    items: Vec<Diag>,
}

impl Diagnostics {
    /// No diagnostics.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds an error.
    pub fn error(&mut self, d: impl Diagnostic + Send + Sync + 'static) {
        self.items.push(Diag::new(Severity::Error, d));
    }

    /// Adds a warning.
    pub fn warning(&mut self, d: impl Diagnostic + Send + Sync + 'static) {
        self.items.push(Diag::new(Severity::Warning, d));
    }

    /// Appends all of `other`.
    pub fn extend(&mut self, other: Diagnostics) {
        self.items.extend(other.items);
    }

    /// Keeps the diagnostics for which `keep` is true.
    pub fn retain(&mut self, keep: impl FnMut(&Diag) -> bool) {
        self.items.retain(keep);
    }

    /// Sorts by position (stable: equal positions keep their order).
    pub fn sort(&mut self) {
        self.items.sort_by_key(|d| d.key);
    }

    /// Whether there is at least one error.
    pub fn has_errors(&self) -> bool {
        self.items.iter().any(|d| d.severity == Severity::Error)
    }

    /// Number of errors.
    pub fn error_count(&self) -> usize {
        self.items
            .iter()
            .filter(|d| d.severity == Severity::Error)
            .count()
    }

    /// Number of warnings.
    pub fn warning_count(&self) -> usize {
        self.items.len() - self.error_count()
    }

    /// Whether there are no diagnostics at all.
    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }

    /// The diagnostics in order.
    pub fn iter(&self) -> impl Iterator<Item = &Diag> {
        self.items.iter()
    }

    /// Turns every warning into an error (`--deny-warnings`).
    pub fn deny_warnings(&mut self) {
        for d in &mut self.items {
            d.severity = Severity::Error;
        }
    }

    /// Renders with `handler`, one report after another (at most [`MAX_RENDERED`]).
    pub fn render_with(&self, src: &Source, handler: &GraphicalReportHandler) -> String {
        if self.items.is_empty() {
            return String::new();
        }
        let indexed = IndexedSource::new(src);
        let mut out = String::new();
        for d in self.items.iter().take(MAX_RENDERED) {
            let w = WithSource {
                diag: d,
                source: indexed.clone(),
            };
            // Rendering into a String cannot fail on I/O; a formatting error would only
            // drop this one report.
            let _ = handler.render_report(&mut out, &w);
        }
        if let Some(more) = self
            .items
            .len()
            .checked_sub(MAX_RENDERED)
            .filter(|n| *n > 0)
        {
            out.push_str(&format!(
                "note: {more} more diagnostics not shown (`--format json` lists all)\n"
            ));
        }
        out
    }

    /// Renders without colour or links, 80 columns wide (snapshots, logs).
    pub fn render_plain(&self, src: &Source) -> String {
        self.render_with(src, &plain_handler())
    }

    /// Prints to stderr with miette's graphical handler (colour when stderr is a terminal).
    pub fn eprint(&self, src: &Source) {
        let handler = GraphicalReportHandler::new();
        eprint!("{}", self.render_with(src, &handler));
    }

    /// One report holding the diagnostics (for [`crate::cli::CliError`]; at most
    /// [`MAX_RENDERED`]).
    pub fn into_report(self, src: &Source) -> miette::Report {
        let errors = self.error_count();
        let indexed = IndexedSource::new(src);
        let summary = Summary {
            file: src.name.to_string(),
            errors,
            items: self
                .items
                .into_iter()
                .take(MAX_RENDERED)
                .map(|diag| WithSource {
                    diag,
                    source: indexed.clone(),
                })
                .collect(),
        };
        miette::Report::new(summary)
    }

    /// The JSON form of `stlc check --format json` (one entry per diagnostic).
    pub fn to_json(&self, src: &Source) -> Vec<JsonDiagnostic> {
        let lines = LineIndex::new(&src.text);
        self.items
            .iter()
            .map(|d| {
                let span = d.span();
                let (line, column) = span.map_or((None, None), |s| {
                    let (l, c) = lines.line_col(&src.text, s.start as usize);
                    (Some(l), Some(c))
                });
                JsonDiagnostic {
                    code: d.code(),
                    severity: d.severity,
                    message: d.message(),
                    help: d.help(),
                    file: src.name.to_string(),
                    line,
                    column,
                    span: span.map(|s| JsonSpan {
                        offset: s.start,
                        length: s.end - s.start,
                    }),
                }
            })
            .collect()
    }
}

/// The handler of [`Diagnostics::render_plain`].
pub fn plain_handler() -> GraphicalReportHandler {
    GraphicalReportHandler::new_themed(GraphicalTheme::unicode_nocolor())
        .with_width(PLAIN_WIDTH)
        .with_links(false)
}

/// One diagnostic in `--format json`.
#[derive(Clone, Debug, Serialize)]
pub struct JsonDiagnostic {
    /// Stable code.
    pub code: String,
    /// `"error"` or `"warning"`.
    pub severity: Severity,
    /// The message.
    pub message: String,
    /// The help line.
    pub help: Option<String>,
    /// The file name.
    pub file: String,
    /// 1-based line of the primary span.
    pub line: Option<usize>,
    /// 1-based column (in characters) of the primary span.
    pub column: Option<usize>,
    /// Byte offset and length of the primary span.
    pub span: Option<JsonSpan>,
}

/// A byte span in `--format json`.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct JsonSpan {
    /// First byte.
    pub offset: u32,
    /// Length in bytes.
    pub length: u32,
}

/// A source with its line index, so that reading the lines around a span costs time
/// proportional to those lines, not to the offset (miette's `str` source scans from the
/// start of the text, which makes many diagnostics in a big file quadratic).
#[derive(Clone)]
struct IndexedSource {
    src: Source,
    lines: Arc<LineIndex>,
}

impl IndexedSource {
    fn new(src: &Source) -> Self {
        IndexedSource {
            src: src.clone(),
            lines: Arc::new(LineIndex::new(&src.text)),
        }
    }

    /// The 0-based line holding byte `offset`.
    fn line_of(&self, offset: usize) -> usize {
        self.lines
            .starts
            .partition_point(|&s| s <= offset)
            .saturating_sub(1)
    }
}

impl SourceCode for IndexedSource {
    fn read_span<'a>(
        &'a self,
        span: &miette::SourceSpan,
        context_lines_before: usize,
        context_lines_after: usize,
    ) -> Result<Box<dyn miette::SpanContents<'a> + 'a>, miette::MietteError> {
        let text: &str = &self.src.text;
        let starts = &self.lines.starts;
        let first = self
            .line_of(span.offset())
            .saturating_sub(context_lines_before);
        let last = self.line_of(span.offset() + span.len().saturating_sub(1)) + context_lines_after;
        let lo = starts.get(first).copied().unwrap_or(0);
        let hi = starts.get(last + 1).copied().unwrap_or(text.len());
        let window = text.get(lo..hi).ok_or(miette::MietteError::OutOfBounds)?;
        let local = miette::SourceSpan::new(span.offset().saturating_sub(lo).into(), span.len());
        let inner = window.read_span(&local, context_lines_before, context_lines_after)?;
        let found = *inner.span();
        Ok(Box::new(miette::MietteSpanContents::new_named(
            self.src.name.to_string(),
            inner.data(),
            miette::SourceSpan::new((found.offset() + lo).into(), found.len()),
            inner.line() + first,
            inner.column(),
            inner.line_count() + first,
        )))
    }
}

/// Line starts of a text, for offset → line/column.
pub(crate) struct LineIndex {
    starts: Vec<usize>,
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
        LineIndex { starts }
    }

    /// 1-based line of `offset` (a binary search).
    pub(crate) fn line(&self, offset: usize) -> usize {
        self.starts.partition_point(|&s| s <= offset).max(1)
    }

    /// 1-based line and character column of `offset`.
    fn line_col(&self, text: &str, offset: usize) -> (usize, usize) {
        let line = self.starts.partition_point(|&s| s <= offset).max(1);
        let start = self.starts.get(line - 1).copied().unwrap_or(0);
        let column = text
            .get(start..offset.min(text.len()))
            .map_or(0, |s| s.chars().count());
        (line, column + 1)
    }
}

/// A diagnostic with its source attached and its severity overridden: borrowed
/// (`D = &Diag`) to render, or owned (`D = Diag`) inside a `miette::Report`.
struct WithSource<D, S> {
    diag: D,
    source: S,
}

impl<D: Borrow<Diag>, S> fmt::Debug for WithSource<D, S> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Debug::fmt(self.diag.borrow(), f)
    }
}

impl<D: Borrow<Diag>, S> fmt::Display for WithSource<D, S> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Display::fmt(&self.diag.borrow().inner, f)
    }
}

impl<D: Borrow<Diag>, S> std::error::Error for WithSource<D, S> {}

impl<D: Borrow<Diag>, S: SourceCode> Diagnostic for WithSource<D, S> {
    fn code<'b>(&'b self) -> Option<Box<dyn fmt::Display + 'b>> {
        self.diag.borrow().inner.code()
    }
    fn severity(&self) -> Option<miette::Severity> {
        Some(match self.diag.borrow().severity {
            Severity::Error => miette::Severity::Error,
            Severity::Warning => miette::Severity::Warning,
        })
    }
    fn help<'b>(&'b self) -> Option<Box<dyn fmt::Display + 'b>> {
        self.diag.borrow().inner.help()
    }
    fn source_code(&self) -> Option<&dyn SourceCode> {
        Some(&self.source)
    }
    fn labels(&self) -> Option<Box<dyn Iterator<Item = LabeledSpan> + '_>> {
        self.diag.borrow().inner.labels()
    }
    fn related<'b>(&'b self) -> Option<Box<dyn Iterator<Item = &'b dyn Diagnostic> + 'b>> {
        self.diag.borrow().inner.related()
    }
}

/// "`file` has N errors", with every diagnostic attached.
#[derive(Debug, thiserror::Error, Diagnostic)]
#[error("`{file}` has {errors} error(s)")]
#[diagnostic(code(stlc::check::failed))]
struct Summary {
    file: String,
    errors: usize,
    #[related]
    items: Vec<WithSource<Diag, IndexedSource>>,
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
}
