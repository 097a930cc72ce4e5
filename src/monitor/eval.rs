//! The evaluator: `hir::Spec` formulas × [`Trace`] → one value per sample, in a [`Domain`].
//!
//! Nodes are evaluated bottom-up over the arena (children precede parents), each once even
//! when shared, each over the whole trace at once. A node's buffer is freed after its last
//! parent used it, and reused in place by a unary parent when that parent is its only user.

use crate::hir::{Bound, FormulaId, Interval, Predicate, SignalId, Spec};

use super::domain::{Domain, IffSemantics};
use super::error::{MissingSignal, MonitorError, PredicateOverflow, UnknownFormula};
use super::trace::Trace;
use super::window::{self, Fold};

/// Options of the monitor. `Default` is RTAMT's semantics.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct MonitorOptions {
    /// How `<->` is scored (see `docs/semantics.md`).
    pub iff: IffSemantics,
}

/// Values of the `roots` at every sample, in the order of `roots`.
pub(crate) fn eval_roots<D: Domain>(
    spec: &Spec,
    roots: &[FormulaId],
    trace: &Trace,
    opts: &MonitorOptions,
) -> Result<Vec<Vec<D>>, MonitorError> {
    let count = spec.formulas.len();
    let mut uses = vec![0usize; count];
    for root in roots {
        let slot = uses
            .get_mut(root.index())
            .ok_or(UnknownFormula { id: root.0, count })?;
        *slot += 1;
    }
    // Reachability and use counts in one backward pass: parents come after their children.
    let mut reachable = vec![false; count];
    for root in roots {
        if let Some(r) = reachable.get_mut(root.index()) {
            *r = true;
        }
    }
    for (index, node) in spec.formulas.iter().enumerate().rev() {
        if !reachable.get(index).copied().unwrap_or(false) {
            continue;
        }
        for child in children(&node.kind) {
            let (Some(r), Some(u)) = (
                reachable.get_mut(child.index()),
                uses.get_mut(child.index()),
            ) else {
                return Err(UnknownFormula { id: child.0, count }.into());
            };
            *r = true;
            *u += 1;
        }
    }

    let mut slots: Vec<Option<Vec<D>>> = vec![None; count];
    let mut ctx = Ctx {
        slots: &mut slots,
        uses: &mut uses,
    };
    for (index, node) in spec.formulas.iter().enumerate() {
        if !reachable.get(index).copied().unwrap_or(false) {
            continue;
        }
        let values = eval_node(&mut ctx, spec, node, trace, opts)?;
        if let Some(slot) = ctx.slots.get_mut(index) {
            *slot = Some(values);
        }
    }
    roots.iter().map(|&root| ctx.take(root)).collect()
}

struct Ctx<'a, D> {
    slots: &'a mut Vec<Option<Vec<D>>>,
    uses: &'a mut Vec<usize>,
}

impl<D: Domain> Ctx<'_, D> {
    /// The values of `id` for one of its users: moved out at the last use, cloned before.
    fn take(&mut self, id: FormulaId) -> Result<Vec<D>, MonitorError> {
        let missing = || UnknownFormula { id: id.0, count: 0 };
        let uses = self.uses.get_mut(id.index()).ok_or_else(missing)?;
        let slot = self.slots.get_mut(id.index()).ok_or_else(missing)?;
        *uses = uses.saturating_sub(1);
        let values = if *uses == 0 {
            slot.take()
        } else {
            slot.clone()
        };
        values.ok_or_else(|| missing().into())
    }
}

fn eval_node<D: Domain>(
    ctx: &mut Ctx<'_, D>,
    spec: &Spec,
    node: &crate::hir::FormulaNode,
    trace: &Trace,
    opts: &MonitorOptions,
) -> Result<Vec<D>, MonitorError> {
    use crate::hir::Formula as F;
    let n = trace.len();
    Ok(match &node.kind {
        F::True => vec![D::TOP; n],
        F::False => vec![D::BOTTOM; n],
        F::Predicate(pred) => predicate(spec, pred, trace, node.span)?,
        F::Not(c) => map(ctx.take(*c)?, D::neg),
        F::And(cs) => fold_children(ctx, cs, D::meet)?,
        F::Or(cs) => fold_children(ctx, cs, D::join)?,
        F::Implies(p, q) => {
            let p = ctx.take(*p)?;
            let q = ctx.take(*q)?;
            zip_map(p, &q, |a, b| a.neg().join(b))
        }
        F::Iff(p, q) => {
            let p = ctx.take(*p)?;
            let q = ctx.take(*q)?;
            zip_map(p, &q, |a, b| a.iff(b, opts.iff))
        }
        F::Always(i, c) => future(ctx.take(*c)?, *i, Fold::Meet),
        F::Eventually(i, c) => future(ctx.take(*c)?, *i, Fold::Join),
        F::Until(i, p, q) => {
            let (lo, hi) = offsets(*i);
            let p = ctx.take(*p)?;
            let q = ctx.take(*q)?;
            window::until(&p, q, lo, hi)
        }
        F::Release(i, p, q) => {
            // p release q = !(!p until !q).
            let (lo, hi) = offsets(*i);
            let p = map(ctx.take(*p)?, D::neg);
            let q = map(ctx.take(*q)?, D::neg);
            map(window::until(&p, q, lo, hi), D::neg)
        }
        // Past operators are the future ones on the reversed trace: sample i becomes n-1-i,
        // the window [i-hi, i-lo] becomes [i'+lo, i'+hi], truncation at 0 becomes truncation
        // at the end, and `since`'s inner range (t, i] becomes until's [i', t').
        F::Historically(i, c) => reversed(future(reversed(ctx.take(*c)?), *i, Fold::Meet)),
        F::Once(i, c) => reversed(future(reversed(ctx.take(*c)?), *i, Fold::Join)),
        F::Since(i, p, q) => {
            let (lo, hi) = offsets(*i);
            let p = reversed(ctx.take(*p)?);
            let q = reversed(ctx.take(*q)?);
            reversed(window::until(&p, q, lo, hi))
        }
    })
}

