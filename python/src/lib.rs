//! `stlc._stlc`: the Python bindings of the `stlc` library (the package `stlc` in
//! `python/stlc/` re-exports them). A thin layer: every function converts its arguments,
//! calls the library's public API (with the GIL released around monitoring, compiling and
//! solving), and converts the result. Errors become `stlc.StlcError` subclasses carrying the
//! library's stable `stlc::` code.

use std::collections::BTreeMap;
use std::path::PathBuf;

use miette::{GraphicalReportHandler, GraphicalTheme};
use nalgebra::{DMatrix, DVector};
use numpy::{
    IntoPyArray, PyArray1, PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods,
};
use pyo3::create_exception;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use stlc::diag::JsonDiagnostic;
use stlc::hir::{self, Role, SignalId};
use stlc::koopman::{self, Dictionary, SignalNames, Transitions};
use stlc::milp::{self, CompileOptions, EncodeOptions, Encoding, MatrixForm, RobustGoal};
use stlc::model::{Matrices, ModelSignals, Quantity};
use stlc::monitor::{self, MonitorOptions, Trace};
use stlc::mpc::{
    CostKind, CostSettings, Deadline, InfeasibilityPolicy, InputCost, InputLimit,
    OpenLoopObjective, OutputCost, SolverBackend, StepStatus, Tolerance,
};
use stlc::solve::{self, SolveSettings};
use stlc::span::Source;
use stlc::{CheckOptions, Measurement, MpcSettings};

create_exception!(
    _stlc,
    StlcError,
    PyValueError,
    "An error of stlc. `code` is the stable `stlc::` code, the message the rendered report."
);
create_exception!(
    _stlc,
    SpecError,
    StlcError,
    "A spec that cannot be read or checked; `diagnostics` lists every diagnostic."
);
create_exception!(
    _stlc,
    MonitorError,
    StlcError,
    "A trace that does not fit the spec."
);
create_exception!(
    _stlc,
    CompileError,
    StlcError,
    "A spec that cannot be lowered or encoded with the given options."
);
create_exception!(
    _stlc,
    ModelError,
    StlcError,
    "A linear model or predictor that is malformed."
);
create_exception!(_stlc, FitError, StlcError, "An EDMD fit that failed.");
create_exception!(
    _stlc,
    MpcError,
    StlcError,
    "A controller that cannot be built, or a step that cannot be planned."
);

/// The plain (colourless, unwrapped) report of `err`.
fn rendered(err: &(dyn miette::Diagnostic + Send + Sync + 'static)) -> String {
    let handler = GraphicalReportHandler::new_themed(GraphicalTheme::unicode_nocolor())
        .with_links(false)
        .with_wrap_lines(false);
    let mut out = String::new();
    // Rendering into a String cannot fail on I/O; fall back to the message if it does.
    if handler.render_report(&mut out, err).is_err() {
        out = err.to_string();
    }
    out.trim_end().to_owned()
}

/// A Python exception of type `E` with `code` set.
fn raise<E: pyo3::PyTypeInfo>(py: Python<'_>, code: Option<String>, message: String) -> PyErr {
    let err = PyErr::new::<E, _>(message);
    // Setting an attribute on a fresh exception instance cannot fail in practice; the
    // exception is still raised (without `code`) if it does.
    let _ = err.value(py).setattr("code", code);
    err
}

/// `err` as exception `E`: the code of its diagnostic, the rendered report (against `src`
/// when the error points into the spec).
fn to_py<E: pyo3::PyTypeInfo, D: miette::Diagnostic + Send + Sync + 'static>(
    py: Python<'_>,
    err: D,
    src: Option<&Source>,
) -> PyErr {
    let code = err.code().map(|c| c.to_string());
    let message = match src {
        Some(src) => {
            let report = stlc::diag::report(err, src);
            rendered(report.as_ref())
        }
        None => rendered(&err),
    };
    raise::<E>(py, code, message)
}

/// A diagnostic of `stlc check`: code, severity, message, help and position.
#[pyclass(module = "stlc", frozen, get_all)]
#[derive(Clone)]
struct Diagnostic {
    /// The stable code (`stlc::check::unknown_signal`).
    code: String,
    /// `"error"` or `"warning"`.
    severity: String,
    /// The message.
    message: String,
    /// The help line, if any.
    help: Option<String>,
    /// The file name (or the name given to the text).
    file: String,
    /// 1-based line of the primary span.
    line: Option<usize>,
    /// 1-based column (in characters) of the primary span.
    column: Option<usize>,
}

#[pymethods]
impl Diagnostic {
    fn __repr__(&self) -> String {
        let at = match (self.line, self.column) {
            (Some(l), Some(c)) => format!(" at {}:{l}:{c}", self.file),
            _ => String::new(),
        };
        format!(
            "Diagnostic({} {}{at}: {})",
            self.severity, self.code, self.message
        )
    }
}

impl From<JsonDiagnostic> for Diagnostic {
    fn from(d: JsonDiagnostic) -> Self {
        Diagnostic {
            code: d.code,
            severity: match d.severity {
                stlc::diag::Severity::Error => "error".to_owned(),
                stlc::diag::Severity::Warning => "warning".to_owned(),
            },
            message: d.message,
            help: d.help,
            file: d.file,
            line: d.line,
            column: d.column,
        }
    }
}

fn check_options(params: Option<BTreeMap<String, f64>>) -> CheckOptions {
    CheckOptions {
        params: params.unwrap_or_default().into_iter().collect(),
        ..CheckOptions::default()
    }
}

/// Reads a spec file as the CLI does (UTF-8 errors become a diagnostic).
fn read_source(py: Python<'_>, path: &PathBuf) -> PyResult<(Source, stlc::diag::Diagnostics)> {
    let bytes = std::fs::read(path).map_err(|source| {
        to_py::<SpecError, _>(
            py,
            stlc::SpecError::Io {
                path: path.display().to_string(),
                source,
            },
            None,
        )
    })?;
    let (source, utf8) = stlc::syntax::decode(&path.display().to_string(), bytes);
    let mut diags = stlc::diag::Diagnostics::new();
    if let Some(e) = utf8 {
        diags.error(e);
    }
    Ok((source, diags))
}

/// Checks `source`; the spec when it has no errors, and every diagnostic.
fn check_source(
    source: &Source,
    mut diags: stlc::diag::Diagnostics,
    opts: &CheckOptions,
) -> (Option<hir::Spec>, stlc::diag::Diagnostics) {
    if diags.has_errors() {
        return (None, diags);
    }
    let checked = stlc::check_source(source, opts);
    diags.extend(checked.diagnostics);
    (checked.spec, diags)
}

