//! The solver-agnostic MILP IR: columns, rows `lo <= expr <= hi`, a linear objective.
//!
//! Input: calls from the encoder (and from callers such as the MPC runner, which add their own
//! columns, rows and objective terms). Output: a [`MilpModel`] that the printers write as
//! listing/LP/MPS text and that [`crate::milp::solve`] hands to HiGHS.

use rustc_hash::FxHashMap;

use crate::hir::{FormulaId, SignalId};
use crate::span::Span;

/// A column of a [`MilpModel`]; its metadata lives in the model.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct VarId(pub u32);

/// A row of a [`MilpModel`]; its metadata lives in the model.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct RowId(pub u32);

impl VarId {
    /// The id as an index into [`MilpModel::vars`].
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

impl RowId {
    /// The id as an index into [`MilpModel::rows`].
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

/// The integrality of a column.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum VarKind {
    /// A real-valued column.
    Continuous,
    /// A 0/1 column (its bounds are clamped to `[0, 1]`).
    Binary,
    /// A general integer column.
    Integer,
}

/// Where a column or row came from: the spec text and, for encoder rows, the requirement,
/// the subformula and the sample.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Origin {
    /// Source span (of the signal declaration for signal columns, of the subformula for rows).
    pub span: Span,
    /// Index of the requirement in [`crate::hir::Spec::requirements`], if any.
    pub requirement: Option<u32>,
    /// The HIR subformula, if any.
    pub formula: Option<FormulaId>,
    /// The absolute sample, if any.
    pub sample: Option<u32>,
}

impl Origin {
    /// An origin with only a span (callers' own columns and rows).
    pub fn span(span: Span) -> Self {
        Origin {
            span,
            ..Origin::default()
        }
    }
}

/// A column: name, integrality, bounds and provenance.
#[derive(Clone, Debug, PartialEq)]
pub struct Var {
    /// Unique name (`u_3`, `rho`, `b.and4.t3`).
    pub name: String,
    /// Integrality.
    pub kind: VarKind,
    /// Lower bound (may be `-inf`).
    pub lo: f64,
    /// Upper bound (may be `+inf`).
    pub hi: f64,
    /// The signal and absolute sample this column stands for, if it is a signal sample.
    pub signal: Option<(SignalId, u32)>,
    /// Provenance.
    pub origin: Origin,
}

/// An affine expression `sum(coef * column) + constant`, kept ordered by column.
///
/// The terms are a vector sorted by column, without zero coefficients. A step's expressions
/// (a dense prediction's output reads every input up to its sample) are cloned, summed and
/// walked at every sample of a closed loop; a vector does each in one allocation and one
/// contiguous pass where a `BTreeMap` went node by node (docs/benchmarks.md, "Ninth slice").
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LinExpr {
    /// INVARIANT: strictly increasing columns, no coefficient `0.0`.
    terms: Vec<(VarId, f64)>,
    constant: f64,
}

impl LinExpr {
    /// The zero expression.
    pub fn new() -> Self {
        LinExpr::default()
    }

    /// A constant expression.
    pub fn constant(value: f64) -> Self {
        LinExpr {
            terms: Vec::new(),
            constant: value,
        }
    }

    /// `coef * var`.
    pub fn term(var: VarId, coef: f64) -> Self {
        let mut e = LinExpr::new();
        e.add_term(var, coef);
        e
    }

    /// Adds `coef * var`; a coefficient that cancels to zero removes the term.
    pub fn add_term(&mut self, var: VarId, coef: f64) {
        if coef == 0.0 {
            return;
        }
        match self.terms.binary_search_by_key(&var, |&(v, _)| v) {
            Ok(at) => {
                let cancelled = self.terms.get_mut(at).is_some_and(|(_, c)| {
                    *c += coef;
                    *c == 0.0
                });
                if cancelled {
                    self.terms.remove(at);
                }
            }
            Err(at) => self.terms.insert(at, (var, coef)),
        }
    }

