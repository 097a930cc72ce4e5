//! `solve`: spec × model × x0 → a synthesised trajectory (`Solution`).

use crate::args::{Limit, bad_option, count};
use crate::convert::vector;
use crate::model::LinearModel;
use crate::spec::Spec;
use crate::{MpcError, to_py};
use numpy::IntoPyArray;
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::collections::BTreeMap;
use stlc::mpc::CostKind;
use stlc::mpc::CostSettings;
use stlc::mpc::OpenLoopObjective;
use stlc::mpc::Tolerance;
use stlc::solve;
use stlc::solve::SolveSettings;

/// The result of `stlc.solve`: status, robustness, trajectory and the monitor's verdicts.
#[pyclass(module = "stlc", frozen)]
pub(crate) struct Solution {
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
pub(crate) enum WeightArg {
    Pair(f64, f64),
    Weight(f64),
}

pub(crate) fn cost_kind_of(cost: &str) -> PyResult<CostKind> {
    match cost {
        "quadratic" => Ok(CostKind::Exact),
        "l1" => Ok(CostKind::L1),
        other => Err(bad_option::<MpcError>(format!(
            "unknown cost `{other}`; use \"quadratic\" or \"l1\""
        ))),
    }
}

/// Trajectory synthesis (`stlc solve`): the inputs and trajectory of `horizon` samples
/// from `x0` that satisfy `spec` under `model`, maximising robustness or minimising a cost.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
#[pyo3(signature = (spec, model, x0, *, horizon=None, objective="robustness", cost=None, weights=None, disturbances=None, time_limit=None, mip_gap=None, strict=true))]
pub(crate) fn _solve(
    py: Python<'_>,
    spec: &Spec,
    model: &LinearModel,
    x0: &Bound<'_, PyAny>,
    horizon: Option<&Bound<'_, PyAny>>,
    objective: &str,
    cost: Option<&str>,
    weights: Option<BTreeMap<String, WeightArg>>,
    disturbances: Option<&Bound<'_, PyAny>>,
    time_limit: Option<f64>,
    mip_gap: Option<f64>,
    strict: bool,
) -> PyResult<Solution> {
    let x0: Vec<f64> = vector::<MpcError>("x0", x0)?.iter().copied().collect();
    const LIMIT: Limit = Limit {
        max: u32::MAX as u64,
        code: "stlc::mpc::too_large",
        help: "a trajectory of more samples than `MAX_HORIZON` cannot be planned in one MILP",
    };
    let horizon = match horizon {
        Some(h) => Some(count::<MpcError>("horizon", h, &LIMIT)? as usize),
        None => None,
    };
    let horizon = solve::resolve_horizon(&spec.spec, horizon)
        .map_err(|e| to_py::<MpcError, _>(py, e, None))?;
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
                return Err(bad_option::<MpcError>(
                    "`cost` and `weights` need objective=\"cost\"",
                ));
            }
            (OpenLoopObjective::Robustness, None)
        }
        "least_violation" => {
            if cost.is_some() || !weights.is_empty() {
                return Err(bad_option::<MpcError>(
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
            return Err(bad_option::<MpcError>(format!(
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
        Some(w) => vector::<MpcError>("disturbances", w)?
            .iter()
            .copied()
            .collect(),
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
        solution
            .check(checked, &settings)
            .map_err(|e| to_py::<MpcError, _>(py, e, Some(&spec.source)))?;
    }
    Ok(Solution {
        status: solution.status.label(),
        rho: solution.rho,
        objective: solution.objective,
        verified: solution.verified(),
        solution,
    })
}