/// Checks a spec file (`path`) or spec text (`text`); every diagnostic, errors and warnings.
#[pyfunction]
#[pyo3(signature = (*, path=None, text=None, name="<text>", params=None))]
fn _check(
    py: Python<'_>,
    path: Option<PathBuf>,
    text: Option<String>,
    name: &str,
    params: Option<BTreeMap<String, f64>>,
) -> PyResult<Vec<Diagnostic>> {
    let (source, diags) = match (path, text) {
        (Some(path), None) => read_source(py, &path)?,
        (None, Some(text)) => (Source::new(name, text), stlc::diag::Diagnostics::new()),
        _ => {
            return Err(PyValueError::new_err(
                "give exactly one of `path` and `text`",
            ));
        }
    };
    let opts = check_options(params);
    let (_, diags) = py.allow_threads(|| check_source(&source, diags, &opts));
    Ok(diags.to_json(&source).into_iter().map(Into::into).collect())
}

/// A checked spec: `Spec.load(path)` or `Spec.parse(text)`.
#[pyclass(module = "stlc", frozen)]
struct Spec {
    spec: hir::Spec,
    source: Source,
}

fn spec_from(
    py: Python<'_>,
    source: Source,
    diags: stlc::diag::Diagnostics,
    params: Option<BTreeMap<String, f64>>,
) -> PyResult<Spec> {
    let opts = check_options(params);
    let (spec, diags) = py.allow_threads(|| check_source(&source, diags, &opts));
    match spec {
        Some(spec) => Ok(Spec { spec, source }),
        None => {
            let message = format!(
                "`{}` has {} error(s)\n{}",
                source.name,
                diags.error_count(),
                diags.render_plain(&source).trim_end()
            );
            let list: Vec<Diagnostic> =
                diags.to_json(&source).into_iter().map(Into::into).collect();
            let code = list
                .iter()
                .find(|d| d.severity == "error")
                .map(|d| d.code.clone());
            let err = raise::<SpecError>(py, code, message);
            err.value(py).setattr("diagnostics", list)?;
            Err(err)
        }
    }
}

/// `value` as a float64 numpy array (`numpy.asarray(value, dtype=float64)`: lists, arrays
/// of other dtypes, pandas Series).
fn as_f64_array<'py>(
    name: &str,
    value: &Bound<'py, PyAny>,
) -> PyResult<PyReadonlyArrayDyn<'py, f64>> {
    if let Ok(array) = value.extract::<PyReadonlyArrayDyn<'py, f64>>() {
        return Ok(array);
    }
    let py = value.py();
    let converted = py
        .import("numpy")?
        .call_method1("asarray", (value, "float64"))
        .map_err(|e| PyValueError::new_err(format!("`{name}` is not an array of numbers: {e}")))?;
    converted.extract()
}

