//! The QP relaxations of branch and bound: a [`MilpModel`] plus squares with node bounds on
//! its integer columns in, a lower bound and a point (or an infeasibility certificate) out.
//! Clarabel's interior point, or the dense dual active-set solver with Clarabel behind it.

use std::rc::Rc;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

use super::{MiqpOptions, NodeBounds, QpSolver, ROW_TOL, Square};
use crate::milp::active_set::WarmStart;
use crate::milp::dense_relax::{DenseRelaxation, DenseRelaxed};
use crate::milp::error::BackendError;
use crate::milp::model::{MilpModel, VarKind};

/// The QP of a model: `min 1/2 x'Px + q'x + constant` s.t. `A x + s = b`, `s` in the cones,
/// with the rows of each integer column's bounds recorded so nodes can move them.
pub(super) struct Relaxation {
    solver: DefaultSolver<f64>,
    b: Vec<f64>,
    constant: f64,
    /// Per integer column: (column index, row of `x <= hi` in `b`, row of `-x <= -lo`).
    integer_rows: Vec<(usize, usize, usize)>,
}

/// What a relaxation solve gave.
pub(super) enum Relaxed {
    /// Solved: the lower bound, the point, (dense solver) the working set its children
    /// start from, and whether the point is the dense solver's polished KKT point.
    Solved {
        bound: f64,
        x: Vec<f64>,
        warm: Option<Rc<WarmStart>>,
        polished: bool,
    },
    /// Primal infeasible (certificate).
    Infeasible,
    /// Clarabel could not decide.
    Failed,
}

fn settings() -> Result<DefaultSettings<f64>, BackendError> {
    // Data updates (the node bounds) need presolve off: it would drop rows with infinite
    // right-hand sides and renumber the rest. Iterative refinement of the KKT solves is off:
    // on these ~100-row systems it took 45% of the sweep's CPU time (measured: 1.28 s -> 0.73 s
    // user for the 42-cell K-MPC sweep), and every relaxation still ended `Solved` at full
    // tolerance; anything less is not trusted (see `Relaxation::solve`).
    DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .iterative_refinement_enable(false)
        .max_threads(1)
        .build()
        .map_err(|e| BackendError::QpSetup {
            reason: e.to_string(),
        })
}

