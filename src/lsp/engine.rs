//! The document engine: open documents and edits in, LSP responses (diagnostics, hover,
//! symbols, definitions, formatting edits) out. No transport: [`super::server`] feeds it
//! messages, and tests drive it directly.
//!
//! Every document is checked by [`crate::check_source`], the function behind `stlc check`,
//! so the editor shows the same codes, spans, severities and help lines, lints and
//! `// stlc: allow(...)` comments included.

use std::collections::BTreeMap;

use lsp_types::{
    Diagnostic, DiagnosticRelatedInformation, DiagnosticSeverity, DocumentSymbol, Hover, Location,
    NumberOrString, Position, Range, TextDocumentContentChangeEvent, TextEdit, Uri,
};

use super::error::LspError;
use super::navigate;
use super::position::LineIndex;
use crate::check::{self, CheckOptions};
use crate::diag::Severity;
use crate::span::Source;

/// The `source` field of every diagnostic: which tool produced it, as clients display it.
const DIAGNOSTIC_SOURCE: &str = "stlc";

/// One open document and what was computed from its current text.
#[derive(Debug)]
pub(crate) struct Document {
    /// The client's version of the text (from `didOpen` and each `didChange`).
    pub(crate) version: i32,
    /// The text, as the client has it.
    pub(crate) text: String,
    /// Line starts of `text`.
    pub(crate) lines: LineIndex,
}

impl Document {
    fn new(text: String, version: i32) -> Self {
        let lines = LineIndex::new(&text);
        Document {
            version,
            text,
            lines,
        }
    }

    /// Applies one change: a range replaced, or (without a range) the whole text.
    fn apply(&mut self, change: &TextDocumentContentChangeEvent) {
        match change.range {
            Some(range) => {
                let (start, end) = self.lines.byte_range(&self.text, range);
                // `byte_range` returns char boundaries inside the text, so this cannot panic;
                // the check keeps that an explicit guarantee.
                if self.text.is_char_boundary(start) && self.text.is_char_boundary(end) {
                    self.text.replace_range(start..end, &change.text);
                }
            }
            None => self.text.clone_from(&change.text),
        }
        self.lines = LineIndex::new(&self.text);
    }

    /// The source that the checker and the parser read.
    pub(crate) fn source(&self, uri: &Uri) -> Source {
        Source::new(uri.as_str(), self.text.as_str())
    }
}

/// The open documents and the options they are checked with.
#[derive(Debug, Default)]
pub struct Engine {
    docs: BTreeMap<String, Document>,
    options: CheckOptions,
}

impl Engine {
    /// An engine with no documents, checking with `options` (the `--param`, `--allow` and
    /// `--end` of `stlc check`).
    pub fn new(options: CheckOptions) -> Self {
        Engine {
            docs: BTreeMap::new(),
            options,
        }
    }

    /// Opens (or reopens, replacing its text) a document.
    pub fn open(&mut self, uri: &Uri, text: String, version: i32) {
        self.docs
            .insert(uri.as_str().to_owned(), Document::new(text, version));
    }

    /// Applies `didChange` edits in order (incremental or whole-text).
    pub fn change(
        &mut self,
        uri: &Uri,
        version: i32,
        changes: &[TextDocumentContentChangeEvent],
    ) -> Result<(), LspError> {
        let doc = self.document_mut(uri)?;
        for change in changes {
            doc.apply(change);
        }
        doc.version = version;
        Ok(())
    }

    /// Closes a document; closing one that is not open is an error the server logs.
    pub fn close(&mut self, uri: &Uri) -> Result<(), LspError> {
        self.docs
            .remove(uri.as_str())
            .map(drop)
            .ok_or_else(|| LspError::NotOpen {
                uri: uri.as_str().to_owned(),
            })
    }

    /// The text of an open document.
    pub fn text(&self, uri: &Uri) -> Option<&str> {
        self.docs.get(uri.as_str()).map(|d| d.text.as_str())
    }

    /// The version of an open document.
    pub fn version(&self, uri: &Uri) -> Option<i32> {
        self.docs.get(uri.as_str()).map(|d| d.version)
    }

