//! Smooth robustness: a checked [`Spec`] over signals affine in the inputs (a
//! [`TrajectorySource`]) → a [`Tape`] whose value at an input sequence is the monitor's
//! robustness with `min`/`max` replaced by log-sum-exp at a sharpness `k`, with its gradient
//! (reverse mode).
//!
//! The tape has one operation per formula node, sample and window element, as the monitor's
//! semantics define them (`docs/semantics.md`): windows truncated at the run's ends, an empty
//! window `+inf` (meet) or `-inf` (join), `until`'s inner range `[i, t)`, RTAMT's `<->`.
//! At `k = inf` its value is the monitor's robustness of the same trajectory. The ascent on
//! it is [`super::ascent`].

use crate::hir::{Bound, CmpOp, Formula, FormulaId, Interval, Role, SignalId, Spec};
use crate::milp::{LinExpr, SampleValue, TrajectorySource, VarId};

use super::error::StartError;

/// The most operations a tape may have. A window costs one operation per sample and window
/// element (`always[0, end]` over `T` samples: `T^2 / 2`), and an ascent about 10 us per
/// operation (DoorPuzzle T = 30: 3 769 operations, 0.04 s), so this bounds the ascent to
/// about a second; beyond it the heuristic gives up (the solve goes on without a start).
pub(crate) const MAX_TAPE_OPS: usize = 100_000;

/// One operation; operands are indices of earlier operations.
#[derive(Clone, Debug)]
enum Op {
    Const(f64),
    /// An affine function of the inputs (index into [`Tape::leaves`]).
    Leaf(usize),
    Neg(usize),
    /// `a - b` (for `<->`), `0` when equal (`inf - inf`).
    Diff(usize, usize),
    Min(Vec<usize>),
    Max(Vec<usize>),
}

/// What the root of a [`Tape`] and-s together.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Conjuncts {
    /// The requirements alone: at `k = inf` the monitor's robustness.
    #[cfg_attr(not(test), expect(dead_code, reason = "the tests' oracle comparison"))]
    SpecOnly,
    /// The requirements and, at every sample where they depend on the inputs, the declared
    /// ranges of the predicted signals (outputs and states): the open-loop MILP makes those
    /// ranges constraints, so a start must meet them.
    WithRanges,
}

/// The smooth robustness of a spec as a function of the input vector.
#[derive(Clone, Debug)]
pub(crate) struct Tape {
    ops: Vec<Op>,
    leaves: Vec<Vec<(usize, f64)>>,
    leaf_constants: Vec<f64>,
    root: usize,
    /// Length of the input vector.
    pub(super) dim: usize,
}

struct Builder<'a, S> {
    spec: &'a Spec,
    source: &'a S,
    /// Input position of each column of the MILP (`None`: not an input).
    position: Vec<Option<usize>>,
    samples: usize,
    ops: Vec<Op>,
    leaves: Vec<Vec<(usize, f64)>>,
    leaf_constants: Vec<f64>,
}

