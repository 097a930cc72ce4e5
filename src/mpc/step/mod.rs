//! One receding-horizon step: the step's problem (the encoded spec, a [`MilpModel`]) + the
//! cost → its solution, a [`StepSolution`].
//!
//! [`add_cost`] adds the paper's J (exact: a list of squares, for branch and bound as they are
//! or for Kelley's tangent cuts, [`crate::milp::kelley`]) or its l1 form (epigraph rows);
//! [`solve_plan`] hands the model and the squares to [`milp::solve_in`]. Infeasibility is a
//! solution ([`StepSolution::Infeasible`]), not an error; errors are solver failures.

use rustc_hash::FxHashMap;

use crate::milp::{
    self, Backend, Budget, LinExpr, MilpModel, Origin, Outcome, SolveStatus, Square, SquareName,
    VarId, VarKind,
};

use super::cost::CostSpec;
use super::error::MpcError;
use super::settings::CostKind;

/// Which pool a square term draws its tangents from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub(crate) enum TermKind {
    /// `Q (y_{i+1} - ref)^2` of cost entry `.0`.
    Output(usize),
    /// `R u_i^2` of cost entry `.0`.
    Input(usize),
    /// `S (u_i - u_{i-1})^2` of rate entry `.0`.
    Rate(usize),
}

/// One weighted term `w f(e)` of the cost, with `f` the square (exact) or the absolute
/// value (l1).
#[derive(Clone, Debug)]
pub(crate) struct CostTerm {
    kind: TermKind,
    /// The absolute sample the term is about (`k + i + 1` for outputs, `k + i` for inputs).
    sample: u32,
    weight: f64,
    expr: LinExpr,
}

/// The cost of a step as added to its model.
#[derive(Clone, Debug)]
pub(crate) struct Cost {
    kind: CostKind,
    terms: Vec<CostTerm>,
}

/// Tangent points carried from step to step: the last plan's value of every cost term, by
/// term and absolute sample. The next step's optimum is usually close to the shifted plan, so
/// a tangent there makes the first round nearly exact.
#[derive(Clone, Debug, Default)]
pub(crate) struct WarmPoints {
    /// By term and absolute sample, in increasing order (a step's cost has a few dozen terms:
    /// a sorted vector searched by bisection, filled without an allocation a step).
    points: Vec<((TermKind, u32), f64)>,
    /// The last plan's integer columns with their names, in the model's column order (the
    /// strings keep their allocations from step to step). Names hold the node and the
    /// absolute sample (`b.n7.t3`), so the same literal of the next step's model has the same
    /// name: the shifted plan's binaries, the warm start of branch and bound
    /// ([`super::settings::SolverSettings::warm_start`]).
    integers: Vec<(String, f64)>,
    /// DAQP's dense form and setup from the last step ([`milp::DaqpWorkspace`]): a step
    /// whose `H` and rows are the last one's updates only `f` and the bounds.
    daqp: milp::DaqpWorkspace,
}

impl WarmPoints {
    /// A lookup of the points for terms taken in increasing order of term and sample, as a
    /// step's cost lists them ([`PointWalk::point`]).
    fn walk(&self) -> PointWalk<'_> {
        PointWalk {
            points: &self.points,
            end: 0,
            last: None,
        }
    }

    /// Records the plan `values` of `model`: each cost term's value (the next step's tangent
    /// points) and the integer columns (its warm start). Returns the plan's true cost
    /// (the sum of each term's [`Cost::weighted`] value; NaN when `values` misses a column)
    /// from the same evaluations: a term's expression is a dot product over the horizon's
    /// inputs, each evaluated once a step instead of twice.
    fn record(&mut self, cost: &Cost, model: &MilpModel, values: &[f64]) -> f64 {
        self.points.clear();
        let mut total = 0.0;
        for t in &cost.terms {
            let e = t.expr.eval(values);
            total += cost.weighted(t, e.unwrap_or(f64::NAN));
            if let Some(e) = e {
                self.points.push(((t.kind, t.sample), e));
            }
        }
        // The terms come ordered by kind and sample already (`add_cost`), which the stable
        // sort keeps at linear cost; of two terms of one key, the later one's value counts.
        self.points.sort_by_key(|&(key, _)| key);
        self.points.dedup_by(|later, kept| {
            let same = later.0 == kept.0;
            if same {
                kept.1 = later.1;
            }
            same
        });
        let integers = model
            .vars()
            .iter()
            .zip(values)
            .filter(|(v, _)| v.kind != VarKind::Continuous);
        let mut kept = 0;
        for (v, x) in integers {
            match self.integers.get_mut(kept) {
                Some((name, value)) => {
                    name.clone_from(&v.name);
                    *value = x.round();
                }
                None => self.integers.push((v.name.clone(), x.round())),
            }
            kept += 1;
        }
        self.integers.truncate(kept);
        total
    }

    /// A start for branch and bound on `model` ([`Backend::start`]): the last plan's value of
    /// every integer column of the same name (a literal new to this step, at the end of the
    /// horizon, starts at 0). `None` before the first plan.
    pub(crate) fn start(&self, model: &MilpModel) -> Option<Vec<f64>> {
        if self.integers.is_empty() {
            return None;
        }
        let last: FxHashMap<&str, f64> = self
            .integers
            .iter()
            .map(|(name, x)| (name.as_str(), *x))
            .collect();
        Some(
            model
                .vars()
                .iter()
                .map(|v| {
                    if v.kind == VarKind::Continuous {
                        0.0
                    } else {
                        last.get(v.name.as_str()).copied().unwrap_or(0.0)
                    }
                })
                .collect(),
        )
    }
}