    /// Adds a constant.
    pub fn add_constant(&mut self, value: f64) {
        self.constant += value;
    }

    /// Adds `scale * other`: the two ordered term lists merged in one pass, each sum as
    /// [`LinExpr::add_term`] forms it (the same bits as adding term by term).
    pub fn add_scaled(&mut self, other: &LinExpr, scale: f64) {
        if scale == 0.0 {
            return;
        }
        self.constant += scale * other.constant;
        let scaled = other
            .terms
            .iter()
            .map(|&(v, c)| (v, scale * c))
            .filter(|&(_, c)| c != 0.0);
        let appends = match (self.terms.last(), other.terms.first()) {
            (Some(&(last, _)), Some(&(first, _))) => last < first,
            _ => true,
        };
        if appends {
            self.terms.extend(scaled);
            return;
        }
        let mut merged = Vec::with_capacity(self.terms.len() + other.terms.len());
        let mut mine = std::mem::take(&mut self.terms).into_iter().peekable();
        for (v, c) in scaled {
            while let Some(&(u, d)) = mine.peek() {
                if u >= v {
                    break;
                }
                merged.push((u, d));
                mine.next();
            }
            match mine.next_if(|&(u, _)| u == v) {
                Some((_, d)) => {
                    let sum = d + c;
                    if sum != 0.0 {
                        merged.push((v, sum));
                    }
                }
                None => merged.push((v, c)),
            }
        }
        merged.extend(mine);
        self.terms = merged;
    }

    /// `scale * self`.
    pub fn scaled(&self, scale: f64) -> LinExpr {
        let mut e = LinExpr::new();
        e.add_scaled(self, scale);
        e
    }

    /// The terms, ordered by column.
    pub fn terms(&self) -> impl ExactSizeIterator<Item = (VarId, f64)> + '_ {
        self.terms.iter().copied()
    }

    /// The coefficient of a column (0 when absent).
    pub fn coef(&self, var: VarId) -> f64 {
        self.terms
            .binary_search_by_key(&var, |&(v, _)| v)
            .ok()
            .and_then(|at| self.terms.get(at))
            .map_or(0.0, |&(_, c)| c)
    }

    /// The constant term.
    pub fn constant_term(&self) -> f64 {
        self.constant
    }

    /// Whether the expression has no column term.
    pub fn is_constant(&self) -> bool {
        self.terms.is_empty()
    }

    /// Number of column terms.
    pub fn len(&self) -> usize {
        self.terms.len()
    }

    /// Whether the expression is `0` (no term, zero constant).
    pub fn is_empty(&self) -> bool {
        self.terms.is_empty() && self.constant == 0.0
    }

    /// The value for column values `values` (indexed by [`VarId`]); `None` if a column is
    /// missing from `values`.
    pub fn eval(&self, values: &[f64]) -> Option<f64> {
        self.terms.iter().try_fold(self.constant, |acc, &(v, c)| {
            values.get(v.index()).map(|x| acc + c * x)
        })
    }
}

/// A row `lo <= expr <= hi` (the constant of `expr` is folded into the bounds).
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    /// Unique name (`phi1.ge3.t7`).
    pub name: String,
    /// The expression, without constant term.
    pub expr: LinExpr,
    /// Lower bound (may be `-inf`).
    pub lo: f64,
    /// Upper bound (may be `+inf`).
    pub hi: f64,
    /// Provenance.
    pub origin: Origin,
}

impl Row {
    /// Whether the row holds at `point` (column values indexed by [`VarId`]) to `tol`,
    /// relative to `max(1, |bound|)`; `false` when a column is missing or the value is not
    /// finite.
    pub fn meets(&self, point: &[f64], tol: f64) -> bool {
        self.expr
            .eval(point)
            .is_some_and(|v| within(v, self.lo, self.hi, tol))
    }
}