impl Relaxation {
    fn new(model: &MilpModel, squares: &[Square]) -> Result<Self, BackendError> {
        let n = model.num_vars();
        // P = 2 sum w a a' (upper triangle), q = c + 2 sum w c0 a, constant = sum w c0^2.
        let objective = model.objective();
        let mut q: Vec<f64> = (0..n)
            .map(|j| {
                u32::try_from(j)
                    .map(|j| objective.coef(crate::milp::VarId(j)))
                    .unwrap_or(0.0)
            })
            .collect();
        let mut constant = objective.constant_term();
        let mut upper: std::collections::BTreeMap<(usize, usize), f64> = Default::default();
        for s in squares {
            if !(s.weight.is_finite() && s.weight >= 0.0) {
                return Err(BackendError::non_finite("a square's weight", "coefficient"));
            }
            let c0 = s.expr.constant_term();
            constant += s.weight * c0 * c0;
            let terms: Vec<(usize, f64)> = s.expr.terms().map(|(v, a)| (v.index(), a)).collect();
            for (idx, &(i, ai)) in terms.iter().enumerate() {
                if let Some(qi) = q.get_mut(i) {
                    *qi += 2.0 * s.weight * c0 * ai;
                }
                for &(j, aj) in terms.iter().skip(idx) {
                    // BTreeMap keys are (column, row) so the iteration order is CSC order.
                    let (row, col) = (i.min(j), i.max(j));
                    *upper.entry((col, row)).or_insert(0.0) += 2.0 * s.weight * ai * aj;
                }
            }
        }
        let (mut pi, mut pj, mut pv) = (Vec::new(), Vec::new(), Vec::new());
        for ((col, row), v) in upper {
            pi.push(row);
            pj.push(col);
            pv.push(v);
        }
        let p = CscMatrix::new_from_triplets(n, n, pi, pj, pv);

        // Rows: equalities (zero cone) first, then inequalities `a'x <= b` (nonnegative cone).
        let mut eq: Vec<(Vec<(usize, f64)>, f64)> = Vec::new();
        let mut ineq: Vec<(Vec<(usize, f64)>, f64)> = Vec::new();
        let mut add = |terms: Vec<(usize, f64)>, lo: f64, hi: f64, keep: bool| {
            if lo == hi && !keep {
                eq.push((terms, hi));
                return (None, None);
            }
            let mut at = (None, None);
            if hi.is_finite() || keep {
                at.0 = Some(ineq.len());
                ineq.push((terms.clone(), hi));
            }
            if lo.is_finite() || keep {
                at.1 = Some(ineq.len());
                ineq.push((terms.into_iter().map(|(j, a)| (j, -a)).collect(), -lo));
            }
            at
        };
        for r in model.rows() {
            let terms = r.expr.terms().map(|(v, a)| (v.index(), a)).collect();
            add(terms, r.lo, r.hi, false);
        }
        let mut integer_at = Vec::new();
        for (j, v) in model.vars().iter().enumerate() {
            let integer = v.kind != VarKind::Continuous;
            if integer && !(v.lo.is_finite() && v.hi.is_finite()) {
                return Err(BackendError::QpSetup {
                    reason: format!("integer column `{}` needs finite bounds", v.name),
                });
            }
            let rows = add(vec![(j, 1.0)], v.lo, v.hi, integer);
            if let (true, (Some(hi_row), Some(lo_row))) = (integer, rows) {
                integer_at.push((j, hi_row, lo_row));
            }
        }
        let n_eq = eq.len();
        let (mut ai, mut aj, mut av, mut b) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for (row, (terms, rhs)) in eq.into_iter().chain(ineq).enumerate() {
            for (j, a) in terms {
                ai.push(row);
                aj.push(j);
                av.push(a);
            }
            b.push(rhs);
        }
        let m = b.len();
        let a = CscMatrix::new_from_triplets(m, n, ai, aj, av);
        let cones = [
            SupportedConeT::ZeroConeT(n_eq),
            SupportedConeT::NonnegativeConeT(m - n_eq),
        ];
        let integer_rows = integer_at
            .into_iter()
            .map(|(j, hi, lo)| (j, hi + n_eq, lo + n_eq))
            .collect();
        let solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings()?).map_err(|e| {
            BackendError::QpSetup {
                reason: e.to_string(),
            }
        })?;
        Ok(Relaxation {
            solver,
            b,
            constant,
            integer_rows,
        })
    }

    fn root_bounds(&self) -> NodeBounds {
        self.integer_rows
            .iter()
            .map(|&(_, hi, lo)| {
                let at = |r: usize| self.b.get(r).copied().unwrap_or(f64::NAN);
                (-at(lo), at(hi))
            })
            .collect()
    }

    fn solve(&mut self, bounds: &NodeBounds) -> Result<Relaxed, BackendError> {
        let mut b = self.b.clone();
        for (&(_, hi_row, lo_row), &(lo, hi)) in self.integer_rows.iter().zip(bounds) {
            if let Some(slot) = b.get_mut(hi_row) {
                *slot = hi;
            }
            if let Some(slot) = b.get_mut(lo_row) {
                *slot = -lo;
            }
        }
        self.solver
            .update_b(&b)
            .map_err(|e| BackendError::QpSetup {
                reason: e.to_string(),
            })?;
        self.solver.solve();
        let sol = &self.solver.solution;
        Ok(match sol.status {
            SolverStatus::Solved => Relaxed::Solved {
                bound: sol.obj_val.min(sol.obj_val_dual) + self.constant,
                x: sol.x.clone(),
                warm: None,
                polished: false,
            },
            SolverStatus::PrimalInfeasible => Relaxed::Infeasible,
            // `Almost*` statuses meet only Clarabel's reduced tolerances: not a bound to prune
            // with, so the search gives up and the caller falls back.
            _ => Relaxed::Failed,
        })
    }
}

