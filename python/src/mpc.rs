//! `Mpc`: spec × model × settings → the controller, and its per-sample `Decision`.

use crate::args::{Limit, bad_option, count, error};
use crate::convert::{as_f64_array, finite_vector, rows, shape_text, to_numpy, vector};
use crate::model::{LinearModel, Predictor};
use crate::spec::Spec;
use crate::trace::near_miss;
use crate::{MpcError, to_py};
use nalgebra::DMatrix;
use numpy::IntoPyArray;
use numpy::PyArray1;
use numpy::PyArrayDyn;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::collections::BTreeMap;
use stlc::Measurement;
use stlc::MpcSettings;
use stlc::monitor;
use stlc::mpc::CostKind;
use stlc::mpc::CostSettings;
use stlc::mpc::Deadline;
use stlc::mpc::InfeasibilityPolicy;
use stlc::mpc::InputCost;
use stlc::mpc::InputLimit;
use stlc::mpc::OutputCost;
use stlc::mpc::RateLimit;
use stlc::mpc::ReferenceSchedule;
use stlc::mpc::SolverBackend;
use stlc::mpc::StepStatus;
use stlc::mpc::Tolerance;

/// The inputs, status and prediction of one MPC step.
#[pyclass(module = "stlc", frozen)]
pub(crate) struct Decision {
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
            "Decision(sample={}, status={:?}, inputs={})",
            self.sample,
            self.status,
            py_list(self.decision.inputs().as_deref())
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
pub(crate) struct Decided {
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
    /// Whether the verdict was judged at the end of the trace on windows cut there: the
    /// requirement reads samples past the last one (an empty `always` window holds).
    truncated: bool,
}

#[pymethods]
impl Decided {
    fn __repr__(&self) -> String {
        let py_bool = |b: bool| if b { "True" } else { "False" };
        format!(
            "Decided(requirement={:?}, sample={}, satisfied={}, robustness={}, truncated={})",
            self.requirement,
            self.sample,
            py_bool(self.satisfied),
            self.robustness,
            py_bool(self.truncated)
        )
    }
}

pub(crate) fn decided(verdicts: &[monitor::Decided], requirements: &[String]) -> Vec<Decided> {
    verdicts
        .iter()
        .map(|d| Decided {
            requirement: requirements.get(d.requirement).cloned().unwrap_or_default(),
            index: d.requirement,
            sample: d.sample,
            satisfied: d.satisfied,
            robustness: d.robustness,
            truncated: d.truncated,
        })
        .collect()
}

/// `values` as Python prints a list of floats, `None` without values.
fn py_list(values: Option<&[f64]>) -> String {
    values.map_or_else(
        || "None".to_owned(),
        |v| {
            let items: Vec<String> = v.iter().map(|x| format!("{x:?}")).collect();
            format!("[{}]", items.join(", "))
        },
    )
}

/// The shape `Mpc`'s `cost` argument has, for messages.
const COST_SHAPE: &str = "`cost` is `{\"outputs\": {name: (weight, reference)}, \"inputs\": {name: weight}, \"rates\": {name: weight}, \"references\": {name: [reference per sample]}, \
     \"kind\": \"exact\" | \"l1\", \"tolerance\": float}`";

/// `stlc::mpc::cost` for a `cost` argument of the wrong shape.
fn cost_error(py: Python<'_>, message: String) -> PyErr {
    error::<MpcError>(py, "stlc::mpc::cost", message, COST_SHAPE)
}

/// The `cost` argument of `Mpc`.
#[derive(Default)]
pub(crate) struct CostArg {
    outputs: Option<BTreeMap<String, (f64, f64)>>,
    inputs: Option<BTreeMap<String, f64>>,
    rates: Option<BTreeMap<String, f64>>,
    references: Option<BTreeMap<String, Vec<f64>>>,
    kind: Option<String>,
    tolerance: Option<f64>,
}

impl CostArg {
    fn from_dict(d: &Bound<'_, PyDict>) -> PyResult<Self> {
        let py = d.py();
        let mut cost = CostArg::default();
        for (key, value) in d.iter() {
            let key: String = key.str()?.to_string();
            match key.as_str() {
                "outputs" => {
                    let mut outputs = BTreeMap::new();
                    for (name, term) in mapping(py, "outputs", &value)? {
                        let pair = term.extract::<(f64, f64)>().map_err(|_| {
                            let shown = term.repr().map(|r| r.to_string()).unwrap_or_default();
                            cost_error(
                                py,
                                format!(
                                    "`cost[\"outputs\"][\"{name}\"]` is `{shown}`; an output's \
                                     cost is a `(weight, reference)` pair, e.g. \
                                     `{{\"{name}\": ({shown}, 21.0)}}`"
                                ),
                            )
                        })?;
                        outputs.insert(name, pair);
                    }
                    cost.outputs = Some(outputs);
                }
                "inputs" | "rates" => {
                    let mut weights = BTreeMap::new();
                    for (name, term) in mapping(py, &key, &value)? {
                        let weight = term.extract::<f64>().map_err(|_| {
                            let shown = term.repr().map(|r| r.to_string()).unwrap_or_default();
                            cost_error(
                                py,
                                format!(
                                    "`cost[\"{key}\"][\"{name}\"]` is `{shown}`; an input's \
                                     {} is one weight, e.g. `{{\"{name}\": 0.1}}`",
                                    if key == "rates" { "rate cost" } else { "cost" }
                                ),
                            )
                        })?;
                        weights.insert(name, weight);
                    }
                    if key == "rates" {
                        cost.rates = Some(weights);
                    } else {
                        cost.inputs = Some(weights);
                    }
                }
                "references" => {
                    let mut schedules = BTreeMap::new();
                    for (name, term) in mapping(py, "references", &value)? {
                        let values = term.extract::<Vec<f64>>().map_err(|_| {
                            let shown = term.repr().map(|r| r.to_string()).unwrap_or_default();
                            cost_error(
                                py,
                                format!(
                                    "`cost[\"references\"][\"{name}\"]` is `{shown}`; a \
                                     reference schedule is a list of numbers, one per sample \
                                     from sample 0, e.g. `{{\"{name}\": [21.0, 21.0, 22.5]}}`"
                                ),
                            )
                        })?;
                        schedules.insert(name, values);
                    }
                    cost.references = Some(schedules);
                }
                "kind" => {
                    cost.kind = Some(value.extract().map_err(|_| {
                        cost_error(py, "`cost[\"kind\"]` is not a string".to_owned())
                    })?)
                }
                "tolerance" => {
                    cost.tolerance = Some(value.extract().map_err(|_| {
                        cost_error(py, "`cost[\"tolerance\"]` is not a number".to_owned())
                    })?)
                }
                other => {
                    let keys = [
                        "outputs",
                        "inputs",
                        "rates",
                        "references",
                        "kind",
                        "tolerance",
                    ]
                    .map(String::from);
                    let close = near_miss(py, other, &keys);
                    let hint = close
                        .map(|k| format!(" (did you mean `{k}`?)"))
                        .unwrap_or_default();
                    return Err(cost_error(py, format!("unknown cost key `{other}`{hint}")));
                }
            }
        }
        Ok(cost)
    }
}

/// The entries of `cost[key]`, a dict of names: `(name, value)` pairs.
fn mapping<'py>(
    py: Python<'py>,
    key: &str,
    value: &Bound<'py, PyAny>,
) -> PyResult<Vec<(String, Bound<'py, PyAny>)>> {
    let dict = value.downcast::<PyDict>().map_err(|_| {
        let shown = value.repr().map(|r| r.to_string()).unwrap_or_default();
        cost_error(
            py,
            format!("`cost[\"{key}\"]` is `{shown}`, not a dict of signal names"),
        )
    })?;
    dict.iter()
        .map(|(k, v)| Ok((k.str()?.to_string(), v)))
        .collect()
}