/// A numpy shape as Python prints it: `(3, 2)`, `(3,)`, `()`.
fn shape_text(shape: &[usize]) -> String {
    match shape {
        [n] => format!("({n},)"),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(ToString::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// How a trace's values for signal `name` are read.
fn trace_column(name: &str, values: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
    let array = as_f64_array(name, values)?;
    let shape = array.shape();
    if shape.len() != 1 {
        return Err(raise::<MonitorError>(
            values.py(),
            Some("stlc::monitor::trace_shape".to_owned()),
            format!(
                "the trace's values of `{name}` have shape {}; a signal is a 1-D array",
                shape_text(shape)
            ),
        ));
    }
    Ok(array.as_array().iter().copied().collect())
}

/// A verdict of one requirement: at sample 0 and at every sample.
#[pyclass(module = "stlc", frozen)]
struct Verdict {
    #[pyo3(get)]
    name: String,
    #[pyo3(get)]
    satisfied: bool,
    #[pyo3(get)]
    robustness: f64,
    per_sample: Py<PyArray1<f64>>,
    satisfied_per_sample: Py<PyArray1<bool>>,
}

#[pymethods]
impl Verdict {
    /// Robustness at every sample (numpy, float64).
    #[getter]
    fn robustness_per_sample(&self, py: Python<'_>) -> Py<PyArray1<f64>> {
        self.per_sample.clone_ref(py)
    }

    /// Satisfaction at every sample (numpy, bool).
    #[getter]
    fn satisfied_per_sample(&self, py: Python<'_>) -> Py<PyArray1<bool>> {
        self.satisfied_per_sample.clone_ref(py)
    }

    fn __bool__(&self) -> bool {
        self.satisfied
    }

    fn __repr__(&self) -> String {
        format!(
            "Verdict(name={:?}, satisfied={}, robustness={})",
            self.name,
            if self.satisfied { "True" } else { "False" },
            self.robustness
        )
    }
}

fn encoding_of(encoding: &str) -> PyResult<Encoding> {
    match encoding {
        "boolean" => Ok(Encoding::Boolean),
        "robust" => Ok(Encoding::Robust(RobustGoal::Maximize)),
        other => Err(PyValueError::new_err(format!(
            "unknown encoding `{other}`; use \"boolean\" or \"robust\""
        ))),
    }
}

#[pymethods]
impl Spec {
    /// Reads and checks the spec file `path`; raises `SpecError`.
    #[staticmethod]
    #[pyo3(signature = (path, *, params=None))]
    fn load(
        py: Python<'_>,
        path: PathBuf,
        params: Option<BTreeMap<String, f64>>,
    ) -> PyResult<Spec> {
        let (source, diags) = read_source(py, &path)?;
        spec_from(py, source, diags, params)
    }

    /// Checks spec text (`name` names it in diagnostics); raises `SpecError`.
    #[staticmethod]
    #[pyo3(signature = (text, *, name="<text>", params=None))]
    fn parse(
        py: Python<'_>,
        text: String,
        name: &str,
        params: Option<BTreeMap<String, f64>>,
    ) -> PyResult<Spec> {
        spec_from(
            py,
            Source::new(name, text),
            stlc::diag::Diagnostics::new(),
            params,
        )
    }

    /// The sampling period, seconds.
    #[getter]
    fn period(&self) -> f64 {
        self.spec.period_s
    }

    /// The declared signals: name → role (`input`, `output`, `state`, `disturbance`).
    #[getter]
    fn signals(&self) -> Vec<(String, &'static str)> {
        self.spec
            .signals
            .iter()
            .map(|s| {
                let role = match s.role {
                    Role::Input => "input",
                    Role::Output => "output",
                    Role::State => "state",
                    Role::Disturbance => "disturbance",
                };
                (s.name.clone(), role)
            })
            .collect()
    }

    /// The requirement names, in the order they are written.
    #[getter]
    fn requirements(&self) -> Vec<String> {
        monitor::in_source_order(&self.spec)
            .into_iter()
            .filter_map(|i| self.spec.requirements.get(i).map(|r| r.name.clone()))
            .collect()
    }

    /// Evaluates every requirement over `trace` (signal name -> values, one per sample: a
    /// dict of arrays or a pandas DataFrame; keys that are not signals of the spec, such as
    /// `time`, are ignored). `period` is the trace's sampling period in seconds, checked
    /// against the spec's when given. Returns name -> `Verdict`, in the order the
    /// requirements are written.
    #[pyo3(signature = (trace, period=None))]
    fn monitor<'py>(
        &self,
        py: Python<'py>,
        trace: &Bound<'py, PyAny>,
        period: Option<f64>,
    ) -> PyResult<Bound<'py, PyDict>> {
        if let Some(period) = period {
            monitor::check_period(&self.spec, period)
                .map_err(|e| to_py::<MonitorError, _>(py, e, None))?;
        }
        let mut columns: Vec<(SignalId, Vec<f64>)> = Vec::new();
        let mut len = None;
        for (index, signal) in self.spec.signals.iter().enumerate() {
            if trace.contains(&signal.name)? {
                let values = trace_column(&signal.name, &trace.get_item(&signal.name)?)?;
                len.get_or_insert(values.len());
                let id = SignalId(u32::try_from(index).unwrap_or(u32::MAX));
                columns.push((id, values));
            }
        }
        let spec = &self.spec;
        let source = &self.source;
        let verdicts = py
            .allow_threads(|| {
                let trace = Trace::with_len(len.unwrap_or(0), columns)?;
                monitor::evaluate_full(
                    spec,
                    &monitor::in_source_order(spec),
                    &trace,
                    &MonitorOptions::default(),
                )
            })
            .map_err(|e| {
                // Traces name signals by id; say which signal by name.
                let e = named_signal(spec, e);
                to_py::<MonitorError, _>(py, e, Some(source))
            })?;
        let out = PyDict::new(py);
        for v in verdicts {
            let name = v.name.clone();
            let verdict = Verdict {
                satisfied: v.satisfied.first().copied().unwrap_or(false),
                robustness: v.robustness.first().copied().unwrap_or(f64::NEG_INFINITY),
                name: v.name,
                per_sample: v.robustness.into_pyarray(py).unbind(),
                satisfied_per_sample: v.satisfied.into_pyarray(py).unbind(),
            };
            out.set_item(name, Py::new(py, verdict)?)?;
        }
        Ok(out)
    }

    /// Compiles the spec to a MILP over free signal columns at samples `0 ..= horizon`.
    #[pyo3(signature = (horizon, end=None, encoding="boolean"))]
    fn compile(
        &self,
        py: Python<'_>,
        horizon: u32,
        end: Option<u32>,
        encoding: &str,
    ) -> PyResult<Milp> {
        let opts = CompileOptions {
            horizon,
            end,
            encode: EncodeOptions {
                encoding: encoding_of(encoding)?,
                ..EncodeOptions::default()
            },
        };
        let spec = &self.spec;
        let compiled = py
            .allow_threads(|| milp::compile(spec, &opts))
            .map_err(|e| to_py::<CompileError, _>(py, e, Some(&self.source)))?;
        let mut signal_columns: BTreeMap<String, Vec<Option<usize>>> = BTreeMap::new();
        for (index, var) in compiled.model.vars().iter().enumerate() {
            let Some((signal, sample)) = var.signal else {
                continue;
            };
            let Some(declared) = spec.signals.get(signal.index()) else {
                continue;
            };
            let slot = signal_columns.entry(declared.name.clone()).or_default();
            let sample = sample as usize;
            if slot.len() <= sample {
                slot.resize(sample + 1, None);
            }
            if let Some(column) = slot.get_mut(sample) {
                *column = Some(index);
            }
        }
        Ok(Milp {
            title: self.source.name.to_string(),
            matrix: MatrixForm::new(&compiled.model),
            rho: compiled.encoded.rho.map(|v| v.index()),
            model: compiled.model,
            signal_columns,
        })
    }

    fn __repr__(&self) -> String {
        format!(
            "Spec({:?}, period={} s, requirements={:?})",
            &*self.source.name,
            self.spec.period_s,
            self.requirements()
        )
    }
}

/// `err` with the signal named in its message where the monitor only knows its id.
fn named_signal(spec: &hir::Spec, err: monitor::MonitorError) -> NamedMonitorError {
    let name = |id: SignalId| {
        spec.signals
            .get(id.index())
            .map(|s| s.name.clone())
            .unwrap_or_default()
    };
    let signal = match &err {
        monitor::MonitorError::NonFiniteSample(e) => Some(name(e.signal)),
        monitor::MonitorError::LengthMismatch(e) => Some(name(e.signal)),
        monitor::MonitorError::DuplicateSignal(e) => Some(name(e.signal)),
        _ => None,
    };
    NamedMonitorError { signal, err }
}

/// A monitor error and the name of the signal it is about.
#[derive(Debug, thiserror::Error)]
#[error("{}{err}", signal.as_ref().map(|s| format!("signal `{s}`: ")).unwrap_or_default())]
struct NamedMonitorError {
    signal: Option<String>,
    err: monitor::MonitorError,
}

impl miette::Diagnostic for NamedMonitorError {
    fn code<'a>(&'a self) -> Option<Box<dyn std::fmt::Display + 'a>> {
        self.err.code()
    }
    fn help<'a>(&'a self) -> Option<Box<dyn std::fmt::Display + 'a>> {
        self.err.help()
    }
    fn labels(&self) -> Option<Box<dyn Iterator<Item = miette::LabeledSpan> + '_>> {
        self.err.labels()
    }
}

/// A compiled MILP: text forms and the arrays of `scipy.optimize.milp`.
#[pyclass(module = "stlc", frozen)]
struct Milp {
    title: String,
    model: milp::MilpModel,
    matrix: MatrixForm,
    rho: Option<usize>,
    signal_columns: BTreeMap<String, Vec<Option<usize>>>,
}

#[pymethods]
impl Milp {
    /// The model in CPLEX LP format (as `stlc compile --emit lp`).
    fn to_lp(&self) -> String {
        milp::print::lp(&self.model, &self.title)
    }

    /// The model in free MPS format.
    fn to_mps(&self) -> String {
        milp::print::mps(&self.model, &self.title)
    }

