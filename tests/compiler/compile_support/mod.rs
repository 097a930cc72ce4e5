//! Shared helpers of the compiler's integration tests: a hand builder for `hir::Spec` and a
//! small reference evaluator (satisfaction and robustness straight from the HIR, written from
//! the semantics in the monitor issue) used beside `stlc::monitor`.
#![allow(dead_code, clippy::unwrap_used, clippy::indexing_slicing)]

use stlc::hir::{
    self, Affine, Bound, CmpOp, Formula, FormulaId, FormulaNode, Interval, Predicate, Range, Role,
    SignalId,
};
use stlc::span::Span;

/// Builds a `hir::Spec` node by node (children first, as `check` does).
pub struct SpecBuilder {
    pub spec: hir::Spec,
}

impl SpecBuilder {
    pub fn new(period_s: f64) -> Self {
        SpecBuilder {
            spec: hir::Spec {
                period_s,
                signals: Vec::new(),
                params: Vec::new(),
                formulas: Vec::new(),
                requirements: Vec::new(),
            },
        }
    }

    pub fn signal(&mut self, name: &str, role: Role, range: Option<(f64, f64)>) -> SignalId {
        let id = SignalId(self.spec.signals.len() as u32);
        self.spec.signals.push(hir::Signal {
            name: name.to_owned(),
            role,
            unit: None,
            range: range.map(|(lo, hi)| Range { lo, hi }),
            span: Span::new(id.0 as usize * 10, id.0 as usize * 10 + 5),
        });
        id
    }

    pub fn push(&mut self, kind: Formula) -> FormulaId {
        let id = FormulaId(self.spec.formulas.len() as u32);
        self.spec.formulas.push(FormulaNode {
            kind,
            span: Span::new(1000 + id.0 as usize, 1001 + id.0 as usize),
        });
        id
    }

    /// `sum(coef * signal) + constant op 0`.
    pub fn pred(&mut self, terms: &[(SignalId, f64)], constant: f64, op: CmpOp) -> FormulaId {
        let mut terms = terms.to_vec();
        terms.sort_by_key(|t| t.0);
        self.push(Formula::Predicate(Predicate {
            expr: Affine { terms, constant },
            op,
        }))
    }

    pub fn require(&mut self, name: &str, formula: FormulaId) {
        self.spec.requirements.push(hir::Requirement {
            name: name.to_owned(),
            formula,
            span: Span::new(2000, 2001),
        });
    }
}

pub fn interval(lo: u32, hi: Option<u32>) -> Interval {
    Interval {
        lo,
        hi: hi.map_or(Bound::End, Bound::Samples),
    }
}

/// A trace: per signal, one value per sample `0 ..= end`.
pub type Values = Vec<Vec<f64>>;

fn pred_value(p: &Predicate, x: &Values, i: usize) -> f64 {
    p.expr
        .terms
        .iter()
        .map(|&(s, c)| c * x[s.index()][i])
        .sum::<f64>()
        + p.expr.constant
}

fn future(i: usize, iv: Interval, end: usize) -> Vec<usize> {
    let lo = i + iv.lo as usize;
    let hi = match iv.hi {
        Bound::Samples(h) => (i + h as usize).min(end),
        Bound::End => end,
    };
    (lo..=hi).collect()
}

fn past(i: usize, iv: Interval) -> Vec<usize> {
    let lo_off = iv.lo as usize;
    if lo_off > i {
        return Vec::new();
    }
    let first = match iv.hi {
        Bound::Samples(h) => i.saturating_sub(h as usize),
        Bound::End => 0,
    };
    (first..=i - lo_off).collect()
}

