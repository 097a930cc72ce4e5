//! Builds the AST from pest's parse tree (one declaration chunk → [`ast::Decl`]), and
//! converts pest's errors into [`SyntaxError`]s. This is the only file that sees `Pair<Rule>`.

use std::sync::LazyLock;

use pest::Parser;
use pest::error::{ErrorVariant, InputLocation};
use pest::iterators::Pair;
use pest::pratt_parser::{Assoc, Op, PrattParser};

use super::KEYWORDS;
use super::ast::{
    ArithOp, BoundExpr, Decl, DeclKind, Expr, ExprKind, Ident, Interval, Temporal1, Temporal2,
    UnitName,
};
use super::error::{NumberOutOfRange, ParserLimit, SyntaxError, TooDeeplyNested, UnexpectedToken};
use super::grammar::{Rule, StlParser, rule_name};
use crate::hir::{CmpOp, Role};
use crate::span::Span;

/// Deepest syntax tree accepted (prefix operators, `->` chains and brackets all count).
/// Later passes recurse over the tree; this keeps them within a small stack.
pub(crate) const MAX_DEPTH: u32 = 128;

/// Operator precedence, lowest first (the table in docs/language.md).
static PRATT: LazyLock<PrattParser<Rule>> = LazyLock::new(|| {
    PrattParser::new()
        .op(Op::infix(Rule::iff_op, Assoc::Left))
        .op(Op::infix(Rule::implies_op, Assoc::Right))
        .op(Op::infix(Rule::or_op, Assoc::Left))
        .op(Op::infix(Rule::and_op, Assoc::Left))
        .op(Op::infix(Rule::until_op, Assoc::Left)
            | Op::infix(Rule::release_op, Assoc::Left)
            | Op::infix(Rule::since_op, Assoc::Left))
        .op(Op::prefix(Rule::not_op)
            | Op::prefix(Rule::always_op)
            | Op::prefix(Rule::eventually_op)
            | Op::prefix(Rule::historically_op)
            | Op::prefix(Rule::once_op))
        .op(Op::infix(Rule::lt_op, Assoc::Left)
            | Op::infix(Rule::le_op, Assoc::Left)
            | Op::infix(Rule::gt_op, Assoc::Left)
            | Op::infix(Rule::ge_op, Assoc::Left)
            | Op::infix(Rule::eq_op, Assoc::Left))
        .op(Op::infix(Rule::add_op, Assoc::Left) | Op::infix(Rule::sub_op, Assoc::Left))
        .op(Op::infix(Rule::mul_op, Assoc::Left) | Op::infix(Rule::div_op, Assoc::Left))
        .op(Op::prefix(Rule::neg_op))
});

/// A node and the depth of the tree below it.
type Built = Result<(Expr, u32), SyntaxError>;

/// Parses one declaration chunk `text` that starts at byte `base` of a file of `file_len`
/// bytes. `Ok(None)` for a chunk with no declaration (only comments).
pub(crate) fn parse_decl(
    text: &str,
    base: usize,
    file_len: usize,
) -> Result<Option<Decl>, SyntaxError> {
    let ctx = Ctx { base };
    let pairs = StlParser::parse(Rule::decl_chunk, text)
        .map_err(|e| convert_error(&e, text, base, file_len))?;
    for pair in pairs {
        if pair.as_rule() != Rule::EOI {
            return ctx.decl(pair).map(Some);
        }
    }
    Ok(None)
}

/// Parses a whole string as one literal (`1200 s`): the value and the unit text.
pub(crate) fn parse_literal(text: &str) -> Option<(f64, Option<&str>)> {
    let pairs = StlParser::parse(Rule::time_literal, text).ok()?;
    let literal = pairs.flatten().find(|p| p.as_rule() == Rule::literal)?;
    let mut inner = literal.into_inner();
    let value = inner.next()?.as_str().parse::<f64>().ok()?;
    Some((value, inner.next().map(|u| u.as_str())))
}

/// Building state: the offset of the chunk in the file.
struct Ctx {
    base: usize,
}

