//! The MPC cost on a MILP: the paper's quadratic J by outer approximation, or its l1 form.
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
//! each expression's bounds, and a tangent at the value the previous step's plan gave the same
//! term (the next optimum is usually close to the shifted plan).

/// Tangent points seeded uniformly across an expression's bound interval. With `n` points over a
/// width `d` the epigraph misses the square by at most `(d / (2 (n - 1)))^2` before any round;
/// 9 points over the output error range ([-40, 60] degC) leave at most 39 degC^2, and the rounds
/// close the rest where the optimum actually is.
pub const SEED_POINTS: usize = 9;

/// Most cut rounds of one step before the exact cost gives up (an error, never a silent
/// approximation). Kelley's loop on these problems needs 1-4.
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
