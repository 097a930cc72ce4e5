//! Signal binding: the spec's declared signals → the model's inputs, disturbances, outputs
//! and states, by name, with units compared through `check`'s unit table. A mismatch is a
//! diagnostic at the declaration.

use nalgebra::DVector;

use crate::hir::{Role, SignalId, Spec};
use crate::model::Quantity;
use crate::units::same_unit;

use super::error::MpcError;
use super::model::PredictionModel;
use super::predict::PredictorRow;
use super::settings::MpcSettings;

/// Where each spec signal comes from.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Binding {
    /// The spec's inputs (decision variables), in declaration order.
    pub inputs: Vec<BoundInput>,
    /// The spec's disturbances.
    pub disturbances: Vec<BoundDisturbance>,
    /// Every predicted signal (outputs and states), in declaration order.
    pub predicted: Vec<PredictedBinding>,
}

/// A spec input and its model column.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct BoundInput {
    /// The spec signal.
    pub signal: SignalId,
    /// Its column of `B` and `D`.
    pub model: usize,
    /// Declared range intersected with the settings' limit.
    pub bounds: (f64, f64),
    /// Non-strict thresholds of the predicates on this input alone, sorted.
    pub thresholds: Vec<f64>,
}

impl BoundInput {
    /// The input to apply for a solver value (see [`super::controller::snap`]).
    pub fn snap(&self, u: f64) -> f64 {
        super::controller::snap(u, self.bounds, &self.thresholds)
    }
}

/// A spec disturbance and its model column.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct BoundDisturbance {
    /// The spec signal.
    pub signal: SignalId,
    /// Its column of `E` (and index in the forecast).
    pub model: usize,
}

/// How the measured value of a predicted signal is obtained at the current sample.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum Measure {
    /// Weights over the measured (unlifted) state: a Koopman predictor's outputs are what the
    /// plant measures, not their reconstruction from the lift.
    Raw(Vec<f64>),
    /// `c . x + g` of the model's state.
    Model {
        /// The row.
        c: DVector<f64>,
        /// The offset.
        g: f64,
    },
    /// An output with feedthrough (`D` row not zero): it depends on the input of the same
    /// sample, so it is predicted at `k` too and measured once the input is applied.
    Feedthrough,
}

/// A signal the model predicts.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct PredictedBinding {
    /// The spec signal.
    pub signal: SignalId,
    /// Whether it is a spec `output` (else a `state`).
    pub is_output: bool,
    /// Its index among the predicted bindings (and the dense predictor's rows).
    pub index: usize,
    /// The model's map to it.
    pub row: PredictorRow,
    /// How it is measured.
    pub measure: Measure,
}

impl Binding {
    /// The model column of each spec input, in the spec's order.
    pub fn input_columns(&self) -> Vec<usize> {
        self.inputs.iter().map(|i| i.model).collect()
    }

    /// The predictor rows of the predicted signals.
    pub fn rows(&self) -> Vec<PredictorRow> {
        self.predicted.iter().map(|p| p.row.clone()).collect()
    }
}

