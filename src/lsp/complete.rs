//! Completion: a byte offset in a document → the names, operators or units that can be
//! written there.
//!
//! The declaration under the cursor is usually incomplete and does not parse, so the context
//! is read from the text before the cursor (after a number: a unit; after `:`: a unit;
//! elsewhere: a name or an operator), and what is declared is read from the declarations that
//! do parse. Units come from the checker's one table ([`units::UNITS`]), filtered by the
//! dimension the place needs: time in an interval, the signal's dimension in its range or in
//! a comparison with it.

use lsp_types::{CompletionItem, CompletionItemKind, InsertTextFormat};

use super::navigate;
use crate::span::Source;
use crate::syntax::Parsed;
use crate::syntax::ast::{Decl, DeclKind, Temporal1, Temporal2};
use crate::units::{self, Dim};

/// The unary temporal operators, in the order a user reaches for them.
const UNARY: [Temporal1; 4] = [
    Temporal1::Always,
    Temporal1::Eventually,
    Temporal1::Historically,
    Temporal1::Once,
];

/// The binary temporal operators.
const BINARY: [Temporal2; 3] = [Temporal2::Until, Temporal2::Release, Temporal2::Since];

/// Where the cursor is, as far as completion cares.
#[derive(Debug, PartialEq)]
enum Place {
    /// Inside a comment: nothing to complete.
    Comment,
    /// After a number or a `:`: a unit, of this dimension when it is known.
    Unit(Option<Dim>),
    /// Anywhere else: a name, an operator, a literal (`end` when inside an interval).
    Formula { in_interval: bool },
}

/// Whether `c` can be part of a name or a unit symbol being typed.
fn is_word_char(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_' || c == '°'
}

/// The completions at `offset`; `snippets`: the client accepts snippet syntax (tab stops in
/// the interval of an operator).
pub(crate) fn complete(
    src: &Source,
    parsed: &Parsed,
    offset: usize,
    snippets: bool,
) -> Vec<CompletionItem> {
    let text: &str = &src.text;
    let mut offset = offset.min(text.len());
    while !text.is_char_boundary(offset) {
        offset -= 1;
    }
    let before = text.get(..offset).unwrap_or_default();
    let word_start = before
        .char_indices()
        .rev()
        .take_while(|&(_, c)| is_word_char(c))
        .last()
        .map_or(offset, |(i, _)| i);
    let word = before.get(word_start..).unwrap_or_default();
    let head = before.get(..word_start).unwrap_or_default();
    // The declaration being written: from the last top-level `;` (the language has no
    // strings, and a `;` in a comment only shortens the context).
    let decl_text = head
        .rfind(';')
        .map_or(head, |i| head.get(i + 1..).unwrap_or_default());
    let place = place(src, parsed, decl_text, head);
    let mut items = match place {
        Place::Comment => Vec::new(),
        Place::Unit(dim) => unit_items(dim),
        Place::Formula { in_interval } => {
            let mut items = name_items(src, parsed, offset);
            items.extend(operator_items(snippets));
            let literals: &[&str] = if in_interval {
                &["end"]
            } else {
                &["true", "false"]
            };
            items.extend(literals.iter().map(|w| CompletionItem {
                label: (*w).to_owned(),
                kind: Some(CompletionItemKind::KEYWORD),
                ..CompletionItem::default()
            }));
            items
        }
    };
    if !word.is_empty() {
        items.retain(|item| is_subsequence(word, &item.label));
    }
    items
}

/// Whether the characters of `typed` appear in `label` in order, ignoring case (the fuzzy
/// match editors apply; filtering here keeps the list short in a file of many names).
fn is_subsequence(typed: &str, label: &str) -> bool {
    let mut rest = label.chars().flat_map(char::to_lowercase);
    typed
        .chars()
        .flat_map(char::to_lowercase)
        .all(|c| rest.any(|l| l == c))
}

/// The place of a cursor after `head` (the text before the word being typed), inside the
/// declaration whose text so far is `decl_text`.
fn place(src: &Source, parsed: &Parsed, decl_text: &str, head: &str) -> Place {
    let line = head.rsplit('\n').next().unwrap_or_default();
    if line.contains("//") {
        return Place::Comment;
    }
    let trimmed = head.trim_end();
    let open = open_bracket(decl_text);
    if trimmed.ends_with(':') {
        return Place::Unit(None);
    }
    if trimmed.ends_with(|c: char| c.is_ascii_digit() || c == '.') {
        return Place::Unit(unit_dimension(src, parsed, decl_text, open));
    }
    Place::Formula {
        in_interval: open.is_some_and(|at| !is_range(decl_text, at)),
    }
}

/// The byte offset in `decl_text` of the `[` that is still open at its end, if any.
fn open_bracket(decl_text: &str) -> Option<usize> {
    let mut open = Vec::new();
    for (i, c) in decl_text.char_indices() {
        match c {
            '[' => open.push(i),
            ']' => {
                open.pop();
            }
            _ => {}
        }
    }
    open.pop()
}

/// Whether the `[` at `at` opens a signal's range (`in [`) rather than an interval.
fn is_range(decl_text: &str, at: usize) -> bool {
    decl_text
        .get(..at)
        .is_some_and(|t| t.trim_end().ends_with(" in") || t.trim_end() == "in")
}

