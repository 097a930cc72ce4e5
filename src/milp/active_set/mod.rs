//! Dense dual active-set QP: a [`DenseQp`] (`min 1/2 x'Hx + f'x` over `lo <= A x <= hi`, `H`
//! positive semidefinite) → [`ActiveSet::solve`] → a [`QpOutcome`] with a [`WarmStart`] that
//! the next, slightly different QP (a branch-and-bound child) starts from.
//!
//! The method is Goldfarb and Idnani's dual active-set method in the form of DAQP (Arnstrom,
//! Bemporad and Axehill, "A dual active-set solver for embedded quadratic programming using
//! recursive LDL' updates", IEEE TAC 2022): with `H = L L'` and `v = L'x + L^{-1} f`, the QP is
//! a least-distance problem `min 1/2 |v|^2` s.t. `M v <= d` (`M = A L^{-T}`), whose dual has
//! only sign constraints, so any `lambda >= 0` is a dual feasible start. Each iteration either
//! adds the most violated constraint to the working set or steps the multipliers towards the
//! working set's unconstrained dual optimum and drops the constraint that blocks; the Gram
//! matrix `M_W M_W'` of the working set is kept as an `LDL'` factorisation, extended by one row
//! when a constraint is added and repaired by a rank-one update when one is dropped. A
//! constraint that is linearly dependent on the working set makes the dual linear along a
//! direction: stepping along it either drops a constraint or proves the QP infeasible.
//!
//! The step problems of the MPC have binaries and slacks without quadratic weight, so `H` is
//! only semidefinite. As in DAQP, the solver adds a proximal term `eps/2 |x - x_c|^2` and
//! re-centres `x_c` at each solution until it stops moving (proximal-point iterations); each
//! of them is a strictly convex QP warm-started from the previous one's working set, and
//! on a face where the objective is linear the iterations end after a few re-centrings.
//!
//! The setup is the Cholesky factor of `H + eps I` alone: a row's image `M_i` is computed the
//! first time the row enters a working set and kept for the next solves (branch-and-bound
//! nodes move only bounds), and the search for the most violated row evaluates `A x` from the
//! rows' nonzeros. A simple bound, a row with one coefficient, is a column of `L^{-1}` from its
//! column on (DAQP keeps such bounds apart for the same reason) and one product in `A x`.
//!
//! The files, one job each: this one holds the QP's data, its setup (the Cholesky factor of
//! `H + eps I` and the rows' nonzeros), the tolerances and the error type; `form.rs` the
//! least-distance form (the rows' images `M_i`, the offsets `d` of a proximal centre and the
//! map from multipliers back to a point); `warm.rs` the working set a solve starts from (the
//! equalities, then a related solve's [`WarmStart`]) and the one it hands on; `solve.rs` the
//! proximal iterations and, inside each, the dual active-set iterations; `factor.rs` the
//! working set's `LDL'` factor (extended by a constraint, repaired after a drop, and the test
//! of a linear dependence); `polish.rs` the final solve of the working set's KKT system in the
//! original variables, whose point is returned when it is the QP's optimum (the proximal
//! point's reconstruction through `L^{-T}` is exact only to `1/sqrt(eps)` times rounding);
//! `tests.rs` the property tests against Clarabel and against enumeration of the faces.
//!
//! Why warm starts pay: a branch-and-bound child differs from its parent by one bound of one
//! column. The parent's working set and multipliers are dual feasible for the child, so the
//! child's solve usually adds the new bound and drops a constraint or two, where an
//! interior-point solve starts over.

use std::cell::OnceCell;

use nalgebra::{Cholesky, DMatrix, DVector};
use thiserror::Error;

mod factor;
mod form;
mod polish;
mod solve;
#[cfg(test)]
mod tests;
mod warm;

use form::Image;
pub use warm::WarmStart;

