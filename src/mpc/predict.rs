//! The condensed (dense) prediction of a [`LinearModel`] over the receding horizon: predicted
//! signals as affine expressions in the input columns ([`DensePredictor`]), and the
//! [`TrajectorySource`] the encoder reads a step's signals from.
//!
//! The step-invariant part (`c A^m`, `c A^m B`, `c A^m E`, `c A^m f` for `m < Np`, per
//! predicted row `c`) is computed once per controller ([`DensePredictor::new`]); a step only
//! needs `c A^i z_0` for its state, so the MILP never grows with the state dimension and a
//! step costs `Np` dot products of length `n` per predicted signal.

use nalgebra::DVector;

use crate::hir::SignalId;
use crate::milp::model::{LinExpr, MilpModel, Origin, VarId};
use crate::milp::source::{SampleValue, TrajectorySource};
use crate::model::LinearModel;
use crate::span::Span;

/// One predicted signal `y = c . x + d . u + g` of a model (`d` over the predictor's input
/// order).
#[derive(Clone, Debug, PartialEq)]
pub struct PredictorRow {
    /// Over the model's states.
    pub c: DVector<f64>,
    /// Over the inputs, in the order given to [`DensePredictor::new`].
    pub d: Vec<f64>,
    /// The offset.
    pub g: f64,
}

/// The precomputed dense prediction of some rows of a model over `Np` samples.
#[derive(Clone, Debug)]
pub struct DensePredictor {
    horizon: usize,
    rows: Vec<PredictedRow>,
}

#[derive(Clone, Debug)]
struct PredictedRow {
    /// The row itself (for the value at the current sample).
    row: PredictorRow,
    /// `c A^i`, i = 1..=Np.
    free: Vec<DVector<f64>>,
    /// `c A^m B_j` for m = 0..Np-1, per input j (in the given order).
    g_u: Vec<Vec<f64>>,
    /// `c A^m E_d` for m = 0..Np-1, per disturbance d (model order).
    g_d: Vec<Vec<f64>>,
    /// `c A^m f`, m = 0..Np-1.
    g_o: Vec<f64>,
}

impl DensePredictor {
    /// Precomputes the prediction of each of `rows` over `horizon` samples, the inputs being
    /// the model's columns `inputs` in that order.
    pub fn new(
        model: &LinearModel,
        inputs: &[usize],
        rows: &[PredictorRow],
        horizon: usize,
    ) -> Self {
        let m = model.matrices();
        let at = m.a.transpose();
        let rows = rows
            .iter()
            .map(|row| {
                // Row vectors are kept as columns: r_m = (c A^m)^T = (A^T)^m c^T.
                let mut r = row.c.clone();
                let mut g_u = Vec::with_capacity(horizon);
                let mut g_d = Vec::with_capacity(horizon);
                let mut g_o = Vec::with_capacity(horizon);
                let mut free = Vec::with_capacity(horizon);
                for _ in 0..horizon {
                    g_u.push(inputs.iter().map(|&j| r.dot(&m.b.column(j))).collect());
                    g_d.push(m.e.column_iter().map(|e| r.dot(&e)).collect());
                    g_o.push(r.dot(&m.f));
                    r = &at * &r;
                    free.push(r.clone());
                }
                PredictedRow {
                    row: row.clone(),
                    free,
                    g_u,
                    g_d,
                    g_o,
                }
            })
            .collect();
        DensePredictor { horizon, rows }
    }

    /// The prediction horizon `Np`.
    pub fn horizon(&self) -> usize {
        self.horizon
    }

    /// The affine expressions of every row at offsets `i = 1..=Np` for state `z0`, input
    /// columns `u_cols[j][i]` (input j, offset i = 0..Np-1) and disturbance forecasts
    /// `w[d][i]`. Feedthrough at offset `Np` uses the last planned input (held).
    pub fn expressions(
        &self,
        z0: &DVector<f64>,
        u_cols: &[Vec<VarId>],
        w: &[Vec<f64>],
    ) -> Vec<Vec<LinExpr>> {
        let last_input = u_cols
            .first()
            .map_or(self.horizon, Vec::len)
            .saturating_sub(1);
        self.rows
            .iter()
            .map(|p| {
                p.free
                    .iter()
                    .enumerate()
                    .map(|(i0, row)| {
                        // Offset i = i0 + 1 depends on inputs j = 0..=i0 through g_{i0 - j}.
                        let mut e = LinExpr::constant(row.dot(z0));
                        for j in 0..=i0 {
                            let m = i0 - j;
                            if let Some(gu) = p.g_u.get(m) {
                                for (cols, g) in u_cols.iter().zip(gu) {
                                    if let Some(&u) = cols.get(j) {
                                        e.add_term(u, *g);
                                    }
                                }
                            }
                            let mut c = p.g_o.get(m).copied().unwrap_or(0.0);
                            if let Some(gd) = p.g_d.get(m) {
                                for (series, g) in w.iter().zip(gd) {
                                    c += g * series.get(j).copied().unwrap_or(0.0);
                                }
                            }
                            e.add_constant(c);
                        }
                        // At offset Np: the input decided there (an open-loop plan to the
                        // run's end), else the last planned one, held.
                        add_feedthrough(&mut e, &p.row, u_cols, (i0 + 1).min(last_input));
                        e
                    })
                    .collect()
            })
            .collect()
    }

