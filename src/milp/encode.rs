//! The STL encoder: [`Program`] + [`TrajectorySource`] → rows and columns in a [`MilpModel`].
//!
//! Both encodings are one-sided (the formula is in negation normal form, so every subformula
//! occurs positively): the MILP only needs "if this literal is 1, the subformula holds" (boolean)
//! or "if this literal is 1, `rho` is at most the subformula's robustness" (robust).
//!
//! - A guard literal is an affine expression in the model's columns, at most 1; the encoding of
//!   an item under it promises "literal = 1 ⇒ the item holds". A row is guarded with a big-M
//!   derived from bounds, so that a literal `<= 0` relaxes it completely.
//! - Conjunctions and `always` pass their literal down unchanged: no binary.
//! - The *own literal* of a (subformula, sample) is created once and shared by every parent
//!   that needs it. It is in `[0, 1]` and promises "positive ⇒ the item holds": a binary for a
//!   predicate or a conjunction over predicates (whose rows it guards), a continuous column
//!   for a disjunction (`z <= sum(operands' own literals)`) or for a conjunction whose operands
//!   have own literals (`z <= each`).
//! - A disjunction of `n` operands under `lit` uses the own literals of `n - 1` of them and
//!   passes `lit - sum(others)` to the last one, which therefore needs no own literal: one
//!   binary for the warm-water `phi2` per sample. When `lit = 1`, either some other operand's
//!   literal is positive (it holds) or the last one gets exactly 1.
//! - Known samples fold at compile time; so do predicates decided by the bounds.
//!
//! Completeness: for a trajectory that satisfies the spec, setting every own literal to 1
//! exactly where its item holds (0 elsewhere) makes every guard literal an integer `<= 1`, and
//! every row is then either enforced on a true item or fully relaxed.
//!
//! The semantics are the monitor's: windows are truncated at `end` and at sample 0, `until`
//! needs its left operand on `[i, t-1]`, `since` on `[t+1, i]`; strict inequalities hold by at
//! least [`STRICT_MARGIN`] in the boolean encoding.

use std::ops::Range;

// Small keys hashed often: the Fx hash (rustc's) is much cheaper than SipHash here, and
// nothing hashed comes from an adversary.
use rustc_hash::{FxHashMap as HashMap, FxHashSet as HashSet};

use crate::hir::SignalId;
use crate::ir::{NodeId, NodeKind, Pred, Program, Window};

use super::big_m::{self, BigM, LARGE_BIG_M};
use super::error::{EncodeError, MissingSample, UnboundedRobustness, UnboundedSignal};
use super::model::{LinExpr, MilpModel, Origin, Sense, VarId, VarKind};
pub use super::options::{
    BeyondHorizon, BigMRange, EncodeOptions, Encoded, Encoding, LargeBigM, RequirementStats,
    RobustGoal, STRICT_MARGIN,
};
use super::source::{SampleValue, TrajectorySource, role_keyword};

/// Upper limit of the memo tables' initial capacity (entries), so that a long run does not
/// reserve memory for pairs it never visits.
const MAX_PRESIZE: usize = 1 << 14;

/// Encodes every requirement of `program`, evaluated at sample 0, over `source` into `model`.
pub fn encode(
    program: &Program,
    source: &dyn TrajectorySource,
    model: &mut MilpModel,
    opts: &EncodeOptions,
) -> Result<Encoded, EncodeError> {
    // Most (node, sample) pairs are visited: size the tables once instead of rehashing.
    let capacity = program
        .nodes
        .len()
        .saturating_mul(program.end as usize + 1)
        .min(MAX_PRESIZE);
    let mut enc = Encoder {
        program,
        source,
        model,
        opts: *opts,
        preds: HashMap::with_capacity_and_hasher(capacity / 2, Default::default()),
        folds: HashMap::with_capacity_and_hasher(capacity, Default::default()),
        choices: HashMap::with_capacity_and_hasher(capacity / 4, Default::default()),
        enforced: HashSet::with_capacity_and_hasher(capacity, Default::default()),
        rho: None,
        requirement: 0,
        big_m: None,
        warned: HashSet::default(),
        warnings: Vec::new(),
    };
    enc.run()
}