    /// The keyword arguments of `scipy.optimize.milp`: `c`, `constraints` (a
    /// `LinearConstraint` over a CSR matrix), `bounds` (`Bounds`) and `integrality`, so that
    /// `scipy.optimize.milp(**m.to_scipy())` solves the model (a maximisation is negated;
    /// `objective_offset` is then added to the optimum). With `sparse=False`, no scipy
    /// objects: `A` is `(data, indices, indptr, shape)`, the bounds are pairs of arrays.
    #[pyo3(signature = (sparse=true))]
    fn to_scipy<'py>(&self, py: Python<'py>, sparse: bool) -> PyResult<Bound<'py, PyDict>> {
        let m = &self.matrix;
        let d = PyDict::new(py);
        let shape = (m.num_rows(), m.num_cols());
        let csr = (
            m.data.clone().into_pyarray(py),
            m.indices.clone().into_pyarray(py),
            m.indptr.clone().into_pyarray(py),
        );
        let row_lo = m.row_lo.clone().into_pyarray(py);
        let row_hi = m.row_hi.clone().into_pyarray(py);
        let col_lo = m.col_lo.clone().into_pyarray(py);
        let col_hi = m.col_hi.clone().into_pyarray(py);
        d.set_item("c", m.c.clone().into_pyarray(py))?;
        d.set_item("integrality", m.integrality.clone().into_pyarray(py))?;
        if sparse {
            let optimize = py.import("scipy.optimize")?;
            let matrix = py
                .import("scipy.sparse")?
                .call_method1("csr_array", (csr, shape))?;
            d.set_item(
                "bounds",
                optimize.getattr("Bounds")?.call1((col_lo, col_hi))?,
            )?;
            if shape.0 > 0 {
                d.set_item(
                    "constraints",
                    optimize
                        .getattr("LinearConstraint")?
                        .call1((matrix, row_lo, row_hi))?,
                )?;
            }
        } else {
            d.set_item("A", (csr.0, csr.1, csr.2, shape))?;
            d.set_item("row_bounds", (row_lo, row_hi))?;
            d.set_item("bounds", (col_lo, col_hi))?;
        }
        Ok(d)
    }

    /// The constant of the objective, and whether the model maximises (its optimum is
    /// `-(c . x + offset)` of the minimisation `to_scipy` states).
    #[getter]
    fn objective_offset(&self) -> f64 {
        self.matrix.objective_offset
    }

    /// True if the model maximises (the arrays are negated).
    #[getter]
    fn maximize(&self) -> bool {
        matches!(self.matrix.sense, milp::Sense::Maximize)
    }

    /// Column names, as in the LP file.
    #[getter]
    fn columns(&self) -> Vec<String> {
        self.matrix.col_names.clone()
    }

    /// Row names, as in the LP file.
    #[getter]
    fn rows(&self) -> Vec<String> {
        self.matrix.row_names.clone()
    }

    /// The column of the robustness variable `rho` (robust encoding only).
    #[getter]
    fn rho_column(&self) -> Option<usize> {
        self.rho
    }

    /// Signal columns: signal name → list (by sample) of column indices (None where the
    /// MILP has no column for that sample).
    #[getter]
    fn signal_columns<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (name, cols) in &self.signal_columns {
            d.set_item(name, cols.clone())?;
        }
        Ok(d)
    }

    fn __repr__(&self) -> String {
        format!(
            "Milp({} rows, {} columns, {} integer)",
            self.model.num_rows(),
            self.model.num_vars(),
            self.model.num_integer_vars()
        )
    }
}

/// A 2-D float array as a matrix (`rows x cols` expected when given).
fn matrix(name: &str, value: &Bound<'_, PyAny>) -> PyResult<DMatrix<f64>> {
    let array = as_f64_array(name, value)?;
    let a = array.as_array();
    match a.shape() {
        [r, c] => Ok(DMatrix::from_fn(*r, *c, |i, j| a[[i, j]])),
        shape => Err(raise::<ModelError>(
            value.py(),
            Some("stlc::model::shape".to_owned()),
            format!(
                "`{name}` has shape {}; a matrix is a 2-D array",
                shape_text(shape)
            ),
        )),
    }
}

fn vector(name: &str, value: &Bound<'_, PyAny>) -> PyResult<DVector<f64>> {
    let array = as_f64_array(name, value)?;
    let a = array.as_array();
    match a.shape() {
        [n] => Ok(DVector::from_iterator(*n, a.iter().copied())),
        shape => Err(raise::<ModelError>(
            value.py(),
            Some("stlc::model::shape".to_owned()),
            format!(
                "`{name}` has shape {}; a vector is a 1-D array",
                shape_text(shape)
            ),
        )),
    }
}

fn to_numpy<'py>(py: Python<'py>, m: &DMatrix<f64>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let rows: Vec<f64> = (0..m.nrows())
        .flat_map(|i| (0..m.ncols()).map(move |j| m[(i, j)]))
        .collect();
    rows.into_pyarray(py).reshape(vec![m.nrows(), m.ncols()])
}

/// A model signal given from Python: a name, or a `(name, unit)` pair.
#[derive(FromPyObject)]
enum NameUnit {
    Pair(String, String),
    Name(String),
}

