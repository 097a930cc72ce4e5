//! The linear predictor `z+ = A z + b_u u + b_d w (+ offset)`, `x_hat = C z`, `y = c_y . x_hat`
//! and its JSON file (schema `stlc.predictor` version 1, documented in docs/koopman.md).

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use super::data::Sampling;
use super::dictionary::{Dictionary, monomial};
use super::error::KoopmanError;
use crate::plant::Plant;

/// The schema name of predictor files.
pub const PREDICTOR_SCHEMA: &str = "stlc.predictor";
/// The schema version written and read.
pub const PREDICTOR_VERSION: u32 = 1;

/// How a predictor was obtained.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PredictorKind {
    /// Extended dynamic mode decomposition (the Koopman predictor).
    Edmd,
    /// Jacobian linearization at an equilibrium, discretized by zero-order hold.
    Linearized,
}

/// A named quantity with a unit.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Quantity {
    /// Name (`u`).
    pub name: String,
    /// Unit (`kW`).
    pub unit: String,
}

/// The output map over the (reconstructed) states: `y = coefficients . x_hat`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct OutputMap {
    /// Name (`y`).
    pub name: String,
    /// Unit (`degC`).
    pub unit: String,
    /// One weight per state.
    pub coefficients: Vec<f64>,
}

/// The plant-facing names and units a predictor carries, copied from the plant it models.
/// Every way of building a [`Predictor`] (EDMD fit, linearization) starts from the same plant
/// description, so the copy lives here once.
pub(crate) struct PlantSignature {
    /// State names.
    pub(crate) state_names: Vec<String>,
    /// State units.
    pub(crate) state_units: Vec<String>,
    /// The input.
    pub(crate) input: Quantity,
    /// The disturbance.
    pub(crate) disturbance: Quantity,
    /// The output map over the states.
    pub(crate) output: OutputMap,
}

impl PlantSignature {
    /// The names, units and output map of `plant`.
    pub(crate) fn of(plant: &Plant) -> Self {
        PlantSignature {
            state_names: plant.states().iter().map(|s| s.name.clone()).collect(),
            state_units: plant.states().iter().map(|s| s.unit.clone()).collect(),
            input: Quantity {
                name: plant.input().name.clone(),
                unit: plant.input().unit.clone(),
            },
            disturbance: Quantity {
                name: plant.disturbance().name.clone(),
                unit: plant.disturbance().unit.clone(),
            },
            output: OutputMap {
                name: plant.output().variable.name.clone(),
                unit: plant.output().variable.unit.clone(),
                coefficients: plant.output().coefficients.clone(),
            },
        }
    }
}

/// Prediction errors of the output on held-out trajectories (the plant is the truth).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Validation {
    /// Number of held-out trajectories.
    pub trajectories: usize,
    /// Periods per trajectory.
    pub steps: usize,
    /// Seed of the trajectories' initial states and inputs.
    pub seed: u64,
    /// The long horizon (periods): one MPC horizon.
    pub horizon: usize,
    /// Output error one period ahead: root mean square (output unit).
    pub one_step_rms: f64,
    /// Output error one period ahead: largest absolute value.
    pub one_step_max: f64,
    /// Output error `horizon` periods ahead (open loop from the lifted state): RMS.
    pub horizon_rms: f64,
    /// Output error `horizon` periods ahead: largest absolute value.
    pub horizon_max: f64,
}

/// The equilibrium a linearized predictor was built at.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct OperatingPoint {
    /// Equilibrium state.
    pub x: Vec<f64>,
    /// Nominal input.
    pub u: f64,
    /// Nominal disturbance.
    pub w: f64,
    /// Output at the equilibrium.
    pub y: f64,
    /// How it was chosen.
    pub choice: String,
}

/// The conditioning of one least-squares problem.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Conditioning {
    /// Rows of the regression matrix (unknowns per output row).
    pub rows: usize,
    /// Its numerical rank after row scaling.
    pub rank: usize,
    /// The rank tolerance on the singular values of the row-scaled matrix:
    /// `max(rows, samples) * eps * sigma_max` (MATLAB's and NumPy's default).
    pub rank_tolerance: f64,
    /// Largest and smallest singular value of the row-scaled matrix.
    pub sigma_max: f64,
    /// Smallest singular value of the row-scaled matrix.
    pub sigma_min: f64,
    /// Condition number of the row-scaled matrix (what the solve sees).
    pub condition_scaled: f64,
    /// Condition number of the raw matrix (what the paper's `pinv` saw).
    pub condition_raw: f64,
}