/// An error for a parse tree that does not have the shape the grammar promises.
fn malformed(at: Span) -> SyntaxError {
    ParserLimit {
        reason: "unexpected parse tree (please report this as a bug)".to_owned(),
        at,
    }
    .into()
}

impl Ctx {
    fn span(&self, pair: &Pair<'_, Rule>) -> Span {
        let s = pair.as_span();
        Span::new(self.base + s.start(), self.base + s.end())
    }

    /// A name; keywords are rejected here rather than by a look-ahead in the grammar.
    fn ident(&self, pair: &Pair<'_, Rule>, expected: &str) -> Result<Ident, SyntaxError> {
        let text = pair.as_str();
        if KEYWORDS.contains(&text) {
            return Err(UnexpectedToken {
                expected: expected.to_owned(),
                found: format!("`{text}`"),
                at: self.span(pair),
                help: hint(text, "", expected),
            }
            .into());
        }
        Ok(Ident {
            span: self.span(pair),
        })
    }

    fn decl(&self, pair: Pair<'_, Rule>) -> Result<Decl, SyntaxError> {
        let span = self.span(&pair);
        let rule = pair.as_rule();
        let mut role = None;
        let mut name = None;
        let mut unit = None;
        let mut range = None;
        let mut body = None;
        for p in pair.into_inner() {
            match p.as_rule() {
                Rule::role => role = p.into_inner().next().map(|k| k.as_rule()),
                Rule::ident => name = Some(self.ident(&p, "a name")?),
                Rule::unit_annot => {
                    unit = p
                        .into_inner()
                        .find(|u| u.as_rule() == Rule::unit)
                        .map(|u| UnitName {
                            span: self.span(&u),
                        });
                }
                Rule::range => {
                    let mut exprs = p.into_inner().filter(|e| e.as_rule() == Rule::expr);
                    let (Some(lo), Some(hi)) = (exprs.next(), exprs.next()) else {
                        return Err(malformed(span));
                    };
                    range = Some((self.expr(lo)?.0, self.expr(hi)?.0));
                }
                Rule::expr => body = Some(self.expr(p)?.0),
                _ => {}
            }
        }
        let kind = match (rule, name, body) {
            (Rule::period_decl, _, Some(e)) => DeclKind::Period(e),
            (Rule::signal_decl, Some(name), _) => DeclKind::Signal {
                role: match role {
                    Some(Rule::kw_input) => Role::Input,
                    Some(Rule::kw_output) => Role::Output,
                    Some(Rule::kw_state) => Role::State,
                    Some(Rule::kw_disturbance) => Role::Disturbance,
                    _ => return Err(malformed(span)),
                },
                name,
                unit,
                range,
            },
            (Rule::param_decl | Rule::const_decl, Some(name), Some(value)) => DeclKind::Value {
                overridable: rule == Rule::param_decl,
                name,
                unit,
                value,
            },
            (Rule::let_decl, Some(name), Some(body)) => DeclKind::Let { name, body },
            (Rule::spec_decl, Some(name), Some(body)) => DeclKind::Spec { name, body },
            _ => return Err(malformed(span)),
        };
        Ok(Decl { kind, span })
    }

    /// An `expr` pair: a flat operator sequence, given structure by the Pratt parser.
    fn expr(&self, pair: Pair<'_, Rule>) -> Built {
        let span = self.span(&pair);
        // The Pratt parser recurses once per prefix operator and per right-associative
        // `->`; bound that before running it.
        // Each such operator takes at least one byte, so short expressions need no count.
        let short = span.len() <= MAX_DEPTH as usize;
        let recursive_ops = if short {
            0
        } else {
            pair.clone()
                .into_inner()
                .filter(|p| {
                    matches!(
                        p.as_rule(),
                        Rule::not_op
                            | Rule::neg_op
                            | Rule::always_op
                            | Rule::eventually_op
                            | Rule::historically_op
                            | Rule::once_op
                            | Rule::implies_op
                    )
                })
                .count()
        };
        if recursive_ops > MAX_DEPTH as usize {
            return Err(too_deep(span));
        }
        let mut inner = pair.clone().into_inner();
        if let (Some(only), None) = (inner.next(), inner.next()) {
            // A lone operand (most interval bounds): no operators to order, and the Pratt
            // parser's boxed closures would cost more than the operand itself.
            return self.primary(only);
        }
        let built = PRATT
            .map_primary(|p| self.primary(p))
            .map_prefix(|op, rhs| self.prefix(op, rhs?))
            .map_infix(|lhs, op, rhs| self.infix(lhs?, op, rhs?))
            .parse(pair.into_inner())?;
        if built.1 > MAX_DEPTH {
            return Err(too_deep(span));
        }
        Ok(built)
    }

