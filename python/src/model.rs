//! `LinearModel`, `Predictor` and `fit`: numpy arrays → the library's linear model and EDMD predictor.

use crate::args::{error, first_non_finite};
use crate::convert::{as_f64_array, finite_vector, matrix, sample_rows, to_numpy, vector};
use crate::{FitError, ModelError, to_py};
use nalgebra::DMatrix;
use nalgebra::DVector;
use numpy::IntoPyArray;
use numpy::PyArray1;
use numpy::PyArrayDyn;
use numpy::PyReadonlyArrayDyn;
use pyo3::prelude::*;
use std::path::PathBuf;
use stlc::koopman;
use stlc::koopman::Dictionary;
use stlc::koopman::SampleRows;
use stlc::koopman::Transitions;
use stlc::model::Matrices;
use stlc::model::ModelSignals;
use stlc::model::Quantity;

/// A model signal given from Python: a name, or a `(name, unit)` pair.
#[derive(FromPyObject)]
pub(crate) enum NameUnit {
    Pair(String, String),
    Name(String),
}

/// The quantities of `given`, or `prefix1 .. prefixN` without units.
pub(crate) fn named(given: Option<Vec<NameUnit>>, prefix: &str, n: usize) -> Vec<Quantity> {
    match given {
        Some(list) => list
            .into_iter()
            .map(|q| match q {
                NameUnit::Pair(name, unit) => Quantity::new(name, unit),
                NameUnit::Name(name) => Quantity::new(name, ""),
            })
            .collect(),
        None => (1..=n)
            .map(|i| Quantity::new(format!("{prefix}{i}"), ""))
            .collect(),
    }
}

/// A discrete-time linear model `x+ = A x + B u + E w + f`, `y = C x + D u + g`.
#[pyclass(module = "stlc", frozen)]
#[derive(Clone)]
pub(crate) struct LinearModel {
    pub(crate) model: stlc::LinearModel,
}

#[pymethods]
impl LinearModel {
    /// `x+ = A x + B u + E w + f`, `y = C x + D u + g` sampled every `period` seconds
    /// (`continuous=True`: `x' = ...`, sampled by zero-order hold). Missing parts are zero;
    /// without `C` the outputs are the states. Names are strings or `(name, unit)` pairs
    /// (default `x1.., u1.., y1.., w1..`, no unit); the controller binds spec signals to them
    /// by name and unit. Shapes and finiteness are checked by the library.
    #[new]
    #[allow(clippy::too_many_arguments, non_snake_case)]
    #[pyo3(signature = (A, B, C=None, D=None, *, E=None, f=None, g=None, period, states=None, inputs=None, outputs=None, disturbances=None, continuous=false))]
    fn new(
        py: Python<'_>,
        A: &Bound<'_, PyAny>,
        B: &Bound<'_, PyAny>,
        C: Option<&Bound<'_, PyAny>>,
        D: Option<&Bound<'_, PyAny>>,
        E: Option<&Bound<'_, PyAny>>,
        f: Option<&Bound<'_, PyAny>>,
        g: Option<&Bound<'_, PyAny>>,
        period: f64,
        states: Option<Vec<NameUnit>>,
        inputs: Option<Vec<NameUnit>>,
        outputs: Option<Vec<NameUnit>>,
        disturbances: Option<Vec<NameUnit>>,
        continuous: bool,
    ) -> PyResult<Self> {
        let a = matrix::<ModelError>("A", A)?;
        let b = matrix::<ModelError>("B", B)?;
        let c = C.map(|c| matrix::<ModelError>("C", c)).transpose()?;
        let e = E.map(|e| matrix::<ModelError>("E", e)).transpose()?;
        // Each name list against the matrix dimension it names, before the library compares
        // the matrices with each other (it would blame `a` for a list of three state names
        // given with a 2 x 2 `A`).
        let dims = [
            ("states", states.as_ref(), a.nrows(), "rows of `A`"),
            ("inputs", inputs.as_ref(), b.ncols(), "columns of `B`"),
            (
                "outputs",
                outputs.as_ref(),
                c.as_ref().map_or(a.nrows(), DMatrix::nrows),
                "rows of `C`",
            ),
            (
                "disturbances",
                disturbances.as_ref(),
                e.as_ref().map_or(usize::MAX, DMatrix::ncols),
                "columns of `E`",
            ),
        ];
        for (what, given, n, dim) in dims {
            if let Some(list) = given
                && n != usize::MAX
                && list.len() != n
            {
                return Err(error::<ModelError>(
                    py,
                    "stlc::model::shape",
                    format!(
                        "`{what}` names {} {what}, but there are {n} ({dim})",
                        list.len()
                    ),
                    format!("give one name per {dim}, or leave `{what}` out for default names"),
                ));
            }
        }
        let n = a.nrows();
        let m = b.ncols();
        let c = c.unwrap_or_else(|| DMatrix::identity(n, n));
        let q = c.nrows();
        let e = e.unwrap_or_else(|| DMatrix::zeros(n, disturbances.as_ref().map_or(0, Vec::len)));
        let p = e.ncols();
        let states = named(states, "x", n);
        let outputs = match (outputs, C) {
            (Some(o), _) => named(Some(o), "y", q),
            (None, None) => states.clone(),
            (None, Some(_)) => named(None, "y", q),
        };
        let mats = Matrices {
            a,
            b,
            e,
            f: f.map_or_else(|| Ok(DVector::zeros(n)), |v| vector::<ModelError>("f", v))?,
            c,
            d: D.map_or_else(
                || Ok(DMatrix::zeros(q, m)),
                |v| matrix::<ModelError>("D", v),
            )?,
            g: g.map_or_else(|| Ok(DVector::zeros(q)), |v| vector::<ModelError>("g", v))?,
        };
        let signals = ModelSignals {
            inputs: named(inputs, "u", m),
            states,
            outputs,
            disturbances: named(disturbances, "w", p),
        };
        let model = if continuous {
            stlc::LinearModel::from_continuous(period, signals, mats)
        } else {
            stlc::LinearModel::new(period, signals, mats)
        }
        .map_err(|e| to_py::<ModelError, _>(py, e, None))?;
        Ok(LinearModel { model })
    }

