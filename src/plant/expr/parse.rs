//! Expression text → [`Expr`]: the pest parser of `grammar/expr.pest` and the builder of the
//! tree (the only code that sees `Pair<Rule>`). Spans are mapped into the plant file here,
//! once, through [`Placement`].

use pest::Parser;
use pest::error::{ErrorVariant, InputLocation};
use pest::iterators::Pair;

use super::Placement;
use super::ast::{Expr, ExprKind, Func, MulOp, Sign};
use super::error::ExprError;
use crate::span::Span;

/// The generated parser; its `Rule` enum names the grammar's rules.
#[derive(pest_derive::Parser)]
#[grammar = "grammar/expr.pest"]
struct ExprParser;

/// The deepest nesting an expression may have (parentheses, calls, powers, negations, each
/// counting one level). Physical right-hand sides nest a handful of levels; the limit keeps
/// the parser's and the compiler's recursion far from the end of any thread's stack, so a
/// hostile file is an error, not a crash.
pub const MAX_NESTING: usize = 64;

/// How a rule is named in an "expected ..." list.
fn rule_name(rule: Rule) -> &'static str {
    match rule {
        Rule::EOI => "the end of the expression",
        Rule::WHITESPACE => "whitespace",
        Rule::number => "a number",
        Rule::name => "a name",
        Rule::add => "`+`",
        Rule::sub | Rule::neg => "`-`",
        Rule::mul => "`*`",
        Rule::div => "`/`",
        Rule::pow => "`^`",
        Rule::close => "`)`",
        Rule::comma => "`,`",
        Rule::call
        | Rule::atom
        | Rule::paren
        | Rule::exponent
        | Rule::power
        | Rule::unary
        | Rule::product
        | Rule::sum
        | Rule::expression => "an expression",
    }
}

/// Names shown in messages are cut to this many characters: a megabyte-long name in a
/// file must not be echoed whole.
const SHOWN_NAME_CHARS: usize = 40;

/// `name` as shown in a message: cut after [`SHOWN_NAME_CHARS`] characters.
pub(crate) fn shown(name: &str) -> String {
    if name.chars().count() <= SHOWN_NAME_CHARS {
        name.to_owned()
    } else {
        let cut: String = name.chars().take(SHOWN_NAME_CHARS).collect();
        format!("{cut}…")
    }
}

/// Parses one expression, written at `placement` in the plant file.
pub(crate) fn parse(text: &str, placement: &Placement<'_>) -> Result<Expr, ExprError> {
    check_parentheses(text, placement)?;
    let mut pairs = ExprParser::parse(Rule::expression, text).map_err(|e| {
        let (start, end) = match e.location {
            InputLocation::Pos(p) => (p, p),
            InputLocation::Span(s) => s,
        };
        let message = match &e.variant {
            ErrorVariant::ParsingError { positives, .. } if !positives.is_empty() => {
                let mut names: Vec<&str> = positives.iter().map(|r| rule_name(*r)).collect();
                names.sort_unstable();
                names.dedup();
                format!("expected {}", join_or(&names))
            }
            ErrorVariant::ParsingError { .. } => "unexpected character".to_owned(),
            ErrorVariant::CustomError { message } => message.clone(),
        };
        let next = text.get(start..).and_then(|rest| rest.chars().next());
        let found = next.map_or_else(
            || "the end of the expression".to_owned(),
            |c| format!("`{c}`"),
        );
        // The label covers the character found (whole, if it is not ASCII).
        let end = end.max(start + next.map_or(0, char::len_utf8));
        ExprError::Syntax {
            message,
            found,
            src: placement.source(),
            at: placement.span(start, end).into(),
        }
    })?;
    let sum = pairs
        .next()
        .and_then(|expression| expression.into_inner().next())
        .ok_or_else(|| internal(placement, text.len()))?;
    Ok(build(sum, placement)?.0)
}

/// "a, b or c".
fn join_or(names: &[&str]) -> String {
    match names {
        [] => String::new(),
        [one] => (*one).to_owned(),
        [init @ .., last] => format!("{} or {last}", init.join(", ")),
    }
}