    fn primary(&self, pair: Pair<'_, Rule>) -> Built {
        let span = self.span(&pair);
        let kind = match pair.as_rule() {
            Rule::literal => {
                let mut inner = pair.into_inner();
                let digits = inner.next().ok_or_else(|| malformed(span))?;
                let text = digits.as_str();
                let value = text.parse::<f64>().map_err(|_| malformed(span))?;
                if !value.is_finite() {
                    return Err(NumberOutOfRange {
                        text: text.to_owned(),
                        at: self.span(&digits),
                    }
                    .into());
                }
                ExprKind::Number {
                    value,
                    digits: self.span(&digits),
                    unit: inner.next().map(|u| UnitName {
                        span: self.span(&u),
                    }),
                }
            }
            Rule::ident => match pair.as_str() {
                "true" => ExprKind::Bool(true),
                "false" => ExprKind::Bool(false),
                _ => ExprKind::Name(self.ident(&pair, "an expression")?),
            },
            Rule::paren => {
                let inner = pair
                    .into_inner()
                    .find(|p| p.as_rule() == Rule::expr)
                    .ok_or_else(|| malformed(span))?;
                let (e, d) = self.expr(inner)?;
                return Ok((
                    Expr {
                        kind: ExprKind::Paren(Box::new(e)),
                        span,
                    },
                    d + 1,
                ));
            }
            _ => return Err(malformed(span)),
        };
        Ok((Expr { kind, span }, 1))
    }

    fn interval(&self, op: Pair<'_, Rule>) -> Result<(Interval, u32), SyntaxError> {
        let at = self.span(&op);
        let pair = op
            .into_inner()
            .find(|p| p.as_rule() == Rule::interval)
            .ok_or_else(|| malformed(at))?;
        let span = self.span(&pair);
        let mut bounds = pair.into_inner().filter(|p| p.as_rule() == Rule::bound);
        let (Some(lo), Some(hi)) = (bounds.next(), bounds.next()) else {
            return Err(malformed(span));
        };
        let (lo, d1) = self.bound(lo)?;
        let (hi, d2) = self.bound(hi)?;
        Ok((Interval { lo, hi, span }, d1.max(d2)))
    }

    fn bound(&self, pair: Pair<'_, Rule>) -> Result<(BoundExpr, u32), SyntaxError> {
        let span = self.span(&pair);
        let inner = pair.into_inner().next().ok_or_else(|| malformed(span))?;
        match inner.as_rule() {
            Rule::kw_end => Ok((BoundExpr::End(self.span(&inner)), 1)),
            Rule::expr => self.expr(inner).map(|(e, d)| (BoundExpr::Expr(e), d)),
            _ => Err(malformed(span)),
        }
    }

    fn prefix(&self, op: Pair<'_, Rule>, (body, depth): (Expr, u32)) -> Built {
        let span = self.span(&op).merge(body.span);
        let body = Box::new(body);
        let (kind, depth) = match op.as_rule() {
            Rule::not_op => (ExprKind::Not(body), depth),
            Rule::neg_op => (ExprKind::Neg(body), depth),
            rule => {
                let op1 = match rule {
                    Rule::always_op => Temporal1::Always,
                    Rule::eventually_op => Temporal1::Eventually,
                    Rule::historically_op => Temporal1::Historically,
                    Rule::once_op => Temporal1::Once,
                    _ => return Err(malformed(span)),
                };
                let (interval, d) = self.interval(op)?;
                (
                    ExprKind::Temporal1 {
                        op: op1,
                        interval: Box::new(interval),
                        body,
                    },
                    depth.max(d),
                )
            }
        };
        Ok((Expr { kind, span }, depth + 1))
    }

