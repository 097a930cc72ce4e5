//! The Koopman predictor: a lifting `z = psi(x)` + a [`LinearModel`] over the lifted state
//! (`z+ = A z + b_u u + b_d w (+ offset)`, outputs `x_hat = C z` and `y = c_y . x_hat`), and
//! its JSON file (schema `stlc.predictor` version 1, documented in docs/koopman.md).

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use super::data::Sampling;
use super::dictionary::{Dictionary, monomial};
use super::error::KoopmanError;
use crate::model::{LinearModel, Matrices, ModelSignals, SyntaxError};
use crate::plant::Plant;

pub use crate::model::Quantity;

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
    /// The quantile of [`Validation::error_quantiles`] (e.g. 0.95), `None` in files written
    /// before they were stored.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error_quantile: Option<f64>,
    /// Per prediction depth `1 ..= horizon` (index 0 is one period ahead): that quantile of the
    /// absolute output error over every held-out window (output unit). `--margin auto`
    /// tightens each predicted sample by the value at its depth.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub error_quantiles: Vec<f64>,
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

/// The lifting of a Koopman predictor: the measured (plant) state `x` → the model's state
/// `z = psi(x)`, and how each of the model's outputs is measured on `x`.
#[derive(Clone, Debug, PartialEq)]
pub struct Lifting {
    /// The observables, as exponent vectors over the measured states.
    pub dictionary: Dictionary,
    /// The measured states (`x1..x6`), names and units.
    pub states: Vec<Quantity>,
    /// Per output of the model: its weights over the measured states (the plant measures the
    /// outputs on `x`, the model predicts them from `z`).
    pub measure: Vec<Vec<f64>>,
}

impl Lifting {
    /// `z = psi(x)`.
    pub fn lift(&self, x: &[f64]) -> Result<DVector<f64>, KoopmanError> {
        if x.len() != self.states.len() {
            return Err(KoopmanError::StateLength {
                expected: self.states.len(),
                got: x.len(),
            });
        }
        Ok(DVector::from_iterator(
            self.dictionary.len(),
            self.dictionary.observables.iter().map(|e| monomial(e, x)),
        ))
    }
}

/// A linear predictor over lifted states: a [`LinearModel`] (states: the observables;
/// outputs: the reconstructed plant states, then the plant's output) and its [`Lifting`].
#[derive(Clone, Debug, PartialEq)]
pub struct Predictor {
    /// EDMD or linearized.
    pub kind: PredictorKind,
    /// How it was fitted.
    pub fit: FitInfo,
    model: LinearModel,
    lifting: Lifting,
    /// The output map over the reconstructed states (written back to files).
    output: OutputMap,
    /// Whether the model has an affine term (the linearized baseline's).
    has_offset: bool,
}

