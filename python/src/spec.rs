//! `Spec` (spec text or file → checked HIR), `check`, and the offline monitor's `Verdict`.

use crate::args::{Limit, bad_option, count, finite};
use crate::milp::Milp;
use crate::online::OnlineMonitor;
use crate::trace::{named_signal, read_trace};
use crate::{CompileError, MonitorError, SpecError, raise, to_py};
use numpy::IntoPyArray;
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::collections::BTreeMap;
use std::path::PathBuf;
use stlc::CheckOptions;
use stlc::diag::JsonDiagnostic;
use stlc::hir;
use stlc::hir::Role;
use stlc::milp;
use stlc::milp::CompileOptions;
use stlc::milp::EncodeOptions;
use stlc::milp::Encoding;
use stlc::milp::MatrixForm;
use stlc::milp::RobustGoal;
use stlc::monitor;
use stlc::monitor::MonitorOptions;
use stlc::span::Source;

/// The horizon and end of `Spec.compile`: the library's cap, as for `stlc compile`.
const COMPILE_LIMIT: Limit = Limit {
    max: milp::MAX_COMPILE_SAMPLES as u64,
    code: "stlc::compile::too_long",
    help: "give a shorter horizon or end (`MAX_COMPILE_SAMPLES`): a model's memory \
           grows with them",
};