    /// Reads a model file (TOML, or JSON for `.json`; docs/model.md).
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let model =
            stlc::LinearModel::load(&path).map_err(|e| to_py::<ModelError, _>(py, e, None))?;
        Ok(LinearModel { model })
    }

    /// The sampling period, seconds.
    #[getter]
    fn period(&self) -> f64 {
        self.model.period_s()
    }

    /// The state matrix `A` (states x states).
    #[getter(A)]
    fn a<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        to_numpy(py, &self.model.matrices().a)
    }
    /// The input matrix `B` (states x inputs).
    #[getter(B)]
    fn b<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        to_numpy(py, &self.model.matrices().b)
    }
    /// The output matrix `C` (outputs x states).
    #[getter(C)]
    fn c<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        to_numpy(py, &self.model.matrices().c)
    }
    /// The feedthrough matrix `D` (outputs x inputs).
    #[getter(D)]
    fn d<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        to_numpy(py, &self.model.matrices().d)
    }
    /// The disturbance matrix `E` (states x disturbances).
    #[getter(E)]
    fn e<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        to_numpy(py, &self.model.matrices().e)
    }

    /// The state equation's constant term `f` (one value per state).
    #[getter]
    fn f<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.model.matrices().f.as_slice().to_vec().into_pyarray(py)
    }
    /// The output equation's constant term `g` (one value per output).
    #[getter]
    fn g<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.model.matrices().g.as_slice().to_vec().into_pyarray(py)
    }

    /// State names.
    #[getter]
    fn states(&self) -> Vec<String> {
        names(&self.model.signals().states)
    }
    /// Input names.
    #[getter]
    fn inputs(&self) -> Vec<String> {
        names(&self.model.signals().inputs)
    }
    /// Output names.
    #[getter]
    fn outputs(&self) -> Vec<String> {
        names(&self.model.signals().outputs)
    }
    /// Disturbance names.
    #[getter]
    fn disturbances(&self) -> Vec<String> {
        names(&self.model.signals().disturbances)
    }

    /// Pickles through the constructor: the discrete matrices and the named signals (with
    /// units) give an equal model on unpickling.
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let restore = py.import("stlc._pickle")?.getattr("linear_model")?;
        let kwargs = pyo3::types::PyDict::new(py);
        let pairs = |q: &[Quantity]| -> Vec<(String, String)> {
            q.iter().map(|q| (q.name.clone(), q.unit.clone())).collect()
        };
        let s = self.model.signals();
        kwargs.set_item("A", self.a(py)?)?;
        kwargs.set_item("B", self.b(py)?)?;
        kwargs.set_item("C", self.c(py)?)?;
        kwargs.set_item("D", self.d(py)?)?;
        if !s.disturbances.is_empty() {
            kwargs.set_item("E", self.e(py)?)?;
        }
        kwargs.set_item("f", self.f(py))?;
        kwargs.set_item("g", self.g(py))?;
        kwargs.set_item("period", self.model.period_s())?;
        kwargs.set_item("states", pairs(&s.states))?;
        kwargs.set_item("inputs", pairs(&s.inputs))?;
        kwargs.set_item("outputs", pairs(&s.outputs))?;
        kwargs.set_item("disturbances", pairs(&s.disturbances))?;
        Ok((restore, (kwargs,).into_pyobject(py)?.into_any()))
    }

    /// Equal models have equal period, signals (names and units) and matrices.
    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other
            .downcast::<LinearModel>()
            .is_ok_and(|o| o.get().model == self.model)
    }

    /// One step `A x + B u + E w + f`.
    #[pyo3(signature = (x, u, w=None))]
    fn step<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        u: &Bound<'py, PyAny>,
        w: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let code = "stlc::model::non_finite";
        let x = DVector::from_vec(finite_vector::<ModelError>("x", x, code)?);
        let u = DVector::from_vec(finite_vector::<ModelError>("u", u, code)?);
        let w = match w {
            Some(w) => DVector::from_vec(finite_vector::<ModelError>("w", w, code)?),
            None => DVector::zeros(self.model.signals().disturbances.len()),
        };
        let m = self.model.matrices();
        let ok = x.len() == m.a.ncols() && u.len() == m.b.ncols() && w.len() == m.e.ncols();
        if !ok {
            return Err(error::<ModelError>(
                py,
                "stlc::model::shape",
                format!(
                    "step needs x of {}, u of {} and w of {} values; got {}, {} and {}",
                    m.a.ncols(),
                    m.b.ncols(),
                    m.e.ncols(),
                    x.len(),
                    u.len(),
                    w.len()
                ),
                "give one value per state, input and disturbance of the model",
            ));
        }
        Ok(self
            .model
            .step(&x, &u, &w)
            .iter()
            .copied()
            .collect::<Vec<f64>>()
            .into_pyarray(py))
    }

    fn __repr__(&self) -> String {
        let s = self.model.signals();
        format!(
            "LinearModel({} states, {} inputs, {} outputs, {} disturbances, period={} s)",
            s.states.len(),
            s.inputs.len(),
            s.outputs.len(),
            s.disturbances.len(),
            self.model.period_s()
        )
    }
}