/// A (subformula, sample) pair, or one operand of a binary temporal operator.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
enum Item {
    /// Node at an absolute sample.
    At(NodeId, u32),
    /// Of the until/release/since/trigger node evaluated at `at`, the disjunct or conjunct for
    /// the right operand at `t`.
    Term { node: NodeId, at: u32, t: u32 },
}

/// The folded value of an item: a constant robustness (`+inf` true, `-inf` false), or open
/// with bounds on its robustness.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Fold {
    Const(f64),
    Open { lo: f64, hi: f64 },
}

/// What a predicate at a sample evaluates to.
#[derive(Clone, Debug)]
enum PredVal {
    Const(f64),
    Beyond,
    Expr(LinExpr, f64, f64),
}

/// An item's structure.
enum Shape {
    Pred(NodeId, u32),
    Const(f64),
    All(Vec<Item>),
    Any(Vec<Item>),
}

/// A literal: an affine expression in columns (see the module documentation for what guard
/// and own literals promise).
#[derive(Clone, Debug)]
struct Lit {
    expr: LinExpr,
}

impl Lit {
    fn one() -> Self {
        Lit {
            expr: LinExpr::constant(1.0),
        }
    }

    fn zero() -> Self {
        Lit {
            expr: LinExpr::constant(0.0),
        }
    }

    fn is_one(&self) -> bool {
        self.expr.is_constant() && self.expr.constant_term() >= 1.0
    }
}

struct Encoder<'a> {
    program: &'a Program,
    source: &'a dyn TrajectorySource,
    model: &'a mut MilpModel,
    opts: EncodeOptions,
    preds: HashMap<(NodeId, u32), PredVal>,
    folds: HashMap<Item, Fold>,
    choices: HashMap<Item, Lit>,
    enforced: HashSet<Item>,
    rho: Option<VarId>,
    /// Index of the requirement being encoded (for names and provenance).
    requirement: usize,
    big_m: Option<BigMRange>,
    warned: HashSet<NodeId>,
    warnings: Vec<LargeBigM>,
}

