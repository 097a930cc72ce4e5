//! The simulated closed loop: an [`Experiment`] (spec, plant, predictor, settings; the
//! controller compiled once) → [`Experiment::run`] → [`MpcOutcome`] (the closed-loop trace and
//! why it ended).
//!
//! The loop is the user's loop with a simulator in it: at every sample it measures the plant
//! state, calls [`Mpc::plan`], applies the first input with zero-order hold, steps the plant,
//! and hands the [`StepRecord`] to an [`Observer`]. It uses the public core API only.

use std::time::Instant;

use crate::hir::Spec;
use crate::mpc::{Decision, Infeasibility, Measurement, Mpc, PredictionModel, StepStatus};
use crate::plant::Plant;

use super::config::ExperimentConfig;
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
    /// Every sample up to `end` was controlled.
    HorizonReached,
    /// The MILP of `step` was infeasible (policy `stop`).
    Infeasible {
        /// The step.
        step: usize,
        /// What cannot be met.
        explanation: Infeasibility,
    },
    /// HiGHS stopped at its limit without a usable solution at `step`.
    SolverLimit {
        /// The step.
        step: usize,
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

/// Checks that the controller's model measures the plant's states: the same names in the
/// same order, in the same units. Same names in another unit (a predictor in K against a
/// plant in degC) would be fed the plant's numbers as its own: 40 degC read as 40 K.
pub(crate) fn check_states_match(
    model: &PredictionModel,
    plant: &Plant,
) -> Result<(), ExperimentError> {
    let measured: Vec<&str> = model
        .measured_states()
        .iter()
        .map(|q| q.name.as_str())
        .collect();
    let plant_states: Vec<&str> = plant.states().iter().map(|v| v.name.as_str()).collect();
    if measured != plant_states {
        return Err(ExperimentError::StateMismatch {
            predictor: measured.join(", "),
            plant: plant_states.join(", "),
        });
    }
    for (q, v) in model.measured_states().iter().zip(plant.states()) {
        if !crate::check::units::same_unit(Some(&q.unit), &v.unit) {
            return Err(ExperimentError::StateUnitMismatch {
                state: v.name.clone(),
                predictor: q.unit.clone(),
                plant: v.unit.clone(),
            });
        }
    }
    Ok(())
}

/// A compiled closed-loop experiment, shareable between threads (the sweep runs many).
#[derive(Clone, Debug)]
pub struct Experiment {
    plant: Plant,
    config: ExperimentConfig,
    /// The controller with an empty history; every run starts from a copy.
    mpc: Mpc,
    end: u32,
}

impl Experiment {
    /// Compiles an experiment: checks the predictor against the plant, builds the controller
    /// from the config's settings.
    pub fn new(
        spec: &Spec,
        plant: Plant,
        model: impl Into<PredictionModel>,
        config: ExperimentConfig,
    ) -> Result<Self, ExperimentError> {
        config.validate()?;
        let model = model.into();
        check_states_match(&model, &plant)?;
        let mpc = Mpc::new(spec, model, config.mpc_settings(spec))?;
        let end = mpc.end_sample().unwrap_or(0);
        Ok(Experiment {
            plant,
            config,
            mpc,
            end,
        })
    }

    /// The checked spec.
    pub fn spec(&self) -> &Spec {
        self.mpc.spec()
    }

    /// The settings.
    pub fn config(&self) -> &ExperimentConfig {
        &self.config
    }

    /// The plant.
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// The controller, with an empty history.
    pub fn controller(&self) -> &Mpc {
        &self.mpc
    }

    /// The last sample `K = end / h`.
    pub fn end_sample(&self) -> u32 {
        self.end
    }

    fn measurement(&self, x: &[f64]) -> Measurement {
        Measurement::constant(
            x.to_vec(),
            &[self.config.plant.w],
            self.mpc.settings().horizon,
        )
    }

    fn check_x0(&self, x0: &[f64]) -> Result<(), ExperimentError> {
        if x0.len() == self.plant.dim() {
            Ok(())
        } else {
            Err(ExperimentError::InitialStateLength {
                expected: self.plant.dim(),
                found: x0.len(),
            })
        }
    }

    /// The first step of a closed loop from `x0`, without moving the plant: what the
    /// controller decides at sample 0. For benchmarks, and for callers that only want the
    /// decision.
    pub fn plan_first_step(&self, x0: &[f64]) -> Result<Decision, ExperimentError> {
        self.check_x0(x0)?;
        let mut mpc = self.mpc.clone();
        Ok(mpc.plan(0, &self.measurement(x0))?)
    }

    /// Runs the closed loop from `x0` with no observer.
    pub fn run(&self, x0: &[f64]) -> Result<MpcOutcome, ExperimentError> {
        self.run_observed(x0, &mut ())
    }

    /// Runs the loop to `end` (or to the first step without a plan), reporting each step to
    /// `observer`.
    pub fn run_observed(
        &self,
        x0: &[f64],
        observer: &mut dyn Observer,
    ) -> Result<MpcOutcome, ExperimentError> {
        self.check_x0(x0)?;
        let started = Instant::now();
        let mut mpc = self.mpc.clone();
        let h = self.spec().period_s;
        let w = self.config.plant.w;
        let mut x = x0.to_vec();
        let mut steps: Vec<StepRecord> = Vec::new();
        let mut termination = Termination::HorizonReached;
        let mut next_planned: Option<f64> = None;
        for k in 0..=self.end {
            let y = self.plant.output_of(&x);
            let mut record = StepRecord {
                step: k as usize,
                t_s: f64::from(k) * h,
                x: x.clone(),
                y,
                u: f64::NAN,
                w,
                status: StepStatus::Planned,
                objective: None,
                build_s: 0.0,
                solve_s: 0.0,
                rows: 0,
                binaries: 0,
                solves: 0,
                y_min_between: None,
                predicted_robustness: None,
                infeasibility: None,
            };
            if k == self.end {
                record.u = next_planned.unwrap_or(f64::NAN);
                observer.observe(&record);
                steps.push(record);
                break;
            }
            let d = mpc.plan(k, &self.measurement(&x))?;
            record.status = d.status;
            record.objective = d.objective;
            record.build_s = d.stats.build_s;
            record.solve_s = d.stats.solve_s;
            record.rows = d.stats.rows;
            record.binaries = d.stats.binaries;
            record.solves = d.stats.solves;
            record.predicted_robustness = d.predicted_robustness;
            record.infeasibility.clone_from(&d.infeasibility);
            let Some(u0) = d.inputs().and_then(|u| u.first().copied()) else {
                // No plan: the run ends here; record the sample with what was decided.
                record.objective = None;
                observer.observe(&record);
                steps.push(record);
                termination = match d.status {
                    StepStatus::SolverLimit => Termination::SolverLimit { step: k as usize },
                    _ => Termination::Infeasible {
                        step: k as usize,
                        explanation: d.infeasibility.unwrap_or_else(Infeasibility::unknown),
                    },
                };
                break;
            };
            next_planned = d.planned_at(1).and_then(|u| u.first().copied());
            let moved = self
                .plant
                .step(&x, u0, w, h)
                .map_err(|source| ExperimentError::Plant {
                    step: k as usize,
                    source: Box::new(source),
                })?;
            record.u = u0;
            record.y_min_between = Some(moved.output_min);
            x = moved.x;
            observer.observe(&record);
            steps.push(record);
        }
        Ok(MpcOutcome {
            trace: ClosedLoopTrace {
                period_s: h,
                state_names: self.plant.states().iter().map(|v| v.name.clone()).collect(),
                steps,
            },
            termination,
            elapsed_s: started.elapsed().as_secs_f64(),
        })
    }
}
