//! The iterations: an [`ActiveSet`] and a start → a [`QpOutcome`]. The outer loop is the
//! proximal-point method (re-centre `x_c` at each subproblem's solution until it stops
//! moving); each subproblem is strictly convex and solved by the dual active-set iterations
//! of [`ActiveSet::inner`]: add the most violated constraint, or step the multipliers towards
//! the working set's dual optimum and drop the one that blocks, and along a direction of
//! linear dependence either drop a constraint or certify the infeasibility.

use nalgebra::DVector;

use super::factor::{Member, Side, Working, backward, forward};
use super::{
    ActiveSet, ActiveSetError, CERTIFICATE_TOL, DUAL_TOL, MAX_PROX_ITERATIONS, PRIMAL_TOL,
    PROX_ROUNDING, PROX_STEP_TOL, QpOutcome, WORKING_SET_TOL, WarmStart,
};

/// How one strictly convex (proximal) subproblem ended.
enum Inner {
    Optimal,
    Infeasible,
}

impl ActiveSet {
    /// Solves the QP with its current row bounds, from `warm` (a related solve's working set
    /// and point) when given, and polishes the point by the working set's KKT system.
    pub fn solve(&self, warm: Option<&WarmStart>) -> Result<QpOutcome, ActiveSetError> {
        self.solve_with(warm, true)
    }

    /// [`ActiveSet::solve`], with the final KKT polish only when `polish`: a
    /// branch-and-bound node needs a bound and a point to round, not the last digits, and
    /// the polish's `(n + k)`-square LU costs more than a warm-started solve.
    pub fn solve_with(
        &self,
        warm: Option<&WarmStart>,
        polish: bool,
    ) -> Result<QpOutcome, ActiveSetError> {
        let n = self.num_columns();
        let m = self.qp.lo.len();
        let mut iterations = 0;
        let mut x_c = WarmStart::centre(warm, n);
        let mut d = self.offsets(&x_c);
        let (mut ws, mut in_set) = self.seed(warm, &d)?;
        // Each proximal iteration may add and drop every constraint a few times; more means
        // cycling.
        let per_iteration = 10 * (n + m) + 100;
        for _ in 0..MAX_PROX_ITERATIONS {
            let limit = iterations + per_iteration;
            match self.inner(&mut ws, &mut in_set, &d, &mut iterations, limit)? {
                Inner::Infeasible => return Ok(QpOutcome::Infeasible { iterations }),
                Inner::Optimal => {}
            }
            let x = self.primal(&ws, &d);
            let moved = (&x - &x_c).amax();
            let size = x.amax().max(1.0);
            if moved <= PROX_STEP_TOL * size + PROX_ROUNDING * d.1.amax() {
                let (x, polished) = if polish {
                    self.polish(&ws, x)
                } else {
                    (x, false)
                };
                let objective = self.objective(&x);
                return Ok(QpOutcome::Solved {
                    warm: WarmStart::of(&ws, x.clone()),
                    x,
                    objective,
                    polished,
                    iterations,
                });
            }
            x_c = x;
            d = self.offsets(&x_c);
        }
        Err(ActiveSetError::IterationLimit { iterations })
    }

    /// Whether the dependent direction of `c` on the working set (`s_c M_c = sum z_j s_j M_j`,
    /// no inequality with `z_j > 0`) is a Farkas certificate of infeasibility in the original
    /// rows: `y_j = -z_j / |M_j|`, `y_c = 1 / |M_c|`, and `sum y s a = 0`, `sum y s b < 0`.
    fn certifies(&self, ws: &Working, z: &[f64], c: Member) -> bool {
        let n = self.num_columns();
        let scale = |m: Member| self.image_norm(m.row);
        let terms = ws
            .members
            .iter()
            .zip(z)
            .map(|(&m, &zj)| (m, -zj / scale(m)))
            .chain(std::iter::once((c, 1.0 / scale(c))));
        let mut combo = DVector::zeros(n);
        let (mut size, mut rhs, mut rhs_size) = (0.0, 0.0, 0.0);
        for (m, y) in terms {
            let sign = m.side.sign();
            let bound = match m.side {
                Side::Upper | Side::Equal => self.qp.hi.get(m.row),
                Side::Lower => self.qp.lo.get(m.row),
            }
            .copied()
            .unwrap_or(0.0);
            combo.axpy(y * sign, &self.qp.rows.row(m.row).transpose(), 1.0);
            size += y.abs() * self.norms.get(m.row).copied().unwrap_or(1.0);
            rhs += y * sign * bound;
            rhs_size += y.abs() * bound.abs().max(1.0);
        }
        combo.amax() <= CERTIFICATE_TOL * size && rhs <= -CERTIFICATE_TOL * rhs_size
    }

    /// The working set's unconstrained dual optimum `G lambda* = -d_W`.
    fn dual_optimum(&self, ws: &Working, d: &(DVector<f64>, DVector<f64>)) -> Vec<f64> {
        let rhs: Vec<f64> = ws.members.iter().map(|&c| -self.offset(d, c)).collect();
        let y: Vec<f64> = forward(&ws.l, &rhs)
            .iter()
            .zip(&ws.dd)
            .map(|(y, dj)| y / dj)
            .collect();
        backward(&ws.l, &y)
    }

