//! The simulated closed loop: a controller ([`Mpc`]), a simulated plant ([`SimulatedPlant`])
//! and a [`DisturbanceSeries`] (a constant is the special case,
//! [`DisturbanceSeries::constant`]) → [`run_closed_loop`] → [`MpcOutcome`] (the
//! [`ClosedLoopTrace`] over named signals and why the run ended). [`super::Experiment`]
//! (`run.rs`) is a whole experiment around it: spec, plant, predictor and settings, the
//! controller compiled once.
//!
//! The loop is the user's loop with a simulator in it, as `examples/embed.rs` writes it: at
//! every sample it measures the plant state, forecasts the disturbances from the series over
//! the horizon, calls [`Mpc::plan`], applies the first input by zero-order hold, steps the
//! plant, and hands the [`StepRecord`] to an [`Observer`]. Inputs and disturbances are matched
//! by name between controller, plant and series. It uses the public core API only.

use std::time::Instant;

use super::simulated::SimulatedPlant;
use crate::model::Quantity;
use crate::mpc::{Infeasibility, Measurement, Mpc, PredictionModel, StepStatus};
use crate::plant::DisturbanceSeries;

use super::error::ExperimentError;
use super::trace::{ClosedLoopTrace, StepRecord};

/// Receives every step of a run (argmin's observer): progress bars, logging, live plots.
pub trait Observer {
    /// Called once per sample, after the plant step.
    fn observe(&mut self, record: &StepRecord);
}

/// An observer that does nothing.
impl Observer for () {
    fn observe(&mut self, _record: &StepRecord) {}
}

/// Why a closed loop ended.
#[derive(Clone, Debug, PartialEq)]
pub enum Termination {
    /// Every sample of the run was controlled.
    HorizonReached,
    /// The problem of `step` was infeasible (policy `stop`).
    Infeasible {
        /// The step.
        step: usize,
        /// What cannot be met.
        explanation: Infeasibility,
    },
    /// The solver stopped at its limit without a usable solution at `step`.
    SolverLimit {
        /// The step.
        step: usize,
        /// Which limit ([`crate::mpc::Decision::limit`]): its time limit, or an iteration limit.
        limit: Option<crate::milp::SolveStatus>,
    },
}

/// The result of a run.
#[derive(Clone, Debug, PartialEq)]
pub struct MpcOutcome {
    /// The closed-loop trace (up to the last step that ran).
    pub trace: ClosedLoopTrace,
    /// Why the run ended.
    pub termination: Termination,
    /// Wall time of the whole loop (plant included), seconds.
    pub elapsed_s: f64,
}

/// What the loop measures on the plant for the controller: its states, or (for a predictor
/// lifted from outputs alone, e.g. delayed outputs and inputs) its outputs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Measured {
    States,
    Outputs,
}

/// Checks that the controller's model measures the plant's states, or else its outputs: the
/// same names in the same order, in the same units. Same names in another unit (a predictor in
/// K against a plant in degC) would be fed the plant's numbers as its own: 40 degC read as 40
/// K.
pub(super) fn check_states_match(
    model: &PredictionModel,
    plant: &dyn SimulatedPlant,
) -> Result<Measured, ExperimentError> {
    let measured: Vec<&str> = model
        .measured_states()
        .iter()
        .map(|q| q.name.as_str())
        .collect();
    let states = plant.states();
    let outputs = plant.outputs();
    let names = |q: &[Quantity]| q.iter().map(|v| v.name.clone()).collect::<Vec<_>>();
    let (kind, signals) = if measured == names(&states) {
        (Measured::States, &states)
    } else if measured == names(&outputs) && outputs != states {
        (Measured::Outputs, &outputs)
    } else {
        return Err(ExperimentError::StateMismatch {
            predictor: measured.join(", "),
            plant: names(&states).join(", "),
        });
    };
    for (q, v) in model.measured_states().iter().zip(signals) {
        if !crate::units::same_unit(Some(&q.unit), &v.unit) {
            return Err(ExperimentError::StateUnitMismatch {
                state: v.name.clone(),
                predictor: q.unit.clone(),
                plant: v.unit.clone(),
            });
        }
    }
    Ok(kind)
}

/// The names of `variables`.
fn names(variables: &[Quantity]) -> Vec<String> {
    variables.iter().map(|v| v.name.clone()).collect()
}

/// Where `wanted` sit in `available` (by name), or the first that is missing.
fn positions(
    role: &'static str,
    wanted: &[String],
    available: &[String],
) -> Result<Vec<usize>, ExperimentError> {
    wanted
        .iter()
        .map(|n| {
            available
                .iter()
                .position(|a| a == n)
                .ok_or_else(|| ExperimentError::SignalMismatch {
                    role,
                    name: n.clone(),
                    plant: available
                        .iter()
                        .map(|a| format!("`{a}`"))
                        .collect::<Vec<_>>()
                        .join(", "),
                })
        })
        .collect()
}

