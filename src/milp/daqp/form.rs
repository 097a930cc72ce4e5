//! A [`MilpModel`] plus a sum of [`Square`]s → DAQP's dense form (`H`, `f`, the general rows
//! `A`, the bounds and the sense flags), written into buffers that are kept from solve to solve
//! (a step's model has the shape of the previous step's: refilling allocates nothing).

use std::os::raw::c_int;

use super::super::dense_relax;
use super::super::miqp::Square;
use super::super::model::{MilpModel, Sense, VarKind};

/// DAQP's infinity (`DAQP_INF`, constants.h): a bound at or beyond it is absent.
pub(super) const DAQP_INF: f64 = 1e30;

/// Sense flags (constants.h): a constraint in the working set from the start that never
/// leaves it (`DAQP_ACTIVE | DAQP_IMMUTABLE`, an equality), and one whose value must be at
/// one of its two bounds (`DAQP_BINARY`).
const SENSE_EQUALITY: c_int = 1 | 4;
const SENSE_BINARY: c_int = 16;

/// A model in DAQP's form, in buffers that outlive the call into C.
#[derive(Clone, Debug, Default, PartialEq)]
pub(super) struct Form {
    pub(super) n: usize,
    /// `H`, row-major (and symmetric to the bit).
    pub(super) h: Vec<f64>,
    pub(super) f: Vec<f64>,
    pub(super) constant: f64,
    /// The general rows, row-major (`rows x n`).
    pub(super) a: Vec<f64>,
    /// The column bounds, then the rows' (their constants moved over).
    pub(super) upper: Vec<f64>,
    pub(super) lower: Vec<f64>,
    pub(super) sense: Vec<c_int>,
    /// The squares `h` was formed from.
    source: SquareTerms,
}

/// The weights and terms of a list of squares, flattened: what `H` is formed from. A linear
/// model's prediction has the same coefficients at every step (only the constants move with
/// the state), so a step whose squares are the last one's copies `H` instead of forming it
/// again, even when its rows or binaries changed shape.
#[derive(Clone, Debug, Default, PartialEq)]
struct SquareTerms {
    /// Per square: its weight and the number of its terms in `terms`.
    weights: Vec<(f64, usize)>,
    /// Per square, in order: its terms (column, coefficient), in increasing column order.
    terms: Vec<(usize, f64)>,
}

/// A bound as DAQP reads it: infinite ones at its infinity.
fn clamp_bound(b: f64) -> f64 {
    b.clamp(-DAQP_INF, DAQP_INF)
}

/// Where a filled form's `H` came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Hessian {
    /// A clone of the `previous` form's, of the same dimension: equal to it to the bit, so
    /// [`Form::same_hessian`] need not compare the two.
    Copied,
    /// Formed from the squares, or copied into a problem of another dimension.
    Formed,
}

/// `buf` as `len` zeros, in its own allocation when it has the room.
fn zeroed(buf: &mut Vec<f64>, len: usize) {
    buf.clear();
    buf.resize(len, 0.0);
}

impl Form {
    /// Writes `model` plus `squares` into this form's buffers, and says where `H` came from;
    /// `None` (the buffers then hold nothing usable) when DAQP does not take the problem: a
    /// maximised objective, no columns, a general integer column, or a model too large for a
    /// dense solve.
    ///
    /// `H` is copied from `previous` (the last problem filled) when its squares are these.
    pub(super) fn fill(
        &mut self,
        model: &MilpModel,
        squares: &[Square],
        previous: &Form,
    ) -> Option<Hessian> {
        let n = model.num_vars();
        let rows = model.num_rows();
        if n == 0 || model.sense() != Sense::Minimize || !dense_relax::fits(n, n + rows) {
            return None;
        }
        self.n = n;
        // Each buffer's length is known: reserved at once, so that a first step (the buffers
        // empty) does not grow them a push at a time.
        for buf in [&mut self.upper, &mut self.lower] {
            buf.clear();
            buf.reserve(n + rows);
        }
        self.sense.clear();
        self.sense.reserve(n + rows);
        for v in model.vars() {
            let s = if v.lo == v.hi {
                SENSE_EQUALITY
            } else if v.kind == VarKind::Continuous {
                0
            } else if v.lo.is_finite() && v.hi.is_finite() && v.hi - v.lo == 1.0 {
                // A binary constraint keeps the column at one of its two bounds: an integer
                // column with two values is exactly that.
                SENSE_BINARY
            } else {
                return None;
            };
            self.sense.push(s);
            self.lower.push(clamp_bound(v.lo));
            self.upper.push(clamp_bound(v.hi));
        }
        zeroed(&mut self.a, rows * n);
        for (row, dense) in model.rows().iter().zip(self.a.chunks_exact_mut(n)) {
            for (v, c) in row.expr.terms() {
                if let Some(slot) = dense.get_mut(v.index()) {
                    *slot += c;
                }
            }
            // The row's constant moves to its bounds.
            let c = row.expr.constant_term();
            let (lo, hi) = (row.lo - c, row.hi - c);
            self.sense.push(if lo == hi { SENSE_EQUALITY } else { 0 });
            self.lower.push(clamp_bound(lo));
            self.upper.push(clamp_bound(hi));
        }
        Some(self.fill_objective(model, squares, previous))
    }

