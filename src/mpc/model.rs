//! What the controller predicts with: a [`LinearModel`], optionally behind a lifting (a
//! Koopman predictor) → [`PredictionModel`].

use nalgebra::DVector;

use crate::koopman::{KoopmanError, Lifting, Predictor};
use crate::model::{LinearModel, Quantity};

/// A linear model and, for a Koopman predictor, the lifting from the measured state to the
/// model's state. Built from a [`LinearModel`] or a [`Predictor`] (`Into`).
#[derive(Clone, Debug, PartialEq)]
pub struct PredictionModel {
    linear: LinearModel,
    lifting: Option<Lifting>,
}

impl PredictionModel {
    /// A model whose state is measured as it is (no lifting).
    pub fn linear_model(linear: LinearModel) -> Self {
        PredictionModel {
            linear,
            lifting: None,
        }
    }

    /// A lifted model: the state measured is `lifting`'s, the model's state is its lift.
    pub fn lifted(linear: LinearModel, lifting: Lifting) -> Self {
        PredictionModel {
            linear,
            lifting: Some(lifting),
        }
    }

    /// The linear model (over lifted states for a Koopman predictor).
    pub fn linear(&self) -> &LinearModel {
        &self.linear
    }

    /// The lifting, if any.
    pub fn lifting(&self) -> Option<&Lifting> {
        self.lifting.as_ref()
    }

    /// The quantities of a [`crate::Measurement`]'s state: the lifting's (plant) states, or
    /// the model's states.
    pub fn measured_states(&self) -> &[Quantity] {
        match &self.lifting {
            Some(l) => &l.states,
            None => &self.linear.signals().states,
        }
    }

    /// The length of a measured state.
    pub fn measured_dim(&self) -> usize {
        self.measured_states().len()
    }

    /// The model's state for a measured state: its lift, or itself.
    pub fn lift(&self, x: &[f64]) -> Result<DVector<f64>, KoopmanError> {
        match &self.lifting {
            Some(l) => l.lift(x),
            None => Ok(DVector::from_column_slice(x)),
        }
    }
}

impl From<LinearModel> for PredictionModel {
    fn from(linear: LinearModel) -> Self {
        PredictionModel::linear_model(linear)
    }
}

impl From<&LinearModel> for PredictionModel {
    fn from(linear: &LinearModel) -> Self {
        PredictionModel::linear_model(linear.clone())
    }
}

impl From<Predictor> for PredictionModel {
    fn from(p: Predictor) -> Self {
        let (linear, lifting) = p.into_parts();
        PredictionModel::lifted(linear, lifting)
    }
}

impl From<&Predictor> for PredictionModel {
    fn from(p: &Predictor) -> Self {
        PredictionModel::lifted(p.model().clone(), p.lifting().clone())
    }
}

impl From<&PredictionModel> for PredictionModel {
    fn from(p: &PredictionModel) -> Self {
        p.clone()
    }
}