    fn infix(&self, (lhs, dl): (Expr, u32), op: Pair<'_, Rule>, (rhs, dr): (Expr, u32)) -> Built {
        let span = lhs.span.merge(rhs.span);
        let depth = dl.max(dr + 1);
        let kind = match op.as_rule() {
            Rule::add_op => arith_chain(lhs, ArithOp::Add, rhs),
            Rule::sub_op => arith_chain(lhs, ArithOp::Sub, rhs),
            Rule::mul_op => arith_chain(lhs, ArithOp::Mul, rhs),
            Rule::div_op => arith_chain(lhs, ArithOp::Div, rhs),
            Rule::lt_op => compare(lhs, CmpOp::Lt, rhs),
            Rule::le_op => compare(lhs, CmpOp::Le, rhs),
            Rule::gt_op => compare(lhs, CmpOp::Gt, rhs),
            Rule::ge_op => compare(lhs, CmpOp::Ge, rhs),
            Rule::eq_op => compare(lhs, CmpOp::Eq, rhs),
            Rule::and_op => match lhs.kind {
                ExprKind::And(mut v) => {
                    v.push(rhs);
                    ExprKind::And(v)
                }
                kind => ExprKind::And(vec![
                    Expr {
                        kind,
                        span: lhs.span,
                    },
                    rhs,
                ]),
            },
            Rule::or_op => match lhs.kind {
                ExprKind::Or(mut v) => {
                    v.push(rhs);
                    ExprKind::Or(v)
                }
                kind => ExprKind::Or(vec![
                    Expr {
                        kind,
                        span: lhs.span,
                    },
                    rhs,
                ]),
            },
            Rule::implies_op => ExprKind::Implies(Box::new(lhs), Box::new(rhs)),
            Rule::iff_op => ExprKind::Iff(Box::new(lhs), Box::new(rhs)),
            rule @ (Rule::until_op | Rule::release_op | Rule::since_op) => {
                let op2 = match rule {
                    Rule::until_op => Temporal2::Until,
                    Rule::release_op => Temporal2::Release,
                    _ => Temporal2::Since,
                };
                let (interval, d) = self.interval(op)?;
                return Ok((
                    Expr {
                        kind: ExprKind::Temporal2 {
                            op: op2,
                            interval: Box::new(interval),
                            lhs: Box::new(lhs),
                            rhs: Box::new(rhs),
                        },
                        span,
                    },
                    depth.max(d + 1),
                ));
            }
            _ => return Err(malformed(span)),
        };
        Ok((Expr { kind, span }, depth))
    }
}

/// `lhs aop rhs`, extending `lhs` when it is a chain of the same precedence level, so that
/// long sums stay flat.
fn arith_chain(lhs: Expr, aop: ArithOp, rhs: Expr) -> ExprKind {
    let additive = |o: ArithOp| matches!(o, ArithOp::Add | ArithOp::Sub);
    match lhs.kind {
        ExprKind::Arith { first, mut rest }
            if rest
                .first()
                .is_some_and(|(o, _)| additive(*o) == additive(aop)) =>
        {
            rest.push((aop, rhs));
            ExprKind::Arith { first, rest }
        }
        kind => ExprKind::Arith {
            first: Box::new(Expr {
                kind,
                span: lhs.span,
            }),
            rest: vec![(aop, rhs)],
        },
    }
}

fn compare(lhs: Expr, op: CmpOp, rhs: Expr) -> ExprKind {
    ExprKind::Compare {
        lhs: Box::new(lhs),
        op,
        rhs: Box::new(rhs),
    }
}

fn too_deep(at: Span) -> SyntaxError {
    TooDeeplyNested {
        limit: MAX_DEPTH as usize,
        at,
    }
    .into()
}

