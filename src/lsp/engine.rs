//! The document engine: open documents and edits in, LSP responses (diagnostics, quick
//! fixes, hover, symbols, definitions, references, renames, completions, semantic tokens,
//! formatting edits) out. No transport: [`super::server`] feeds it messages, and tests drive
//! it directly.
//!
//! Every document is checked by [`check::check_parsed`], the checker behind `stlc check`,
//! so the editor shows the same codes, spans, severities and help lines, lints and
//! `// stlc: allow(...)` comments included. The parse is kept between edits and updated by
//! [`syntax::reparse`], which gives pest only the declarations an edit touched.

use std::collections::BTreeMap;

use lsp_types::{
    CodeActionKind, CodeActionOrCommand, CompletionItem, Diagnostic, DocumentSymbol, Hover,
    Location, Position, Range, SemanticTokens, TextDocumentContentChangeEvent, TextEdit, Uri,
    WorkspaceEdit,
};

use super::config::{self, Levels};
use super::error::LspError;
use super::position::LineIndex;
use super::{complete, diagnostics, format, navigate, rename, tokens};
use crate::check::{self, CheckOptions};
use crate::span::{Source, Span};
use crate::syntax::{self, Parsed};

/// One open document and what was computed from its current text.
#[derive(Debug)]
pub(crate) struct Document {
    /// Where the client has it.
    pub(crate) uri: Uri,
    /// The client's version of the text (from `didOpen` and each `didChange`).
    pub(crate) version: i32,
    /// The text, as the client has it.
    pub(crate) text: String,
    /// Line starts of `text`.
    pub(crate) lines: LineIndex,
    /// The parse of `text`, updated after each change by [`syntax::reparse`] (which parses
    /// again only the declarations the change touched).
    pub(crate) parsed: Parsed,
}

impl Document {
    fn new(uri: Uri, text: String, version: i32) -> Self {
        let lines = LineIndex::new(&text);
        let parsed = syntax::parse(&Source::new(uri.as_str(), text.as_str()));
        Document {
            uri,
            version,
            text,
            lines,
            parsed,
        }
    }