impl<S: TrajectorySource> Builder<'_, S> {
    fn push(&mut self, op: Op) -> Result<usize, StartError> {
        if self.ops.len() >= MAX_TAPE_OPS {
            return Err(StartError::TapeTooLarge {
                limit: MAX_TAPE_OPS,
            });
        }
        self.ops.push(op);
        Ok(self.ops.len() - 1)
    }

    /// `a` (over input columns only, as [`Builder::signal`] returns them) as an operation.
    fn leaf(&mut self, a: LinExpr) -> Result<usize, StartError> {
        let terms: Vec<(usize, f64)> = a
            .terms()
            .filter_map(|(var, c)| Some((self.position.get(var.index()).copied().flatten()?, c)))
            .collect();
        if terms.is_empty() {
            return self.push(Op::Const(a.constant_term()));
        }
        self.leaves.push(terms);
        self.leaf_constants.push(a.constant_term());
        let index = self.leaves.len() - 1;
        self.push(Op::Leaf(index))
    }

    /// `signal` at sample `t` as an affine function of the inputs. After the horizon a
    /// sample is the last planned one held, as the solved trajectory reports it.
    /// Errors: a column of the expression that is not an input.
    fn signal(&self, signal: SignalId, t: usize) -> Result<LinExpr, StartError> {
        let missing = || StartError::MissingSample {
            signal: self.spec.signal(signal).name.clone(),
            sample: t,
        };
        let mut j = u32::try_from(t).map_err(|_| missing())?;
        loop {
            match self.source.sample(signal, j) {
                SampleValue::Known(v) => return Ok(LinExpr::constant(v)),
                SampleValue::Affine(e) => {
                    let input =
                        |var: VarId| self.position.get(var.index()).is_some_and(Option::is_some);
                    if !e.terms().all(|(var, _)| input(var)) {
                        return Err(StartError::NotAffineInInputs {
                            signal: self.spec.signal(signal).name.clone(),
                        });
                    }
                    return Ok(e);
                }
                SampleValue::BeyondHorizon if j > 0 => j -= 1,
                SampleValue::BeyondHorizon | SampleValue::Missing => return Err(missing()),
            }
        }
    }

    fn predicate(&mut self, p: &crate::hir::Predicate, t: usize) -> Result<usize, StartError> {
        let mut expr = LinExpr::constant(p.expr.constant);
        for &(id, coef) in &p.expr.terms {
            let s = self.signal(id, t)?;
            expr.add_scaled(&s, coef);
        }
        match p.op {
            CmpOp::Ge | CmpOp::Gt => self.leaf(expr),
            CmpOp::Le | CmpOp::Lt => self.leaf(expr.scaled(-1.0)),
            CmpOp::Eq => {
                let neg = expr.scaled(-1.0);
                let a = self.leaf(expr)?;
                let b = self.leaf(neg)?;
                self.push(Op::Min(vec![a, b]))
            }
        }
    }

    /// The fold of `xs[from ..= to]` (`min` when `meet`), the identity when empty.
    fn fold(
        &mut self,
        xs: &[usize],
        from: usize,
        to: usize,
        meet: bool,
    ) -> Result<usize, StartError> {
        let ids: Vec<usize> = if from <= to {
            xs.get(from..=to.min(xs.len().saturating_sub(1)))
                .map(<[usize]>::to_vec)
                .unwrap_or_default()
        } else {
            Vec::new()
        };
        self.fold_ids(ids, meet)
    }

    fn fold_ids(&mut self, ids: Vec<usize>, meet: bool) -> Result<usize, StartError> {
        match ids.as_slice() {
            [] => self.push(Op::Const(if meet {
                f64::INFINITY
            } else {
                f64::NEG_INFINITY
            })),
            [one] => Ok(*one),
            _ => self.push(if meet { Op::Min(ids) } else { Op::Max(ids) }),
        }
    }

    /// The last sample of a future window at `t`, `None` when the window starts after the run.
    fn future_window(&self, i: Interval, t: usize) -> Option<(usize, usize)> {
        let last = self.samples.checked_sub(1)?;
        let from = t.checked_add(i.lo as usize)?;
        let to = match i.hi {
            Bound::Samples(h) => t.saturating_add(h as usize).min(last),
            Bound::End => last,
        };
        (from <= to).then_some((from, to))
    }

    /// The past window `[t - hi, t - lo]` cut at 0, `None` when it is empty.
    fn past_window(i: Interval, t: usize) -> Option<(usize, usize)> {
        let to = t.checked_sub(i.lo as usize)?;
        let from = match i.hi {
            Bound::Samples(h) => t.saturating_sub(h as usize),
            Bound::End => 0,
        };
        (from <= to).then_some((from, to))
    }

    /// `max over s in window of min(q[s], min(p[t ..= s-1]))` at every sample `t`.
    fn until(&mut self, i: Interval, p: &[usize], q: &[usize]) -> Result<Vec<usize>, StartError> {
        let mut out = Vec::with_capacity(self.samples);
        for t in 0..self.samples {
            let Some((from, to)) = self.future_window(i, t) else {
                out.push(self.fold_ids(Vec::new(), false)?);
                continue;
            };
            let mut candidates = Vec::new();
            let mut inner: Option<usize> = None;
            for s in t..=to {
                let (Some(&qs), Some(&ps)) = (q.get(s), p.get(s)) else {
                    break;
                };
                if s >= from {
                    candidates.push(match inner {
                        None => qs,
                        Some(c) => self.push(Op::Min(vec![qs, c]))?,
                    });
                }
                if s < to {
                    inner = Some(match inner {
                        None => ps,
                        Some(c) => self.push(Op::Min(vec![c, ps]))?,
                    });
                }
            }
            out.push(self.fold_ids(candidates, false)?);
        }
        Ok(out)
    }

    /// `max over s in [t - hi, t - lo] of min(q[s], min(p[s+1 ..= t]))` at every sample `t`.
    fn since(&mut self, i: Interval, p: &[usize], q: &[usize]) -> Result<Vec<usize>, StartError> {
        let mut out = Vec::with_capacity(self.samples);
        for t in 0..self.samples {
            let Some((from, to)) = Self::past_window(i, t) else {
                out.push(self.fold_ids(Vec::new(), false)?);
                continue;
            };
            let mut candidates = Vec::new();
            let mut inner: Option<usize> = None;
            for s in (from..=t).rev() {
                let Some(&qs) = q.get(s) else { break };
                if s <= to {
                    candidates.push(match inner {
                        None => qs,
                        Some(c) => self.push(Op::Min(vec![qs, c]))?,
                    });
                }
                if let Some(&ps) = p.get(s) {
                    inner = Some(match inner {
                        None => ps,
                        Some(c) => self.push(Op::Min(vec![c, ps]))?,
                    });
                }
            }
            out.push(self.fold_ids(candidates, false)?);
        }
        Ok(out)
    }

    fn negate_all(&mut self, xs: &[usize]) -> Result<Vec<usize>, StartError> {
        xs.iter().map(|&x| self.push(Op::Neg(x))).collect()
    }

    /// The operation of node `kind` at every sample, its children's being in `at`.
    fn node(
        &mut self,
        kind: &Formula,
        at: &[Option<Vec<usize>>],
    ) -> Result<Vec<usize>, StartError> {
        let n = self.samples;
        let child = |id: &FormulaId| -> Result<Vec<usize>, StartError> {
            at.get(id.index())
                .cloned()
                .flatten()
                .ok_or(StartError::UnorderedFormula { id: id.0 })
        };
        let mut out = Vec::with_capacity(n);
        match kind {
            Formula::True | Formula::False => {
                let v = if matches!(kind, Formula::True) {
                    f64::INFINITY
                } else {
                    f64::NEG_INFINITY
                };
                let c = self.push(Op::Const(v))?;
                out = vec![c; n];
            }
            Formula::Predicate(p) => {
                for t in 0..n {
                    out.push(self.predicate(p, t)?);
                }
            }
            Formula::Not(c) => out = self.negate_all(&child(c)?)?,
            Formula::And(cs) | Formula::Or(cs) => {
                let meet = matches!(kind, Formula::And(_));
                let values: Vec<Vec<usize>> = cs.iter().map(child).collect::<Result<_, _>>()?;
                for t in 0..n {
                    let ids = values.iter().filter_map(|v| v.get(t).copied()).collect();
                    out.push(self.fold_ids(ids, meet)?);
                }
            }
            Formula::Implies(p, q) => {
                let (p, q) = (child(p)?, child(q)?);
                for (&a, &b) in p.iter().zip(&q) {
                    let na = self.push(Op::Neg(a))?;
                    out.push(self.push(Op::Max(vec![na, b]))?);
                }
            }
            Formula::Iff(p, q) => {
                // RTAMT's `-|p - q|`, the monitor's default.
                let (p, q) = (child(p)?, child(q)?);
                for (&a, &b) in p.iter().zip(&q) {
                    let d1 = self.push(Op::Diff(a, b))?;
                    let d2 = self.push(Op::Diff(b, a))?;
                    out.push(self.push(Op::Min(vec![d1, d2]))?);
                }
            }
            Formula::Always(i, c) | Formula::Eventually(i, c) => {
                let meet = matches!(kind, Formula::Always(..));
                let xs = child(c)?;
                for t in 0..n {
                    out.push(match self.future_window(*i, t) {
                        Some((from, to)) => self.fold(&xs, from, to, meet)?,
                        None => self.fold_ids(Vec::new(), meet)?,
                    });
                }
            }
            Formula::Historically(i, c) | Formula::Once(i, c) => {
                let meet = matches!(kind, Formula::Historically(..));
                let xs = child(c)?;
                for t in 0..n {
                    out.push(match Self::past_window(*i, t) {
                        Some((from, to)) => self.fold(&xs, from, to, meet)?,
                        None => self.fold_ids(Vec::new(), meet)?,
                    });
                }
            }
            Formula::Until(i, p, q) => out = self.until(*i, &child(p)?, &child(q)?)?,
            Formula::Release(i, p, q) => {
                // p release q = !(!p until !q).
                let np = self.negate_all(&child(p)?)?;
                let nq = self.negate_all(&child(q)?)?;
                let u = self.until(*i, &np, &nq)?;
                out = self.negate_all(&u)?;
            }
            Formula::Since(i, p, q) => out = self.since(*i, &child(p)?, &child(q)?)?,
        }
        Ok(out)
    }
}