/// The dimension a number at the end of `decl_text` needs: time in an interval, the
/// declared signal's in its range, the declared unit's in a value, and in a comparison the
/// dimension of the first signal of its left side.
fn unit_dimension(
    src: &Source,
    parsed: &Parsed,
    decl_text: &str,
    open: Option<usize>,
) -> Option<Dim> {
    let words: Vec<&str> = decl_text
        .split(|c: char| !is_word_char(c))
        .filter(|w| !w.is_empty())
        .collect();
    let first = words.first().copied().unwrap_or_default();
    let is_signal_decl = matches!(first, "input" | "output" | "state" | "disturbance");
    match open {
        Some(at) if !is_range(decl_text, at) => return Some(Dim::TIME),
        Some(_) if is_signal_decl => {
            // `output y : degC in [0, 4|`: the unit written before `in`.
            let (_, unit) = decl_text.split_once(':')?;
            let unit = unit.split_whitespace().next()?;
            return dimension_of(unit);
        }
        _ => {}
    }
    if matches!(first, "param" | "const") {
        // `param t : s = 3|`: the annotation between `:` and `=`.
        let (_, annotated) = decl_text.split_once(':')?;
        let (unit, _) = annotated.split_once('=')?;
        return dimension_of(unit.trim());
    }
    // The operand being compared: the text after the last boundary of a predicate.
    let boundary = ["(", "&&", "||", "->", "!", ",", "]"]
        .iter()
        .filter_map(|b| decl_text.rfind(b).map(|i| i + b.len()))
        .max()
        .unwrap_or(0);
    let operand = decl_text.get(boundary..).unwrap_or_default();
    operand
        .split(|c: char| !is_word_char(c))
        .filter_map(|w| navigate::declaration(src, parsed, w))
        .find_map(|decl| declared_dimension(src, decl))
}

/// The dimension of a declaration's written unit (a signal, a param or a const).
fn declared_dimension(src: &Source, decl: &Decl) -> Option<Dim> {
    let unit = match &decl.kind {
        DeclKind::Signal { unit, .. } | DeclKind::Value { unit, .. } => (*unit)?,
        _ => return None,
    };
    dimension_of(navigate::text(src, unit.span))
}

/// The dimension of unit text, when the table knows it.
fn dimension_of(unit: &str) -> Option<Dim> {
    units::resolve_known(unit).ok().map(|u| u.dim)
}

/// The table's units of dimension `dim` (all of them when it is not known).
fn unit_items(dim: Option<Dim>) -> Vec<CompletionItem> {
    units::UNITS
        .iter()
        .filter(|u| dim.is_none_or(|d| d == u.dim))
        .map(|u| CompletionItem {
            label: u.symbol.to_owned(),
            kind: Some(CompletionItemKind::UNIT),
            detail: Some(u.dim.to_string()),
            ..CompletionItem::default()
        })
        .collect()
}

/// The names that can be referred to at `offset`: every declared signal, param, const and
/// let except the one being declared there (specs cannot be referred to).
fn name_items(src: &Source, parsed: &Parsed, offset: usize) -> Vec<CompletionItem> {
    let offset = u32::try_from(offset).unwrap_or(u32::MAX);
    parsed
        .file
        .decls
        .iter()
        .filter(|d| !(d.span.start <= offset && offset < d.span.end))
        .filter_map(|decl| {
            let name = navigate::text(src, decl.name()?.span).to_owned();
            let (kind, detail) = match &decl.kind {
                DeclKind::Signal { .. } => (
                    CompletionItemKind::VARIABLE,
                    navigate::signal_detail(src, decl),
                ),
                DeclKind::Value {
                    overridable, value, ..
                } => (
                    CompletionItemKind::CONSTANT,
                    format!(
                        "{} = {}",
                        if *overridable { "param" } else { "const" },
                        navigate::text(src, value.span)
                    ),
                ),
                DeclKind::Let { body, .. } => (
                    CompletionItemKind::FUNCTION,
                    format!("let = {}", navigate::text(src, body.span)),
                ),
                DeclKind::Spec { .. } | DeclKind::Period(_) | DeclKind::Unit { .. } => {
                    return None;
                }
            };
            Some(CompletionItem {
                label: name,
                kind: Some(kind),
                detail: Some(detail),
                ..CompletionItem::default()
            })
        })
        .collect()
}

/// The temporal operators with their interval, as snippets with the bounds as tab stops
/// when the client takes snippets.
fn operator_items(snippets: bool) -> Vec<CompletionItem> {
    let unary = UNARY
        .iter()
        .map(|op| (op.keyword(), navigate::unary_semantics(*op)));
    let binary = BINARY
        .iter()
        .map(|op| (op.keyword(), navigate::binary_semantics(*op)));
    unary
        .chain(binary)
        .map(|(keyword, semantics)| {
            let (insert_text, format) = if snippets {
                (
                    format!("{keyword}[${{1:0 s}}, ${{2:end}}] "),
                    InsertTextFormat::SNIPPET,
                )
            } else {
                (
                    format!("{keyword}[0 s, end] "),
                    InsertTextFormat::PLAIN_TEXT,
                )
            };
            CompletionItem {
                label: keyword.to_owned(),
                kind: Some(CompletionItemKind::OPERATOR),
                detail: Some(format!("{keyword}[a, b]")),
                documentation: Some(lsp_types::Documentation::String(semantics.to_owned())),
                insert_text: Some(insert_text),
                insert_text_format: Some(format),
                ..CompletionItem::default()
            }
        })
        .collect()
}
