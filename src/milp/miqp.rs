//! Mixed-integer convex QP: a [`MilpModel`] plus a sum of weighted squares, solved by branch
//! and bound over convex QP relaxations (Clarabel).
//!
//! HiGHS solves MILPs, not MIQPs, and a HiGHS MIP solve costs at least ~0.5 ms however small
//! the model (measured: a 2-variable MIP, presolve off, one thread). The MPC's step problems
//! are tiny (~10 binaries, ~30 columns) and their QP relaxations are usually tight, so a
//! depth-first branch and bound whose nodes are Clarabel solves of one factorised KKT
//! structure (only the bounds of the branched columns change between nodes) needs a few QP
//! solves a step instead of several MIP solves. The objective is exact: no outer
//! approximation of the squares.
//!
//! The search is complete (every node is explored or pruned by a bound or an infeasibility
//! certificate), so `Optimal` means optimal within [`MiqpOptions::gap`] and Clarabel's
//! tolerances (a relaxation counts only when Clarabel reports `Solved` at full tolerance), and
//! `Infeasible` means every leaf is infeasible. A node limit or a relaxation
//! Clarabel cannot solve ends the search with a limit status: callers fall back to another
//! method rather than trust a partial answer.

use std::rc::Rc;
use std::time::Instant;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

use super::active_set::WarmStart;
use super::dense_relax::{DenseRelaxation, DenseRelaxed};
use super::error::BackendError;
use super::model::{LinExpr, MilpModel, Sense, VarKind};
use super::solver::SolveStatus;

/// A relaxation value within this distance of an integer counts as that integer. Clarabel
/// solves to ~1e-8; a looser test would accept a binary at 1e-5, which a big-M of 100 turns
/// into a 1e-3 error in a guarded row (the final polish solve removes even that).
pub const INTEGRALITY_TOL: f64 = 1e-6;

/// Default node limit of [`MiqpOptions::max_nodes`]: the two-zone day's hardest step
/// (`docs/case-two-zones.md`) needed 2011 relaxations to prove a 1e-6 gap, so a step
/// that needs more hands its problem to HiGHS rather than search on.
pub const DEFAULT_MAX_NODES: usize = 2_000;

/// Options of [`solve_miqp`].
#[derive(Clone, Debug, PartialEq)]
pub struct MiqpOptions {
    /// Nodes are pruned when their lower bound is within `gap * max(1, |incumbent|)` of the
    /// incumbent: the answer is optimal to this relative tolerance.
    pub gap: f64,
    /// The search gives up (status [`SolveStatus::IterationLimit`]) after this many nodes.
    pub max_nodes: usize,
    /// Wall-clock limit in seconds for the whole search (status [`SolveStatus::TimeLimit`],
    /// with its incumbent if it has one).
    pub time_limit_s: Option<f64>,
    /// The search stops (status [`SolveStatus::IterationLimit`], with its incumbent if it has
    /// one) before a relaxation solve that would exceed this many: a deterministic budget.
    pub max_relaxations: Option<usize>,
    /// Values of the integer columns to try first (a full column vector, indexed by
    /// [`VarId`](super::VarId); continuous entries are ignored): a good incumbent prunes most
    /// of the tree.
    pub start: Option<Vec<f64>>,
    /// What solves the QP relaxations.
    pub relaxations: QpSolver,
    /// Which fractional integer column a node branches on.
    pub branching: Branching,
}

/// The solver of branch and bound's QP relaxations.
///
/// The default is the dual active set since issue 25's second slice: with its final KKT
/// solve it meets brute force to 1e-8 (the property tests of `mpc::step`), `make demo` and
/// the sweep are unchanged with it, and it is faster on every measured loop
/// (`docs/benchmarks.md`: the two-zone day's and the two tanks' worst steps from 1-3.7 s to
/// under 10 ms, the paper's loop at least as fast at the median).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum QpSolver {
    /// Clarabel's interior-point method for every node: each node solves from scratch (one
    /// symbolic factorisation shared by all nodes).
    Clarabel,
    /// The dense dual active-set method (`milp::active_set`) for steps small enough
    /// (`milp::dense_relax::fits`), each node warm-started from its parent's working set;
    /// Clarabel for larger steps, LP relaxations, and any node the dense solver gives up on.
    #[default]
    DualActiveSet,
}

