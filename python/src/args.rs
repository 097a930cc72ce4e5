//! The bindings' argument checks: Python values → counts and finite values, or a typed
//! `stlc.StlcError` (a stable code, what is wrong, how to fix it) before the library sees
//! them. The library checks what it can name (sizes against the model, settings); these
//! checks cover what only the binding sees: Python integers beyond the library's integer
//! types, and values the library would take in silently.

use miette::MietteDiagnostic;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyInt};
use rayon::prelude::*;

use crate::{raise, rendered};

/// Exception `E` with a stable `code`, rendered as the library's reports are.
pub(crate) fn error<E: pyo3::PyTypeInfo>(
    py: Python<'_>,
    code: &'static str,
    message: String,
    help: impl Into<String>,
) -> PyErr {
    let diagnostic = MietteDiagnostic::new(message)
        .with_code(code)
        .with_help(help);
    raise::<E>(py, Some(code.to_owned()), rendered(&diagnostic))
}

/// A limit on a count argument: the largest value, and what to say past it.
pub(crate) struct Limit {
    /// The largest value accepted.
    pub max: u64,
    /// The code of the error past it.
    pub code: &'static str,
    /// Why there is a limit and how to stay within it.
    pub help: &'static str,
}

/// `value` as a count `0 ..= limit.max`: a Python `int` (not a `bool`) that the library's
/// integer types hold. Errors are exceptions `E`: `stlc::python::not_an_integer` for
/// another type, `limit.code` for a negative or too large value (a Python `int` has no
/// bound, so `10**30` reaches here rather than overflowing in a conversion).
pub(crate) fn count<E: pyo3::PyTypeInfo>(
    name: &str,
    value: &Bound<'_, PyAny>,
    limit: &Limit,
) -> PyResult<u64> {
    let py = value.py();
    // `operator.index` takes what Python takes as an integer: `int` and numpy's integers
    // (`k` from `numpy.arange`), not floats.
    let index = if value.is_instance_of::<PyBool>() {
        None
    } else if value.is_instance_of::<PyInt>() {
        Some(value.clone())
    } else {
        py.import("operator")
            .and_then(|o| o.call_method1("index", (value,)))
            .ok()
            .filter(|i| i.is_instance_of::<PyInt>())
    };
    let Some(value) = index else {
        let type_name = value
            .get_type()
            .name()
            .map(|n| n.to_string())
            .unwrap_or_default();
        return Err(error::<E>(
            py,
            "stlc::python::not_an_integer",
            format!("`{name}` is a `{type_name}`, not an integer"),
            format!("give `{name}` as a Python int, e.g. `{name}=10`"),
        ));
    };
    match value.extract::<u64>() {
        Ok(n) if n <= limit.max => Ok(n),
        _ => {
            let shown = value.str().map(|s| s.to_string()).unwrap_or_default();
            Err(error::<E>(
                py,
                limit.code,
                format!("`{name}` is {shown}, outside 0 ..= {max}", max = limit.max),
                limit.help,
            ))
        }
    }
}

/// `value` as a finite float (a Python float or int, a numpy scalar); exception `E` with
/// `code` otherwise.
pub(crate) fn finite<E: pyo3::PyTypeInfo>(
    name: &str,
    value: &Bound<'_, PyAny>,
    code: &'static str,
) -> PyResult<f64> {
    let py = value.py();
    match value.extract::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(v) => Err(error::<E>(
            py,
            code,
            format!("`{name}` is {v}, not a finite number"),
            "give a finite number",
        )),
        Err(_) => {
            let type_name = value
                .get_type()
                .name()
                .map(|n| n.to_string())
                .unwrap_or_default();
            Err(error::<E>(
                py,
                code,
                format!("`{name}` is a `{type_name}`, not a number"),
                "give a float",
            ))
        }
    }
}

/// Emits `message` as a Python `UserWarning`, prefixed with its stable `code` (as
/// `stlc::mpc::short_horizon: ...`), so that a caller can filter it by code.
pub(crate) fn warn(py: Python<'_>, code: &str, message: impl std::fmt::Display) -> PyResult<()> {
    let text = std::ffi::CString::new(format!("{code}: {message}")).unwrap_or_default();
    PyErr::warn(
        py,
        &py.get_type::<pyo3::exceptions::PyUserWarning>(),
        &text,
        1,
    )
}

/// Arrays of at least this many values are checked for non-finite values on the thread
/// pool, in blocks of this size: a fit's 10^5-10^6 transitions are a few MB that one core
/// reads in a tenth of a millisecond or more (perf), and a block is a few µs of work against
/// a task's overhead of about one.
const PARALLEL_CHECK_BLOCK: usize = 1 << 15;

/// The first non-finite value of `values` (position, value), if any.
pub(crate) fn first_non_finite(values: &[f64]) -> Option<(usize, f64)> {
    // One pass without a branch a value first (a fit's arrays hold 10^5-10^6 of them).
    let finite = |block: &[f64]| block.iter().fold(true, |finite, v| finite & v.is_finite());
    let all_finite = if values.len() >= PARALLEL_CHECK_BLOCK {
        values.par_chunks(PARALLEL_CHECK_BLOCK).all(finite)
    } else {
        finite(values)
    };
    if all_finite {
        return None;
    }
    values
        .iter()
        .copied()
        .enumerate()
        .find(|(_, v)| !v.is_finite())
}

/// `stlc::python::bad_option`: an option given a value it does not take (an unknown name,
/// two exclusive options), as exception `E`.
pub(crate) fn bad_option<E: pyo3::PyTypeInfo>(message: impl Into<String>) -> PyErr {
    Python::with_gil(|py| {
        error::<E>(
            py,
            "stlc::python::bad_option",
            message.into(),
            "docs/python.md lists each option's values",
        )
    })
}