/// The parts of a predictor as a fit produces them (`N` observables, `n` states).
pub(crate) struct PredictorParts {
    pub(crate) kind: PredictorKind,
    pub(crate) period_s: f64,
    pub(crate) signature: PlantSignature,
    pub(crate) observables: Dictionary,
    /// `N x N`.
    pub(crate) a: DMatrix<f64>,
    /// `N`.
    pub(crate) b_u: DVector<f64>,
    /// `N`.
    pub(crate) b_d: DVector<f64>,
    /// `n x N`.
    pub(crate) c: DMatrix<f64>,
    /// `N`.
    pub(crate) offset: Option<DVector<f64>>,
    pub(crate) fit: FitInfo,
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

fn shape(path: &str, field: &str, expected: usize, got: usize) -> KoopmanError {
    KoopmanError::Shape {
        path: path.to_owned(),
        field: field.to_owned(),
        expected,
        got,
    }
}

fn matrix_of(
    path: &str,
    field: &'static str,
    rows: &[Vec<f64>],
    nrows: usize,
    ncols: usize,
) -> Result<DMatrix<f64>, KoopmanError> {
    if rows.len() != nrows {
        return Err(shape(path, field, nrows, rows.len()));
    }
    if let Some((i, bad)) = rows.iter().enumerate().find(|(_, r)| r.len() != ncols) {
        return Err(shape(path, &format!("{field}[{i}]"), ncols, bad.len()));
    }
    Ok(DMatrix::from_row_iterator(
        nrows,
        ncols,
        rows.iter().flatten().copied(),
    ))
}

fn vector_of(
    path: &str,
    field: &'static str,
    v: &[f64],
    len: usize,
) -> Result<DVector<f64>, KoopmanError> {
    if v.len() != len {
        return Err(shape(path, field, len, v.len()));
    }
    Ok(DVector::from_column_slice(v))
}

impl Predictor {
    /// Builds the predictor's model and lifting from the parts of a fit; `origin` names the
    /// source in errors.
    pub(crate) fn from_parts(parts: PredictorParts, origin: &str) -> Result<Self, KoopmanError> {
        let PredictorParts {
            kind,
            period_s,
            signature,
            observables,
            a,
            b_u,
            b_d,
            c,
            offset,
            fit,
        } = parts;
        let big_n = observables.len();
        let n = signature.state_names.len();
        let weights = DVector::from_column_slice(&signature.output.coefficients);
        if weights.len() != c.nrows() {
            return Err(shape(
                origin,
                "output.coefficients",
                c.nrows(),
                weights.len(),
            ));
        }
        // The output's row over the lifted state, `(c_y^T C)^T`.
        let y_row = c.transpose() * &weights;
        let mut c_all = DMatrix::zeros(n + 1, big_n);
        c_all.view_mut((0, 0), (n, big_n)).copy_from(&c);
        c_all.row_mut(n).copy_from(&y_row.transpose());
        let states: Vec<Quantity> = signature
            .state_names
            .iter()
            .zip(&signature.state_units)
            .map(|(name, unit)| Quantity::new(name.clone(), unit.clone()))
            .collect();
        let mut outputs = states.clone();
        outputs.push(Quantity::new(
            signature.output.name.clone(),
            signature.output.unit.clone(),
        ));
        let observable_names = observables.names(&signature.state_names);
        let has_offset = offset.is_some();
        let signals = ModelSignals {
            inputs: vec![signature.input.clone()],
            states: observable_names
                .into_iter()
                .map(|name| Quantity::new(name, ""))
                .collect(),
            outputs,
            disturbances: vec![signature.disturbance.clone()],
        };
        let matrices = Matrices {
            b: DMatrix::from_column_slice(big_n, 1, b_u.as_slice()),
            e: DMatrix::from_column_slice(big_n, 1, b_d.as_slice()),
            f: offset.unwrap_or_else(|| DVector::zeros(big_n)),
            d: DMatrix::zeros(n + 1, 1),
            g: DVector::zeros(n + 1),
            c: c_all,
            a,
        };
        let model = LinearModel::new(period_s, signals, matrices)
            .map_err(|e| KoopmanError::Model(Box::new(e.with_path(origin))))?;
        let mut measure: Vec<Vec<f64>> = (0..n)
            .map(|i| (0..n).map(|j| if i == j { 1.0 } else { 0.0 }).collect())
            .collect();
        measure.push(signature.output.coefficients.clone());
        Ok(Predictor {
            kind,
            fit,
            model,
            lifting: Lifting {
                dictionary: observables,
                states,
                measure,
            },
            output: signature.output,
            has_offset,
        })
    }

    /// The linear model over the lifted state.
    pub fn model(&self) -> &LinearModel {
        &self.model
    }

    /// The lifting.
    pub fn lifting(&self) -> &Lifting {
        &self.lifting
    }

    /// The model and the lifting.
    pub fn into_parts(self) -> (LinearModel, Lifting) {
        (self.model, self.lifting)
    }

    /// Sampling period (s).
    pub fn period_s(&self) -> f64 {
        self.model.period_s()
    }

    /// The plant's state names (`x1..x6`).
    pub fn state_names(&self) -> Vec<String> {
        self.lifting.states.iter().map(|q| q.name.clone()).collect()
    }

    /// The observables.
    pub fn observables(&self) -> &Dictionary {
        &self.lifting.dictionary
    }

    /// The output map over the reconstructed states.
    pub fn output_map(&self) -> &OutputMap {
        &self.output
    }

    /// Number of lifted coordinates `N`.
    pub fn dim(&self) -> usize {
        self.lifting.dictionary.len()
    }

    /// Number of plant states `n`.
    pub fn state_dim(&self) -> usize {
        self.lifting.states.len()
    }

    /// `z = psi(x)`.
    pub fn lift(&self, x: &[f64]) -> Result<DVector<f64>, KoopmanError> {
        self.lifting.lift(x)
    }

    /// `A`, N x N.
    pub fn a(&self) -> &DMatrix<f64> {
        &self.model.matrices().a
    }

    /// `b_u`, the input column.
    pub fn b_u(&self) -> DVector<f64> {
        self.model.matrices().b.column(0).into_owned()
    }

    /// `b_d`, the disturbance column.
    pub fn b_d(&self) -> DVector<f64> {
        self.model.matrices().e.column(0).into_owned()
    }

