//! A Python trace → the monitor's [`Trace`]: a dict of arrays, a pandas DataFrame, a numpy
//! structured array or a list of row dicts, with its time grid (a `time` column, or a
//! DataFrame's time index) checked against the spec's period. Every signal the requirements
//! read must be a column (a near miss is named); every value is checked finite, by signal
//! name and sample, before the library sees it.

use numpy::PyUntypedArrayMethods;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};
use stlc::hir::{self, SignalId};
use stlc::monitor::{self, TIME_TOLERANCE, Trace};

use crate::MonitorError;
use crate::args::error;
use crate::convert::{as_f64_array, shape_text};

/// The name of the time column (as in the CSV traces of `stlc monitor`).
const TIME: &str = "time";

/// A trace as columns: names and a way to read each.
enum Columns<'py> {
    /// A mapping (dict, DataFrame, structured array): `trace[name]`.
    Keyed(Bound<'py, PyAny>, Vec<String>),
    /// Rows: one mapping per sample.
    Rows(Vec<Bound<'py, PyAny>>, Vec<String>),
}

impl<'py> Columns<'py> {
    fn names(&self) -> &[String] {
        match self {
            Columns::Keyed(_, n) | Columns::Rows(_, n) => n,
        }
    }

    /// The column `name` as a Python object numpy can convert.
    fn column(&self, py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyAny>> {
        match self {
            Columns::Keyed(trace, _) => trace.get_item(name),
            Columns::Rows(rows, _) => {
                let mut values = Vec::with_capacity(rows.len());
                for (i, row) in rows.iter().enumerate() {
                    let value = row.get_item(name).map_err(|_| {
                        error::<MonitorError>(
                            py,
                            "stlc::monitor::missing_signal",
                            format!("row {i} of the trace has no `{name}`"),
                            "give every row the same keys",
                        )
                    })?;
                    values.push(value);
                }
                Ok(PyList::new(py, values)?.into_any())
            }
        }
    }
}

/// The Python type name of `value`, for messages.
fn type_name(value: &Bound<'_, PyAny>) -> String {
    let ty = value.get_type();
    let module = ty
        .module()
        .map(|m| m.to_string())
        .unwrap_or_else(|_| "builtins".to_owned());
    let name = ty.name().map(|n| n.to_string()).unwrap_or_default();
    if module == "builtins" {
        name
    } else {
        format!("{module}.{name}")
    }
}

fn is_dataframe(value: &Bound<'_, PyAny>) -> bool {
    ["columns", "index", "iloc"]
        .iter()
        .all(|a| value.hasattr(*a).unwrap_or(false))
}

/// The names of `trace`'s columns, and how to read them.
fn columns<'py>(trace: &Bound<'py, PyAny>) -> PyResult<Columns<'py>> {
    let py = trace.py();
    let strings = |names: Bound<'py, PyAny>| -> PyResult<Vec<String>> {
        names
            .try_iter()?
            .map(|n| n.and_then(|n| n.str()).map(|s| s.to_string()))
            .collect()
    };
    if let Ok(dict) = trace.downcast::<PyDict>() {
        return Ok(Columns::Keyed(
            trace.clone(),
            strings(dict.keys().into_any())?,
        ));
    }
    if is_dataframe(trace) {
        return Ok(Columns::Keyed(
            trace.clone(),
            strings(trace.getattr("columns")?)?,
        ));
    }
    // A numpy structured (record) array: its dtype has field names.
    if let Ok(names) = trace.getattr("dtype").and_then(|d| d.getattr("names"))
        && !names.is_none()
    {
        return Ok(Columns::Keyed(trace.clone(), strings(names)?));
    }
    let is_rows = (trace.downcast::<PyList>().is_ok() || trace.downcast::<PyTuple>().is_ok())
        && trace
            .try_iter()?
            .all(|r| r.is_ok_and(|r| r.downcast::<PyDict>().is_ok()));
    if is_rows && trace.len()? > 0 {
        let rows: Vec<Bound<'py, PyAny>> = trace.try_iter()?.collect::<PyResult<_>>()?;
        let mut names: Vec<String> = Vec::new();
        if let Some(first) = rows.first() {
            names = strings(first.downcast::<PyDict>()?.keys().into_any())?;
        }
        return Ok(Columns::Rows(rows, names));
    }
    if trace.hasattr("keys")? && trace.hasattr("__getitem__")? {
        return Ok(Columns::Keyed(
            trace.clone(),
            strings(trace.call_method0("keys")?)?,
        ));
    }
    let shape = trace
        .getattr("shape")
        .ok()
        .and_then(|s| s.extract::<Vec<usize>>().ok())
        .map(|s| format!(" of shape {}", shape_text(&s)))
        .unwrap_or_default();
    Err(error::<MonitorError>(
        py,
        "stlc::monitor::trace_type",
        format!(
            "a trace is a dict of arrays, a pandas DataFrame, a numpy structured array or a list \
             of row dicts; got a `{}`{shape}",
            type_name(trace)
        ),
        "name the columns: `{\"y\": values}`, `pandas.DataFrame(array, columns=[...])` or \
         `numpy.rec.fromarrays([...], names=\"time,y\")`",
    ))
}