/// The one conversion of pest errors: location to [`Span`], expected rules named by
/// [`rule_name`], the offending token quoted, and a help line for common mistakes.
fn convert_error(
    e: &pest::error::Error<Rule>,
    text: &str,
    base: usize,
    file_len: usize,
) -> SyntaxError {
    let pos = match e.location {
        InputLocation::Pos(p) => p,
        InputLocation::Span((s, _)) => s,
    };
    let positives = match &e.variant {
        ErrorVariant::ParsingError { positives, .. } => positives,
        ErrorVariant::CustomError { message } => {
            return ParserLimit {
                reason: message.clone(),
                at: Span::new(base, base + text.len()),
            }
            .into();
        }
    };
    let mut expected: Vec<&'static str> = Vec::new();
    for name in positives.iter().map(|r| rule_name(*r)) {
        if !expected.contains(&name) {
            expected.push(name);
        }
    }
    // "an expression" subsumes its parts, and "a declaration" the end of the file.
    if expected.contains(&"an expression") {
        expected.retain(|e| !matches!(*e, "a name" | "a number"));
    }
    if expected.contains(&"a declaration") {
        expected.retain(|e| *e != "end of file");
    }
    let expected = match expected.split_last() {
        None => "something else".to_owned(),
        Some((last, [])) => (*last).to_owned(),
        Some((last, init)) => format!("{} or {last}", init.join(", ")),
    };
    let rest = text.get(pos..).unwrap_or("");
    let token = token_at(rest);
    let at_file_end = base + pos >= file_len;
    let (found, len) = match token {
        Some(t) => (format!("`{t}`"), t.len()),
        None if at_file_end => ("end of file".to_owned(), 0),
        None => ("end of declaration".to_owned(), 0),
    };
    let before = text.get(..pos).unwrap_or("");
    let help = hint(token.unwrap_or(""), before, &expected);
    UnexpectedToken {
        expected,
        found,
        at: Span::new(base + pos, base + pos + len),
        help,
    }
    .into()
}

/// The token that starts `rest` (a word, a number, or an operator of one or two characters).
fn token_at(rest: &str) -> Option<&str> {
    let first = rest.chars().next()?;
    let end = if first.is_alphanumeric() || first == '_' || first == '.' {
        rest.find(|c: char| !(c.is_alphanumeric() || c == '_' || c == '.'))
            .unwrap_or(rest.len())
    } else {
        const TWO: [&str; 9] = ["!=", "==", "<=", ">=", "->", "&&", "||", "/*", "//"];
        if TWO.iter().any(|t| rest.starts_with(t)) {
            2
        } else {
            first.len_utf8()
        }
    };
    rest.get(..end)
}

/// A help line for a common mistake, from the offending token and the text before it.
fn hint(token: &str, before: &str, expected: &str) -> Option<String> {
    let prev_word: &str = before
        .trim_end()
        .rsplit(|c: char| !(c.is_alphanumeric() || c == '_'))
        .next()
        .unwrap_or("");
    let temporal = match prev_word {
        "G" => Some("always"),
        "F" => Some("eventually"),
        "H" => Some("historically"),
        "O" | "P" => Some("once"),
        "U" => Some("until"),
        "R" => Some("release"),
        "S" => Some("since"),
        _ => None,
    };
    match token {
        "[" if temporal.is_some() => temporal.map(|w| {
            format!("temporal operators are words: write `{w}[a, b]` instead of `{prev_word}[a, b]`")
        }),
        "!=" => Some("`!=` is not supported; write `x < a || x > a`".to_owned()),
        "=" => Some("comparisons use `==`; `=` only names a declaration".to_owned()),
        "&" => Some("conjunction is written `&&` or `and`".to_owned()),
        "|" => Some("disjunction is written `||` or `or`".to_owned()),
        t if KEYWORDS.contains(&t) && expected == "a name" => {
            Some(format!("`{t}` is a reserved word; choose another name"))
        }
        "end" => Some("`end` may only be the upper bound of an interval, e.g. `always[0 s, end]`".to_owned()),
        t if expected.contains("`;`") && KEYWORDS.contains(&t) => {
            Some("the previous declaration is probably missing its `;`".to_owned())
        }
        _ if expected == "a declaration" => Some(
            "a declaration starts with `period`, `input`, `output`, `state`, `disturbance`, `param`, `const`, `let` or `spec`"
                .to_owned(),
        ),
        _ => None,
    }
}