/// Whether `v` is finite and in `[lo, hi]` to `tol`, relative to `max(1, |bound|)`.
fn within(v: f64, lo: f64, hi: f64, tol: f64) -> bool {
    v.is_finite() && v >= lo - tol * lo.abs().max(1.0) && v <= hi + tol * hi.abs().max(1.0)
}

/// Optimisation sense.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Sense {
    /// Minimise the objective (also used for pure feasibility problems).
    #[default]
    Minimize,
    /// Maximise the objective.
    Maximize,
}

/// A mixed-integer linear program, independent of any solver.
///
/// Callers may keep adding columns, rows and objective terms after the encoder has run, and
/// solve again: each [`crate::milp::solve`] call hands the current model to the solver.
#[derive(Clone, Debug, Default)]
pub struct MilpModel {
    vars: Vec<Var>,
    rows: Vec<Row>,
    objective: LinExpr,
    sense: Sense,
    /// Names in use, for both columns and rows (LP files want them unique within each kind;
    /// one table is simpler and keeps listings unambiguous). Value: repeats seen so far.
    names: FxHashMap<String, u32>,
}

impl MilpModel {
    /// An empty model (minimise 0).
    pub fn new() -> Self {
        MilpModel::default()
    }

    /// Makes `base` unique among the names already used by appending `.2`, `.3`, ...
    fn unique_name(&mut self, base: String) -> String {
        let Some(&seen) = self.names.get(&base) else {
            self.names.insert(base.clone(), 1);
            return base;
        };
        let mut n = seen;
        loop {
            n += 1;
            let candidate = format!("{base}.{n}");
            if !self.names.contains_key(&candidate) {
                self.names.insert(base, n);
                self.names.insert(candidate.clone(), 1);
                return candidate;
            }
        }
    }

    /// Adds a column and returns its id. The name is made unique if it is taken. Binary columns
    /// get bounds `[max(lo, 0), min(hi, 1)]`.
    pub fn add_var(
        &mut self,
        name: impl Into<String>,
        kind: VarKind,
        lo: f64,
        hi: f64,
        origin: Origin,
    ) -> VarId {
        let (lo, hi) = match kind {
            VarKind::Binary => (lo.max(0.0), hi.min(1.0)),
            VarKind::Continuous | VarKind::Integer => (lo, hi),
        };
        let name = self.unique_name(name.into());
        let id = VarId(u32::try_from(self.vars.len()).unwrap_or(u32::MAX));
        self.vars.push(Var {
            name,
            kind,
            lo,
            hi,
            signal: None,
            origin,
        });
        id
    }

    /// Adds a column standing for signal `signal` at absolute sample `sample`.
    pub fn add_signal_var(
        &mut self,
        name: impl Into<String>,
        signal: (SignalId, u32),
        lo: f64,
        hi: f64,
        origin: Origin,
    ) -> VarId {
        let id = self.add_var(name, VarKind::Continuous, lo, hi, origin);
        if let Some(v) = self.vars.last_mut() {
            v.signal = Some(signal);
        }
        id
    }

    /// Adds the row `lo <= expr <= hi`; the constant of `expr` is moved into the bounds.
    pub fn add_row(
        &mut self,
        name: impl Into<String>,
        lo: f64,
        expr: LinExpr,
        hi: f64,
        origin: Origin,
    ) -> RowId {
        let c = expr.constant;
        let expr = LinExpr {
            terms: expr.terms,
            constant: 0.0,
        };
        let name = self.unique_name(name.into());
        let id = RowId(u32::try_from(self.rows.len()).unwrap_or(u32::MAX));
        self.rows.push(Row {
            name,
            expr,
            lo: lo - c,
            hi: hi - c,
            origin,
        });
        id
    }

    /// Adds `expr >= lo`.
    pub fn add_ge(
        &mut self,
        name: impl Into<String>,
        expr: LinExpr,
        lo: f64,
        origin: Origin,
    ) -> RowId {
        self.add_row(name, lo, expr, f64::INFINITY, origin)
    }