/// The receding-horizon controller: compiled once, `plan` per sample.
#[pyclass(module = "stlc")]
pub(crate) struct Mpc {
    pub(crate) mpc: stlc::Mpc,
}

pub(crate) fn cost_kind(kind: &str) -> PyResult<CostKind> {
    match kind {
        "exact" => Ok(CostKind::Exact),
        "l1" => Ok(CostKind::L1),
        other => Err(bad_option::<MpcError>(format!(
            "unknown cost kind `{other}`; use \"exact\" or \"l1\""
        ))),
    }
}

pub(crate) fn policy(policy: &str) -> PyResult<InfeasibilityPolicy> {
    match policy {
        "soften" => Ok(InfeasibilityPolicy::Soften),
        "stop" => Ok(InfeasibilityPolicy::Stop),
        other => Err(bad_option::<MpcError>(format!(
            "unknown policy `{other}`; use \"soften\" or \"stop\""
        ))),
    }
}

pub(crate) fn backend(backend: &str) -> PyResult<SolverBackend> {
    match backend {
        "branch-and-bound" => Ok(SolverBackend::BranchAndBound),
        "highs" => Ok(SolverBackend::Highs),
        "daqp" => Ok(SolverBackend::Daqp),
        other => Err(bad_option::<MpcError>(format!(
            "unknown backend `{other}`; use \"branch-and-bound\", \"highs\" or \"daqp\""
        ))),
    }
}

