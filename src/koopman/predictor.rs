//! The Koopman predictor: a lifting `z = psi(x)` + a [`LinearModel`] over the lifted state
//! (`z+ = A z + B u + E w (+ offset)` for any number of inputs and disturbances, outputs
//! `x_hat = C z` and `y_i = c_i . x_hat`); its JSON file is `file.rs`.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use super::data::{Sampling, SignalNames};
use super::dictionary::Dictionary;
use super::error::KoopmanError;
use super::error::{DataError, SignalKind};
use super::excite::EpisodeDesign;
use crate::model::{LinearModel, Matrices, ModelSignals};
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
    /// One weight per input (`y = c . x_hat + d . u`); empty without feedthrough.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub feedthrough: Vec<f64>,
}

/// The plant-facing names and units a predictor carries: its measured states, inputs,
/// disturbances and output maps. Every way of building a [`Predictor`] (EDMD fit,
/// linearization) starts from one (`Signature::from(&plant)` copies a plant's).
#[derive(Clone, Debug, PartialEq)]
pub struct Signature {
    /// The plant's (or system's) name, recorded in the fit metadata.
    pub name: String,
    /// The measured states, in order.
    pub states: Vec<Quantity>,
    /// The inputs, one per column of `B`.
    pub inputs: Vec<Quantity>,
    /// The disturbances, one per column of `E` (may be empty).
    pub disturbances: Vec<Quantity>,
    /// The output maps over the states (may be empty: the states are outputs anyway).
    pub outputs: Vec<OutputMap>,
}

impl Signature {
    /// The signal names (what transitions must be recorded over).
    pub fn names(&self) -> SignalNames {
        let names = |q: &[Quantity]| q.iter().map(|q| q.name.clone()).collect();
        SignalNames {
            states: names(&self.states),
            inputs: names(&self.inputs),
            disturbances: names(&self.disturbances),
        }
    }
}

impl From<&Plant> for Signature {
    fn from(plant: &Plant) -> Self {
        let quantities = |v: &[crate::plant::Variable]| {
            v.iter()
                .map(|s| Quantity::new(s.name.clone(), s.unit.clone()))
                .collect()
        };
        Signature {
            name: plant.name().to_owned(),
            states: quantities(plant.states()),
            inputs: quantities(plant.inputs()),
            disturbances: quantities(plant.disturbances()),
            outputs: plant
                .outputs()
                .iter()
                .map(|o| OutputMap {
                    name: o.variable.name.clone(),
                    unit: o.variable.unit.clone(),
                    coefficients: o.coefficients.clone(),
                    feedthrough: if o.feedthrough.iter().any(|d| *d != 0.0) {
                        o.feedthrough.clone()
                    } else {
                        Vec::new()
                    },
                })
                .collect(),
        }
    }
}

impl From<&Signature> for Signature {
    fn from(s: &Signature) -> Self {
        s.clone()
    }
}

/// The multi-step prediction errors of one output on held-out episodes, per depth.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct OutputErrors {
    /// The output's name.
    pub name: String,
    /// Its unit.
    pub unit: String,
    /// Per depth `1 ..= horizon`: the RMS of the prediction error.
    pub rms: Vec<f64>,
    /// Per depth: the [`Validation::error_quantile`] of the absolute error.
    pub quantile: Vec<f64>,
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
    /// Per output of the plant, per depth (validation on held-out episodes; empty for the
    /// paper's held-out trajectories, whose one output the fields above describe). The
    /// fields above then describe the first output.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub outputs: Vec<OutputErrors>,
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
    /// Every nominal input, for a plant with several (`u` is the first); empty, and not
    /// written, for one.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub inputs: Vec<f64>,
    /// Every nominal disturbance, likewise (`w` is the first).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub disturbances: Vec<f64>,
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
    /// The episode design of generated data (`None` for the paper's sampling and for files).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub excitation: Option<EpisodeDesign>,
    /// The ridge (Tikhonov) parameter of the regressions, if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ridge: Option<f64>,
    /// Episodes used for training, when the data were split by episode.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub training_episodes: Option<usize>,
}