pub(crate) fn names(q: &[Quantity]) -> Vec<String> {
    q.iter().map(|q| q.name.clone()).collect()
}

/// A Koopman (EDMD) or linearized predictor: a linear model over lifted states.
#[pyclass(module = "stlc", frozen)]
#[derive(Clone)]
pub(crate) struct Predictor {
    pub(crate) predictor: koopman::Predictor,
}

#[pymethods]
impl Predictor {
    /// Reads a predictor file (JSON, from `stlc fit` or `Predictor.save`).
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let predictor =
            koopman::Predictor::load(&path).map_err(|e| to_py::<ModelError, _>(py, e, None))?;
        Ok(Predictor { predictor })
    }

    /// Writes the predictor file.
    fn save(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        self.predictor
            .save(&path)
            .map_err(|e| to_py::<ModelError, _>(py, e, None))
    }

    /// The predictor file's text (JSON, as `save` writes it).
    fn to_json(&self, py: Python<'_>) -> PyResult<String> {
        self.predictor
            .to_json()
            .map_err(|e| to_py::<ModelError, _>(py, e, None))
    }

    /// A predictor from the text of a predictor file (`origin` names it in errors).
    #[staticmethod]
    #[pyo3(signature = (text, *, origin="<text>"))]
    fn from_json(py: Python<'_>, text: &str, origin: &str) -> PyResult<Self> {
        let predictor = koopman::Predictor::from_json(text, origin)
            .map_err(|e| to_py::<ModelError, _>(py, e, None))?;
        Ok(Predictor { predictor })
    }

    /// Pickles through the predictor file format (`to_json`, `from_json`).
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let restore = py.import("stlc._pickle")?.getattr("predictor")?;
        Ok((restore, (self.to_json(py)?,).into_pyobject(py)?.into_any()))
    }

    /// Equal predictors have equal models, liftings and names.
    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other
            .downcast::<Predictor>()
            .is_ok_and(|o| o.get().predictor == self.predictor)
    }

    /// The linear model over the lifted state.
    #[getter]
    fn model(&self) -> LinearModel {
        LinearModel {
            model: self.predictor.model().clone(),
        }
    }

    /// The measured (plant) state names.
    #[getter]
    fn states(&self) -> Vec<String> {
        self.predictor.state_names()
    }

    /// The sampling period, seconds.
    #[getter]
    fn period(&self) -> f64 {
        self.predictor.period_s()
    }

    /// The lifted state `psi(x)` of a measured state.
    fn lift<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let x = vector::<ModelError>("x", x)?;
        let z = self
            .predictor
            .lift(x.as_slice())
            .map_err(|e| to_py::<ModelError, _>(py, e, None))?;
        Ok(z.iter().copied().collect::<Vec<f64>>().into_pyarray(py))
    }

    fn __repr__(&self) -> String {
        format!(
            "Predictor({} observables over {:?}, period={} s)",
            self.predictor.dim(),
            self.predictor.state_names(),
            self.predictor.period_s()
        )
    }
}

