//! Python values → numpy float64 arrays and nalgebra matrices, and back. Every failure is
//! an exception `E` (the `stlc.StlcError` subclass of the calling API) with a stable code.

use nalgebra::{DMatrix, DVector};
use numpy::{IntoPyArray, PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn};
use pyo3::prelude::*;

use stlc::koopman::SampleRows;

use crate::args::{error, first_non_finite};

/// `value` as a float64 numpy array (`numpy.asarray(value, dtype=float64)`: lists, arrays
/// of other dtypes, pandas Series). Strings, ragged lists and objects numpy cannot convert
/// are `stlc::python::not_numeric`.
pub(crate) fn as_f64_array<'py, E: pyo3::PyTypeInfo>(
    name: &str,
    value: &Bound<'py, PyAny>,
) -> PyResult<PyReadonlyArrayDyn<'py, f64>> {
    if let Ok(array) = value.extract::<PyReadonlyArrayDyn<'py, f64>>() {
        return Ok(array);
    }
    let py = value.py();
    let numpy = py.import("numpy")?;
    // Complex values would lose their imaginary part with only a warning.
    let complex = numpy
        .call_method1("iscomplexobj", (value,))
        .and_then(|c| c.is_truthy())
        .unwrap_or(false);
    let converted = if complex {
        Err(None)
    } else {
        numpy
            .call_method1("asarray", (value, "float64"))
            .map_err(Some)
    };
    let converted = converted.map_err(|e| {
        let reason = e.map_or_else(|| "it is complex".to_owned(), |e| e.to_string());
        error::<E>(
            py,
            "stlc::python::not_numeric",
            format!("`{name}` is not an array of real numbers: {reason}"),
            "give a numpy array, a (nested) list of numbers or a pandas Series",
        )
    })?;
    converted.extract()
}

/// A numpy shape as Python prints it: `(3, 2)`, `(3,)`, `()`.
pub(crate) fn shape_text(shape: &[usize]) -> String {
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

/// A 2-D float array as a matrix; `stlc::model::shape` for another number of dimensions.
/// Non-finite entries are kept (the library reports them with the matrix's name).
pub(crate) fn matrix<E: pyo3::PyTypeInfo>(
    name: &str,
    value: &Bound<'_, PyAny>,
) -> PyResult<DMatrix<f64>> {
    let array = as_f64_array::<E>(name, value)?;
    let a = array.as_array();
    match a.shape() {
        // Row-major iteration fills the transpose column by column.
        &[r, c] => Ok(DMatrix::from_row_iterator(r, c, a.iter().copied())),
        shape => Err(error::<E>(
            value.py(),
            "stlc::model::shape",
            format!(
                "`{name}` has shape {}; a matrix is a 2-D array",
                shape_text(shape)
            ),
            "give a 2-D array, e.g. `[[1.0, 0.0], [0.0, 1.0]]`",
        )),
    }
}

/// A 1-D float array as a vector; `stlc::model::shape` for another number of dimensions.
pub(crate) fn vector<E: pyo3::PyTypeInfo>(
    name: &str,
    value: &Bound<'_, PyAny>,
) -> PyResult<DVector<f64>> {
    let array = as_f64_array::<E>(name, value)?;
    let a = array.as_array();
    match a.shape() {
        &[n] => Ok(DVector::from_iterator(n, a.iter().copied())),
        shape => Err(error::<E>(
            value.py(),
            "stlc::model::shape",
            format!(
                "`{name}` has shape {}; a vector is a 1-D array",
                shape_text(shape)
            ),
            "give a 1-D array or a list of numbers",
        )),
    }
}

/// [`vector`] whose values must all be finite: `code` names the first one that is not.
pub(crate) fn finite_vector<E: pyo3::PyTypeInfo>(
    name: &str,
    value: &Bound<'_, PyAny>,
    code: &'static str,
) -> PyResult<Vec<f64>> {
    let v: Vec<f64> = vector::<E>(name, value)?.iter().copied().collect();
    if let Some((i, x)) = first_non_finite(&v) {
        return Err(error::<E>(
            value.py(),
            code,
            format!("`{name}[{i}]` is {x}, not a finite number"),
            "replace NaN and infinite values before calling",
        ));
    }
    Ok(v)
}

/// The rows of a 2-D array (a 1-D array of `n` values is `n` rows of one value, when
/// `vector_is_column`); each row is a `Vec` of its values.
pub(crate) fn rows<E: pyo3::PyTypeInfo>(
    name: &str,
    value: &Bound<'_, PyAny>,
    vector_is_column: bool,
) -> PyResult<Vec<Vec<f64>>> {
    let array = as_f64_array::<E>(name, value)?;
    let a = array.as_array();
    match a.shape() {
        &[_] if vector_is_column => Ok(a.iter().map(|v| vec![*v]).collect()),
        &[_, c] if c > 0 => {
            let flat: Vec<f64> = a.iter().copied().collect();
            Ok(flat.chunks(c).map(<[f64]>::to_vec).collect())
        }
        &[r, 0] => Ok(vec![Vec::new(); r]),
        shape => Err(not_rows::<E>(value, name, shape)),
    }
}

/// `stlc::model::shape` for an array `name` of `shape` that is not one row per sample.
fn not_rows<E: pyo3::PyTypeInfo>(value: &Bound<'_, PyAny>, name: &str, shape: &[usize]) -> PyErr {
    error::<E>(
        value.py(),
        "stlc::model::shape",
        format!(
            "`{name}` has shape {}; give one row per sample",
            shape_text(shape)
        ),
        "give a 2-D array with one row per sample (a 1-D array for one signal)",
    )
}

/// The rows of `name` (`array`, converted from `value` by [`as_f64_array`]), `width` values
/// a row: a 2-D array of `width` columns (or none, for no signal), or a 1-D array for one
/// signal (`width` 1). A C-contiguous array is read where it is, any other layout copied
/// value by value in row order; never a list per row (a fit's 10^6 transitions are four
/// arrays, not four million vectors). `stlc::model::shape` for another shape.
pub(crate) fn sample_rows<'a, E: pyo3::PyTypeInfo>(
    name: &str,
    value: &Bound<'_, PyAny>,
    array: &'a PyReadonlyArrayDyn<'_, f64>,
    width: usize,
    what: &str,
) -> PyResult<SampleRows<'a>> {
    let a = array.as_array();
    let rows = match a.shape() {
        &[r] if width == 1 => r,
        &[r, c] if c == width => r,
        &[_, c] => {
            return Err(error::<E>(
                value.py(),
                "stlc::koopman::data_shape",
                format!("`{name}` has {c} columns, but the plant has {width} {what}"),
                format!("give `{name}` one row per transition and {width} columns"),
            ));
        }
        shape => return Err(not_rows::<E>(value, name, shape)),
    };
    let rows = match a.to_slice() {
        Some(values) => SampleRows::borrowed(values, width, rows),
        None => SampleRows::from_values(a.iter().copied().collect(), width, rows),
    };
    // The shape was matched above: `rows * width` values either way.
    rows.ok_or_else(|| not_rows::<E>(value, name, a.shape()))
}

/// A matrix as a 2-D numpy array.
pub(crate) fn to_numpy<'py>(
    py: Python<'py>,
    m: &DMatrix<f64>,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    // nalgebra stores columns; the transpose's storage is the row-major order numpy wants.
    let row_major: Vec<f64> = m.transpose().as_slice().to_vec();
    row_major
        .into_pyarray(py)
        .reshape(vec![m.nrows(), m.ncols()])
}
