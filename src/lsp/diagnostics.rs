//! The checker's diagnostics in the protocol's terms: a [`Diag`] → an LSP `Diagnostic`
//! (range, severity, code, help appended to the message, secondary labels as related
//! information), and its suggestions → quick-fix code actions.
//!
//! The fixes are the checker's own ([`Diag::suggestions`], [`Diag::allow_directive`]): this
//! layer only turns spans into ranges and names the action.

use std::collections::HashMap;

use lsp_types::{
    CodeAction, CodeActionKind, CodeActionOrCommand, Diagnostic, DiagnosticRelatedInformation,
    DiagnosticSeverity, NumberOrString, TextEdit, Uri, WorkspaceEdit,
};

use super::config::Levels;
use super::engine::Document;
use crate::check::allow;
use crate::diag::{Diag, Severity, Suggestion};
use crate::span::Span;

/// The `source` field of every diagnostic: which tool produced it, as clients display it.
const DIAGNOSTIC_SOURCE: &str = "stlc";

/// One diagnostic as the client shows it; a lint the client's settings deny is an error.
pub(crate) fn to_lsp(doc: &Document, uri: &Uri, d: &Diag, levels: &Levels) -> Diagnostic {
    let range = d
        .span()
        .map_or_else(Default::default, |s| doc.lines.range(&doc.text, s));
    let related: Vec<DiagnosticRelatedInformation> = d
        .secondary_labels()
        .into_iter()
        .map(|(span, label)| DiagnosticRelatedInformation {
            location: doc.location(uri, span),
            message: label.unwrap_or_else(|| d.message()),
        })
        .collect();
    // LSP has no help field; rust-analyzer and ruff append it to the message.
    let message = match d.help() {
        Some(help) => format!("{}\nhelp: {help}", d.message()),
        None => d.message(),
    };
    let code = d.code();
    let denied = allow::lint_name(&code).is_some_and(|name| levels.deny.contains(&name));
    let severity = match d.severity {
        Severity::Error => DiagnosticSeverity::ERROR,
        Severity::Warning if denied => DiagnosticSeverity::ERROR,
        Severity::Warning => DiagnosticSeverity::WARNING,
    };
    Diagnostic {
        range,
        severity: Some(severity),
        code: Some(NumberOrString::String(code)),
        source: Some(DIAGNOSTIC_SOURCE.to_owned()),
        message,
        related_information: (!related.is_empty()).then_some(related),
        ..Diagnostic::default()
    }
}

/// Whether the diagnostic's primary span, or the span one of its fixes edits, touches the
/// byte range `start..=end` (a cursor just after a span still counts, as editors place it).
/// The fix's span counts because it may be the secondary side: `y >= 313.15 K` points at
/// `y` first, but its fix rewrites `313.15 K`.
fn touches(d: &Diag, start: usize, end: usize) -> bool {
    let near = |s: Span| s.start as usize <= end && start <= s.end as usize;
    d.span().is_some_and(near) || d.suggestions().iter().any(|s| near(s.span))
}

/// The quick fixes of the diagnostics touching `start..=end`: each suggestion of the help
/// (preferred when it is the only one), then the `allow` comment of a lint.
pub(crate) fn code_actions<'a>(
    doc: &Document,
    uri: &Uri,
    diags: impl Iterator<Item = &'a Diag>,
    (start, end): (usize, usize),
    levels: &Levels,
) -> Vec<CodeActionOrCommand> {
    let mut actions = Vec::new();
    for d in diags.filter(|d| touches(d, start, end)) {
        let shown = to_lsp(doc, uri, d, levels);
        let only_one = d.suggestions().len() == 1;
        for s in d.suggestions() {
            let title = match doc.text.get(s.span.start as usize..s.span.end as usize) {
                Some(old) if !old.is_empty() => {
                    format!("replace `{old}` with `{}`", s.replacement)
                }
                _ => format!("insert `{}`", s.replacement.trim_end()),
            };
            actions.push(quick_fix(doc, uri, title, s, &shown, only_one));
        }
        if let Some(directive) = d.allow_directive() {
            let code = d.code();
            let name = allow::lint_name(&code).unwrap_or(code.as_str());
            let title = format!("allow `{name}` in this declaration");
            actions.push(quick_fix(doc, uri, title, directive, &shown, false));
        }
    }
    actions
}

fn quick_fix(
    doc: &Document,
    uri: &Uri,
    title: String,
    s: &Suggestion,
    fixes: &Diagnostic,
    preferred: bool,
) -> CodeActionOrCommand {
    let edit = TextEdit {
        range: doc.lines.range(&doc.text, s.span),
        new_text: s.replacement.clone(),
    };
    CodeActionOrCommand::CodeAction(CodeAction {
        title,
        kind: Some(CodeActionKind::QUICKFIX),
        diagnostics: Some(vec![fixes.clone()]),
        edit: Some(WorkspaceEdit {
            changes: Some(HashMap::from([(uri.clone(), vec![edit])])),
            ..WorkspaceEdit::default()
        }),
        is_preferred: preferred.then_some(true),
        ..CodeAction::default()
    })
}
