//! Dense (condensed) prediction for the receding horizon: a linear predictor
//! `z+ = A z + B_u u + B_d w + o`, `s = c_s z` → per-step affine expressions of every predicted
//! signal in the input columns, and the [`TrajectorySource`] the encoder reads them from.
//!
//! The step-invariant part (`c_s A^m`, `c_s A^m B_u`, `c_s A^m B_d`, `c_s A^m o` for
//! `m < Np`) is computed once per run ([`DensePredictor::new`]); a step only needs
//! `c_s A^i z_0` for its lifted state, so the MILP never grows with the lifted dimension and a
//! step costs `Np` dot products of length `N` per predicted signal.

use nalgebra::{DMatrix, DVector};

use crate::hir::SignalId;
use crate::milp::model::{LinExpr, MilpModel, Origin, VarId};
use crate::milp::source::{SampleValue, TrajectorySource};
use crate::span::Span;

use super::error::MpcError;

/// A linear predictor in the form the controller needs, whatever it was fitted as.
#[derive(Clone, Debug, PartialEq)]
pub struct LinearModel {
    /// `A`, N x N.
    pub a: DMatrix<f64>,
    /// `B_u`, N.
    pub b_u: DVector<f64>,
    /// `B_d`, N.
    pub b_d: DVector<f64>,
    /// Affine offset, N (zero for a pure Koopman predictor).
    pub offset: DVector<f64>,
}

impl LinearModel {
    /// The model of a fitted predictor (a missing offset is zero).
    pub fn of(predictor: &crate::koopman::Predictor) -> Self {
        LinearModel {
            a: predictor.a.clone(),
            b_u: predictor.b_u.clone(),
            b_d: predictor.b_d.clone(),
            offset: predictor
                .offset
                .clone()
                .unwrap_or_else(|| DVector::zeros(predictor.a.nrows())),
        }
    }
}

/// The precomputed dense prediction of some signals over `Np` samples.
#[derive(Clone, Debug)]
pub struct DensePredictor {
    horizon: usize,
    /// Per predicted signal: `c A^i` for `i = 1..=Np` (rows), and the Markov parameters.
    signals: Vec<PredictedSignal>,
}

#[derive(Clone, Debug)]
struct PredictedSignal {
    signal: SignalId,
    /// `c A^i`, i = 1..=Np.
    free: Vec<DVector<f64>>,
    /// `c A^m B_u`, m = 0..Np-1.
    g_u: Vec<f64>,
    /// `c A^m B_d`, m = 0..Np-1.
    g_d: Vec<f64>,
    /// `c A^m o`, m = 0..Np-1.
    g_o: Vec<f64>,
}

impl DensePredictor {
    /// Precomputes the prediction of each `(signal, c)` (c: the row of the output map that
    /// gives the signal from the lifted state) over `horizon` samples.
    pub fn new(
        model: &LinearModel,
        outputs: &[(SignalId, DVector<f64>)],
        horizon: usize,
    ) -> Result<Self, MpcError> {
        let n = model.a.nrows();
        let shape_ok = model.a.ncols() == n
            && model.b_u.len() == n
            && model.b_d.len() == n
            && model.offset.len() == n
            && outputs.iter().all(|(_, c)| c.len() == n);
        if !shape_ok {
            return Err(MpcError::Predictor {
                message: format!(
                    "inconsistent predictor shapes: A is {}x{}, B_u {}, B_d {}, offset {}",
                    model.a.nrows(),
                    model.a.ncols(),
                    model.b_u.len(),
                    model.b_d.len(),
                    model.offset.len()
                ),
            });
        }
        let at = model.a.transpose();
        let signals = outputs
            .iter()
            .map(|(signal, c)| {
                // Row vectors are kept as columns: r_m = (c A^m)^T = (A^T)^m c^T.
                let mut r = c.clone();
                let mut g_u = Vec::with_capacity(horizon);
                let mut g_d = Vec::with_capacity(horizon);
                let mut g_o = Vec::with_capacity(horizon);
                let mut free = Vec::with_capacity(horizon);
                for _ in 0..horizon {
                    g_u.push(r.dot(&model.b_u));
                    g_d.push(r.dot(&model.b_d));
                    g_o.push(r.dot(&model.offset));
                    r = &at * &r;
                    free.push(r.clone());
                }
                PredictedSignal {
                    signal: *signal,
                    free,
                    g_u,
                    g_d,
                    g_o,
                }
            })
            .collect();
        Ok(DensePredictor { horizon, signals })
    }

    /// The prediction horizon `Np`.
    pub fn horizon(&self) -> usize {
        self.horizon
    }