impl Encoder<'_> {
    fn run(&mut self) -> Result<Encoded, EncodeError> {
        let program = self.program;
        if let Encoding::Robust(goal) = self.opts.encoding {
            let mut hi = f64::INFINITY;
            for root in &program.requirements {
                let h = match self.fold(Item::At(root.node, 0))? {
                    // A false root gets its infeasible row; it must not make the bound `-inf`.
                    Fold::Const(c) if c == f64::NEG_INFINITY => continue,
                    Fold::Const(c) => c,
                    Fold::Open { hi, .. } => hi,
                };
                hi = hi.min(h);
            }
            let lo = match goal {
                RobustGoal::Maximize => f64::NEG_INFINITY,
                RobustGoal::AtLeast(min) => min,
            };
            let rho = self
                .model
                .add_var("rho", VarKind::Continuous, lo, hi, Origin::default());
            if goal == RobustGoal::Maximize {
                self.model.set_sense(Sense::Maximize);
                self.model.add_objective_term(rho, 1.0);
            }
            self.rho = Some(rho);
        }
        let mut requirements = Vec::with_capacity(program.requirements.len());
        for (index, root) in program.requirements.iter().enumerate() {
            self.requirement = index;
            let (rows0, vars0) = (self.model.num_rows(), self.model.num_vars());
            let bins0 = self.model.num_integer_vars();
            self.imply(&Lit::one(), Item::At(root.node, 0))?;
            let binaries = self.model.num_integer_vars() - bins0;
            let nonzeros = self
                .model
                .rows()
                .get(rows0..)
                .map_or(0, |rows| rows.iter().map(|r| r.expr.len()).sum());
            requirements.push(RequirementStats {
                name: root.name.clone(),
                rows: self.model.num_rows() - rows0,
                nonzeros,
                binaries,
                continuous: self.model.num_vars() - vars0 - binaries,
            });
        }
        Ok(Encoded {
            rho: self.rho,
            requirements,
            big_m: self.big_m.take(),
            warnings: std::mem::take(&mut self.warnings),
            predicate_samples: self.preds.len(),
        })
    }

    fn node_kind(&self, node: NodeId) -> Option<&NodeKind> {
        self.program.node(node).map(|n| &n.kind)
    }

    // ---- structure -------------------------------------------------------------------------

    /// Samples `i + lo ..= min(i + hi, end)` (as a half-open range).
    fn future(&self, i: u32, w: Window) -> Range<u64> {
        let end = u64::from(self.program.end);
        let first = u64::from(i) + u64::from(w.lo);
        let last = (u64::from(i) + u64::from(w.hi)).min(end);
        // Empty when the window starts after `end`.
        first..(last + 1).max(first)
    }

    /// Samples `max(i - hi, 0) ..= i - lo` (as a half-open range).
    fn past(i: u32, w: Window) -> Range<u64> {
        match i.checked_sub(w.lo) {
            Some(last) => u64::from(i.saturating_sub(w.hi))..u64::from(last) + 1,
            // Empty before sample `lo`: the past before the run is not assumed.
            None => 0..0,
        }
    }

    fn shape(&self, item: Item) -> Shape {
        // Samples are at most `end`, a `u32`: the conversions never fail.
        let at = |node: NodeId, ts: Range<u64>| -> Vec<Item> {
            ts.filter_map(|t| u32::try_from(t).ok())
                .map(|t| Item::At(node, t))
                .collect()
        };
        let terms = |node: NodeId, i: u32, ts: Range<u64>| -> Vec<Item> {
            ts.filter_map(|t| u32::try_from(t).ok())
                .map(|t| Item::Term { node, at: i, t })
                .collect()
        };
        match item {
            Item::At(node, i) => match self.node_kind(node) {
                None | Some(NodeKind::False) => Shape::Const(f64::NEG_INFINITY),
                Some(NodeKind::True) => Shape::Const(f64::INFINITY),
                Some(NodeKind::Pred(_)) => Shape::Pred(node, i),
                Some(NodeKind::And(cs)) => Shape::All(cs.iter().map(|&c| Item::At(c, i)).collect()),
                Some(NodeKind::Or(cs)) => Shape::Any(cs.iter().map(|&c| Item::At(c, i)).collect()),
                Some(NodeKind::Always(w, c)) => Shape::All(at(*c, self.future(i, *w))),
                Some(NodeKind::Eventually(w, c)) => Shape::Any(at(*c, self.future(i, *w))),
                Some(NodeKind::Historically(w, c)) => Shape::All(at(*c, Self::past(i, *w))),
                Some(NodeKind::Once(w, c)) => Shape::Any(at(*c, Self::past(i, *w))),
                Some(NodeKind::Until(w, ..)) => Shape::Any(terms(node, i, self.future(i, *w))),
                Some(NodeKind::Release(w, ..)) => Shape::All(terms(node, i, self.future(i, *w))),
                Some(NodeKind::Since(w, ..)) => Shape::Any(terms(node, i, Self::past(i, *w))),
                Some(NodeKind::Trigger(w, ..)) => Shape::All(terms(node, i, Self::past(i, *w))),
            },
            Item::Term { node, at: i, t } => {
                // until/release: right operand at t, left on [i, t-1]; since/trigger: left on
                // [t+1, i].
                let (lhs, rhs, range, conj) = match self.node_kind(node) {
                    Some(NodeKind::Until(_, a, b)) => (*a, *b, i..t, true),
                    Some(NodeKind::Release(_, a, b)) => (*a, *b, i..t, false),
                    Some(NodeKind::Since(_, a, b)) => {
                        (*a, *b, t.saturating_add(1)..i.saturating_add(1), true)
                    }
                    Some(NodeKind::Trigger(_, a, b)) => {
                        (*a, *b, t.saturating_add(1)..i.saturating_add(1), false)
                    }
                    _ => return Shape::Const(f64::NEG_INFINITY),
                };
                let mut items = Vec::with_capacity(range.len() + 1);
                items.push(Item::At(rhs, t));
                items.extend(range.map(|s| Item::At(lhs, s)));
                if conj {
                    Shape::All(items)
                } else {
                    Shape::Any(items)
                }
            }
        }
    }

    // ---- folding ---------------------------------------------------------------------------

    fn pred_value(&mut self, node: NodeId, k: u32) -> Result<&PredVal, EncodeError> {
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

    fn evaluate(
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

    fn signal_name(&self, signal: SignalId) -> String {
        self.program
            .signal(signal)
            .map_or_else(|| format!("#{}", signal.0), |s| s.name.clone())
    }

    fn strict(&self, node: NodeId) -> bool {
        matches!(self.node_kind(node), Some(NodeKind::Pred(p)) if p.strict)
    }

    /// The boolean threshold of a predicate: `e >= 0`, or `e >= STRICT_MARGIN` for `e > 0`.
    fn threshold(&self, node: NodeId) -> f64 {
        if self.strict(node) {
            STRICT_MARGIN
        } else {
            0.0
        }
    }

    fn robust(&self) -> bool {
        matches!(self.opts.encoding, Encoding::Robust(_))
    }

    fn fold(&mut self, item: Item) -> Result<Fold, EncodeError> {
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
    fn fold_junction(&mut self, items: &[Item], conj: bool) -> Result<Fold, EncodeError> {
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
        Ok(if open {
            Fold::Open { lo, hi }
        } else {
            Fold::Const(lo)
        })
    }

    // ---- rows ------------------------------------------------------------------------------

    fn node_of(item: Item) -> (NodeId, u32, Option<u32>) {
        match item {
            Item::At(n, k) => (n, k, None),
            Item::Term { node, at, t } => (node, at, Some(t)),
        }
    }

    /// Appends `<op><node>.t<k>` (and `.s<t>` for a term) to `out`: one buffer per name, since
    /// names are a good part of the encoder's time.
    fn write_label(&self, out: &mut String, item: Item) {
        use std::fmt::Write as _;
        let (node, k, t) = Self::node_of(item);
        out.push_str(self.program.kind_name(node));
        let _ = write!(out, "{}.t{k}", node.0);
        if let Some(t) = t {
            let _ = write!(out, ".s{t}");
        }
    }

    /// `<prefix><op><node>.t<k>`, the name of an auxiliary column.
    fn item_label(&self, prefix: &str, item: Item) -> String {
        let mut out = String::with_capacity(24);
        out.push_str(prefix);
        self.write_label(&mut out, item);
        out
    }

    fn origin(&self, item: Item) -> Origin {
        let (node, k, _) = Self::node_of(item);
        let n = self.program.node(node);
        Origin {
            span: n.map(|n| n.span).unwrap_or_default(),
            requirement: u32::try_from(self.requirement).ok(),
            formula: n.map(|n| n.formula),
            sample: Some(k),
        }
    }

    fn row_name(&self, item: Item) -> String {
        let spec = self
            .program
            .requirements
            .get(self.requirement)
            .map_or("spec", |r| r.name.as_str());
        let mut out = String::with_capacity(spec.len() + 24);
        out.push_str(spec);
        out.push('.');
        self.write_label(&mut out, item);
        out
    }

    fn add_ge(&mut self, item: Item, expr: LinExpr, lo: f64) {
        let name = self.row_name(item);
        let origin = self.origin(item);
        self.model.add_ge(name, expr, lo, origin);
    }

    /// The row `f >= theta`, guarded by `lit` with a big-M from the bounds of `f`.
    fn guarded_row(
        &mut self,
        lit: &Lit,
        item: Item,
        f: LinExpr,
        theta: f64,
    ) -> Result<(), EncodeError> {
        if lit.is_one() {
            self.add_ge(item, f, theta);
            return Ok(());
        }
        // With `f = terms + c`, `lo` the lower bound of `terms` and `M = theta - c - lo`, the row
        // `f + M (1 - lit) >= theta` is `terms - M lit_terms >= lo + M lit_const`. Writing the
        // right-hand side from `lo` avoids the cancellation in `theta - c - M`.
        let c = f.constant_term();
        let mut terms = f;
        terms.add_constant(-c);
        let (m, lo) = match (
            BigM::to_relax(self.model, &terms, theta - c),
            big_m::lower_bound(self.model, &terms),
        ) {
            (Ok(None), _) => return Ok(()),
            (Ok(Some(m)), Ok(lo)) => (m, lo),
            (Err(var), _) | (_, Err(var)) => return Err(self.unbounded(item, var)),
        };
        let mut row = terms;
        let lit_const = lit.expr.constant_term();
        row.add_scaled(&lit.expr, -m.value());
        row.add_constant(m.value() * lit_const);
        let name = self.row_name(item);
        self.note_big_m(m.value(), &name, item);
        let origin = self.origin(item);
        self.model
            .add_ge(name, row, lo + m.value() * lit_const, origin);
        Ok(())
    }

    fn note_big_m(&mut self, m: f64, row: &str, item: Item) {
        match &mut self.big_m {
            None => {
                self.big_m = Some(BigMRange {
                    min: m,
                    max: m,
                    max_row: row.to_owned(),
                })
            }
            Some(range) => {
                range.min = range.min.min(m);
                if m > range.max {
                    range.max = m;
                    row.clone_into(&mut range.max_row);
                }
            }
        }
        let (node, _, _) = Self::node_of(item);
        if m > LARGE_BIG_M && self.warned.insert(node) {
            let at = self.program.node(node).map(|n| n.span).unwrap_or_default();
            self.warnings.push(LargeBigM {
                value: m,
                row: row.to_owned(),
                at,
            });
        }
    }

    fn unbounded(&self, item: Item, var: VarId) -> EncodeError {
        let (node, _, _) = Self::node_of(item);
        let at = self.program.node(node).map(|n| n.span).unwrap_or_default();
        if Some(var) == self.rho {
            let (requirement, at) = self
                .program
                .requirements
                .get(self.requirement)
                .map_or((String::new(), at), |r| (r.name.clone(), r.span));
            return UnboundedRobustness { requirement, at }.into();
        }
        let v = self.model.var(var);
        let signal = v
            .and_then(|v| v.signal)
            .and_then(|(s, _)| self.program.signal(s));
        UnboundedSignal {
            signal: signal.map_or_else(String::new, |s| s.name.clone()),
            role: signal.map_or("output", |s| role_keyword(s.role)),
            column: v.map_or_else(String::new, |v| v.name.clone()),
            at,
            decl: signal.map(|s| s.span).unwrap_or_default(),
        }
        .into()
    }

    /// The row of a predicate (or, in the robust encoding, a constant robustness) under `lit`.
    fn leaf_row(
        &mut self,
        lit: &Lit,
        item: Item,
        value: LinExpr,
        theta: f64,
    ) -> Result<(), EncodeError> {
        let f = match self.rho {
            Some(rho) => {
                let mut f = value;
                f.add_term(rho, -1.0);
                f
            }
            None => value,
        };
        self.guarded_row(lit, item, f, theta)
    }

    // ---- implications ----------------------------------------------------------------------

    /// Adds rows so that `lit = 1` implies `item` (boolean) or `rho <= robustness(item)`
    /// (robust), and that every row is relaxed when `lit <= 0`.
    fn imply(&mut self, lit: &Lit, item: Item) -> Result<(), EncodeError> {
        match self.fold(item)? {
            Fold::Const(c) if c == f64::INFINITY => return Ok(()),
            Fold::Const(c) if c == f64::NEG_INFINITY => {
                self.false_row(lit, item);
                return Ok(());
            }
            Fold::Const(c) => {
                return self.leaf_row(lit, item, LinExpr::constant(c), 0.0);
            }
            Fold::Open { .. } => {}
        }
        if lit.is_one() {
            if !self.enforced.insert(item) {
                return Ok(());
            }
        } else if let Some(own) = self.choices.get(&item) {
            // Already encoded under its own literal: require that one instead.
            let mut row = own.expr.clone();
            row.add_scaled(&lit.expr, -1.0);
            self.add_ge(item, row, 0.0);
            return Ok(());
        }
        match self.shape(item) {
            Shape::Const(_) => Ok(()),
            Shape::Pred(node, k) => {
                let PredVal::Expr(e, _, _) = self.pred_value(node, k)? else {
                    return Ok(());
                };
                let e = e.clone();
                let theta = if self.robust() {
                    0.0
                } else {
                    self.threshold(node)
                };
                self.leaf_row(lit, item, e, theta)
            }
            Shape::All(items) => {
                for child in items {
                    self.imply(lit, child)?;
                }
                Ok(())
            }
            Shape::Any(items) => self.disjunction(lit, item, &items),
        }
    }

    /// `lit <= 0`: the item is false. For the constant literal 1 this is an infeasible row,
    /// named after the cause.
    fn false_row(&mut self, lit: &Lit, item: Item) {
        if lit.expr.is_constant() && !lit.is_one() {
            return;
        }
        let name = format!("{}.false", self.row_name(item));
        let origin = self.origin(item);
        self.model.add_ge(name, lit.expr.scaled(-1.0), 0.0, origin);
    }

    /// Whether `shape(item)` is [`Shape::Any`], without building it.
    fn is_disjunctive(&self, item: Item) -> bool {
        match item {
            Item::At(node, _) => matches!(
                self.node_kind(node),
                Some(
                    NodeKind::Or(_)
                        | NodeKind::Eventually(..)
                        | NodeKind::Once(..)
                        | NodeKind::Until(..)
                        | NodeKind::Since(..)
                )
            ),
            Item::Term { node, .. } => matches!(
                self.node_kind(node),
                Some(NodeKind::Release(..) | NodeKind::Trigger(..))
            ),
        }
    }

    fn disjunction(&mut self, lit: &Lit, item: Item, items: &[Item]) -> Result<(), EncodeError> {
        let mut open = Vec::with_capacity(items.len());
        for &child in items {
            match self.fold(child)? {
                Fold::Const(c) if c == f64::NEG_INFINITY => {}
                Fold::Const(c) if c == f64::INFINITY => return Ok(()),
                _ => open.push(child),
            }
        }
        match open.as_slice() {
            [] => {
                self.false_row(lit, item);
                return Ok(());
            }
            [only] => return self.imply(lit, *only),
            _ => {}
        }
        // The operand that gets `lit - sum(others)` instead of an own literal: the one whose own
        // literal would cost most (a binary, then a continuous column); the last of equals.
        let mut pushed = None;
        let mut best = 0u8;
        for (i, &child) in open.iter().enumerate() {
            let cost = self.literal_cost(child)?;
            if cost > 0 && cost >= best {
                best = cost;
                pushed = Some(i);
            }
        }
        let mut sum = LinExpr::new();
        for (i, &child) in open.iter().enumerate() {
            if Some(i) != pushed {
                let l = self.choice(child)?;
                sum.add_scaled(&l.expr, 1.0);
            }
        }
        match pushed.and_then(|i| open.get(i)) {
            Some(&child) => {
                let mut rest = lit.expr.clone();
                rest.add_scaled(&sum, -1.0);
                self.imply(&Lit { expr: rest }, child)
            }
            None => {
                // sum(literals) >= lit.
                sum.add_scaled(&lit.expr, -1.0);
                self.add_ge(item, sum, 0.0);
                Ok(())
            }
        }
    }

    /// How much an own literal of `item` would add, roughly: 0 if it exists, 1 for a
    /// continuous conjunction literal, 2 for a binary, 3 for a disjunction (a continuous column
    /// plus own literals for all its operands, where passing a literal down needs one fewer).
    fn literal_cost(&mut self, item: Item) -> Result<u8, EncodeError> {
        if self.choices.contains_key(&item) {
            return Ok(0);
        }
        if self.is_disjunctive(item) {
            return Ok(3);
        }
        Ok(match self.shape(item) {
            Shape::All(items) if self.all_have_cheap_literals(&items)? => 1,
            _ => 2,
        })
    }

    /// Whether every open operand of a conjunction is a disjunction or already has a literal,
    /// so that the conjunction's own literal can be continuous.
    fn all_have_cheap_literals(&mut self, items: &[Item]) -> Result<bool, EncodeError> {
        for &child in items {
            if matches!(self.fold(child)?, Fold::Const(_)) {
                // Constants (`+inf`; `-inf` would have folded the conjunction) cost nothing;
                // a finite robust constant needs a binary of its own.
                if self.fold(child)? != Fold::Const(f64::INFINITY) {
                    return Ok(false);
                }
                continue;
            }
            if !(self.choices.contains_key(&child) || self.is_disjunctive(child)) {
                return Ok(false);
            }
        }
        Ok(true)
    }

    /// The memoised literal of `item`: positive only if `item` holds.
    fn choice(&mut self, item: Item) -> Result<Lit, EncodeError> {
        if let Some(l) = self.choices.get(&item) {
            return Ok(l.clone());
        }
        let lit = match self.fold(item)? {
            Fold::Const(c) if c == f64::INFINITY => Lit::one(),
            Fold::Const(c) if c == f64::NEG_INFINITY => Lit::zero(),
            _ => {
                let origin = self.origin(item);
                match self.shape(item) {
                    Shape::Any(items) => {
                        // Continuous: z <= sum of the operands' literals.
                        let z = self.model.add_var(
                            self.item_label("z.", item),
                            VarKind::Continuous,
                            0.0,
                            1.0,
                            origin,
                        );
                        let mut row = LinExpr::term(z, -1.0);
                        for child in items {
                            if let Fold::Const(c) = self.fold(child)? {
                                if c == f64::NEG_INFINITY {
                                    continue;
                                }
                            }
                            let l = self.choice(child)?;
                            row.add_scaled(&l.expr, 1.0);
                        }
                        self.add_ge(item, row, 0.0);
                        Lit {
                            expr: LinExpr::term(z, 1.0),
                        }
                    }
                    Shape::All(items) if self.all_have_cheap_literals(&items)? => {
                        // Continuous: z <= each operand's literal. The operands' literals are
                        // continuous or already exist, so this adds no binary (a binary here
                        // would be one per (conjunction, sample) on top of the operands').
                        let z = self.model.add_var(
                            self.item_label("z.", item),
                            VarKind::Continuous,
                            0.0,
                            1.0,
                            origin,
                        );
                        for child in items {
                            if let Fold::Const(c) = self.fold(child)? {
                                if c == f64::INFINITY {
                                    continue;
                                }
                            }
                            let mut row = self.choice(child)?.expr;
                            row.add_term(z, -1.0);
                            self.add_ge(item, row, 0.0);
                        }
                        Lit {
                            expr: LinExpr::term(z, 1.0),
                        }
                    }
                    Shape::Pred(..) | Shape::All(_) | Shape::Const(_) => {
                        let b = self.model.add_var(
                            self.item_label("b.", item),
                            VarKind::Binary,
                            0.0,
                            1.0,
                            origin,
                        );
                        let lit = Lit {
                            expr: LinExpr::term(b, 1.0),
                        };
                        self.imply(&lit, item)?;
                        lit
                    }
                }
            }
        };
        self.choices.insert(item, lit.clone());
        Ok(lit)
    }
}
