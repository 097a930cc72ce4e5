//! Folding: an item's robustness as a constant (known samples, predicates decided by the
//! bounds) or an open interval, memoised per item; predicates evaluated over the source.

use crate::hir::SignalId;
use crate::ir::{NodeId, NodeKind, Pred};
use crate::milp::big_m;
use crate::milp::error::{EncodeError, MissingSample};
use crate::milp::model::LinExpr;
use crate::milp::source::SampleValue;

use super::{BeyondHorizon, Encoder, Encoding, Fold, Item, PredVal, STRICT_MARGIN, Shape};

impl Encoder<'_> {
    pub(super) fn pred_value(&mut self, node: NodeId, k: u32) -> Result<&PredVal, EncodeError> {
        if !self.preds.contains_key(&(node, k)) {
            let program = self.program;
            let value = match program.node(node) {
                Some(n) => match &n.kind {
                    NodeKind::Pred(pred) => self.evaluate(pred, k, n.span)?,
                    _ => PredVal::Const(f64::NEG_INFINITY),
                },
                None => PredVal::Const(f64::NEG_INFINITY),
            };
            self.preds.insert((node, k), value);
        }
        Ok(self
            .preds
            .get(&(node, k))
            .unwrap_or(&PredVal::Const(f64::NEG_INFINITY)))
    }

    pub(super) fn evaluate(
        &self,
        pred: &Pred,
        k: u32,
        span: crate::span::Span,
    ) -> Result<PredVal, EncodeError> {
        let mut expr = LinExpr::constant(pred.constant);
        let mut missing: Option<SignalId> = None;
        for &(signal, coef) in &pred.terms {
            match self.source.sample(signal, k) {
                SampleValue::Known(v) => expr.add_constant(coef * v),
                SampleValue::Affine(e) => expr.add_scaled(&e, coef),
                SampleValue::BeyondHorizon => return Ok(PredVal::Beyond),
                SampleValue::Missing => missing = missing.or(Some(signal)),
            }
        }
        if let Some(signal) = missing {
            return Err(MissingSample {
                signal: self.signal_name(signal),
                sample: k,
                at: span,
            }
            .into());
        }
        if expr.is_constant() {
            return Ok(PredVal::Const(expr.constant_term()));
        }
        let (b, _) = big_m::bounds(self.model, &expr);
        Ok(PredVal::Expr(expr, b.lo, b.hi))
    }

    pub(super) fn signal_name(&self, signal: SignalId) -> String {
        self.program
            .signal(signal)
            .map_or_else(|| format!("#{}", signal.0), |s| s.name.clone())
    }

    pub(super) fn strict(&self, node: NodeId) -> bool {
        matches!(self.node_kind(node), Some(NodeKind::Pred(p)) if p.strict)
    }

    /// The boolean threshold of a predicate: `e >= 0`, or `e >= STRICT_MARGIN` for `e > 0`.
    pub(super) fn threshold(&self, node: NodeId) -> f64 {
        if self.strict(node) {
            STRICT_MARGIN
        } else {
            0.0
        }
    }

    pub(super) fn robust(&self) -> bool {
        matches!(self.opts.encoding, Encoding::Robust(_))
    }

    pub(super) fn fold(&mut self, item: Item) -> Result<Fold, EncodeError> {
        if let Some(f) = self.folds.get(&item) {
            return Ok(*f);
        }
        let folded = match self.shape(item) {
            Shape::Const(c) => Fold::Const(c),
            Shape::Pred(node, k) => {
                let beyond = match self.opts.beyond {
                    BeyondHorizon::Optimistic => f64::INFINITY,
                    BeyondHorizon::Strict => f64::NEG_INFINITY,
                };
                let strict = self.strict(node);
                let holds = |v: f64| if strict { v > 0.0 } else { v >= 0.0 };
                let value = match self.pred_value(node, k)? {
                    PredVal::Beyond => PredVal::Beyond,
                    PredVal::Const(v) => PredVal::Const(*v),
                    // Only the bounds are needed here: an empty expression stands in.
                    PredVal::Expr(_, lo, hi) => PredVal::Expr(LinExpr::new(), *lo, *hi),
                };
                match value {
                    PredVal::Beyond => Fold::Const(beyond),
                    PredVal::Const(v) if self.robust() => Fold::Const(v),
                    PredVal::Const(v) => Fold::Const(if holds(v) {
                        f64::INFINITY
                    } else {
                        f64::NEG_INFINITY
                    }),
                    PredVal::Expr(_, lo, hi) if self.robust() => Fold::Open { lo, hi },
                    PredVal::Expr(_, lo, hi) => {
                        // The bounds may decide the predicate: no row needed.
                        let theta = self.threshold(node);
                        if lo >= theta {
                            Fold::Const(f64::INFINITY)
                        } else if hi < theta {
                            Fold::Const(f64::NEG_INFINITY)
                        } else {
                            Fold::Open { lo, hi }
                        }
                    }
                }
            }
            Shape::All(items) => self.fold_junction(&items, true)?,
            Shape::Any(items) => self.fold_junction(&items, false)?,
        };
        self.folds.insert(item, folded);
        Ok(folded)
    }

    /// Min (conjunction) or max (disjunction) of the operands' robustness, in interval form.
    pub(super) fn fold_junction(
        &mut self,
        items: &[Item],
        conj: bool,
    ) -> Result<Fold, EncodeError> {
        let (neutral, absorbing) = if conj {
            (f64::INFINITY, f64::NEG_INFINITY)
        } else {
            (f64::NEG_INFINITY, f64::INFINITY)
        };
        let pick = |a: f64, b: f64| if conj { a.min(b) } else { a.max(b) };
        let (mut lo, mut hi) = (neutral, neutral);
        let mut open = false;
        for &item in items {
            let (l, h) = match self.fold(item)? {
                Fold::Const(c) if c == absorbing => return Ok(Fold::Const(absorbing)),
                Fold::Const(c) => (c, c),
                Fold::Open { lo, hi } => {
                    open = true;
                    (lo, hi)
                }
            };
            lo = pick(lo, l);
            hi = pick(hi, h);
        }
        if conj && open && self.robust() {
            hi = hi.min(self.opposite_bound(items)?);
        }
        Ok(if open {
            Fold::Open { lo, hi }
        } else {
            Fold::Const(lo)
        })
    }

    /// An upper bound on the robustness of a conjunction from two of its predicates whose
    /// expressions have opposite terms, `e1 = a.x + c1` and `e2 = -a.x + c2` (a box's edges
    /// on one axis, `x >= 7 && x <= 8`): `min(e1, e2) <= (e1 + e2) / 2 = (c1 + c2) / 2`, half
    /// the box's width. Interval arithmetic over each predicate alone cannot see it; as the
    /// bound of `rho` it gives the LP relaxation of a robustness maximisation the optimum of a
    /// box-reaching spec (stlpy's scenarios) instead of the workspace's size.
    fn opposite_bound(&mut self, items: &[Item]) -> Result<f64, EncodeError> {
        let mut exprs = Vec::new();
        for &item in items {
            if let Shape::Pred(node, k) = self.shape(item)
                && let PredVal::Expr(e, ..) = self.pred_value(node, k)?
            {
                exprs.push(e.clone());
            }
        }
        let mut bound = f64::INFINITY;
        for (i, a) in exprs.iter().enumerate() {
            for b in exprs.iter().skip(i + 1) {
                let mut sum = a.clone();
                sum.add_scaled(b, 1.0);
                if sum.is_constant() {
                    bound = bound.min(sum.constant_term() / 2.0);
                }
            }
        }
        Ok(bound)
    }
}