    /// The most violated constraint outside the working set at the working set's point (in
    /// unit-row units), if any is violated beyond [`PRIMAL_TOL`].
    fn most_violated(
        &self,
        ws: &Working,
        in_set: &[bool],
        d: &(DVector<f64>, DVector<f64>),
    ) -> Option<Member> {
        // `A x = A L^{-T} v - A u`: a triangular solve and a sparse product instead of the
        // images of every row, and only for the rows outside the working set (its own rows
        // hold at its point) that have a side.
        let w = self.lift(&self.v_of(ws));
        let mut best: Option<(f64, Member)> = None;
        for (row, (&aui, &norm)) in d.0.iter().zip(&self.norms).enumerate() {
            let (lo, hi) = (
                self.qp.lo.get(row).copied().unwrap_or(f64::NEG_INFINITY),
                self.qp.hi.get(row).copied().unwrap_or(f64::INFINITY),
            );
            if in_set.get(row) != Some(&false) || !(lo.is_finite() || hi.is_finite()) {
                continue;
            }
            let ax = self.row_dot(row, &w) - aui;
            let sides = [(ax - hi, hi, Side::Upper), (lo - ax, lo, Side::Lower)];
            for (excess, bound, side) in sides {
                if !bound.is_finite() {
                    continue;
                }
                let scaled = excess / norm;
                // `ax` is a difference of two terms as large as `A u`: its rounding floor.
                let tol =
                    PRIMAL_TOL * (bound / norm).abs().max(1.0) + PROX_ROUNDING * aui.abs() / norm;
                if scaled > tol && best.is_none_or(|(b, _)| scaled > b) {
                    best = Some((scaled, Member { row, side }));
                }
            }
        }
        best.map(|(_, c)| c)
    }

    /// One strictly convex subproblem from the working set `ws` (dual feasible: every
    /// inequality multiplier is non-negative).
    fn inner(
        &self,
        ws: &mut Working,
        in_set: &mut [bool],
        d: &(DVector<f64>, DVector<f64>),
        iterations: &mut usize,
        limit: usize,
    ) -> Result<Inner, ActiveSetError> {
        loop {
            *iterations += 1;
            if *iterations > limit {
                return Err(ActiveSetError::IterationLimit {
                    iterations: *iterations,
                });
            }
            let star = self.dual_optimum(ws, d);
            let floor = -DUAL_TOL * star.iter().fold(1.0, |m: f64, s| m.max(s.abs()));
            let negative = ws
                .members
                .iter()
                .zip(&star)
                .any(|(c, &s)| c.side != Side::Equal && s < floor);
            if negative {
                // Step from the dual feasible multipliers towards the optimum; the first
                // inequality multiplier to reach zero leaves.
                let mut alpha = 1.0;
                let mut block = None;
                for (j, ((c, &l), &s)) in ws.members.iter().zip(&ws.lambda).zip(&star).enumerate() {
                    let p = s - l;
                    if c.side != Side::Equal && p < 0.0 {
                        let ratio = (-l / p).max(0.0);
                        if ratio < alpha || block.is_none() && ratio <= alpha {
                            alpha = ratio;
                            block = Some(j);
                        }
                    }
                }
                for (l, &s) in ws.lambda.iter_mut().zip(&star) {
                    *l += alpha * (s - *l);
                }
                if let Some(j) = block {
                    if let Some(c) = ws.members.get(j)
                        && let Some(slot) = in_set.get_mut(c.row)
                    {
                        *slot = false;
                    }
                    Self::remove(ws, j);
                }
                continue;
            }
            ws.lambda = star;
            let Some(c) = self.most_violated(ws, in_set, d) else {
                // The working set's own constraints are not re-checked above: check that the
                // factorisation still solves them (a near-dependent row that slipped past
                // the pivot test shows here), and give up rather than return a wrong point.
                let v = self.v_of(ws);
                let residual = ws
                    .members
                    .iter()
                    .map(|&c| {
                        let d_c = self.offset(d, c);
                        let mv = self.image(c.row).map_or(0.0, |i| i.unit.dot(&v));
                        (mv * c.side.sign() - d_c).abs() / d_c.abs().max(1.0)
                    })
                    .fold(0.0, f64::max);
                if residual > WORKING_SET_TOL {
                    return Err(ActiveSetError::Inaccurate { residual });
                }
                return Ok(Inner::Optimal);
            };
            // Add `c`, stepping along dependent directions until it fits.
            let mut lambda_c = 0.0;
            loop {
                match self.add(ws, c) {
                    Ok(()) => {
                        ws.lambda.push(lambda_c);
                        if let Some(slot) = in_set.get_mut(c.row) {
                            *slot = true;
                        }
                        break;
                    }
                    Err(dep) => {
                        let mut t = f64::INFINITY;
                        let mut block = None;
                        for (j, ((cj, &l), &z)) in
                            ws.members.iter().zip(&ws.lambda).zip(&dep.z).enumerate()
                        {
                            if cj.side != Side::Equal && z > 0.0 {
                                let ratio = l / z;
                                if ratio < t {
                                    t = ratio;
                                    block = Some(j);
                                }
                            }
                        }
                        let Some(j) = block else {
                            return if self.certifies(ws, &dep.z, c) {
                                Ok(Inner::Infeasible)
                            } else {
                                Err(ActiveSetError::Uncertified)
                            };
                        };
                        for (l, &z) in ws.lambda.iter_mut().zip(&dep.z) {
                            *l -= t * z;
                        }
                        lambda_c += t;
                        if let Some(cj) = ws.members.get(j)
                            && let Some(slot) = in_set.get_mut(cj.row)
                        {
                            *slot = false;
                        }
                        Self::remove(ws, j);
                        *iterations += 1;
                        if *iterations > limit {
                            return Err(ActiveSetError::IterationLimit {
                                iterations: *iterations,
                            });
                        }
                    }
                }
            }
        }
    }
}