/// A relative proximal weight: `eps = PROX_WEIGHT * max(1, max_i H_ii)`. Larger makes each
/// proximal iteration move less along a direction of zero curvature (more iterations on a
/// linear face); smaller makes `H + eps I` and the Gram matrices worse conditioned (rows on
/// binaries are scaled by `1/sqrt(eps)`, which the row scaling of [`ActiveSet`] takes out of
/// the Gram matrix but not out of the reconstruction `x = L^{-T} v - u`).
pub const PROX_WEIGHT: f64 = 1e-6;

/// The proximal iterations end when the solution moved by at most this (relative to
/// `max(1, |x|_inf)`): the proximal term then changes the objective by less than
/// `eps * 1e-20`, far below any tolerance of the branch and bound.
pub const PROX_STEP_TOL: f64 = 1e-10;

/// The rounding floor of a proximal step, relative to `|u|_inf` (`u = (H + eps I)^{-1}
/// (f - eps x_c)`): the point is `x = L^{-T} v - u`, and along a direction without curvature
/// `u` is `gradient / eps`, so `x` carries an absolute rounding error of about
/// `|u| * 1e3 * machine epsilon` that no further iteration removes.
pub const PROX_ROUNDING: f64 = 1e3 * f64::EPSILON;

/// A constraint counts as met when it is violated by at most this (relative to
/// `max(1, |bound|)`, rows scaled to unit norm): tighter than Clarabel's 1e-8, so the two agree
/// on which points are feasible.
pub const PRIMAL_TOL: f64 = 1e-9;

/// A multiplier of the working set's dual optimum counts as negative below minus this
/// (relative to `max(1, |lambda*|_inf)`): the dual optimum is computed through the
/// factorisation and is exact only to rounding, and a degenerate constraint whose multiplier
/// is rounding noise would otherwise be dropped and added back forever.
pub const DUAL_TOL: f64 = 1e-10;

/// A constraint whose row is this close (relative pivot of the Gram matrix) to the span of the
/// working set's rows is a candidate for a linear dependence on it, which
/// [`DEPENDENCE_TOL`] then decides in the original rows.
pub const SINGULAR_TOL: f64 = 1e-10;

/// A candidate dependence `s_c a_c = sum z_j s_j a_j` (rows scaled as in the Gram matrix)
/// holds when its residual is at most this times the size of its terms. A pivot below
/// [`SINGULAR_TOL`] with a residual above this is an independent row that the scaling made
/// look parallel (a big-M row beside a fixed binary's bound, pivot ~`eps / M^2`): it joins
/// the working set with its small, but exactly representable, pivot.
pub const DEPENDENCE_TOL: f64 = 1e-9;

/// The working set's constraints must hold at its point to this (relative to
/// `max(1, |d|)` in the scaled rows) when a subproblem ends; more means the factorisation lost
/// its accuracy ([`ActiveSetError::Inaccurate`]).
pub const WORKING_SET_TOL: f64 = 1e-7;

/// An infeasibility is reported only when its Farkas certificate `y` (non-negative on
/// inequalities) holds in the original rows: `|A'y|_inf <= CERTIFICATE_TOL * sum |y_i| |a_i|`
/// and `b'y <= -CERTIFICATE_TOL * sum |y_i| max(1, |b_i|)`. A branch and bound prunes every
/// node it calls infeasible, so a direction that exists only through rounding of the scaled
/// rows must not count.
pub const CERTIFICATE_TOL: f64 = 1e-9;

/// Proximal iterations before the solver gives up ([`ActiveSetError::IterationLimit`]).
pub const MAX_PROX_ITERATIONS: usize = 200;