    /// `H`, `f` and the constant of `1/2 x'Hx + f'x + constant` for the objective of `model`
    /// plus `squares`; `H` is copied from `previous.h` when `previous` was formed from the
    /// same squares.
    fn fill_objective(
        &mut self,
        model: &MilpModel,
        squares: &[Square],
        previous: &Form,
    ) -> Hessian {
        let n = self.n;
        zeroed(&mut self.f, n);
        for (v, c) in model.objective().terms() {
            if let Some(slot) = self.f.get_mut(v.index()) {
                *slot += c;
            }
        }
        self.constant = model.objective().constant_term();
        self.source.weights.clear();
        self.source.weights.reserve(squares.len());
        self.source.terms.clear();
        self.source
            .terms
            .reserve(squares.iter().map(|sq| sq.expr.len()).sum());
        for sq in squares {
            let c0 = sq.expr.constant_term();
            self.constant += sq.weight * c0 * c0;
            let start = self.source.terms.len();
            for (v, a) in sq.expr.terms() {
                let j = v.index();
                if let Some(slot) = self.f.get_mut(j) {
                    *slot += 2.0 * sq.weight * c0 * a;
                    self.source.terms.push((j, a));
                }
            }
            let len = self.source.terms.len() - start;
            self.source.weights.push((sq.weight, len));
        }
        // The squares read only their own columns, so `H` is zero outside the block of the
        // columns below `reach`: a problem with more or fewer columns after those (the first
        // steps of the two-zone day add binaries one by one) has the same block.
        let reach = self.source.terms.iter().map(|&(j, _)| j + 1).max();
        let m = previous.n;
        let cached =
            previous.source == self.source && previous.h.len() == m * m && reach.unwrap_or(0) <= m;
        if !cached {
            self.form_hessian();
        } else if m == n {
            self.h.clone_from(&previous.h);
            return Hessian::Copied;
        } else {
            zeroed(&mut self.h, n * n);
            let reach = reach.unwrap_or(0);
            let rows = self.h.chunks_exact_mut(n).zip(previous.h.chunks_exact(m));
            for (row, before) in rows.take(reach) {
                for (h, &b) in row.iter_mut().zip(before).take(reach) {
                    *h = b;
                }
            }
        }
        Hessian::Formed
    }

    /// `H = 2 S'WS` for the squares' coefficient matrix `S` (a row per square) and weights
    /// `W`, summed square by square over each square's own terms (a square of the dense
    /// prediction reads the inputs up to its sample, a few of a step's columns): the dense
    /// product `S'(2WS)` this replaces cost `squares x n x n` and was the largest part of the
    /// conversion in a profile of the two-zone day (docs/benchmarks.md, "Seventh slice").
    /// Only the upper triangle is summed and then mirrored, so that `H` is symmetric to the
    /// bit.
    fn form_hessian(&mut self) {
        let n = self.n;
        zeroed(&mut self.h, n * n);
        let mut rest = self.source.terms.as_slice();
        for &(weight, len) in &self.source.weights {
            let (terms, tail) = rest.split_at(len.min(rest.len()));
            rest = tail;
            // INVARIANT: a `LinExpr`'s terms come in increasing column order, so `terms` is
            // sorted and `(i, j)` below runs over the upper triangle.
            for (p, &(i, ai)) in terms.iter().enumerate() {
                for &(j, aj) in terms.get(p..).unwrap_or_default() {
                    if let Some(slot) = self.h.get_mut(i * n + j) {
                        *slot += ai * (2.0 * weight * aj);
                    }
                }
            }
        }
        for i in 0..n {
            for j in 0..i {
                let upper = self.h.get(j * n + i).copied().unwrap_or(0.0);
                if let Some(slot) = self.h.get_mut(i * n + j) {
                    *slot = upper;
                }
            }
        }
    }