/// The points of [`WarmPoints`] looked up in key order: each lookup goes on from where the
/// last one stopped, so a step's few dozen terms cost one pass over the points instead of a
/// bisection each (a sixth of a warm two-zone step's own instructions were these lookups).
struct PointWalk<'a> {
    points: &'a [((TermKind, u32), f64)],
    /// The points before `end` have keys at most the last key looked up.
    end: usize,
    last: Option<(TermKind, u32)>,
}

impl PointWalk<'_> {
    /// The point for a term: its own sample's, else the latest earlier sample's of the same
    /// term (the newest sample of a horizon has no previous plan). A key below the last one
    /// is looked up by bisection, and the walk goes on from there.
    fn point(&mut self, kind: TermKind, sample: u32) -> Option<f64> {
        let key = (kind, sample);
        if self.last.is_some_and(|last| key < last) {
            self.end = self.points.partition_point(|&(k, _)| k <= key);
        } else {
            while self.points.get(self.end).is_some_and(|&(k, _)| k <= key) {
                self.end += 1;
            }
        }
        self.last = Some(key);
        self.points
            .get(..self.end)
            .and_then(<[_]>::last)
            .filter(|&&((k, _), _)| k == kind)
            .map(|&(_, v)| v)
    }
}

fn tag(kind: TermKind) -> &'static str {
    match kind {
        TermKind::Output(_) => "y",
        TermKind::Input(_) => "u",
        TermKind::Rate(_) => "du",
    }
}

/// The move `u_i - u_{i-1}` of planned input columns `cols` at each planned offset `i`: the
/// first against `previous` (the input applied at the sample before, a constant), none for
/// it when there is no previous input. Pairs of (offset, expression).
fn moves(cols: &[VarId], previous: Option<f64>) -> Vec<(usize, LinExpr)> {
    let first = previous
        .filter(|p| p.is_finite())
        .zip(cols.first())
        .map(|(p, &u)| {
            let mut e = LinExpr::term(u, 1.0);
            e.add_constant(-p);
            (0, e)
        });
    let rest = cols.windows(2).enumerate().filter_map(|(i, pair)| {
        let &[before, now] = pair else { return None };
        let mut e = LinExpr::term(now, 1.0);
        e.add_term(before, -1.0);
        Some((i + 1, e))
    });
    first.into_iter().chain(rest).collect()
}

/// The rate limits of `spec` on the input columns `inputs` (per input: offsets 0..),
/// `previous` holding each input's value at the sample before `k` (None at the first):
/// rows `-max <= u_i - u_{i-1} <= max`.
pub(crate) fn add_rate_limits(
    model: &mut MilpModel,
    spec: &CostSpec,
    inputs: &[Vec<VarId>],
    previous: &[Option<f64>],
    k: u32,
) {
    for &(index, max) in &spec.rate_limits {
        let Some(cols) = inputs.get(index) else {
            continue;
        };
        let before = previous.get(index).copied().flatten();
        for (offset, e) in moves(cols, before) {
            let sample = u64::from(k) + offset as u64;
            model.add_row(
                format!("rate.u{index}.t{sample}"),
                -max,
                e,
                max,
                Origin::default(),
            );
        }
    }
}

