//! Queries over a document's syntax tree: byte offset → hover text or definition span, and
//! the tree → document symbols.
//!
//! They read the AST of [`crate::syntax::parse`], which keeps every declaration that parsed
//! even when others did not, so navigation works in a file that is being edited. Values that
//! need the checker (a param's value in this check, a requirement's horizon) are added only
//! when the file checks.

use lsp_types::{DocumentSymbol, Hover, HoverContents, MarkupContent, MarkupKind, SymbolKind};

use super::engine::Document;
use crate::check::{self, CheckOptions, ShowReach};
use crate::hir::Role;
use crate::span::{Source, Span};
use crate::syntax::Parsed;
use crate::syntax::ast::{self, BoundExpr, Decl, DeclKind, Expr, ExprKind, Temporal1, Temporal2};

/// A place in the tree that a query can land on.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Hit {
    /// A name: a declaration's own name or a use of one.
    Name(Span),
    /// A temporal operator's keyword.
    Unary(Temporal1, Span),
    /// A binary temporal operator's keyword.
    Binary(Temporal2, Span),
    /// A number's digits.
    Number(Span),
    /// A unit symbol: after a number, a signal's or value's unit, a `unit` declaration's name.
    Unit(Span),
    /// A declaration's keyword, `end`, `true` or `false`.
    Keyword(Span),
}

impl Hit {
    pub(crate) fn span(self) -> Span {
        match self {
            Hit::Name(s)
            | Hit::Unary(_, s)
            | Hit::Binary(_, s)
            | Hit::Number(s)
            | Hit::Unit(s)
            | Hit::Keyword(s) => s,
        }
    }
}

/// An operator's quantitative semantics in one line: the table of `docs/semantics.md`, where
/// `W(i) = [i + a, i + b]` and `P(i) = [i − b, i − a]` in samples.
pub(crate) fn unary_semantics(op: Temporal1) -> &'static str {
    match op {
        Temporal1::Always => {
            "`always[a, b] φ`: φ holds at every sample of `[i + a, i + b]`; ρ = `min_{t ∈ W(i)} ρ(φ, t)`"
        }
        Temporal1::Eventually => {
            "`eventually[a, b] φ`: φ holds at some sample of `[i + a, i + b]`; ρ = `max_{t ∈ W(i)} ρ(φ, t)`"
        }
        Temporal1::Historically => {
            "`historically[a, b] φ`: φ held at every sample of `[i − b, i − a]`; ρ = `min_{t ∈ P(i)} ρ(φ, t)`"
        }
        Temporal1::Once => {
            "`once[a, b] φ`: φ held at some sample of `[i − b, i − a]`; ρ = `max_{t ∈ P(i)} ρ(φ, t)`"
        }
    }
}

/// [`unary_semantics`] for the binary operators.
pub(crate) fn binary_semantics(op: Temporal2) -> &'static str {
    match op {
        Temporal2::Until => {
            "`φ until[a, b] ψ`: ψ holds at some `t ∈ [i + a, i + b]` and φ at every sample of `[i, t − 1]`; ρ = `max_{t ∈ W(i)} min(ρ(ψ, t), min_{s ∈ [i, t−1]} ρ(φ, s))`"
        }
        Temporal2::Release => {
            "`φ release[a, b] ψ`: the dual of `until`, `!(!φ until[a, b] !ψ)`; ρ = `min_{t ∈ W(i)} max(ρ(ψ, t), max_{s ∈ [i, t−1]} ρ(φ, s))`"
        }
        Temporal2::Since => {
            "`φ since[a, b] ψ`: ψ held at some `t ∈ [i − b, i − a]` and φ at every sample of `[t + 1, i]`; ρ = `max_{t ∈ P(i)} min(ρ(ψ, t), min_{s ∈ [t+1, i]} ρ(φ, s))`"
        }
    }
}

/// What a role means for the controller (the doc comments of [`Role`]).
fn role_meaning(role: Role) -> (&'static str, &'static str) {
    match role {
        Role::Input => ("input", "a decision variable of the controller"),
        Role::Output => ("output", "a measured output of the plant"),
        Role::State => ("state", "an internal state of the plant"),
        Role::Disturbance => ("disturbance", "an exogenous signal with a known forecast"),
    }
}