/// The quantities of `given`, or `prefix1 .. prefixN` without units.
fn named(given: Option<Vec<NameUnit>>, prefix: &str, n: usize) -> Vec<Quantity> {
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
struct LinearModel {
    model: stlc::LinearModel,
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
        let a = matrix("A", A)?;
        let b = matrix("B", B)?;
        let n = a.nrows();
        let m = b.ncols();
        let c = match C {
            Some(c) => matrix("C", c)?,
            None => DMatrix::identity(n, n),
        };
        let q = c.nrows();
        let e = match E {
            Some(e) => matrix("E", e)?,
            None => DMatrix::zeros(n, disturbances.as_ref().map_or(0, Vec::len)),
        };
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
            f: f.map_or_else(|| Ok(DVector::zeros(n)), |v| vector("f", v))?,
            c,
            d: D.map_or_else(|| Ok(DMatrix::zeros(q, m)), |v| matrix("D", v))?,
            g: g.map_or_else(|| Ok(DVector::zeros(q)), |v| vector("g", v))?,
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

    #[getter(A)]
    fn a<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        to_numpy(py, &self.model.matrices().a)
    }
    #[getter(B)]
    fn b<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        to_numpy(py, &self.model.matrices().b)
    }
    #[getter(C)]
    fn c<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        to_numpy(py, &self.model.matrices().c)
    }
    #[getter(D)]
    fn d<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        to_numpy(py, &self.model.matrices().d)
    }
    #[getter(E)]
    fn e<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        to_numpy(py, &self.model.matrices().e)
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

    /// One step `A x + B u + E w + f`.
    #[pyo3(signature = (x, u, w=None))]
    fn step<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        u: &Bound<'py, PyAny>,
        w: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let x = vector("x", x)?;
        let u = vector("u", u)?;
        let w = match w {
            Some(w) => vector("w", w)?,
            None => DVector::zeros(self.model.signals().disturbances.len()),
        };
        let m = self.model.matrices();
        let ok = x.len() == m.a.ncols() && u.len() == m.b.ncols() && w.len() == m.e.ncols();
        if !ok {
            return Err(raise::<ModelError>(
                py,
                Some("stlc::model::shape".to_owned()),
                format!(
                    "step needs x of {}, u of {} and w of {} values; got {}, {} and {}",
                    m.a.ncols(),
                    m.b.ncols(),
                    m.e.ncols(),
                    x.len(),
                    u.len(),
                    w.len()
                ),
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

fn names(q: &[Quantity]) -> Vec<String> {
    q.iter().map(|q| q.name.clone()).collect()
}

/// A Koopman (EDMD) or linearized predictor: a linear model over lifted states.
#[pyclass(module = "stlc", frozen)]
#[derive(Clone)]
struct Predictor {
    predictor: koopman::Predictor,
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
        let x = vector("x", x)?;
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

fn rows_of(name: &str, value: &Bound<'_, PyAny>) -> PyResult<Vec<Vec<f64>>> {
    let m = matrix(name, value)?;
    Ok((0..m.nrows())
        .map(|i| m.row(i).iter().copied().collect())
        .collect())
}

/// One row per transition: a matrix (`K x m`), or a vector (`K`) for one signal.
fn signal_rows(name: &str, value: &Bound<'_, PyAny>) -> PyResult<Vec<Vec<f64>>> {
    let array = as_f64_array(name, value)?;
    if array.as_array().ndim() == 1 {
        return Ok(vector(name, value)?.iter().map(|v| vec![*v]).collect());
    }
    rows_of(name, value)
}

/// EDMD from transitions `x0 -> x1` under `u`, `w` (one row per transition; `u` and `w`
/// are matrices with one column per input and disturbance of the plant, or vectors for one).
#[pyfunction]
#[allow(clippy::too_many_arguments)]
#[pyo3(signature = (x0, u, w, x1, *, plant="reconstructed", observables="paper", period=60.0))]
fn _fit(
    py: Python<'_>,
    x0: &Bound<'_, PyAny>,
    u: &Bound<'_, PyAny>,
    w: &Bound<'_, PyAny>,
    x1: &Bound<'_, PyAny>,
    plant: &str,
    observables: &str,
    period: f64,
) -> PyResult<Predictor> {
    let plant = stlc::Plant::load(plant).map_err(|e| to_py::<FitError, _>(py, e, None))?;
    let mut data = Transitions::new(SignalNames::of(&plant));
    let (x0, u, w, x1) = (
        rows_of("x0", x0)?,
        signal_rows("u", u)?,
        signal_rows("w", w)?,
        rows_of("x1", x1)?,
    );
    let k = x0.len();
    if [u.len(), w.len(), x1.len()].iter().any(|l| *l != k) {
        return Err(raise::<FitError>(
            py,
            Some("stlc::koopman::data_shape".to_owned()),
            "x0, u, w and x1 need one row per transition each".to_owned(),
        ));
    }
    for (i, (((x0, u), w), x1)) in x0.into_iter().zip(u).zip(w).zip(x1).enumerate() {
        data.push(x0, u, w, x1, i);
    }
    let states: Vec<String> = plant.states().iter().map(|v| v.name.clone()).collect();
    let dictionary = if observables == "paper" {
        Ok(Dictionary::paper())
    } else {
        Dictionary::from_spec(observables, &states)
    }
    .map_err(|e| to_py::<FitError, _>(py, e, None))?;
    let predictor = py
        .allow_threads(|| koopman::fit_edmd(&plant, &dictionary, &data, period))
        .map_err(|e| to_py::<FitError, _>(py, e, None))?;
    Ok(Predictor { predictor })
}

/// The inputs, status and prediction of one MPC step.
#[pyclass(module = "stlc", frozen)]
struct Decision {
    #[pyo3(get)]
    sample: u32,
    #[pyo3(get)]
    status: &'static str,
    #[pyo3(get)]
    violation: Option<f64>,
    #[pyo3(get)]
    objective: Option<f64>,
    #[pyo3(get)]
    input_names: Vec<String>,
    /// Relative gap of an `incumbent` plan at the deadline (None for other statuses).
    #[pyo3(get)]
    gap: Option<f64>,
    /// The smallest robustness over the requirements of the predicted trajectory, as the
    /// monitor scores it (None without a plan).
    #[pyo3(get)]
    predicted_robustness: Option<f64>,
    /// With `Mpc(monitor=True)`: the plant-side verdicts decided by the sample completed
    /// since the last decision (`Decided`, every requirement in source order).
    #[pyo3(get)]
    verdicts: Vec<Decided>,
    /// Wall time of the library's `Mpc::plan` call, seconds (the Python overhead of
    /// `Mpc.plan` is its wall time minus this; scripts/python-perf.py).
    #[pyo3(get)]
    plan_s: f64,
    decision: stlc::Decision,
}

#[pymethods]
impl Decision {
    /// The inputs to apply now (one per spec input), or None without a plan.
    #[getter]
    fn inputs<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.decision.inputs().map(|u| u.into_pyarray(py))
    }

    /// Per input: planned values at samples `k .. k + Np - 1` (rows), shape (inputs, Np).
    #[getter]
    fn planned_inputs<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let p = &self.decision.planned_inputs;
        let cols = p.first().map_or(0, Vec::len);
        let m = DMatrix::from_fn(p.len(), cols, |i, j| {
            p.get(i).and_then(|r| r.get(j)).copied().unwrap_or(f64::NAN)
        });
        to_numpy(py, &m)
    }

    /// Predicted signals under the plan: name → values at samples `k ..= k + Np`.
    #[getter]
    fn predicted<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for p in &self.decision.predicted {
            d.set_item(&p.name, p.values.clone().into_pyarray(py))?;
        }
        Ok(d)
    }

    /// True when the plan meets the spec as written (no softening).
    #[getter]
    fn feasible(&self) -> bool {
        self.decision.is_feasible()
    }

    /// Solver statistics: build and solve seconds, rows, binaries, solves.
    #[getter]
    fn stats<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = &self.decision.stats;
        let d = PyDict::new(py);
        d.set_item("build_s", s.build_s)?;
        d.set_item("solve_s", s.solve_s)?;
        d.set_item("rows", s.rows)?;
        d.set_item("binaries", s.binaries)?;
        d.set_item("solves", s.solves)?;
        Ok(d)
    }

    fn __repr__(&self) -> String {
        format!(
            "Decision(sample={}, status={:?}, inputs={:?})",
            self.sample,
            self.status,
            self.decision.inputs()
        )
    }
}

impl Decision {
    /// The Python decision of `decision`; `requirements` names the hosted monitor's
    /// requirements (`Mpc::monitored_requirements`).
    fn new(decision: stlc::Decision, requirements: &[String]) -> Self {
        let violation = match decision.status {
            StepStatus::Softened { violation } => Some(violation),
            _ => None,
        };
        let gap = match decision.status {
            StepStatus::Incumbent { gap } => Some(gap),
            _ => None,
        };
        Decision {
            sample: decision.sample,
            status: decision.status.label(),
            violation,
            gap,
            objective: decision.objective,
            predicted_robustness: decision.predicted_robustness,
            input_names: decision.input_names.clone(),
            verdicts: decided(&decision.verdicts, requirements),
            plan_s: 0.0,
            decision,
        }
    }
}

/// A verdict of the hosted monitor: one requirement at one sample.
#[pyclass(module = "stlc", frozen, get_all)]
#[derive(Clone)]
struct Decided {
    /// The requirement's name.
    requirement: String,
    /// Its position in `Mpc.monitored_requirements` (source order).
    index: usize,
    /// The sample the verdict is about (0 for the first).
    sample: u64,
    /// Boolean satisfaction at that sample.
    satisfied: bool,
    /// Robustness at that sample.
    robustness: f64,
}

#[pymethods]
impl Decided {
    fn __repr__(&self) -> String {
        format!(
            "Decided(requirement={:?}, sample={}, satisfied={}, robustness={})",
            self.requirement,
            self.sample,
            if self.satisfied { "True" } else { "False" },
            self.robustness
        )
    }
}