    /// The diagnostics of a document, as `stlc check` reports them for its text.
    pub fn diagnostics(&self, uri: &Uri) -> Result<Vec<Diagnostic>, LspError> {
        let doc = self.document(uri)?;
        let checked = check::check_source(&doc.source(uri), &self.options);
        Ok(checked
            .diagnostics
            .iter()
            .map(|d| {
                let range = d
                    .span()
                    .map_or_else(Range::default, |s| doc.lines.range(&doc.text, s));
                let related: Vec<DiagnosticRelatedInformation> = d
                    .secondary_labels()
                    .into_iter()
                    .map(|(span, label)| DiagnosticRelatedInformation {
                        location: Location {
                            uri: uri.clone(),
                            range: doc.lines.range(&doc.text, span),
                        },
                        message: label.unwrap_or_else(|| d.message()),
                    })
                    .collect();
                // LSP has no help field; rust-analyzer and ruff append it to the message.
                let message = match d.help() {
                    Some(help) => format!("{}\nhelp: {help}", d.message()),
                    None => d.message(),
                };
                Diagnostic {
                    range,
                    severity: Some(match d.severity {
                        Severity::Error => DiagnosticSeverity::ERROR,
                        Severity::Warning => DiagnosticSeverity::WARNING,
                    }),
                    code: Some(NumberOrString::String(d.code())),
                    source: Some(DIAGNOSTIC_SOURCE.to_owned()),
                    message,
                    related_information: (!related.is_empty()).then_some(related),
                    ..Diagnostic::default()
                }
            })
            .collect())
    }

    /// The hover at `pos`: a name's declaration (role, unit, range, value) or an operator's
    /// semantics; `None` where there is nothing to say.
    pub fn hover(&self, uri: &Uri, pos: Position) -> Result<Option<Hover>, LspError> {
        let doc = self.document(uri)?;
        let offset = doc.lines.offset(&doc.text, pos);
        Ok(navigate::hover(
            doc,
            &doc.source(uri),
            &self.options,
            offset,
        ))
    }

    /// The declarations and requirements of a document, in source order.
    pub fn document_symbols(&self, uri: &Uri) -> Result<Vec<DocumentSymbol>, LspError> {
        let doc = self.document(uri)?;
        Ok(navigate::symbols(doc, &doc.source(uri)))
    }

    /// Where the name at `pos` is declared.
    pub fn definition(&self, uri: &Uri, pos: Position) -> Result<Option<Location>, LspError> {
        let doc = self.document(uri)?;
        let offset = doc.lines.offset(&doc.text, pos);
        Ok(
            navigate::definition(&doc.source(uri), offset).map(|span| Location {
                uri: uri.clone(),
                range: doc.lines.range(&doc.text, span),
            }),
        )
    }

    /// The edits that turn the document into `stlc fmt`'s output: none when it is formatted
    /// already, and none when it has syntax errors (the formatter needs a whole tree).
    pub fn format(&self, uri: &Uri) -> Result<Vec<TextEdit>, LspError> {
        let doc = self.document(uri)?;
        // Syntax errors: no edits, since the formatter needs a whole tree.
        let Ok(formatted) = crate::cli::fmt::format_source(&doc.source(uri)) else {
            return Ok(Vec::new());
        };
        let formatted = crate::cli::fmt::with_line_endings_of(&doc.text, formatted);
        if formatted == doc.text {
            return Ok(Vec::new());
        }
        // One edit replacing the whole text: the formatter's output is small, and clients
        // keep the cursor close enough (ruff's first formatter did the same).
        Ok(vec![TextEdit {
            range: Range {
                start: Position::default(),
                end: doc.lines.position(&doc.text, doc.text.len()),
            },
            new_text: formatted,
        }])
    }

    fn document(&self, uri: &Uri) -> Result<&Document, LspError> {
        self.docs
            .get(uri.as_str())
            .ok_or_else(|| LspError::NotOpen {
                uri: uri.as_str().to_owned(),
            })
    }

    fn document_mut(&mut self, uri: &Uri) -> Result<&mut Document, LspError> {
        self.docs
            .get_mut(uri.as_str())
            .ok_or_else(|| LspError::NotOpen {
                uri: uri.as_str().to_owned(),
            })
    }
}
