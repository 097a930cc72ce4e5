//! Builds the AST from pest's parse tree (a run of declaration chunks, parsed with the
//! grammar's fast rules → [`ast::Decl`]s), and converts the errors of the diagnostic rules
//! into [`SyntaxError`]s (`pest_error.rs`). This is the only file that sees `Pair<Rule>`.

use pest::Parser;
use pest::iterators::{Pair, Pairs};

use super::ast::{
    ArithOp, BoundExpr, Decl, DeclKind, Expr, ExprKind, Ident, Interval, Temporal1, Temporal2,
    UnitName,
};
use super::ast::{CmpOp, Role};
use super::error::{
    NameTooLong, NumberOutOfRange, ParserLimit, SyntaxError, TooDeeplyNested, UnexpectedToken,
};
use super::grammar::{Rule, StlParser};
use super::pest_error::{convert_error, hint};
use super::{KEYWORDS, MAX_NAME_BYTES};
use crate::span::Span;

/// Deepest syntax tree accepted (prefix operators, `->` chains and brackets all count).
/// Later passes recurse over the tree; this keeps them within a small stack.
pub(crate) const MAX_DEPTH: u32 = 128;

/// Precedence levels, lowest first (the table in docs/language.md); the steps of ten and
/// the binding rule are those of pest's `PrattParser`, which this replaces (the fast rules
/// give several operators one rule, told apart by their text).
const PREC_IFF: u32 = 10;
const PREC_IMPLIES: u32 = 20;
const PREC_OR: u32 = 30;
const PREC_AND: u32 = 40;
const PREC_TEMPORAL2: u32 = 50;
const PREC_NOT: u32 = 60;
const PREC_COMPARE: u32 = 70;
const PREC_ADD: u32 = 80;
const PREC_MUL: u32 = 90;
const PREC_NEG: u32 = 100;

/// An operator of the flat sequence in a `fast_expr`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Op {
    Not,
    Neg,
    Temporal1,
    Binary(BinOp),
    Temporal2,
}

/// The operators without an interval.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum BinOp {
    Iff,
    Implies,
    Or,
    And,
    Cmp(CmpOp),
    Arith(ArithOp),
}

impl Op {
    /// The operator a pair of the flat sequence is, if it is one.
    fn of(pair: &Pair<'_, Rule>) -> Option<Op> {
        Some(match pair.as_rule() {
            Rule::fast_not => Op::Not,
            Rule::fast_neg => Op::Neg,
            Rule::fast_temporal1 => Op::Temporal1,
            Rule::fast_temporal2 => Op::Temporal2,
            Rule::fast_binop => Op::Binary(match pair.as_str() {
                "<->" | "iff" => BinOp::Iff,
                "->" | "implies" => BinOp::Implies,
                "||" | "or" => BinOp::Or,
                "&&" | "and" => BinOp::And,
                "<" => BinOp::Cmp(CmpOp::Lt),
                "<=" => BinOp::Cmp(CmpOp::Le),
                ">" => BinOp::Cmp(CmpOp::Gt),
                ">=" => BinOp::Cmp(CmpOp::Ge),
                "==" => BinOp::Cmp(CmpOp::Eq),
                "+" => BinOp::Arith(ArithOp::Add),
                "-" => BinOp::Arith(ArithOp::Sub),
                "*" => BinOp::Arith(ArithOp::Mul),
                "/" => BinOp::Arith(ArithOp::Div),
                _ => return None,
            }),
            _ => return None,
        })
    }

    /// Binding power and, for infix operators, whether they associate to the right.
    fn prec(self) -> (u32, bool) {
        match self {
            Op::Not | Op::Temporal1 => (PREC_NOT, false),
            Op::Neg => (PREC_NEG, false),
            Op::Temporal2 => (PREC_TEMPORAL2, false),
            Op::Binary(b) => match b {
                BinOp::Iff => (PREC_IFF, false),
                BinOp::Implies => (PREC_IMPLIES, true),
                BinOp::Or => (PREC_OR, false),
                BinOp::And => (PREC_AND, false),
                BinOp::Cmp(_) => (PREC_COMPARE, false),
                BinOp::Arith(ArithOp::Add | ArithOp::Sub) => (PREC_ADD, false),
                BinOp::Arith(ArithOp::Mul | ArithOp::Div) => (PREC_MUL, false),
            },
        }
    }

    fn is_prefix(self) -> bool {
        matches!(self, Op::Not | Op::Neg | Op::Temporal1)
    }
}

/// A node and the depth of the tree below it.
type Built = Result<(Expr, u32), Failed>;

