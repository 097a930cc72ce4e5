//! One receding-horizon step: the encoded spec (a [`MilpModel`]) + the cost → a solved plan.
//!
//! [`add_cost`] adds the paper's J (exact, by tangent cuts; see [`super::cost`]) or its l1 form;
//! [`solve_plan`] runs the cut rounds. Infeasibility is an outcome ([`PlanOutcome`]), not an
//! error; errors are solver failures.

use std::collections::BTreeMap;
use std::time::Instant;

use crate::hir::{Role, Spec};
use crate::milp::{
    self, LinExpr, MilpModel, MiqpOptions, Origin, SolveOptions, SolveStatus, Square, VarId,
    VarKind,
};

use super::binding::Binding;
use super::cost::{self, seed_points, tangent};
use super::error::MpcError;
use super::settings::{CostKind, MpcSettings, SolverBackend};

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

/// The cost of a controller, resolved against its binding: which predicted signal or input
/// each term is on.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct CostSpec {
    kind: CostKind,
    /// `(predicted binding index, weight, reference)`.
    outputs: Vec<(usize, f64, f64)>,
    /// `(input index, weight)`.
    inputs: Vec<(usize, f64)>,
    /// `(input index, weight)` of the rate terms.
    rates: Vec<(usize, f64)>,
    /// `(input index, largest move per sample)` of the rate limits.
    rate_limits: Vec<(usize, f64)>,
}

impl CostSpec {
    /// Resolves the settings' cost against `binding`.
    pub(crate) fn new(
        spec: &Spec,
        binding: &Binding,
        settings: &MpcSettings,
    ) -> Result<Self, MpcError> {
        let c = &settings.cost;
        let outputs = c
            .outputs
            .iter()
            .map(|o| {
                binding
                    .predicted
                    .iter()
                    .position(|p| spec.signal(p.signal).name == o.signal)
                    .map(|i| (i, o.weight, o.reference))
                    .ok_or_else(|| MpcError::CostSignal {
                        name: o.signal.clone(),
                        what: "an output or state",
                    })
            })
            .collect::<Result<Vec<_>, _>>()?;
        let input = |name: &str| {
            binding
                .inputs
                .iter()
                .position(|b| {
                    let s = spec.signal(b.signal);
                    s.name == name && s.role == Role::Input
                })
                .ok_or_else(|| MpcError::CostSignal {
                    name: name.to_owned(),
                    what: "an input",
                })
        };
        let inputs = c
            .inputs
            .iter()
            .map(|u| Ok((input(&u.input)?, u.weight)))
            .collect::<Result<Vec<_>, MpcError>>()?;
        let rates = c
            .rates
            .iter()
            .map(|u| Ok((input(&u.input)?, u.weight)))
            .collect::<Result<Vec<_>, MpcError>>()?;
        let rate_limits = settings
            .rate_limits
            .iter()
            .map(|l| {
                let i = input(&l.input).map_err(|_| MpcError::UnknownInput {
                    key: "mpc.rate_limits",
                    name: l.input.clone(),
                })?;
                Ok((i, l.max))
            })
            .collect::<Result<Vec<_>, MpcError>>()?;
        Ok(CostSpec {
            kind: c.kind,
            outputs,
            inputs,
            rates,
            rate_limits,
        })
    }
}

/// One weighted term `w f(e)` of the cost, with `f` the square (exact) or the absolute
/// value (l1), and its epigraph column once it has one (l1 and outer approximation).
#[derive(Clone, Debug)]
pub(crate) struct CostTerm {
    kind: TermKind,
    /// The absolute sample the term is about (`k + i + 1` for outputs, `k + i` for inputs).
    sample: u32,
    weight: f64,
    expr: LinExpr,
    epi: Option<VarId>,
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
    points: BTreeMap<(TermKind, u32), f64>,
    /// The last plan's integer columns by name. Names hold the node and the absolute sample
    /// (`b.n7.t3`), so the same literal of the next step's model has the same name: the
    /// shifted plan's binaries, the warm start of branch and bound
    /// ([`super::settings::SolverSettings::warm_start`]).
    integers: BTreeMap<String, f64>,
}

