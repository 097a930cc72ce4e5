//! A step's QP relaxation in dense form: a [`MilpModel`] plus its squares → a [`DenseQp`] for
//! the dual active-set solver ([`super::active_set`]), with one bound row per integer column
//! that branch-and-bound nodes move.
//!
//! Used for small steps only ([`fits`]): the dense rows cost `m x n` memory and every
//! active-set iteration a product of all `m` rows with the point (the setup itself is a
//! Cholesky factor; each row's triangular solve is made only when the row first enters a
//! working set), which on a horizon-30 process with ~5000 rows is slower than Clarabel's sparse
//! factorisation.

use nalgebra::{DMatrix, DVector};

use super::active_set::{ActiveSet, ActiveSetError, DenseQp, QpOutcome, WarmStart};
use super::miqp::{INTEGRALITY_TOL, Square};
use super::model::{MilpModel, VarKind};

/// Steps with at most this many columns are solved densely. The two-zone day has 24 input
/// columns and 22 binaries at horizon 12. Beyond a few hundred columns a dense `n x n` factor
/// and `n x m` row image stop being small (a size bound, not a measured crossover).
pub const DENSE_MAX_COLUMNS: usize = 300;

/// Steps with at most this many rows times columns (the dense row image `M`) are solved
/// densely: 3e5 doubles (2.4 MB); the setup is a triangular solve per row (a size bound, not a
/// measured crossover).
pub const DENSE_MAX_ENTRIES: usize = 300_000;

/// Whether a model of `columns` columns and `rows` rows (model rows and column bounds) is
/// small enough to be solved densely.
pub fn fits(columns: usize, rows: usize) -> bool {
    columns <= DENSE_MAX_COLUMNS && columns.saturating_mul(rows) <= DENSE_MAX_ENTRIES
}

/// The dense relaxation: the solver and where each integer column's bounds are.
pub(crate) struct DenseRelaxation {
    pub(crate) solver: ActiveSet,
    /// Per integer column: (column index, its bound row).
    pub(crate) integer: Vec<(usize, usize)>,
    /// The declared bounds of the integer columns.
    pub(crate) root: Vec<(f64, f64)>,
}

/// What a dense solve gave.
pub(crate) enum DenseRelaxed {
    /// Optimal: its objective, point and working set, and whether the point is polished
    /// ([`QpOutcome::Solved`]).
    Solved {
        bound: f64,
        x: Vec<f64>,
        warm: WarmStart,
        polished: bool,
    },
    /// Infeasible.
    Infeasible,
}

/// A step's mixed-integer QP in dense form, for other solvers (`stlc mpc --emit-steps`,
/// `scripts/peers.py`): `min 1/2 x'Hx + f'x + constant` s.t. `lo <= A x <= hi`, every column
/// bound a row of `A`, and the columns in `integer` integral (their bound rows are
/// `bound_rows`, in the same order).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct DenseMiqp {
    /// `H`, rows.
    pub hessian: Vec<Vec<f64>>,
    /// `f`.
    pub linear: Vec<f64>,
    /// The objective's constant.
    pub constant: f64,
    /// `A`, rows.
    pub rows: Vec<Vec<f64>>,
    /// Lower bounds of the rows (`null` in JSON for none).
    pub lo: Vec<f64>,
    /// Upper bounds of the rows (`null` in JSON for none).
    pub hi: Vec<f64>,
    /// The integer columns.
    pub integer: Vec<usize>,
    /// Per integer column: the row of `A` that holds its bounds.
    pub bound_rows: Vec<usize>,
    /// The column names, in column order.
    pub columns: Vec<String>,
}

/// `model` plus `squares` as a [`DenseMiqp`] (no size limit), `None` when an integer
/// column has an infinite bound.
pub fn export(model: &MilpModel, squares: &[Square]) -> Option<DenseMiqp> {
    let (qp, integer, _) = dense_qp(model, squares)?;
    let matrix = |m: &DMatrix<f64>| -> Vec<Vec<f64>> {
        m.row_iter().map(|r| r.iter().copied().collect()).collect()
    };
    Some(DenseMiqp {
        hessian: matrix(&qp.hessian),
        linear: qp.linear.iter().copied().collect(),
        constant: qp.constant,
        rows: matrix(&qp.rows),
        lo: qp.lo,
        hi: qp.hi,
        integer: integer.iter().map(|&(j, _)| j).collect(),
        bound_rows: integer.iter().map(|&(_, r)| r).collect(),
        columns: model.vars().iter().map(|v| v.name.clone()).collect(),
    })
}