/// A builder error, boxed: results are moved up every level of the tree, and the error is
/// much larger than a node.
type Failed = Box<SyntaxError>;

/// The flat operator sequence of a `fast_expr`.
type Seq<'i> = std::iter::Peekable<Pairs<'i, Rule>>;

/// Parses whole chunks `text` (comments blanked) that start at byte `base` of the file
/// with the fast rules, pushing each declaration or its builder error. `Err(())`, with
/// nothing pushed, when pest rejects the text: the caller then parses chunk by chunk.
pub(crate) fn parse_run(
    text: &str,
    base: usize,
    decls: &mut Vec<Decl>,
    errors: &mut Vec<SyntaxError>,
) -> Result<(), ()> {
    let ctx = Ctx { base };
    let pairs = StlParser::parse(Rule::fast_decls, text).map_err(|_| ())?;
    for pair in pairs {
        if pair.as_rule() != Rule::EOI {
            match ctx.decl(pair) {
                Ok(d) => decls.push(d),
                Err(e) => errors.push(*e),
            }
        }
    }
    Ok(())
}

/// Parses one declaration chunk `text` that starts at byte `base` of a file of `file_len`
/// bytes. `Ok(None)` for a chunk with no declaration (only comments). When the fast rules
/// reject it, the diagnostic rules (`decl_chunk`) say why.
pub(crate) fn parse_decl(
    text: &str,
    base: usize,
    file_len: usize,
) -> Result<Option<Decl>, SyntaxError> {
    let mut decls = Vec::with_capacity(1);
    let mut errors = Vec::new();
    if parse_run(text, base, &mut decls, &mut errors).is_ok() {
        return match errors.pop() {
            Some(e) => Err(e),
            None => Ok(decls.pop()),
        };
    }
    match StlParser::parse(Rule::decl_chunk, text) {
        Err(e) => Err(convert_error(&e, text, base, file_len)),
        // The two rule sets accept the same language; this would be a grammar bug.
        Ok(_) => Err(*malformed(Span::new(base, base + text.len()))),
    }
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
fn malformed(at: Span) -> Failed {
    Box::new(
        ParserLimit {
            reason: "unexpected parse tree (please report this as a bug)".to_owned(),
            at,
        }
        .into(),
    )
}

/// The next child, which the grammar promises.
fn child<'i>(inner: &mut Pairs<'i, Rule>, at: Span) -> Result<Pair<'i, Rule>, Failed> {
    inner.next().ok_or_else(|| malformed(at))
}

impl Ctx {
    fn span(&self, pair: &Pair<'_, Rule>) -> Span {
        let s = pair.as_span();
        Span::new(self.base + s.start(), self.base + s.end())
    }

    /// A unit as written; an overlong one is refused (see [`MAX_NAME_BYTES`]).
    fn unit(&self, pair: &Pair<'_, Rule>) -> Result<UnitName, Failed> {
        self.not_too_long(pair, "a unit", "unit symbol")?;
        Ok(UnitName {
            span: self.span(pair),
        })
    }

    fn not_too_long(
        &self,
        pair: &Pair<'_, Rule>,
        what: &'static str,
        what_short: &'static str,
    ) -> Result<(), Failed> {
        let len = pair.as_str().len();
        if len > MAX_NAME_BYTES {
            return Err(Box::new(
                NameTooLong {
                    what,
                    what_short,
                    len,
                    limit: MAX_NAME_BYTES,
                    at: self.span(pair),
                }
                .into(),
            ));
        }
        Ok(())
    }

    /// A name; keywords are rejected here rather than by a look-ahead in the grammar.
    fn ident(&self, pair: &Pair<'_, Rule>, expected: &str) -> Result<Ident, Failed> {
        self.not_too_long(pair, "a name", "name")?;
        let text = pair.as_str();
        if KEYWORDS.contains(&text) {
            return Err(Box::new(
                UnexpectedToken {
                    expected: expected.to_owned(),
                    found: format!("`{text}`"),
                    at: self.span(pair),
                    help: hint(text, "", expected),
                }
                .into(),
            ));
        }
        Ok(Ident {
            span: self.span(pair),
        })
    }