/// Typed failures of the dense solver; the caller falls back to another solver.
#[derive(Clone, Debug, Error, PartialEq)]
pub enum ActiveSetError {
    /// The matrices do not fit each other.
    #[error("the dense qp has {what} of length {got}, expected {expected}")]
    Dimensions {
        /// Which part.
        what: &'static str,
        /// Its length.
        got: usize,
        /// The length the other parts imply.
        expected: usize,
    },
    /// A coefficient or a bound is NaN (or a coefficient infinite).
    #[error("the dense qp has a non-finite {what}")]
    NonFinite {
        /// Which part.
        what: &'static str,
    },
    /// `H + eps I` has no Cholesky factor: `H` is not positive semidefinite.
    #[error("the hessian is not positive semidefinite")]
    NotConvex,
    /// The factorisation of the working set lost its accuracy: its constraints miss by
    /// `residual` at the working set's point.
    #[error("the active-set factorisation is inaccurate (residual {residual:e})")]
    Inaccurate {
        /// The largest relative residual of the working set's constraints.
        residual: f64,
    },
    /// The dual found a direction of unboundedness, but its Farkas certificate does not hold
    /// in the original rows to [`CERTIFICATE_TOL`]: rounding, not infeasibility.
    #[error("the active-set solver could not certify an infeasibility")]
    Uncertified,
    /// The active-set or proximal iterations did not end (cycling, or an unbounded QP).
    #[error("the active-set solver stopped after {iterations} iterations")]
    IterationLimit {
        /// Iterations made.
        iterations: usize,
    },
}

/// `min 1/2 x'Hx + f'x + constant` s.t. `lo <= A x <= hi` (a row with `lo == hi` is an
/// equality; infinite bounds are absent sides). Column bounds are rows of `A` too.
#[derive(Clone, Debug, PartialEq)]
pub struct DenseQp {
    /// `H`, symmetric positive semidefinite, `n x n`.
    pub hessian: DMatrix<f64>,
    /// `f`, length `n`.
    pub linear: DVector<f64>,
    /// The objective's constant.
    pub constant: f64,
    /// `A`, `m x n`.
    pub rows: DMatrix<f64>,
    /// Lower bounds of the rows, length `m` (`-inf` for none).
    pub lo: Vec<f64>,
    /// Upper bounds of the rows, length `m` (`+inf` for none).
    pub hi: Vec<f64>,
}

/// The outcome of [`ActiveSet::solve`].
#[derive(Clone, Debug, PartialEq)]
pub enum QpOutcome {
    /// Optimal: the point, its objective (constant included) and the start for a related QP.
    Solved {
        /// The minimiser.
        x: DVector<f64>,
        /// `1/2 x'Hx + f'x + constant` at `x`.
        objective: f64,
        /// Whether `x` is the working set's exact KKT point (the polish was asked for and its
        /// point is the QP's optimum); else the proximal point.
        polished: bool,
        /// The working set, for [`ActiveSet::solve`] of a child problem.
        warm: WarmStart,
        /// Active-set iterations over all proximal iterations.
        iterations: usize,
    },
    /// The constraints have no common point (the dual is unbounded along a direction).
    Infeasible {
        /// Active-set iterations made.
        iterations: usize,
    },
}

/// A dense QP prepared for repeated solves with changing row bounds (see the module docs).
///
/// Why the row images are computed lazily: the setup used to form `M' = L^{-1} A'` for every
/// row, a triangular solve per row that took most of a small step's time (the two tanks: 363
/// rows, of which a branch and bound's working sets ever touch a few dozen). Only the Gram
/// matrix of the working set needs a row's image; the search for the most violated
/// constraint needs `A x`, which is a sparse product with the point instead. A simple bound
/// (a row with one coefficient) is the cheapest case of both: its image is the trailing part
/// of a column of `L^{-1}`, and its value one product.
#[derive(Clone, Debug)]
pub struct ActiveSet {
    qp: DenseQp,
    /// The nonzero coefficients of each row of `A` by column, in column order.
    sparse: Vec<Vec<(usize, f64)>>,
    /// Row norms of `A`: rows are compared in unit-norm units.
    norms: Vec<f64>,
    /// The factor of `H + eps I`.
    chol: Cholesky<f64, nalgebra::Dyn>,
    /// `L` and `L'` of `chol`, kept so a solve does not copy them out of `chol` again.
    l: DMatrix<f64>,
    lt: DMatrix<f64>,
    eps: f64,
    /// The row images, each computed when first needed ([`ActiveSet::image`]).
    images: Vec<OnceCell<Image>>,
}

