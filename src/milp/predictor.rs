//! The dense (condensed) linear-predictor source: `z+ = A z + B_u u + B_d w + offset`,
//! `y = C z` → predicted outputs affine in the input columns.
//!
//! Input: a [`LinearPredictor`] (nalgebra matrices), which signals are its inputs, disturbances
//! and outputs, and per step the known lifted state `z0` at absolute sample `k0`, the
//! disturbance forecast and the known history before `k0`. Output: a [`PredictedTrajectory`]
//! (a [`TrajectorySource`]) whose input columns `<u>_<k>` are in the model and whose outputs
//! are [`LinExpr`]s in those columns. The lifted state never becomes a column, so the MILP does
//! not grow with the lifted dimension. The Markov parameters `C A^l B_u` are computed once per
//! [`DensePredictor`] and reused at every step.

use nalgebra::{DMatrix, DVector};

use crate::hir::SignalId;
use crate::ir::Program;

use super::error::PredictorShape;
use super::model::{LinExpr, MilpModel, Origin, VarId};
use super::source::{History, SampleValue, TrajectorySource};

/// A discrete-time linear predictor `z+ = A z + B_u u + B_d w + offset`, `y = C z`.
#[derive(Clone, Debug, PartialEq)]
pub struct LinearPredictor {
    /// State matrix, `n×n`.
    pub a: DMatrix<f64>,
    /// Input matrix, `n×m`.
    pub b_u: DMatrix<f64>,
    /// Disturbance matrix, `n×p` (`n×0` without disturbances).
    pub b_d: DMatrix<f64>,
    /// Output matrix, `q×n`.
    pub c: DMatrix<f64>,
    /// Affine term, `n`, if any.
    pub offset: Option<DVector<f64>>,
}

impl LinearPredictor {
    /// A single-input, single-disturbance predictor from column vectors (the shape of
    /// `koopman::Predictor`'s `b_u` and `b_d`); `c` maps the lifted state to the outputs.
    pub fn from_vectors(
        a: DMatrix<f64>,
        b_u: &DVector<f64>,
        b_d: &DVector<f64>,
        c: DMatrix<f64>,
        offset: Option<DVector<f64>>,
    ) -> Self {
        LinearPredictor {
            a,
            b_u: DMatrix::from_column_slice(b_u.len(), 1, b_u.as_slice()),
            b_d: DMatrix::from_column_slice(b_d.len(), 1, b_d.as_slice()),
            c,
            offset,
        }
    }
}

/// Which spec signals the predictor's inputs, disturbances and outputs are, in matrix order.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PredictorSignals {
    /// One per column of `b_u`.
    pub inputs: Vec<SignalId>,
    /// One per column of `b_d`.
    pub disturbances: Vec<SignalId>,
    /// One per row of `c`.
    pub outputs: Vec<SignalId>,
}

/// A predictor prepared for a horizon: the Markov parameters are computed once.
#[derive(Clone, Debug)]
pub struct DensePredictor {
    predictor: LinearPredictor,
    signals: PredictorSignals,
    horizon: u32,
    /// `C A^l B_u` for `l = 0 .. horizon`, each `q×m`.
    markov: Vec<DMatrix<f64>>,
}

/// The per-step data of a receding-horizon solve.
#[derive(Clone, Debug)]
pub struct PredictorStep<'a> {
    /// Absolute sample of the current state.
    pub k0: u32,
    /// The lifted state at `k0`.
    pub z0: &'a DVector<f64>,
    /// Per disturbance signal (in [`PredictorSignals::disturbances`] order), its forecast for
    /// samples `k0, k0 + 1, ...`; at least `horizon` values each.
    pub disturbance: &'a [Vec<f64>],
    /// Known samples before `k0` (the measured past).
    pub history: History,
    /// Bounds of each input column (in [`PredictorSignals::inputs`] order); `None`: the
    /// declared ranges.
    pub input_bounds: Option<&'a [(f64, f64)]>,
}

fn check(
    what: &'static str,
    found: (usize, usize),
    expected: (usize, usize),
) -> Result<(), PredictorShape> {
    if found == expected {
        Ok(())
    } else {
        Err(PredictorShape {
            what,
            expected: format!("{}×{}", expected.0, expected.1),
            found: format!("{}×{}", found.0, found.1),
        })
    }
}

impl DensePredictor {
    /// Checks the shapes and computes the Markov parameters for `horizon` input steps.
    pub fn new(
        predictor: LinearPredictor,
        signals: PredictorSignals,
        horizon: u32,
    ) -> Result<Self, PredictorShape> {
        let n = predictor.a.nrows();
        check("a", predictor.a.shape(), (n, n))?;
        check("b_u", predictor.b_u.shape(), (n, signals.inputs.len()))?;
        check(
            "b_d",
            predictor.b_d.shape(),
            (n, signals.disturbances.len()),
        )?;
        check("c", predictor.c.shape(), (signals.outputs.len(), n))?;
        if let Some(off) = &predictor.offset {
            check("offset", off.shape(), (n, 1))?;
        }
        let mut markov = Vec::with_capacity(horizon as usize);
        let mut power_b = predictor.b_u.clone();
        for _ in 0..horizon {
            markov.push(&predictor.c * &power_b);
            power_b = &predictor.a * power_b;
        }
        Ok(DensePredictor {
            predictor,
            signals,
            horizon,
            markov,
        })
    }

