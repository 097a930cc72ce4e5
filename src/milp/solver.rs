//! The one solve boundary of the MILP pass: a [`MilpModel`] plus a sum of squares, a
//! [`Backend`] and a [`Budget`] → [`solve_with`] → an [`Outcome`]. Also what every backend
//! reports ([`SolveStatus`], [`MilpSolution`]) and the model check they share ([`validate`]).
//!
//! The policy lives here and nowhere else: branch and bound over Clarabel relaxations
//! ([`super::miqp`]) when that is the [`Method`], HiGHS ([`super::highs`]) when it is or when
//! the search gives up, and on HiGHS the squares by Kelley's outer approximation
//! ([`super::kelley`]). The budget (a deadline in relaxations or seconds) caps all of them.

use std::time::Instant;

use super::daqp::DaqpWorkspace;
use super::error::BackendError;
use super::highs::SolveOptions;
use super::kelley;
use super::miqp::{MiqpOptions, Square, solve_miqp};
use super::model::{LinExpr, MilpModel, VarId};

/// How a solve ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SolveStatus {
    /// Proven optimal (within the MIP gap).
    Optimal,
    /// Proven infeasible.
    Infeasible,
    /// Proven unbounded.
    Unbounded,
    /// Infeasible or unbounded; HiGHS did not decide which.
    InfeasibleOrUnbounded,
    /// Stopped at the time limit.
    TimeLimit,
    /// Stopped at an iteration limit.
    IterationLimit,
    /// Stopped at a solution-count limit.
    SolutionLimit,
    /// Stopped by an objective bound or target.
    ObjectiveLimit,
    /// Interrupted by the user or ran out of memory.
    Interrupted,
    /// Finished without a definite status.
    Unknown,
}

impl SolveStatus {
    /// Whether the solver stopped at a limit rather than with a proof.
    pub fn is_limit(self) -> bool {
        matches!(
            self,
            SolveStatus::TimeLimit
                | SolveStatus::IterationLimit
                | SolveStatus::SolutionLimit
                | SolveStatus::ObjectiveLimit
                | SolveStatus::Interrupted
        )
    }
}

impl std::fmt::Display for SolveStatus {
    /// Lowercase words for messages (`time limit`, `infeasible or unbounded`).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            SolveStatus::Optimal => "optimal",
            SolveStatus::Infeasible => "infeasible",
            SolveStatus::Unbounded => "unbounded",
            SolveStatus::InfeasibleOrUnbounded => "infeasible or unbounded",
            SolveStatus::TimeLimit => "time limit",
            SolveStatus::IterationLimit => "iteration limit",
            SolveStatus::SolutionLimit => "solution limit",
            SolveStatus::ObjectiveLimit => "objective limit",
            SolveStatus::Interrupted => "interrupted",
            SolveStatus::Unknown => "unknown",
        })
    }
}

/// The outcome of a solve.
#[derive(Clone, Debug, PartialEq)]
pub struct MilpSolution {
    /// How the solve ended.
    pub status: SolveStatus,
    /// Objective value (constant included) of the primal solution, if there is one.
    pub objective: Option<f64>,
    /// Column values indexed by [`VarId`], if a feasible primal solution exists (also after a
    /// limit, when HiGHS has an incumbent).
    pub values: Option<Vec<f64>>,
    /// Relative MIP gap reported by HiGHS (for MIPs with an incumbent).
    pub mip_gap: Option<f64>,
}

impl MilpSolution {
    /// The value of a column in the primal solution.
    pub fn value(&self, var: VarId) -> Option<f64> {
        self.values.as_ref()?.get(var.index()).copied()
    }

    /// The value of an expression in the primal solution.
    pub fn eval(&self, expr: &LinExpr) -> Option<f64> {
        expr.eval(self.values.as_ref()?)
    }

    /// Whether the solve proved optimality.
    pub fn is_optimal(&self) -> bool {
        self.status == SolveStatus::Optimal
    }
}

/// A MILP solver behind one boundary (HiGHS here; tests may substitute another).
pub trait MilpSolver {
    /// Solves the current state of `model`.
    fn solve(&self, model: &MilpModel, opts: &SolveOptions) -> Result<MilpSolution, BackendError>;
}

fn check_finite(name: &str, what: &'static str, value: f64) -> Result<(), BackendError> {
    if value.is_nan() {
        Err(BackendError::non_finite(name, what))
    } else {
        Ok(())
    }
}