/// The text of `span` in `src` (empty for a span outside it).
pub(crate) fn text(src: &Source, span: Span) -> &str {
    src.text
        .get(span.start as usize..span.end as usize)
        .unwrap_or_default()
}

/// The bounds of an interval that are expressions; an `end` is a keyword hit.
fn bounds<'a>(i: &'a ast::Interval, out: &mut Vec<Hit>) -> impl Iterator<Item = &'a Expr> {
    for b in [&i.lo, &i.hi] {
        if let BoundExpr::End(at) = b {
            out.push(Hit::Keyword(*at));
        }
    }
    [&i.lo, &i.hi].into_iter().filter_map(|b| match b {
        BoundExpr::Expr(e) => Some(e),
        BoundExpr::End(_) => None,
    })
}

/// The span of the word a declaration starts with (`period`, `input`, `spec`, ...).
fn keyword_span(src: &Source, decl: &Decl) -> Span {
    let start = decl.span.start as usize;
    let len = text(src, decl.span)
        .find(|c: char| !c.is_ascii_alphabetic())
        .unwrap_or(decl.span.len());
    Span::new(start, start + len)
}

/// Every [`Hit`] of one declaration: its keyword and its own name first, then the rest.
pub(crate) fn hits(src: &Source, decl: &Decl, out: &mut Vec<Hit>) {
    out.push(Hit::Keyword(keyword_span(src, decl)));
    if let Some(name) = decl.name() {
        out.push(Hit::Name(name.span));
    }
    let mut stack: Vec<&Expr> = Vec::new();
    match &decl.kind {
        DeclKind::Period(e) => stack.push(e),
        DeclKind::Unit { name, value } => {
            out.push(Hit::Unit(name.span));
            stack.push(value);
        }
        DeclKind::Signal { unit, range, .. } => {
            out.extend(unit.map(|u| Hit::Unit(u.span)));
            if let Some((lo, hi)) = range {
                stack.extend([lo, hi]);
            }
        }
        DeclKind::Value { unit, value, .. } => {
            out.extend(unit.map(|u| Hit::Unit(u.span)));
            stack.push(value);
        }
        DeclKind::Let { body, .. } | DeclKind::Spec { body, .. } => stack.push(body),
    }
    // An explicit stack, not recursion: a formula nested thousands deep is valid input.
    while let Some(e) = stack.pop() {
        match &e.kind {
            ExprKind::Number { digits, unit, .. } => {
                out.push(Hit::Number(*digits));
                out.extend(unit.map(|u| Hit::Unit(u.span)));
            }
            ExprKind::Bool(_) => out.push(Hit::Keyword(e.span)),
            ExprKind::Name(id) => out.push(Hit::Name(id.span)),
            ExprKind::Paren(x) | ExprKind::Neg(x) | ExprKind::Not(x) => stack.push(x),
            ExprKind::Arith { first, rest } => {
                stack.push(first);
                stack.extend(rest.iter().map(|(_, x)| x));
            }
            ExprKind::Compare { lhs, rhs, .. }
            | ExprKind::Implies(lhs, rhs)
            | ExprKind::Iff(lhs, rhs) => stack.extend([lhs.as_ref(), rhs.as_ref()]),
            ExprKind::And(xs) | ExprKind::Or(xs) => stack.extend(xs.iter()),
            ExprKind::Temporal1 { op, interval, body } => {
                let kw = op.keyword();
                out.push(Hit::Unary(
                    *op,
                    Span::new(e.span.start as usize, e.span.start as usize + kw.len()),
                ));
                stack.extend(bounds(interval, out));
                stack.push(body);
            }
            ExprKind::Temporal2 {
                op,
                interval,
                lhs,
                rhs,
            } => {
                let kw = op.keyword();
                // The keyword lies between the left operand and the interval.
                let (gap_start, gap_end) = (lhs.span.end as usize, interval.span.start as usize);
                if let Some(at) = src.text.get(gap_start..gap_end).and_then(|g| g.find(kw)) {
                    out.push(Hit::Binary(
                        *op,
                        Span::new(gap_start + at, gap_start + at + kw.len()),
                    ));
                }
                stack.extend(bounds(interval, out));
                stack.extend([lhs.as_ref(), rhs.as_ref()]);
            }
        }
    }
}