impl FitInfo {
    /// The metadata of a linearized baseline of `plant` at `op`: no data, no regression.
    pub(crate) fn linearized(plant: &Plant, op: OperatingPoint) -> FitInfo {
        FitInfo {
            plant: plant.name().to_owned(),
            sampling: None,
            data_file: None,
            samples: 0,
            dynamics: None,
            output: None,
            lifted_residual_rms: None,
            state_residual_rms: None,
            constant_disturbance: false,
            operating_point: Some(op),
            validation: None,
            excitation: None,
            ridge: None,
            training_episodes: None,
        }
    }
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
        self.dictionary.lift(x)
    }

    /// `z = psi(x, past)` for a dictionary with delayed observables (see
    /// [`Dictionary::lift_with_history`]); the same as [`Lifting::lift`] without them.
    pub fn lift_with_history(
        &self,
        x: &[f64],
        past: super::delay::History<'_>,
    ) -> Result<DVector<f64>, KoopmanError> {
        if x.len() != self.states.len() {
            return Err(KoopmanError::StateLength {
                expected: self.states.len(),
                got: x.len(),
            });
        }
        self.dictionary.lift_with_history(x, past)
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
    /// The signature's inputs and disturbances, and the output maps over the reconstructed
    /// states (written back to files).
    outputs: Vec<OutputMap>,
    /// Whether the model has an affine term (the linearized baseline's).
    has_offset: bool,
}

/// The parts of a predictor as a fit produces them (`N` observables, `n` states, `m`
/// inputs, `p` disturbances).
pub(crate) struct PredictorParts {
    pub(crate) kind: PredictorKind,
    pub(crate) period_s: f64,
    pub(crate) signature: Signature,
    pub(crate) observables: Dictionary,
    /// `N x N`.
    pub(crate) a: DMatrix<f64>,
    /// `N x m`.
    pub(crate) b: DMatrix<f64>,
    /// `N x p`.
    pub(crate) e: DMatrix<f64>,
    /// `n x N`.
    pub(crate) c: DMatrix<f64>,
    /// `N`.
    pub(crate) offset: Option<DVector<f64>>,
    pub(crate) fit: FitInfo,
}

pub(super) fn shape(path: &str, field: &str, expected: usize, got: usize) -> KoopmanError {
    KoopmanError::Shape {
        path: path.to_owned(),
        field: field.to_owned(),
        expected,
        got,
    }
}