impl WarmPoints {
    /// The point for a term: its own sample's, else the latest earlier sample's of the same
    /// term (the newest sample of a horizon has no previous plan).
    fn point(&self, kind: TermKind, sample: u32) -> Option<f64> {
        self.points
            .range((kind, 0)..=(kind, sample))
            .next_back()
            .map(|(_, &v)| v)
    }

    fn record(&mut self, cost: &Cost, model: &MilpModel, values: &[f64]) {
        self.points.clear();
        for t in &cost.terms {
            if let Some(e) = t.expr.eval(values) {
                self.points.insert((t.kind, t.sample), e);
            }
        }
        self.integers.clear();
        for (v, x) in model.vars().iter().zip(values) {
            if v.kind != VarKind::Continuous {
                self.integers.insert(v.name.clone(), x.round());
            }
        }
    }

    /// A start for branch and bound on `model`: the last plan's value of every integer column
    /// of the same name (a literal new to this step, at the end of the horizon, starts at 0).
    /// `None` before the first plan.
    fn start(&self, model: &MilpModel) -> Option<Vec<f64>> {
        if self.integers.is_empty() {
            return None;
        }
        Some(
            model
                .vars()
                .iter()
                .map(|v| {
                    if v.kind == VarKind::Continuous {
                        0.0
                    } else {
                        self.integers.get(&v.name).copied().unwrap_or(0.0)
                    }
                })
                .collect(),
        )
    }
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

fn add_cut(model: &mut MilpModel, term: &CostTerm, epi: VarId, a: f64, name: &str) {
    // t >= 2 a e - a^2, written as t - 2 a e >= -a^2 (the constant of e moves to the bound).
    let tg = tangent(a);
    let mut row = LinExpr::term(epi, 1.0);
    row.add_scaled(&term.expr, -tg.slope);
    model.add_ge(name, row, tg.intercept, Origin::default());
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

/// An epigraph column `0 <= t <= top` for term `i`, weighted into the objective.
fn add_epigraph_column(model: &mut MilpModel, term: &CostTerm, i: usize, top: f64) -> VarId {
    let epi = model.add_var(
        format!("cost.{}{i}", tag(term.kind)),
        VarKind::Continuous,
        0.0,
        if top.is_finite() { top } else { f64::INFINITY },
        Origin::default(),
    );
    model.add_objective_term(epi, term.weight);
    epi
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
    let mut terms = Vec::new();
    for (entry, &(index, q, reference)) in spec.outputs.iter().enumerate() {
        let Some((_, outputs)) = signals.get(index) else {
            continue;
        };
        for (y, sample) in outputs.iter().zip(k + 1..) {
            let mut expr = y.clone();
            expr.add_constant(-reference);
            terms.push(CostTerm {
                kind: TermKind::Output(entry),
                sample,
                weight: q,
                expr,
                epi: None,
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
                epi: None,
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
                epi: None,
            });
        }
    }
    terms.retain(|t| t.weight != 0.0);
    if kind == CostKind::L1 {
        for (i, term) in terms.iter_mut().enumerate() {
            let (lo, hi) = expr_bounds(model, &term.expr);
            let epi = add_epigraph_column(model, term, i, lo.abs().max(hi.abs()));
            let t = tag(term.kind);
            let mut plus = LinExpr::term(epi, 1.0);
            plus.add_scaled(&term.expr, -1.0);
            model.add_ge(format!("cost.abs+.{t}{i}"), plus, 0.0, Origin::default());
            let mut minus = LinExpr::term(epi, 1.0);
            minus.add_scaled(&term.expr, 1.0);
            model.add_ge(format!("cost.abs-.{t}{i}"), minus, 0.0, Origin::default());
            term.epi = Some(epi);
        }
    }
    Cost { kind, terms }
}

/// Outer approximation of the exact cost: an epigraph column per square with the seed
/// tangents and the warm point (no-op for terms that already have one).
fn add_epigraph(model: &mut MilpModel, cost: &mut Cost, warm: &WarmPoints) {
    for (i, term) in cost.terms.iter_mut().enumerate() {
        if term.epi.is_some() {
            continue;
        }
        let (lo, hi) = expr_bounds(model, &term.expr);
        let epi = add_epigraph_column(model, term, i, lo.abs().max(hi.abs()).powi(2));
        // A warm point outside [lo, hi] is dominated there by the tangent at the nearer end,
        // which the seed includes.
        let mut points = seed_points(lo, hi, cost::SEED_POINTS);
        points.extend(
            warm.point(term.kind, term.sample)
                .filter(|&a| a > lo && a < hi),
        );
        for (c, a) in points.into_iter().enumerate() {
            add_cut(
                model,
                term,
                epi,
                a,
                &format!("cost.cut.{}{i}.{c}", tag(term.kind)),
            );
        }
        term.epi = Some(epi);
    }
}

impl Cost {
    /// The true cost of column values `values`.
    pub(crate) fn evaluate(&self, values: &[f64]) -> f64 {
        self.terms
            .iter()
            .map(|t| {
                let e = t.expr.eval(values).unwrap_or(f64::NAN);
                t.weight
                    * match self.kind {
                        CostKind::Exact => e * e,
                        CostKind::L1 => e.abs(),
                    }
            })
            .sum()
    }

    /// The exact cost's terms as squares for the MIQP backend (none for l1, which is in the
    /// model's rows and objective already).
    fn squares(&self) -> Vec<Square> {
        if self.kind != CostKind::Exact {
            return Vec::new();
        }
        self.terms
            .iter()
            .map(|t| Square {
                weight: t.weight,
                expr: t.expr.clone(),
            })
            .collect()
    }
}

/// A solved plan.
#[derive(Clone, Debug)]
pub(crate) struct Plan {
    /// Column values.
    pub values: Vec<f64>,
    /// The true cost of the plan.
    pub cost: f64,
    /// Solver calls made: HiGHS MILP solves, plus QP relaxations of branch and bound.
    pub solves: usize,
    /// `None` when solved to the tolerance; the relative gap of branch and bound's incumbent
    /// when the step's deadline stopped the search.
    pub gap: Option<f64>,
}

/// How solving a step ended.
#[derive(Clone, Debug)]
pub(crate) enum PlanOutcome {
    /// Solved (exact cost: within the tolerance).
    Solved(Plan),
    /// The MILP has no solution.
    Infeasible { solves: usize },
    /// The solver stopped at a limit without a usable solution.
    Limit { solves: usize },
}

/// How [`solve_plan`] solves a step.
#[derive(Clone, Debug)]
pub(crate) struct PlanSettings<'a> {
    /// HiGHS options (l1 cost, outer approximation).
    pub highs: &'a SolveOptions,
    /// Relative tolerance of the exact cost.
    pub tolerance: f64,
    /// What solves the step.
    pub backend: SolverBackend,
    /// What is left of the step's deadline.
    pub budget: Budget,
    /// Seed branch and bound with the last plan's integer columns.
    pub warm_start: bool,
}

/// What is left of a step's deadline ([`super::settings::Deadline`]); the default is none.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct Budget {
    /// Relaxation solves left (a `Relaxations` deadline).
    pub relaxations: Option<usize>,
    /// The wall-clock deadline (a `Seconds` deadline).
    pub until: Option<Instant>,
}