/// The cost of `spec` over the predicted signals `signals` (per predicted binding: the
/// expressions at offsets 1..=Np) and the input columns `inputs` (per input: offsets
/// 0..Np-1). The l1 form is added to `model` at once (epigraph columns and rows); the exact
/// form stays a list of squares until [`solve_plan`] decides how to solve it.
pub(crate) fn add_cost(
    model: &mut MilpModel,
    spec: &CostSpec,
    signals: &[(Option<LinExpr>, Vec<LinExpr>)],
    inputs: &[Vec<VarId>],
    previous: &[Option<f64>],
    k: u32,
) -> Cost {
    let kind = spec.kind;
    let horizon = inputs.first().map_or(0, Vec::len);
    let entries = spec.outputs.len() + spec.inputs.len() + spec.rates.len();
    let mut terms = Vec::with_capacity(entries * horizon);
    for (entry, &(index, q, reference)) in spec.outputs.iter().enumerate() {
        let Some((_, outputs)) = signals.get(index) else {
            continue;
        };
        for (y, sample) in outputs.iter().zip(k + 1..) {
            let mut expr = y.clone();
            expr.add_constant(-spec.reference_at(entry, sample, reference));
            terms.push(CostTerm {
                kind: TermKind::Output(entry),
                sample,
                weight: q,
                expr,
            });
        }
    }
    for (entry, &(index, r)) in spec.inputs.iter().enumerate() {
        let Some(cols) = inputs.get(index) else {
            continue;
        };
        for (&u, sample) in cols.iter().zip(k..) {
            terms.push(CostTerm {
                kind: TermKind::Input(entry),
                sample,
                weight: r,
                expr: LinExpr::term(u, 1.0),
            });
        }
    }
    for (entry, &(index, weight)) in spec.rates.iter().enumerate() {
        let Some(cols) = inputs.get(index) else {
            continue;
        };
        let before = previous.get(index).copied().flatten();
        for (offset, expr) in moves(cols, before) {
            terms.push(CostTerm {
                kind: TermKind::Rate(entry),
                sample: k + u32::try_from(offset).unwrap_or(u32::MAX),
                weight,
                expr,
            });
        }
    }
    terms.retain(|t| t.weight != 0.0);
    if kind == CostKind::L1 {
        for (i, term) in terms.iter().enumerate() {
            let (lo, hi) = milp::expr_bounds(model, &term.expr);
            let name = format!("cost.{}{i}", tag(term.kind));
            let epi = milp::epigraph_column(model, name, term.weight, lo.abs().max(hi.abs()));
            let t = tag(term.kind);
            let mut plus = LinExpr::term(epi, 1.0);
            plus.add_scaled(&term.expr, -1.0);
            model.add_ge(format!("cost.abs+.{t}{i}"), plus, 0.0, Origin::default());
            let mut minus = LinExpr::term(epi, 1.0);
            minus.add_scaled(&term.expr, 1.0);
            model.add_ge(format!("cost.abs-.{t}{i}"), minus, 0.0, Origin::default());
        }
    }
    Cost { kind, terms }
}

impl Cost {
    /// Term `t`'s share of the cost when its expression is `e`: `w e^2` or `w |e|`.
    fn weighted(&self, t: &CostTerm, e: f64) -> f64 {
        t.weight
            * match self.kind {
                CostKind::Exact => e * e,
                CostKind::L1 => e.abs(),
            }
    }

    /// The exact cost's terms as squares for [`milp::solve_with`], each with its expected
    /// point from `warm` (none for l1, which is in the model's rows and objective already).
    /// The terms' expressions move into the squares (a step's solve would otherwise clone
    /// and drop every one: a fifth of its conversion in a profile of the two-zone day);
    /// [`Cost::restore`] moves them back.
    pub(crate) fn take_squares(&mut self, warm: &WarmPoints) -> Vec<Square> {
        if self.kind != CostKind::Exact {
            return Vec::new();
        }
        let mut points = warm.walk();
        self.terms
            .iter_mut()
            .enumerate()
            .map(|(i, t)| Square {
                weight: t.weight,
                expr: std::mem::take(&mut t.expr),
                name: SquareName {
                    tag: tag(t.kind).into(),
                    number: Some(i),
                },
                tangent: points.point(t.kind, t.sample),
            })
            .collect()
    }

    /// Moves the expressions of [`Cost::take_squares`]' squares back into the terms.
    pub(crate) fn restore(&mut self, squares: Vec<Square>) {
        if self.kind != CostKind::Exact {
            return;
        }
        // INVARIANT: `squares` are `take_squares`' for these terms, one per term in order.
        for (t, s) in self.terms.iter_mut().zip(squares) {
            t.expr = s.expr;
        }
    }
}