/// Refuses parentheses nested deeper than [`MAX_NESTING`] before pest recurses into them.
fn check_parentheses(text: &str, placement: &Placement<'_>) -> Result<(), ExprError> {
    let mut depth = 0usize;
    for (i, c) in text.char_indices() {
        match c {
            '(' => {
                depth += 1;
                if depth > MAX_NESTING {
                    return Err(too_deep(placement, i, i + 1));
                }
            }
            ')' => depth = depth.saturating_sub(1),
            _ => {}
        }
    }
    Ok(())
}

fn too_deep(placement: &Placement<'_>, start: usize, end: usize) -> ExprError {
    ExprError::TooDeep {
        max: MAX_NESTING,
        src: placement.source(),
        at: placement.span(start, end).into(),
    }
}

/// A grammar rule without the children the grammar guarantees: a bug in this file, reported
/// as a syntax error rather than a panic.
fn internal(placement: &Placement<'_>, at: usize) -> ExprError {
    ExprError::Syntax {
        message: "the expression could not be read".to_owned(),
        found: "an internal parser state".to_owned(),
        src: placement.source(),
        at: placement.span(at, at).into(),
    }
}

/// A node and the depth of the tree under it.
type Built = (Expr, usize);

fn node(
    kind: ExprKind,
    span: Span,
    depth: usize,
    placement: &Placement<'_>,
) -> Result<Built, ExprError> {
    if depth > MAX_NESTING {
        return Err(ExprError::TooDeep {
            max: MAX_NESTING,
            src: placement.source(),
            at: span.into(),
        });
    }
    Ok((Expr { kind, span }, depth))
}

fn span_of(pair: &Pair<'_, Rule>, placement: &Placement<'_>) -> Span {
    let s = pair.as_span();
    placement.span(s.start(), s.end())
}