/// Checks the model for NaN data and for rows/bounds HiGHS (or Clarabel) would reject.
pub(crate) fn validate(model: &MilpModel) -> Result<(), BackendError> {
    for v in model.vars() {
        check_finite(&v.name, "bound", v.lo)?;
        check_finite(&v.name, "bound", v.hi)?;
    }
    for r in model.rows() {
        check_finite(&r.name, "bound", r.lo)?;
        check_finite(&r.name, "bound", r.hi)?;
        for (_, c) in r.expr.terms() {
            if !c.is_finite() {
                return Err(BackendError::non_finite(&r.name, "coefficient"));
            }
        }
    }
    for (_, c) in model.objective().terms() {
        if !c.is_finite() {
            return Err(BackendError::non_finite("objective", "coefficient"));
        }
    }
    Ok(())
}

/// What is left of a deadline; the default is none.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Budget {
    /// Relaxation solves left (a deterministic budget).
    pub relaxations: Option<usize>,
    /// The wall-clock deadline.
    pub until: Option<Instant>,
}

impl Budget {
    /// Whether there is a deadline at all.
    pub fn is_set(&self) -> bool {
        self.relaxations.is_some() || self.until.is_some()
    }

    /// Seconds left before the wall-clock deadline (0 once past it).
    pub fn seconds_left(&self) -> Option<f64> {
        self.until
            .map(|t| t.saturating_duration_since(Instant::now()).as_secs_f64())
    }

    /// Whether nothing is left.
    pub fn exhausted(&self) -> bool {
        self.relaxations == Some(0) || self.seconds_left().is_some_and(|s| s <= 0.0)
    }

    /// The budget after `solves` more solver calls.
    pub fn after(self, solves: usize) -> Budget {
        Budget {
            relaxations: self.relaxations.map(|r| r.saturating_sub(solves)),
            until: self.until,
        }
    }

    /// The HiGHS options `highs` within the budget: its time limit capped by the time left;
    /// `None` when HiGHS may not run (a relaxation budget, or no time left).
    pub fn highs_options(&self, highs: &SolveOptions) -> Option<SolveOptions> {
        if self.relaxations.is_some() {
            return None;
        }
        match self.seconds_left() {
            None => Some(highs.clone()),
            Some(left) if left > 0.0 => Some(SolveOptions {
                time_limit_s: Some(highs.time_limit_s.map_or(left, |t| t.min(left))),
                ..highs.clone()
            }),
            Some(_) => None,
        }
    }

    /// The limit that stops HiGHS from running under this budget: a relaxation budget counts
    /// solves (an iteration limit), a wall-clock one time.
    pub(crate) fn limit(&self) -> SolveStatus {
        if self.relaxations.is_some() {
            SolveStatus::IterationLimit
        } else {
            SolveStatus::TimeLimit
        }
    }
}

/// Which solver [`solve_with`] tries first.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Method {
    /// Branch and bound over Clarabel QP relaxations ([`solve_miqp`]); HiGHS decides when
    /// the search gives up.
    #[default]
    BranchAndBound,
    /// HiGHS alone (the squares by outer approximation).
    Highs,
    /// DAQP's branch and bound ([`super::daqp`]) for a model with squares (the exact
    /// quadratic cost), [`Method::BranchAndBound`] for the rest and whenever DAQP does not
    /// decide (see [`solve_with`]).
    Daqp,
}

/// How [`solve_with`] solves a model.
#[derive(Clone, Debug, PartialEq)]
pub struct Backend {
    /// What is tried first.
    pub method: Method,
    /// HiGHS's options (the HiGHS method, the fallback, every round of Kelley's loop).
    pub highs: SolveOptions,
    /// Relative tolerance of the objective: branch and bound's pruning gap and the test that
    /// ends Kelley's loop.
    pub tolerance: f64,
    /// The relative MIP gap the caller accepts: branch and bound prunes at the larger of it
    /// and [`Backend::tolerance`], as HiGHS stops at it (`highs.mip_rel_gap`). A gap below
    /// the tolerance changes nothing; a larger one (`1e-2`) ends a search on a flat cost early.
    pub mip_gap: f64,
    /// Branch and bound gives up after this many nodes (HiGHS then decides, as after any other
    /// limit of the search).
    pub max_nodes: usize,
    /// What solves branch and bound's QP relaxations.
    pub relaxations: super::miqp::QpSolver,
    /// Which fractional column a node branches on.
    pub branching: super::miqp::Branching,
    /// Integer column values for branch and bound to try first (a full column vector).
    pub start: Option<Vec<f64>>,
    /// Whether the incumbent branch and bound holds when a set budget stops it is the answer
    /// (with its gap); otherwise HiGHS decides, as after any other limit.
    pub keep_incumbent: bool,
    /// Cut rounds of Kelley's loop before it returns its last plan as
    /// [`Outcome::NotConverged`] ([`super::kelley::MAX_ROUNDS`] by default).
    pub max_cut_rounds: usize,
}