    /// `C`, n x N: the reconstructed states from the lifted state.
    pub fn c(&self) -> DMatrix<f64> {
        self.model
            .matrices()
            .c
            .rows(0, self.state_dim())
            .into_owned()
    }

    /// The affine term, if any (the linearized baseline's).
    pub fn offset(&self) -> Option<&DVector<f64>> {
        self.has_offset.then_some(&self.model.matrices().f)
    }

    /// One prediction step `A z + b_u u + b_d w (+ offset)`.
    pub fn step(&self, z: &DVector<f64>, u: f64, w: f64) -> DVector<f64> {
        let m = self.model.matrices();
        let mut next = &m.a * z + m.b.column(0) * u + m.e.column(0) * w;
        if self.has_offset {
            next += &m.f;
        }
        next
    }

    /// The predicted states `C z`.
    pub fn states_of(&self, z: &DVector<f64>) -> DVector<f64> {
        self.c() * z
    }

    /// The row `c_y^T C` with `y = output_row . z`.
    pub fn output_row(&self) -> DVector<f64> {
        let cy = DVector::from_column_slice(&self.output.coefficients);
        self.c().tr_mul(&cy)
    }

    /// The predicted output `c_y . C z`.
    pub fn output_of(&self, z: &DVector<f64>) -> f64 {
        self.output_row().dot(z)
    }

    /// The predictor as JSON text (pretty-printed, stable field order).
    pub fn to_json(&self) -> Result<String, KoopmanError> {
        let m = self.model.matrices();
        let state_names = self.state_names();
        let file = PredictorFile {
            schema: PREDICTOR_SCHEMA.to_owned(),
            version: PREDICTOR_VERSION,
            kind: self.kind,
            period_s: self.period_s(),
            state_names: state_names.clone(),
            state_units: self.lifting.states.iter().map(|q| q.unit.clone()).collect(),
            input: self
                .model
                .signals()
                .inputs
                .first()
                .cloned()
                .unwrap_or_else(|| Quantity::new("", "")),
            disturbance: self
                .model
                .signals()
                .disturbances
                .first()
                .cloned()
                .unwrap_or_else(|| Quantity::new("", "")),
            output: self.output.clone(),
            observable_names: self.lifting.dictionary.names(&state_names),
            observables: self.lifting.dictionary.observables.clone(),
            a: rows_of(&m.a),
            b_u: m.b.column(0).iter().copied().collect(),
            b_d: m.e.column(0).iter().copied().collect(),
            c: rows_of(&self.c()),
            offset: self.offset().map(|o| o.iter().copied().collect()),
            fit: self.fit.clone(),
        };
        serde_json::to_string_pretty(&file).map_err(|source| KoopmanError::Serialize { source })
    }

    /// Parses predictor JSON; `origin` names it in errors.
    pub fn from_json(text: &str, origin: &str) -> Result<Predictor, KoopmanError> {
        let file: PredictorFile = serde_json::from_str(text).map_err(|e| KoopmanError::Json {
            path: origin.to_owned(),
            error: SyntaxError::json(origin, text, e),
        })?;
        if file.schema != PREDICTOR_SCHEMA || file.version != PREDICTOR_VERSION {
            return Err(KoopmanError::Schema {
                path: origin.to_owned(),
                schema: file.schema,
                version: file.version,
            });
        }
        let n = file.state_names.len();
        let big_n = file.observables.len();
        let observables = Dictionary::new(n, file.observables)?;
        if file.state_units.len() != n {
            return Err(shape(origin, "state_units", n, file.state_units.len()));
        }
        if file.output.coefficients.len() != n {
            return Err(shape(
                origin,
                "output.coefficients",
                n,
                file.output.coefficients.len(),
            ));
        }
        let parts = PredictorParts {
            kind: file.kind,
            period_s: file.period_s,
            signature: PlantSignature {
                state_names: file.state_names,
                state_units: file.state_units,
                input: file.input,
                disturbance: file.disturbance,
                output: file.output,
            },
            observables,
            a: matrix_of(origin, "a", &file.a, big_n, big_n)?,
            b_u: vector_of(origin, "b_u", &file.b_u, big_n)?,
            b_d: vector_of(origin, "b_d", &file.b_d, big_n)?,
            c: matrix_of(origin, "c", &file.c, n, big_n)?,
            offset: file
                .offset
                .as_deref()
                .map(|o| vector_of(origin, "offset", o, big_n))
                .transpose()?,
            fit: file.fit,
        };
        Predictor::from_parts(parts, origin)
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
