//! The final solve on a working set: a [`Working`] set and the proximal point `x` it ended
//! with → the exact KKT point of `min 1/2 x'Hx + f'x` s.t. `A_W x = b_W` in the original
//! variables, returned instead of `x` when it is primal and dual feasible.
//!
//! Why: the iterations work on the least-distance form, whose point is reconstructed as
//! `x = L^{-T} v - u`. Along a column without curvature `|u| = |gradient| / eps`, so `x`
//! carries an absolute rounding error of `|u| * PROX_ROUNDING` (1e-8 on the MPC's steps: a
//! binary fixed at 0 comes back as -3e-9 and its big-M row, multiplier 1e4, misses by 1e-7,
//! which buys an objective 1e-8 (relative) below the true optimum). The working set itself is
//! right; solving its KKT system directly has no `1/eps` factor and meets the working set's
//! rows to rounding, so the returned optimum is the KKT point's to ~1e-12.

use nalgebra::{DMatrix, DVector};

use super::factor::{Side, Working};
use super::{ActiveSet, DUAL_TOL, PRIMAL_TOL};

/// Proximal re-centrings of the final KKT solve. The system carries the proximal term
/// `eps/2 |x - x_c|^2` (nonsingular whenever the working set's rows are independent, which
/// the factorisation guarantees, even where `H` is singular on the working set's face); its
/// solution differs from the exact KKT point by `eps / h` times the centre's distance along a
/// direction of curvature `h` and by nothing that changes the objective along a flat one.
/// The first centre is the proximal point (~1e-8 away), so one re-centring brings the
/// difference below rounding.
pub const POLISH_ROUNDS: usize = 2;

/// Steps of iterative refinement of each KKT solve (`s += K^{-1} (rhs - K s)` with the same
/// LU): big-M rows (coefficients 1e2 against 1 on the inputs) cost the LU a few digits, and
/// one step recovers them.
pub const REFINEMENT_STEPS: usize = 1;

impl ActiveSet {
    /// The working set's KKT point (see the module docs) when it is primal feasible to
    /// [`PRIMAL_TOL`] (every row, in [`ActiveSet::violation`]'s measure) and its inequality
    /// multipliers have the right sign to [`DUAL_TOL`]; else `x`, the proximal point. The flag
    /// says which.
    pub(super) fn polish(&self, ws: &Working, x: DVector<f64>) -> (DVector<f64>, bool) {
        match self.kkt_point(ws, &x) {
            Some(point) => (point, true),
            None => (x, false),
        }
    }

    /// The KKT point of the working set, `None` when the solve fails or the point is not an
    /// optimum of the QP (primal or dual infeasible).
    fn kkt_point(&self, ws: &Working, x: &DVector<f64>) -> Option<DVector<f64>> {
        let n = self.num_columns();
        let k = ws.members.len();
        let mut kkt = DMatrix::zeros(n + k, n + k);
        kkt.view_mut((0, 0), (n, n)).copy_from(&self.qp.hessian);
        for i in 0..n {
            if let Some(d) = kkt.get_mut((i, i)) {
                *d += self.eps;
            }
        }
        let mut bounds = DVector::zeros(k);
        for (r, c) in ws.members.iter().enumerate() {
            let a = self.qp.rows.row(c.row);
            kkt.view_mut((n + r, 0), (1, n)).copy_from(&a);
            kkt.view_mut((0, n + r), (n, 1)).copy_from(&a.transpose());
            let bound = match c.side {
                Side::Upper | Side::Equal => self.qp.hi.get(c.row),
                Side::Lower => self.qp.lo.get(c.row),
            };
            let bound = bound.copied().filter(|b| b.is_finite())?;
            if let Some(slot) = bounds.get_mut(r) {
                *slot = bound;
            }
        }
        let lu = kkt.clone().lu();
        let mut centre = x.clone();
        let mut solution = None;
        for _ in 0..POLISH_ROUNDS {
            let mut rhs = DVector::zeros(n + k);
            rhs.rows_mut(0, n)
                .copy_from(&(&centre * self.eps - &self.qp.linear));
            rhs.rows_mut(n, k).copy_from(&bounds);
            let mut s = lu.solve(&rhs)?;
            for _ in 0..REFINEMENT_STEPS {
                let residual = &rhs - &kkt * &s;
                s += lu.solve(&residual)?;
            }
            centre = s.rows(0, n).into_owned();
            solution = Some(s);
        }
        let s = solution?;
        if !s.iter().all(|v| v.is_finite()) {
            return None;
        }
        let point = s.rows(0, n).into_owned();
        // `H x + f + A_W' mu = 0` with the rows unsigned: an upper side's multiplier is
        // non-negative, a lower side's non-positive, an equality's free.
        let mu = s.rows(n, k);
        let floor = -DUAL_TOL * mu.amax().max(1.0);
        let dual_feasible = ws
            .members
            .iter()
            .zip(mu.iter())
            .all(|(c, &m)| c.side == Side::Equal || c.side.sign() * m >= floor);
        (dual_feasible && self.violation(&point) <= PRIMAL_TOL).then_some(point)
    }
}