    /// Number of input steps (outputs are predicted for `horizon + 1` samples).
    pub fn horizon(&self) -> u32 {
        self.horizon
    }

    /// The signals of the predictor.
    pub fn signals(&self) -> &PredictorSignals {
        &self.signals
    }

    /// Adds the input columns `<u>_<k0 + i>`, `i < horizon`, to `model` and predicts the
    /// outputs for samples `k0 ..= k0 + horizon`.
    pub fn trajectory(
        &self,
        model: &mut MilpModel,
        program: &Program,
        step: PredictorStep<'_>,
    ) -> Result<PredictedTrajectory, PredictorShape> {
        let p = &self.predictor;
        let n = p.a.nrows();
        check("z0", step.z0.shape(), (n, 1))?;
        if step.disturbance.len() != self.signals.disturbances.len() {
            return Err(PredictorShape {
                what: "disturbance forecast",
                expected: format!("{} signals", self.signals.disturbances.len()),
                found: format!("{} signals", step.disturbance.len()),
            });
        }
        if let Some(short) = step
            .disturbance
            .iter()
            .find(|f| f.len() < self.horizon as usize)
        {
            return Err(PredictorShape {
                what: "disturbance forecast",
                expected: format!("{} samples", self.horizon),
                found: format!("{} samples", short.len()),
            });
        }
        if let Some(b) = step.input_bounds {
            if b.len() != self.signals.inputs.len() {
                return Err(PredictorShape {
                    what: "input bounds",
                    expected: format!("{} inputs", self.signals.inputs.len()),
                    found: format!("{} inputs", b.len()),
                });
            }
        }
        let inputs = self.add_inputs(model, program, &step);
        // Free response: s_{j+1} = A s_j + B_d w_j + offset, y_j = C s_j + forced response.
        let mut free = step.z0.clone();
        let mut outputs: Vec<Vec<LinExpr>> = vec![Vec::new(); self.signals.outputs.len()];
        for j in 0..=self.horizon {
            let y_free = &p.c * &free;
            for (o, exprs) in outputs.iter_mut().enumerate() {
                let mut e = LinExpr::constant(y_free.get(o).copied().unwrap_or(0.0));
                for (i, h) in self.markov.iter().take(j as usize).rev().enumerate() {
                    // markov[j-1-i] multiplies u_i.
                    for (input, cols) in inputs.iter().enumerate() {
                        if let (Some(&var), Some(&coef)) = (cols.1.get(i), h.get((o, input))) {
                            e.add_term(var, coef);
                        }
                    }
                }
                exprs.push(e);
            }
            if j < self.horizon {
                let w = DVector::from_iterator(
                    step.disturbance.len(),
                    step.disturbance
                        .iter()
                        .map(|f| f.get(j as usize).copied().unwrap_or(0.0)),
                );
                let mut next = &p.a * &free + &p.b_d * w;
                if let Some(off) = &p.offset {
                    next += off;
                }
                free = next;
            }
        }
        Ok(PredictedTrajectory {
            k0: step.k0,
            horizon: self.horizon,
            inputs,
            outputs: self.signals.outputs.iter().copied().zip(outputs).collect(),
            disturbances: self
                .signals
                .disturbances
                .iter()
                .copied()
                .zip(step.disturbance.iter().cloned())
                .collect(),
            history: step.history,
        })
    }

    fn add_inputs(
        &self,
        model: &mut MilpModel,
        program: &Program,
        step: &PredictorStep<'_>,
    ) -> Vec<(SignalId, Vec<VarId>)> {
        self.signals
            .inputs
            .iter()
            .enumerate()
            .map(|(index, &signal)| {
                let decl = program.signal(signal);
                let declared = decl
                    .and_then(|s| s.range)
                    .map_or((f64::NEG_INFINITY, f64::INFINITY), |r| (r.lo, r.hi));
                let (lo, hi) = step
                    .input_bounds
                    .and_then(|b| b.get(index).copied())
                    .unwrap_or(declared);
                let name = decl.map_or_else(|| format!("u{index}"), |s| s.name.clone());
                let span = decl.map(|s| s.span).unwrap_or_default();
                let cols = (0..self.horizon)
                    .map(|i| {
                        let k = step.k0.saturating_add(i);
                        model.add_signal_var(
                            format!("{name}_{k}"),
                            (signal, k),
                            lo,
                            hi,
                            Origin {
                                span,
                                sample: Some(k),
                                ..Origin::default()
                            },
                        )
                    })
                    .collect();
                (signal, cols)
            })
            .collect()
    }
}

