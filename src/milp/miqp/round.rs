//! Rounding without a QP solve: a node's relaxed point in, the point with its integer columns
//! rounded (and whether that breaks a row), or the column to branch on, out.

use super::{Branching, INTEGRALITY_TOL, NodeBounds};
use crate::milp::model::MilpModel;

/// A rounded point is accepted when every row holding an integer column is met to this
/// tolerance, relative to `max(1, |bound|)`: HiGHS's default primal feasibility tolerance.
pub const ROW_TOL: f64 = 1e-7;

/// Which rows hold each integer column, for rounding without a QP solve, and each integer
/// column's sample (for [`Branching::EarliestSample`]).
pub(super) struct Rounding {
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
    pub(super) fn new(model: &MilpModel, cols: Vec<usize>, branching: Branching) -> Self {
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
    pub(super) fn round(&self, bounds: &NodeBounds, x: &[f64]) -> Vec<f64> {
        let mut out = x.to_vec();
        for (&j, &(lo, hi)) in self.cols.iter().zip(bounds) {
            if let Some(v) = out.get_mut(j) {
                *v = v.round().clamp(lo, hi);
            }
        }
        out
    }

    /// Bounds fixing every integer column at its rounded value in `x`, clamped to `bounds`.
    pub(super) fn fixed_at(&self, bounds: &NodeBounds, x: &[f64]) -> NodeBounds {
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
    pub(super) fn feasible(&self, model: &MilpModel, point: &[f64], only: Option<usize>) -> bool {
        let lists: Vec<&Vec<usize>> = match only {
            Some(k) => self.rows_of.get(k).into_iter().collect(),
            None => self.rows_of.iter().collect(),
        };
        lists.into_iter().flatten().all(|&r| {
            model
                .rows()
                .get(r)
                .is_some_and(|row| row.meets(point, ROW_TOL))
        })
    }

    /// The integer column to branch on at `x`: by the branching rule among those whose
    /// rounding alone breaks one of their rows (a column that can be rounded without touching
    /// the rest of the solution only costs nodes), else among all fractional ones; `None` if
    /// `x` is integral.
    pub(super) fn branching_column(&self, model: &MilpModel, x: &[f64]) -> Option<(usize, f64)> {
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
    pub(super) fn pick<'a>(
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
