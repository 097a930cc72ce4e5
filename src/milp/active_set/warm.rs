//! Where a solve starts and what it hands on: a related solve's [`WarmStart`] (its working set,
//! multipliers and point) and the QP's current bounds → the first proximal centre and the
//! first working set (the equalities, then the warm start's inequalities whose sides still
//! exist); and a finished working set → the [`WarmStart`] of the next solve.
//!
//! Why a warm start is dual feasible: the least-distance problem's dual has only sign
//! constraints, so any non-negative multipliers on any independent set of constraints are a
//! valid start, whatever bounds moved since.

use nalgebra::DVector;

use super::factor::{Member, Side, Working};
use super::{ActiveSet, ActiveSetError, PRIMAL_TOL};

/// The working set a solve ended with and its point: the start of a related solve.
#[derive(Clone, Debug, PartialEq)]
pub struct WarmStart {
    /// Inequality constraints of the working set: (row, upper side?) with its multiplier.
    pub(super) active: Vec<(usize, bool, f64)>,
    /// The solution (the first proximal centre of the next solve).
    pub(super) x: DVector<f64>,
}

impl WarmStart {
    /// The start that the working set `ws` and its point `x` give a related solve: the
    /// inequalities with their multipliers (the equalities are added again from the QP).
    pub(super) fn of(ws: &Working, x: DVector<f64>) -> Self {
        let active = ws
            .members
            .iter()
            .zip(&ws.lambda)
            .filter(|(c, _)| c.side != Side::Equal)
            .map(|(c, &l)| (c.row, c.side == Side::Upper, l))
            .collect();
        WarmStart { active, x }
    }

    /// The first proximal centre of a solve of `n` columns: the warm start's point, or the
    /// origin without one (or when its point has another length).
    pub(super) fn centre(warm: Option<&WarmStart>, n: usize) -> DVector<f64> {
        let mut x_c = warm.map_or_else(|| DVector::zeros(n), |w| w.x.clone());
        if x_c.len() != n {
            x_c = DVector::zeros(n);
        }
        x_c
    }
}

impl ActiveSet {
    /// The working set a solve starts from, for the proximal centre whose offsets are `d`,
    /// and which rows it holds: every independent equality with a zero multiplier, then the
    /// inequalities of `warm` with their multipliers. A dependent equality that contradicts
    /// the others is [`ActiveSetError::Uncertified`].
    pub(super) fn seed(
        &self,
        warm: Option<&WarmStart>,
        d: &(DVector<f64>, DVector<f64>),
    ) -> Result<(Working, Vec<bool>), ActiveSetError> {
        let m = self.qp.lo.len();
        let mut ws = Working::default();
        // Equalities first, while the working set holds nothing else: a dependent equality is
        // then redundant or contradictory, never a reason to drop another constraint.
        let mut in_set = vec![false; m];
        for row in 0..m {
            if self.qp.lo.get(row) == self.qp.hi.get(row)
                && self.qp.hi.get(row).is_some_and(|h| h.is_finite())
            {
                let c = Member {
                    row,
                    side: Side::Equal,
                };
                match self.add(&mut ws, c) {
                    Ok(()) => {
                        ws.lambda.push(0.0);
                        if let Some(s) = in_set.get_mut(row) {
                            *s = true;
                        }
                    }
                    Err(dep) => {
                        // Redundant if the equality's offset is the combination's.
                        let combo: f64 = dep
                            .z
                            .iter()
                            .zip(&ws.members)
                            .map(|(z, &mj)| z * self.offset(d, mj))
                            .sum();
                        let gap = self.offset(d, c) - combo;
                        // Contradictory equalities are rare and not certified here: the
                        // caller's other solver decides.
                        if gap.abs() > PRIMAL_TOL * self.offset(d, c).abs().max(1.0) {
                            return Err(ActiveSetError::Uncertified);
                        }
                    }
                }
            }
        }
        if let Some(w) = warm {
            for &(row, upper, lambda) in &w.active {
                let side = if upper { Side::Upper } else { Side::Lower };
                let bound = match side {
                    Side::Upper => self.qp.hi.get(row),
                    _ => self.qp.lo.get(row),
                };
                // A warm constraint whose side vanished (a moved bound) is left out.
                if in_set.get(row) != Some(&false) || !bound.is_some_and(|b| b.is_finite()) {
                    continue;
                }
                if self.add(&mut ws, Member { row, side }).is_ok() {
                    ws.lambda.push(lambda.max(0.0));
                    if let Some(s) = in_set.get_mut(row) {
                        *s = true;
                    }
                }
            }
        }
        Ok((ws, in_set))
    }
}