/// Which fractional integer column a node branches on (among those whose rounding alone
/// breaks one of their rows, else among all fractional ones).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum Branching {
    /// The value farthest from an integer.
    #[default]
    MostFractional,
    /// The column of the earliest sample (`.t<k>` in its name: the STL structure decides
    /// early samples first, whose inputs are applied), most fractional among equals.
    EarliestSample,
}

impl Default for MiqpOptions {
    fn default() -> Self {
        MiqpOptions {
            gap: 1e-6,
            max_nodes: DEFAULT_MAX_NODES,
            time_limit_s: None,
            max_relaxations: None,
            start: None,
            relaxations: QpSolver::default(),
            branching: Branching::default(),
        }
    }
}

/// `weight * expr^2`, one term of the quadratic objective (`weight >= 0`).
#[derive(Clone, Debug, PartialEq)]
pub struct Square {
    /// The weight.
    pub weight: f64,
    /// The squared affine expression.
    pub expr: LinExpr,
    /// The square's name in the rows and columns the HiGHS path adds for it (`cost.<name>`,
    /// `cost.cut.<name>.<c>`); branch and bound adds none.
    pub name: String,
    /// Where the HiGHS path puts one more tangent besides the seeds: where the caller expects
    /// `expr` to end up (the previous plan's value), if anywhere.
    pub tangent: Option<f64>,
}

/// The outcome of [`solve_miqp`].
#[derive(Clone, Debug, PartialEq)]
pub struct MiqpSolution {
    /// `Optimal`, `Infeasible`, or a limit: [`SolveStatus::IterationLimit`] for the node limit
    /// or the relaxation budget, [`SolveStatus::TimeLimit`] for the clock, and
    /// [`SolveStatus::Unknown`] for a relaxation Clarabel could not solve.
    pub status: SolveStatus,
    /// The objective (linear part + squares, constant included) of `values`.
    pub objective: Option<f64>,
    /// Column values of the best solution found.
    pub values: Option<Vec<f64>>,
    /// A proven lower bound on the optimum: the objective when `Optimal`; at a limit, the
    /// smallest relaxation bound of the open nodes (`None` if the root was not solved).
    pub lower_bound: Option<f64>,
    /// Branch-and-bound nodes explored.
    pub nodes: usize,
    /// QP relaxations solved (nodes, start and polish solves).
    pub qp_solves: usize,
}

/// The QP of a model: `min 1/2 x'Px + q'x + constant` s.t. `A x + s = b`, `s` in the cones,
/// with the rows of each integer column's bounds recorded so nodes can move them.
struct Relaxation {
    solver: DefaultSolver<f64>,
    b: Vec<f64>,
    constant: f64,
    /// Per integer column: (column index, row of `x <= hi` in `b`, row of `-x <= -lo`).
    integer_rows: Vec<(usize, usize, usize)>,
}

/// Bounds of the integer columns at a node, in [`Relaxation::integer_rows`] order.
type NodeBounds = Vec<(f64, f64)>;

/// An open node: its bounds, its parent's relaxation bound, its parent's working set.
type Node = (NodeBounds, f64, Option<Rc<WarmStart>>);