/// The dense QP of `model` plus `squares`, its integer columns with their bound rows and their
/// declared bounds; `None` when an integer column has an infinite bound.
#[expect(
    clippy::type_complexity,
    reason = "a private builder's three results, named at its two callers"
)]
fn dense_qp(
    model: &MilpModel,
    squares: &[Square],
) -> Option<(DenseQp, Vec<(usize, usize)>, Vec<(f64, f64)>)> {
    let n = model.num_vars();
    let bounded: Vec<usize> = model
        .vars()
        .iter()
        .enumerate()
        .filter(|(_, v)| v.lo.is_finite() || v.hi.is_finite() || v.kind != VarKind::Continuous)
        .map(|(j, _)| j)
        .collect();
    let m = model.num_rows() + bounded.len();
    let objective = model.objective();
    let mut linear = DVector::from_fn(n, |j, _| {
        u32::try_from(j)
            .map(|j| objective.coef(super::VarId(j)))
            .unwrap_or(0.0)
    });
    let mut constant = objective.constant_term();
    let mut hessian = DMatrix::zeros(n, n);
    for s in squares {
        let c0 = s.expr.constant_term();
        constant += s.weight * c0 * c0;
        let terms: Vec<(usize, f64)> = s.expr.terms().map(|(v, a)| (v.index(), a)).collect();
        for &(i, ai) in &terms {
            if let Some(fi) = linear.get_mut(i) {
                *fi += 2.0 * s.weight * c0 * ai;
            }
            for &(j, aj) in &terms {
                if let Some(h) = hessian.get_mut((i, j)) {
                    *h += 2.0 * s.weight * ai * aj;
                }
            }
        }
    }
    let mut rows = DMatrix::zeros(m, n);
    let mut lo = Vec::with_capacity(m);
    let mut hi = Vec::with_capacity(m);
    for (r, row) in model.rows().iter().enumerate() {
        for (v, a) in row.expr.terms() {
            if let Some(slot) = rows.get_mut((r, v.index())) {
                *slot += a;
            }
        }
        // The row's constant moves to its bounds.
        let c = row.expr.constant_term();
        lo.push(row.lo - c);
        hi.push(row.hi - c);
    }
    let mut integer = Vec::new();
    let mut root = Vec::new();
    for (k, &j) in bounded.iter().enumerate() {
        let r = model.num_rows() + k;
        if let Some(slot) = rows.get_mut((r, j)) {
            *slot = 1.0;
        }
        let Some(v) = model.vars().get(j) else {
            continue;
        };
        lo.push(v.lo);
        hi.push(v.hi);
        if v.kind != VarKind::Continuous {
            if !(v.lo.is_finite() && v.hi.is_finite()) {
                return None;
            }
            integer.push((j, r));
            root.push((v.lo, v.hi));
        }
    }
    let qp = DenseQp {
        hessian,
        linear,
        constant,
        rows,
        lo,
        hi,
    };
    Some((qp, integer, root))
}

impl DenseRelaxation {
    /// The relaxation of `model` plus `squares`, `None` when the model is too large
    /// ([`fits`]) or an integer column has an infinite bound.
    pub(crate) fn new(
        model: &MilpModel,
        squares: &[Square],
    ) -> Result<Option<Self>, ActiveSetError> {
        let bounded = model
            .vars()
            .iter()
            .filter(|v| v.lo.is_finite() || v.hi.is_finite() || v.kind != VarKind::Continuous)
            .count();
        if !fits(model.num_vars(), model.num_rows() + bounded) {
            return Ok(None);
        }
        let Some((qp, integer, root)) = dense_qp(model, squares) else {
            return Ok(None);
        };
        Ok(Some(DenseRelaxation {
            solver: ActiveSet::new(qp)?,
            integer,
            root,
        }))
    }

    /// Whether every integer column of `x` is within [`INTEGRALITY_TOL`] of its node bounds
    /// `bounds`. The iterations check their point only in the least-distance form, where a
    /// column without curvature is scaled by `sqrt(eps)`, so a node that is infeasible can
    /// come back "solved" with a binary fixed at 0 at 1.2e-5 and its big-M row broken by 4e-4
    /// (the saved case `e88dc440` of the step's property tests); branching on that binary
    /// again would not move it.
    pub(crate) fn within_node(&self, bounds: &[(f64, f64)], x: &[f64]) -> bool {
        self.integer.iter().zip(bounds).all(|(&(j, _), &(lo, hi))| {
            x.get(j)
                .is_some_and(|&v| v >= lo - INTEGRALITY_TOL && v <= hi + INTEGRALITY_TOL)
        })
    }

