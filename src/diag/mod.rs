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

mod source;
mod text;

pub use text::{TextFileError, read_text};

pub(crate) use source::LineIndex;
use source::{IndexedSource, Snippet};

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

/// An edit that a diagnostic's help proposes, exact enough for a tool to apply: `span`
/// replaced by `replacement` (an empty span inserts). Editors offer it as a quick fix.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Suggestion {
    /// The bytes to replace.
    pub span: Span,
    /// What to write instead.
    pub replacement: String,
}

/// One diagnostic with its severity.
#[derive(Clone)]
pub struct Diag {
    /// Error or warning (a warning may be promoted by `--deny-warnings`).
    pub severity: Severity,
    inner: Arc<dyn Diagnostic + Send + Sync>,
    key: (u32, u32),
    /// The edits the help proposes, each one alternative (usually none or one).
    suggestions: Vec<Suggestion>,
    /// For a lint: the `// stlc: allow(...)` line that would allow it where it is.
    allow_directive: Option<Suggestion>,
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
            suggestions: Vec::new(),
            allow_directive: None,
        }
    }

    /// The edits the help line proposes, each one alternative (`did you mean `t_start`?` is
    /// one edit; the two nearest multiples of the period are two).
    pub fn suggestions(&self) -> &[Suggestion] {
        &self.suggestions
    }

    /// For a lint warning: the directive comment that would allow it in its declaration.
    pub fn allow_directive(&self) -> Option<&Suggestion> {
        self.allow_directive.as_ref()
    }

    /// Sets [`Self::allow_directive`] (the allow pass knows where directives go).
    pub(crate) fn set_allow_directive(&mut self, directive: Suggestion) {
        self.allow_directive = Some(directive);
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

    /// The labels other than the primary one, with their text (an editor shows them as
    /// related information beside the primary range).
    pub fn secondary_labels(&self) -> Vec<(Span, Option<String>)> {
        let primary = self.span();
        let mut seen_primary = false;
        self.inner
            .labels()
            .map(Iterator::collect::<Vec<_>>)
            .unwrap_or_default()
            .into_iter()
            .filter_map(|l| {
                let span = Span::new(l.offset(), l.offset() + l.len());
                // The primary label is skipped once; another label on the same span is kept.
                if !seen_primary && Some(span) == primary {
                    seen_primary = true;
                    return None;
                }
                Some((span, l.label().map(str::to_owned)))
            })
            .collect()
    }

    /// The diagnostic with `src` attached, ready for any miette handler (long lines clipped
    /// around the labels). Indexes the lines of `src`: to render many, use
    /// [`Diagnostics::render_with`].
    pub fn with_source<'a>(&'a self, src: &'a Source) -> impl Diagnostic + 'a {
        WithSource::new(self, &IndexedSource::new(src))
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

    /// Adds an error whose help proposes `suggestions`.
    pub fn error_suggesting(
        &mut self,
        d: impl Diagnostic + Send + Sync + 'static,
        suggestions: Vec<Suggestion>,
    ) {
        let mut diag = Diag::new(Severity::Error, d);
        diag.suggestions = suggestions;
        self.items.push(diag);
    }

    /// Adds a warning whose help proposes `suggestions`.
    pub fn warning_suggesting(
        &mut self,
        d: impl Diagnostic + Send + Sync + 'static,
        suggestions: Vec<Suggestion>,
    ) {
        let mut diag = Diag::new(Severity::Warning, d);
        diag.suggestions = suggestions;
        self.items.push(diag);
    }

    /// The diagnostics in order, to amend.
    pub(crate) fn iter_mut(&mut self) -> impl Iterator<Item = &mut Diag> {
        self.items.iter_mut()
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
            let w = WithSource::new(d, &indexed);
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
        let handler = GraphicalReportHandler::new().with_wrap_lines(false);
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
                .map(|diag| WithSource::new(diag, &indexed))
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

/// One error of a later pass (lowering, encoding, monitoring, the MPC) that points into `src`,
/// as a report with `src` attached. Every report on a spec file goes through here or through
/// [`Diagnostics`], so that long lines are clipped (miette panics past column 65 535).
pub fn report(err: impl Diagnostic + Send + Sync + 'static, src: &Source) -> miette::Report {
    let diag = Diag::new(Severity::Error, err);
    miette::Report::new(WithSource::new(diag, &IndexedSource::new(src)))
}

/// `text` from a user's file (a trace cell, a column name) made safe to print in a message:
/// control characters are written as escapes (`\u{1b}`), so that a hostile or corrupted file
/// cannot drive the terminal that shows the report.
pub fn printable(text: &str) -> String {
    text.chars()
        .map(|c| {
            if c.is_control() {
                c.escape_debug().to_string()
            } else {
                c.to_string()
            }
        })
        .collect()
}

/// The handler of the command line's own output, in `theme`. Messages are not wrapped at the
/// terminal's width: they name paths and values that a user copies, and a line break inside a
/// path breaks the copy (and any `grep` of a log), as rustc's messages never do.
pub fn cli_handler(theme: GraphicalTheme) -> GraphicalReportHandler {
    GraphicalReportHandler::new_themed(theme).with_wrap_lines(false)
}

/// Installs [`cli_handler`]'s settings as miette's hook for the reports the command line
/// prints on failure (colour when stderr is a terminal, as miette decides).
pub fn install_cli_hook() {
    // A second installation (a test harness calling `run` twice) keeps the first: same settings.
    let _ = miette::set_hook(Box::new(|_| {
        Box::new(miette::MietteHandlerOpts::new().wrap_lines(false).build())
    }));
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

/// A diagnostic with its source attached and its severity overridden: borrowed
/// (`D = &Diag`) to render, or owned (`D = Diag`) inside a `miette::Report`. When a line it
/// shows is long, miette reads a [`Snippet`] and the labels are mapped into it.
struct WithSource<D> {
    diag: D,
    source: RenderSource,
}

/// What miette reads for one diagnostic.
enum RenderSource {
    /// The whole text (every line shown is short).
    Whole(IndexedSource),
    /// Long lines clipped around the labels.
    Clipped(Snippet),
}

impl<D: Borrow<Diag>> WithSource<D> {
    fn new(diag: D, source: &IndexedSource) -> Self {
        let labels: Vec<LabeledSpan> = diag
            .borrow()
            .inner
            .labels()
            .map(Iterator::collect)
            .unwrap_or_default();
        let source = match Snippet::clip(source, &labels) {
            Some(snippet) => RenderSource::Clipped(snippet),
            None => RenderSource::Whole(source.clone()),
        };
        WithSource { diag, source }
    }
}

impl<D: Borrow<Diag>> fmt::Debug for WithSource<D> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Debug::fmt(self.diag.borrow(), f)
    }
}

impl<D: Borrow<Diag>> fmt::Display for WithSource<D> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Display::fmt(&self.diag.borrow().inner, f)
    }
}

impl<D: Borrow<Diag>> std::error::Error for WithSource<D> {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        self.diag.borrow().inner.source()
    }
}

impl<D: Borrow<Diag>> Diagnostic for WithSource<D> {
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
        Some(match &self.source {
            RenderSource::Whole(s) => s,
            RenderSource::Clipped(s) => s,
        })
    }
    fn labels(&self) -> Option<Box<dyn Iterator<Item = LabeledSpan> + '_>> {
        let labels = self.diag.borrow().inner.labels()?;
        match &self.source {
            RenderSource::Whole(_) => Some(labels),
            RenderSource::Clipped(snippet) => Some(Box::new(labels.map(|l| snippet.map_label(&l)))),
        }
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
    items: Vec<WithSource<Diag>>,
}