impl Budget {
    /// Whether the step has a deadline at all.
    pub(crate) fn is_set(&self) -> bool {
        self.relaxations.is_some() || self.until.is_some()
    }

    /// Seconds left before the wall-clock deadline (0 once past it).
    pub(crate) fn seconds_left(&self) -> Option<f64> {
        self.until
            .map(|t| t.saturating_duration_since(Instant::now()).as_secs_f64())
    }

    /// Whether nothing is left.
    pub(crate) fn exhausted(&self) -> bool {
        self.relaxations == Some(0) || self.seconds_left().is_some_and(|s| s <= 0.0)
    }

    /// The budget after `solves` more solver calls.
    pub(crate) fn after(self, solves: usize) -> Budget {
        Budget {
            relaxations: self.relaxations.map(|r| r.saturating_sub(solves)),
            until: self.until,
        }
    }

    /// The HiGHS options `highs` within the budget: its time limit capped by the time left;
    /// `None` when HiGHS may not run (a relaxation budget, or no time left).
    pub(crate) fn highs_options(&self, highs: &SolveOptions) -> Option<SolveOptions> {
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
}

/// Solves `model` with its cost: by branch and bound over Clarabel relaxations (the exact
/// cost's squares as they are), or with HiGHS (by `settings.backend`, and as the fallback when
/// the search gives up), where the exact cost is solved by outer approximation: tangent cuts
/// until it is within the tolerance (Kelley's cutting planes on the MILP). The solved plan's term values go into `warm` for the next step's tangents.
pub(crate) fn solve_plan(
    model: &mut MilpModel,
    mut cost: Cost,
    settings: &PlanSettings<'_>,
    warm: &mut WarmPoints,
    step: u32,
) -> Result<PlanOutcome, MpcError> {
    let start = settings.warm_start.then(|| warm.start(model)).flatten();
    let (decided, solves) = branch_and_bound(model, &cost.squares(), settings, step, start)?;
    match decided {
        Decided::Optimal(values) => {
            warm.record(&cost, model, &values);
            return Ok(PlanOutcome::Solved(Plan {
                cost: cost.evaluate(&values),
                values,
                solves,
                gap: None,
            }));
        }
        Decided::Incumbent { values, gap } => {
            warm.record(&cost, model, &values);
            return Ok(PlanOutcome::Solved(Plan {
                cost: cost.evaluate(&values),
                values,
                solves,
                gap: Some(gap),
            }));
        }
        Decided::Infeasible => return Ok(PlanOutcome::Infeasible { solves }),
        Decided::Undecided => {}
    }
    if settings.budget.highs_options(settings.highs).is_none() {
        return Ok(PlanOutcome::Limit { solves });
    }
    if cost.kind == CostKind::Exact {
        add_epigraph(model, &mut cost, warm);
    }
    outer_approximation(model, &cost, settings, warm, step, solves)
}

/// What branch and bound decided about a step's problem.
pub(crate) enum Decided {
    /// Optimal: the column values.
    Optimal(Vec<f64>),
    /// Proven infeasible.
    Infeasible,
    /// The step's deadline stopped the search with this incumbent, `gap` from its lower bound.
    Incumbent {
        /// Column values of the incumbent.
        values: Vec<f64>,
        /// Relative gap `(J - bound) / max(1, |J|)` (infinite without a bound).
        gap: f64,
    },
    /// Not run (backend `highs`), or it gave up (a node or time limit, or a relaxation Clarabel
    /// could not solve): HiGHS decides instead.
    Undecided,
}

/// Runs branch and bound on `model` plus `squares` when that is the backend: what it decided
/// and the QP/LP relaxations it solved.
pub(crate) fn branch_and_bound(
    model: &MilpModel,
    squares: &[Square],
    settings: &PlanSettings<'_>,
    step: u32,
    start: Option<Vec<f64>>,
) -> Result<(Decided, usize), MpcError> {
    if settings.backend != SolverBackend::BranchAndBound {
        return Ok((Decided::Undecided, 0));
    }
    let budget = &settings.budget;
    let time_limit_s = match (settings.highs.time_limit_s, budget.seconds_left()) {
        (Some(a), Some(b)) => Some(a.min(b)),
        (a, b) => a.or(b),
    };
    let opts = MiqpOptions {
        gap: settings.tolerance,
        time_limit_s,
        max_relaxations: budget.relaxations,
        start,
        ..MiqpOptions::default()
    };
    let sol = milp::solve_miqp(model, squares, &opts)
        .map_err(|source| MpcError::Solver { step, source })?;
    let decided = match (sol.status, sol.values) {
        (SolveStatus::Optimal, Some(values)) => Decided::Optimal(values),
        (SolveStatus::Infeasible, _) => Decided::Infeasible,
        // Without a deadline a limit hands the step to HiGHS, which finishes it; with one,
        // the incumbent is the answer.
        (_, Some(values)) if budget.is_set() => {
            let gap = match (sol.objective, sol.lower_bound) {
                (Some(j), Some(lb)) => (j - lb.min(j)) / j.abs().max(1.0),
                _ => f64::INFINITY,
            };
            Decided::Incumbent { values, gap }
        }
        _ => Decided::Undecided,
    };
    Ok((decided, sol.qp_solves))
}

/// Kelley's loop over HiGHS MILPs (see [`super::cost`]); `solves` counts earlier solver calls.
fn outer_approximation(
    model: &mut MilpModel,
    cost: &Cost,
    settings: &PlanSettings<'_>,
    warm: &mut WarmPoints,
    step: u32,
    solves: usize,
) -> Result<PlanOutcome, MpcError> {
    let tolerance = settings.tolerance;
    let mut last_gap = f64::INFINITY;
    for round in 1..=cost::MAX_ROUNDS {
        let Some(highs) = settings.budget.highs_options(settings.highs) else {
            return Ok(PlanOutcome::Limit {
                solves: solves + round - 1,
            });
        };
        let solves = solves + round;
        let sol = milp::solve(model, &highs).map_err(|source| MpcError::Solver { step, source })?;
        match sol.status {
            SolveStatus::Optimal => {}
            SolveStatus::Infeasible | SolveStatus::InfeasibleOrUnbounded => {
                return Ok(PlanOutcome::Infeasible { solves });
            }
            s if s.is_limit() => return Ok(PlanOutcome::Limit { solves }),
            s => {
                return Err(MpcError::SolverStatus { step, status: s });
            }
        }
        let (Some(values), Some(lower)) = (sol.values, sol.objective) else {
            return Ok(PlanOutcome::Limit { solves });
        };
        let true_cost = cost.evaluate(&values);
        if cost.kind == CostKind::L1 || cost::converged(true_cost, lower, tolerance) {
            warm.record(cost, model, &values);
            return Ok(PlanOutcome::Solved(Plan {
                values,
                cost: true_cost,
                solves,
                gap: None,
            }));
        }
        last_gap = cost::relative_gap(true_cost, lower);
        // Cut every term whose epigraph misses its square by more than its share of the
        // tolerance; the sum of the misses is what keeps the loop from converging.
        let share = tolerance * true_cost.abs().max(1.0) / cost.terms.len().max(1) as f64;
        let misses: Vec<(usize, f64, bool)> = cost
            .terms
            .iter()
            .enumerate()
            .map(|(i, t)| {
                let e = t.expr.eval(&values).unwrap_or(f64::NAN);
                let epi = t
                    .epi
                    .and_then(|c| values.get(c.index()).copied())
                    .unwrap_or(f64::NAN);
                (i, e, t.weight * (e * e - epi) > share)
            })
            .collect();
        // Every term within its share but the sum not (rounding): cut them all.
        let all = !misses.iter().any(|m| m.2);
        for (i, e, missed) in misses {
            if let Some(t) = cost.terms.get(i)
                && let Some(epi) = t.epi
                && (missed || all)
            {
                add_cut(model, t, epi, e, &format!("cost.oa{round}.{i}"));
            }
        }
    }
    Err(MpcError::CostNotConverged {
        step,
        rounds: cost::MAX_ROUNDS,
        gap: last_gap,
    })
}

#[cfg(test)]
mod tests {
    //! The exact cost against brute force: enumerate the binaries, solve each convex QP
    //! subproblem exactly by active-set enumeration (every subset of at most `n` active
    //! constraints, its KKT system, feasibility), take the best.

