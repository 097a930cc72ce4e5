//! `stlc._stlc`: the Python bindings of the `stlc` library (the package `stlc` in
//! `python/stlc/` re-exports them). A thin layer: every function converts its arguments,
//! calls the library's public API (with the GIL released around monitoring, compiling and
//! solving), and converts the result. Errors become `stlc.StlcError` subclasses carrying the
//! library's stable `stlc::` code; what only the binding can see (Python integers past the
//! library's types, arrays numpy cannot convert, a trace's columns and time grid) is checked
//! before the library is called (`args`, `convert`, `trace`).
//!
//! One module per API: `spec` (`Spec`, `check`, `Verdict`), `trace` (Python traces), `online`
//! (`OnlineMonitor`), `milp` (`Milp`), `model` (`LinearModel`, `Predictor`, `fit`), `mpc`
//! (`Mpc`, `Decision`, `Decided`), `solve` (`solve`, `Solution`), `study` (`Plant`, the
//! batch of closed loops under `stlc.study`).

// No panic may reach Python (a `PanicException` escapes `except Exception`): user data is
// validated, never unwrapped or indexed (python/tests/test_panics.py scans for the same).
#![deny(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing,
    clippy::unreachable
)]

/// A page-keeping allocator for everything the extension allocates: see `mimalloc` in
/// python/Cargo.toml.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

mod args;
mod convert;
mod milp;
mod model;
mod mpc;
mod online;
mod solve;
mod spec;
mod study;
mod trace;

use miette::{GraphicalReportHandler, GraphicalTheme};
use pyo3::create_exception;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use stlc::span::Source;

use crate::milp::Milp;
use crate::model::{_fit, LinearModel, Predictor};
use crate::mpc::{Decided, Decision, Mpc};
use crate::online::OnlineMonitor;
use crate::solve::{_solve, Solution};
use crate::spec::{_check, Diagnostic, Spec, Verdict};
use crate::study::{_closed_loops, Plant};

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

create_exception!(
    _stlc,
    PlantError,
    StlcError,
    "A plant file or preset that cannot be read."
);
create_exception!(
    _stlc,
    StudyError,
    StlcError,
    "A study (closed loops over scenarios) that cannot run, or a scenario that failed."
);

/// The plain (colourless, unwrapped) report of `err`.
pub(crate) fn rendered(err: &(dyn miette::Diagnostic + Send + Sync + 'static)) -> String {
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
pub(crate) fn raise<E: pyo3::PyTypeInfo>(
    py: Python<'_>,
    code: Option<String>,
    message: String,
) -> PyErr {
    let err = PyErr::new::<E, _>(message);
    // Setting an attribute on a fresh exception instance cannot fail in practice; the
    // exception is still raised (without `code`) if it does.
    let _ = err.value(py).setattr("code", code);
    err
}

/// `err` as exception `E`: the code of its diagnostic, the rendered report (against `src`
/// when the error points into the spec).
pub(crate) fn to_py<E: pyo3::PyTypeInfo, D: miette::Diagnostic + Send + Sync + 'static>(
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
    m.add("PlantError", py.get_type::<PlantError>())?;
    m.add("StudyError", py.get_type::<StudyError>())?;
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
    m.add_class::<OnlineMonitor>()?;
    m.add_class::<Plant>()?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_function(wrap_pyfunction!(_solve, m)?)?;
    m.add_function(wrap_pyfunction!(_check, m)?)?;
    m.add_function(wrap_pyfunction!(_fit, m)?)?;
    m.add_function(wrap_pyfunction!(_closed_loops, m)?)?;
    Ok(())
}