impl Predictor {
    /// Builds the predictor's model and lifting from the parts of a fit; `origin` names the
    /// source in errors.
    ///
    /// The model's outputs are the reconstructed states `C z`, then every output map of the
    /// signature that is not one of the states (an output named like a state must be that
    /// state, [`DataError::OutputName`]).
    pub(crate) fn from_parts(parts: PredictorParts, origin: &str) -> Result<Self, KoopmanError> {
        let PredictorParts {
            kind,
            period_s,
            signature,
            observables,
            a,
            b,
            e,
            c,
            offset,
            fit,
        } = parts;
        let big_n = observables.len();
        let n = signature.states.len();
        let m = signature.inputs.len();
        if c.nrows() != n {
            return Err(shape(origin, "c", n, c.nrows()));
        }
        let mut extra: Vec<&OutputMap> = Vec::new();
        for o in &signature.outputs {
            if o.coefficients.len() != n {
                return Err(shape(
                    origin,
                    "output.coefficients",
                    n,
                    o.coefficients.len(),
                ));
            }
            if !o.feedthrough.is_empty() && o.feedthrough.len() != m {
                return Err(shape(origin, "output.feedthrough", m, o.feedthrough.len()));
            }
            match signature.states.iter().position(|s| s.name == o.name) {
                Some(i) => {
                    let is_state = o
                        .coefficients
                        .iter()
                        .enumerate()
                        .all(|(j, w)| *w == if i == j { 1.0 } else { 0.0 })
                        && o.feedthrough.iter().all(|d| *d == 0.0);
                    if !is_state {
                        return Err(DataError::OutputName {
                            name: o.name.clone(),
                        }
                        .into());
                    }
                }
                None => extra.push(o),
            }
        }
        let q = n + extra.len();
        let mut c_all = DMatrix::zeros(q, big_n);
        c_all.view_mut((0, 0), (n, big_n)).copy_from(&c);
        let mut d = DMatrix::zeros(q, m);
        for (r, o) in extra.iter().enumerate() {
            // The output's row over the lifted state, `(c_y^T C)^T`.
            let weights = DVector::from_column_slice(&o.coefficients);
            let y_row = c.transpose() * &weights;
            c_all.row_mut(n + r).copy_from(&y_row.transpose());
            for (j, dj) in o.feedthrough.iter().enumerate() {
                if let Some(slot) = d.get_mut((n + r, j)) {
                    *slot = *dj;
                }
            }
        }
        let states = signature.states.clone();
        let mut outputs = states.clone();
        outputs.extend(
            extra
                .iter()
                .map(|o| Quantity::new(o.name.clone(), o.unit.clone())),
        );
        let state_names: Vec<String> = states.iter().map(|q| q.name.clone()).collect();
        let observable_names = observables.names(&state_names);
        let has_offset = offset.is_some();
        let signals = ModelSignals {
            inputs: signature.inputs.clone(),
            states: observable_names
                .into_iter()
                .map(|name| Quantity::new(name, ""))
                .collect(),
            outputs,
            disturbances: signature.disturbances.clone(),
        };
        let matrices = Matrices {
            b,
            e,
            f: offset.unwrap_or_else(|| DVector::zeros(big_n)),
            d,
            g: DVector::zeros(q),
            c: c_all,
            a,
        };
        let model = LinearModel::new(period_s, signals, matrices)
            .map_err(|e| KoopmanError::Model(Box::new(e.with_path(origin))))?;
        let mut measure: Vec<Vec<f64>> = (0..n)
            .map(|i| (0..n).map(|j| if i == j { 1.0 } else { 0.0 }).collect())
            .collect();
        measure.extend(extra.iter().map(|o| o.coefficients.clone()));
        Ok(Predictor {
            kind,
            fit,
            model,
            lifting: Lifting {
                dictionary: observables,
                states,
                measure,
            },
            outputs: signature.outputs,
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

    /// Every output map over the reconstructed states, in the plant's order.
    pub fn output_maps(&self) -> &[OutputMap] {
        &self.outputs
    }

    /// The names and units of the predictor's measured states, inputs, disturbances and
    /// outputs.
    pub fn signature(&self) -> Signature {
        let signals = self.model.signals();
        Signature {
            name: self.fit.plant.clone(),
            states: self.lifting.states.clone(),
            inputs: signals.inputs.clone(),
            disturbances: signals.disturbances.clone(),
            outputs: self.outputs.clone(),
        }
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

    /// `z = psi(x, past)` for a predictor with delayed observables.
    pub fn lift_with_history(
        &self,
        x: &[f64],
        past: super::delay::History<'_>,
    ) -> Result<DVector<f64>, KoopmanError> {
        self.lifting.lift_with_history(x, past)
    }

    /// `A`, N x N.
    pub fn a(&self) -> &DMatrix<f64> {
        &self.model.matrices().a
    }

    /// `B`, N x m: one column per input.
    pub fn b(&self) -> &DMatrix<f64> {
        &self.model.matrices().b
    }

    /// `E`, N x p: one column per disturbance.
    pub fn e(&self) -> &DMatrix<f64> {
        &self.model.matrices().e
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

    /// One prediction step `A z + B u + E w (+ offset)`, with one value of `u` per input and
    /// of `w` per disturbance.
    ///
    /// The sum is formed as `A z`, then each input's column, then each disturbance's (for one
    /// input and one disturbance the order of the paper's `A z + b_u u + b_d w`).
    pub fn step(
        &self,
        z: &DVector<f64>,
        u: &[f64],
        w: &[f64],
    ) -> Result<DVector<f64>, KoopmanError> {
        let m = self.model.matrices();
        if z.len() != m.a.ncols() {
            return Err(KoopmanError::StateLength {
                expected: m.a.ncols(),
                got: z.len(),
            });
        }
        for (kind, expected, got) in [
            (SignalKind::Input, m.b.ncols(), u.len()),
            (SignalKind::Disturbance, m.e.ncols(), w.len()),
        ] {
            if expected != got {
                return Err(DataError::SignalLength {
                    kind,
                    expected,
                    got,
                }
                .into());
            }
        }
        let mut next = &m.a * z;
        for (col, uj) in m.b.column_iter().zip(u) {
            next += col * *uj;
        }
        for (col, wj) in m.e.column_iter().zip(w) {
            next += col * *wj;
        }
        if self.has_offset {
            next += &m.f;
        }
        Ok(next)
    }

    /// The predicted states `C z`.
    pub fn states_of(&self, z: &DVector<f64>) -> DVector<f64> {
        self.c() * z
    }

    /// The rows `c_i^T C` of every output map, in order.
    pub fn output_rows(&self) -> Vec<DVector<f64>> {
        let c = self.c();
        self.outputs
            .iter()
            .map(|o| c.tr_mul(&DVector::from_column_slice(&o.coefficients)))
            .collect()
    }

    /// Every predicted output `c_i . C z`, in the order of [`Predictor::output_maps`].
    pub fn outputs_of(&self, z: &DVector<f64>) -> Vec<f64> {
        self.output_rows().iter().map(|row| row.dot(z)).collect()
    }
}
