//! The canonical printer (AST + comments → formatted text) behind `stlc fmt`, and a
//! span-free structural dump of the AST (to compare two parses "modulo spans").
//!
//! Layout: one declaration per line, single spaces around binary operators, `!`, `&&`,
//! `||`, `->`, `<->` for the word operators, parentheses exactly as written. Comments are
//! kept: a comment on the line of a declaration stays after it, others stay on their own
//! lines; a run of blank lines becomes one. A declaration with a comment inside it is kept
//! verbatim, because there is no faithful place to move that comment to.

use std::fmt::Write;

use super::Parsed;
use super::ast::{ArithOp, BoundExpr, Decl, DeclKind, Expr, ExprKind, File, Interval};
use super::ast::{CmpOp, Role};
use crate::span::Span;

/// Formats a parsed file (which must have no syntax errors) in canonical form.
pub fn format(text: &str, parsed: &Parsed) -> String {
    let p = Printer { text };
    // Items in source order: declarations and the comments outside them.
    let mut items: Vec<(Span, Option<&Decl>)> = Vec::new();
    let mut decls = parsed.file.decls.iter().peekable();
    for c in &parsed.comments {
        while let Some(d) = decls.next_if(|d| d.span.start < c.span.start) {
            items.push((d.span, Some(d)));
        }
        let inside = items
            .last()
            .is_some_and(|(s, d)| d.is_some() && c.span.start < s.end);
        if !inside {
            items.push((c.span, None));
        }
    }
    items.extend(decls.map(|d| (d.span, Some(d))));

    // Lines of output: code and an optional trailing comment; `None` is a blank line.
    let mut lines: Vec<Option<(String, String)>> = Vec::new();
    let mut last_end = 0usize;
    for (span, decl) in items {
        let gap = text.get(last_end..span.start as usize).unwrap_or("");
        let newlines = gap.matches('\n').count();
        let trailing = decl.is_none() && newlines == 0;
        match lines.last_mut() {
            Some(Some((_, comment))) if trailing => {
                if !comment.is_empty() {
                    comment.push(' ');
                }
                comment.push_str(p.src(span).trim_end());
                last_end = span.end as usize;
                continue;
            }
            Some(_) if newlines >= 2 => lines.push(None),
            _ => {}
        }
        let mut code = String::new();
        match decl {
            Some(d) if has_comment_inside(parsed, d.span) => code.push_str(p.src(d.span)),
            Some(d) => p.decl(&mut code, d),
            None => code.push_str(p.src(span).trim_end()),
        }
        lines.push(Some((code, String::new())));
        last_end = span.end as usize;
    }
    render_lines(&lines, text.len())
}

/// Joins the lines, aligning the trailing comments of consecutive lines (as gofmt does).
fn render_lines(lines: &[Option<(String, String)>], capacity: usize) -> String {
    let mut out = String::with_capacity(capacity + capacity / 8);
    let mut i = 0;
    while let Some(line) = lines.get(i) {
        let Some((code, comment)) = line else {
            out.push('\n');
            i += 1;
            continue;
        };
        if comment.is_empty() {
            out.push_str(code);
            out.push('\n');
            i += 1;
            continue;
        }
        // The run of consecutive lines with trailing comments (single-line code only).
        let run: Vec<&(String, String)> = lines
            .get(i..)
            .unwrap_or(&[])
            .iter()
            .map_while(|l| {
                l.as_ref()
                    .filter(|(c, m)| !m.is_empty() && !c.contains('\n'))
            })
            .collect();
        let width = run
            .iter()
            .map(|(c, _)| c.chars().count())
            .max()
            .unwrap_or(0);
        if run.is_empty() {
            out.push_str(code);
            out.push(' ');
            out.push_str(comment);
            out.push('\n');
            i += 1;
            continue;
        }
        for (c, m) in &run {
            out.push_str(c);
            out.extend(std::iter::repeat_n(' ', width - c.chars().count() + 1));
            out.push_str(m);
            out.push('\n');
        }
        i += run.len();
    }
    out
}

fn has_comment_inside(parsed: &Parsed, span: Span) -> bool {
    let i = parsed
        .comments
        .partition_point(|c| c.span.start < span.start);
    parsed
        .comments
        .get(i)
        .is_some_and(|c| c.span.start < span.end)
}

/// A structural dump of the file without spans: names, units and numbers as values.
pub fn dump(text: &str, file: &File) -> String {
    let p = Printer { text };
    let mut out = String::new();
    for d in &file.decls {
        p.dump_decl(&mut out, d);
        out.push('\n');
    }
    out
}

struct Printer<'a> {
    text: &'a str,
}