/// The incumbent a budget stopped branch and bound with.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Incumbent {
    /// Relative gap `(J - bound) / max(1, |J|)` (infinite without a bound).
    pub gap: f64,
    /// The limit that stopped the search (time or relaxations).
    pub status: SolveStatus,
}

/// How [`solve_with`] ended; every variant counts the solver calls made (QP relaxations of
/// branch and bound, HiGHS MILP solves).
#[derive(Clone, Debug, PartialEq)]
pub enum Outcome {
    /// Column values: optimal to the tolerance, or an incumbent the budget stopped at.
    Solved {
        /// Column values, indexed by [`VarId`].
        values: Vec<f64>,
        /// `None` when optimal to the tolerance.
        incumbent: Option<Incumbent>,
        /// Solver calls.
        solves: usize,
    },
    /// Proven infeasible.
    Infeasible {
        /// Solver calls.
        solves: usize,
    },
    /// Stopped at a limit without a usable solution (`Unknown` when HiGHS claimed optimality
    /// without a solution).
    Limit {
        /// Which limit.
        status: SolveStatus,
        /// Solver calls.
        solves: usize,
    },
    /// HiGHS ended with a status that is neither a proof nor a limit (unbounded, unknown).
    Stopped {
        /// The status.
        status: SolveStatus,
        /// Solver calls.
        solves: usize,
    },
    /// Kelley's loop ran out of rounds. Its last MILP's solution meets every row of the
    /// model (only its cost is uncertain): an incumbent whose true objective is within `gap`
    /// of a proven lower bound.
    NotConverged {
        /// Rounds run.
        rounds: usize,
        /// The relative gap `(J_true - lower bound) / max(1, |J_true|)` of the last round.
        gap: f64,
        /// Column values of the last round's solution.
        values: Vec<f64>,
        /// Solver calls.
        solves: usize,
    },
}

impl Outcome {
    /// The outcome with `solves` solver calls.
    fn with_solves(mut self, n: usize) -> Outcome {
        match &mut self {
            Outcome::Solved { solves, .. }
            | Outcome::Infeasible { solves }
            | Outcome::Limit { solves, .. }
            | Outcome::Stopped { solves, .. }
            | Outcome::NotConverged { solves, .. } => *solves = n,
        }
        self
    }

    /// Solver calls made.
    pub fn solves(&self) -> usize {
        match self {
            Outcome::Solved { solves, .. }
            | Outcome::Infeasible { solves }
            | Outcome::Limit { solves, .. }
            | Outcome::Stopped { solves, .. }
            | Outcome::NotConverged { solves, .. } => *solves,
        }
    }
}

/// Minimises the objective of `model` plus `squares` by `backend` within `budget`: branch and
/// bound first when that is the method, and HiGHS when it is, or when the search gives up (a
/// node or time limit, a relaxation Clarabel cannot solve) and the budget lets HiGHS run. On
/// HiGHS the squares get epigraph columns and tangent cuts in `model` (Kelley's cutting
/// planes until the objective is within the tolerance), which is why `model` is mutable.
///
/// With [`Method::Daqp`], DAQP's branch and bound runs first on a model with squares, and
/// decides the step when it finds an optimum ([`super::daqp::DaqpExit::status`]), or, when
/// the wall-clock budget ran out during its search, when it holds an integer-feasible point
/// (an incumbent without a bound: gap infinite). Everything else goes on to
/// [`Method::BranchAndBound`]'s path as if DAQP had not run: no squares (the l1 cost, the
/// softened phase 1), a problem DAQP declines ([`super::daqp::solve`]), an infeasibility
/// (confirmed by the crate's own search, whose certificates the softening relies on), any
/// other exit; and every step under a relaxation budget or a node limit other than the
/// default, which DAQP's search cannot count (it stops only at its clock).
pub fn solve_with(
    model: &mut MilpModel,
    squares: &[Square],
    backend: &Backend,
    budget: &Budget,
) -> Result<Outcome, BackendError> {
    solve_in(
        model,
        squares,
        backend,
        budget,
        &mut DaqpWorkspace::default(),
    )
}

