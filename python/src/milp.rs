//! `Milp`: a compiled MILP → LP and MPS text and the arrays of `scipy.optimize.milp`.

use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::collections::BTreeMap;
use stlc::milp;
use stlc::milp::MatrixForm;

/// A compiled MILP: text forms and the arrays of `scipy.optimize.milp`.
#[pyclass(module = "stlc", frozen)]
pub(crate) struct Milp {
    pub(crate) title: String,
    pub(crate) model: milp::MilpModel,
    pub(crate) matrix: MatrixForm,
    pub(crate) rho: Option<usize>,
    pub(crate) signal_columns: BTreeMap<String, Vec<Option<usize>>>,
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
