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
//! The files: this one holds the iterations; `factor.rs` the working set's `LDL'` factor
//! (extended by a constraint, repaired after a drop, and the test of a linear dependence);
//! `polish.rs` the final solve of the working set's KKT system in the original variables,
//! whose point is returned when it is the QP's optimum (the proximal point's reconstruction
//! through `L^{-T}` is exact only to `1/sqrt(eps)` times rounding); `tests.rs` the property
//! tests against Clarabel and against enumeration of the faces.
//!
//! Why warm starts pay: a branch-and-bound child differs from its parent by one bound of one
//! column. The parent's working set and multipliers are dual feasible for the child, so the
//! child's solve usually adds the new bound and drops a constraint or two, where an
//! interior-point solve starts over.

use std::cell::OnceCell;

use nalgebra::{Cholesky, DMatrix, DVector};
use thiserror::Error;

mod factor;
mod polish;
#[cfg(test)]
mod tests;

use factor::{Member, Side, Working, backward, forward};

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

/// The working set a solve ended with and its point: the start of a related solve.
#[derive(Clone, Debug, PartialEq)]
pub struct WarmStart {
    /// Inequality constraints of the working set: (row, upper side?) with its multiplier.
    active: Vec<(usize, bool, f64)>,
    /// The solution (the first proximal centre of the next solve).
    x: DVector<f64>,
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

/// How one strictly convex (proximal) subproblem ended.
enum Inner {
    Optimal,
    Infeasible,
}

/// One row's image in the least-distance form: `M_i' = L^{-1} a_i` scaled to unit norm, its
/// norm before the scaling, and its squared norm after it (one up to rounding).
#[derive(Clone, Debug)]
struct Image {
    /// `L^{-1} a_i / |L^{-1} a_i|`. The scaling makes the Gram matrix's diagonal one: rows on
    /// binaries are `1/sqrt(eps)` longer than the others, and unscaled their Gram matrix
    /// loses most of its digits to that ratio alone.
    unit: DVector<f64>,
    /// `|L^{-1} a_i|`.
    norm: f64,
    /// `|unit|^2`.
    sq: f64,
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

    /// The image of row `row` (see [`Image`]), computed on first use; `None` for a row out of
    /// range.
    fn image(&self, row: usize) -> Option<&Image> {
        let cell = self.images.get(row)?;
        if let Some(image) = cell.get() {
            return Some(image);
        }
        let image = self.compute_image(row)?;
        Some(cell.get_or_init(|| image))
    }

    /// `L^{-1} a_row` by forward substitution from the row's first nonzero column: the
    /// entries above it are zero, exactly as a substitution over all of `L` leaves them (it
    /// only adds zero multiples there), so a simple bound on column `j` costs `(n - j)^2 / 2`
    /// instead of `n^2 / 2` and its image is the same to the bit.
    fn compute_image(&self, row: usize) -> Option<Image> {
        let n = self.num_columns();
        let terms = self.sparse.get(row)?;
        let mut b = DVector::zeros(n);
        for &(j, a) in terms {
            if let Some(slot) = b.get_mut(j) {
                *slot = a;
            }
        }
        let first = terms.first().map_or(n, |&(j, _)| j).min(n);
        let mut tail = b.rows_range_mut(first..);
        if !self
            .l
            .view_range(first.., first..)
            .solve_lower_triangular_mut(&mut tail)
        {
            return None;
        }
        let nrm = b.norm();
        let norm = if nrm > 0.0 {
            b /= nrm;
            nrm
        } else {
            1.0
        };
        let sq = b.norm_squared();
        Some(Image { unit: b, norm, sq })
    }

    /// The norm of row `row`'s image before its scaling to unit length.
    fn image_norm(&self, row: usize) -> f64 {
        self.image(row).map_or(1.0, |i| i.norm)
    }

    /// `a_row . x` over the row's nonzero coefficients.
    fn row_dot(&self, row: usize, x: &DVector<f64>) -> f64 {
        self.sparse.get(row).map_or(0.0, |terms| {
            terms.iter().fold(0.0, |acc, &(j, a)| {
                acc + a * x.get(j).copied().unwrap_or(0.0)
            })
        })
    }