/// Reference robustness of `f` at sample `i`.
pub fn robustness(spec: &hir::Spec, f: FormulaId, x: &Values, i: usize) -> f64 {
    let end = x[0].len() - 1;
    let r = |g: FormulaId, t: usize| robustness(spec, g, x, t);
    let min = |v: Vec<f64>| v.into_iter().fold(f64::INFINITY, f64::min);
    let max = |v: Vec<f64>| v.into_iter().fold(f64::NEG_INFINITY, f64::max);
    match &spec.formula(f).kind {
        Formula::True => f64::INFINITY,
        Formula::False => f64::NEG_INFINITY,
        Formula::Predicate(p) => {
            let e = pred_value(p, x, i);
            match p.op {
                CmpOp::Ge | CmpOp::Gt => e,
                CmpOp::Le | CmpOp::Lt => -e,
                CmpOp::Eq => -e.abs(),
            }
        }
        Formula::Not(g) => -r(*g, i),
        Formula::And(gs) => min(gs.iter().map(|&g| r(g, i)).collect()),
        Formula::Or(gs) => max(gs.iter().map(|&g| r(g, i)).collect()),
        Formula::Implies(a, b) => (-r(*a, i)).max(r(*b, i)),
        Formula::Iff(a, b) => {
            let (ra, rb) = (r(*a, i), r(*b, i));
            ((-ra).max(rb)).min((-rb).max(ra))
        }
        Formula::Always(iv, g) => min(future(i, *iv, end).into_iter().map(|t| r(*g, t)).collect()),
        Formula::Eventually(iv, g) => {
            max(future(i, *iv, end).into_iter().map(|t| r(*g, t)).collect())
        }
        Formula::Historically(iv, g) => min(past(i, *iv).into_iter().map(|t| r(*g, t)).collect()),
        Formula::Once(iv, g) => max(past(i, *iv).into_iter().map(|t| r(*g, t)).collect()),
        Formula::Until(iv, a, b) => max(future(i, *iv, end)
            .into_iter()
            .map(|t| r(*b, t).min(min((i..t).map(|s| r(*a, s)).collect())))
            .collect()),
        Formula::Release(iv, a, b) => min(future(i, *iv, end)
            .into_iter()
            .map(|t| r(*b, t).max(max((i..t).map(|s| r(*a, s)).collect())))
            .collect()),
        Formula::Since(iv, a, b) => max(past(i, *iv)
            .into_iter()
            .map(|t| r(*b, t).min(min((t + 1..=i).map(|s| r(*a, s)).collect())))
            .collect()),
    }
}

/// Reference satisfaction of `f` at sample `i` (strict comparisons exact).
pub fn satisfied(spec: &hir::Spec, f: FormulaId, x: &Values, i: usize) -> bool {
    let end = x[0].len() - 1;
    let s = |g: FormulaId, t: usize| satisfied(spec, g, x, t);
    match &spec.formula(f).kind {
        Formula::True => true,
        Formula::False => false,
        Formula::Predicate(p) => {
            let e = pred_value(p, x, i);
            match p.op {
                CmpOp::Ge => e >= 0.0,
                CmpOp::Gt => e > 0.0,
                CmpOp::Le => e <= 0.0,
                CmpOp::Lt => e < 0.0,
                CmpOp::Eq => e == 0.0,
            }
        }
        Formula::Not(g) => !s(*g, i),
        Formula::And(gs) => gs.iter().all(|&g| s(g, i)),
        Formula::Or(gs) => gs.iter().any(|&g| s(g, i)),
        Formula::Implies(a, b) => !s(*a, i) || s(*b, i),
        Formula::Iff(a, b) => s(*a, i) == s(*b, i),
        Formula::Always(iv, g) => future(i, *iv, end).into_iter().all(|t| s(*g, t)),
        Formula::Eventually(iv, g) => future(i, *iv, end).into_iter().any(|t| s(*g, t)),
        Formula::Historically(iv, g) => past(i, *iv).into_iter().all(|t| s(*g, t)),
        Formula::Once(iv, g) => past(i, *iv).into_iter().any(|t| s(*g, t)),
        Formula::Until(iv, a, b) => future(i, *iv, end)
            .into_iter()
            .any(|t| s(*b, t) && (i..t).all(|u| s(*a, u))),
        Formula::Release(iv, a, b) => future(i, *iv, end)
            .into_iter()
            .all(|t| s(*b, t) || (i..t).any(|u| s(*a, u))),
        Formula::Since(iv, a, b) => past(i, *iv)
            .into_iter()
            .any(|t| s(*b, t) && (t + 1..=i).all(|u| s(*a, u))),
    }
}

/// The warm-water spec of the paper (Section 4.1), built by hand, at a 60 s period:
/// `phi1 = always[7, end] (y >= 40)`, `phi2 = always[0, end] (off || on)`.
pub fn warm_water() -> (hir::Spec, SignalId, SignalId) {
    let mut b = SpecBuilder::new(60.0);
    let u = b.signal("u", Role::Input, Some((0.0, 26.5)));
    let y = b.signal("y", Role::Output, Some((0.0, 100.0)));
    b.signal("w", Role::Disturbance, None);
    let y40 = b.pred(&[(y, 1.0)], -40.0, CmpOp::Ge);
    let phi1 = b.push(Formula::Always(interval(7, None), y40));
    let off_lo = b.pred(&[(u, 1.0)], -0.001, CmpOp::Gt);
    let off_hi = b.pred(&[(u, 1.0)], -0.01, CmpOp::Lt);
    let off = b.push(Formula::And(vec![off_lo, off_hi]));
    let on_lo = b.pred(&[(u, 1.0)], -21.2, CmpOp::Ge);
    let on_hi = b.pred(&[(u, 1.0)], -26.5, CmpOp::Le);
    let on = b.push(Formula::And(vec![on_lo, on_hi]));
    let either = b.push(Formula::Or(vec![off, on]));
    let phi2 = b.push(Formula::Always(interval(0, None), either));
    b.require("phi1", phi1);
    b.require("phi2", phi2);
    (b.spec, u, y)
}