/// The transitions' rows of `name`: `width` finite values each (the plant's states, inputs
/// or disturbances; a vector is one value per row when `width` is 1), read where they are
/// when the array allows ([`sample_rows`]).
fn transition_rows<'a>(
    py: Python<'_>,
    name: &str,
    (value, array): (&Bound<'_, PyAny>, &'a PyReadonlyArrayDyn<'_, f64>),
    width: usize,
    what: &str,
) -> PyResult<SampleRows<'a>> {
    let rows = sample_rows::<FitError>(name, value, array, width, what)?;
    if let Some((at, v)) = first_non_finite(rows.values()) {
        let (i, j) = (at / width.max(1), at % width.max(1));
        return Err(error::<FitError>(
            py,
            "stlc::koopman::non_finite",
            format!("`{name}` is {v} at row {i}, column {j}"),
            "drop or repair the transitions with NaN or infinite values",
        ));
    }
    Ok(rows)
}

/// The episode of each of `count` transitions: `None` gives each its own (independent
/// transitions); an array gives whole numbers that never decrease, equal along a run of
/// consecutive transitions of one recorded trajectory (its `x1` the next row's `x0`), which
/// the fit then lifts once a sample.
fn episodes(
    py: Python<'_>,
    episode: Option<&Bound<'_, PyAny>>,
    count: usize,
) -> PyResult<Vec<usize>> {
    let Some(episode) = episode else {
        return Ok((0..count).collect());
    };
    let wrong_length = |len: usize| {
        error::<FitError>(
            py,
            "stlc::koopman::data_shape",
            format!("`episode` has {len} entries but `x0` has {count} rows"),
            "give one episode number per transition",
        )
    };
    let not_whole = |i: usize, id: String| {
        error::<FitError>(
            py,
            "stlc::koopman::episode",
            format!("`episode` is {id} at row {i}; episodes are whole numbers from 0"),
            "number the recorded runs 0, 1, 2, ... (one number per transition)",
        )
    };
    // Integers as they are (the usual dtype of run numbers); other numbers as floats.
    if let Ok(ids) = episode.extract::<numpy::PyReadonlyArray1<'_, i64>>() {
        let ids = ids.as_array();
        if ids.len() != count {
            return Err(wrong_length(ids.len()));
        }
        let copy;
        let ids: &[i64] = match ids.as_slice() {
            Some(ids) => ids,
            None => {
                copy = ids.to_vec();
                &copy
            }
        };
        // The check in one pass first, then a conversion without a branch an entry (a
        // fallible conversion an entry was a call an entry, a tenth of a call of 10^5).
        if ids.iter().fold(false, |negative, &id| negative | (id < 0))
            && let Some((i, id)) = ids.iter().enumerate().find(|(_, id)| **id < 0)
        {
            return Err(not_whole(i, id.to_string()));
        }
        #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
        let ids = ids.iter().map(|&id| id as usize).collect();
        return Ok(ids);
    }
    let ids = finite_vector::<FitError>("episode", episode, "stlc::koopman::episode")?;
    if ids.len() != count {
        return Err(wrong_length(ids.len()));
    }
    // Whole numbers an f64 holds exactly.
    const LARGEST_ID: f64 = 9_007_199_254_740_992.0;
    ids.iter()
        .enumerate()
        .map(|(i, &id)| {
            if id >= 0.0 && id.fract() == 0.0 && id <= LARGEST_ID {
                #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
                Ok(id as usize)
            } else {
                Err(not_whole(i, id.to_string()))
            }
        })
        .collect()
}

/// The plant of a fit: a `stlc.Plant` loaded before (reused as it is: a fit in a loop
/// parses its plant file once, where a path is about 0.1 ms of TOML a call), or a preset's
/// name or a plant file's path, loaded for the call.
#[derive(FromPyObject)]
pub(crate) enum FitPlant<'py> {
    Loaded(Bound<'py, crate::study::Plant>),
    Named(String),
}