fn children(kind: &Formula) -> Vec<FormulaId> {
    match kind {
        Formula::True | Formula::False | Formula::Predicate(_) => Vec::new(),
        Formula::Not(c)
        | Formula::Always(_, c)
        | Formula::Eventually(_, c)
        | Formula::Historically(_, c)
        | Formula::Once(_, c) => vec![*c],
        Formula::And(cs) | Formula::Or(cs) => cs.clone(),
        Formula::Implies(p, q)
        | Formula::Iff(p, q)
        | Formula::Until(_, p, q)
        | Formula::Release(_, p, q)
        | Formula::Since(_, p, q) => vec![*p, *q],
    }
}

impl Tape {
    /// The smooth robustness of every requirement of `spec` at sample 0 over `samples`
    /// samples (their minimum), with [`Conjuncts::WithRanges`] and-ed with the declared
    /// ranges of its predicted signals. `inputs` are the MILP's input columns, in the order
    /// of the input vector; `columns` the MILP's column count.
    pub(crate) fn new(
        spec: &Spec,
        source: &impl TrajectorySource,
        inputs: &[VarId],
        columns: usize,
        samples: usize,
        conjuncts: Conjuncts,
    ) -> Result<Tape, StartError> {
        let mut position = vec![None; columns];
        for (j, v) in inputs.iter().enumerate() {
            if let Some(slot) = position.get_mut(v.index()) {
                *slot = Some(j);
            }
        }
        let mut b = Builder {
            spec,
            source,
            position,
            samples,
            ops: Vec::new(),
            leaves: Vec::new(),
            leaf_constants: Vec::new(),
        };
        let count = spec.formulas.len();
        let mut reachable = vec![false; count];
        for r in &spec.requirements {
            if let Some(slot) = reachable.get_mut(r.formula.index()) {
                *slot = true;
            }
        }
        for (index, node) in spec.formulas.iter().enumerate().rev() {
            if reachable.get(index).copied().unwrap_or(false) {
                for c in children(&node.kind) {
                    if let Some(slot) = reachable.get_mut(c.index()) {
                        *slot = true;
                    }
                }
            }
        }
        let mut at: Vec<Option<Vec<usize>>> = vec![None; count];
        for (index, node) in spec.formulas.iter().enumerate() {
            if reachable.get(index).copied().unwrap_or(false) {
                let ids = b.node(&node.kind, &at)?;
                if let Some(slot) = at.get_mut(index) {
                    *slot = Some(ids);
                }
            }
        }
        let with_ranges = conjuncts == Conjuncts::WithRanges;
        let mut conjuncts = Vec::new();
        for r in &spec.requirements {
            let first = at
                .get(r.formula.index())
                .and_then(|v| v.as_ref())
                .and_then(|v| v.first().copied())
                .ok_or(StartError::UnorderedFormula { id: r.formula.0 })?;
            conjuncts.push(first);
        }
        for (id, signal) in spec.signal_ids() {
            let (true, Some(range), Role::Output | Role::State) =
                (with_ranges, signal.range, signal.role)
            else {
                continue;
            };
            for t in 0..samples {
                // A signal nothing provides is not constrained by the MILP either.
                let Ok(s) = b.signal(id, t) else { break };
                if s.is_constant() {
                    continue;
                }
                let mut above = s.clone();
                above.add_constant(-range.lo);
                let mut below = s.scaled(-1.0);
                below.add_constant(range.hi);
                conjuncts.push(b.leaf(above)?);
                conjuncts.push(b.leaf(below)?);
            }
        }
        let root = b.fold_ids(conjuncts, true)?;
        Ok(Tape {
            ops: b.ops,
            leaves: b.leaves,
            leaf_constants: b.leaf_constants,
            root,
            dim: inputs.len(),
        })
    }