    /// The expression of row `index` at the current sample: `c . z0 + d . u_k + g`.
    pub fn current(&self, index: usize, z0: &DVector<f64>, u_cols: &[Vec<VarId>]) -> LinExpr {
        let Some(p) = self.rows.get(index) else {
            return LinExpr::new();
        };
        let mut e = LinExpr::constant(p.row.c.dot(z0));
        add_feedthrough(&mut e, &p.row, u_cols, 0);
        e
    }
}

/// Adds `d . u_offset + g` (nothing for a row without feedthrough or offset).
fn add_feedthrough(e: &mut LinExpr, row: &PredictorRow, u_cols: &[Vec<VarId>], offset: usize) {
    for (cols, &d) in u_cols.iter().zip(&row.d) {
        if d != 0.0
            && let Some(&u) = cols.get(offset)
        {
            e.add_term(u, d);
        }
    }
    if row.g != 0.0 {
        e.add_constant(row.g);
    }
}

/// The values of one signal the encoder may ask for at step `k`.
#[derive(Clone, Debug)]
pub enum SignalPlan {
    /// A decision: known history before `k`, columns for `k .. k + Np`, then beyond horizon.
    Decision {
        /// Applied values at samples `0..k`.
        history: Vec<f64>,
        /// Columns for samples `k ..`.
        columns: Vec<VarId>,
    },
    /// Measured before `k` (and at `k` unless `current` is given), predicted for
    /// `k + 1 ..= k + Np`.
    Predicted {
        /// Measured values at samples `0..=k` (or `0..k` with `current`).
        history: Vec<f64>,
        /// The value at `k` when it depends on the decision (feedthrough).
        current: Option<LinExpr>,
        /// Samples `k + 1 ..`.
        predicted: Vec<LinExpr>,
    },
    /// Realised before `k`, forecast for `k .. k + Np - 1`, then beyond the horizon.
    Forecast {
        /// Realised values at samples `0..k`.
        history: Vec<f64>,
        /// Samples `k ..`.
        forecast: Vec<f64>,
    },
    /// Pseudo-signal: a column after `k`, another (or a constant) up to `k`.
    Split {
        /// Samples `..= k`.
        past: SampleValue,
        /// Samples `k + 1 ..`.
        future: SampleValue,
    },
    /// Pseudo-signal: the tightening of output predicates, `0` up to `k` (measured samples are
    /// judged by the spec as written), `constant + per_step * min(j - k, cap)` after `k`.
    Tightening {
        /// The margin.
        constant: f64,
        /// Its growth per sample of depth.
        per_step: f64,
        /// The depth where the growth stops.
        cap: u32,
        /// Added at depth `i` (`1 ..`): entry `i - 1`, the last one held beyond.
        per_depth: Vec<f64>,
    },
}

/// The trajectory source of one receding-horizon step: what each signal is at every sample.
#[derive(Clone, Debug)]
pub struct StepSource {
    /// The current sample.
    pub k: u32,
    /// Indexed by [`SignalId`]; `None` for a signal the spec declares but nothing provides.
    pub plans: Vec<Option<SignalPlan>>,
}

impl TrajectorySource for StepSource {
    fn sample(&self, signal: SignalId, j: u32) -> SampleValue {
        let Some(Some(plan)) = self.plans.get(signal.index()) else {
            return SampleValue::Missing;
        };
        let known = |h: &[f64], j: u32| {
            h.get(j as usize)
                .map_or(SampleValue::Missing, |&v| SampleValue::Known(v))
        };
        match plan {
            SignalPlan::Forecast { history, forecast } => match j.checked_sub(self.k) {
                None => known(history, j),
                Some(i) => forecast
                    .get(i as usize)
                    .map_or(SampleValue::BeyondHorizon, |&v| SampleValue::Known(v)),
            },
            SignalPlan::Decision { history, columns } => match j.checked_sub(self.k) {
                None => known(history, j),
                Some(i) => columns
                    .get(i as usize)
                    .map_or(SampleValue::BeyondHorizon, |&c| {
                        SampleValue::Affine(LinExpr::term(c, 1.0))
                    }),
            },
            SignalPlan::Predicted {
                history,
                current,
                predicted,
            } => match (j.checked_sub(self.k), current) {
                (None, _) | (Some(0), None) => known(history, j),
                (Some(0), Some(e)) => SampleValue::Affine(e.clone()),
                (Some(i), _) => predicted
                    .get(i as usize - 1)
                    .map_or(SampleValue::BeyondHorizon, |e| {
                        SampleValue::Affine(e.clone())
                    }),
            },
            SignalPlan::Split { past, future } => {
                if j <= self.k {
                    past.clone()
                } else {
                    future.clone()
                }
            }
            SignalPlan::Tightening {
                constant,
                per_step,
                cap,
                per_depth,
            } => match j.checked_sub(self.k) {
                None | Some(0) => SampleValue::Known(0.0),
                Some(i) => SampleValue::Known(
                    tightening(*constant, *per_step, i.min(*cap)) + depth_margin(per_depth, i),
                ),
            },
        }
    }