    use nalgebra::{DMatrix, DVector};

    use super::*;

    const N: usize = 3;
    const OFF: (f64, f64) = (0.001, 0.01);
    const ON: (f64, f64) = (21.2, 26.5);

    struct Toy {
        g: [f64; N],
        c: [f64; N],
        y_min: [Option<f64>; N],
        q: f64,
        r: f64,
        reference: f64,
    }

    impl Toy {
        /// `y_{i+1} = c_i + sum_{j <= i} g_{i-j} u_j`: the rows of the map u -> y.
        fn gmat(&self) -> DMatrix<f64> {
            DMatrix::from_fn(N, N, |i, j| if j <= i { self.g[i - j] } else { 0.0 })
        }

        fn cost(&self, u: &DVector<f64>) -> f64 {
            let y = self.gmat() * u + DVector::from_column_slice(&self.c);
            y.iter()
                .map(|v| self.q * (v - self.reference).powi(2))
                .sum::<f64>()
                + u.iter().map(|v| self.r * v * v).sum::<f64>()
        }

        /// Constraints `A u <= b` for a binary assignment.
        fn constraints(&self, on: [bool; N]) -> (Vec<DVector<f64>>, Vec<f64>) {
            let mut a = Vec::new();
            let mut b = Vec::new();
            for (j, &is_on) in on.iter().enumerate() {
                let (lo, hi) = if is_on { ON } else { OFF };
                let mut e = DVector::zeros(N);
                e[j] = 1.0;
                a.push(e.clone());
                b.push(hi);
                a.push(-e);
                b.push(-lo);
            }
            let gm = self.gmat();
            for (i, ymin) in self.y_min.iter().enumerate() {
                if let Some(ymin) = ymin {
                    // y_i >= ymin  <=>  -G_i u <= c_i - ymin
                    a.push(-gm.row(i).transpose());
                    b.push(self.c[i] - ymin);
                }
            }
            (a, b)
        }