fn names(list: &[Quantity]) -> String {
    if list.is_empty() {
        return "none".to_owned();
    }
    list.iter()
        .map(|q| format!("`{}`", q.name))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Binds every signal of `spec` to `model`.
pub(crate) fn bind(
    spec: &Spec,
    model: &PredictionModel,
    settings: &MpcSettings,
) -> Result<Binding, MpcError> {
    let linear = model.linear();
    let sig = linear.signals();
    let m = linear.matrices();
    let mut inputs = Vec::new();
    let mut disturbances = Vec::new();
    let mut predicted_raw = Vec::new();
    for (id, s) in spec.signal_ids() {
        let err = |problem: String, help: String| MpcError::Binding {
            name: s.name.clone(),
            problem,
            help,
            at: s.span,
        };
        let check_unit = |what: &str, q: &Quantity| {
            if same_unit(s.unit.as_deref(), &q.unit) {
                Ok(())
            } else {
                Err(err(
                    format!(
                        "is in `{}` but the model's {what} is in `{}`",
                        s.unit.as_deref().unwrap_or(""),
                        q.unit
                    ),
                    format!("declare it as `{} : {}`", s.name, q.unit),
                ))
            }
        };
        match s.role {
            Role::Input => {
                let Some(col) = sig.inputs.iter().position(|q| q.name == s.name) else {
                    return Err(err(
                        "is not an input of the model".to_owned(),
                        format!("the model's inputs are {}", names(&sig.inputs)),
                    ));
                };
                if let Some(q) = sig.inputs.get(col) {
                    check_unit("input", q)?;
                }
                let limit = settings.input_limits.iter().find(|l| l.input == s.name);
                let bounds = match (s.range, limit) {
                    (Some(r), Some(l)) => (r.lo.max(l.lo), r.hi.min(l.hi)),
                    (Some(r), None) => (r.lo, r.hi),
                    (None, Some(l)) => (l.lo, l.hi),
                    (None, None) => {
                        return Err(MpcError::UnboundedInput {
                            name: s.name.clone(),
                            at: s.span,
                        });
                    }
                };
                inputs.push((id, col, bounds));
            }
            Role::Disturbance => {
                let Some(col) = sig.disturbances.iter().position(|q| q.name == s.name) else {
                    return Err(err(
                        "is not a disturbance of the model".to_owned(),
                        format!("the model's disturbances are {}", names(&sig.disturbances)),
                    ));
                };
                if let Some(q) = sig.disturbances.get(col) {
                    check_unit("disturbance", q)?;
                }
                disturbances.push(BoundDisturbance {
                    signal: id,
                    model: col,
                });
            }
            Role::Output | Role::State => {
                if let Some(o) = sig.outputs.iter().position(|q| q.name == s.name) {
                    if let Some(q) = sig.outputs.get(o) {
                        check_unit("output", q)?;
                    }
                    predicted_raw.push((id, s.role == Role::Output, Target::Output(o)));
                } else if let Some(x) = sig.states.iter().position(|q| q.name == s.name) {
                    if let Some(q) = sig.states.get(x) {
                        check_unit("state", q)?;
                    }
                    predicted_raw.push((id, s.role == Role::Output, Target::State(x)));
                } else {
                    return Err(err(
                        "is neither an output nor a state of the model".to_owned(),
                        format!(
                            "the model's outputs are {}; its states are {}",
                            names(&sig.outputs),
                            names(&sig.states)
                        ),
                    ));
                }
            }
        }
    }
    if inputs.is_empty() {
        return Err(MpcError::NoInput);
    }
    if let Some(q) = sig
        .inputs
        .iter()
        .enumerate()
        .find(|(col, _)| !inputs.iter().any(|(_, c, _)| c == col))
        .map(|(_, q)| q)
    {
        return Err(MpcError::UndeclaredModelInput {
            name: q.name.clone(),
        });
    }
    let n = linear.state_dim();
    let predicted = predicted_raw
        .into_iter()
        .enumerate()
        .map(|(index, (signal, is_output, target))| {
            let (row, measure) = match target {
                Target::Output(o) => {
                    let c = m.c.row(o).transpose();
                    let d: Vec<f64> = inputs
                        .iter()
                        .map(|(_, col, _)| m.d.get((o, *col)).copied().unwrap_or(0.0))
                        .collect();
                    let g = m.g.get(o).copied().unwrap_or(0.0);
                    let measure = match model.lifting() {
                        Some(l) => Measure::Raw(l.measure.get(o).cloned().unwrap_or_default()),
                        None if d.iter().any(|&v| v != 0.0) => Measure::Feedthrough,
                        None => Measure::Model { c: c.clone(), g },
                    };
                    (PredictorRow { c, d, g }, measure)
                }
                Target::State(x) => {
                    let mut c = DVector::zeros(n);
                    if let Some(v) = c.get_mut(x) {
                        *v = 1.0;
                    }
                    let measure = Measure::Model {
                        c: c.clone(),
                        g: 0.0,
                    };
                    (
                        PredictorRow {
                            c,
                            d: vec![0.0; inputs.len()],
                            g: 0.0,
                        },
                        measure,
                    )
                }
            };
            PredictedBinding {
                signal,
                is_output,
                index,
                row,
                measure,
            }
        })
        .collect();
    Ok(Binding {
        inputs: inputs
            .into_iter()
            .map(|(signal, model, bounds)| BoundInput {
                signal,
                model,
                bounds,
                thresholds: Vec::new(),
            })
            .collect(),
        disturbances,
        predicted,
    })
}

/// What a predicted spec signal is in the model.
enum Target {
    Output(usize),
    State(usize),
}