/// The relaxations of one search: Clarabel's, or the dense dual active-set solver's with
/// Clarabel built on demand for a node it gives up on.
/// Boxed: a Clarabel solver is about 2 kB, the dense relaxation a few pointers.
pub(super) enum Relaxer {
    Interior(Box<Relaxation>),
    Dense {
        dense: Box<DenseRelaxation>,
        fallback: Option<Box<Relaxation>>,
    },
}

impl Relaxer {
    /// The relaxer `opts` asks for: dense only for QPs (squares) of a small step.
    pub(super) fn new(
        model: &MilpModel,
        squares: &[Square],
        opts: &MiqpOptions,
    ) -> Result<Self, BackendError> {
        // LP relaxations (l1 cost, the softened phase 1) stay on Clarabel: with no curvature at
        // all, every direction of the dense solver is a proximal one.
        if opts.relaxations == QpSolver::DualActiveSet && !squares.is_empty() {
            // A dense setup that fails (a non-finite weight) is Clarabel's to report.
            if let Ok(Some(dense)) = DenseRelaxation::new(model, squares) {
                return Ok(Relaxer::Dense {
                    dense: Box::new(dense),
                    fallback: None,
                });
            }
        }
        Relaxation::new(model, squares).map(|r| Relaxer::Interior(Box::new(r)))
    }

    /// Whether the relaxations are the dense solver's.
    pub(super) fn is_dense(&self) -> bool {
        matches!(self, Relaxer::Dense { .. })
    }

    /// The integer columns, in node-bounds order.
    pub(super) fn integer_cols(&self) -> Vec<usize> {
        match self {
            Relaxer::Interior(r) => r.integer_rows.iter().map(|&(j, _, _)| j).collect(),
            Relaxer::Dense { dense, .. } => dense.integer.iter().map(|&(j, _)| j).collect(),
        }
    }

    pub(super) fn root_bounds(&self) -> NodeBounds {
        match self {
            Relaxer::Interior(r) => r.root_bounds(),
            Relaxer::Dense { dense, .. } => dense.root.clone(),
        }
    }

    /// Solves the relaxation at `bounds`, from the parent's working set `warm` (dense only);
    /// `incumbent` when the point may become the answer (integers fixed), which the dense
    /// solver then polishes.
    pub(super) fn solve(
        &mut self,
        model: &MilpModel,
        squares: &[Square],
        bounds: &NodeBounds,
        warm: Option<&WarmStart>,
        incumbent: bool,
    ) -> Result<Relaxed, BackendError> {
        match self {
            Relaxer::Interior(r) => r.solve(bounds),
            Relaxer::Dense { dense, fallback } => match dense
                .solve(bounds, warm, incumbent)
                // A warm start that cycles or runs out of iterations may still solve cold.
                .or_else(|e| match warm {
                    Some(_) => dense.solve(bounds, None, incumbent),
                    None => Err(e),
                }) {
                Ok(DenseRelaxed::Solved {
                    bound,
                    x,
                    warm,
                    polished,
                }) if dense.within_node(bounds, &x)
                    && (polished || !incumbent || model.meets(&x, ROW_TOL)) =>
                {
                    Ok(Relaxed::Solved {
                        bound,
                        x,
                        warm: Some(Rc::new(warm)),
                        polished,
                    })
                }
                Ok(DenseRelaxed::Infeasible) => Ok(Relaxed::Infeasible),
                // A point outside the node's integer bounds (`DenseRelaxation::within_node`),
                // an unpolished point that may become the answer but breaks the model's rows
                // to `ROW_TOL`, cycling or an iteration limit: this node is Clarabel's.
                Ok(DenseRelaxed::Solved { .. }) | Err(_) => {
                    if fallback.is_none() {
                        *fallback = Some(Box::new(Relaxation::new(model, squares)?));
                    }
                    match fallback {
                        Some(r) => r.solve(bounds),
                        None => Ok(Relaxed::Failed),
                    }
                }
            },
        }
    }
}
