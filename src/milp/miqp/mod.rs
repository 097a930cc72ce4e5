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

mod relax;
mod round;
#[cfg(test)]
mod tests;

use std::rc::Rc;
use std::time::Instant;

use super::active_set::WarmStart;
use super::error::BackendError;
use super::model::{LinExpr, MilpModel, Sense};
use super::solver::SolveStatus;
use relax::{Relaxed, Relaxer};
pub use round::ROW_TOL;
use round::Rounding;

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
    /// A dense dual active-set method for steps small enough to solve densely, each node
    /// warm-started from its parent's working set; Clarabel for larger steps, LP relaxations,
    /// and any node the dense solver gives up on.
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
    pub name: SquareName,
    /// Where the HiGHS path puts one more tangent besides the seeds: where the caller expects
    /// `expr` to end up (the previous plan's value), if anywhere.
    pub tangent: Option<f64>,
}

/// The name of a [`Square`]: a tag and, after it, the square's number (`y3`), written out
/// only where the HiGHS path names its rows. A step names every one of its squares and
/// solves most steps without those rows; formatting the names took a third of the step's
/// own work around DAQP on the two-zone day (docs/benchmarks.md, "Ninth slice").
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct SquareName {
    /// The tag (`y`, `u`, `du` in a step's cost), or the whole name.
    pub tag: std::borrow::Cow<'static, str>,
    /// The number after the tag, if any.
    pub number: Option<usize>,
}

impl std::fmt::Display for SquareName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.tag)?;
        match self.number {
            Some(n) => write!(f, "{n}"),
            None => Ok(()),
        }
    }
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

/// Bounds of the integer columns at a node, in the relaxer's integer-column order.
type NodeBounds = Vec<(f64, f64)>;

/// An open node: its bounds, its parent's relaxation bound, its parent's working set.
type Node = (NodeBounds, f64, Option<Rc<WarmStart>>);

/// The true objective of `x`: linear part plus squares.
fn objective_of(model: &MilpModel, squares: &[Square], x: &[f64]) -> Option<f64> {
    let linear = model.objective().eval(x)?;
    squares.iter().try_fold(linear, |acc, s| {
        s.expr.eval(x).map(|e| acc + s.weight * e * e)
    })
}

/// Refuses a square with a coefficient or constant that is not finite, as
/// [`super::solver::validate`] refuses such a model.
pub(crate) fn validate_squares(squares: &[Square]) -> Result<(), BackendError> {
    for s in squares {
        if s.expr.terms().any(|(_, c)| !c.is_finite()) || !s.expr.constant_term().is_finite() {
            return Err(BackendError::non_finite("a square", "coefficient"));
        }
    }
    Ok(())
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
    validate_squares(squares)?;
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
        // A node whose integer columns are all fixed (every node of a step without binaries)
        // is its own rounding: below, the dense solver would solve it a second time with the
        // integers fixed, the same problem, only to polish the point. So it is solved with the
        // polish and offered as it is when the polish took; a polish that did not (a proximal
        // point from a parent's start, not yet on its optimal face) goes the second way,
        // which re-solves from this node's own working set.
        let leaf = relax.is_dense() && bounds.iter().all(|&(lo, hi)| lo == hi);
        let (bound, x, warm, polished) =
            match relax.solve(model, squares, &bounds, parent_warm.as_deref(), leaf)? {
                Relaxed::Solved {
                    bound,
                    x,
                    warm,
                    polished,
                } => (bound, x, warm, polished),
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
        if leaf && polished {
            offer(x, &mut incumbent);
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