/// What a relaxation solve gave.
enum Relaxed {
    /// Solved: the lower bound, the point and (dense solver) the working set its children
    /// start from.
    Solved {
        bound: f64,
        x: Vec<f64>,
        warm: Option<Rc<WarmStart>>,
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
                    .map(|j| objective.coef(super::VarId(j)))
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
enum Relaxer {
    Interior(Box<Relaxation>),
    Dense {
        dense: Box<DenseRelaxation>,
        fallback: Option<Box<Relaxation>>,
    },
}

impl Relaxer {
    /// The relaxer `opts` asks for: dense only for QPs (squares) of a small step.
    fn new(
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
    fn is_dense(&self) -> bool {
        matches!(self, Relaxer::Dense { .. })
    }

    /// The integer columns, in node-bounds order.
    fn integer_cols(&self) -> Vec<usize> {
        match self {
            Relaxer::Interior(r) => r.integer_rows.iter().map(|&(j, _, _)| j).collect(),
            Relaxer::Dense { dense, .. } => dense.integer.iter().map(|&(j, _)| j).collect(),
        }
    }

    fn root_bounds(&self) -> NodeBounds {
        match self {
            Relaxer::Interior(r) => r.root_bounds(),
            Relaxer::Dense { dense, .. } => dense.root.clone(),
        }
    }

    /// Solves the relaxation at `bounds`, from the parent's working set `warm` (dense only);
    /// `incumbent` when the point may become the answer (integers fixed), which the dense
    /// solver then polishes.
    fn solve(
        &mut self,
        model: &MilpModel,
        squares: &[Square],
        bounds: &NodeBounds,
        warm: Option<&WarmStart>,
        incumbent: bool,
    ) -> Result<Relaxed, BackendError> {
        match self {
            Relaxer::Interior(r) => r.solve(bounds),
            Relaxer::Dense { dense, fallback } => match dense.solve(bounds, warm, incumbent) {
                Ok(DenseRelaxed::Solved { bound, x, warm }) => Ok(Relaxed::Solved {
                    bound,
                    x,
                    warm: Some(Rc::new(warm)),
                }),
                Ok(DenseRelaxed::Infeasible) => Ok(Relaxed::Infeasible),
                // Cycling or an iteration limit: this node is Clarabel's.
                Err(_) => {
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

/// The true objective of `x`: linear part plus squares.
fn objective_of(model: &MilpModel, squares: &[Square], x: &[f64]) -> Option<f64> {
    let linear = model.objective().eval(x)?;
    squares.iter().try_fold(linear, |acc, s| {
        s.expr.eval(x).map(|e| acc + s.weight * e * e)
    })
}

/// A rounded point is accepted when every row holding an integer column is met to this
/// tolerance, relative to `max(1, |bound|)`: HiGHS's default primal feasibility tolerance.
pub const ROW_TOL: f64 = 1e-7;

/// Which rows hold each integer column, for rounding without a QP solve, and each integer
/// column's sample (for [`Branching::EarliestSample`]).
struct Rounding {
    /// The integer columns, in node-bounds order.
    cols: Vec<usize>,
    /// Per integer column: indices of the model rows holding it.
    rows_of: Vec<Vec<usize>>,
    /// Per integer column: the absolute sample its name ends in (`b.and4.t3`), if any.
    samples: Vec<Option<u32>>,
    branching: Branching,
}

/// The sample of a column named `<node>.t<k>` (the encoder's names: node, then sample).
fn sample_of(name: &str) -> Option<u32> {
    name.rsplit('.').next()?.strip_prefix('t')?.parse().ok()
}

impl Rounding {
    fn new(model: &MilpModel, cols: Vec<usize>, branching: Branching) -> Self {
        let mut slot = vec![None; model.num_vars()];
        for (k, &j) in cols.iter().enumerate() {
            if let Some(s) = slot.get_mut(j) {
                *s = Some(k);
            }
        }
        let mut rows_of = vec![Vec::new(); cols.len()];
        for (r, row) in model.rows().iter().enumerate() {
            for (v, _) in row.expr.terms() {
                if let Some(list) = slot
                    .get(v.index())
                    .copied()
                    .flatten()
                    .and_then(|k| rows_of.get_mut(k))
                {
                    list.push(r);
                }
            }
        }
        let samples = cols
            .iter()
            .map(|&j| model.vars().get(j).and_then(|v| sample_of(&v.name)))
            .collect();
        Rounding {
            cols,
            rows_of,
            samples,
            branching,
        }
    }

    /// `x` with every integer column rounded into its node bounds.
    fn round(&self, bounds: &NodeBounds, x: &[f64]) -> Vec<f64> {
        let mut out = x.to_vec();
        for (&j, &(lo, hi)) in self.cols.iter().zip(bounds) {
            if let Some(v) = out.get_mut(j) {
                *v = v.round().clamp(lo, hi);
            }
        }
        out
    }

    /// Bounds fixing every integer column at its rounded value in `x`, clamped to `bounds`.
    fn fixed_at(&self, bounds: &NodeBounds, x: &[f64]) -> NodeBounds {
        self.cols
            .iter()
            .zip(bounds)
            .map(|(&j, &(lo, hi))| {
                let v = x.get(j).map_or(lo, |v| v.round().clamp(lo, hi));
                (v, v)
            })
            .collect()
    }

    /// Whether `point` meets the rows holding integer column `only` (all integer columns
    /// when `None`) to [`ROW_TOL`].
    fn feasible(&self, model: &MilpModel, point: &[f64], only: Option<usize>) -> bool {
        let lists: Vec<&Vec<usize>> = match only {
            Some(k) => self.rows_of.get(k).into_iter().collect(),
            None => self.rows_of.iter().collect(),
        };
        lists.into_iter().flatten().all(|&r| {
            model.rows().get(r).is_some_and(|row| {
                row.expr.eval(point).is_some_and(|v| {
                    v >= row.lo - ROW_TOL * row.lo.abs().max(1.0)
                        && v <= row.hi + ROW_TOL * row.hi.abs().max(1.0)
                })
            })
        })
    }

    /// The integer column to branch on at `x`: by the branching rule among those whose
    /// rounding alone breaks one of their rows (a column that can be rounded without touching
    /// the rest of the solution only costs nodes), else among all fractional ones; `None` if
    /// `x` is integral.
    fn branching_column(&self, model: &MilpModel, x: &[f64]) -> Option<(usize, f64)> {
        let fractional: Vec<(usize, f64, f64)> = self
            .cols
            .iter()
            .enumerate()
            .filter_map(|(k, &j)| {
                let v = *x.get(j)?;
                let frac = (v - v.round()).abs();
                (frac > INTEGRALITY_TOL).then_some((k, v, frac))
            })
            .collect();
        let mut point = x.to_vec();
        let essential: Vec<&(usize, f64, f64)> = fractional
            .iter()
            .filter(|&&(k, v, _)| {
                let Some(slot) = self.cols.get(k).and_then(|&j| point.get_mut(j)) else {
                    return false;
                };
                *slot = v.round();
                let breaks = !self.feasible(model, &point, Some(k));
                if let Some(slot) = self.cols.get(k).and_then(|&j| point.get_mut(j)) {
                    *slot = v;
                }
                breaks
            })
            .collect();
        self.pick(essential).or_else(|| self.pick(&fractional))
    }

    /// The candidate the branching rule picks among `(integer column, value, fractionality)`.
    fn pick<'a>(
        &self,
        candidates: impl IntoIterator<Item = &'a (usize, f64, f64)>,
    ) -> Option<(usize, f64)> {
        let sample = |k: usize| self.samples.get(k).copied().flatten().unwrap_or(u32::MAX);
        candidates
            .into_iter()
            .max_by(|a, b| match self.branching {
                Branching::MostFractional => a.2.total_cmp(&b.2),
                // Earliest first: a larger sample ranks lower.
                Branching::EarliestSample => {
                    sample(b.0).cmp(&sample(a.0)).then(a.2.total_cmp(&b.2))
                }
            })
            .map(|&(k, v, _)| (k, v))
    }
}

/// Solves `min objective(model) + sum squares` over the rows, bounds and integrality of
/// `model` by branch and bound (see the module docs).
pub fn solve_miqp(
    model: &MilpModel,
    squares: &[Square],
    opts: &MiqpOptions,
) -> Result<MiqpSolution, BackendError> {
    if model.sense() != Sense::Minimize {
        return Err(BackendError::QpSetup {
            reason: "a sum of squares can only be minimised".to_owned(),
        });
    }
    super::solver::validate(model)?;
    for s in squares {
        if s.expr.terms().any(|(_, c)| !c.is_finite()) || !s.expr.constant_term().is_finite() {
            return Err(BackendError::non_finite("a square", "coefficient"));
        }
    }
    let started = Instant::now();
    let mut relax = Relaxer::new(model, squares, opts)?;
    let rounding = Rounding::new(model, relax.integer_cols(), opts.branching);
    let root = relax.root_bounds();
    let mut incumbent: Option<(f64, Vec<f64>)> = None;
    let mut qp_solves = 0;
    let mut nodes = 0;
    let done = |status, incumbent: Option<(f64, Vec<f64>)>, lower_bound, nodes, qp_solves| {
        let (objective, values) = incumbent.map_or((None, None), |(o, v)| (Some(o), Some(v)));
        Ok(MiqpSolution {
            status,
            objective,
            values,
            lower_bound,
            nodes,
            qp_solves,
        })
    };
    let offer = |x: Vec<f64>, incumbent: &mut Option<(f64, Vec<f64>)>| {
        if let Some(obj) = objective_of(model, squares, &x)
            && incumbent.as_ref().is_none_or(|(best, _)| obj < *best)
        {
            *incumbent = Some((obj, x));
        }
    };
    // The limit that stops the search before another relaxation, if one does: the
    // relaxation budget is counted in solves (an iteration limit), the clock in seconds.
    let out_of_budget = |qp_solves: usize| {
        if opts.max_relaxations.is_some_and(|m| qp_solves >= m) {
            Some(SolveStatus::IterationLimit)
        } else if opts
            .time_limit_s
            .is_some_and(|t| started.elapsed().as_secs_f64() > t)
        {
            Some(SolveStatus::TimeLimit)
        } else {
            None
        }
    };
    if let Some(start) = &opts.start
        && out_of_budget(qp_solves).is_none()
    {
        let fixed = rounding.fixed_at(&root, start);
        qp_solves += 1;
        if let Relaxed::Solved { x, .. } = relax.solve(model, squares, &fixed, None, true)? {
            offer(x, &mut incumbent);
        }
    }
    // Each open node with the bound of its parent's relaxation (a lower bound on it) and the
    // parent's working set (dense relaxations start from it).
    let mut stack: Vec<Node> = vec![(root, f64::NEG_INFINITY, None)];
    // The smallest bound of the open nodes and `pending` (a node being worked on), if any.
    let open_bound = |stack: &[Node], pending: Option<f64>| {
        stack
            .iter()
            .map(|(_, b, _)| *b)
            .chain(pending)
            .reduce(f64::min)
            .filter(|b| b.is_finite())
    };
    while let Some((bounds, parent_bound, parent_warm)) = stack.pop() {
        let limit = if nodes >= opts.max_nodes {
            Some(SolveStatus::IterationLimit)
        } else {
            out_of_budget(qp_solves)
        };
        if let Some(status) = limit {
            let lower = open_bound(&stack, Some(parent_bound));
            return done(status, incumbent, lower, nodes, qp_solves);
        }
        nodes += 1;
        qp_solves += 1;
        let (bound, x, warm) =
            match relax.solve(model, squares, &bounds, parent_warm.as_deref(), false)? {
                Relaxed::Solved { bound, x, warm } => (bound, x, warm),
                Relaxed::Infeasible => continue,
                Relaxed::Failed => {
                    let lower = open_bound(&stack, Some(parent_bound));
                    return done(SolveStatus::Unknown, incumbent, lower, nodes, qp_solves);
                }
            };
        if let Some((best, _)) = &incumbent
            && bound >= best - opts.gap * best.abs().max(1.0)
        {
            continue;
        }
        // Rounding heuristic. Interior-point relaxations sit at the centre of their optimal
        // face, so an integer column that does not change the objective comes back fractional
        // (`u = 23.7` leaves an on/off binary anywhere in [0.9, 1]). Rounding every integer
        // column and checking the rows that hold them is free; only when that breaks a row is
        // the QP re-solved with the integers fixed. The dense solver's points sit on their
        // face's boundary instead: a binary 5e-8 short of 1 (integral to the tolerance) there
        // buys `u = 21.2 - 1e-6` in a big-M row, which rounding accepts to `ROW_TOL` and the
        // measured history then reads as `u < 21.2`. So its integers are always fixed and
        // re-solved (a warm-started solve, cheap).
        let rounded = rounding.round(&bounds, &x);
        if !relax.is_dense() && rounding.feasible(model, &rounded, None) {
            offer(rounded, &mut incumbent);
        } else if let Some(status) = out_of_budget(qp_solves) {
            let lower = open_bound(&stack, Some(bound));
            return done(status, incumbent, lower, nodes, qp_solves);
        } else {
            qp_solves += 1;
            let fixed = rounding.fixed_at(&bounds, &x);
            match relax.solve(model, squares, &fixed, warm.as_deref(), true)? {
                Relaxed::Solved { x, .. } => offer(x, &mut incumbent),
                Relaxed::Infeasible => {}
                Relaxed::Failed => {
                    let lower = open_bound(&stack, Some(bound));
                    return done(SolveStatus::Unknown, incumbent, lower, nodes, qp_solves);
                }
            }
        }
        if let Some((best, _)) = &incumbent
            && bound >= best - opts.gap * best.abs().max(1.0)
        {
            continue;
        }
        let Some((k, v)) = rounding.branching_column(model, &x) else {
            // Integral, and its rounding (or polish) was offered above.
            continue;
        };
        let Some(&(lo, hi)) = bounds.get(k) else {
            continue;
        };
        let (mut down, mut up) = (bounds.clone(), bounds);
        if let Some(d) = down.get_mut(k) {
            *d = (lo, v.floor());
        }
        if let Some(u) = up.get_mut(k) {
            *u = (v.ceil(), hi);
        }
        // Depth first, nearer child first (pushed last).
        if v - v.floor() < 0.5 {
            stack.push((up, bound, warm.clone()));
            stack.push((down, bound, warm));
        } else {
            stack.push((down, bound, warm.clone()));
            stack.push((up, bound, warm));
        }
    }
    let (status, lower) = match &incumbent {
        Some((best, _)) => (SolveStatus::Optimal, Some(*best)),
        None => (SolveStatus::Infeasible, None),
    };
    done(status, incumbent, lower, nodes, qp_solves)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::milp::{Origin, VarId};

    fn var(m: &mut MilpModel, name: &str, kind: VarKind, lo: f64, hi: f64) -> VarId {
        m.add_var(name, kind, lo, hi, Origin::default())
    }

    /// `min (x - 2.6)^2` over `x = 3 b + y`, `b` binary, `y` in `[0, 0.5]`: the relaxation
    /// puts `b` at 0.7; the optimum is `b = 1, y = 0`, objective 0.16.
    #[test]
    fn branches_to_the_integer_optimum() {
        let mut m = MilpModel::new();
        let x = var(&mut m, "x", VarKind::Continuous, -10.0, 10.0);
        let b = var(&mut m, "b", VarKind::Binary, 0.0, 1.0);
        let y = var(&mut m, "y", VarKind::Continuous, 0.0, 0.5);
        let mut row = LinExpr::term(x, 1.0);
        row.add_term(b, -3.0);
        row.add_term(y, -1.0);
        m.add_row("link", 0.0, row, 0.0, Origin::default());
        let mut e = LinExpr::term(x, 1.0);
        e.add_constant(-2.6);
        let squares = [Square {
            weight: 1.0,
            expr: e,
            name: String::new(),
            tangent: None,
        }];
        let sol = solve_miqp(&m, &squares, &MiqpOptions::default()).unwrap();
        assert_eq!(sol.status, SolveStatus::Optimal);
        let v = sol.values.unwrap();
        assert!((v[b.index()] - 1.0).abs() < 1e-9, "{v:?}");
        assert!((sol.objective.unwrap() - 0.16).abs() < 1e-6);
        assert!(sol.nodes >= 2, "the root relaxation is fractional");
    }

    #[test]
    fn non_finite_data_is_an_error_not_a_panic() {
        let mut m = MilpModel::new();
        let x = var(&mut m, "x", VarKind::Continuous, 0.0, 1.0);
        let squares = [Square {
            weight: 1.0,
            expr: LinExpr::term(x, f64::NAN),
            name: String::new(),
            tangent: None,
        }];
        let err = solve_miqp(&m, &squares, &MiqpOptions::default()).unwrap_err();
        assert!(matches!(err, BackendError::NonFinite { .. }), "{err:?}");
        let b = var(&mut m, "n", VarKind::Integer, 0.0, f64::INFINITY);
        m.add_row("r", 0.0, LinExpr::term(b, 1.0), 3.0, Origin::default());
        let err = solve_miqp(&m, &[], &MiqpOptions::default()).unwrap_err();
        assert!(matches!(err, BackendError::QpSetup { .. }), "{err:?}");
    }

    #[test]
    fn infeasible_when_every_leaf_is() {
        // b binary, b in [0.2, 0.8] through a row: the relaxation is feasible, no leaf is.
        let mut m = MilpModel::new();
        let b = var(&mut m, "b", VarKind::Binary, 0.0, 1.0);
        m.add_row("mid", 0.2, LinExpr::term(b, 1.0), 0.8, Origin::default());
        let squares = [Square {
            weight: 1.0,
            expr: LinExpr::term(b, 1.0),
            name: String::new(),
            tangent: None,
        }];
        let sol = solve_miqp(&m, &squares, &MiqpOptions::default()).unwrap();
        assert_eq!(sol.status, SolveStatus::Infeasible);
        assert_eq!(sol.nodes, 3);
    }

    /// The clock and the relaxation budget stop the search with their own statuses.
    #[test]
    fn a_time_limit_is_a_time_limit() {
        let mut m = MilpModel::new();
        let x = var(&mut m, "x", VarKind::Continuous, -10.0, 10.0);
        let b = var(&mut m, "b", VarKind::Binary, 0.0, 1.0);
        let mut row = LinExpr::term(x, 1.0);
        row.add_term(b, -3.0);
        m.add_row("link", 0.0, row, 0.0, Origin::default());
        let mut e = LinExpr::term(x, 1.0);
        e.add_constant(-2.6);
        let squares = [Square {
            weight: 1.0,
            expr: e,
            name: String::new(),
            tangent: None,
        }];
        // A limit of no time at all has passed before the root node.
        let clock = MiqpOptions {
            time_limit_s: Some(0.0),
            ..MiqpOptions::default()
        };
        let sol = solve_miqp(&m, &squares, &clock).unwrap();
        assert_eq!(sol.status, SolveStatus::TimeLimit);
        let budget = MiqpOptions {
            max_relaxations: Some(0),
            ..MiqpOptions::default()
        };
        let sol = solve_miqp(&m, &squares, &budget).unwrap();
        assert_eq!(sol.status, SolveStatus::IterationLimit);
    }
}
