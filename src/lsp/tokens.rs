//! Semantic tokens: a document's syntax tree and comments → the protocol's relative token
//! encoding (line delta, start delta, length in UTF-16 units, type, modifiers).
//!
//! A name is typed by what declares it (a signal is a variable, a param a parameter, a let
//! or spec a function), so that a theme colours a use like its declaration; an undeclared
//! name gets no token and keeps the TextMate grammar's colour.

use lsp_types::{
    SemanticToken, SemanticTokenModifier, SemanticTokenType, SemanticTokens, SemanticTokensLegend,
};

use super::engine::Document;
use super::navigate::{self, Hit};
use crate::span::{Source, Span};
use crate::syntax::Parsed;
use crate::syntax::ast::DeclKind;

/// The token types, in the order of the legend (a token's type is its index here).
const TYPES: [SemanticTokenType; 8] = [
    SemanticTokenType::KEYWORD,
    SemanticTokenType::OPERATOR,
    SemanticTokenType::VARIABLE,
    SemanticTokenType::PARAMETER,
    SemanticTokenType::FUNCTION,
    SemanticTokenType::NUMBER,
    SemanticTokenType::TYPE,
    SemanticTokenType::COMMENT,
];

/// The index of each type in [`TYPES`].
#[derive(Clone, Copy, Debug)]
#[repr(u32)]
enum Kind {
    Keyword = 0,
    Operator = 1,
    Variable = 2,
    Parameter = 3,
    Function = 4,
    Number = 5,
    Unit = 6,
    Comment = 7,
}

/// The token modifiers, in the order of the legend (bit `i` is modifier `i`).
const MODIFIERS: [SemanticTokenModifier; 2] = [
    SemanticTokenModifier::DECLARATION,
    SemanticTokenModifier::READONLY,
];

/// Bit of [`SemanticTokenModifier::DECLARATION`]: the name being declared.
const DECLARATION: u32 = 1 << 0;
/// Bit of [`SemanticTokenModifier::READONLY`]: a `const`.
const READONLY: u32 = 1 << 1;

/// The legend announced in the server's capabilities.
pub(crate) fn legend() -> SemanticTokensLegend {
    SemanticTokensLegend {
        token_types: TYPES.to_vec(),
        token_modifiers: MODIFIERS.to_vec(),
    }
}

/// The token kind and modifiers of a name, from the declaration that declares it.
fn name_kind(src: &Source, parsed: &Parsed, at: Span) -> Option<(Kind, u32)> {
    let decl = navigate::declaration(src, parsed, navigate::text(src, at))?;
    let declaring = decl.name().is_some_and(|n| n.span == at);
    let modifiers = if declaring { DECLARATION } else { 0 };
    Some(match &decl.kind {
        DeclKind::Signal { .. } => (Kind::Variable, modifiers),
        DeclKind::Value {
            overridable: true, ..
        } => (Kind::Parameter, modifiers),
        DeclKind::Value { .. } => (Kind::Variable, modifiers | READONLY),
        DeclKind::Let { .. } | DeclKind::Spec { .. } => (Kind::Function, modifiers),
        DeclKind::Period(_) | DeclKind::Unit { .. } => return None,
    })
}

/// Every token of the document, in order.
pub(crate) fn tokens(doc: &Document, src: &Source, parsed: &Parsed) -> SemanticTokens {
    let mut hits = Vec::new();
    for decl in &parsed.file.decls {
        navigate::hits(src, decl, &mut hits);
    }
    let mut spans: Vec<(Span, Kind, u32)> = hits
        .into_iter()
        .filter_map(|hit| match hit {
            Hit::Name(at) => name_kind(src, parsed, at).map(|(k, m)| (at, k, m)),
            Hit::Unary(_, at) | Hit::Binary(_, at) => Some((at, Kind::Operator, 0)),
            Hit::Number(at) => Some((at, Kind::Number, 0)),
            Hit::Unit(at) => Some((at, Kind::Unit, 0)),
            Hit::Keyword(at) => Some((at, Kind::Keyword, 0)),
        })
        .collect();
    spans.extend(parsed.comments.iter().map(|c| (c.span, Kind::Comment, 0)));
    spans.sort_by_key(|(s, _, _)| (s.start, s.end));
    encode(doc, &spans)
}

/// The protocol's relative encoding. A token spanning lines (a block comment) is split into
/// one token per line: clients need not support multi-line tokens.
fn encode(doc: &Document, spans: &[(Span, Kind, u32)]) -> SemanticTokens {
    let mut data = Vec::with_capacity(spans.len());
    let (mut line, mut start) = (0u32, 0u32);
    for &(span, kind, modifiers) in spans {
        let mut piece_start = span.start as usize;
        let end = span.end as usize;
        while piece_start < end {
            let piece_end = doc
                .text
                .get(piece_start..end)
                .and_then(|t| t.find('\n'))
                .map_or(end, |i| piece_start + i);
            // A CRLF line's token ends before its `\r`.
            let visible_end = if doc.text.get(..piece_end).is_some_and(|t| t.ends_with('\r')) {
                piece_end - 1
            } else {
                piece_end
            };
            let a = doc.lines.position(&doc.text, piece_start);
            let b = doc.lines.position(&doc.text, visible_end);
            let length = b.character.saturating_sub(a.character);
            if length > 0 {
                // INVARIANT: tokens are sorted and do not overlap, so neither delta is negative.
                let delta_line = a.line.saturating_sub(line);
                let delta_start = if delta_line == 0 {
                    a.character.saturating_sub(start)
                } else {
                    a.character
                };
                data.push(SemanticToken {
                    delta_line,
                    delta_start,
                    length,
                    token_type: kind as u32,
                    token_modifiers_bitset: modifiers,
                });
                (line, start) = (a.line, a.character);
            }
            piece_start = piece_end + 1;
        }
    }
    SemanticTokens {
        result_id: None,
        data,
    }
}
