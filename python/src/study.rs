//! `Plant` (a plant file or preset → the library's simulated plant) and `_closed_loops`: a
//! batch of scenarios (initial state, realised disturbances, forecast) × one controller → one
//! simulated closed loop each, through the harness's `run_closed_loop`, on rayon with the GIL
//! released → one row per scenario (the package's `stlc.study` builds its DataFrame from them).

use std::collections::BTreeMap;

use numpy::{IntoPyArray, PyArray1};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rayon::prelude::*;
use stlc::experiment::summary::reported_signals;
use stlc::experiment::{
    ClosedLoopTrace, ExperimentError, SimulatedPlant, Termination, run_closed_loop, verify,
};
use stlc::model::Quantity;
use stlc::plant::{DisturbanceSeries, PlantStep};

use crate::args::bad_option;
use crate::convert::finite_vector;
use crate::mpc::Mpc;
use crate::{PlantError, StudyError, to_py};

/// A simulated plant: a plant file (TOML, docs/plant.md) or a built-in preset.
#[pyclass(module = "stlc", frozen)]
pub(crate) struct Plant {
    pub(crate) plant: stlc::Plant,
    /// The plant file's text (a preset's built-in text), for pickling and hashing.
    text: String,
    /// Where the text came from, for messages.
    origin: String,
}

impl Plant {
    fn parsed(py: Python<'_>, text: String, origin: String) -> PyResult<Self> {
        let plant = stlc::Plant::from_toml_str(&text, &origin)
            .map_err(|e| to_py::<PlantError, _>(py, e, None))?;
        Ok(Plant {
            plant,
            text,
            origin,
        })
    }
}

impl Plant {
    /// `x`, `u` and `w` (zeros for every disturbance when `None`) as vectors of the plant's
    /// lengths; a wrong length is the library's own `PlantError`.
    fn signals(
        &self,
        x: &Bound<'_, PyAny>,
        u: &Bound<'_, PyAny>,
        w: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<(Vec<f64>, Vec<f64>, Vec<f64>)> {
        let py = x.py();
        let code = "stlc::plant::non_finite_input";
        let x = finite_vector::<PlantError>("x", x, code)?;
        let u = finite_vector::<PlantError>("u", u, code)?;
        let w = match w {
            Some(w) => finite_vector::<PlantError>("w", w, code)?,
            None => vec![0.0; self.plant.disturbances().len()],
        };
        let fail = |e: stlc::plant::PlantError| to_py::<PlantError, _>(py, e, None);
        if x.len() != self.plant.dim() {
            return Err(fail(stlc::plant::PlantError::StateLength {
                expected: self.plant.dim(),
                got: x.len(),
            }));
        }
        for (what, values, expected) in [
            ("inputs", &u, self.plant.inputs().len()),
            ("disturbances", &w, self.plant.disturbances().len()),
        ] {
            if values.len() != expected {
                return Err(fail(stlc::plant::PlantError::InputLength {
                    what,
                    expected,
                    got: values.len(),
                }));
            }
        }
        Ok((x, u, w))
    }
}

#[pymethods]
impl Plant {
    /// A preset name (`reconstructed`, `table-a`, `calibrated`) or the path of a plant file;
    /// presets win, as for `stlc mpc --plant`.
    #[staticmethod]
    fn load(py: Python<'_>, name_or_path: std::path::PathBuf) -> PyResult<Self> {
        let shown = name_or_path.display().to_string();
        if let Some((name, text)) = stlc::plant::PRESETS.iter().find(|(n, _)| *n == shown) {
            return Plant::parsed(py, (*text).to_owned(), format!("<preset {name}>"));
        }
        // The library's loader names a bad path or preset; the text is read once it loads.
        stlc::Plant::load(&shown).map_err(|e| to_py::<PlantError, _>(py, e, None))?;
        let text = std::fs::read_to_string(&name_or_path).map_err(|e| {
            crate::raise::<PlantError>(
                py,
                Some("stlc::plant::io".to_owned()),
                format!("cannot read `{shown}`: {e}"),
            )
        })?;
        Plant::parsed(py, text, shown)
    }

    /// A plant from plant-file text (`name` names it in errors).
    #[staticmethod]
    #[pyo3(signature = (text, *, name="<text>"))]
    fn parse(py: Python<'_>, text: String, name: &str) -> PyResult<Self> {
        Plant::parsed(py, text, name.to_owned())
    }

    /// The plant's name.
    #[getter]
    fn name(&self) -> String {
        self.plant.name().to_owned()
    }