        fn brute_force(&self) -> Option<f64> {
            let gm = self.gmat();
            let h =
                (gm.transpose() * &gm) * (2.0 * self.q) + DMatrix::identity(N, N) * (2.0 * self.r);
            let lin = gm.transpose()
                * (DVector::from_column_slice(&self.c).add_scalar(-self.reference))
                * (2.0 * self.q);
            let mut best: Option<f64> = None;
            for mask in 0..(1u32 << N) {
                let on = [mask & 1 != 0, mask & 2 != 0, mask & 4 != 0];
                let (a, b) = self.constraints(on);
                let m = a.len();
                for subset in 0u32..(1u32 << m) {
                    let active: Vec<usize> = (0..m).filter(|i| subset & (1 << i) != 0).collect();
                    if active.len() > N {
                        continue;
                    }
                    let k = active.len();
                    let mut kkt = DMatrix::zeros(N + k, N + k);
                    kkt.view_mut((0, 0), (N, N)).copy_from(&h);
                    let mut rhs = DVector::zeros(N + k);
                    rhs.rows_mut(0, N).copy_from(&(-&lin));
                    for (r, &ci) in active.iter().enumerate() {
                        for j in 0..N {
                            kkt[(N + r, j)] = a[ci][j];
                            kkt[(j, N + r)] = a[ci][j];
                        }
                        rhs[N + r] = b[ci];
                    }
                    let Some(sol) = kkt.lu().solve(&rhs) else {
                        continue;
                    };
                    let u = sol.rows(0, N).into_owned();
                    if a.iter().zip(&b).all(|(ai, bi)| ai.dot(&u) <= bi + 1e-9) {
                        let c = self.cost(&u);
                        best = Some(best.map_or(c, |b: f64| b.min(c)));
                    }
                }
            }
            best
        }