fn decided(verdicts: &[monitor::Decided], requirements: &[String]) -> Vec<Decided> {
    verdicts
        .iter()
        .map(|d| Decided {
            requirement: requirements.get(d.requirement).cloned().unwrap_or_default(),
            index: d.requirement,
            sample: d.sample,
            satisfied: d.satisfied,
            robustness: d.robustness,
        })
        .collect()
}

/// The `cost` argument of `Mpc`.
#[derive(Default)]
struct CostArg {
    outputs: Option<BTreeMap<String, (f64, f64)>>,
    inputs: Option<BTreeMap<String, f64>>,
    kind: Option<String>,
    tolerance: Option<f64>,
}

impl CostArg {
    fn from_dict(d: &Bound<'_, PyDict>) -> PyResult<Self> {
        let mut cost = CostArg::default();
        for (key, value) in d.iter() {
            let key: String = key.extract()?;
            match key.as_str() {
                "outputs" => cost.outputs = Some(value.extract()?),
                "inputs" => cost.inputs = Some(value.extract()?),
                "kind" => cost.kind = Some(value.extract()?),
                "tolerance" => cost.tolerance = Some(value.extract()?),
                other => {
                    return Err(PyValueError::new_err(format!(
                        "unknown cost key `{other}`; use outputs, inputs, kind, tolerance"
                    )));
                }
            }
        }
        Ok(cost)
    }
}

/// The receding-horizon controller: compiled once, `plan` per sample.
#[pyclass(module = "stlc")]
struct Mpc {
    mpc: stlc::Mpc,
}

fn cost_kind(kind: &str) -> PyResult<CostKind> {
    match kind {
        "exact" => Ok(CostKind::Exact),
        "l1" => Ok(CostKind::L1),
        other => Err(PyValueError::new_err(format!(
            "unknown cost kind `{other}`; use \"exact\" or \"l1\""
        ))),
    }
}

fn policy(policy: &str) -> PyResult<InfeasibilityPolicy> {
    match policy {
        "soften" => Ok(InfeasibilityPolicy::Soften),
        "stop" => Ok(InfeasibilityPolicy::Stop),
        other => Err(PyValueError::new_err(format!(
            "unknown policy `{other}`; use \"soften\" or \"stop\""
        ))),
    }
}

fn backend(backend: &str) -> PyResult<SolverBackend> {
    match backend {
        "branch-and-bound" => Ok(SolverBackend::BranchAndBound),
        "highs" => Ok(SolverBackend::Highs),
        other => Err(PyValueError::new_err(format!(
            "unknown backend `{other}`; use \"branch-and-bound\" or \"highs\""
        ))),
    }
}

#[pymethods]
impl Mpc {
    /// The controller of `spec` over `model` (a `LinearModel` or a `Predictor`), compiled
    /// once. `cost`: `{"outputs": {name: (weight, reference)}, "inputs": {name: weight},
    /// "kind": "exact" | "l1", "tolerance": float}`; `input_limits`: `{name: (lo, hi)}`;
    /// `end`: the run's end in seconds (None: open-ended); `policy`: "soften" or "stop";
    /// `backend`: "branch-and-bound" or "highs"; `monitor`: host a streaming monitor of
    /// the measured signals (`Decision.verdicts`, `finish_monitor`). A per-step deadline,
    /// `deadline` in seconds or `relaxation_budget` convex relaxations (one of the two):
    /// a step that runs out applies the best incumbent, else the previous plan shifted,
    /// else `safe_input` (one value per spec input; default: the constant input the
    /// monitor scores best), with `Decision.status` "incumbent", "shifted_plan" or
    /// "safe_input". `warm_start`: seed each step with the previous plan's binaries.
    #[new]
    #[allow(clippy::too_many_arguments)]
    #[pyo3(signature = (spec, model, *, horizon=10, cost=None, end=None, policy="soften", margin=0.0, margin_growth=0.0, input_limits=None, time_limit=None, mip_gap=None, backend="branch-and-bound", monitor=false, deadline=None, relaxation_budget=None, safe_input=None, warm_start=false))]
    fn new(
        py: Python<'_>,
        spec: &Spec,
        model: &Bound<'_, PyAny>,
        horizon: usize,
        cost: Option<&Bound<'_, PyDict>>,
        end: Option<f64>,
        policy: &str,
        margin: f64,
        margin_growth: f64,
        input_limits: Option<BTreeMap<String, (f64, f64)>>,
        time_limit: Option<f64>,
        mip_gap: Option<f64>,
        backend: &str,
        monitor: bool,
        deadline: Option<f64>,
        relaxation_budget: Option<usize>,
        safe_input: Option<Vec<f64>>,
        warm_start: bool,
    ) -> PyResult<Self> {
        let deadline = match (deadline, relaxation_budget) {
            (Some(_), Some(_)) => {
                return Err(PyValueError::new_err(
                    "give `deadline` (seconds) or `relaxation_budget` (relaxations), not both",
                ));
            }
            (Some(s), None) => Some(Deadline::Seconds(s)),
            (None, Some(n)) => Some(Deadline::Relaxations(n)),
            (None, None) => None,
        };
        let cost = cost
            .map(CostArg::from_dict)
            .transpose()?
            .unwrap_or_default();
        let cost_kind = cost.kind.as_deref().unwrap_or("exact");
        let tolerance = cost.tolerance;
        let outputs: Vec<(String, f64, f64)> = cost
            .outputs
            .unwrap_or_default()
            .into_iter()
            .map(|(k, (w, r))| (k, w, r))
            .collect();
        let inputs: Vec<(String, f64)> = cost.inputs.unwrap_or_default().into_iter().collect();
        let input_limits: Vec<(String, f64, f64)> = input_limits
            .unwrap_or_default()
            .into_iter()
            .map(|(k, (lo, hi))| (k, lo, hi))
            .collect();
        let defaults = MpcSettings::default();
        let mut solver = defaults.solver.clone();
        solver.backend = self::backend(backend)?;
        solver.warm_start = warm_start;
        if let Some(t) = time_limit {
            solver.time_limit_s = t;
        }
        if let Some(g) = mip_gap {
            solver.mip_gap = g;
        }
        // Settings the bindings do not expose yet keep the library's defaults.
        #[allow(clippy::needless_update)]
        let settings = MpcSettings {
            horizon,
            end_s: end,
            cost: CostSettings {
                kind: self::cost_kind(cost_kind)?,
                exact_tolerance: tolerance
                    .map(Tolerance)
                    .unwrap_or(defaults.cost.exact_tolerance),
                outputs: outputs
                    .into_iter()
                    .map(|(signal, weight, reference)| OutputCost {
                        signal,
                        weight,
                        reference,
                    })
                    .collect(),
                inputs: inputs
                    .into_iter()
                    .map(|(input, weight)| InputCost { input, weight })
                    .collect(),
            },
            policy: self::policy(policy)?,
            margin,
            margin_growth,
            input_limits: input_limits
                .into_iter()
                .map(|(input, lo, hi)| InputLimit { input, lo, hi })
                .collect(),
            solver,
            monitor,
            deadline,
            safe_input,
            ..defaults
        };
        let prediction: stlc::PredictionModel = if let Ok(p) = model.downcast::<Predictor>() {
            (&p.get().predictor).into()
        } else if let Ok(m) = model.downcast::<LinearModel>() {
            (&m.get().model).into()
        } else {
            return Err(PyValueError::new_err(
                "`model` must be a stlc.LinearModel or a stlc.Predictor",
            ));
        };
        let source = spec.source.clone();
        let mpc = py
            .allow_threads(|| stlc::Mpc::new(&spec.spec, prediction, settings))
            .map_err(|e| to_py::<MpcError, _>(py, e, Some(&source)))?;
        for w in mpc.warnings() {
            let message = std::ffi::CString::new(format!("stlc::mpc::short_horizon: {w}"))
                .unwrap_or_default();
            PyErr::warn(
                py,
                &py.get_type::<pyo3::exceptions::PyUserWarning>(),
                &message,
                1,
            )?;
        }
        Ok(Mpc { mpc })
    }