    /// `A x` by rows over their nonzero coefficients.
    fn rows_times(&self, x: &DVector<f64>) -> DVector<f64> {
        DVector::from_iterator(
            self.sparse.len(),
            (0..self.sparse.len()).map(|r| self.row_dot(r, x)),
        )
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

    /// Solves the QP with its current row bounds, from `warm` (a related solve's working set
    /// and point) when given, and polishes the point by the working set's KKT system.
    pub fn solve(&self, warm: Option<&WarmStart>) -> Result<QpOutcome, ActiveSetError> {
        self.solve_with(warm, true)
    }

    /// [`ActiveSet::solve`], with the final KKT polish only when `polish`: a
    /// branch-and-bound node needs a bound and a point to round, not the last digits, and
    /// the polish's `(n + k)`-square LU costs more than a warm-started solve.
    pub fn solve_with(
        &self,
        warm: Option<&WarmStart>,
        polish: bool,
    ) -> Result<QpOutcome, ActiveSetError> {
        let n = self.num_columns();
        let m = self.qp.lo.len();
        let mut ws = Working::default();
        let mut iterations = 0;
        // Equalities first, while the working set holds nothing else: a dependent equality is
        // then redundant or contradictory, never a reason to drop another constraint.
        let mut in_set = vec![false; m];
        let mut x_c = warm.map_or_else(|| DVector::zeros(n), |w| w.x.clone());
        if x_c.len() != n {
            x_c = DVector::zeros(n);
        }
        let mut d = self.offsets(&x_c);
        for row in 0..m {
            if self.qp.lo.get(row) == self.qp.hi.get(row)
                && self.qp.hi.get(row).is_some_and(|h| h.is_finite())
            {
                let c = Member {
                    row,
                    side: Side::Equal,
                };
                match self.add(&mut ws, c) {
                    Ok(()) => {
                        ws.lambda.push(0.0);
                        if let Some(s) = in_set.get_mut(row) {
                            *s = true;
                        }
                    }
                    Err(dep) => {
                        // Redundant if the equality's offset is the combination's.
                        let combo: f64 = dep
                            .z
                            .iter()
                            .zip(&ws.members)
                            .map(|(z, &mj)| z * self.offset(&d, mj))
                            .sum();
                        let gap = self.offset(&d, c) - combo;
                        // Contradictory equalities are rare and not certified here: the
                        // caller's other solver decides.
                        if gap.abs() > PRIMAL_TOL * self.offset(&d, c).abs().max(1.0) {
                            return Err(ActiveSetError::Uncertified);
                        }
                    }
                }
            }
        }
        if let Some(w) = warm {
            for &(row, upper, lambda) in &w.active {
                let side = if upper { Side::Upper } else { Side::Lower };
                let bound = match side {
                    Side::Upper => self.qp.hi.get(row),
                    _ => self.qp.lo.get(row),
                };
                // A warm constraint whose side vanished (a moved bound) is left out.
                if in_set.get(row) != Some(&false) || !bound.is_some_and(|b| b.is_finite()) {
                    continue;
                }
                if self.add(&mut ws, Member { row, side }).is_ok() {
                    ws.lambda.push(lambda.max(0.0));
                    if let Some(s) = in_set.get_mut(row) {
                        *s = true;
                    }
                }
            }
        }
        // Each proximal iteration may add and drop every constraint a few times; more means
        // cycling.
        let per_iteration = 10 * (n + m) + 100;
        for _ in 0..MAX_PROX_ITERATIONS {
            let limit = iterations + per_iteration;
            match self.inner(&mut ws, &mut in_set, &d, &mut iterations, limit)? {
                Inner::Infeasible => return Ok(QpOutcome::Infeasible { iterations }),
                Inner::Optimal => {}
            }
            let x = self.primal(&ws, &d);
            let moved = (&x - &x_c).amax();
            let size = x.amax().max(1.0);
            if moved <= PROX_STEP_TOL * size + PROX_ROUNDING * d.1.amax() {
                let (x, polished) = if polish {
                    self.polish(&ws, x)
                } else {
                    (x, false)
                };
                let objective = self.objective(&x);
                let active = ws
                    .members
                    .iter()
                    .zip(&ws.lambda)
                    .filter(|(c, _)| c.side != Side::Equal)
                    .map(|(c, &l)| (c.row, c.side == Side::Upper, l))
                    .collect();
                return Ok(QpOutcome::Solved {
                    warm: WarmStart {
                        active,
                        x: x.clone(),
                    },
                    x,
                    objective,
                    polished,
                    iterations,
                });
            }
            x_c = x;
            d = self.offsets(&x_c);
        }
        Err(ActiveSetError::IterationLimit { iterations })
    }

    /// The working set's KKT point in the original variables, `H x + f + A_W' mu = 0`,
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

    /// `A u` with `u = (H + eps I)^{-1} (f - eps x_c)`: the offsets of the least-distance
    /// problem's right-hand sides (`d = b + A u`), with `u` itself last.
    fn offsets(&self, x_c: &DVector<f64>) -> (DVector<f64>, DVector<f64>) {
        let f = &self.qp.linear - x_c * self.eps;
        let u = self.chol.solve(&f);
        (self.rows_times(&u), u)
    }

    /// The right-hand side `d_c` of constraint `c`, in the scaled row's units.
    fn offset(&self, d: &(DVector<f64>, DVector<f64>), c: Member) -> f64 {
        let au = d.0.get(c.row).copied().unwrap_or(0.0);
        let scale = self.image_norm(c.row);
        let raw = match c.side {
            Side::Upper | Side::Equal => self.qp.hi.get(c.row).copied().unwrap_or(0.0) + au,
            Side::Lower => -self.qp.lo.get(c.row).copied().unwrap_or(0.0) - au,
        };
        raw / scale
    }

    /// `x = L^{-T} v - u` with `v = -sum_j lambda_j s_j M_j`: the primal point of the working
    /// set's multipliers, for the proximal centre whose offsets are `d`.
    fn primal(&self, ws: &Working, d: &(DVector<f64>, DVector<f64>)) -> DVector<f64> {
        let v = self.v_of(ws);
        let u = &d.1;
        self.lift(&v) - u
    }

    /// `L^{-T} v`: the least-distance point `v` in the original variables, less `u`.
    fn lift(&self, v: &DVector<f64>) -> DVector<f64> {
        self.lt
            .solve_upper_triangular(v)
            .unwrap_or_else(|| v.clone())
    }

    fn v_of(&self, ws: &Working) -> DVector<f64> {
        let mut v = DVector::zeros(self.num_columns());
        for (c, &l) in ws.members.iter().zip(&ws.lambda) {
            if l != 0.0
                && let Some(image) = self.image(c.row)
            {
                v.axpy(-l * c.side.sign(), &image.unit, 1.0);
            }
        }
        v
    }

    /// Whether the dependent direction of `c` on the working set (`s_c M_c = sum z_j s_j M_j`,
    /// no inequality with `z_j > 0`) is a Farkas certificate of infeasibility in the original
    /// rows: `y_j = -z_j / |M_j|`, `y_c = 1 / |M_c|`, and `sum y s a = 0`, `sum y s b < 0`.
    fn certifies(&self, ws: &Working, z: &[f64], c: Member) -> bool {
        let n = self.num_columns();
        let scale = |m: Member| self.image_norm(m.row);
        let terms = ws
            .members
            .iter()
            .zip(z)
            .map(|(&m, &zj)| (m, -zj / scale(m)))
            .chain(std::iter::once((c, 1.0 / scale(c))));
        let mut combo = DVector::zeros(n);
        let (mut size, mut rhs, mut rhs_size) = (0.0, 0.0, 0.0);
        for (m, y) in terms {
            let sign = m.side.sign();
            let bound = match m.side {
                Side::Upper | Side::Equal => self.qp.hi.get(m.row),
                Side::Lower => self.qp.lo.get(m.row),
            }
            .copied()
            .unwrap_or(0.0);
            combo.axpy(y * sign, &self.qp.rows.row(m.row).transpose(), 1.0);
            size += y.abs() * self.norms.get(m.row).copied().unwrap_or(1.0);
            rhs += y * sign * bound;
            rhs_size += y.abs() * bound.abs().max(1.0);
        }
        combo.amax() <= CERTIFICATE_TOL * size && rhs <= -CERTIFICATE_TOL * rhs_size
    }

    /// The working set's unconstrained dual optimum `G lambda* = -d_W`.
    fn dual_optimum(&self, ws: &Working, d: &(DVector<f64>, DVector<f64>)) -> Vec<f64> {
        let rhs: Vec<f64> = ws.members.iter().map(|&c| -self.offset(d, c)).collect();
        let y: Vec<f64> = forward(&ws.l, &rhs)
            .iter()
            .zip(&ws.dd)
            .map(|(y, dj)| y / dj)
            .collect();
        backward(&ws.l, &y)
    }

    /// The most violated constraint outside the working set at the working set's point (in
    /// unit-row units), if any is violated beyond [`PRIMAL_TOL`].
    fn most_violated(
        &self,
        ws: &Working,
        in_set: &[bool],
        d: &(DVector<f64>, DVector<f64>),
    ) -> Option<Member> {
        // `A x = A L^{-T} v - A u`: a triangular solve and a sparse product instead of the
        // images of every row, and only for the rows outside the working set (its own rows
        // hold at its point) that have a side.
        let w = self.lift(&self.v_of(ws));
        let mut best: Option<(f64, Member)> = None;
        for (row, (&aui, &norm)) in d.0.iter().zip(&self.norms).enumerate() {
            let (lo, hi) = (
                self.qp.lo.get(row).copied().unwrap_or(f64::NEG_INFINITY),
                self.qp.hi.get(row).copied().unwrap_or(f64::INFINITY),
            );
            if in_set.get(row) != Some(&false) || !(lo.is_finite() || hi.is_finite()) {
                continue;
            }
            let ax = self.row_dot(row, &w) - aui;
            let sides = [(ax - hi, hi, Side::Upper), (lo - ax, lo, Side::Lower)];
            for (excess, bound, side) in sides {
                if !bound.is_finite() {
                    continue;
                }
                let scaled = excess / norm;
                // `ax` is a difference of two terms as large as `A u`: its rounding floor.
                let tol =
                    PRIMAL_TOL * (bound / norm).abs().max(1.0) + PROX_ROUNDING * aui.abs() / norm;
                if scaled > tol && best.is_none_or(|(b, _)| scaled > b) {
                    best = Some((scaled, Member { row, side }));
                }
            }
        }
        best.map(|(_, c)| c)
    }

    /// One strictly convex subproblem from the working set `ws` (dual feasible: every
    /// inequality multiplier is non-negative).
    fn inner(
        &self,
        ws: &mut Working,
        in_set: &mut [bool],
        d: &(DVector<f64>, DVector<f64>),
        iterations: &mut usize,
        limit: usize,
    ) -> Result<Inner, ActiveSetError> {
        loop {
            *iterations += 1;
            if *iterations > limit {
                return Err(ActiveSetError::IterationLimit {
                    iterations: *iterations,
                });
            }
            let star = self.dual_optimum(ws, d);
            let floor = -DUAL_TOL * star.iter().fold(1.0, |m: f64, s| m.max(s.abs()));
            let negative = ws
                .members
                .iter()
                .zip(&star)
                .any(|(c, &s)| c.side != Side::Equal && s < floor);
            if negative {
                // Step from the dual feasible multipliers towards the optimum; the first
                // inequality multiplier to reach zero leaves.
                let mut alpha = 1.0;
                let mut block = None;
                for (j, ((c, &l), &s)) in ws.members.iter().zip(&ws.lambda).zip(&star).enumerate() {
                    let p = s - l;
                    if c.side != Side::Equal && p < 0.0 {
                        let ratio = (-l / p).max(0.0);
                        if ratio < alpha || block.is_none() && ratio <= alpha {
                            alpha = ratio;
                            block = Some(j);
                        }
                    }
                }
                for (l, &s) in ws.lambda.iter_mut().zip(&star) {
                    *l += alpha * (s - *l);
                }
                if let Some(j) = block {
                    if let Some(c) = ws.members.get(j)
                        && let Some(slot) = in_set.get_mut(c.row)
                    {
                        *slot = false;
                    }
                    Self::remove(ws, j);
                }
                continue;
            }
            ws.lambda = star;
            let Some(c) = self.most_violated(ws, in_set, d) else {
                // The working set's own constraints are not re-checked above: check that the
                // factorisation still solves them (a near-dependent row that slipped past
                // the pivot test shows here), and give up rather than return a wrong point.
                let v = self.v_of(ws);
                let residual = ws
                    .members
                    .iter()
                    .map(|&c| {
                        let d_c = self.offset(d, c);
                        let mv = self.image(c.row).map_or(0.0, |i| i.unit.dot(&v));
                        (mv * c.side.sign() - d_c).abs() / d_c.abs().max(1.0)
                    })
                    .fold(0.0, f64::max);
                if residual > WORKING_SET_TOL {
                    return Err(ActiveSetError::Inaccurate { residual });
                }
                return Ok(Inner::Optimal);
            };
            // Add `c`, stepping along dependent directions until it fits.
            let mut lambda_c = 0.0;
            loop {
                match self.add(ws, c) {
                    Ok(()) => {
                        ws.lambda.push(lambda_c);
                        if let Some(slot) = in_set.get_mut(c.row) {
                            *slot = true;
                        }
                        break;
                    }
                    Err(dep) => {
                        let mut t = f64::INFINITY;
                        let mut block = None;
                        for (j, ((cj, &l), &z)) in
                            ws.members.iter().zip(&ws.lambda).zip(&dep.z).enumerate()
                        {
                            if cj.side != Side::Equal && z > 0.0 {
                                let ratio = l / z;
                                if ratio < t {
                                    t = ratio;
                                    block = Some(j);
                                }
                            }
                        }
                        let Some(j) = block else {
                            return if self.certifies(ws, &dep.z, c) {
                                Ok(Inner::Infeasible)
                            } else {
                                Err(ActiveSetError::Uncertified)
                            };
                        };
                        for (l, &z) in ws.lambda.iter_mut().zip(&dep.z) {
                            *l -= t * z;
                        }
                        lambda_c += t;
                        if let Some(cj) = ws.members.get(j)
                            && let Some(slot) = in_set.get_mut(cj.row)
                        {
                            *slot = false;
                        }
                        Self::remove(ws, j);
                        *iterations += 1;
                        if *iterations > limit {
                            return Err(ActiveSetError::IterationLimit {
                                iterations: *iterations,
                            });
                        }
                    }
                }
            }
        }
    }
}