/// How the controller, the plant and the disturbance series are wired, by name: checked once,
/// before the first sample.
#[derive(Clone, Debug)]
pub(super) struct Wiring {
    /// Controller input `j` drives plant input `plan_to_plant[j]`.
    pub(super) plan_to_plant: Vec<usize>,
    /// Plant disturbance `d` is column `plant_from_series[d]` of the series.
    pub(super) plant_from_series: Vec<usize>,
    /// Model disturbance `d` (the forecast's order) is column `mpc_from_series[d]`.
    pub(super) mpc_from_series: Vec<usize>,
    /// The horizon of the forecast.
    pub(super) horizon: usize,
    /// The sampling period, seconds.
    pub(super) period_s: f64,
    /// What the controller is given of the plant at each sample.
    pub(super) measured: Measured,
}

impl Wiring {
    pub(super) fn new(
        mpc: &Mpc,
        plant: &dyn SimulatedPlant,
        series: &DisturbanceSeries,
    ) -> Result<Self, ExperimentError> {
        let plant_inputs = names(&plant.inputs());
        let plan_to_plant = positions("input", &mpc.input_names(), &plant_inputs)?;
        // A plant input that no controller input drives would be held at an invented value.
        if let Some(free) = plant_inputs
            .iter()
            .enumerate()
            .find(|(i, _)| !plan_to_plant.contains(i))
        {
            return Err(ExperimentError::UndrivenInput {
                name: free.1.clone(),
                controller: mpc
                    .input_names()
                    .iter()
                    .map(|n| format!("`{n}`"))
                    .collect::<Vec<_>>()
                    .join(", "),
            });
        }
        let series_names = series.names();
        Ok(Wiring {
            plan_to_plant,
            plant_from_series: positions(
                "disturbance",
                &names(&plant.disturbances()),
                series_names,
            )?,
            mpc_from_series: positions("disturbance", &mpc.disturbance_names(), series_names)?,
            horizon: mpc.settings().horizon,
            period_s: mpc.spec().period_s,
            measured: Measured::States,
        })
    }

    /// What the controller knows at sample `k`: the state, and the series over the horizon.
    pub(super) fn measurement(
        &self,
        series: &DisturbanceSeries,
        k: u32,
        x: &[f64],
    ) -> Result<Measurement, ExperimentError> {
        let window = series.samples(k as usize, self.horizon, self.period_s)?;
        let forecast = self
            .mpc_from_series
            .iter()
            .map(|&c| window.iter().map(|row| component(row, c)).collect())
            .collect();
        Ok(Measurement {
            state: x.to_vec(),
            forecast,
        })
    }

    /// The plant's disturbances at sample `k` (held over its period).
    pub(super) fn disturbances(
        &self,
        series: &DisturbanceSeries,
        k: u32,
    ) -> Result<Vec<f64>, ExperimentError> {
        let row = series.at(f64::from(k) * self.period_s)?;
        Ok(pick(&row, &self.plant_from_series))
    }

    /// A plan's inputs (the controller's order) in the plant's order.
    pub(super) fn plant_inputs(&self, planned: &[f64]) -> Vec<f64> {
        let mut u = vec![f64::NAN; self.plan_to_plant.len()];
        for (&p, v) in self.plan_to_plant.iter().zip(planned) {
            if let Some(slot) = u.get_mut(p) {
                *slot = *v;
            }
        }
        u
    }

    /// Plant inputs (the plant's order) in the controller's order.
    pub(super) fn plan_inputs(&self, plant: &[f64]) -> Vec<f64> {
        pick(plant, &self.plan_to_plant)
    }
}

/// `v[j]`, NaN when absent.
fn component(v: &[f64], j: usize) -> f64 {
    v.get(j).copied().unwrap_or(f64::NAN)
}

/// The components `cols` of `row`.
fn pick(row: &[f64], cols: &[usize]) -> Vec<f64> {
    cols.iter().map(|&c| component(row, c)).collect()
}

/// Runs `samples` periods of the closed loop from `x0` (or fewer, if a step has no plan):
/// `mpc` plans every sample with the forecast taken from `series` over its horizon, `plant` is
/// stepped with the plan's first input and the series' disturbances at the sample, and each
/// sample's [`StepRecord`] goes to `observer`. The trace ends with the measurement after the
/// last period (status [`StepStatus::Planned`]; its input is the last plan's for it if the
/// controller has an end time, NaN for an open-ended one).
///
/// `mpc` must be fresh or continue where it stopped (its next sample is the first `k`). Inputs
/// and disturbances are matched by name between controller, plant and series; every plant
/// input must be a controller input.
pub fn run_closed_loop(
    mpc: &mut Mpc,
    plant: &dyn SimulatedPlant,
    x0: &[f64],
    series: &DisturbanceSeries,
    samples: u32,
    observer: &mut dyn Observer,
) -> Result<MpcOutcome, ExperimentError> {
    let measured = check_states_match(mpc.model(), plant)?;
    let mut wiring = Wiring::new(mpc, plant, series)?;
    wiring.measured = measured;
    run_wired(&wiring, mpc, plant, x0, series, samples, observer)
}