impl ActiveSet {
    /// Prepares `qp`: checks its dimensions and data, factors `H + eps I`.
    pub fn new(qp: DenseQp) -> Result<Self, ActiveSetError> {
        let n = qp.hessian.nrows();
        let m = qp.rows.nrows();
        let dims = [
            ("hessian columns", qp.hessian.ncols(), n),
            ("linear term", qp.linear.len(), n),
            ("row columns", qp.rows.ncols(), n),
            ("lower bounds", qp.lo.len(), m),
            ("upper bounds", qp.hi.len(), m),
        ];
        if let Some(&(what, got, expected)) = dims.iter().find(|(_, got, e)| got != e) {
            return Err(ActiveSetError::Dimensions {
                what,
                got,
                expected,
            });
        }
        let finite = |what, ok: bool| {
            if ok {
                Ok(())
            } else {
                Err(ActiveSetError::NonFinite { what })
            }
        };
        finite("hessian", qp.hessian.iter().all(|v| v.is_finite()))?;
        finite("linear term", qp.linear.iter().all(|v| v.is_finite()))?;
        finite("constant", qp.constant.is_finite())?;
        finite("row", qp.rows.iter().all(|v| v.is_finite()))?;
        finite("bound", qp.lo.iter().chain(&qp.hi).all(|v| !v.is_nan()))?;
        let scale = qp.hessian.diagonal().iter().copied().fold(1.0, f64::max);
        let eps = PROX_WEIGHT * scale;
        let mut h = qp.hessian.clone();
        for i in 0..n {
            if let Some(d) = h.get_mut((i, i)) {
                *d += eps;
            }
        }
        let chol = Cholesky::new(h).ok_or(ActiveSetError::NotConvex)?;
        // One pass over `A` in its storage order (column-major) gives each row's nonzeros in
        // column order; the row norms summed over them are `r.norm()`'s to the bit (its sum
        // runs in column order too, and the zeros it adds change nothing).
        let mut sparse: Vec<Vec<(usize, f64)>> = vec![Vec::new(); m];
        for (j, column) in qp.rows.column_iter().enumerate() {
            for (terms, &a) in sparse.iter_mut().zip(column.iter()) {
                if a != 0.0 {
                    terms.push((j, a));
                }
            }
        }
        let norms = sparse
            .iter()
            .map(|terms| {
                let nrm = terms
                    .iter()
                    .fold(0.0, |acc: f64, &(_, a)| acc + a * a)
                    .sqrt();
                if nrm > 0.0 { nrm } else { 1.0 }
            })
            .collect();
        let l = chol.l();
        let lt = l.transpose();
        Ok(ActiveSet {
            qp,
            sparse,
            norms,
            chol,
            l,
            lt,
            eps,
            images: vec![OnceCell::new(); m],
        })
    }

    /// Columns of the QP.
    pub fn num_columns(&self) -> usize {
        self.qp.hessian.nrows()
    }

    /// Moves the bounds of row `row` (a branch-and-bound node fixes a column's bound row);
    /// out-of-range rows are ignored.
    pub fn set_row_bounds(&mut self, row: usize, lo: f64, hi: f64) {
        if let (Some(l), Some(h)) = (self.qp.lo.get_mut(row), self.qp.hi.get_mut(row)) {
            *l = lo;
            *h = hi;
        }
    }

    /// The objective `1/2 x'Hx + f'x + constant` of `x`.
    pub fn objective(&self, x: &DVector<f64>) -> f64 {
        0.5 * x.dot(&(&self.qp.hessian * x)) + self.qp.linear.dot(x) + self.qp.constant
    }

    /// The largest violation of a row's bounds at `p`, in unit-row units and relative to
    /// `max(1, |bound| / |a|)` (the measure of [`PRIMAL_TOL`]).
    pub fn violation(&self, p: &DVector<f64>) -> f64 {
        let ax = self.rows_times(p);
        ax.iter()
            .zip(&self.qp.lo)
            .zip(&self.qp.hi)
            .zip(&self.norms)
            .map(|(((&v, &lo), &hi), &nrm)| {
                let over = (v - hi).max(lo - v).max(0.0);
                over / nrm / (hi.abs().min(lo.abs()) / nrm).max(1.0)
            })
            .fold(0.0, f64::max)
    }
}