    /// The plant file's text.
    #[getter]
    fn source(&self) -> String {
        self.text.clone()
    }

    /// Where the text came from (a path, `<preset NAME>` or `<text>`).
    #[getter]
    fn origin(&self) -> String {
        self.origin.clone()
    }

    /// State names, in the order of an initial state.
    #[getter]
    fn states(&self) -> Vec<String> {
        self.plant.states().iter().map(|v| v.name.clone()).collect()
    }

    /// Input names.
    #[getter]
    fn inputs(&self) -> Vec<String> {
        self.plant.inputs().iter().map(|v| v.name.clone()).collect()
    }

    /// Output names.
    #[getter]
    fn outputs(&self) -> Vec<String> {
        self.plant
            .outputs()
            .iter()
            .map(|o| o.variable.name.clone())
            .collect()
    }

    /// Disturbance names, in the order of a scenario's disturbance rows.
    #[getter]
    fn disturbances(&self) -> Vec<String> {
        self.plant
            .disturbances()
            .iter()
            .map(|v| v.name.clone())
            .collect()
    }

    /// One zero-order-hold period of `dt` seconds from state `x` with the inputs `u` and the
    /// disturbances `w` held (each in the plant's order; `w` may be omitted when the plant has
    /// none): the next state, as `stlc mpc` steps the plant between two samples (the
    /// library's `Plant::step_signals`, default integrator tolerances). Errors are
    /// `PlantError` (`stlc::plant::state_length`, `signal_length`, `non_finite_input`, `bad_step`,
    /// a signal outside its declared range, an integrator failure).
    #[pyo3(signature = (x, u, w=None, *, dt))]
    fn step<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        u: &Bound<'py, PyAny>,
        w: Option<&Bound<'py, PyAny>>,
        dt: f64,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let (x, u, w) = self.signals(x, u, w)?;
        let plant = &self.plant;
        let step = py
            .allow_threads(|| plant.step_signals(&x, &u, &w, dt))
            .map_err(|e| to_py::<PlantError, _>(py, e, None))?;
        Ok(step.x.into_pyarray(py))
    }

    /// The outputs (in the order of `outputs`) at state `x` with inputs `u` applied.
    fn outputs_of<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        u: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let (x, u, _) = self.signals(x, u, None)?;
        Ok(self.plant.outputs_of(&x, &u).into_pyarray(py))
    }

    /// Pickles through the plant file's text.
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let restore = py.import("stlc._pickle")?.getattr("plant")?;
        let args = (self.text.clone(), self.origin.clone()).into_pyobject(py)?;
        Ok((restore, args.into_any()))
    }

    /// Equal plants have the same equations, signals and coefficients.
    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other
            .downcast::<Plant>()
            .is_ok_and(|o| o.get().plant == self.plant)
    }

    fn __repr__(&self) -> String {
        format!(
            "Plant({:?}, states={:?}, inputs={:?}, disturbances={:?})",
            self.plant.name(),
            self.states(),
            self.inputs(),
            self.disturbances()
        )
    }
}

/// The prefix that tells the plant's realised disturbances from the controller's forecast in
/// the one series the loop reads both from (the forecast keeps the plain names the model
/// asks for).
const ACTUAL: &str = "actual:";

/// A plant whose disturbances are read from the series' `actual:` columns, so that the
/// controller's forecast (the plain columns) can differ from what the plant feels.
struct Forecasted<'a> {
    plant: &'a stlc::Plant,
}

impl SimulatedPlant for Forecasted<'_> {
    fn name(&self) -> &str {
        SimulatedPlant::name(self.plant)
    }
    fn states(&self) -> Vec<Quantity> {
        SimulatedPlant::states(self.plant)
    }
    fn inputs(&self) -> Vec<Quantity> {
        SimulatedPlant::inputs(self.plant)
    }
    fn disturbances(&self) -> Vec<Quantity> {
        SimulatedPlant::disturbances(self.plant)
            .into_iter()
            .map(|q| Quantity::new(format!("{ACTUAL}{}", q.name), q.unit))
            .collect()
    }
    fn outputs(&self) -> Vec<Quantity> {
        SimulatedPlant::outputs(self.plant)
    }
    fn outputs_of(&self, x: &[f64], u: &[f64]) -> Vec<f64> {
        SimulatedPlant::outputs_of(self.plant, x, u)
    }
    fn check_state(&self, x: &[f64]) -> Result<(), ExperimentError> {
        SimulatedPlant::check_state(self.plant, x)
    }
    fn advance(
        &self,
        x: &[f64],
        u: &[f64],
        w: &[f64],
        period_s: f64,
        step: usize,
    ) -> Result<PlantStep, ExperimentError> {
        SimulatedPlant::advance(self.plant, x, u, w, period_s, step)
    }
}