    /// The document checked as `stlc check` checks its text, from the kept parse.
    fn check(&self, options: &CheckOptions) -> check::Checked {
        check::check_parsed(&self.source(&self.uri), &self.parsed, options)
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

    /// The location of a byte span of this document.
    pub(crate) fn location(&self, uri: &Uri, span: Span) -> Location {
        Location {
            uri: uri.clone(),
            range: self.lines.range(&self.text, span),
        }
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
    /// The command line's options (`stlc lsp --param ...`), which the client's settings
    /// amend.
    base: CheckOptions,
    /// The options in force: `base` with the client's settings applied.
    options: CheckOptions,
    /// Lint levels beyond allowed or not.
    levels: Levels,
    /// Whether the client takes snippets in completions.
    snippets: bool,
}

impl Engine {
    /// An engine with no documents, checking with `options` (the `--param`, `--allow` and
    /// `--end` of `stlc check`).
    pub fn new(options: CheckOptions) -> Self {
        Engine {
            docs: BTreeMap::new(),
            base: options.clone(),
            options,
            levels: Levels::default(),
            snippets: false,
        }
    }

    /// Applies the client's settings (`initializationOptions`, or the `settings` of
    /// `workspace/didChangeConfiguration`) on top of the command line's options. Refused
    /// settings leave the ones in force unchanged.
    pub fn configure(&mut self, settings: &serde_json::Value) -> Result<(), LspError> {
        let (options, levels) = config::resolve(&self.base, settings)?;
        self.options = options;
        self.levels = levels;
        Ok(())
    }

    /// Whether completions may use snippet syntax (the client's
    /// `completionItem.snippetSupport`).
    pub fn set_snippet_support(&mut self, snippets: bool) {
        self.snippets = snippets;
    }

    /// The URIs of the open documents (to publish their diagnostics again after the
    /// settings changed).
    pub fn open_uris(&self) -> Vec<Uri> {
        self.docs.values().map(|d| d.uri.clone()).collect()
    }

    /// Opens (or reopens, replacing its text) a document.
    pub fn open(&mut self, uri: &Uri, text: String, version: i32) {
        self.docs.insert(
            uri.as_str().to_owned(),
            Document::new(uri.clone(), text, version),
        );
    }

    /// Applies `didChange` edits in order (incremental or whole-text).
    pub fn change(
        &mut self,
        uri: &Uri,
        version: i32,
        changes: &[TextDocumentContentChangeEvent],
    ) -> Result<(), LspError> {
        let doc = self.document_mut(uri)?;
        let before = doc.text.clone();
        for change in changes {
            doc.apply(change);
        }
        doc.version = version;
        let src = doc.source(uri);
        doc.parsed = syntax::reparse(&src, std::mem::take(&mut doc.parsed), &before);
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
        let checked = doc.check(&self.options);
        Ok(checked
            .diagnostics
            .iter()
            .map(|d| diagnostics::to_lsp(doc, uri, d, &self.levels))
            .collect())
    }

    /// The quick fixes for the diagnostics in `range`: the edits their help proposes (the
    /// name or unit meant, `<=` for `<`, a bound in the other unit or a multiple of the
    /// period) and, for a lint, an `// stlc: allow(...)` comment. Empty when `only` asks
    /// for other kinds of action.
    pub fn code_actions(
        &self,
        uri: &Uri,
        range: Range,
        only: Option<&[CodeActionKind]>,
    ) -> Result<Vec<CodeActionOrCommand>, LspError> {
        let doc = self.document(uri)?;
        let wanted = only.is_none_or(|kinds| {
            kinds
                .iter()
                .any(|k| CodeActionKind::QUICKFIX.as_str().starts_with(k.as_str()))
        });
        if !wanted {
            return Ok(Vec::new());
        }
        let checked = doc.check(&self.options);
        let bytes = doc.lines.byte_range(&doc.text, range);
        Ok(diagnostics::code_actions(
            doc,
            uri,
            checked.diagnostics.iter(),
            bytes,
            &self.levels,
        ))
    }

    /// The completions at `pos`: declared names, temporal operators with their interval,
    /// and units of the dimension the place needs.
    pub fn completion(&self, uri: &Uri, pos: Position) -> Result<Vec<CompletionItem>, LspError> {
        let doc = self.document(uri)?;
        let offset = doc.lines.offset(&doc.text, pos);
        Ok(complete::complete(
            &doc.source(uri),
            &doc.parsed,
            offset,
            self.snippets,
        ))
    }

    /// The semantic tokens of the whole document.
    pub fn semantic_tokens(&self, uri: &Uri) -> Result<SemanticTokens, LspError> {
        let doc = self.document(uri)?;
        Ok(tokens::tokens(doc, &doc.source(uri), &doc.parsed))
    }

    /// The hover at `pos`: a name's declaration (role, unit, range, value) or an operator's
    /// semantics; `None` where there is nothing to say.
    pub fn hover(&self, uri: &Uri, pos: Position) -> Result<Option<Hover>, LspError> {
        let doc = self.document(uri)?;
        let offset = doc.lines.offset(&doc.text, pos);
        Ok(navigate::hover(
            doc,
            &doc.source(uri),
            &doc.parsed,
            &self.options,
            offset,
        ))
    }

    /// The declarations and requirements of a document, in source order.
    pub fn document_symbols(&self, uri: &Uri) -> Result<Vec<DocumentSymbol>, LspError> {
        let doc = self.document(uri)?;
        Ok(navigate::symbols(doc, &doc.source(uri), &doc.parsed))
    }

    /// Where the name at `pos` is declared.
    pub fn definition(&self, uri: &Uri, pos: Position) -> Result<Option<Location>, LspError> {
        let doc = self.document(uri)?;
        let offset = doc.lines.offset(&doc.text, pos);
        Ok(
            navigate::definition(&doc.source(uri), &doc.parsed, offset).map(|span| Location {
                uri: uri.clone(),
                range: doc.lines.range(&doc.text, span),
            }),
        )
    }

    /// Every place that names the declaration under `pos` (its own name too when
    /// `include_declaration`); `None` when no declared name is there.
    pub fn references(
        &self,
        uri: &Uri,
        pos: Position,
        include_declaration: bool,
    ) -> Result<Option<Vec<Location>>, LspError> {
        let doc = self.document(uri)?;
        let offset = doc.lines.offset(&doc.text, pos);
        Ok(
            rename::references(&doc.source(uri), &doc.parsed, offset, include_declaration)
                .map(|spans| spans.into_iter().map(|s| doc.location(uri, s)).collect()),
        )
    }

    /// The range of the name a rename at `pos` would change; `None` where nothing can be
    /// renamed.
    pub fn prepare_rename(&self, uri: &Uri, pos: Position) -> Result<Option<Range>, LspError> {
        let doc = self.document(uri)?;
        let offset = doc.lines.offset(&doc.text, pos);
        Ok(rename::prepare(&doc.source(uri), &doc.parsed, offset)
            .map(|s| doc.lines.range(&doc.text, s)))
    }

    /// The edit renaming the declaration under `pos` and all its uses to `new_name`;
    /// [`LspError::RenameRefused`] when the new name is a keyword, not a name, or declared
    /// already, or when nothing declared is under `pos`.
    pub fn rename(
        &self,
        uri: &Uri,
        pos: Position,
        new_name: &str,
    ) -> Result<WorkspaceEdit, LspError> {
        let doc = self.document(uri)?;
        let offset = doc.lines.offset(&doc.text, pos);
        let spans =
            rename::rename(&doc.source(uri), &doc.parsed, offset, new_name).map_err(|reason| {
                LspError::RenameRefused {
                    new_name: new_name.to_owned(),
                    reason,
                }
            })?;
        let edits = spans
            .into_iter()
            .map(|s| TextEdit {
                range: doc.lines.range(&doc.text, s),
                new_text: new_name.to_owned(),
            })
            .collect();
        Ok(WorkspaceEdit {
            changes: Some([(uri.clone(), edits)].into_iter().collect()),
            ..WorkspaceEdit::default()
        })
    }

    /// The edits that turn the document into `stlc fmt`'s output: none when it is formatted
    /// already, and none when it has syntax errors (the formatter needs a whole tree).
    pub fn format(&self, uri: &Uri) -> Result<Vec<TextEdit>, LspError> {
        let doc = self.document(uri)?;
        Ok(format::whole(doc, &doc.source(uri)))
    }

    /// The edits that format the declarations `range` touches, as `stlc fmt` would.
    pub fn format_range(&self, uri: &Uri, range: Range) -> Result<Vec<TextEdit>, LspError> {
        let doc = self.document(uri)?;
        let bytes = doc.lines.byte_range(&doc.text, range);
        Ok(format::range(doc, &doc.source(uri), &doc.parsed, bytes))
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