/// A solved plan: the payload of [`StepSolution::Solved`], read through the handles of the
/// `StepProblem` it solves (`mpc/controller/step_problem.rs`).
#[derive(Clone, Debug)]
pub(crate) struct Plan {
    /// Column values.
    pub values: Vec<f64>,
    /// The true cost of the plan.
    pub cost: f64,
    /// Solver calls made: HiGHS MILP solves, plus QP relaxations of branch and bound.
    pub solves: usize,
    /// `None` when solved to the tolerance; the relative gap of branch and bound's incumbent
    /// when the step's deadline stopped the search, or of Kelley's last plan when its cut
    /// rounds ran out ([`Plan::unconverged`]).
    pub gap: Option<f64>,
    /// Kelley's loop ran out of cut rounds: the rounds run (the plan is its last round's).
    pub unconverged: Option<usize>,
    /// The step's problem in dense form, when [`solve_plan`] was asked to record it.
    pub problem: Option<std::sync::Arc<milp::dense_relax::DenseMiqp>>,
    /// Seconds spent recording `problem`: a copy for other solvers (`--emit-steps`), which
    /// the step's solve time leaves out so that it is the time of a step without it.
    pub record_s: f64,
}

/// The solution of a step's problem: how solving it ended. Every variant counts the solver
/// calls made.
#[derive(Clone, Debug)]
pub(crate) enum StepSolution {
    /// Solved (exact cost: within the tolerance).
    Solved(Plan),
    /// The MILP has no solution.
    Infeasible { solves: usize },
    /// The solver stopped at a limit without a usable solution: `status` says which (a time
    /// limit, or an iteration limit such as a relaxation budget).
    Limit { solves: usize, status: SolveStatus },
}

impl StepSolution {
    /// Solver calls made.
    pub(crate) fn solves(&self) -> usize {
        match self {
            StepSolution::Solved(p) => p.solves,
            StepSolution::Infeasible { solves } | StepSolution::Limit { solves, .. } => *solves,
        }
    }

    /// The solved plan, if there is one.
    pub(crate) fn plan(&self) -> Option<&Plan> {
        match self {
            StepSolution::Solved(p) => Some(p),
            StepSolution::Infeasible { .. } | StepSolution::Limit { .. } => None,
        }
    }
}

/// Solves `model` with its cost through [`milp::solve_with`] by `backend` within `budget`:
/// branch and bound over Clarabel relaxations (the exact cost's squares as they are), or
/// HiGHS (by the backend, and as the fallback when the search gives up), where the exact cost
/// is solved by outer approximation. With `record`, the plan keeps the problem in dense form
/// ([`Plan::problem`]). The solved plan's term values go into `warm` for the next step's
/// tangents; the backend's start (the warm start of branch and bound) is the caller's.
pub(crate) fn solve_plan(
    model: &mut MilpModel,
    mut cost: Cost,
    backend: &Backend,
    budget: &Budget,
    record: bool,
    warm: &mut WarmPoints,
    step: u32,
) -> Result<StepSolution, MpcError> {
    let squares = cost.take_squares(warm);
    // Before the solve: the HiGHS path adds epigraph columns and cuts to `model`.
    let recording = std::time::Instant::now();
    let problem = record
        .then(|| milp::dense_relax::export(model, &squares))
        .flatten()
        .map(std::sync::Arc::new);
    let record_s = if record {
        recording.elapsed().as_secs_f64()
    } else {
        0.0
    };
    let outcome = milp::solve_in(model, &squares, backend, budget, &mut warm.daqp);
    cost.restore(squares);
    let outcome = outcome.map_err(|source| MpcError::Solver { step, source })?;
    // A plan of the step: its values recorded for the next step's tangents.
    let solved = |values: Vec<f64>, solves: usize, gap: Option<f64>, unconverged| {
        let cost = warm.record(&cost, model, &values);
        StepSolution::Solved(Plan {
            cost,
            values,
            solves,
            gap,
            unconverged,
            problem,
            record_s,
        })
    };
    Ok(match outcome {
        Outcome::Solved {
            values,
            incumbent,
            solves,
        } => solved(values, solves, incumbent.map(|i| i.gap), None),
        Outcome::Infeasible { solves } => StepSolution::Infeasible { solves },
        Outcome::Limit { status, solves } => StepSolution::Limit { solves, status },
        Outcome::Stopped { status, .. } => return Err(MpcError::SolverStatus { step, status }),
        // The last round's plan meets every row of the step's MILP; only its cost is within
        // `gap` of the optimum instead of the tolerance: an incumbent, not an error.
        Outcome::NotConverged {
            rounds,
            gap,
            values,
            solves,
        } => solved(values, solves, Some(gap), Some(rounds)),
    })
}

#[cfg(test)]
mod tests;