fn build(pair: Pair<'_, Rule>, placement: &Placement<'_>) -> Result<Built, ExprError> {
    let span = span_of(&pair, placement);
    let end = pair.as_span().end();
    match pair.as_rule() {
        Rule::sum => {
            let mut terms = Vec::new();
            let mut depth = 0;
            let mut sign = (Sign::Plus, span);
            for child in pair.into_inner() {
                match child.as_rule() {
                    Rule::add => sign = (Sign::Plus, span_of(&child, placement)),
                    Rule::sub => sign = (Sign::Minus, span_of(&child, placement)),
                    _ => {
                        let (e, d) = build(child, placement)?;
                        depth = depth.max(d);
                        terms.push((sign.0, sign.1, e));
                    }
                }
            }
            let plain = |t: (Sign, Span, Expr)| match t {
                (Sign::Plus, _, e) => Ok(e),
                other => Err(other),
            };
            single_or(terms, span, depth, placement, plain, ExprKind::Sum)
        }
        Rule::product => {
            let mut factors = Vec::new();
            let mut depth = 0;
            let mut op = MulOp::Times;
            for child in pair.into_inner() {
                match child.as_rule() {
                    Rule::mul => op = MulOp::Times,
                    Rule::div => op = MulOp::Divide,
                    _ => {
                        let (e, d) = build(child, placement)?;
                        depth = depth.max(d);
                        factors.push((op, e));
                    }
                }
            }
            let plain = |f: (MulOp, Expr)| match f {
                (MulOp::Times, e) => Ok(e),
                other => Err(other),
            };
            single_or(factors, span, depth, placement, plain, ExprKind::Product)
        }
        Rule::unary => {
            let mut negs = Vec::new();
            let mut inner = None;
            for child in pair.into_inner() {
                if child.as_rule() == Rule::neg {
                    negs.push(child.as_span().start());
                } else {
                    inner = Some(build(child, placement)?);
                }
            }
            let (mut e, mut depth) = inner.ok_or_else(|| internal(placement, end))?;
            for start in negs.into_iter().rev() {
                depth += 1;
                let span = placement.span(start, end);
                (e, depth) = node(ExprKind::Neg(Box::new(e)), span, depth, placement)?;
            }
            Ok((e, depth))
        }
        Rule::power => {
            // `a ^ -b ^ c` is `a ^ (-(b ^ c))`: an exponent's minus signs apply to the rest
            // of the tower, as in mathematics.
            let mut children = pair.into_inner().filter(|c| c.as_rule() != Rule::pow);
            let base = children.next().ok_or_else(|| internal(placement, end))?;
            let base = build(base, placement)?;
            let mut exponents = Vec::new();
            for exponent in children {
                let mut negs = Vec::new();
                let mut atom = None;
                for child in exponent.into_inner() {
                    if child.as_rule() == Rule::neg {
                        negs.push(child.as_span().start());
                    } else {
                        atom = Some(build(child, placement)?);
                    }
                }
                exponents.push((negs, atom.ok_or_else(|| internal(placement, end))?));
            }
            // Fold from the right: `r = negs_i(atom_i ^ r)`, then `base ^ r`.
            let mut rest: Option<Built> = None;
            for (negs, (atom, d)) in exponents.into_iter().rev() {
                let (mut e, mut depth) = match rest {
                    None => (atom, d),
                    Some((r, rd)) => {
                        let span = atom.span.merge(r.span);
                        let depth = d.max(rd) + 1;
                        node(
                            ExprKind::Pow(Box::new(atom), Box::new(r)),
                            span,
                            depth,
                            placement,
                        )?
                    }
                };
                for start in negs.into_iter().rev() {
                    let span = placement.span(start, end).merge(e.span);
                    (e, depth) = node(ExprKind::Neg(Box::new(e)), span, depth + 1, placement)?;
                }
                rest = Some((e, depth));
            }
            match rest {
                None => Ok(base),
                Some((r, rd)) => {
                    let (b, bd) = base;
                    let span = b.span.merge(r.span);
                    node(
                        ExprKind::Pow(Box::new(b), Box::new(r)),
                        span,
                        bd.max(rd) + 1,
                        placement,
                    )
                }
            }
        }
        Rule::paren => {
            let inner = pair
                .into_inner()
                .next()
                .ok_or_else(|| internal(placement, end))?;
            let (e, depth) = build(inner, placement)?;
            // The parentheses belong to the node's span, so labels cover what was written.
            node(e.kind, span, depth, placement)
        }
        Rule::call => {
            let mut children = pair.into_inner();
            let name_pair = children.next().ok_or_else(|| internal(placement, end))?;
            let name = name_pair.as_str();
            let name_span = span_of(&name_pair, placement);
            let mut args = Vec::new();
            let mut depth = 0;
            for child in children.filter(|c| c.as_rule() == Rule::sum) {
                let (e, d) = build(child, placement)?;
                depth = depth.max(d);
                args.push(e);
            }
            let Some(func) = Func::from_name(name) else {
                return Err(ExprError::UnknownFunction {
                    name: shown(name),
                    help: unknown_function_help(name),
                    src: placement.source(),
                    at: name_span.into(),
                });
            };
            if args.len() != func.arity() {
                return Err(ExprError::Arity {
                    function: func.name(),
                    expected: func.arity(),
                    got: args.len(),
                    src: placement.source(),
                    at: span.into(),
                });
            }
            node(ExprKind::Call(func, args), span, depth + 1, placement)
        }
        Rule::number => {
            let text = pair.as_str();
            match text.parse::<f64>() {
                Ok(v) if v.is_finite() => node(ExprKind::Number(v), span, 1, placement),
                _ => Err(ExprError::Syntax {
                    message: format!(
                        "the number `{}` is too large for a 64-bit float",
                        shown(text)
                    ),
                    found: format!("`{}`", shown(text)),
                    src: placement.source(),
                    at: span.into(),
                }),
            }
        }
        Rule::name => node(ExprKind::Name(pair.as_str().to_owned()), span, 1, placement),
        _ => Err(internal(placement, pair.as_span().start())),
    }
}

/// A sum or product of one plain operand (`+` first, `*` first) is that operand; otherwise
/// the n-ary node.
fn single_or<T>(
    mut items: Vec<T>,
    span: Span,
    depth: usize,
    placement: &Placement<'_>,
    plain: impl Fn(T) -> Result<Expr, T>,
    wrap: impl Fn(Vec<T>) -> ExprKind,
) -> Result<Built, ExprError> {
    if items.len() == 1 {
        if let Some(only) = items.pop() {
            match plain(only) {
                Ok(e) => return Ok((e, depth)),
                Err(only) => items.push(only),
            }
        }
    }
    node(wrap(items), span, depth + 1, placement)
}

/// "did you mean" for an unknown function, or the list of functions.
fn unknown_function_help(name: &str) -> String {
    let names = Func::ALL.map(Func::name);
    match crate::text::closest(name, names) {
        Some(f) => format!("did you mean `{f}`?"),
        None => format!(
            "the functions are {}",
            names
                .iter()
                .map(|n| format!("`{n}`"))
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}