    /// Whether `self` and `other` have the same dimensions, `H` and sense flags (they may
    /// differ in `f`, the constant, the bounds and the rows' coefficients), so that DAQP's
    /// factor of `H` and its list of binaries (the costly part of its setup) stay valid from
    /// one to the other. `hessian` is where [`Form::fill`] took `self`'s `H` from, with
    /// `other` as its `previous`: a copy is not compared again (an `n x n` comparison, a
    /// sixth of a warm two-zone step's own work before).
    pub(super) fn same_hessian(&self, other: &Form, hessian: Hessian) -> bool {
        self.n == other.n
            && self.a.len() == other.a.len()
            && self.sense == other.sense
            && (hessian == Hessian::Copied || self.h == other.h)
    }

    /// `1/2 x'Hx + f'x + constant`.
    pub(super) fn objective(&self, x: &[f64]) -> f64 {
        let quadratic: f64 = self
            .h
            .chunks_exact(self.n)
            .zip(x)
            .map(|(row, xi)| xi * row.iter().zip(x).map(|(h, xj)| h * xj).sum::<f64>())
            .sum();
        let linear: f64 = self.f.iter().zip(x).map(|(f, v)| f * v).sum();
        0.5 * quadratic + linear + self.constant
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::milp::{LinExpr, Origin, SquareName};

    /// Three inputs, the squares of a two-sample prediction over them, and `binaries` binary
    /// columns after the inputs, each in a big-M row with the first input.
    fn step(binaries: usize) -> (MilpModel, Vec<Square>) {
        let mut m = MilpModel::new();
        let u: Vec<_> = (0..3)
            .map(|i| {
                m.add_var(
                    format!("u{i}"),
                    VarKind::Continuous,
                    0.0,
                    4.0,
                    Origin::default(),
                )
            })
            .collect();
        for i in 0..binaries {
            let b = m.add_var(
                format!("b{i}"),
                VarKind::Binary,
                0.0,
                1.0,
                Origin::default(),
            );
            let mut e = LinExpr::term(u[0], 1.0);
            e.add_term(b, -4.0);
            m.add_row(
                format!("r{i}"),
                f64::NEG_INFINITY,
                e,
                0.0,
                Origin::default(),
            );
        }
        let squares = (0..2)
            .map(|k| {
                let mut expr = LinExpr::constant(-21.0 + k as f64);
                for (j, &v) in u.iter().enumerate().take(k + 2) {
                    expr.add_term(v, 0.3 / (1.0 + j as f64) + 0.1 * k as f64);
                }
                Square {
                    weight: 1.0 + k as f64,
                    expr,
                    name: SquareName::default(),
                    tangent: None,
                }
            })
            .collect();
        (m, squares)
    }

    fn filled(binaries: usize, previous: &Form) -> Form {
        let (m, squares) = step(binaries);
        let mut form = Form::default();
        assert!(form.fill(&m, &squares, previous).is_some());
        form
    }

    /// `H` copied from the previous problem, with as many, more or fewer columns after the
    /// squares' own, is to the bit the `H` formed afresh.
    #[test]
    fn a_copied_hessian_is_the_one_formed_afresh() {
        let none = Form::default();
        for (before, now) in [(2, 2), (0, 3), (3, 1), (4, 0)] {
            let fresh = filled(now, &none);
            let copied = filled(now, &filled(before, &none));
            let bits = |f: &Form| f.h.iter().map(|h| h.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&copied), bits(&fresh), "{before} -> {now} binaries");
            assert_eq!(copied, fresh);
        }
        // Other squares: formed again, not copied.
        let (m, mut squares) = step(1);
        squares[0].weight = 5.0;
        let mut form = Form::default();
        assert_eq!(
            form.fill(&m, &squares, &filled(1, &none)),
            Some(Hessian::Formed)
        );
        let mut fresh = Form::default();
        assert_eq!(fresh.fill(&m, &squares, &none), Some(Hessian::Formed));
        assert_eq!(form, fresh);
        assert_ne!(form.h, filled(1, &none).h);
        // The same squares at the same dimension: a copy, which `same_hessian` trusts.
        let previous = filled(2, &none);
        let (m, squares) = step(2);
        let mut again = Form::default();
        assert_eq!(again.fill(&m, &squares, &previous), Some(Hessian::Copied));
        assert!(again.same_hessian(&previous, Hessian::Copied));
        assert!(again.same_hessian(&previous, Hessian::Formed));
        assert!(!form.same_hessian(&previous, Hessian::Formed));
    }
}
