//! Kelley's outer approximation of a sum of squares on HiGHS: a [`MilpModel`] + squares →
//! epigraph columns with tangent cuts, then cut rounds → an [`Outcome`].
//!
//! HiGHS solves MILPs, not MIQPs. `J = sum_i Q (y_{i+1} - ref)^2 + R u_i^2` is a sum of
//! weighted squares of affine expressions `e_j` of the MILP's columns, so we give each square an
//! epigraph column `t_j >= e_j^2` and describe the epigraph by tangent cuts
//! `t_j >= 2 a e_j - a^2` (each valid everywhere, since the square is convex). The MILP then
//! minimises `sum_j w_j t_j`, a lower bound of J that is exact at the tangent points.
//!
//! Kelley's cutting-plane loop: solve, evaluate the true J of the plan, and if
//! `J_true - J_milp > tolerance * max(1, J_true)` add a tangent at each `e_j` whose square the
//! epigraph misses, and solve again. At termination the plan's true J is within the stated
//! tolerance of the MILP lower bound, hence of the true optimum (up to HiGHS's MIP gap, which
//! the caller sets tighter than this tolerance).
//!
//! Few rounds are needed because the tangents are pre-seeded: [`SEED_POINTS`] points across
//! each expression's bounds, and a tangent at the point the caller expects the square to take
//! ([`Square::tangent`]: the value the previous step's plan gave the same term, since the next
//! optimum is usually close to the shifted plan).

use super::error::BackendError;
use super::highs::SolveOptions;
use super::miqp::Square;
use super::model::{LinExpr, MilpModel, Origin, VarId};
use super::solver::{Budget, Outcome, SolveStatus, epigraph_column, expr_bounds};

/// Tangent points seeded uniformly across an expression's bound interval. With `n` points over a
/// width `d` the epigraph misses the square by at most `(d / (2 (n - 1)))^2` before any round;
/// 9 points over the output error range ([-40, 60] degC) leave at most 39 degC^2, and the rounds
/// close the rest where the optimum actually is.
pub const SEED_POINTS: usize = 9;

/// Most cut rounds of one step before the exact cost stops at its last plan, which meets
/// every row and is returned as an incumbent with its gap (never silently as optimal).
/// Kelley's loop on these problems needs 1-4.
pub const MAX_ROUNDS: usize = 50;

/// A tangent of `x^2` at `a`: `t >= slope x + intercept`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tangent {
    /// `2 a`.
    pub slope: f64,
    /// `-a^2`.
    pub intercept: f64,
}

/// The tangent of `x^2` at `a`.
pub fn tangent(a: f64) -> Tangent {
    Tangent {
        slope: 2.0 * a,
        intercept: -a * a,
    }
}

/// `n` points spread uniformly over `[lo, hi]` (both ends included); one point when the
/// interval is degenerate or `n < 2`.
pub fn seed_points(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    if !(lo.is_finite() && hi.is_finite()) || hi <= lo || n < 2 {
        let mid = if lo.is_finite() && hi.is_finite() {
            0.5 * (lo + hi)
        } else {
            0.0
        };
        return vec![mid];
    }
    let step = (hi - lo) / (n - 1) as f64;
    (0..n).map(|i| lo + step * i as f64).collect()
}

/// Whether the outer approximation has converged: `true_cost - lower_bound` within
/// `tolerance * max(1, |true_cost|)`.
pub fn converged(true_cost: f64, lower_bound: f64, tolerance: f64) -> bool {
    true_cost - lower_bound <= tolerance * true_cost.abs().max(1.0)
}

/// The relative gap used in [`converged`] and in error reports.
pub fn relative_gap(true_cost: f64, lower_bound: f64) -> f64 {
    (true_cost - lower_bound) / true_cost.abs().max(1.0)
}

/// A tangent cut `t >= 2 a e - a^2` on the epigraph column `epi` of the square of `expr`,
/// written as `t - 2 a e >= -a^2` (the constant of `e` moves to the bound).
fn add_cut(model: &mut MilpModel, expr: &LinExpr, epi: VarId, a: f64, name: &str) {
    let tg = tangent(a);
    let mut row = LinExpr::term(epi, 1.0);
    row.add_scaled(expr, -tg.slope);
    model.add_ge(name, row, tg.intercept, Origin::default());
}

/// An epigraph column per square (`cost.<name>`, bounded by the square's largest value over
/// the columns' bounds) with the seed tangents and the square's expected point, in square
/// order: the columns of [`outer_approximation`]'s problem.
pub(crate) fn add_epigraphs(model: &mut MilpModel, squares: &[Square]) -> Vec<VarId> {
    let mut epigraphs = Vec::with_capacity(squares.len());
    for s in squares {
        let (lo, hi) = expr_bounds(model, &s.expr);
        let top = lo.abs().max(hi.abs()).powi(2);
        let epi = epigraph_column(model, format!("cost.{}", s.name), s.weight, top);
        // An expected point outside [lo, hi] is dominated there by the tangent at the nearer
        // end, which the seed includes.
        let mut points = seed_points(lo, hi, SEED_POINTS);
        points.extend(s.tangent.filter(|&a| a > lo && a < hi));
        for (c, a) in points.into_iter().enumerate() {
            add_cut(model, &s.expr, epi, a, &format!("cost.cut.{}.{c}", s.name));
        }
        epigraphs.push(epi);
    }
    epigraphs
}