/// How a predictor was fitted: data, regression diagnostics, validation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FitInfo {
    /// The plant's name.
    pub plant: String,
    /// The sampling of generated data; `None` for data read from a file.
    pub sampling: Option<Sampling>,
    /// The data file, if any.
    pub data_file: Option<String>,
    /// Number of transitions.
    pub samples: usize,
    /// The dynamics regression `[X_lift; u; w]`.
    pub dynamics: Option<Conditioning>,
    /// The output regression `X_lift`.
    pub output: Option<Conditioning>,
    /// RMS of the lifted one-step residual `X'_lift - [A b_u b_d][X_lift; u; w]` (training).
    pub lifted_residual_rms: Option<f64>,
    /// RMS of the state reconstruction residual `X - C X_lift` (training, state units).
    pub state_residual_rms: Option<f64>,
    /// True if the disturbance was constant in the data: then `b_d w` is only identified as
    /// a bias at that value (docs/koopman.md).
    pub constant_disturbance: bool,
    /// The operating point of a linearized predictor.
    pub operating_point: Option<OperatingPoint>,
    /// Held-out validation.
    pub validation: Option<Validation>,
}

/// A linear predictor over lifted states.
#[derive(Clone, Debug, PartialEq)]
pub struct Predictor {
    /// EDMD or linearized.
    pub kind: PredictorKind,
    /// Sampling period (s).
    pub period_s: f64,
    /// State names (`x1..x6`).
    pub state_names: Vec<String>,
    /// State units.
    pub state_units: Vec<String>,
    /// The input.
    pub input: Quantity,
    /// The disturbance.
    pub disturbance: Quantity,
    /// The output map over the states.
    pub output: OutputMap,
    /// Observables as exponent vectors over the states, one per lifted coordinate.
    pub observables: Dictionary,
    /// `N x N`.
    pub a: DMatrix<f64>,
    /// Length `N`.
    pub b_u: DVector<f64>,
    /// Length `N`.
    pub b_d: DVector<f64>,
    /// `n x N`: states from lifted states.
    pub c: DMatrix<f64>,
    /// Length `N`, added every step (the linearized baseline's affine term).
    pub offset: Option<DVector<f64>>,
    /// How it was fitted.
    pub fit: FitInfo,
}

/// The file form: matrices as arrays of rows.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct PredictorFile {
    schema: String,
    version: u32,
    kind: PredictorKind,
    period_s: f64,
    state_names: Vec<String>,
    state_units: Vec<String>,
    input: Quantity,
    disturbance: Quantity,
    output: OutputMap,
    observable_names: Vec<String>,
    observables: Vec<Vec<u32>>,
    a: Vec<Vec<f64>>,
    b_u: Vec<f64>,
    b_d: Vec<f64>,
    c: Vec<Vec<f64>>,
    offset: Option<Vec<f64>>,
    fit: FitInfo,
}

fn rows_of(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    m.row_iter().map(|r| r.iter().copied().collect()).collect()
}

fn matrix_of(
    field: &'static str,
    rows: &[Vec<f64>],
    nrows: usize,
    ncols: usize,
) -> Result<DMatrix<f64>, KoopmanError> {
    if rows.len() != nrows {
        return Err(KoopmanError::Shape {
            field,
            expected: nrows,
            got: rows.len(),
        });
    }
    if let Some(bad) = rows.iter().find(|r| r.len() != ncols) {
        return Err(KoopmanError::Shape {
            field,
            expected: ncols,
            got: bad.len(),
        });
    }
    Ok(DMatrix::from_row_iterator(
        nrows,
        ncols,
        rows.iter().flatten().copied(),
    ))
}

fn vector_of(field: &'static str, v: &[f64], len: usize) -> Result<DVector<f64>, KoopmanError> {
    if v.len() != len {
        return Err(KoopmanError::Shape {
            field,
            expected: len,
            got: v.len(),
        });
    }
    Ok(DVector::from_column_slice(v))
}

impl Predictor {
    /// Number of lifted coordinates `N`.
    pub fn dim(&self) -> usize {
        self.observables.len()
    }

    /// Number of plant states `n`.
    pub fn state_dim(&self) -> usize {
        self.state_names.len()
    }