/// [`run_closed_loop`] with the wiring checked.
pub(super) fn run_wired(
    wiring: &Wiring,
    mpc: &mut Mpc,
    plant: &dyn SimulatedPlant,
    x0: &[f64],
    series: &DisturbanceSeries,
    samples: u32,
    observer: &mut dyn Observer,
) -> Result<MpcOutcome, ExperimentError> {
    check_x0(plant, x0)?;
    let started = Instant::now();
    let h = wiring.period_s;
    let first = mpc.next_sample();
    let mut x = x0.to_vec();
    let mut steps: Vec<StepRecord> = Vec::new();
    let mut termination = Termination::HorizonReached;
    // The input the plant holds: zero before the first plan (it only enters the outputs of a
    // plant with feedthrough, at a sample that applies nothing).
    let mut held = vec![0.0; wiring.plan_to_plant.len()];
    let mut next_planned: Option<Vec<f64>> = None;
    // With an end time the spec constrains every sample up to it, so the last plan's input
    // for the sample after it is a planned input of the spec. An open-ended controller
    // enforces each requirement over its window from the current sample only (q1 + q2 <= 5
    // at k, not at k + 1): its plan for the next sample is not one, and is not recorded.
    let record_planned = mpc.end_sample().is_some();
    for i in 0..=samples {
        let k = first + i;
        let mut record = StepRecord {
            step: k as usize,
            t_s: f64::from(k) * h,
            x: x.clone(),
            y: Vec::new(),
            u: vec![f64::NAN; held.len()],
            w: wiring.disturbances(series, k)?,
            status: StepStatus::Planned,
            objective: None,
            build_s: 0.0,
            solve_s: 0.0,
            plan_s: 0.0,
            rows: 0,
            binaries: 0,
            solves: 0,
            y_min_between: None,
            y_max_between: None,
            predicted_robustness: None,
            infeasibility: None,
            overrun: None,
            problem: None,
        };
        if i == samples {
            if let Some(u) = next_planned.take() {
                record.u = u;
            }
            record.y = plant.outputs_of(&x, &held);
            observer.observe(&record);
            steps.push(record);
            break;
        }
        let measurement = match wiring.measured {
            Measured::States => wiring.measurement(series, k, &x)?,
            // The outputs at the sample, with the input the plant holds.
            Measured::Outputs => wiring.measurement(series, k, &plant.outputs_of(&x, &held))?,
        };
        let planning = Instant::now();
        let d = mpc.plan(k, &measurement)?;
        record.plan_s = planning.elapsed().as_secs_f64();
        record.status = d.status;
        record.objective = d.objective;
        record.build_s = d.stats.build_s;
        record.solve_s = d.stats.solve_s;
        record.rows = d.stats.rows;
        record.binaries = d.stats.binaries;
        record.solves = d.stats.solves;
        record.predicted_robustness = d.predicted_robustness;
        record.infeasibility.clone_from(&d.infeasibility);
        record.overrun.clone_from(&d.overrun);
        record.problem.clone_from(&d.problem);
        let Some(planned) = d.inputs() else {
            // No plan: the run ends here; record the sample with what was decided.
            record.objective = None;
            record.y = plant.outputs_of(&x, &held);
            observer.observe(&record);
            steps.push(record);
            termination = match d.status {
                StepStatus::SolverLimit => Termination::SolverLimit {
                    step: k as usize,
                    limit: d.limit,
                },
                _ => Termination::Infeasible {
                    step: k as usize,
                    explanation: d.infeasibility.unwrap_or_else(Infeasibility::unknown),
                },
            };
            break;
        };
        next_planned = d
            .planned_at(1)
            .filter(|_| record_planned)
            .map(|u| wiring.plant_inputs(&u));
        let u = wiring.plant_inputs(&planned);
        let moved = plant.advance(&x, &u, &record.w, h, k as usize)?;
        record.y = plant.outputs_of(&x, &u);
        record.y_min_between = Some(moved.outputs_min);
        record.y_max_between = Some(moved.outputs_max);
        record.u.clone_from(&u);
        held = u;
        x = moved.x;
        observer.observe(&record);
        steps.push(record);
    }
    Ok(MpcOutcome {
        trace: ClosedLoopTrace {
            period_s: h,
            input_names: names(&plant.inputs()),
            output_names: plant.outputs().iter().map(|o| o.name.clone()).collect(),
            state_names: names(&plant.states()),
            disturbance_names: names(&plant.disturbances()),
            steps,
        },
        termination,
        elapsed_s: started.elapsed().as_secs_f64(),
    })
}

pub(super) fn check_x0(plant: &dyn SimulatedPlant, x0: &[f64]) -> Result<(), ExperimentError> {
    let n = plant.states().len();
    if x0.len() == n {
        Ok(())
    } else {
        Err(ExperimentError::InitialStateLength {
            expected: n,
            found: x0.len(),
        })
    }
}