/// The problem of Kelley's loop: the squares, their epigraph columns, the model's objective
/// without them, and the tolerance.
pub(crate) struct Problem<'a> {
    /// The squares.
    pub squares: &'a [Square],
    /// Per square: its epigraph column ([`add_epigraphs`]).
    pub epigraphs: &'a [VarId],
    /// The objective before the epigraph columns were added to it.
    pub linear: &'a LinExpr,
    /// Relative tolerance of the true objective against the MILP's bound.
    pub tolerance: f64,
    /// Cut rounds before the loop returns its last plan unconverged.
    pub max_rounds: usize,
}

impl Problem<'_> {
    /// The true objective of `values`: the linear part plus the squares.
    fn objective(&self, values: &[f64]) -> f64 {
        let squares: f64 = self
            .squares
            .iter()
            .map(|s| {
                let e = s.expr.eval(values).unwrap_or(f64::NAN);
                s.weight * (e * e)
            })
            .sum();
        self.linear.eval(values).unwrap_or(f64::NAN) + squares
    }

    /// Cuts every square whose epigraph misses it by more than its share of the tolerance at
    /// `values` (all of them when none does but the sum does, from rounding).
    fn cut(&self, model: &mut MilpModel, values: &[f64], true_cost: f64, round: usize) {
        let share = self.tolerance * true_cost.abs().max(1.0) / self.squares.len().max(1) as f64;
        let misses: Vec<(usize, f64, bool)> = self
            .squares
            .iter()
            .enumerate()
            .map(|(i, s)| {
                let e = s.expr.eval(values).unwrap_or(f64::NAN);
                let epi = self
                    .epigraphs
                    .get(i)
                    .and_then(|c| values.get(c.index()).copied())
                    .unwrap_or(f64::NAN);
                (i, e, s.weight * (e * e - epi) > share)
            })
            .collect();
        let all = !misses.iter().any(|m| m.2);
        for (i, e, missed) in misses {
            if let (Some(s), Some(&epi)) = (self.squares.get(i), self.epigraphs.get(i))
                && (missed || all)
            {
                add_cut(model, &s.expr, epi, e, &format!("cost.oa{round}.{i}"));
            }
        }
    }
}

/// Kelley's loop over HiGHS MILPs on `model` (its epigraph columns added): solve, and cut
/// until the true objective is within the tolerance of the MILP's; `solves` counts earlier
/// solver calls. Without squares the first optimal solve is the answer.
pub(crate) fn outer_approximation(
    model: &mut MilpModel,
    problem: &Problem<'_>,
    highs: &SolveOptions,
    budget: &Budget,
    solves: usize,
) -> Result<Outcome, BackendError> {
    // The last round's plan and its gap: what the loop returns when the rounds run out.
    let mut last: Option<(Vec<f64>, f64)> = None;
    for round in 1..=problem.max_rounds {
        let Some(opts) = budget.highs_options(highs) else {
            return Ok(Outcome::Limit {
                status: budget.limit(),
                solves: solves + round - 1,
            });
        };
        let solves = solves + round;
        let sol = super::solve(model, &opts)?;
        match sol.status {
            SolveStatus::Optimal => {}
            SolveStatus::Infeasible | SolveStatus::InfeasibleOrUnbounded => {
                return Ok(Outcome::Infeasible { solves });
            }
            status if status.is_limit() => return Ok(Outcome::Limit { status, solves }),
            status => return Ok(Outcome::Stopped { status, solves }),
        }
        let (Some(values), Some(lower)) = (sol.values, sol.objective) else {
            return Ok(Outcome::Limit {
                status: SolveStatus::Unknown,
                solves,
            });
        };
        if problem.squares.is_empty() {
            return Ok(Outcome::Solved {
                values,
                incumbent: None,
                solves,
            });
        }
        let true_cost = problem.objective(&values);
        if converged(true_cost, lower, problem.tolerance) {
            return Ok(Outcome::Solved {
                values,
                incumbent: None,
                solves,
            });
        }
        problem.cut(model, &values, true_cost, round);
        last = Some((values, relative_gap(true_cost, lower)));
    }
    Ok(match last {
        Some((values, gap)) => Outcome::NotConverged {
            rounds: problem.max_rounds,
            gap,
            values,
            solves: solves + problem.max_rounds,
        },
        None => Outcome::Limit {
            status: SolveStatus::Unknown,
            solves,
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tangents_underestimate_and_touch() {
        for a in [-3.0, 0.0, 2.5] {
            let t = tangent(a);
            for x in [-5.0, -1.0, 0.0, 1.0, 4.0] {
                assert!(t.slope * x + t.intercept <= x * x + 1e-12);
            }
            assert!((t.slope * a + t.intercept - a * a).abs() < 1e-12);
        }
    }

    #[test]
    fn seeded_gap_bound() {
        let points = seed_points(-40.0, 60.0, SEED_POINTS);
        let gap_at = |x: f64| {
            points
                .iter()
                .map(|a| (x - a) * (x - a))
                .fold(f64::INFINITY, f64::min)
        };
        let bound = (100.0 / (2.0 * (SEED_POINTS - 1) as f64)).powi(2);
        for i in 0..=1000 {
            let x = -40.0 + 0.1 * i as f64;
            assert!(gap_at(x) <= bound + 1e-9);
        }
    }
}