    /// Plans sample `k` from the measured `state` and a disturbance `forecast` (one row per
    /// disturbance, one column per horizon sample; a 1-D array is one value per
    /// disturbance, held over the horizon).
    #[pyo3(signature = (k, state, forecast=None))]
    fn plan(
        &mut self,
        py: Python<'_>,
        k: u32,
        state: &Bound<'_, PyAny>,
        forecast: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Decision> {
        let state: Vec<f64> = vector("state", state)?.iter().copied().collect();
        let horizon = self.mpc.settings().horizon;
        let forecast = match forecast {
            None => Vec::new(),
            Some(f) => {
                let array = as_f64_array("forecast", f)?;
                let a = array.as_array();
                match a.shape() {
                    [_] => a.iter().map(|&w| vec![w; horizon]).collect(),
                    [r, c] => (0..*r)
                        .map(|i| (0..*c).map(|j| a[[i, j]]).collect())
                        .collect(),
                    shape => {
                        return Err(raise::<MpcError>(
                            py,
                            Some("stlc::mpc::length".to_owned()),
                            format!(
                                "`forecast` has shape {}; give one row per disturbance",
                                shape_text(shape)
                            ),
                        ));
                    }
                }
            }
        };
        let measurement = Measurement { state, forecast };
        let mpc = &mut self.mpc;
        let (decision, elapsed) = py.allow_threads(|| {
            let started = std::time::Instant::now();
            let decision = mpc.plan(k, &measurement);
            (decision, started.elapsed().as_secs_f64())
        });
        let decision = decision.map_err(|e| to_py::<MpcError, _>(py, e, None))?;
        let mut decision = Decision::new(decision, self.mpc.monitored_requirements());
        decision.plan_s = elapsed;
        Ok(decision)
    }

    /// Ends the hosted monitor's trace (`monitor=True`): pushes the last complete sample and
    /// returns every verdict not decided yet (empty without the monitor).
    fn finish_monitor(&mut self, py: Python<'_>) -> PyResult<Vec<Decided>> {
        let verdicts = self
            .mpc
            .finish_monitor()
            .map_err(|e| to_py::<MpcError, _>(py, e, None))?;
        Ok(decided(&verdicts, self.mpc.monitored_requirements()))
    }

    /// The requirements of the hosted monitor, in source order (empty without it).
    #[getter]
    fn monitored_requirements(&self) -> Vec<String> {
        self.mpc.monitored_requirements().to_vec()
    }

    /// Forgets the history (a new run from sample 0).
    fn reset(&mut self) {
        self.mpc.reset();
    }

    /// The last sample of the run (`end / period`), None for an open-ended controller.
    #[getter]
    fn end_sample(&self) -> Option<u32> {
        self.mpc.end_sample()
    }

    /// The spec's input names, in the order of `Decision.inputs`.
    #[getter]
    fn input_names(&self) -> Vec<String> {
        self.mpc.input_names()
    }

    /// The model's disturbance names, in the order of the forecast rows.
    #[getter]
    fn disturbance_names(&self) -> Vec<String> {
        self.mpc.disturbance_names()
    }

    /// The prediction horizon, samples.
    #[getter]
    fn horizon(&self) -> usize {
        self.mpc.settings().horizon
    }

    /// What the controller cannot promise: one message per requirement that looks further
    /// ahead than the horizon (`stlc::mpc::short_horizon`; samples past the horizon count as
    /// met). Also issued as a Python `UserWarning` when the controller is built.
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.mpc
            .warnings()
            .iter()
            .map(|w| format!("stlc::mpc::short_horizon: {w}"))
            .collect()
    }
}

/// The result of `stlc.solve`: status, robustness, trajectory and the monitor's verdicts.
#[pyclass(module = "stlc", frozen)]
struct Solution {
    /// `"optimal"`, `"infeasible"` or `"solver_limit"` (with `strict=False`).
    #[pyo3(get)]
    status: &'static str,
    /// The MILP's `rho` (robustness objective).
    #[pyo3(get)]
    rho: Option<f64>,
    /// The objective value (robustness objective: `rho`; cost objective: the cost).
    #[pyo3(get)]
    objective: Option<f64>,
    /// True when there is a trajectory and the monitor confirms every requirement.
    #[pyo3(get)]
    verified: bool,
    solution: solve::Solution,
}

#[pymethods]
impl Solution {
    /// The trajectory: signal name → values at samples `0 ..= horizon` (inputs: the last
    /// one held at `horizon`), None without a solution.
    #[getter]
    fn trajectory<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(t) = &self.solution.trajectory else {
            return Ok(None);
        };
        let d = PyDict::new(py);
        for (name, _, values) in &t.signals {
            d.set_item(name, values.clone().into_pyarray(py))?;
        }
        Ok(Some(d))
    }

    /// The time of each sample, seconds (None without a solution).
    #[getter]
    fn time<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.solution
            .trajectory
            .as_ref()
            .map(|t| t.time_s.clone().into_pyarray(py))
    }

    /// The monitor's verdict on the trajectory at sample 0: requirement name →
    /// `(satisfied, robustness)`, in source order (empty without a solution).
    #[getter]
    fn verdicts<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for v in &self.solution.verdicts {
            d.set_item(&v.name, (v.satisfied, v.robustness))?;
        }
        Ok(d)
    }

    /// Problem sizes and times: `columns`, `binaries`, `rows`, `nonzeros`,
    /// `predicate_samples`, `build_s`, `solve_s`, `solves`.
    #[getter]
    fn stats<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = &self.solution.stats;
        let d = PyDict::new(py);
        d.set_item("columns", s.columns)?;
        d.set_item("binaries", s.binaries)?;
        d.set_item("rows", s.rows)?;
        d.set_item("nonzeros", s.nonzeros)?;
        d.set_item("predicate_samples", s.predicate_samples)?;
        d.set_item("build_s", s.build_s)?;
        d.set_item("solve_s", s.solve_s)?;
        d.set_item("solves", s.solves)?;
        Ok(d)
    }

    fn __repr__(&self) -> String {
        let py_float = |v: Option<f64>| v.map_or_else(|| "None".to_owned(), |v| v.to_string());
        format!(
            "Solution(status={:?}, rho={}, objective={}, verified={})",
            self.status,
            py_float(self.rho),
            py_float(self.objective),
            if self.verified { "True" } else { "False" }
        )
    }
}