    /// A declaration: its keyword, then the parts in source order (errors are reported for
    /// the first part that has one).
    fn decl(&self, pair: Pair<'_, Rule>) -> Result<Decl, Failed> {
        let span = self.span(&pair);
        let rule = pair.as_rule();
        let mut inner = pair.into_inner();
        let keyword = child(&mut inner, span)?.as_rule();
        if rule == Rule::fast_period {
            let body = self.expr(child(&mut inner, span)?)?.0;
            return Ok(Decl {
                kind: DeclKind::Period(body),
                span,
            });
        }
        if rule == Rule::fast_unit_decl {
            let name = self.unit(&child(&mut inner, span)?)?;
            let value = self.expr(child(&mut inner, span)?)?.0;
            return Ok(Decl {
                kind: DeclKind::Unit { name, value },
                span,
            });
        }
        let name = self.ident(&child(&mut inner, span)?, "a name")?;
        let kind = match rule {
            Rule::fast_signal => {
                let role = match keyword {
                    Rule::kw_input => Role::Input,
                    Rule::kw_output => Role::Output,
                    Rule::kw_state => Role::State,
                    Rule::kw_disturbance => Role::Disturbance,
                    _ => return Err(malformed(span)),
                };
                let mut unit = None;
                let mut range = None;
                while let Some(p) = inner.next() {
                    match p.as_rule() {
                        Rule::fast_unit => unit = Some(self.unit(&p)?),
                        Rule::kw_in => {
                            let lo = self.expr(child(&mut inner, span)?)?.0;
                            let hi = self.expr(child(&mut inner, span)?)?.0;
                            range = Some((lo, hi));
                        }
                        _ => return Err(malformed(span)),
                    }
                }
                DeclKind::Signal {
                    role,
                    name,
                    unit,
                    range,
                }
            }
            Rule::fast_value => {
                let mut p = child(&mut inner, span)?;
                let mut unit = None;
                if p.as_rule() == Rule::fast_unit {
                    unit = Some(self.unit(&p)?);
                    p = child(&mut inner, span)?;
                }
                DeclKind::Value {
                    overridable: keyword == Rule::kw_param,
                    name,
                    unit,
                    value: self.expr(p)?.0,
                }
            }
            Rule::fast_let => DeclKind::Let {
                name,
                body: self.expr(child(&mut inner, span)?)?.0,
            },
            Rule::fast_spec => DeclKind::Spec {
                name,
                body: self.expr(child(&mut inner, span)?)?.0,
            },
            _ => return Err(malformed(span)),
        };
        Ok(Decl { kind, span })
    }

    /// A `fast_expr` pair: a flat operator sequence, given structure by precedence.
    fn expr(&self, pair: Pair<'_, Rule>) -> Built {
        let span = self.span(&pair);
        let inner = pair.into_inner();
        // Parsing recurses once per prefix operator and per right-associative `->`; bound
        // that before running it. Each such operator takes at least one byte, so short
        // expressions need no count.
        if span.len() > MAX_DEPTH as usize {
            let recursive_ops = inner
                .clone()
                .filter(|p| match p.as_rule() {
                    Rule::fast_not | Rule::fast_neg | Rule::fast_temporal1 => true,
                    Rule::fast_binop => matches!(p.as_str(), "->" | "implies"),
                    _ => false,
                })
                .count();
            if recursive_ops > MAX_DEPTH as usize {
                return Err(too_deep(span));
            }
        }
        if inner.len() == 1 {
            // A lone operand (most interval bounds): nothing to order.
            let only = inner.peek().ok_or_else(|| malformed(span))?;
            return self.primary(only);
        }
        let mut seq = inner.peekable();
        let built = self.climb(&mut seq, 0, span)?;
        if built.1 > MAX_DEPTH {
            return Err(too_deep(span));
        }
        Ok(built)
    }

    /// Pratt parsing of `seq` down to binding power `rbp` (pest's `PrattParser::expr`).
    fn climb(&self, seq: &mut Seq<'_>, rbp: u32, at: Span) -> Built {
        let first = seq.next().ok_or_else(|| malformed(at))?;
        let mut lhs = match Op::of(&first) {
            Some(op) if op.is_prefix() => {
                let rhs = self.climb(seq, op.prec().0 - 1, at)?;
                self.prefix(first, op, rhs)?
            }
            Some(_) => return Err(malformed(at)),
            None => self.primary(first)?,
        };
        while let Some(next) = seq.peek() {
            let op = Op::of(next).ok_or_else(|| malformed(at))?;
            let (prec, right) = op.prec();
            if rbp >= prec {
                break;
            }
            if op.is_prefix() {
                return Err(malformed(at));
            }
            let op_pair = seq.next().ok_or_else(|| malformed(at))?;
            let rhs = self.climb(seq, if right { prec - 1 } else { prec }, at)?;
            lhs = self.infix(lhs, op_pair, op, rhs)?;
        }
        Ok(lhs)
    }