    /// Adds `expr <= hi`.
    pub fn add_le(
        &mut self,
        name: impl Into<String>,
        expr: LinExpr,
        hi: f64,
        origin: Origin,
    ) -> RowId {
        self.add_row(name, f64::NEG_INFINITY, expr, hi, origin)
    }

    /// Replaces the objective.
    pub fn set_objective(&mut self, sense: Sense, objective: LinExpr) {
        self.sense = sense;
        self.objective = objective;
    }

    /// Adds `coef * var` to the objective.
    pub fn add_objective_term(&mut self, var: VarId, coef: f64) {
        self.objective.add_term(var, coef);
    }

    /// Adds `scale * expr` (constant included) to the objective.
    pub fn add_objective(&mut self, expr: &LinExpr, scale: f64) {
        self.objective.add_scaled(expr, scale);
    }

    /// Sets the optimisation sense.
    pub fn set_sense(&mut self, sense: Sense) {
        self.sense = sense;
    }

    /// Changes the bounds of a column (no-op for an id from another model).
    pub fn set_bounds(&mut self, var: VarId, lo: f64, hi: f64) {
        if let Some(v) = self.vars.get_mut(var.index()) {
            v.lo = lo;
            v.hi = hi;
        }
    }

    /// The columns, indexed by [`VarId`].
    pub fn vars(&self) -> &[Var] {
        &self.vars
    }

    /// The rows, indexed by [`RowId`].
    pub fn rows(&self) -> &[Row] {
        &self.rows
    }

    /// A column's metadata.
    pub fn var(&self, id: VarId) -> Option<&Var> {
        self.vars.get(id.index())
    }

    /// A row.
    pub fn row(&self, id: RowId) -> Option<&Row> {
        self.rows.get(id.index())
    }

    /// The column with this name, if any (linear search: for tests and tools, not hot loops).
    pub fn var_by_name(&self, name: &str) -> Option<VarId> {
        self.vars
            .iter()
            .position(|v| v.name == name)
            .and_then(|i| u32::try_from(i).ok())
            .map(VarId)
    }

    /// The column for signal `signal` at sample `sample`, if the model has one.
    pub fn signal_var(&self, signal: SignalId, sample: u32) -> Option<VarId> {
        self.vars
            .iter()
            .position(|v| v.signal == Some((signal, sample)))
            .and_then(|i| u32::try_from(i).ok())
            .map(VarId)
    }

    /// The objective (its constant included).
    pub fn objective(&self) -> &LinExpr {
        &self.objective
    }

    /// The optimisation sense.
    pub fn sense(&self) -> Sense {
        self.sense
    }

    /// Number of columns.
    pub fn num_vars(&self) -> usize {
        self.vars.len()
    }

    /// Number of rows.
    pub fn num_rows(&self) -> usize {
        self.rows.len()
    }

    /// Whether `point` (column values indexed by [`VarId`]) meets every column bound and
    /// every row to `tol`, relative to `max(1, |bound|)`; `false` when a column is missing
    /// or a value is not finite. Integrality is not checked.
    pub fn meets(&self, point: &[f64], tol: f64) -> bool {
        point.len() >= self.vars.len()
            && self
                .vars
                .iter()
                .zip(point)
                .all(|(var, &v)| within(v, var.lo, var.hi, tol))
            && self.rows.iter().all(|row| row.meets(point, tol))
    }

    /// Number of binary and general integer columns.
    pub fn num_integer_vars(&self) -> usize {
        self.vars
            .iter()
            .filter(|v| v.kind != VarKind::Continuous)
            .count()
    }

    /// Number of nonzero coefficients in the row matrix.
    pub fn num_nonzeros(&self) -> usize {
        self.rows.iter().map(|r| r.expr.len()).sum()
    }