impl Printer<'_> {
    fn src(&self, span: Span) -> &str {
        self.text
            .get(span.start as usize..span.end as usize)
            .unwrap_or("")
    }

    fn decl(&self, out: &mut String, d: &Decl) {
        match &d.kind {
            DeclKind::Period(e) => {
                out.push_str("period ");
                self.expr(out, e);
            }
            DeclKind::Signal {
                role,
                name,
                unit,
                range,
            } => {
                out.push_str(role_word(*role));
                out.push(' ');
                out.push_str(self.src(name.span));
                if let Some(u) = unit {
                    out.push_str(" : ");
                    out.push_str(self.src(u.span));
                }
                if let Some((lo, hi)) = range {
                    out.push_str(" in [");
                    self.expr(out, lo);
                    out.push_str(", ");
                    self.expr(out, hi);
                    out.push(']');
                }
            }
            DeclKind::Value {
                overridable,
                name,
                unit,
                value,
            } => {
                out.push_str(if *overridable { "param " } else { "const " });
                out.push_str(self.src(name.span));
                if let Some(u) = unit {
                    out.push_str(" : ");
                    out.push_str(self.src(u.span));
                }
                out.push_str(" = ");
                self.expr(out, value);
            }
            DeclKind::Unit { name, value } => {
                out.push_str("unit ");
                out.push_str(self.src(name.span));
                out.push_str(" = ");
                self.expr(out, value);
            }
            DeclKind::Let { name, body } | DeclKind::Spec { name, body } => {
                out.push_str(if matches!(d.kind, DeclKind::Let { .. }) {
                    "let "
                } else {
                    "spec "
                });
                out.push_str(self.src(name.span));
                out.push_str(" = ");
                self.expr(out, body);
            }
        }
        out.push(';');
    }

    fn expr(&self, out: &mut String, e: &Expr) {
        match &e.kind {
            ExprKind::Number { digits, unit, .. } => {
                out.push_str(self.src(*digits));
                if let Some(u) = unit {
                    out.push(' ');
                    out.push_str(self.src(u.span));
                }
            }
            ExprKind::Bool(b) => out.push_str(if *b { "true" } else { "false" }),
            ExprKind::Name(id) => out.push_str(self.src(id.span)),
            ExprKind::Paren(x) => {
                out.push('(');
                self.expr(out, x);
                out.push(')');
            }
            ExprKind::Neg(x) => {
                out.push('-');
                self.expr(out, x);
            }
            ExprKind::Not(x) => {
                out.push('!');
                self.expr(out, x);
            }
            ExprKind::Arith { first, rest } => {
                self.expr(out, first);
                for (op, x) in rest {
                    out.push_str(arith_word(*op));
                    self.expr(out, x);
                }
            }
            ExprKind::Compare { lhs, op, rhs, .. } => {
                self.expr(out, lhs);
                out.push_str(cmp_word(*op));
                self.expr(out, rhs);
            }
            ExprKind::And(xs) | ExprKind::Or(xs) => {
                let sep = if matches!(e.kind, ExprKind::And(_)) {
                    " && "
                } else {
                    " || "
                };
                for (i, x) in xs.iter().enumerate() {
                    if i > 0 {
                        out.push_str(sep);
                    }
                    self.expr(out, x);
                }
            }
            ExprKind::Implies(a, b) | ExprKind::Iff(a, b) => {
                self.expr(out, a);
                out.push_str(if matches!(e.kind, ExprKind::Implies(..)) {
                    " -> "
                } else {
                    " <-> "
                });
                self.expr(out, b);
            }
            ExprKind::Temporal1 { op, interval, body } => {
                out.push_str(op.keyword());
                self.interval(out, interval);
                out.push(' ');
                self.expr(out, body);
            }
            ExprKind::Temporal2 {
                op,
                interval,
                lhs,
                rhs,
            } => {
                self.expr(out, lhs);
                out.push(' ');
                out.push_str(op.keyword());
                self.interval(out, interval);
                out.push(' ');
                self.expr(out, rhs);
            }
        }
    }

    fn interval(&self, out: &mut String, iv: &Interval) {
        out.push('[');
        self.bound(out, &iv.lo);
        out.push_str(", ");
        self.bound(out, &iv.hi);
        out.push(']');
    }

    fn bound(&self, out: &mut String, b: &BoundExpr) {
        match b {
            BoundExpr::End(_) => out.push_str("end"),
            BoundExpr::Expr(e) => self.expr(out, e),
        }
    }

    fn dump_decl(&self, out: &mut String, d: &Decl) {
        match &d.kind {
            DeclKind::Period(e) => {
                out.push_str("(period ");
                self.dump(out, e);
            }
            DeclKind::Signal {
                role,
                name,
                unit,
                range,
            } => {
                let _ = write!(out, "({} {}", role_word(*role), self.src(name.span));
                if let Some(u) = unit {
                    let _ = write!(out, " :{}", self.src(u.span));
                }
                if let Some((lo, hi)) = range {
                    out.push_str(" (in ");
                    self.dump(out, lo);
                    out.push(' ');
                    self.dump(out, hi);
                    out.push(')');
                }
            }
            DeclKind::Value {
                overridable,
                name,
                unit,
                value,
            } => {
                let kw = if *overridable { "param" } else { "const" };
                let _ = write!(out, "({kw} {}", self.src(name.span));
                if let Some(u) = unit {
                    let _ = write!(out, " :{}", self.src(u.span));
                }
                out.push(' ');
                self.dump(out, value);
            }
            DeclKind::Unit { name, value } => {
                let _ = write!(out, "(unit {} ", self.src(name.span));
                self.dump(out, value);
            }
            DeclKind::Let { name, body } | DeclKind::Spec { name, body } => {
                let kw = if matches!(d.kind, DeclKind::Let { .. }) {
                    "let"
                } else {
                    "spec"
                };
                let _ = write!(out, "({kw} {} ", self.src(name.span));
                self.dump(out, body);
            }
        }
        out.push(')');
    }

    fn dump(&self, out: &mut String, e: &Expr) {
        let list = |p: &Self, out: &mut String, head: &str, xs: &[&Expr]| {
            let _ = write!(out, "({head}");
            for x in xs {
                out.push(' ');
                p.dump(out, x);
            }
            out.push(')');
        };
        match &e.kind {
            ExprKind::Number { value, unit, .. } => {
                let _ = write!(out, "{value:?}");
                if let Some(u) = unit {
                    let _ = write!(out, ":{}", self.src(u.span));
                }
            }
            ExprKind::Bool(b) => out.push_str(if *b { "true" } else { "false" }),
            ExprKind::Name(id) => out.push_str(self.src(id.span)),
            ExprKind::Paren(x) => list(self, out, "paren", &[x]),
            ExprKind::Neg(x) => list(self, out, "neg", &[x]),
            ExprKind::Not(x) => list(self, out, "not", &[x]),
            ExprKind::Arith { first, rest } => {
                out.push_str("(arith ");
                self.dump(out, first);
                for (op, x) in rest {
                    out.push_str(arith_word(*op));
                    self.dump(out, x);
                }
                out.push(')');
            }
            ExprKind::Compare { lhs, op, rhs, .. } => {
                list(self, out, cmp_word(*op).trim(), &[lhs, rhs])
            }
            ExprKind::And(xs) => list(self, out, "and", &xs.iter().collect::<Vec<_>>()),
            ExprKind::Or(xs) => list(self, out, "or", &xs.iter().collect::<Vec<_>>()),
            ExprKind::Implies(a, b) => list(self, out, "implies", &[a, b]),
            ExprKind::Iff(a, b) => list(self, out, "iff", &[a, b]),
            ExprKind::Temporal1 { op, interval, body } => {
                let _ = write!(out, "({}", op.keyword());
                self.dump_interval(out, interval);
                out.push(' ');
                self.dump(out, body);
                out.push(')');
            }
            ExprKind::Temporal2 {
                op,
                interval,
                lhs,
                rhs,
            } => {
                let _ = write!(out, "({}", op.keyword());
                self.dump_interval(out, interval);
                out.push(' ');
                self.dump(out, lhs);
                out.push(' ');
                self.dump(out, rhs);
                out.push(')');
            }
        }
    }

    fn dump_interval(&self, out: &mut String, iv: &Interval) {
        out.push('[');
        for (i, b) in [&iv.lo, &iv.hi].into_iter().enumerate() {
            if i > 0 {
                out.push(' ');
            }
            match b {
                BoundExpr::End(_) => out.push_str("end"),
                BoundExpr::Expr(e) => self.dump(out, e),
            }
        }
        out.push(']');
    }
}

fn role_word(r: Role) -> &'static str {
    match r {
        Role::Input => "input",
        Role::Output => "output",
        Role::State => "state",
        Role::Disturbance => "disturbance",
    }
}

fn arith_word(op: ArithOp) -> &'static str {
    match op {
        ArithOp::Add => " + ",
        ArithOp::Sub => " - ",
        ArithOp::Mul => " * ",
        ArithOp::Div => " / ",
    }
}

fn cmp_word(op: CmpOp) -> &'static str {
    match op {
        CmpOp::Lt => " < ",
        CmpOp::Le => " <= ",
        CmpOp::Gt => " > ",
        CmpOp::Ge => " >= ",
        CmpOp::Eq => " == ",
    }
}