    /// Solves the node whose integer bounds are `bounds` (in [`DenseRelaxation::integer`]
    /// order), from the parent's working set `warm`; `polish` for a point that is returned
    /// as a plan ([`ActiveSet::solve_with`]).
    pub(crate) fn solve(
        &mut self,
        bounds: &[(f64, f64)],
        warm: Option<&WarmStart>,
        polish: bool,
    ) -> Result<DenseRelaxed, ActiveSetError> {
        for (&(_, row), &(lo, hi)) in self.integer.iter().zip(bounds) {
            self.solver.set_row_bounds(row, lo, hi);
        }
        Ok(match self.solver.solve_with(warm, polish)? {
            QpOutcome::Solved {
                x,
                objective,
                warm,
                polished,
                ..
            } => DenseRelaxed::Solved {
                bound: objective,
                x: x.iter().copied().collect(),
                warm,
                polished,
            },
            QpOutcome::Infeasible { .. } => DenseRelaxed::Infeasible,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::milp::{LinExpr, Origin, SquareName};

    /// The exported problem is the model plus its squares: at any point its objective is the
    /// model's objective plus the squares, and its rows hold exactly where the model's rows
    /// and bounds do.
    #[test]
    fn the_export_is_the_model_and_its_squares() {
        let mut m = MilpModel::new();
        let x = m.add_var("x", VarKind::Continuous, -10.0, 10.0, Origin::default());
        let b = m.add_var("b", VarKind::Binary, 0.0, 1.0, Origin::default());
        let y = m.add_var("y", VarKind::Continuous, 0.0, 0.5, Origin::default());
        let mut row = LinExpr::term(x, 1.0);
        row.add_term(b, -3.0);
        row.add_term(y, -1.0);
        row.add_constant(0.25);
        m.add_row("link", 0.0, row, 0.0, Origin::default());
        let mut objective = LinExpr::term(y, 2.0);
        objective.add_constant(1.0);
        m.set_objective(crate::milp::Sense::Minimize, objective);
        let mut e = LinExpr::term(x, 1.0);
        e.add_term(y, 0.5);
        e.add_constant(-2.6);
        let squares = [Square {
            weight: 1.5,
            expr: e.clone(),
            name: SquareName::default(),
            tangent: None,
        }];
        let p = export(&m, &squares).unwrap();
        assert_eq!(p.integer, vec![b.index()]);
        assert_eq!(p.columns, ["x", "b", "y"]);
        let bound_row = p.bound_rows[0];
        assert_eq!((p.lo[bound_row], p.hi[bound_row]), (0.0, 1.0));
        for point in [[2.75, 1.0, 0.0], [0.1, 0.0, 0.35], [-4.0, 1.0, 0.7]] {
            let quadratic: f64 = (0..3)
                .flat_map(|i| (0..3).map(move |j| (i, j)))
                .map(|(i, j)| 0.5 * point[i] * p.hessian[i][j] * point[j])
                .sum();
            let linear: f64 = p.linear.iter().zip(&point).map(|(f, v)| f * v).sum();
            let dense = quadratic + linear + p.constant;
            let direct =
                m.objective().eval(&point).unwrap() + 1.5 * e.eval(&point).unwrap().powi(2);
            assert!((dense - direct).abs() < 1e-12, "{dense} vs {direct}");
            let meets = p
                .rows
                .iter()
                .zip(p.lo.iter().zip(&p.hi))
                .all(|(a, (&lo, &hi))| {
                    let v: f64 = a.iter().zip(&point).map(|(a, v)| a * v).sum();
                    v >= lo - 1e-12 && v <= hi + 1e-12
                });
            let model_meets = m.rows().iter().all(|r| {
                let v = r.expr.eval(&point).unwrap();
                v >= r.lo - 1e-12 && v <= r.hi + 1e-12
            }) && m
                .vars()
                .iter()
                .zip(&point)
                .all(|(var, &v)| v >= var.lo && v <= var.hi);
            assert_eq!(meets, model_meets, "{point:?}");
        }
    }
}
