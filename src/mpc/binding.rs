//! Signal binding: the spec's declared signals → the plant's and the predictor's quantities,
//! by name, with units checked. A mismatch is a diagnostic at the declaration.

use nalgebra::DVector;

use crate::hir::{Role, SignalId, Spec};
use crate::koopman::Predictor;
use crate::plant::Plant;

use super::error::MpcError;

/// Where each spec signal comes from.
#[derive(Clone, Debug, PartialEq)]
pub struct Binding {
    /// The spec's input (the decision variable): exactly one.
    pub input: SignalId,
    /// The spec's disturbance, if it declares one.
    pub disturbance: Option<SignalId>,
    /// Every predicted signal (outputs and states) with the row that maps the lifted state to
    /// it (`c_plant^T C` for the output, a row of `C` for a state) and how to read it from a
    /// plant state vector (weights over the plant's states).
    pub predicted: Vec<PredictedBinding>,
}

/// A signal the predictor predicts and the plant measures.
#[derive(Clone, Debug, PartialEq)]
pub struct PredictedBinding {
    /// The spec signal.
    pub signal: SignalId,
    /// Whether it is the spec's `output` (else a `state`).
    pub is_output: bool,
    /// Lifted state → signal.
    pub lifted_row: DVector<f64>,
    /// Plant state → signal (weights per plant state).
    pub plant_weights: Vec<f64>,
}

impl PredictedBinding {
    /// The signal's value for a plant state.
    pub fn measure(&self, x: &[f64]) -> f64 {
        self.plant_weights.iter().zip(x).map(|(w, v)| w * v).sum()
    }
}

/// Units that mean the same thing: the spec writes canonical symbols, files may spell them
/// differently.
fn same_unit(spec: Option<&str>, other: &str) -> bool {
    let canon = |u: &str| -> String {
        match u.trim() {
            "°C" | "degC" | "celsius" | "C" => "degC".to_owned(),
            other => other.to_owned(),
        }
    };
    match spec {
        Some(u) => canon(u) == canon(other),
        // A unitless spec signal binds to anything: the spec has nothing to check.
        None => true,
    }
}

/// Binds every signal of `spec` to `plant` and `predictor`.
pub fn bind(spec: &Spec, plant: &Plant, predictor: &Predictor) -> Result<Binding, MpcError> {
    let mut input = None;
    let mut disturbance = None;
    let mut predicted = Vec::new();
    for (index, s) in spec.signals.iter().enumerate() {
        let id = SignalId(u32::try_from(index).unwrap_or(u32::MAX));
        let err = |problem: String, help: String| MpcError::Binding {
            name: s.name.clone(),
            problem,
            help,
            at: s.span,
        };
        let check_unit = |what: &str, unit: &str| {
            if same_unit(s.unit.as_deref(), unit) {
                Ok(())
            } else {
                Err(err(
                    format!(
                        "is in `{}` but the {what} is in `{unit}`",
                        s.unit.as_deref().unwrap_or("")
                    ),
                    format!("declare it as `{} : {unit}`", s.name),
                ))
            }
        };
        match s.role {
            Role::Input => {
                let p = plant.input();
                if s.name != p.name || s.name != predictor.input.name {
                    return Err(err(
                        format!("is not the plant's input `{}`", p.name),
                        format!("rename the input to `{}`", p.name),
                    ));
                }
                check_unit("plant's input", &p.unit)?;
                check_unit("predictor's input", &predictor.input.unit)?;
                if input.replace(id).is_some() {
                    return Err(err(
                        "is a second input; the controller has one".to_owned(),
                        "declare one `input`".to_owned(),
                    ));
                }
            }
            Role::Disturbance => {
                let p = plant.disturbance();
                if s.name != p.name {
                    return Err(err(
                        format!("is not the plant's disturbance `{}`", p.name),
                        format!("rename it to `{}`", p.name),
                    ));
                }
                check_unit("plant's disturbance", &p.unit)?;
                disturbance = Some(id);
            }
            Role::Output => {
                let p = plant.output();
                if s.name != p.variable.name || s.name != predictor.output.name {
                    return Err(err(
                        format!("is not the plant's output `{}`", p.variable.name),
                        format!("rename the output to `{}`", p.variable.name),
                    ));
                }
                check_unit("plant's output", &p.variable.unit)?;
                check_unit("predictor's output", &predictor.output.unit)?;
                let weights = DVector::from_column_slice(&predictor.output.coefficients);
                if weights.len() != predictor.c.nrows() {
                    return Err(MpcError::Predictor {
                        message: format!(
                            "the output map has {} weights for {} states",
                            weights.len(),
                            predictor.c.nrows()
                        ),
                    });
                }
                let row = predictor.c.transpose() * weights;
                predicted.push(PredictedBinding {
                    signal: id,
                    is_output: true,
                    lifted_row: row,
                    plant_weights: p.coefficients.clone(),
                });
            }
            Role::State => {
                let Some(i) = plant.states().iter().position(|v| v.name == s.name) else {
                    let names: Vec<&str> = plant.states().iter().map(|v| v.name.as_str()).collect();
                    return Err(err(
                        "is not a state of the plant".to_owned(),
                        format!("the plant's states are {}", names.join(", ")),
                    ));
                };
                let unit = plant
                    .states()
                    .get(i)
                    .map(|v| v.unit.clone())
                    .unwrap_or_default();
                check_unit("plant's state", &unit)?;
                let Some(pi) = predictor.state_names.iter().position(|n| *n == s.name) else {
                    return Err(err(
                        "is not a state of the predictor".to_owned(),
                        "fit the predictor on this plant".to_owned(),
                    ));
                };
                let row = predictor.c.row(pi).transpose();
                let mut weights = vec![0.0; plant.dim()];
                if let Some(w) = weights.get_mut(i) {
                    *w = 1.0;
                }
                predicted.push(PredictedBinding {
                    signal: id,
                    is_output: false,
                    lifted_row: row,
                    plant_weights: weights,
                });
            }
        }
    }
    let Some(input) = input else {
        return Err(MpcError::NoInput);
    };
    Ok(Binding {
        input,
        disturbance,
        predicted,
    })
}