    fn primary(&self, pair: Pair<'_, Rule>) -> Built {
        let span = self.span(&pair);
        let kind = match pair.as_rule() {
            Rule::fast_literal => {
                let mut inner = pair.into_inner();
                let digits = inner.next().ok_or_else(|| malformed(span))?;
                let text = digits.as_str();
                let value = text.parse::<f64>().map_err(|_| malformed(span))?;
                if !value.is_finite() {
                    return Err(Box::new(
                        NumberOutOfRange {
                            text: text.to_owned(),
                            at: self.span(&digits),
                        }
                        .into(),
                    ));
                }
                ExprKind::Number {
                    value,
                    digits: self.span(&digits),
                    unit: inner.next().map(|u| self.unit(&u)).transpose()?,
                }
            }
            Rule::fast_ident => match pair.as_str() {
                "true" => ExprKind::Bool(true),
                "false" => ExprKind::Bool(false),
                _ => ExprKind::Name(self.ident(&pair, "an expression")?),
            },
            Rule::fast_paren => {
                let inner = pair.into_inner().next().ok_or_else(|| malformed(span))?;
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

    /// The interval of a temporal operator pair (keyword, then `fast_interval`), and the
    /// keyword's first letter.
    fn interval(&self, op: Pair<'_, Rule>) -> Result<(Interval, u32, u8), Failed> {
        let at = self.span(&op);
        let mut inner = op.into_inner();
        let keyword = child(&mut inner, at)?.as_str().bytes().next().unwrap_or(0);
        let pair = child(&mut inner, at)?;
        let span = self.span(&pair);
        let mut bounds = pair.into_inner();
        let lo = child(&mut bounds, span)?;
        let hi = child(&mut bounds, span)?;
        let (lo, d1) = self.bound(lo)?;
        let (hi, d2) = self.bound(hi)?;
        Ok((Interval { lo, hi, span }, d1.max(d2), keyword))
    }

    fn bound(&self, pair: Pair<'_, Rule>) -> Result<(BoundExpr, u32), Failed> {
        match pair.as_rule() {
            Rule::kw_end => Ok((BoundExpr::End(self.span(&pair)), 1)),
            Rule::fast_expr => self.expr(pair).map(|(e, d)| (BoundExpr::Expr(e), d)),
            _ => Err(malformed(self.span(&pair))),
        }
    }

    fn prefix(&self, op_pair: Pair<'_, Rule>, op: Op, (body, depth): (Expr, u32)) -> Built {
        let span = self.span(&op_pair).merge(body.span);
        let body = Box::new(body);
        let (kind, depth) = match op {
            Op::Not => (ExprKind::Not(body), depth),
            Op::Neg => (ExprKind::Neg(body), depth),
            _ => {
                let (interval, d, keyword) = self.interval(op_pair)?;
                let op1 = match keyword {
                    b'a' => Temporal1::Always,
                    b'e' => Temporal1::Eventually,
                    b'h' => Temporal1::Historically,
                    b'o' => Temporal1::Once,
                    _ => return Err(malformed(span)),
                };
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

    fn infix(
        &self,
        (lhs, dl): (Expr, u32),
        op_pair: Pair<'_, Rule>,
        op: Op,
        (rhs, dr): (Expr, u32),
    ) -> Built {
        let span = lhs.span.merge(rhs.span);
        let depth = dl.max(dr + 1);
        let kind = match op {
            Op::Binary(BinOp::Arith(aop)) => arith_chain(lhs, aop, rhs),
            Op::Binary(BinOp::Cmp(cop)) => compare(lhs, cop, self.span(&op_pair), rhs),
            Op::Binary(BinOp::And) => match lhs.kind {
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
            Op::Binary(BinOp::Or) => match lhs.kind {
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
            Op::Binary(BinOp::Implies) => ExprKind::Implies(Box::new(lhs), Box::new(rhs)),
            Op::Binary(BinOp::Iff) => ExprKind::Iff(Box::new(lhs), Box::new(rhs)),
            Op::Temporal2 => {
                let (interval, d, keyword) = self.interval(op_pair)?;
                let op2 = match keyword {
                    b'u' => Temporal2::Until,
                    b'r' => Temporal2::Release,
                    b's' => Temporal2::Since,
                    _ => return Err(malformed(span)),
                };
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
            Op::Not | Op::Neg | Op::Temporal1 => return Err(malformed(span)),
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

fn compare(lhs: Expr, op: CmpOp, op_at: Span, rhs: Expr) -> ExprKind {
    ExprKind::Compare {
        lhs: Box::new(lhs),
        op,
        op_at,
        rhs: Box::new(rhs),
    }
}

fn too_deep(at: Span) -> Failed {
    Box::new(
        TooDeeplyNested {
            limit: MAX_DEPTH as usize,
            at,
        }
        .into(),
    )
}