/// A cost weight given from Python: `w`, or `(w, reference)`.
#[derive(FromPyObject)]
enum WeightArg {
    Pair(f64, f64),
    Weight(f64),
}

fn cost_kind_of(cost: &str) -> PyResult<CostKind> {
    match cost {
        "quadratic" => Ok(CostKind::Exact),
        "l1" => Ok(CostKind::L1),
        other => Err(PyValueError::new_err(format!(
            "unknown cost `{other}`; use \"quadratic\" or \"l1\""
        ))),
    }
}

/// Trajectory synthesis (`stlc solve`): the inputs and trajectory of `horizon` samples
/// from `x0` that satisfy `spec` under `model`, maximising robustness or minimising a cost.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
#[pyo3(signature = (spec, model, x0, *, horizon=None, objective="robustness", cost=None, weights=None, disturbances=None, time_limit=None, mip_gap=None, strict=true))]
fn _solve(
    py: Python<'_>,
    spec: &Spec,
    model: &LinearModel,
    x0: &Bound<'_, PyAny>,
    horizon: Option<usize>,
    objective: &str,
    cost: Option<&str>,
    weights: Option<BTreeMap<String, WeightArg>>,
    disturbances: Option<&Bound<'_, PyAny>>,
    time_limit: Option<f64>,
    mip_gap: Option<f64>,
    strict: bool,
) -> PyResult<Solution> {
    let x0: Vec<f64> = vector("x0", x0)?.iter().copied().collect();
    let horizon = horizon.unwrap_or_else(|| solve::spec_horizon(&spec.spec));
    if horizon == 0 {
        return Err(to_py::<MpcError, _>(py, stlc::solve::NoHorizon, None));
    }
    let defaults = SolveSettings::default();
    let mip_gap = mip_gap.unwrap_or(defaults.solver.mip_gap);
    let weights: Vec<solve::Weight> = weights
        .unwrap_or_default()
        .into_iter()
        .map(|(signal, w)| match w {
            WeightArg::Pair(weight, reference) => solve::Weight {
                signal,
                weight,
                reference: Some(reference),
            },
            WeightArg::Weight(weight) => solve::Weight {
                signal,
                weight,
                reference: None,
            },
        })
        .collect();
    let (objective, cost_kind) = match objective {
        "robustness" => {
            if cost.is_some() || !weights.is_empty() {
                return Err(PyValueError::new_err(
                    "`cost` and `weights` need objective=\"cost\"",
                ));
            }
            (OpenLoopObjective::Robustness, None)
        }
        "least_violation" => {
            if cost.is_some() || !weights.is_empty() {
                return Err(PyValueError::new_err(
                    "`cost` and `weights` need objective=\"cost\"",
                ));
            }
            (OpenLoopObjective::LeastViolation, None)
        }
        "cost" => (
            OpenLoopObjective::Cost {
                min_robustness: solve::COST_MIN_ROBUSTNESS,
            },
            Some(cost_kind_of(cost.unwrap_or("quadratic"))?),
        ),
        other => {
            return Err(PyValueError::new_err(format!(
                "unknown objective `{other}`; use \"robustness\", \"least_violation\" or \"cost\""
            )));
        }
    };
    let cost = match cost_kind {
        // The exact quadratic is optimal to the same relative tolerance as the MIP gap.
        Some(kind) => solve::weighted_cost(&spec.spec, kind, Tolerance(mip_gap), &weights),
        None => CostSettings::default(),
    };
    let disturbances = match disturbances {
        Some(w) => vector("disturbances", w)?.iter().copied().collect(),
        None => vec![0.0; model.model.signals().disturbances.len()],
    };
    let time_limit_s = time_limit.unwrap_or(defaults.solver.time_limit_s);
    let settings = SolveSettings {
        horizon,
        objective,
        cost,
        disturbances,
        solver: stlc::mpc::SolverSettings {
            time_limit_s,
            mip_gap,
            backend: solve::backend_for(cost_kind),
            ..defaults.solver
        },
        formulation: defaults.formulation,
        start: defaults.start,
        seed: defaults.seed,
    };
    let checked = &spec.spec;
    let linear = model.model.clone();
    let solution = py
        .allow_threads(|| solve::solve(checked, linear, &x0, &settings))
        .map_err(|e| to_py::<MpcError, _>(py, e, Some(&spec.source)))?;
    if strict {
        match solution.status {
            StepStatus::Optimal => {}
            StepStatus::Infeasible => {
                let err = stlc::solve::Infeasible {
                    horizon,
                    requirements: checked.requirements.iter().map(|r| r.span).collect(),
                };
                return Err(to_py::<MpcError, _>(py, err, Some(&spec.source)));
            }
            _ => {
                let err = stlc::solve::SolverLimit {
                    limit_s: time_limit_s,
                };
                return Err(to_py::<MpcError, _>(py, err, None));
            }
        }
        if let Some(v) = solution.disagreement() {
            let err = stlc::solve::MonitorDisagrees {
                requirement: v.name.clone(),
                robustness: v.robustness,
                rho: solution.rho.unwrap_or(f64::NEG_INFINITY),
            };
            return Err(to_py::<MpcError, _>(py, err, None));
        }
    }
    Ok(Solution {
        status: solution.status.label(),
        rho: solution.rho,
        objective: solution.objective,
        verified: solution.verified(),
        solution,
    })
}

#[pymodule]
fn _stlc(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("StlcError", py.get_type::<StlcError>())?;
    m.add("SpecError", py.get_type::<SpecError>())?;
    m.add("MonitorError", py.get_type::<MonitorError>())?;
    m.add("CompileError", py.get_type::<CompileError>())?;
    m.add("ModelError", py.get_type::<ModelError>())?;
    m.add("FitError", py.get_type::<FitError>())?;
    m.add("MpcError", py.get_type::<MpcError>())?;
    m.add_class::<Diagnostic>()?;
    m.add_class::<Spec>()?;
    m.add_class::<Verdict>()?;
    m.add_class::<Milp>()?;
    m.add_class::<LinearModel>()?;
    m.add_class::<Predictor>()?;
    m.add_class::<Decision>()?;
    m.add_class::<Mpc>()?;
    m.add_class::<Decided>()?;
    m.add_class::<Solution>()?;
    m.add_function(wrap_pyfunction!(_solve, m)?)?;
    m.add_function(wrap_pyfunction!(_check, m)?)?;
    m.add_function(wrap_pyfunction!(_fit, m)?)?;
    Ok(())
}
