//! The oracle: robustness and satisfaction written down operator by operator, one sample at
//! a time, straight from `docs/semantics.md` (O(n * w^2) for until; tests only).

use stlc::hir::{Bound, CmpOp, Formula, FormulaId, Interval, Spec};
use stlc::monitor::{IffSemantics, Trace};

/// The samples of a future window at `i`: `i+lo ..= min(i+hi, n-1)`.
fn future(i: usize, iv: Interval, n: usize) -> Vec<usize> {
    let lo = i + iv.lo as usize;
    let hi = match iv.hi {
        Bound::Samples(hi) => (i + hi as usize).min(n - 1),
        Bound::End => n - 1,
    };
    (lo..=hi).collect()
}

/// The samples of a past window at `i`: `max(i-hi, 0) ..= i-lo`, empty if `i < lo`.
fn past(i: usize, iv: Interval) -> Vec<usize> {
    let Some(hi) = i.checked_sub(iv.lo as usize) else {
        return Vec::new();
    };
    let lo = match iv.hi {
        Bound::Samples(b) => i.saturating_sub(b as usize),
        Bound::End => 0,
    };
    (lo..=hi).collect()
}

fn min(it: impl IntoIterator<Item = f64>) -> f64 {
    it.into_iter().fold(f64::INFINITY, f64::min)
}

fn max(it: impl IntoIterator<Item = f64>) -> f64 {
    it.into_iter().fold(f64::NEG_INFINITY, f64::max)
}

fn expr(spec: &Spec, f: FormulaId, trace: &Trace, i: usize) -> (f64, CmpOp) {
    let Formula::Predicate(p) = &spec.formula(f).kind else {
        unreachable!()
    };
    let e = p.expr.terms.iter().fold(p.expr.constant, |acc, &(s, c)| {
        acc + c * trace.signal(s).unwrap()[i]
    });
    (e, p.op)
}

/// Robustness of `f` at sample `i`.
pub fn rob(spec: &Spec, f: FormulaId, trace: &Trace, i: usize, iff: IffSemantics) -> f64 {
    let n = trace.len();
    let r = |g: FormulaId, j: usize| rob(spec, g, trace, j, iff);
    match &spec.formula(f).kind {
        Formula::True => f64::INFINITY,
        Formula::False => f64::NEG_INFINITY,
        Formula::Predicate(_) => {
            let (e, op) = expr(spec, f, trace, i);
            match op {
                CmpOp::Ge | CmpOp::Gt => e,
                CmpOp::Le | CmpOp::Lt => -e,
                CmpOp::Eq => -e.abs(),
            }
        }
        Formula::Not(g) => -r(*g, i),
        Formula::And(gs) => min(gs.iter().map(|g| r(*g, i))),
        Formula::Or(gs) => max(gs.iter().map(|g| r(*g, i))),
        Formula::Implies(p, q) => (-r(*p, i)).max(r(*q, i)),
        Formula::Iff(p, q) => {
            let (a, b) = (r(*p, i), r(*q, i));
            match iff {
                IffSemantics::Rtamt if a == b => 0.0,
                IffSemantics::Rtamt => -(a - b).abs(),
                IffSemantics::Sound => ((-a).max(b)).min(a.max(-b)),
            }
        }
        Formula::Always(iv, g) => min(future(i, *iv, n).into_iter().map(|t| r(*g, t))),
        Formula::Eventually(iv, g) => max(future(i, *iv, n).into_iter().map(|t| r(*g, t))),
        Formula::Until(iv, p, q) => max(future(i, *iv, n)
            .into_iter()
            .map(|t| r(*q, t).min(min((i..t).map(|s| r(*p, s)))))),
        Formula::Release(iv, p, q) => min(future(i, *iv, n)
            .into_iter()
            .map(|t| r(*q, t).max(max((i..t).map(|s| r(*p, s)))))),
        Formula::Historically(iv, g) => min(past(i, *iv).into_iter().map(|t| r(*g, t))),
        Formula::Once(iv, g) => max(past(i, *iv).into_iter().map(|t| r(*g, t))),
        Formula::Since(iv, p, q) => max(past(i, *iv)
            .into_iter()
            .map(|t| r(*q, t).min(min((t + 1..=i).map(|s| r(*p, s)))))),
    }
}

/// Boolean satisfaction of `f` at sample `i`.
pub fn sat(spec: &Spec, f: FormulaId, trace: &Trace, i: usize) -> bool {
    let n = trace.len();
    let s = |g: FormulaId, j: usize| sat(spec, g, trace, j);
    match &spec.formula(f).kind {
        Formula::True => true,
        Formula::False => false,
        Formula::Predicate(_) => {
            let (e, op) = expr(spec, f, trace, i);
            match op {
                CmpOp::Ge => e >= 0.0,
                CmpOp::Gt => e > 0.0,
                CmpOp::Le => e <= 0.0,
                CmpOp::Lt => e < 0.0,
                CmpOp::Eq => e == 0.0,
            }
        }
        Formula::Not(g) => !s(*g, i),
        Formula::And(gs) => gs.iter().all(|g| s(*g, i)),
        Formula::Or(gs) => gs.iter().any(|g| s(*g, i)),
        Formula::Implies(p, q) => !s(*p, i) || s(*q, i),
        Formula::Iff(p, q) => s(*p, i) == s(*q, i),
        Formula::Always(iv, g) => future(i, *iv, n).into_iter().all(|t| s(*g, t)),
        Formula::Eventually(iv, g) => future(i, *iv, n).into_iter().any(|t| s(*g, t)),
        Formula::Until(iv, p, q) => future(i, *iv, n)
            .into_iter()
            .any(|t| s(*q, t) && (i..t).all(|k| s(*p, k))),
        Formula::Release(iv, p, q) => future(i, *iv, n)
            .into_iter()
            .all(|t| s(*q, t) || (i..t).any(|k| s(*p, k))),
        Formula::Historically(iv, g) => past(i, *iv).into_iter().all(|t| s(*g, t)),
        Formula::Once(iv, g) => past(i, *iv).into_iter().any(|t| s(*g, t)),
        Formula::Since(iv, p, q) => past(i, *iv)
            .into_iter()
            .any(|t| s(*q, t) && (t + 1..=i).all(|k| s(*p, k))),
    }
}

/// Robustness at every sample.
pub fn rob_all(spec: &Spec, f: FormulaId, trace: &Trace, iff: IffSemantics) -> Vec<f64> {
    (0..trace.len())
        .map(|i| rob(spec, f, trace, i, iff))
        .collect()
}

/// Satisfaction at every sample.
pub fn sat_all(spec: &Spec, f: FormulaId, trace: &Trace) -> Vec<bool> {
    (0..trace.len()).map(|i| sat(spec, f, trace, i)).collect()
}