/// The hit under `offset` (a cursor just after a name still counts, as editors place it).
pub(crate) fn hit_at(src: &Source, parsed: &Parsed, offset: usize) -> Option<Hit> {
    let offset = u32::try_from(offset).ok()?;
    let decl = parsed
        .file
        .decls
        .iter()
        .find(|d| d.span.start <= offset && offset <= d.span.end)?;
    let mut all = Vec::new();
    hits(src, decl, &mut all);
    all.into_iter()
        .find(|h| h.span().start <= offset && offset <= h.span().end)
}

/// The declaration that declares the name `name` (units have their own namespace).
pub(crate) fn declaration<'a>(src: &Source, parsed: &'a Parsed, name: &str) -> Option<&'a Decl> {
    parsed
        .file
        .decls
        .iter()
        .find(|d| d.name().is_some_and(|n| text(src, n.span) == name))
}

/// The span of the declaration's name that the name under `offset` refers to.
pub(crate) fn definition(src: &Source, parsed: &Parsed, offset: usize) -> Option<Span> {
    let Hit::Name(at) = hit_at(src, parsed, offset)? else {
        return None;
    };
    declaration(src, parsed, text(src, at))?
        .name()
        .map(|n| n.span)
}

/// The hover at `offset`, in Markdown.
pub(crate) fn hover(
    doc: &Document,
    src: &Source,
    parsed: &Parsed,
    options: &CheckOptions,
    offset: usize,
) -> Option<Hover> {
    let hit = hit_at(src, parsed, offset)?;
    let value = match hit {
        Hit::Unary(op, _) => unary_semantics(op).to_owned(),
        Hit::Binary(op, _) => binary_semantics(op).to_owned(),
        Hit::Name(at) => {
            let decl = declaration(src, parsed, text(src, at))?;
            describe(src, parsed, options, decl)
        }
        Hit::Number(_) | Hit::Unit(_) | Hit::Keyword(_) => return None,
    };
    Some(Hover {
        contents: HoverContents::Markup(MarkupContent {
            kind: MarkupKind::Markdown,
            value,
        }),
        range: Some(doc.lines.range(&doc.text, hit.span())),
    })
}

/// `: kW` and `in [0, 26.5]` as written, for hovers and symbol details.
pub(crate) fn signal_detail(src: &Source, decl: &Decl) -> String {
    let DeclKind::Signal {
        role, unit, range, ..
    } = &decl.kind
    else {
        return String::new();
    };
    let mut s = role_meaning(*role).0.to_owned();
    if let Some(u) = unit {
        s.push_str(&format!(" : {}", text(src, u.span)));
    }
    if let Some((lo, hi)) = range {
        s.push_str(&format!(
            " in [{}, {}]",
            text(src, lo.span),
            text(src, hi.span)
        ));
    }
    s
}