/// One scenario as `stlc.study` hands it over: its index, the initial state, and per plant
/// disturbance the realised values and the forecast, one value per sample from sample 0
/// (the last value is held after the end).
type ScenarioArg = (u64, Vec<f64>, Vec<Vec<f64>>, Vec<Vec<f64>>);

/// What one closed loop gives a study.
struct Row {
    index: u64,
    termination: &'static str,
    termination_step: Option<usize>,
    /// Per requirement, in source order: name, satisfied on the plant, robustness.
    verdicts: Vec<(String, bool, f64)>,
    energy: f64,
    softened_steps: usize,
    fallback_steps: usize,
    infeasible_steps: usize,
    plan_s_mean: f64,
    plan_s_max: f64,
    loop_s: f64,
    trace: Option<ClosedLoopTrace>,
}

/// The series of a scenario: at sample `k` (time `k h`) the forecast columns under the
/// disturbances' names and the realised ones under `actual:` names
/// ([`DisturbanceSeries::per_sample`]).
fn series(
    names: &[String],
    actual: &[Vec<f64>],
    forecast: &[Vec<f64>],
    period_s: f64,
) -> Result<DisturbanceSeries, ExperimentError> {
    let mut header: Vec<String> = names.to_vec();
    header.extend(names.iter().map(|n| format!("{ACTUAL}{n}")));
    let columns: Vec<Vec<f64>> = forecast.iter().chain(actual).cloned().collect();
    Ok(DisturbanceSeries::per_sample(
        &header,
        &columns,
        period_s,
        "<scenario disturbances>",
    )?)
}

/// One closed loop of `mpc` (fresh) on `plant` for scenario `s`, `samples` periods long.
fn run_one(
    mpc: &stlc::Mpc,
    plant: &stlc::Plant,
    s: &ScenarioArg,
    samples: u32,
    keep_trace: bool,
) -> Result<Row, ExperimentError> {
    let (index, x0, actual, forecast) = s;
    let names: Vec<String> = plant
        .disturbances()
        .iter()
        .map(|v| v.name.clone())
        .collect();
    let spec = mpc.spec();
    let series = series(&names, actual, forecast, spec.period_s)?;
    SimulatedPlant::check_state(plant, x0)?;
    let mut mpc = mpc.clone();
    mpc.reset();
    let outcome = run_closed_loop(
        &mut mpc,
        &Forecasted { plant },
        x0,
        &series,
        samples,
        &mut (),
    )?;
    let mut trace = outcome.trace;
    // The trace names what the plant felt by the plant's own names.
    trace.disturbance_names = names;
    let verdicts = verify(spec, &trace, false)?
        .into_iter()
        .map(|v| (v.name, v.satisfied, v.robustness))
        .collect();
    let (_, u) = reported_signals(spec, &trace);
    let plans: Vec<f64> = trace
        .steps
        .iter()
        .filter(|st| st.status != stlc::mpc::StepStatus::Planned)
        .map(|st| st.plan_s)
        .collect();
    let (termination, termination_step) = match outcome.termination {
        Termination::HorizonReached => ("horizon_reached", None),
        Termination::Infeasible { step, .. } => ("infeasible", Some(step)),
        Termination::SolverLimit { step, .. } => ("solver_limit", Some(step)),
    };
    Ok(Row {
        index: *index,
        termination,
        termination_step,
        verdicts,
        energy: trace.energy_hours(u),
        softened_steps: trace.softened_steps().len(),
        fallback_steps: trace
            .steps
            .iter()
            .filter(|st| st.status.is_fallback())
            .count(),
        infeasible_steps: trace.infeasible_steps().len(),
        plan_s_mean: if plans.is_empty() {
            f64::NAN
        } else {
            plans.iter().sum::<f64>() / plans.len() as f64
        },
        plan_s_max: plans.iter().copied().fold(f64::NAN, f64::max),
        loop_s: outcome.elapsed_s,
        trace: keep_trace.then_some(trace),
    })
}