    /// Operations on the tape.
    pub(crate) fn len(&self) -> usize {
        self.ops.len()
    }

    /// The spread (largest minus smallest) of the leaves' values at `u`.
    pub(super) fn spread(&self, u: &[f64]) -> f64 {
        let mut lo = f64::INFINITY;
        let mut hi = f64::NEG_INFINITY;
        for (terms, c) in self.leaves.iter().zip(&self.leaf_constants) {
            let v = dot(terms, u) + c;
            lo = lo.min(v);
            hi = hi.max(v);
        }
        hi - lo
    }

    /// The value of every operation at `u` with sharpness `k` (`inf`: the hard robustness).
    pub(super) fn forward(&self, u: &[f64], k: f64, values: &mut Vec<f64>) -> f64 {
        values.clear();
        for op in &self.ops {
            let v = match op {
                Op::Const(c) => *c,
                Op::Leaf(l) => {
                    let terms = self.leaves.get(*l).map_or(&[][..], Vec::as_slice);
                    dot(terms, u) + self.leaf_constants.get(*l).copied().unwrap_or(0.0)
                }
                Op::Neg(a) => -get(values, *a),
                Op::Diff(a, b) => {
                    let (x, y) = (get(values, *a), get(values, *b));
                    if x == y { 0.0 } else { x - y }
                }
                Op::Min(cs) => soft_min(cs.iter().map(|&c| get(values, c)), k),
                Op::Max(cs) => -soft_min(cs.iter().map(|&c| -get(values, c)), k),
            };
            values.push(v);
        }
        get(values, self.root)
    }