/// A declaration described for a hover: the declaration as written in a code block, then
/// what the checker knows of it.
fn describe(src: &Source, parsed: &Parsed, options: &CheckOptions, decl: &Decl) -> String {
    let code = format!("```stl\n{}\n```", text(src, decl.span));
    let name = decl.name().map_or("", |n| text(src, n.span));
    let about = match &decl.kind {
        DeclKind::Signal {
            role, unit, range, ..
        } => {
            let (word, meaning) = role_meaning(*role);
            let unit = unit.map_or("no unit (dimensionless)".to_owned(), |u| {
                format!("unit `{}`", text(src, u.span))
            });
            let range = range
                .as_ref()
                .map_or("no declared range".to_owned(), |(lo, hi)| {
                    format!("range `[{}, {}]`", text(src, lo.span), text(src, hi.span))
                });
            format!("{word} `{name}`: {meaning}; {unit}; {range}")
        }
        DeclKind::Value {
            overridable, value, ..
        } => {
            let word = if *overridable { "param" } else { "const" };
            let mut s = format!("{word} `{name}` = `{}`", text(src, value.span));
            if let Some(p) = checked(src, parsed, options)
                .and_then(|spec| spec.params.into_iter().find(|p| p.name == name))
            {
                let unit = p.unit.map(|u| format!(" {u}")).unwrap_or_default();
                let how = if p.overridden {
                    "overridden"
                } else {
                    "declared"
                };
                s.push_str(&format!(
                    "; in this check: `{}{unit}` ({how})",
                    crate::text::fmt_num(p.value)
                ));
            }
            s
        }
        DeclKind::Let { .. } => format!("let `{name}`: a named formula, inlined where it is used"),
        DeclKind::Spec { .. } => {
            let mut s = format!("spec `{name}`: a requirement, evaluated at sample 0");
            if let Some(spec) = checked(src, parsed, options) {
                let all = check::horizons(&spec);
                if let Some(r) = spec.requirements.iter().find(|r| r.name == name) {
                    let h = all.get(r.formula.index()).copied().unwrap_or_default();
                    let future = ShowReach {
                        reach: h.future,
                        period_s: spec.period_s,
                        end_word: "end",
                    };
                    s.push_str(&format!("; horizon {future}"));
                }
            }
            s
        }
        DeclKind::Period(_) | DeclKind::Unit { .. } => String::new(),
    };
    format!("{code}\n\n{about}")
}

/// The checked spec, when the document has no errors.
fn checked(src: &Source, parsed: &Parsed, options: &CheckOptions) -> Option<crate::hir::Spec> {
    check::check_parsed(src, parsed, options).spec
}

/// The declarations as document symbols, in source order.
pub(crate) fn symbols(doc: &Document, src: &Source, parsed: &Parsed) -> Vec<DocumentSymbol> {
    parsed
        .file
        .decls
        .iter()
        .filter_map(|decl| {
            let (name_span, kind, detail) = match &decl.kind {
                DeclKind::Period(e) => (e.span, SymbolKind::PROPERTY, text(src, e.span).to_owned()),
                DeclKind::Signal { name, .. } => {
                    (name.span, SymbolKind::VARIABLE, signal_detail(src, decl))
                }
                DeclKind::Value {
                    overridable,
                    name,
                    value,
                    ..
                } => (
                    name.span,
                    SymbolKind::CONSTANT,
                    format!(
                        "{} = {}",
                        if *overridable { "param" } else { "const" },
                        text(src, value.span)
                    ),
                ),
                DeclKind::Let { name, .. } => (name.span, SymbolKind::FUNCTION, "let".to_owned()),
                DeclKind::Spec { name, .. } => (name.span, SymbolKind::EVENT, "spec".to_owned()),
                DeclKind::Unit { name, value } => (
                    name.span,
                    SymbolKind::CONSTANT,
                    format!("unit = {}", text(src, value.span)),
                ),
            };
            let name = match &decl.kind {
                DeclKind::Period(_) => "period".to_owned(),
                _ => text(src, name_span).to_owned(),
            };
            // LSP requires a non-empty name.
            (!name.is_empty()).then(|| {
                symbol(
                    name,
                    detail,
                    kind,
                    doc.lines.range(&doc.text, decl.span),
                    doc.lines.range(&doc.text, name_span),
                )
            })
        })
        .collect()
}

/// A [`DocumentSymbol`] without children.
#[expect(
    deprecated,
    reason = "`DocumentSymbol::deprecated` is deprecated in the protocol but still a field"
)]
fn symbol(
    name: String,
    detail: String,
    kind: SymbolKind,
    range: lsp_types::Range,
    selection_range: lsp_types::Range,
) -> DocumentSymbol {
    DocumentSymbol {
        name,
        detail: Some(detail),
        kind,
        tags: None,
        deprecated: None,
        range,
        selection_range,
        children: None,
    }
}