        fn solve(&self, tolerance: f64, backend: SolverBackend) -> Option<f64> {
            let mut model = MilpModel::new();
            let u: Vec<VarId> = (0..N)
                .map(|j| {
                    model.add_var(
                        format!("u{j}"),
                        VarKind::Continuous,
                        0.0,
                        ON.1,
                        Origin::default(),
                    )
                })
                .collect();
            for (j, &uj) in u.iter().enumerate() {
                let b = model.add_var(
                    format!("b{j}"),
                    VarKind::Binary,
                    0.0,
                    1.0,
                    Origin::default(),
                );
                // u >= OFF.0 + (ON.0 - OFF.0) b and u <= OFF.1 + (ON.1 - OFF.1) b.
                let mut lo = LinExpr::term(uj, 1.0);
                lo.add_term(b, -(ON.0 - OFF.0));
                model.add_ge(format!("lo{j}"), lo, OFF.0, Origin::default());
                let mut hi = LinExpr::term(uj, 1.0);
                hi.add_term(b, -(ON.1 - OFF.1));
                model.add_le(format!("hi{j}"), hi, OFF.1, Origin::default());
            }
            let ys: Vec<LinExpr> = (0..N)
                .map(|i| {
                    let mut e = LinExpr::constant(self.c[i]);
                    for (j, &uj) in u.iter().enumerate().take(i + 1) {
                        e.add_term(uj, self.g[i - j]);
                    }
                    e
                })
                .collect();
            for (i, ymin) in self.y_min.iter().enumerate() {
                if let Some(ymin) = ymin {
                    model.add_ge(format!("y{i}"), ys[i].clone(), *ymin, Origin::default());
                }
            }
            let mut warm = WarmPoints::default();
            let spec = CostSpec {
                kind: CostKind::Exact,
                outputs: vec![(0, self.q, self.reference)],
                inputs: vec![(0, self.r)],
                rates: Vec::new(),
                rate_limits: Vec::new(),
            };
            let cost = add_cost(&mut model, &spec, &[(None, ys)], &[u], &[], 0);
            let highs = SolveOptions {
                time_limit_s: Some(30.0),
                mip_rel_gap: Some(1e-9),
                ..SolveOptions::default()
            };
            let settings = PlanSettings {
                highs: &highs,
                tolerance,
                backend,
                budget: Budget::default(),
                warm_start: false,
            };
            match solve_plan(&mut model, cost, &settings, &mut warm, 0).unwrap() {
                PlanOutcome::Solved(p) => Some(p.cost),
                PlanOutcome::Infeasible { .. } => None,
                PlanOutcome::Limit { .. } => panic!("limit"),
            }
        }
    }