/// Predicted trajectory of one step: a [`TrajectorySource`] plus what the MPC needs for its cost.
#[derive(Clone, Debug)]
pub struct PredictedTrajectory {
    k0: u32,
    horizon: u32,
    inputs: Vec<(SignalId, Vec<VarId>)>,
    outputs: Vec<(SignalId, Vec<LinExpr>)>,
    disturbances: Vec<(SignalId, Vec<f64>)>,
    history: History,
}

impl PredictedTrajectory {
    /// Absolute sample of the first predicted step.
    pub fn k0(&self) -> u32 {
        self.k0
    }

    /// The column of input `signal` at step `i` (absolute sample `k0 + i`), `i < horizon`.
    pub fn input(&self, signal: SignalId, i: u32) -> Option<VarId> {
        self.inputs
            .iter()
            .find(|(s, _)| *s == signal)
            .and_then(|(_, cols)| cols.get(i as usize))
            .copied()
    }

    /// The predicted output `signal` at step `i` (absolute sample `k0 + i`), `i <= horizon`,
    /// affine in the input columns.
    pub fn output(&self, signal: SignalId, i: u32) -> Option<&LinExpr> {
        self.outputs
            .iter()
            .find(|(s, _)| *s == signal)
            .and_then(|(_, exprs)| exprs.get(i as usize))
    }
}

impl TrajectorySource for PredictedTrajectory {
    fn sample(&self, signal: SignalId, k: u32) -> SampleValue {
        let Some(i) = k.checked_sub(self.k0) else {
            return self
                .history
                .get(signal, k)
                .map_or(SampleValue::Missing, SampleValue::Known);
        };
        if let Some((_, cols)) = self.inputs.iter().find(|(s, _)| *s == signal) {
            return cols
                .get(i as usize)
                .map_or(SampleValue::BeyondHorizon, |&v| {
                    SampleValue::Affine(LinExpr::term(v, 1.0))
                });
        }
        if let Some((_, exprs)) = self.outputs.iter().find(|(s, _)| *s == signal) {
            return exprs
                .get(i as usize)
                .map_or(SampleValue::BeyondHorizon, |e| {
                    if e.is_constant() {
                        SampleValue::Known(e.constant_term())
                    } else {
                        SampleValue::Affine(e.clone())
                    }
                });
        }
        if let Some((_, forecast)) = self.disturbances.iter().find(|(s, _)| *s == signal) {
            return forecast
                .get(i as usize)
                .map_or(SampleValue::BeyondHorizon, |&v| SampleValue::Known(v));
        }
        if i > self.horizon {
            return SampleValue::BeyondHorizon;
        }
        SampleValue::Missing
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `z+ = 0.5 z + u + w`, `y = 2 z`, z0 = 1, w = 1: y_0 = 2, y_1 = 2 (0.5 + u_0 + 1),
    /// y_2 = 2 (0.5 (1.5 + u_0) + u_1 + 1).
    #[test]
    fn condensed_prediction_matches_hand_computation() {
        let pred = LinearPredictor {
            a: DMatrix::from_element(1, 1, 0.5),
            b_u: DMatrix::from_element(1, 1, 1.0),
            b_d: DMatrix::from_element(1, 1, 1.0),
            c: DMatrix::from_element(1, 1, 2.0),
            offset: None,
        };
        let (u, w, y) = (SignalId(0), SignalId(1), SignalId(2));
        let signals = PredictorSignals {
            inputs: vec![u],
            disturbances: vec![w],
            outputs: vec![y],
        };
        let dense = DensePredictor::new(pred, signals, 2).unwrap();
        let program = Program {
            nodes: Vec::new(),
            requirements: Vec::new(),
            end: 10,
            period_s: 1.0,
            signals: Vec::new(),
        };
        let mut model = MilpModel::new();
        let z0 = DVector::from_element(1, 1.0);
        let forecast = vec![vec![1.0, 1.0]];
        let traj = dense
            .trajectory(
                &mut model,
                &program,
                PredictorStep {
                    k0: 3,
                    z0: &z0,
                    disturbance: &forecast,
                    history: History::new(),
                    input_bounds: Some(&[(0.0, 1.0)]),
                },
            )
            .unwrap();
        let u0 = traj.input(u, 0).unwrap();
        let u1 = traj.input(u, 1).unwrap();
        assert_eq!(traj.sample(y, 3), SampleValue::Known(2.0));
        let y1 = traj.output(y, 1).unwrap();
        assert_eq!(
            (y1.constant_term(), y1.coef(u0), y1.coef(u1)),
            (3.0, 2.0, 0.0)
        );
        let y2 = traj.output(y, 2).unwrap();
        assert_eq!(
            (y2.constant_term(), y2.coef(u0), y2.coef(u1)),
            (3.5, 1.0, 2.0)
        );
        assert_eq!(traj.sample(y, 6), SampleValue::BeyondHorizon);
        assert_eq!(traj.sample(u, 5), SampleValue::BeyondHorizon);
        assert_eq!(traj.sample(w, 4), SampleValue::Known(1.0));
        assert_eq!(traj.sample(y, 2), SampleValue::Missing);
        // The program declares no signals: inputs are named by position.
        assert_eq!(model.var(u0).unwrap().name, "u0_3");
    }
}