    /// The gradient at the point of the last [`Tape::forward`] (`values`) into `grad`.
    pub(super) fn backward(
        &self,
        values: &[f64],
        k: f64,
        adjoint: &mut Vec<f64>,
        grad: &mut [f64],
    ) {
        adjoint.clear();
        adjoint.resize(self.ops.len(), 0.0);
        grad.iter_mut().for_each(|g| *g = 0.0);
        if let Some(a) = adjoint.get_mut(self.root) {
            *a = 1.0;
        }
        for (i, op) in self.ops.iter().enumerate().rev() {
            let a = adjoint.get(i).copied().unwrap_or(0.0);
            if a == 0.0 {
                continue;
            }
            let out = get(values, i);
            let mut add = |j: usize, d: f64| {
                if let Some(x) = adjoint.get_mut(j) {
                    *x += d;
                }
            };
            match op {
                Op::Const(_) => {}
                Op::Leaf(l) => {
                    for &(j, c) in self.leaves.get(*l).map_or(&[][..], Vec::as_slice) {
                        if let Some(g) = grad.get_mut(j) {
                            *g += a * c;
                        }
                    }
                }
                Op::Neg(c) => add(*c, -a),
                Op::Diff(x, y) => {
                    add(*x, a);
                    add(*y, -a);
                }
                // d softmin / d v_j = exp(-k (v_j - out)): the weights sum to 1.
                Op::Min(cs) | Op::Max(cs) if out.is_finite() => {
                    let sign = if matches!(op, Op::Min(_)) { -1.0 } else { 1.0 };
                    for &c in cs {
                        let v = get(values, c);
                        if v.is_finite() {
                            add(c, a * (sign * k * (v - out)).exp());
                        }
                    }
                }
                Op::Min(_) | Op::Max(_) => {}
            }
        }
    }
}

fn get(values: &[f64], i: usize) -> f64 {
    values.get(i).copied().unwrap_or(f64::NAN)
}

fn dot(terms: &[(usize, f64)], u: &[f64]) -> f64 {
    terms
        .iter()
        .map(|&(j, c)| c * u.get(j).copied().unwrap_or(0.0))
        .sum()
}

/// `-ln(sum exp(-k v)) / k`, shifted by the minimum so that no term overflows; the minimum
/// itself for `k = inf` or an infinite minimum.
fn soft_min(values: impl Iterator<Item = f64> + Clone, k: f64) -> f64 {
    let m = values.clone().fold(f64::INFINITY, f64::min);
    if !m.is_finite() || k.is_infinite() {
        return m;
    }
    let sum: f64 = values.map(|v| (-k * (v - m)).exp()).sum();
    m - sum.ln() / k
}

/// The hard robustness of `tape` at `u`.
#[cfg(test)]
pub(crate) fn robustness(tape: &Tape, u: &[f64]) -> f64 {
    let mut values = Vec::with_capacity(tape.len());
    tape.forward(u, f64::INFINITY, &mut values)
}

#[cfg(test)]
mod tests;