    /// The last sample a declared signal has a value at. The pseudo-signals (`Split`,
    /// `Tightening`) have values at every sample, but a program adds them only to predicates
    /// on a declared output or state (`ir::Program::add_pseudo_signal`), which are beyond
    /// the horizon after it.
    fn last_known(&self) -> Option<u32> {
        let len = |n: usize| u32::try_from(n).unwrap_or(u32::MAX);
        let last = self
            .plans
            .iter()
            .flatten()
            .filter_map(|plan| match plan {
                SignalPlan::Decision { columns, .. } => Some(len(columns.len())),
                SignalPlan::Forecast { forecast, .. } => Some(len(forecast.len())),
                // Samples `k + 1 ..= k + len`: one further than the others' `k .. k + len`.
                SignalPlan::Predicted { predicted, .. } => {
                    Some(len(predicted.len()).saturating_add(1))
                }
                SignalPlan::Split { .. } | SignalPlan::Tightening { .. } => None,
            })
            .max()
            .unwrap_or(0);
        // `k + last` is past the last value of each (`k + len` for `k .. k + len - 1`);
        // samples before `k` are history, known or missing, never beyond.
        Some(self.k.saturating_add(last).saturating_sub(1).max(self.k))
    }
}

/// The tightening of an output predicate `depth` samples ahead of the current step:
/// `constant + per_step * depth` (robust MPC's depth-growing constraint tightening).
pub(crate) fn tightening(constant: f64, per_step: f64, depth: u32) -> f64 {
    constant + per_step * f64::from(depth)
}

/// The per-depth tightening at `depth >= 1`: entry `depth - 1` of `per_depth`, its last entry
/// beyond, `0` when empty.
pub(crate) fn depth_margin(per_depth: &[f64], depth: u32) -> f64 {
    let i = (depth.max(1) - 1) as usize;
    per_depth
        .get(i)
        .or(per_depth.last())
        .copied()
        .unwrap_or(0.0)
}

/// Adds the input columns `u_k .. u_{k+Np-1}` of one input `signal` (named `name`, bounded
/// by `bounds`, declared at `span`) to `model`.
pub fn add_input_columns(
    model: &mut MilpModel,
    name: &str,
    signal: SignalId,
    k: u32,
    horizon: usize,
    bounds: (f64, f64),
    span: Span,
) -> Vec<VarId> {
    (0..horizon)
        .map(|i| {
            let sample = k + u32::try_from(i).unwrap_or(u32::MAX - k);
            model.add_signal_var(
                format!("{name}_{sample}"),
                (signal, sample),
                bounds.0,
                bounds.1,
                Origin {
                    span,
                    sample: Some(sample),
                    ..Origin::default()
                },
            )
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use nalgebra::DMatrix;

    use super::*;
    use crate::model::{Matrices, ModelSignals, Quantity};

    /// y = x for the scalar system x+ = 0.5 x + u + 0.1 w + 0.2: the dense expressions equal
    /// simulation.
    #[test]
    fn dense_equals_simulation() {
        let q = |n: &str| vec![Quantity::new(n, "")];
        let model = LinearModel::new(
            1.0,
            ModelSignals {
                inputs: q("u"),
                states: q("x"),
                outputs: q("y"),
                disturbances: q("w"),
            },
            Matrices {
                a: DMatrix::from_element(1, 1, 0.5),
                b: DMatrix::from_element(1, 1, 1.0),
                e: DMatrix::from_element(1, 1, 0.1),
                f: DVector::from_element(1, 0.2),
                c: DMatrix::from_element(1, 1, 1.0),
                d: DMatrix::zeros(1, 1),
                g: DVector::zeros(1),
            },
        )
        .unwrap();
        let row = PredictorRow {
            c: DVector::from_element(1, 1.0),
            d: vec![0.0],
            g: 0.0,
        };
        let dp = DensePredictor::new(&model, &[0], &[row], 4);
        let mut m = MilpModel::new();
        let cols = add_input_columns(&mut m, "u", SignalId(1), 0, 4, (0.0, 1.0), Span::default());
        let z0 = DVector::from_element(1, 2.0);
        let w = vec![vec![3.0; 4]];
        let exprs = dp.expressions(&z0, &[cols], &w);
        let us = [1.0, 0.0, 0.5, 0.25];
        let mut x = 2.0;
        for (i, e) in exprs[0].iter().enumerate() {
            x = 0.5 * x + us[i] + 0.3 + 0.2;
            assert!((e.eval(&us).unwrap() - x).abs() < 1e-12);
        }
    }
}
