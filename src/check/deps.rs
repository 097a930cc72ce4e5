//! Evaluation order of the declarations (AST → an order in which every `param`, `const`,
//! `let` and `period` comes after what it refers to), and the cycles that prevent one.
//!
//! Ordering first means evaluation never recurses from one declaration into another, so a
//! long chain of `let`s costs no stack.

use std::collections::VecDeque;

use rustc_hash::FxHashMap as HashMap;

use super::error::CyclicDefinition;
use crate::diag::Diagnostics;
use crate::span::Span;
use crate::syntax::ast::{BoundExpr, Decl, DeclKind, Expr, ExprKind, Interval};

/// What the dependency walk found.
pub(crate) struct Order {
    /// Declarations to evaluate, in order (indices into the file's declarations); those on
    /// or behind a cycle are missing.
    pub order: Vec<usize>,
    /// Whether each declaration is referred to by another one.
    pub used: Vec<bool>,
}

/// Orders the declarations. `names` maps each name to its declaration; `period` is the
/// index of the `period` declaration, which every declaration with an interval depends on.
pub(crate) fn order(
    text: &str,
    decls: &[Decl],
    names: &HashMap<&str, usize>,
    period: Option<usize>,
    diags: &mut Diagnostics,
) -> Order {
    let n = decls.len();
    let mut used = vec![false; n];
    // deps[i]: the declarations i refers to, with the span of the first reference.
    let mut deps: Vec<Vec<(usize, Span)>> = Vec::with_capacity(n);
    // One buffer for the names of every declaration.
    let mut refs = Refs::default();
    for (i, decl) in decls.iter().enumerate() {
        refs.names.clear();
        refs.has_interval = false;
        match &decl.kind {
            DeclKind::Period(e) | DeclKind::Value { value: e, .. } => refs.expr(e),
            DeclKind::Let { body, .. } | DeclKind::Spec { body, .. } => refs.expr(body),
            // Evaluated before every other declaration; see `Checker::declare_units`.
            DeclKind::Unit { .. } => {}
            DeclKind::Signal { range, .. } => {
                if let Some((lo, hi)) = range {
                    refs.expr(lo);
                    refs.expr(hi);
                }
            }
        }
        let mut d: Vec<(usize, Span)> = Vec::new();
        for &span in &refs.names {
            let name = text
                .get(span.start as usize..span.end as usize)
                .unwrap_or("");
            if let Some(&j) = names.get(name) {
                if let Some(u) = used.get_mut(j) {
                    *u = true;
                }
                if !d.iter().any(|(k, _)| *k == j) {
                    d.push((j, span));
                }
            }
        }
        if refs.has_interval
            && let Some(p) = period
            && p != i
            && !d.iter().any(|(k, _)| *k == p)
        {
            d.push((p, decl.span));
        }
        deps.push(d);
    }

    // Kahn's algorithm, visiting ready declarations in source order.
    let mut indegree = vec![0usize; n];
    let mut users: Vec<Vec<usize>> = vec![Vec::new(); n];
    for (i, d) in deps.iter().enumerate() {
        for &(j, _) in d {
            if let Some(deg) = indegree.get_mut(i) {
                *deg += 1;
            }
            if let Some(u) = users.get_mut(j) {
                u.push(i);
            }
        }
    }
    let mut ready: VecDeque<usize> = (0..n).filter(|&i| indegree.get(i) == Some(&0)).collect();
    let mut order = Vec::with_capacity(n);
    let mut done = vec![false; n];
    while let Some(i) = ready.pop_front() {
        order.push(i);
        if let Some(d) = done.get_mut(i) {
            *d = true;
        }
        for &u in users.get(i).map_or(&[][..], |v| v.as_slice()) {
            if let Some(deg) = indegree.get_mut(u) {
                *deg -= 1;
                if *deg == 0 {
                    ready.push_back(u);
                }
            }
        }
    }
    report_cycles(text, decls, &deps, &done, diags);
    Order { order, used }
}

/// Reports each cycle among the declarations left unordered, once.
fn report_cycles(
    text: &str,
    decls: &[Decl],
    deps: &[Vec<(usize, Span)>],
    done: &[bool],
    diags: &mut Diagnostics,
) {
    let n = decls.len();
    let mut reported = vec![false; n];
    let name_of = |i: usize| -> String {
        decls
            .get(i)
            .and_then(Decl::name)
            .and_then(|id| text.get(id.span.start as usize..id.span.end as usize))
            .unwrap_or("period")
            .to_owned()
    };
    for start in 0..n {
        if done.get(start) != Some(&false) || reported.get(start) == Some(&true) {
            continue;
        }
        // Walk unordered dependencies until a node repeats: that closes a cycle.
        let mut path: Vec<usize> = vec![start];
        let mut closing: Option<(usize, Span)> = None;
        let mut cur = start;
        for _ in 0..=n {
            let next = deps.get(cur).and_then(|d| {
                d.iter()
                    .find(|(j, _)| done.get(*j) == Some(&false))
                    .copied()
            });
            let Some((j, span)) = next else { break };
            if let Some(pos) = path.iter().position(|&p| p == j) {
                path.drain(..pos);
                closing = Some((j, span));
                break;
            }
            path.push(j);
            cur = j;
        }
        let Some((head, at)) = closing else { continue };
        if path.iter().any(|&p| reported.get(p) == Some(&true)) {
            continue;
        }
        for &p in &path {
            if let Some(r) = reported.get_mut(p) {
                *r = true;
            }
        }
        let cycle = path
            .iter()
            .chain(std::iter::once(&head))
            .map(|&p| format!("`{}`", name_of(p)))
            .collect::<Vec<_>>()
            .join(" -> ");
        diags.error(CyclicDefinition {
            name: name_of(head),
            cycle,
            at,
        });
    }
}

/// The names an expression refers to, and whether it has a temporal interval.
/// The first name an expression refers to, if any.
pub(crate) fn first_name(e: &Expr) -> Option<Span> {
    let mut refs = Refs::default();
    refs.expr(e);
    refs.names.first().copied()
}

#[derive(Default)]
struct Refs {
    names: Vec<Span>,
    has_interval: bool,
}

impl Refs {
    fn expr(&mut self, e: &Expr) {
        match &e.kind {
            ExprKind::Number { .. } | ExprKind::Bool(_) => {}
            ExprKind::Name(id) => self.names.push(id.span),
            ExprKind::Paren(x) | ExprKind::Neg(x) | ExprKind::Not(x) => self.expr(x),
            ExprKind::Arith { first, rest } => {
                self.expr(first);
                for (_, x) in rest {
                    self.expr(x);
                }
            }
            ExprKind::Compare { lhs, rhs, .. }
            | ExprKind::Implies(lhs, rhs)
            | ExprKind::Iff(lhs, rhs) => {
                self.expr(lhs);
                self.expr(rhs);
            }
            ExprKind::And(xs) | ExprKind::Or(xs) => {
                for x in xs {
                    self.expr(x);
                }
            }
            ExprKind::Temporal1 { interval, body, .. } => {
                self.interval(interval);
                self.expr(body);
            }
            ExprKind::Temporal2 {
                interval, lhs, rhs, ..
            } => {
                self.interval(interval);
                self.expr(lhs);
                self.expr(rhs);
            }
        }
    }

    fn interval(&mut self, i: &Interval) {
        self.has_interval = true;
        for b in [&i.lo, &i.hi] {
            if let BoundExpr::Expr(e) = b {
                self.expr(e);
            }
        }
    }
}