/// A trace as a dict of columns: `t`, the states, outputs, inputs, disturbances by name
/// (`x:NAME`/`y:NAME` where a plant names an output as a state), and `status`.
fn trace_dict<'py>(py: Python<'py>, trace: &ClosedLoopTrace) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let col = |v: &dyn Fn(&stlc::experiment::StepRecord) -> f64| -> Vec<f64> {
        trace.steps.iter().map(v).collect()
    };
    d.set_item("t", col(&|s| s.t_s))?;
    let at = |v: &[f64], j: usize| v.get(j).copied().unwrap_or(f64::NAN);
    let both = |n: &String| trace.state_names.contains(n) && trace.output_names.contains(n);
    for (j, n) in trace.state_names.iter().enumerate() {
        let key = if both(n) { format!("x:{n}") } else { n.clone() };
        d.set_item(key, col(&|s| at(&s.x, j)))?;
    }
    for (j, n) in trace.output_names.iter().enumerate() {
        let key = if both(n) { format!("y:{n}") } else { n.clone() };
        d.set_item(key, col(&|s| at(&s.y, j)))?;
    }
    for (j, n) in trace.input_names.iter().enumerate() {
        d.set_item(n, col(&|s| at(&s.u, j)))?;
    }
    for (j, n) in trace.disturbance_names.iter().enumerate() {
        d.set_item(n, col(&|s| at(&s.w, j)))?;
    }
    let status: Vec<&str> = trace.steps.iter().map(|s| s.status.label()).collect();
    d.set_item("status", status)?;
    Ok(d)
}

fn row_dict<'py>(py: Python<'py>, row: &Row) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("scenario", row.index)?;
    d.set_item("termination", row.termination)?;
    d.set_item("termination_step", row.termination_step)?;
    let mut verdicts = BTreeMap::new();
    for (name, satisfied, robustness) in &row.verdicts {
        verdicts.insert(name.clone(), (*satisfied, *robustness));
    }
    let names: Vec<&String> = row.verdicts.iter().map(|v| &v.0).collect();
    d.set_item("requirements", names)?;
    d.set_item("verdicts", verdicts)?;
    d.set_item("energy", row.energy)?;
    d.set_item("softened_steps", row.softened_steps)?;
    d.set_item("fallback_steps", row.fallback_steps)?;
    d.set_item("infeasible_steps", row.infeasible_steps)?;
    d.set_item("plan_s_mean", row.plan_s_mean)?;
    d.set_item("plan_s_max", row.plan_s_max)?;
    d.set_item("loop_s", row.loop_s)?;
    if let Some(t) = &row.trace {
        d.set_item("trace", trace_dict(py, t)?)?;
    }
    Ok(d)
}

/// Runs one closed loop per scenario with `mpc`'s settings (a fresh copy of it each) on
/// `plant`, to the controller's end; in parallel on `threads` threads (None: rayon's global
/// pool, one thread per core), the GIL released. Returns, in the scenarios' order, a row
/// dict per scenario or, for a scenario the library rejects, `(index, code, message)`.
#[pyfunction]
#[pyo3(signature = (mpc, plant, scenarios, *, threads=None, traces=false))]
pub(crate) fn _closed_loops<'py>(
    py: Python<'py>,
    mpc: PyRef<'_, Mpc>,
    plant: &Plant,
    scenarios: Vec<ScenarioArg>,
    threads: Option<usize>,
    traces: bool,
) -> PyResult<Vec<Bound<'py, PyAny>>> {
    let controller = mpc.mpc.clone();
    drop(mpc);
    let Some(samples) = controller.end_sample() else {
        return Err(crate::args::error::<StudyError>(
            py,
            "stlc::study::open_ended",
            "a study's controller has no end time".to_owned(),
            "give the settings an `end` (seconds): each closed loop runs from sample 0 to it",
        ));
    };
    let plant = &plant.plant;
    let run = |s: &ScenarioArg| run_one(&controller, plant, s, samples, traces);
    let results: Vec<Result<Row, (u64, ExperimentError)>> = py
        .allow_threads(|| {
            let all = || {
                scenarios
                    .par_iter()
                    .map(|s| run(s).map_err(|e| (s.0, e)))
                    .collect()
            };
            match threads {
                None => Ok(all()),
                Some(n) => rayon::ThreadPoolBuilder::new()
                    .num_threads(n)
                    .build()
                    .map(|pool| pool.install(all)),
            }
        })
        .map_err(|e| bad_option::<StudyError>(format!("cannot start {threads:?} threads: {e}")))?;
    results
        .into_iter()
        .map(|r| match r {
            Ok(row) => Ok(row_dict(py, &row)?.into_any()),
            Err((index, e)) => {
                let code = miette::Diagnostic::code(&e).map(|c| c.to_string());
                let message = crate::rendered(&e);
                Ok((index, code, message).into_pyobject(py)?.into_any())
            }
        })
        .collect()
}