    /// Whether any column is integer or binary.
    pub fn is_mip(&self) -> bool {
        self.vars.iter().any(|v| v.kind != VarKind::Continuous)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_made_unique() {
        let mut m = MilpModel::new();
        let a = m.add_var("x", VarKind::Continuous, 0.0, 1.0, Origin::default());
        let b = m.add_var("x", VarKind::Continuous, 0.0, 1.0, Origin::default());
        let c = m.add_var("x.2", VarKind::Continuous, 0.0, 1.0, Origin::default());
        let d = m.add_var("x", VarKind::Continuous, 0.0, 1.0, Origin::default());
        let names: Vec<_> = [a, b, c, d]
            .iter()
            .map(|&v| m.var(v).map(|v| v.name.clone()).unwrap_or_default())
            .collect();
        assert_eq!(names, ["x", "x.2", "x.2.2", "x.3"]);
    }

    #[test]
    fn row_constant_moves_to_bounds() {
        let mut m = MilpModel::new();
        let x = m.add_var("x", VarKind::Continuous, 0.0, 1.0, Origin::default());
        let mut e = LinExpr::term(x, 2.0);
        e.add_constant(3.0);
        let r = m.add_ge("r", e, 5.0, Origin::default());
        let row = m.row(r).unwrap();
        assert_eq!((row.lo, row.hi), (2.0, f64::INFINITY));
        assert_eq!(row.expr.constant_term(), 0.0);
    }

    #[test]
    fn terms_cancel() {
        let mut e = LinExpr::term(VarId(0), 1.0);
        e.add_term(VarId(0), -1.0);
        assert!(e.is_constant());
    }

    /// Coefficients of a few columns (so that sums meet), some that cancel exactly.
    fn terms() -> impl proptest::strategy::Strategy<Value = Vec<(u32, f64)>> {
        use proptest::prelude::*;
        let coef = prop_oneof![Just(1.0), Just(-1.0), Just(0.0), -1e3..1e3_f64];
        proptest::collection::vec((0..12_u32, coef), 0..16)
    }

    proptest::proptest! {
        /// `add_term` and the merge of `add_scaled` give, to the bit, what a map of column to
        /// coefficient summed term by term gives (the representation `LinExpr` had before it
        /// was a sorted vector), with no zero coefficient kept.
        #[test]
        fn sums_are_those_of_a_map_term_by_term(
            a in terms(),
            b in terms(),
            scale in proptest::prop_oneof![
                proptest::strategy::Just(1.0),
                proptest::strategy::Just(-1.0),
                -10.0..10.0_f64,
            ],
        ) {
            fn add(map: &mut std::collections::BTreeMap<u32, f64>, v: u32, c: f64) {
                if c == 0.0 {
                    return;
                }
                let entry = map.entry(v).or_insert(0.0);
                *entry += c;
                if *entry == 0.0 {
                    map.remove(&v);
                }
            }
            let mut reference = std::collections::BTreeMap::new();
            let mut e = LinExpr::new();
            for &(v, c) in &a {
                add(&mut reference, v, c);
                e.add_term(VarId(v), c);
            }
            let mut other = LinExpr::new();
            let mut other_map = std::collections::BTreeMap::new();
            for &(v, c) in &b {
                add(&mut other_map, v, c);
                other.add_term(VarId(v), c);
            }
            for (&v, &c) in &other_map {
                add(&mut reference, v, scale * c);
            }
            e.add_scaled(&other, scale);
            let got: Vec<(u32, u64)> = e.terms().map(|(v, c)| (v.0, c.to_bits())).collect();
            let want: Vec<(u32, u64)> = reference.iter().map(|(&v, c)| (v, c.to_bits())).collect();
            proptest::prop_assert_eq!(got, want);
            for (v, c) in e.terms() {
                proptest::prop_assert_eq!(e.coef(v), c);
            }
            proptest::prop_assert_eq!(e.coef(VarId(99)), 0.0);
        }
    }
}