    fn toys() -> Vec<Toy> {
        let mut v = Vec::new();
        for (gi, g) in [[1.2, 0.8, 0.5], [0.3, 0.9, 0.4], [2.0, 0.1, 0.05]]
            .into_iter()
            .enumerate()
        {
            for (ci, c) in [[20.0, 22.0, 23.0], [38.0, 39.0, 41.0], [10.0, 12.0, 15.0]]
                .into_iter()
                .enumerate()
            {
                for r in [10.0, 0.1] {
                    let y_min = match (gi + ci) % 3 {
                        0 => [None, None, Some(40.0)],
                        1 => [None, Some(40.0), Some(40.0)],
                        _ => [None, None, None],
                    };
                    v.push(Toy {
                        g,
                        c,
                        y_min,
                        q: 1.0,
                        r,
                        reference: 40.0,
                    });
                }
            }
        }
        v
    }

    fn exact_cost_matches_brute_force(backend: SolverBackend) {
        let tol = 1e-6;
        let mut feasible = 0;
        for (i, toy) in toys().iter().enumerate() {
            let brute = toy.brute_force();
            let oa = toy.solve(tol, backend);
            match (brute, oa) {
                (Some(b), Some(o)) => {
                    feasible += 1;
                    // The plan's true J is within the tolerance of the optimum (plus HiGHS's
                    // gap and feasibility slack).
                    assert!(
                        o >= b - 1e-6 * b.max(1.0),
                        "toy {i}: oa {o} below optimum {b}"
                    );
                    assert!(
                        o <= b + 2.0 * tol * b.max(1.0),
                        "toy {i}: oa {o} vs brute {b}"
                    );
                }
                (None, None) => {}
                other => panic!("toy {i}: feasibility differs: {other:?}"),
            }
        }
        assert!(feasible >= 10, "only {feasible} feasible toys");
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(48))]
        /// Random 3-step problems: branch and bound and brute force agree on feasibility
        /// and on the optimal J.
        #[test]
        fn branch_and_bound_matches_brute_force_on_random_problems(
            g in proptest::array::uniform3(0.05f64..2.0),
            c in proptest::array::uniform3(5.0f64..45.0),
            constrained in proptest::array::uniform3(proptest::bool::ANY),
            r in 0.05f64..20.0,
        ) {
            let toy = Toy {
                g,
                c,
                y_min: constrained.map(|on| on.then_some(40.0)),
                q: 1.0,
                r,
                reference: 40.0,
            };
            let tol = 1e-6;
            match (toy.brute_force(), toy.solve(tol, SolverBackend::BranchAndBound)) {
                (Some(b), Some(o)) => {
                    proptest::prop_assert!(o >= b - 1e-6 * b.max(1.0), "bnb {} below optimum {}", o, b);
                    proptest::prop_assert!(o <= b + 2.0 * tol * b.max(1.0), "bnb {} vs brute {}", o, b);
                }
                (None, None) => {}
                other => proptest::prop_assert!(false, "feasibility differs: {:?}", other),
            }
        }
    }

    #[test]
    fn branch_and_bound_matches_brute_force() {
        exact_cost_matches_brute_force(SolverBackend::BranchAndBound);
    }

    #[test]
    fn outer_approximation_matches_brute_force() {
        exact_cost_matches_brute_force(SolverBackend::Highs);
    }
}