/// The child formulas of a node, in operand order.
pub(crate) fn children(kind: &crate::hir::Formula) -> Vec<FormulaId> {
    use crate::hir::Formula as F;
    match kind {
        F::True | F::False | F::Predicate(_) => Vec::new(),
        F::Not(c)
        | F::Always(_, c)
        | F::Eventually(_, c)
        | F::Historically(_, c)
        | F::Once(_, c) => vec![*c],
        F::And(cs) | F::Or(cs) => cs.clone(),
        F::Implies(p, q)
        | F::Iff(p, q)
        | F::Until(_, p, q)
        | F::Release(_, p, q)
        | F::Since(_, p, q) => vec![*p, *q],
    }
}

fn offsets(i: Interval) -> (usize, Option<usize>) {
    let hi = match i.hi {
        Bound::Samples(hi) => Some(hi as usize),
        Bound::End => None,
    };
    (i.lo as usize, hi)
}

fn future<D: Domain>(x: Vec<D>, i: Interval, fold: Fold) -> Vec<D> {
    let (lo, hi) = offsets(i);
    window::future_window(x, lo, hi, fold)
}

fn reversed<D>(mut v: Vec<D>) -> Vec<D> {
    v.reverse();
    v
}

fn map<D: Copy>(mut v: Vec<D>, f: impl Fn(D) -> D) -> Vec<D> {
    for x in &mut v {
        *x = f(*x);
    }
    v
}

fn zip_map<D: Copy>(mut a: Vec<D>, b: &[D], f: impl Fn(D, D) -> D) -> Vec<D> {
    for (x, &y) in a.iter_mut().zip(b.iter()) {
        *x = f(*x, y);
    }
    a
}

fn fold_children<D: Domain>(
    ctx: &mut Ctx<'_, D>,
    children: &[FormulaId],
    op: impl Fn(D, D) -> D + Copy,
) -> Result<Vec<D>, MonitorError> {
    let mut it = children.iter();
    let Some(first) = it.next() else {
        return Ok(Vec::new());
    };
    let mut acc = ctx.take(*first)?;
    for c in it {
        let other = ctx.take(*c)?;
        acc = zip_map(acc, &other, op);
    }
    Ok(acc)
}

/// The values of a predicate at every sample.
fn predicate<D: Domain>(
    spec: &Spec,
    pred: &Predicate,
    trace: &Trace,
    at: crate::span::Span,
) -> Result<Vec<D>, MonitorError> {
    let signal = |id: SignalId| {
        trace.signal(id).ok_or_else(|| MissingSignal {
            name: spec
                .signals
                .get(id.index())
                .map_or_else(|| format!("#{}", id.0), |s| s.name.clone()),
            at,
        })
    };
    let (op, c) = (pred.op, pred.expr.constant);
    match pred.expr.terms.as_slice() {
        // The common `x op c`: one pass. `coef * v + c` with finite `v`, `c` and a non-zero
        // `coef` cannot be NaN (at worst it overflows to an infinity).
        [] => Ok(vec![D::predicate(c, op); trace.len()]),
        [(id, coef)] => Ok(signal(*id)?
            .iter()
            .map(|&v| D::predicate(coef * v + c, op))
            .collect()),
        terms => {
            let mut expr = vec![c; trace.len()];
            for &(id, coef) in terms {
                for (e, &v) in expr.iter_mut().zip(signal(id)?.iter()) {
                    *e += coef * v;
                }
            }
            // Two terms can overflow to `inf - inf`.
            if let Some(sample) = expr.iter().position(|e| e.is_nan()) {
                return Err(PredicateOverflow { sample, at }.into());
            }
            Ok(expr.into_iter().map(|e| D::predicate(e, op)).collect())
        }
    }
}