/// [`solve_with`] keeping DAQP's buffers and setup in `daqp` from the previous call (a
/// receding-horizon step's problem often has the previous step's matrices;
/// [`super::daqp::solve_in`]). The answer is [`solve_with`]'s.
pub fn solve_in(
    model: &mut MilpModel,
    squares: &[Square],
    backend: &Backend,
    budget: &Budget,
    daqp: &mut DaqpWorkspace,
) -> Result<Outcome, BackendError> {
    let (decided, daqp_solves) = daqp_search(model, squares, backend, budget, daqp)?;
    if let Some(outcome) = decided {
        return Ok(outcome);
    }
    let budget = &budget.after(daqp_solves);
    let (decided, solves) = branch_and_bound(model, squares, backend, budget)?;
    let solves = solves + daqp_solves;
    if let Some(outcome) = decided {
        return Ok(outcome.with_solves(solves));
    }
    if budget.highs_options(&backend.highs).is_none() {
        return Ok(Outcome::Limit {
            status: budget.limit(),
            solves,
        });
    }
    // Kelley's loop is exact on the objective the model had before its epigraph columns.
    let linear = model.objective().clone();
    let epigraphs = kelley::add_epigraphs(model, squares);
    let problem = kelley::Problem {
        squares,
        epigraphs: &epigraphs,
        linear: &linear,
        tolerance: backend.tolerance,
        max_rounds: backend.max_cut_rounds,
    };
    kelley::outer_approximation(model, &problem, &backend.highs, budget, solves)
}

/// Runs branch and bound on `model` plus `squares` when that is the method: what it decided
/// (optimal, infeasible, or the incumbent a set budget stopped it at when the backend keeps
/// it), `None` when it did not run or gave up so that HiGHS decides; and the QP/LP
/// relaxations it solved. The outcome is [`solve_with`]'s own, so that a decided search is
/// returned as it is.
fn branch_and_bound(
    model: &MilpModel,
    squares: &[Square],
    backend: &Backend,
    budget: &Budget,
) -> Result<(Option<Outcome>, usize), BackendError> {
    if backend.method == Method::Highs {
        return Ok((None, 0));
    }
    let time_limit_s = time_limit(backend, budget);
    let opts = MiqpOptions {
        gap: backend.tolerance.max(backend.mip_gap),
        max_nodes: backend.max_nodes,
        relaxations: backend.relaxations,
        branching: backend.branching,
        time_limit_s,
        max_relaxations: budget.relaxations,
        start: backend.start.clone(),
    };
    let sol = solve_miqp(model, squares, &opts)?;
    let solves = sol.qp_solves;
    let decided = match (sol.status, sol.values) {
        (SolveStatus::Optimal, Some(values)) => Some(Outcome::Solved {
            values,
            incumbent: None,
            solves,
        }),
        (SolveStatus::Infeasible, _) => Some(Outcome::Infeasible { solves }),
        // Without a deadline a limit hands the problem to HiGHS, which finishes it; with one,
        // the incumbent is the answer (unless the caller wants HiGHS to decide even then).
        (status, Some(values)) if budget.is_set() && backend.keep_incumbent => {
            let gap = match (sol.objective, sol.lower_bound) {
                (Some(j), Some(lb)) => (j - lb.min(j)) / j.abs().max(1.0),
                _ => f64::INFINITY,
            };
            Some(Outcome::Solved {
                values,
                incumbent: Some(Incumbent { gap, status }),
                solves,
            })
        }
        _ => None,
    };
    Ok((decided, solves))
}

/// The wall-clock limit of a search: HiGHS's per-solve limit capped by the budget's time left.
fn time_limit(backend: &Backend, budget: &Budget) -> Option<f64> {
    match (backend.highs.time_limit_s, budget.seconds_left()) {
        (Some(a), Some(b)) => Some(a.min(b)),
        (a, b) => a.or(b),
    }
}

/// Runs DAQP's branch and bound when the method is [`Method::Daqp`] and the step is DAQP's
/// (see [`solve_with`]): what it decided, and the nodes it explored (its relaxations).
fn daqp_search(
    model: &MilpModel,
    squares: &[Square],
    backend: &Backend,
    budget: &Budget,
    daqp: &mut DaqpWorkspace,
) -> Result<(Option<Outcome>, usize), BackendError> {
    if backend.method != Method::Daqp
        || squares.is_empty()
        || budget.relaxations.is_some()
        || backend.max_nodes != super::miqp::DEFAULT_MAX_NODES
    {
        return Ok((None, 0));
    }
    let opts = super::daqp::DaqpOptions {
        gap: backend.tolerance.max(backend.mip_gap),
        time_limit_s: time_limit(backend, budget),
    };
    let Some(sol) = super::daqp::solve_in(daqp, model, squares, &opts)? else {
        return Ok((None, 0));
    };
    let solves = sol.nodes.max(1);
    let decided = match (sol.exit, sol.values) {
        (exit, Some(values)) if exit.status() == SolveStatus::Optimal => Some(Outcome::Solved {
            values,
            incumbent: None,
            solves,
        }),
        (super::daqp::DaqpExit::Feasible, Some(values))
            // DAQP also ends so when it cycles: only a deadline that has passed makes its
            // unproven point the answer.
            if budget.until.is_some() && budget.exhausted() && backend.keep_incumbent =>
        {
            Some(Outcome::Solved {
                values,
                incumbent: Some(Incumbent {
                    gap: f64::INFINITY,
                    status: SolveStatus::TimeLimit,
                }),
                solves,
            })
        }
        _ => None,
    };
    Ok((decided, solves))
}