/// The column of `names` that is a near miss of `wanted`: the same but for case, else the
/// closest by edit distance (difflib's ratio of at least 0.6), if any.
pub(crate) fn near_miss<'a>(py: Python<'_>, wanted: &str, names: &'a [String]) -> Option<&'a str> {
    let lower = wanted.to_lowercase();
    if let Some(n) = names.iter().find(|n| n.to_lowercase() == lower) {
        return Some(n);
    }
    let close = py
        .import("difflib")
        .and_then(|d| d.call_method1("get_close_matches", (wanted, names.to_vec(), 1)))
        .and_then(|c| c.extract::<Vec<String>>())
        .ok()?;
    let first = close.first()?;
    names.iter().find(|n| *n == first).map(String::as_str)
}

/// `stlc::monitor::missing_signal` for `name`, read by `reader`, among `names`.
pub(crate) fn missing(py: Python<'_>, name: &str, reader: &str, names: &[String]) -> PyErr {
    let (found, help) = match near_miss(py, name, names) {
        Some(close) => (
            format!("; found `{close}`"),
            format!("rename the column `{close}` to `{name}` (names are case-sensitive)"),
        ),
        None if names.is_empty() => (
            "; it has no columns".to_owned(),
            format!("give a column `{name}`"),
        ),
        None => (
            format!(
                "; its columns are {}",
                names
                    .iter()
                    .map(|n| format!("`{n}`"))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
            format!("give a column `{name}`"),
        ),
    };
    error::<MonitorError>(
        py,
        "stlc::monitor::missing_signal",
        format!("no column `{name}` (read by {reader}){found}"),
        help,
    )
}

/// The values of signal `name`: a 1-D array of finite floats.
fn signal_values(
    name: &str,
    values: &Bound<'_, PyAny>,
    time: Option<&[f64]>,
) -> PyResult<Vec<f64>> {
    let py = values.py();
    let array = as_f64_array::<MonitorError>(name, values)?;
    let shape = array.shape();
    if shape.len() != 1 {
        return Err(error::<MonitorError>(
            py,
            "stlc::monitor::trace_shape",
            format!(
                "the trace's values of `{name}` have shape {}; a signal is a 1-D array",
                shape_text(shape)
            ),
            "give one value per sample",
        ));
    }
    let values: Vec<f64> = array.as_array().iter().copied().collect();
    if let Some((k, v)) = crate::args::first_non_finite(&values) {
        return Err(non_finite(
            py,
            name,
            k,
            v,
            time.and_then(|t| t.get(k).copied()),
        ));
    }
    Ok(values)
}

/// `stlc::monitor::non_finite_sample` for signal `name` at sample `k` (time `t`, if known).
pub(crate) fn non_finite(py: Python<'_>, name: &str, k: usize, v: f64, t: Option<f64>) -> PyErr {
    let at = t.map(|t| format!(" (time {t} s)")).unwrap_or_default();
    error::<MonitorError>(
        py,
        "stlc::monitor::non_finite_sample",
        format!("signal `{name}` is {v} at sample {k}{at}"),
        "the monitor needs a finite value at every sample: fill or drop the gap",
    )
}

/// The trace's times in seconds: its `time` column, or a DataFrame's index when that is
/// a `TimedeltaIndex`, a `DatetimeIndex` or named `time`. `None` without either.
fn times(trace: &Bound<'_, PyAny>, cols: &Columns<'_>) -> PyResult<Option<Vec<f64>>> {
    let py = trace.py();
    let raw = if cols.names().iter().any(|n| n == TIME) {
        Some(cols.column(py, TIME)?)
    } else if is_dataframe(trace) {
        let index = trace.getattr("index")?;
        let kind = type_name(&index);
        let named_time = index
            .getattr("name")
            .ok()
            .is_some_and(|n| n.extract::<String>().is_ok_and(|n| n == TIME));
        (kind.ends_with("TimedeltaIndex") || kind.ends_with("DatetimeIndex") || named_time)
            .then_some(index)
    } else {
        None
    };
    let Some(raw) = raw else {
        return Ok(None);
    };
    let numpy = py.import("numpy")?;
    let array = numpy.call_method1("asarray", (raw,))?;
    let kind: String = array.getattr("dtype")?.getattr("kind")?.extract()?;
    let second = numpy.call_method1("timedelta64", (1, "s"))?;
    let seconds = match kind.as_str() {
        // Timedeltas and datetimes, in seconds from the first sample for datetimes.
        "m" => array.div(&second)?,
        "M" => match array.len()? {
            0 => array.call_method1("astype", ("float64",))?,
            _ => array.sub(array.get_item(0)?)?.div(&second)?,
        },
        _ => array,
    };
    let t = as_f64_array::<MonitorError>(TIME, &seconds)?;
    Ok(Some(t.as_array().iter().copied().collect()))
}

/// The time grid: each sample `k` at `t0 + k * period` within the CSV reader's tolerance.
fn check_grid(py: Python<'_>, spec: &hir::Spec, t: &[f64]) -> PyResult<()> {
    let period = spec.period_s;
    let tol = TIME_TOLERANCE * period;
    if let Some((k, v)) = crate::args::first_non_finite(t) {
        return Err(non_finite(py, TIME, k, v, None));
    }
    let (Some(&t0), Some(&t1)) = (t.first(), t.get(1)) else {
        return Ok(());
    };
    if t1 > t0 && ((t1 - t0) - period).abs() > tol {
        let e = monitor::PeriodMismatch {
            trace_s: t1 - t0,
            spec_s: period,
        };
        return Err(crate::to_py::<MonitorError, _>(py, e, None));
    }
    for (k, pair) in t.windows(2).enumerate() {
        let &[before, now] = pair else { continue };
        let k = k + 1;
        if now <= before {
            return Err(error::<MonitorError>(
                py,
                "stlc::monitor::unsorted_time",
                format!("time {now} s at sample {k} does not come after {before} s"),
                "sort the trace by time and remove duplicated samples",
            ));
        }
        let expected = t0 + k as f64 * period;
        if (now - expected).abs() > tol {
            return Err(error::<MonitorError>(
                py,
                "stlc::monitor::non_uniform_time",
                format!(
                    "time {now} s at sample {k} is off the sampling grid: expected {expected} s \
                     (period {period} s from {t0} s)"
                ),
                format!(
                    "samples must be {period} s apart (within {tol} s); resample the trace or \
                     fix the spec's `period`"
                ),
            ));
        }
    }
    Ok(())
}

/// Reads `trace` for `spec`: every signal its requirements read, checked as the module
/// says; other spec signals present are read too, other columns ignored.
pub(crate) fn read_trace(spec: &hir::Spec, trace: &Bound<'_, PyAny>) -> PyResult<Trace> {
    let py = trace.py();
    let cols = columns(trace)?;
    let time = times(trace, &cols)?;
    if let Some(t) = &time {
        check_grid(py, spec, t)?;
    }
    let order = monitor::in_source_order(spec);
    let roots: Vec<hir::FormulaId> = order
        .iter()
        .filter_map(|&i| spec.requirements.get(i).map(|r| r.formula))
        .collect();
    let used = monitor::signals_used(spec, &roots);
    let mut columns: Vec<(SignalId, Vec<f64>)> = Vec::new();
    let mut len: Option<(usize, String)> = None;
    for (id, signal) in spec.signal_ids() {
        if !cols.names().contains(&signal.name) {
            if used.contains(&id) {
                let reader = spec
                    .requirements
                    .iter()
                    .find(|r| monitor::signals_used(spec, &[r.formula]).contains(&id))
                    .map_or_else(
                        || "the spec".to_owned(),
                        |r| format!("requirement `{}`", r.name),
                    );
                return Err(missing(py, &signal.name, &reader, cols.names()));
            }
            continue;
        }
        let values = signal_values(
            &signal.name,
            &cols.column(py, &signal.name)?,
            time.as_deref(),
        )?;
        match &len {
            None => len = Some((values.len(), signal.name.clone())),
            Some((n, first)) if *n != values.len() => {
                return Err(error::<MonitorError>(
                    py,
                    "stlc::monitor::length_mismatch",
                    format!(
                        "signal `{}` has {} samples but `{first}` has {n}",
                        signal.name,
                        values.len()
                    ),
                    "give every signal one value per sample",
                ));
            }
            Some(_) => {}
        }
        columns.push((id, values));
    }
    if let (Some(t), Some((n, first))) = (&time, &len)
        && t.len() != *n
    {
        return Err(error::<MonitorError>(
            py,
            "stlc::monitor::length_mismatch",
            format!(
                "the `time` column has {} samples but `{first}` has {n}",
                t.len()
            ),
            "give one time per sample",
        ));
    }
    Trace::with_len(len.map_or(0, |(n, _)| n), columns)
        .map_err(|e| crate::to_py::<MonitorError, _>(py, e, None))
}

/// `err` with the signal named in its message where the monitor only knows its id.
pub(crate) fn named_signal(spec: &hir::Spec, err: monitor::MonitorError) -> NamedMonitorError {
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
pub(crate) struct NamedMonitorError {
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