    /// The predicted signals, in the order given to [`DensePredictor::new`].
    pub fn signals(&self) -> impl Iterator<Item = SignalId> + '_ {
        self.signals.iter().map(|s| s.signal)
    }

    /// The affine expressions of every predicted signal at offsets `i = 1..=Np` for lifted
    /// state `z0`, inputs `u_cols[j]` and disturbances `w[j]` (j = 0..Np-1).
    pub fn expressions(
        &self,
        z0: &DVector<f64>,
        u_cols: &[VarId],
        w: &[f64],
    ) -> Vec<(SignalId, Vec<LinExpr>)> {
        self.signals
            .iter()
            .map(|p| {
                let exprs = p
                    .free
                    .iter()
                    .enumerate()
                    .map(|(i0, row)| {
                        // Offset i = i0 + 1 depends on inputs j = 0..=i0 through g_{i0 - j}.
                        let mut e = LinExpr::constant(row.dot(z0));
                        for j in 0..=i0 {
                            let m = i0 - j;
                            let gu = p.g_u.get(m).copied().unwrap_or(0.0);
                            let gd = p.g_d.get(m).copied().unwrap_or(0.0);
                            let go = p.g_o.get(m).copied().unwrap_or(0.0);
                            if let Some(&u) = u_cols.get(j) {
                                e.add_term(u, gu);
                            }
                            e.add_constant(gd * w.get(j).copied().unwrap_or(0.0) + go);
                        }
                        e
                    })
                    .collect();
                (p.signal, exprs)
            })
            .collect()
    }
}

/// The values of one signal the encoder may ask for at step `k`.
#[derive(Clone, Debug)]
pub(crate) enum SignalPlan {
    /// A decision: known history before `k`, columns for `k .. k + Np`, then beyond horizon.
    Decision {
        history: Vec<f64>,
        columns: Vec<VarId>,
    },
    /// Measured up to `k` (inclusive), predicted for `k + 1 ..= k + Np`.
    Predicted {
        history: Vec<f64>,
        predicted: Vec<LinExpr>,
    },
    /// Known at every sample (a constant forecast).
    Forecast(f64),
    /// Pseudo-signal: a column after `k`, another (or a constant) up to `k`.
    Split {
        past: SampleValue,
        future: SampleValue,
    },
    /// Pseudo-signal: the tightening of output predicates, `0` up to `k` (measured samples are
    /// judged by the spec as written), `constant + per_step * min(j - k, cap)` after `k`.
    Tightening {
        constant: f64,
        per_step: f64,
        cap: u32,
    },
}

/// The trajectory source of one receding-horizon step.
#[derive(Clone, Debug)]
pub(crate) struct StepSource {
    pub(crate) k: u32,
    /// Indexed by [`SignalId`]; `None` for a signal the spec declares but nothing provides.
    pub(crate) plans: Vec<Option<SignalPlan>>,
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
            SignalPlan::Forecast(v) => SampleValue::Known(*v),
            SignalPlan::Decision { history, columns } => match j.checked_sub(self.k) {
                None => known(history, j),
                Some(i) => columns
                    .get(i as usize)
                    .map_or(SampleValue::BeyondHorizon, |&c| {
                        SampleValue::Affine(LinExpr::term(c, 1.0))
                    }),
            },
            SignalPlan::Predicted { history, predicted } => match j.checked_sub(self.k) {
                None | Some(0) => known(history, j),
                Some(i) => predicted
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
            } => match j.checked_sub(self.k) {
                None | Some(0) => SampleValue::Known(0.0),
                Some(i) => SampleValue::Known(tightening(*constant, *per_step, i.min(*cap))),
            },
        }
    }
}

/// The tightening of an output predicate `depth` samples ahead of the current step:
/// `constant + per_step * depth` (robust MPC's depth-growing constraint tightening).
pub(crate) fn tightening(constant: f64, per_step: f64, depth: u32) -> f64 {
    constant + per_step * f64::from(depth)
}

/// Adds the input columns `u_k .. u_{k+Np-1}` to `model`.
pub(crate) fn add_input_columns(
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
    use super::*;

    /// y = x for the scalar system x+ = 0.5 x + u + 0.1 w + 0.2: the dense expressions equal
    /// simulation.
    #[test]
    fn dense_equals_simulation() {
        let model = LinearModel {
            a: DMatrix::from_element(1, 1, 0.5),
            b_u: DVector::from_element(1, 1.0),
            b_d: DVector::from_element(1, 0.1),
            offset: DVector::from_element(1, 0.2),
        };
        let dp = DensePredictor::new(&model, &[(SignalId(0), DVector::from_element(1, 1.0))], 4)
            .unwrap();
        let mut m = MilpModel::new();
        let cols = add_input_columns(&mut m, "u", SignalId(1), 0, 4, (0.0, 1.0), Span::default());
        let z0 = DVector::from_element(1, 2.0);
        let w = [3.0; 4];
        let exprs = dp.expressions(&z0, &cols, &w);
        let us = [1.0, 0.0, 0.5, 0.25];
        let mut x = 2.0;
        for (i, e) in exprs[0].1.iter().enumerate() {
            x = 0.5 * x + us[i] + 0.3 + 0.2;
            assert!((e.eval(&us).unwrap() - x).abs() < 1e-12);
        }
    }
}
