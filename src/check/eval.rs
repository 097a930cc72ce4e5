//! Evaluation of declarations and expressions (AST → values and HIR formula nodes), with
//! the type, unit and linearity checks (the interval bounds' are in `bounds.rs`).

use super::error::{
    DivisionByZero, EmptyRange, ExpectedFormula, ExpectedReal, InvalidPeriod, NonFinite, Nonlinear,
    NotConstant, SpecReference, TemperatureScale, UnitMismatch, UnknownName,
};
use super::value::{Real, Value};
use super::{Checker, State};
use crate::diag::Suggestion;
use crate::hir::{self, Affine, Formula, FormulaId, Predicate};
use crate::span::Span;
use crate::syntax::ast::{self, ArithOp, DeclKind, Expr, ExprKind, Temporal1, Temporal2};
use crate::text::{closest, fmt_num};
use crate::units::{self, Dim};

impl Checker<'_> {
    /// Evaluates declaration `i` (its dependencies were evaluated before).
    pub(super) fn eval_decl(&mut self, i: usize) {
        let decls = self.decls;
        let Some(decl) = decls.get(i) else { return };
        let value = match &decl.kind {
            DeclKind::Period(e) => {
                self.eval_period(e);
                Value::Poison
            }
            DeclKind::Signal { name, range, .. } => {
                if let Some((lo, hi)) = range {
                    self.eval_range(i, name, lo, hi);
                }
                Value::Poison
            }
            DeclKind::Value {
                overridable,
                name,
                unit,
                value,
            } => self.eval_value(i, *overridable, *name, *unit, value),
            DeclKind::Let { body, .. } => self.eval(body),
            // Evaluated first, by `Checker::declare_units`.
            DeclKind::Unit { .. } => Value::Poison,
            DeclKind::Spec { name, body } => {
                if let Some(formula) = self.formula(body) {
                    self.requirements.push(hir::Requirement {
                        name: self.src(name.span).to_owned(),
                        formula,
                        span: decl.span,
                    });
                }
                Value::Poison
            }
        };
        if let Some(s) = self.state.get_mut(i) {
            *s = State::Done(value);
        }
    }

    fn eval_period(&mut self, e: &Expr) {
        let Some(v) = self.constant(e, "the period") else {
            return;
        };
        if v.dim == Dim::TIME && !v.bare && v.constant > 0.0 {
            self.period_s = Some(v.constant);
        } else {
            let found = if v.dim != Dim::TIME || v.bare {
                v.describe()
            } else {
                format!("`{}`", self.src(e.span))
            };
            self.diags.error(InvalidPeriod { found, at: e.span });
        }
    }

    fn eval_range(&mut self, i: usize, name: &ast::Ident, lo: &Expr, hi: &Expr) {
        let Some(id) = self.signal_of.get(i).copied().flatten() else {
            return;
        };
        let unit = self.signal_units.get(id.index()).cloned().flatten();
        let signal = Real {
            terms: Vec::new(),
            constant: 0.0,
            dim: unit.as_ref().map_or(Dim::NONE, |u| u.dim),
            unit,
            bare: false,
        };
        let mut ends = [0.0; 2];
        for (slot, e) in ends.iter_mut().zip([lo, hi]) {
            let Some(mut v) = self.constant(e, "a signal range") else {
                return;
            };
            v.adopt(&signal);
            if !self.same_dim(&v, e.span, &signal, name.span, "the range of", true) {
                return;
            }
            *slot = v.constant / signal.factor();
        }
        let [lo_v, hi_v] = ends;
        if lo_v > hi_v {
            self.diags.error(EmptyRange {
                name: self.src(name.span).to_owned(),
                lo: lo_v,
                hi: hi_v,
                at: lo.span.merge(hi.span),
            });
            return;
        }
        if let Some(s) = self.signals.get_mut(id.index()) {
            s.range = Some(hir::Range { lo: lo_v, hi: hi_v });
        }
    }

    fn eval_value(
        &mut self,
        i: usize,
        overridable: bool,
        name: ast::Ident,
        unit: Option<ast::UnitName>,
        value: &Expr,
    ) -> Value {
        let what = if overridable {
            "a param value"
        } else {
            "a const value"
        };
        let Some(mut v) = self.constant(value, what) else {
            return Value::Poison;
        };
        if let Some(u) = unit {
            let Some(u) = self.unit(u) else {
                return Value::Poison;
            };
            let target = Real {
                terms: Vec::new(),
                constant: 0.0,
                dim: u.dim,
                unit: Some(u.clone()),
                bare: false,
            };
            v.adopt(&target);
            if !self.same_dim(
                &v,
                value.span,
                &target,
                name.span,
                "the declared unit of",
                true,
            ) {
                return Value::Poison;
            }
            v.unit = Some(u);
        }
        if overridable {
            let decl_span = self.decls.get(i).map_or(name.span, |d| d.span);
            let overridden = self.overrides.get(&i).copied();
            if let Some(o) = overridden {
                v.constant = o * v.factor();
            }
            self.params.push((
                i,
                hir::Param {
                    name: self.src(name.span).to_owned(),
                    value: v.constant / v.factor(),
                    unit: v.unit.as_ref().map(|u| u.symbol.to_string()),
                    overridden: overridden.is_some(),
                    span: decl_span,
                },
            ));
        }
        Value::Real(v)
    }

    /// Evaluates an expression.
    pub(super) fn eval(&mut self, e: &Expr) -> Value {
        match &e.kind {
            ExprKind::Number { value, unit, .. } => self.number(*value, *unit, e.span),
            ExprKind::Bool(b) => {
                let f = if *b { Formula::True } else { Formula::False };
                Value::Formula(self.push(f, e.span))
            }
            ExprKind::Name(id) => self.name(*id),
            ExprKind::Paren(x) => self.eval(x),
            ExprKind::Neg(x) => match self.real(x) {
                Some(r) => Value::Real(r.scale(-1.0)),
                None => Value::Poison,
            },
            ExprKind::Arith { first, rest } => self.arith(first, rest),
            ExprKind::Compare {
                lhs,
                op,
                op_at,
                rhs,
            } => self.compare(lhs, *op, *op_at, rhs, e.span),
            ExprKind::Not(x) => match self.formula(x) {
                Some(f) => Value::Formula(self.push(Formula::Not(f), e.span)),
                None => Value::Poison,
            },
            ExprKind::And(xs) | ExprKind::Or(xs) => {
                // Every operand is checked, also after one has failed.
                let mut ids = Vec::with_capacity(xs.len());
                let mut all = true;
                for x in xs {
                    match self.formula(x) {
                        Some(f) => ids.push(f),
                        None => all = false,
                    }
                }
                if !all {
                    return Value::Poison;
                }
                let f = if matches!(e.kind, ExprKind::And(_)) {
                    Formula::And(ids)
                } else {
                    Formula::Or(ids)
                };
                Value::Formula(self.push(f, e.span))
            }
            ExprKind::Implies(a, b) | ExprKind::Iff(a, b) => {
                let (fa, fb) = (self.formula(a), self.formula(b));
                let (Some(fa), Some(fb)) = (fa, fb) else {
                    return Value::Poison;
                };
                let f = if matches!(e.kind, ExprKind::Implies(..)) {
                    Formula::Implies(fa, fb)
                } else {
                    Formula::Iff(fa, fb)
                };
                Value::Formula(self.push(f, e.span))
            }
            ExprKind::Temporal1 { op, interval, body } => {
                let iv = self.interval(interval);
                let fb = self.formula(body);
                let (Some(iv), Some(fb)) = (iv, fb) else {
                    return Value::Poison;
                };
                let f = match op {
                    Temporal1::Always => Formula::Always(iv, fb),
                    Temporal1::Eventually => Formula::Eventually(iv, fb),
                    Temporal1::Historically => Formula::Historically(iv, fb),
                    Temporal1::Once => Formula::Once(iv, fb),
                };
                let id = self.push(f, e.span);
                self.interval_spans.push((id, interval.span));
                Value::Formula(id)
            }
            ExprKind::Temporal2 {
                op,
                interval,
                lhs,
                rhs,
            } => {
                let iv = self.interval(interval);
                let (fa, fb) = (self.formula(lhs), self.formula(rhs));
                let (Some(iv), Some(fa), Some(fb)) = (iv, fa, fb) else {
                    return Value::Poison;
                };
                let f = match op {
                    Temporal2::Until => Formula::Until(iv, fa, fb),
                    Temporal2::Release => Formula::Release(iv, fa, fb),
                    Temporal2::Since => Formula::Since(iv, fa, fb),
                };
                let id = self.push(f, e.span);
                self.interval_spans.push((id, interval.span));
                Value::Formula(id)
            }
        }
    }

    fn number(&mut self, value: f64, unit: Option<ast::UnitName>, span: Span) -> Value {
        let Some(u) = unit else {
            return Value::Real(Real::bare(value));
        };
        let Some(u) = self.unit(u) else {
            return Value::Poison;
        };
        let r = Real {
            terms: Vec::new(),
            constant: value * u.factor,
            dim: u.dim,
            unit: Some(u),
            bare: false,
        };
        self.finite(r, span)
    }

    fn finite(&mut self, r: Real, span: Span) -> Value {
        if r.is_finite() {
            Value::Real(r)
        } else {
            self.diags.error(NonFinite { at: span });
            Value::Poison
        }
    }

    fn name(&mut self, id: ast::Ident) -> Value {
        let text = self.src(id.span);
        let Some(&i) = self.names.get(text) else {
            // Suggestions compare with every name; bound their total cost on huge files.
            let suggestion = if self.suggestions_left > 0 {
                self.suggestions_left -= 1;
                let decls = self.decls;
                let referable = self.names.iter().filter(|&(_, &i)| {
                    !matches!(decls.get(i).map(|d| &d.kind), Some(DeclKind::Spec { .. }))
                });
                closest(text, referable.map(|(n, _)| *n))
            } else {
                None
            };
            let help = match suggestion {
                Some(s) => format!("did you mean `{s}`?"),
                None => format!("declare it, e.g. `output {text} : degC;` or `let {text} = ...;`"),
            };
            let fixes = suggestion
                .map(|s| Suggestion {
                    span: id.span,
                    replacement: s.to_owned(),
                })
                .into_iter()
                .collect();
            self.diags.error_suggesting(
                UnknownName {
                    name: text.to_owned(),
                    at: id.span,
                    help,
                },
                fixes,
            );
            return Value::Poison;
        };
        let decl = self.decls.get(i);
        match decl.map(|d| &d.kind) {
            Some(DeclKind::Signal { .. }) => {
                let Some(sid) = self.signal_of.get(i).copied().flatten() else {
                    return Value::Poison;
                };
                if self.bad_unit.get(sid.index()) == Some(&true) {
                    return Value::Poison;
                }
                let unit = self.signal_units.get(sid.index()).cloned().flatten();
                Value::Real(Real {
                    terms: vec![(sid, unit.as_ref().map_or(1.0, |u| u.factor))],
                    constant: 0.0,
                    dim: unit.as_ref().map_or(Dim::NONE, |u| u.dim),
                    unit,
                    bare: false,
                })
            }
            Some(DeclKind::Spec { .. }) => {
                self.diags.error(SpecReference {
                    name: text.to_owned(),
                    at: id.span,
                    decl: decl.map_or(id.span, |d| d.span),
                });
                Value::Poison
            }
            _ => match self.state.get(i) {
                Some(State::Done(v)) => v.clone(),
                _ => Value::Poison,
            },
        }
    }

    /// Evaluates a real expression, reporting a formula found instead.
    pub(super) fn real(&mut self, e: &Expr) -> Option<Real> {
        match self.eval(e) {
            Value::Real(r) => Some(r),
            Value::Poison => None,
            Value::Formula(_) => {
                let help = if matches!(strip_parens(e).kind, ExprKind::Compare { .. }) {
                    "comparisons cannot be chained or added; write `a < b && b < c`".to_owned()
                } else {
                    "only numbers, signals and params can be added, multiplied or compared"
                        .to_owned()
                };
                self.diags.error(ExpectedReal { at: e.span, help });
                None
            }
        }
    }

    /// Evaluates a formula, reporting a real expression found instead.
    pub(super) fn formula(&mut self, e: &Expr) -> Option<FormulaId> {
        match self.eval(e) {
            Value::Formula(f) => Some(f),
            Value::Poison => None,
            Value::Real(_) => {
                let text = self.src(e.span);
                let shown = if text.len() > 40 { "x" } else { text };
                self.diags.error(ExpectedFormula {
                    at: e.span,
                    help: format!("compare it with something, e.g. `{shown} >= 0`"),
                });
                None
            }
        }
    }

    /// Evaluates a constant (no signals).
    pub(super) fn constant(&mut self, e: &Expr, what: &str) -> Option<Real> {
        let mut r = self.real(e)?;
        r.normalize();
        if let Some(&(s, _)) = r.terms.first() {
            let signal = self
                .signals
                .get(s.index())
                .map_or(String::new(), |s| s.name.clone());
            self.diags.error(NotConstant {
                what: what.to_owned(),
                signal,
                at: e.span,
            });
            return None;
        }
        Some(r)
    }

    fn arith(&mut self, first: &Expr, rest: &[(ArithOp, Expr)]) -> Value {
        let mut acc = self.real(first);
        let mut acc_span = first.span;
        for (op, e) in rest {
            let rhs = self.real(e);
            let span = acc_span.merge(e.span);
            acc = match (acc, rhs) {
                (Some(a), Some(b)) => self.binary(a, acc_span, *op, b, e.span),
                _ => None,
            };
            acc_span = span;
        }
        match acc {
            Some(mut r) => {
                r.normalize();
                // Checked once per chain: checking every step would make long sums
                // quadratic.
                self.finite(r, acc_span)
            }
            None => Value::Poison,
        }
    }

    fn binary(
        &mut self,
        mut a: Real,
        a_at: Span,
        op: ArithOp,
        mut b: Real,
        b_at: Span,
    ) -> Option<Real> {
        if matches!(op, ArithOp::Mul | ArithOp::Div) {
            a.normalize();
            b.normalize();
        }
        match op {
            ArithOp::Add | ArithOp::Sub => {
                a.adopt(&b);
                b.adopt(&a);
                let verb = if op == ArithOp::Add {
                    "cannot add"
                } else {
                    "cannot subtract"
                };
                if !self.same_dim(&a, a_at, &b, b_at, verb, false) {
                    return None;
                }
                Some(a.add(&b, if op == ArithOp::Add { 1.0 } else { -1.0 }))
            }
            ArithOp::Mul => {
                if !a.is_constant() && !b.is_constant() {
                    self.nonlinear("product", a_at, b_at);
                    return None;
                }
                let (scaled, k) = if a.is_constant() {
                    (b.clone(), &a)
                } else {
                    (a.clone(), &b)
                };
                let unit = if a.dim.is_none() {
                    b.unit.clone()
                } else if b.dim.is_none() {
                    a.unit.clone()
                } else {
                    None
                };
                let mut r = scaled.scale(k.constant);
                r.dim = a.dim.mul(b.dim);
                r.unit = unit;
                r.bare = a.bare && b.bare;
                Some(r)
            }
            ArithOp::Div => {
                if !b.is_constant() {
                    self.nonlinear("quotient", a_at, b_at);
                    return None;
                }
                if b.constant == 0.0 {
                    self.diags.error(DivisionByZero { at: b_at });
                    return None;
                }
                let unit = if b.dim.is_none() {
                    a.unit.clone()
                } else {
                    None
                };
                let bare = a.bare && b.bare;
                let mut r = a.clone().scale(1.0 / b.constant);
                r.dim = a.dim.div(b.dim);
                r.unit = unit;
                r.bare = bare;
                Some(r)
            }
        }
    }

    fn nonlinear(&mut self, what: &str, left_at: Span, right_at: Span) {
        self.diags.error(Nonlinear {
            what: what.to_owned(),
            left_at,
            right_at,
        });
    }

    /// Reports a dimension mismatch between two values; `true` when they agree. `absolute`:
    /// the values are temperatures on a scale, not differences (a comparison, a range), so a
    /// constant in K can be rewritten in °C as a quick fix.
    fn same_dim(
        &mut self,
        a: &Real,
        a_at: Span,
        b: &Real,
        b_at: Span,
        verb: &str,
        absolute: bool,
    ) -> bool {
        if a.dim == b.dim || (a.bare && b.bare) {
            return true;
        }
        if a.dim.is_temperature_scale_mix(b.dim) {
            let fixes = if absolute {
                temperature_conversion(a, a_at, b)
                    .or_else(|| temperature_conversion(b, b_at, a))
                    .into_iter()
                    .collect()
            } else {
                Vec::new()
            };
            self.diags.error_suggesting(
                TemperatureScale {
                    left_at: a_at,
                    left: a.describe(),
                    right_at: b_at,
                    right: b.describe(),
                },
                fixes,
            );
            return false;
        }
        let help = if a.dim.is_none() || b.dim.is_none() {
            "a signal without a unit is dimensionless: declare its unit (`output y : degC;`) or drop the unit of the number".to_owned()
        } else {
            "both sides must have the same dimension; convert one of them".to_owned()
        };
        self.diags.error(UnitMismatch {
            context: verb.to_owned(),
            left: a.describe(),
            right: b.describe(),
            left_at: a_at,
            right_at: b_at,
            help,
        });
        false
    }

    fn compare(
        &mut self,
        lhs: &Expr,
        op: hir::CmpOp,
        op_at: Span,
        rhs: &Expr,
        span: Span,
    ) -> Value {
        let (a, b) = (self.real(lhs), self.real(rhs));
        let (Some(mut a), Some(mut b)) = (a, b) else {
            return Value::Poison;
        };
        a.adopt(&b);
        b.adopt(&a);
        if !self.same_dim(&a, lhs.span, &b, rhs.span, "cannot compare", true) {
            return Value::Poison;
        }
        // The comparison's unit: the left side's, else the right side's.
        let factor = a
            .unit
            .as_ref()
            .or(b.unit.as_ref())
            .map_or(1.0, |u| u.factor);
        let mut diff = a.add(&b, -1.0).scale(1.0 / factor);
        diff.normalize();
        if !diff.is_finite() {
            self.diags.error(NonFinite { at: span });
            return Value::Poison;
        }
        let p = Predicate {
            expr: Affine {
                terms: diff.terms,
                constant: diff.constant,
            },
            op,
        };
        let id = self.push(Formula::Predicate(p), span);
        self.operator_spans.push((id, op_at));
        Value::Formula(id)
    }
}

/// The constant absolute temperature `constant` (at `at`) rewritten on the scale of `other`,
/// as the quick fix of [`TemperatureScale`]; `None` unless `constant` is a constant in °C or
/// K and `other` is on the other scale.
fn temperature_conversion(constant: &Real, at: Span, other: &Real) -> Option<Suggestion> {
    if !constant.is_constant() {
        return None;
    }
    let (value, symbol) = units::on_other_temperature_scale(constant.constant, constant.dim)?;
    (units::lookup(symbol)?.dim == other.dim).then(|| Suggestion {
        span: at,
        replacement: format!("{} {symbol}", fmt_num(value)),
    })
}

/// The expression inside any parentheses.
fn strip_parens(mut e: &Expr) -> &Expr {
    while let ExprKind::Paren(x) = &e.kind {
        e = x;
    }
    e
}