/// A diagnostic of `stlc check`: code, severity, message, help and position.
#[pyclass(module = "stlc", frozen, get_all)]
#[derive(Clone)]
pub(crate) struct Diagnostic {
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

/// Loads the spec file `path` or the spec text `text` (named `name`) with the library's one
/// loader ([`stlc::load_spec`], [`stlc::load_str`]), the GIL released.
fn load(
    py: Python<'_>,
    path: Option<PathBuf>,
    text: Option<String>,
    name: &str,
    params: Option<BTreeMap<String, f64>>,
) -> PyResult<Result<stlc::LoadedSpec, stlc::SpecError>> {
    let opts = check_options(params);
    match (path, text) {
        (Some(path), None) => Ok(py.allow_threads(|| stlc::load_spec(&path, &opts))),
        (None, Some(text)) => Ok(py.allow_threads(|| stlc::load_str(name, &text, &opts))),
        _ => Err(bad_option::<SpecError>(
            "give exactly one of `path` and `text`",
        )),
    }
}

/// Checks a spec file (`path`) or spec text (`text`); every diagnostic, errors and warnings.
#[pyfunction]
#[pyo3(signature = (*, path=None, text=None, name="<text>", params=None))]
pub(crate) fn _check(
    py: Python<'_>,
    path: Option<PathBuf>,
    text: Option<String>,
    name: &str,
    params: Option<BTreeMap<String, f64>>,
) -> PyResult<Vec<Diagnostic>> {
    let (source, diags) = match load(py, path, text, name, params)? {
        Ok(loaded) => (loaded.source, loaded.warnings),
        Err(stlc::SpecError::Invalid {
            source_text,
            diagnostics,
        }) => (source_text, diagnostics),
        Err(stlc::SpecError::Read(e)) => return Err(to_py::<SpecError, _>(py, e, None)),
    };
    Ok(diags.to_json(&source).into_iter().map(Into::into).collect())
}

/// A checked spec: `Spec.load(path)` or `Spec.parse(text)`.
#[pyclass(module = "stlc", frozen)]
pub(crate) struct Spec {
    pub(crate) spec: hir::Spec,
    pub(crate) source: Source,
}

/// The `Spec` loaded, or `SpecError` with every diagnostic in `diagnostics`.
fn spec_from(py: Python<'_>, loaded: Result<stlc::LoadedSpec, stlc::SpecError>) -> PyResult<Spec> {
    let (source, diags) = match loaded {
        Ok(loaded) => {
            return Ok(Spec {
                spec: loaded.spec,
                source: loaded.source,
            });
        }
        Err(stlc::SpecError::Read(e)) => return Err(to_py::<SpecError, _>(py, e, None)),
        Err(stlc::SpecError::Invalid {
            source_text,
            diagnostics,
        }) => (source_text, diagnostics),
    };
    let message = format!(
        "`{}` has {} error(s)\n{}",
        source.name,
        diags.error_count(),
        diags.render_plain(&source).trim_end()
    );
    let list: Vec<Diagnostic> = diags.to_json(&source).into_iter().map(Into::into).collect();
    let code = list
        .iter()
        .find(|d| d.severity == "error")
        .map(|d| d.code.clone());
    let err = raise::<SpecError>(py, code, message);
    err.value(py).setattr("diagnostics", list)?;
    Err(err)
}

/// A verdict of one requirement: at sample 0 and at every sample.
#[pyclass(module = "stlc", frozen)]
pub(crate) struct Verdict {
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

pub(crate) fn encoding_of(encoding: &str) -> PyResult<Encoding> {
    match encoding {
        "boolean" => Ok(Encoding::Boolean),
        "robust" => Ok(Encoding::Robust(RobustGoal::Maximize)),
        other => Err(bad_option::<CompileError>(format!(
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
        let loaded = load(py, Some(path), None, "", params)?;
        spec_from(py, loaded)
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
        let loaded = load(py, None, Some(text), name, params)?;
        spec_from(py, loaded)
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

    /// Evaluates every requirement over `trace`: signal name -> values, one per sample, as
    /// a dict of arrays, a pandas DataFrame, a numpy structured array or a list of row
    /// dicts. Columns that are not signals of the spec are ignored; a `time` column (or a
    /// DataFrame's `TimedeltaIndex`, `DatetimeIndex` or index named `time`) is checked
    /// against the spec's period, as `stlc monitor` checks a CSV trace. `period` is the
    /// trace's sampling period in seconds, checked against the spec's when given. Returns
    /// name -> `Verdict`, in the order the requirements are written. A requirement that looks
    /// as far ahead as the trace is long or further is judged on truncated windows and warned
    /// of (`UserWarning` `stlc::monitor::short_trace`), as `stlc monitor` warns.
    #[pyo3(signature = (trace, period=None))]
    fn monitor<'py>(
        &self,
        py: Python<'py>,
        trace: &Bound<'py, PyAny>,
        period: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        if let Some(period) = period {
            let period =
                finite::<MonitorError>("period", period, "stlc::monitor::period_mismatch")?;
            monitor::check_period(&self.spec, period)
                .map_err(|e| to_py::<MonitorError, _>(py, e, None))?;
        }
        let trace = read_trace(&self.spec, trace)?;
        let spec = &self.spec;
        let source = &self.source;
        let order = monitor::in_source_order(spec);
        let verdicts = py
            .allow_threads(|| {
                monitor::evaluate_full(spec, &order, &trace, &MonitorOptions::default())
            })
            .map_err(|e| {
                // Traces name signals by id; say which signal by name.
                let e = named_signal(spec, e);
                to_py::<MonitorError, _>(py, e, Some(source))
            })?;
        // A verdict on windows cut by the end of the trace stands (the semantics), but is
        // said to be one, as `stlc monitor` says it.
        let len = u64::try_from(trace.len()).unwrap_or(u64::MAX);
        for short in monitor::short_traces(spec, &order, len) {
            crate::args::warn(py, "stlc::monitor::short_trace", short)?;
        }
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

    /// A streaming monitor of every requirement (RTAMT's `update` per sample): see
    /// `OnlineMonitor`.
    fn online(&self, py: Python<'_>) -> PyResult<OnlineMonitor> {
        OnlineMonitor::new(py, &self.spec)
    }

    /// Compiles the spec to a MILP over free signal columns at samples `0 ..= horizon`.
    /// `end` is the run's last sample (default: the horizon); both are at most
    /// `MAX_COMPILE_SAMPLES` (`stlc::compile::too_long`), as for `stlc compile`.
    #[pyo3(signature = (horizon, end=None, encoding="boolean"))]
    fn compile(
        &self,
        py: Python<'_>,
        horizon: &Bound<'_, PyAny>,
        end: Option<&Bound<'_, PyAny>>,
        encoding: &str,
    ) -> PyResult<Milp> {
        let samples = |name: &str, v: &Bound<'_, PyAny>| -> PyResult<u32> {
            let n = count::<CompileError>(name, v, &COMPILE_LIMIT)?;
            Ok(u32::try_from(n).unwrap_or(u32::MAX))
        };
        let opts = CompileOptions {
            horizon: samples("horizon", horizon)?,
            end: end.map(|e| samples("end", e)).transpose()?,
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

    /// The spec's source text, as checked.
    #[getter]
    fn source(&self) -> String {
        self.source.text.to_string()
    }

    /// The name of the source in diagnostics (the path of a loaded file).
    #[getter]
    fn name(&self) -> String {
        self.source.name.to_string()
    }

    /// The `param` values overridden when the spec was checked (`params=`), by name.
    #[getter]
    fn params(&self) -> BTreeMap<String, f64> {
        self.spec
            .params
            .iter()
            .filter(|p| p.overridden)
            .map(|p| (p.name.clone(), p.value))
            .collect()
    }

    /// Pickles through the source text: `Spec.parse(source, name=name, params=params)`
    /// checks it again on unpickling (a worker gets an equal spec).
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let restore = py.import("stlc._pickle")?.getattr("spec")?;
        let args = (self.source(), self.name(), self.params()).into_pyobject(py)?;
        Ok((restore, args.into_any()))
    }

    /// Equal specs have the same source text, name and overrides (hence the same HIR).
    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other.downcast::<Spec>().is_ok_and(|o| {
            let o = o.get();
            o.source.text == self.source.text
                && o.source.name == self.source.name
                && o.spec == self.spec
        })
    }

    fn __hash__(&self) -> u64 {
        use std::hash::{Hash, Hasher};
        let mut h = std::collections::hash_map::DefaultHasher::new();
        self.source.text.hash(&mut h);
        self.source.name.hash(&mut h);
        h.finish()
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
