//! What a simulated closed loop drives: a [`Plant`] (an ODE integrated over each period) or a
//! [`LinearModel`] stepped exactly (a user's model as its own plant, `stlc mpc --model M`
//! without `--plant`). The loop ([`super::run_closed_loop`]) sees only [`SimulatedPlant`].

use nalgebra::DVector;

use super::error::ExperimentError;
use crate::model::{LinearModel, Quantity};
use crate::plant::{Plant, PlantStep, Variable};

/// A plant the closed loop can step: its signals by name and unit, its outputs at a sample,
/// and one zero-order-hold period.
pub trait SimulatedPlant {
    /// The plant's name, for reports.
    fn name(&self) -> &str;
    /// States, in the order of a state vector.
    fn states(&self) -> Vec<Quantity>;
    /// Inputs, in the order of an input vector.
    fn inputs(&self) -> Vec<Quantity>;
    /// Disturbances, in the order of a disturbance vector.
    fn disturbances(&self) -> Vec<Quantity>;
    /// Outputs, in the order of [`SimulatedPlant::outputs_of`].
    fn outputs(&self) -> Vec<Quantity>;
    /// The outputs at state `x` with inputs `u` applied.
    fn outputs_of(&self, x: &[f64], u: &[f64]) -> Vec<f64>;
    /// Checks an initial state against the plant's length and declared ranges.
    fn check_state(&self, x: &[f64]) -> Result<(), ExperimentError>;
    /// One period of `period_s` seconds from `x` with `u` and `w` held; `step` is the
    /// closed-loop sample, for errors.
    fn advance(
        &self,
        x: &[f64],
        u: &[f64],
        w: &[f64],
        period_s: f64,
        step: usize,
    ) -> Result<PlantStep, ExperimentError>;
}

fn quantities(variables: &[Variable]) -> Vec<Quantity> {
    variables
        .iter()
        .map(|v| Quantity::new(v.name.clone(), v.unit.clone()))
        .collect()
}

impl SimulatedPlant for Plant {
    fn name(&self) -> &str {
        Plant::name(self)
    }

    fn states(&self) -> Vec<Quantity> {
        quantities(Plant::states(self))
    }

    fn inputs(&self) -> Vec<Quantity> {
        quantities(Plant::inputs(self))
    }

    fn disturbances(&self) -> Vec<Quantity> {
        quantities(Plant::disturbances(self))
    }

    fn outputs(&self) -> Vec<Quantity> {
        Plant::outputs(self)
            .iter()
            .map(|o| Quantity::new(o.variable.name.clone(), o.variable.unit.clone()))
            .collect()
    }

    fn outputs_of(&self, x: &[f64], u: &[f64]) -> Vec<f64> {
        Plant::outputs_of(self, x, u)
    }

    fn check_state(&self, x: &[f64]) -> Result<(), ExperimentError> {
        if x.len() != self.dim() {
            return Err(ExperimentError::InitialStateLength {
                expected: self.dim(),
                found: x.len(),
            });
        }
        Plant::check_state(self, x).map_err(|e| ExperimentError::InitialStateRange(Box::new(e)))
    }

    fn advance(
        &self,
        x: &[f64],
        u: &[f64],
        w: &[f64],
        period_s: f64,
        step: usize,
    ) -> Result<PlantStep, ExperimentError> {
        self.step_signals(x, u, w, period_s)
            .map_err(|source| ExperimentError::Plant {
                step,
                source: Box::new(source),
            })
    }
}

/// A linear model simulated exactly: `x+ = A x + B u + E w (+ f)`, `y = C x + D u (+ g)`.
/// The model's own period is the only one it can step.
impl SimulatedPlant for LinearModel {
    fn name(&self) -> &str {
        "the model itself"
    }

    fn states(&self) -> Vec<Quantity> {
        self.signals().states.clone()
    }

    fn inputs(&self) -> Vec<Quantity> {
        self.signals().inputs.clone()
    }

    fn disturbances(&self) -> Vec<Quantity> {
        self.signals().disturbances.clone()
    }

    fn outputs(&self) -> Vec<Quantity> {
        self.signals().outputs.clone()
    }

    fn outputs_of(&self, x: &[f64], u: &[f64]) -> Vec<f64> {
        self.output(
            &DVector::from_column_slice(x),
            &DVector::from_column_slice(u),
        )
        .iter()
        .copied()
        .collect()
    }

    fn check_state(&self, x: &[f64]) -> Result<(), ExperimentError> {
        if x.len() == self.state_dim() {
            Ok(())
        } else {
            Err(ExperimentError::InitialStateLength {
                expected: self.state_dim(),
                found: x.len(),
            })
        }
    }

    fn advance(
        &self,
        x: &[f64],
        u: &[f64],
        w: &[f64],
        period_s: f64,
        step: usize,
    ) -> Result<PlantStep, ExperimentError> {
        if (period_s - self.period_s()).abs() > PERIOD_TOLERANCE * self.period_s() {
            return Err(ExperimentError::ModelPeriod {
                step,
                period_s,
                model_s: self.period_s(),
            });
        }
        let u = DVector::from_column_slice(u);
        let next = self.step(
            &DVector::from_column_slice(x),
            &u,
            &DVector::from_column_slice(w),
        );
        if let Some(i) = next.iter().position(|v| !v.is_finite()) {
            return Err(ExperimentError::ModelDiverged {
                step,
                state: self
                    .signals()
                    .states
                    .get(i)
                    .map(|q| q.name.clone())
                    .unwrap_or_default(),
            });
        }
        // A discrete model has no trajectory between samples: its extremes over the period
        // are those at its two ends.
        let before = self.outputs_of(x, u.as_slice());
        let after = self.outputs_of(next.as_slice(), u.as_slice());
        let outputs_min: Vec<f64> = before.iter().zip(&after).map(|(a, b)| a.min(*b)).collect();
        let outputs_max = before.iter().zip(&after).map(|(a, b)| a.max(*b)).collect();
        Ok(PlantStep {
            x: next.iter().copied().collect(),
            outputs_min,
            outputs_max,
        })
    }
}

/// Relative tolerance within which the loop's period is the model's own.
const PERIOD_TOLERANCE: f64 = 1e-9;