/// EDMD from transitions `x0 -> x1` under `u`, `w` (one row per transition; `u` and `w`
/// are matrices with one column per input and disturbance of the plant, or vectors for one).
/// `w=None`: the data do not record the plant's disturbances, and the predictor has none
/// (their effect is left to the dynamics, as `stlc fit --data` does for a log without their
/// columns). `episode` numbers the recorded run of each transition: `None` gives each its own
/// (independent transitions); else whole numbers that never decrease, equal along a run of
/// consecutive transitions of one recorded trajectory (its `x1` the next row's `x0`).
#[pyfunction]
#[allow(clippy::too_many_arguments)]
// The default plant is a Rust expression, which pyo3 would show as `...`: the signature is
// spelled out as the stub has it.
#[pyo3(
    signature = (x0, u, w, x1, *, plant=FitPlant::Named("reconstructed".to_owned()), observables="paper", period=60.0, episode=None),
    text_signature = "(x0, u, w, x1, *, plant='reconstructed', observables='paper', period=60.0, episode=None)"
)]
pub(crate) fn _fit(
    py: Python<'_>,
    x0: &Bound<'_, PyAny>,
    u: &Bound<'_, PyAny>,
    w: Option<&Bound<'_, PyAny>>,
    x1: &Bound<'_, PyAny>,
    plant: FitPlant<'_>,
    observables: &str,
    period: f64,
    episode: Option<&Bound<'_, PyAny>>,
) -> PyResult<Predictor> {
    let named;
    let plant = match &plant {
        FitPlant::Loaded(loaded) => &loaded.get().plant,
        FitPlant::Named(name) => {
            named = stlc::Plant::load(name).map_err(|e| to_py::<FitError, _>(py, e, None))?;
            &named
        }
    };
    let mut signature = koopman::Signature::from(plant);
    if w.is_none() {
        signature.disturbances.clear();
    }
    let names = signature.names();
    let (n, m, p) = (
        names.states.len(),
        names.inputs.len(),
        names.disturbances.len(),
    );
    // The arrays stay borrowed (read where they are) until the fit has returned. As with
    // NumPy's own functions that release the GIL, another thread changing them meanwhile
    // races with the fit.
    let arrays = (
        as_f64_array::<FitError>("x0", x0)?,
        as_f64_array::<FitError>("u", u)?,
        w.map(|w| as_f64_array::<FitError>("w", w)).transpose()?,
        as_f64_array::<FitError>("x1", x1)?,
    );
    let x0_rows = transition_rows(py, "x0", (x0, &arrays.0), n, "states")?;
    let k = x0_rows.len();
    let given = [
        ("u", transition_rows(py, "u", (u, &arrays.1), m, "inputs")?),
        (
            "w",
            match w.zip(arrays.2.as_ref()) {
                Some(given) => transition_rows(py, "w", given, p, "disturbances")?,
                None => SampleRows::without_values(k),
            },
        ),
        (
            "x1",
            transition_rows(py, "x1", (x1, &arrays.3), n, "states")?,
        ),
    ];
    for (name, rows) in &given {
        if rows.len() != k {
            return Err(error::<FitError>(
                py,
                "stlc::koopman::data_shape",
                format!("`{name}` has {} rows but `x0` has {k}", rows.len()),
                "give x0, u, w and x1 one row per transition each",
            ));
        }
    }
    let [(_, u_rows), (_, w_rows), (_, x1_rows)] = given;
    if !(period.is_finite() && period > 0.0) {
        return Err(error::<FitError>(
            py,
            "stlc::koopman::period",
            format!("`period` is {period}; it must be a positive number of seconds"),
            "give the sampling period of the transitions, e.g. `period=60.0`",
        ));
    }
    let episode = episodes(py, episode, k)?;
    let data = Transitions::from_rows(names, (x0_rows, u_rows, w_rows, x1_rows), episode)
        .map_err(|e| to_py::<FitError, _>(py, e, None))?;
    let states: Vec<String> = plant.states().iter().map(|v| v.name.clone()).collect();
    let dictionary = if observables == "paper" {
        Ok(Dictionary::paper())
    } else {
        Dictionary::from_spec(observables, &states)
    }
    .map_err(|e| to_py::<FitError, _>(py, e, None))?;
    let predictor = py
        .allow_threads(|| koopman::fit_edmd(signature, &dictionary, &data, period))
        .map_err(|e| to_py::<FitError, _>(py, e, None))?;
    Ok(Predictor { predictor })
}