/// Interval bounds of an affine expression from its columns' bounds.
pub(crate) fn expr_bounds(model: &MilpModel, e: &LinExpr) -> (f64, f64) {
    e.terms().fold(
        (e.constant_term(), e.constant_term()),
        |(lo, hi), (v, c)| match model.var(v) {
            Some(var) => {
                let (a, b) = (c * var.lo, c * var.hi);
                (lo + a.min(b), hi + a.max(b))
            }
            None => (f64::NEG_INFINITY, f64::INFINITY),
        },
    )
}

/// An epigraph column `0 <= t <= top` named `name`, weighted `weight` into the objective.
pub(crate) fn epigraph_column(model: &mut MilpModel, name: String, weight: f64, top: f64) -> VarId {
    let epi = model.add_var(
        name,
        super::model::VarKind::Continuous,
        0.0,
        if top.is_finite() { top } else { f64::INFINITY },
        super::model::Origin::default(),
    );
    model.add_objective_term(epi, weight);
    epi
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::milp::{Origin, SquareName, VarId, VarKind};

    /// `min (x - 2.6)^2` over `x = 3 b + y`, `b` binary, `y` in `[0, 0.5]`: the root
    /// relaxation (bound 0) is fractional, rounding it gives the optimum 0.16 (`b = 1, y =
    /// 0`). Also the variables `[x, b, y]`.
    pub(crate) fn flat_gap_problem() -> (MilpModel, Vec<Square>, [VarId; 3]) {
        let mut m = MilpModel::new();
        let x = m.add_var("x", VarKind::Continuous, -10.0, 10.0, Origin::default());
        let b = m.add_var("b", VarKind::Binary, 0.0, 1.0, Origin::default());
        let y = m.add_var("y", VarKind::Continuous, 0.0, 0.5, Origin::default());
        let mut row = LinExpr::term(x, 1.0);
        row.add_term(b, -3.0);
        row.add_term(y, -1.0);
        m.add_row("link", 0.0, row, 0.0, Origin::default());
        let mut e = LinExpr::term(x, 1.0);
        e.add_constant(-2.6);
        let squares = vec![Square {
            weight: 1.0,
            expr: e,
            name: SquareName::default(),
            tangent: None,
        }];
        (m, squares, [x, b, y])
    }

    fn backend(mip_gap: f64, relaxations: super::super::miqp::QpSolver) -> Backend {
        Backend {
            method: Method::BranchAndBound,
            highs: SolveOptions::default(),
            tolerance: 1e-6,
            mip_gap,
            max_nodes: super::super::miqp::DEFAULT_MAX_NODES,
            relaxations,
            branching: super::super::miqp::Branching::default(),
            start: None,
            keep_incumbent: true,
            max_cut_rounds: super::super::kelley::MAX_ROUNDS,
        }
    }

    /// A MIP gap larger than the incumbent's distance to the root bound ends the search at
    /// the root (one node, and its rounding); the default gap explores the children. Both
    /// relaxation solvers.
    #[test]
    fn branch_and_bound_honours_the_mip_gap() {
        use super::super::miqp::QpSolver;
        for relaxations in [QpSolver::Clarabel, QpSolver::DualActiveSet] {
            let (mut m, squares, _) = flat_gap_problem();
            let tight = solve_with(
                &mut m,
                &squares,
                &backend(0.0, relaxations),
                &Budget::default(),
            )
            .unwrap();
            let (mut m, squares, _) = flat_gap_problem();
            let loose = solve_with(
                &mut m,
                &squares,
                &backend(0.5, relaxations),
                &Budget::default(),
            )
            .unwrap();
            assert!(
                loose.solves() < tight.solves(),
                "{relaxations:?}: gap 0.5 took {} solves, gap 0 {}",
                loose.solves(),
                tight.solves()
            );
            assert!(matches!(loose, Outcome::Solved { .. }), "{loose:?}");
        }
    }
}