/// A sample number: a Python int in `0 ..= u32::MAX`.
fn sample(k: &Bound<'_, PyAny>) -> PyResult<u32> {
    const LIMIT: Limit = Limit {
        max: u32::MAX as u64,
        code: "stlc::mpc::sample_order",
        help: "samples are numbered 0, 1, 2, ... in the order they are planned",
    };
    Ok(u32::try_from(count::<MpcError>("k", k, &LIMIT)?).unwrap_or(u32::MAX))
}

/// The prediction horizon without `horizon=` (samples).
const DEFAULT_HORIZON: usize = 10;

/// Counts beyond the library's integer types (the library caps the horizon itself).
const COUNT_LIMIT: Limit = Limit {
    max: u32::MAX as u64,
    code: "stlc::mpc::too_large",
    help: "a horizon covers what the controller must foresee, not the whole run",
};

impl Mpc {
    /// The measured state and the forecast rows of `plan` and `finish_run`: a 1-D forecast
    /// is one value per disturbance, held over the horizon; a 2-D one is one row per
    /// disturbance. The library checks lengths and finiteness against the model.
    fn measurement(
        &self,
        state: &Bound<'_, PyAny>,
        forecast: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<(Vec<f64>, Vec<Vec<f64>>)> {
        let state: Vec<f64> = vector::<MpcError>("state", state)?
            .iter()
            .copied()
            .collect();
        let horizon = self.mpc.settings().horizon;
        let forecast = match forecast {
            None => Vec::new(),
            Some(f) => {
                let array = as_f64_array::<MpcError>("forecast", f)?;
                let a = array.as_array();
                match a.shape() {
                    &[_] => a.iter().map(|&w| vec![w; horizon]).collect(),
                    &[_, _] => rows::<MpcError>("forecast", f, false)?,
                    shape => {
                        return Err(error::<MpcError>(
                            f.py(),
                            "stlc::mpc::length",
                            format!(
                                "`forecast` has shape {}; give one row per disturbance",
                                shape_text(shape)
                            ),
                            "a 1-D forecast is one value per disturbance, held over the horizon; \
                             a 2-D one has one row per disturbance, one column per horizon sample",
                        ));
                    }
                }
            }
        };
        Ok((state, forecast))
    }
}

#[pymethods]
impl Mpc {
    /// The controller of `spec` over `model` (a `LinearModel` or a `Predictor`), compiled
    /// once. `cost`: `{"outputs": {name: (weight, reference)}, "inputs": {name: weight},
    /// "rates": {name: weight}, "kind": "exact" | "l1", "tolerance": float}` (`rates`:
    /// do-mpc's `rterm`, a weight on each planned move `u(k) - u(k-1)`); `input_limits`:
    /// `{name: (lo, hi)}`; `rate_limits`: `{name: max}`, the largest move per sample;
    /// `end`: the run's end in seconds (None: open-ended); `policy`: "soften" or "stop";
    /// `backend`: "branch-and-bound", "highs" or "daqp" (DAQP's branch and bound for the
    /// exact cost, `docs/benchmarks.md`); `monitor`: host a streaming monitor of
    /// the measured signals (`Decision.verdicts`, `finish_monitor`). A per-step deadline,
    /// `deadline` in seconds or `relaxation_budget` convex relaxations (one of the two):
    /// a step that runs out applies the best incumbent, else the previous plan shifted,
    /// else `safe_input` (one value per spec input; default: the constant input the
    /// monitor scores best), with `Decision.status` "incumbent", "shifted_plan" or
    /// "safe_input". `warm_start`: seed each step with the previous plan's binaries.
    #[new]
    #[allow(clippy::too_many_arguments)]
    #[pyo3(signature = (spec, model, *, horizon=None, cost=None, end=None, policy="soften", margin=0.0, margin_growth=0.0, input_limits=None, rate_limits=None, time_limit=None, mip_gap=None, backend="branch-and-bound", monitor=false, deadline=None, relaxation_budget=None, safe_input=None, warm_start=false))]
    fn new(
        py: Python<'_>,
        spec: &Spec,
        model: &Bound<'_, PyAny>,
        horizon: Option<&Bound<'_, PyAny>>,
        cost: Option<&Bound<'_, PyAny>>,
        end: Option<f64>,
        policy: &str,
        margin: f64,
        margin_growth: f64,
        input_limits: Option<BTreeMap<String, (f64, f64)>>,
        rate_limits: Option<BTreeMap<String, f64>>,
        time_limit: Option<f64>,
        mip_gap: Option<f64>,
        backend: &str,
        monitor: bool,
        deadline: Option<f64>,
        relaxation_budget: Option<&Bound<'_, PyAny>>,
        safe_input: Option<Vec<f64>>,
        warm_start: bool,
    ) -> PyResult<Self> {
        let horizon = match horizon {
            Some(h) => count::<MpcError>("horizon", h, &COUNT_LIMIT)? as usize,
            None => DEFAULT_HORIZON,
        };
        let relaxation_budget = relaxation_budget
            .map(|n| count::<MpcError>("relaxation_budget", n, &COUNT_LIMIT))
            .transpose()?
            .map(|n| n as usize);
        let cost = match cost {
            None => None,
            Some(c) => Some(c.downcast::<PyDict>().map_err(|_| {
                let shown = c.repr().map(|r| r.to_string()).unwrap_or_default();
                cost_error(py, format!("`cost` is `{shown}`, not a dict"))
            })?),
        };
        let deadline = match (deadline, relaxation_budget) {
            (Some(_), Some(_)) => {
                return Err(bad_option::<MpcError>(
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
        let rates: Vec<(String, f64)> = cost.rates.unwrap_or_default().into_iter().collect();
        let references: Vec<ReferenceSchedule> = cost
            .references
            .unwrap_or_default()
            .into_iter()
            .map(|(signal, values)| ReferenceSchedule { signal, values })
            .collect();
        let spec_inputs: Vec<String> = spec
            .spec
            .signals
            .iter()
            .filter(|s| s.role == stlc::hir::Role::Input)
            .map(|s| s.name.clone())
            .collect();
        let limited = input_limits
            .iter()
            .flat_map(|l| l.keys().map(|k| ("input_limits", k)))
            .chain(
                rate_limits
                    .iter()
                    .flat_map(|l| l.keys().map(|k| ("rate_limits", k))),
            );
        if let Some((option, unknown)) = limited.into_iter().find(|(_, k)| !spec_inputs.contains(k))
        {
            let hint = near_miss(py, unknown, &spec_inputs)
                .map(|c| format!("; did you mean `{c}`?"))
                .unwrap_or_default();
            return Err(error::<MpcError>(
                py,
                "stlc::mpc::unknown_input",
                format!("`{option}` names `{unknown}`, which is not an input of the spec{hint}"),
                format!("the spec's inputs are {}", spec_inputs.join(", ")),
            ));
        }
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
                rates: rates
                    .into_iter()
                    .map(|(input, weight)| InputCost { input, weight })
                    .collect(),
                reference_schedules: references,
            },
            policy: self::policy(policy)?,
            margin,
            margin_growth,
            input_limits: input_limits
                .into_iter()
                .map(|(input, lo, hi)| InputLimit { input, lo, hi })
                .collect(),
            rate_limits: rate_limits
                .unwrap_or_default()
                .into_iter()
                .map(|(input, max)| RateLimit { input, max })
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
            return Err(bad_option::<MpcError>(
                "`model` must be a stlc.LinearModel or a stlc.Predictor",
            ));
        };
        let source = spec.source.clone();
        let mpc = py
            .allow_threads(|| stlc::Mpc::new(&spec.spec, prediction, settings))
            .map_err(|e| to_py::<MpcError, _>(py, e, Some(&source)))?;
        for w in mpc.warnings() {
            crate::args::warn(py, &warning_code(w), w)?;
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
        k: &Bound<'_, PyAny>,
        state: &Bound<'_, PyAny>,
        forecast: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Decision> {
        let k = sample(k)?;
        let (state, forecast) = self.measurement(state, forecast)?;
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

    /// Says what was applied at the last planned sample when it was not the decision's input
    /// (the step had no plan, as after an infeasible step under `policy="stop"`, or the
    /// plant saturated it): one value per spec input. The history the spec judges, and the
    /// next plan, then use it; `plan` after a step without a plan needs this first
    /// (`stlc::mpc::no_applied_input`).
    fn set_applied(&mut self, py: Python<'_>, inputs: &Bound<'_, PyAny>) -> PyResult<()> {
        let inputs = finite_vector::<MpcError>("inputs", inputs, "stlc::mpc::non_finite")?;
        self.mpc
            .set_applied(&inputs)
            .map_err(|e| to_py::<MpcError, _>(py, e, None))
    }

    /// Takes the run's last measurement at sample `k` and ends the run: with `end`, `k` is
    /// `end_sample`, which `plan` refuses as past the end, so that this is the only way the
    /// hosted monitor sees the last sample the spec judges. Returns the hosted monitor's
    /// verdicts not decided yet (as `finish_monitor`); the controller then starts a new run,
    /// as after `reset()`. `forecast` gives the disturbances realised at `k` (its first
    /// value per disturbance is read).
    #[pyo3(signature = (k, state, forecast=None))]
    fn finish_run(
        &mut self,
        py: Python<'_>,
        k: &Bound<'_, PyAny>,
        state: &Bound<'_, PyAny>,
        forecast: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Vec<Decided>> {
        let k = sample(k)?;
        let (state, forecast) = self.measurement(state, forecast)?;
        let verdicts = self
            .mpc
            .finish_run(k, &Measurement { state, forecast })
            .map_err(|e| to_py::<MpcError, _>(py, e, None))?;
        Ok(decided(&verdicts, self.mpc.monitored_requirements()))
    }

    fn __repr__(&self) -> String {
        let end = self
            .mpc
            .end_sample()
            .map_or_else(|| "None".to_owned(), |e| e.to_string());
        format!(
            "Mpc(inputs={:?}, horizon={}, end_sample={end}, next_sample={}, monitor={})",
            self.mpc.input_names(),
            self.mpc.settings().horizon,
            self.mpc.next_sample(),
            if self.mpc.settings().monitor {
                "True"
            } else {
                "False"
            }
        )
    }

    /// The next sample `plan` expects (0 after `reset` or `finish_run`).
    #[getter]
    fn next_sample(&self) -> u32 {
        self.mpc.next_sample()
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
    /// met), and with `end`, one per requirement that does not mention `end`
    /// (`stlc::mpc::judged_at_start`: judged at sample 0 alone). Also issued as a Python
    /// `UserWarning` when the controller is built.
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.mpc
            .warnings()
            .iter()
            .map(|w| format!("{}: {w}", warning_code(w)))
            .collect()
    }
}

/// A controller warning's stable code, as its diagnostic gives it.
fn warning_code(w: &stlc::mpc::MpcWarning) -> String {
    miette::Diagnostic::code(w).map_or_else(String::new, |c| c.to_string())
}