    /// `z = psi(x)`.
    pub fn lift(&self, x: &[f64]) -> Result<DVector<f64>, KoopmanError> {
        if x.len() != self.state_dim() {
            return Err(KoopmanError::StateLength {
                expected: self.state_dim(),
                got: x.len(),
            });
        }
        Ok(DVector::from_iterator(
            self.dim(),
            self.observables.observables.iter().map(|e| monomial(e, x)),
        ))
    }

    /// One prediction step `A z + b_u u + b_d w (+ offset)`.
    pub fn step(&self, z: &DVector<f64>, u: f64, w: f64) -> DVector<f64> {
        let mut next = &self.a * z + &self.b_u * u + &self.b_d * w;
        if let Some(o) = &self.offset {
            next += o;
        }
        next
    }

    /// The predicted states `C z`.
    pub fn states_of(&self, z: &DVector<f64>) -> DVector<f64> {
        &self.c * z
    }

    /// The row `c_y^T C` with `y = output_row . z`.
    pub fn output_row(&self) -> DVector<f64> {
        let cy = DVector::from_column_slice(&self.output.coefficients);
        self.c.tr_mul(&cy)
    }

    /// The predicted output `c_y . C z`.
    pub fn output_of(&self, z: &DVector<f64>) -> f64 {
        self.output_row().dot(z)
    }

    /// The predictor as JSON text (pretty-printed, stable field order).
    pub fn to_json(&self) -> Result<String, KoopmanError> {
        let file = PredictorFile {
            schema: PREDICTOR_SCHEMA.to_owned(),
            version: PREDICTOR_VERSION,
            kind: self.kind,
            period_s: self.period_s,
            state_names: self.state_names.clone(),
            state_units: self.state_units.clone(),
            input: self.input.clone(),
            disturbance: self.disturbance.clone(),
            output: self.output.clone(),
            observable_names: self.observables.names(&self.state_names),
            observables: self.observables.observables.clone(),
            a: rows_of(&self.a),
            b_u: self.b_u.iter().copied().collect(),
            b_d: self.b_d.iter().copied().collect(),
            c: rows_of(&self.c),
            offset: self.offset.as_ref().map(|o| o.iter().copied().collect()),
            fit: self.fit.clone(),
        };
        serde_json::to_string_pretty(&file).map_err(|source| KoopmanError::Json {
            path: "<memory>".to_owned(),
            source,
        })
    }

    /// Parses predictor JSON; `origin` names it in errors.
    pub fn from_json(text: &str, origin: &str) -> Result<Predictor, KoopmanError> {
        let file: PredictorFile =
            serde_json::from_str(text).map_err(|source| KoopmanError::Json {
                path: origin.to_owned(),
                source,
            })?;
        if file.schema != PREDICTOR_SCHEMA || file.version != PREDICTOR_VERSION {
            return Err(KoopmanError::Schema {
                schema: file.schema,
                version: file.version,
            });
        }
        let n = file.state_names.len();
        let big_n = file.observables.len();
        let observables = Dictionary::new(n, file.observables)?;
        if file.state_units.len() != n {
            return Err(KoopmanError::Shape {
                field: "state_units",
                expected: n,
                got: file.state_units.len(),
            });
        }
        if file.output.coefficients.len() != n {
            return Err(KoopmanError::Shape {
                field: "output.coefficients",
                expected: n,
                got: file.output.coefficients.len(),
            });
        }
        Ok(Predictor {
            kind: file.kind,
            period_s: file.period_s,
            state_names: file.state_names,
            state_units: file.state_units,
            input: file.input,
            disturbance: file.disturbance,
            output: file.output,
            observables,
            a: matrix_of("a", &file.a, big_n, big_n)?,
            b_u: vector_of("b_u", &file.b_u, big_n)?,
            b_d: vector_of("b_d", &file.b_d, big_n)?,
            c: matrix_of("c", &file.c, n, big_n)?,
            offset: file
                .offset
                .as_deref()
                .map(|o| vector_of("offset", o, big_n))
                .transpose()?,
            fit: file.fit,
        })
    }

    /// Reads a predictor file.
    pub fn load(path: &std::path::Path) -> Result<Predictor, KoopmanError> {
        let text = std::fs::read_to_string(path).map_err(|source| KoopmanError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Predictor::from_json(&text, &path.display().to_string())
    }

    /// Writes a predictor file.
    pub fn save(&self, path: &std::path::Path) -> Result<(), KoopmanError> {
        let text = self.to_json()?;
        std::fs::write(path, text + "\n").map_err(|source| KoopmanError::Io {
            path: path.display().to_string(),
            source,
        })
    }
}
